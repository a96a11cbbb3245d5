#!/usr/bin/python3
"""Audit `stereo eval` against the benchmarks' own evaluation code.

Builds the official evaluators from public copies that you fetched yourself into a folder
outside the project (they are never committed; nothing of them is copied here), runs them on
the submission files that `stereo eval --out` writes for the KITTI 2012, KITTI 2015 and
Middlebury 2014 scenes of a data folder, and compares every figure with `stereo eval --json`:

  tools/audit_metrics.py --middeval3 DIR/MiddEval3/code \\
      --kitti2012 DIR/devkit_stereo_flow/cpp --kitti2015 DIR/devkit_scene_flow/cpp \\
      [--stereo build/bin/stereo] [--data ../shared/data] [-p SPEC] \\
      [--golden tests/data/metrics/eval_golden.json] [--table tests/data/metrics/audit_table.md]

  --middeval3  the MiddEval3 SDK's code/ folder (evaldisp.cpp and imageLib/)
  --kitti2012  the KITTI 2012 stereo/flow devkit's cpp/ folder (evaluate_stereo.cpp, io_disp.h)
  --kitti2015  the KITTI 2015 scene flow devkit's cpp/ folder (evaluate_scene_flow.cpp)

How each figure is obtained from the official code (tools/audit_metrics/ holds our drivers,
which #include the devkits' own scoring functions unchanged):
  KITTI 2012  disparityErrorsOutlier / disparityErrorsAverage of evaluate_stereo.cpp on the
              interpolated PNG (interpolateBackground): OutN_all/_noc (GT disp_occ/disp_noc),
              Avg_all/_noc, density. D1_all from the 2015 devkit's D1 rule on the same frame.
  KITTI 2015  disparityErrorsOutlier of evaluate_scene_flow.cpp: D1_all, D1_noc (disp_noc_0),
              D1_bg / D1_fg (obj_map; without one every pixel is background), density. EPE from
              the 2012 devkit's disparityErrorsAverage (the 2015 devkit reports no EPE). The
              shared frames have neither disp_noc_0 nor obj_map, so the audit also scores a copy
              ("kitti2015/generated/...") with generated ones (make_generated_kitti2015).
  Middlebury  evaldisp (MiddEval3 SDK) with the scene's calib ndisp and isint, as runeval calls
   2014       it: bad2.0_all/_noc = its "totbad" (bad + invalid) without / with mask0nocc.png,
              avgerr = its avgErr, invalid = its "invalid". The MiddEval3 website reports H and Q
              results in full-resolution pixels, so evaldisp runs on the split's GT with the
              threshold divided by the scale (2 / 4 for H / Q) and its avgErr is multiplied by it.
              evaldisp has no rms: rms is recomputed here with numpy from the same files. No
              shared scene has isint=1: a copy of Motorcycle with it ("Motorcycle-isint") is
              scored too (make_generated_isint).
  evaldisp prints "%6.2f"; tools/audit_metrics/precise_printf.h (force-included) prints the
  same float arguments with 9 digits so that 0.01 pp can be checked.

Differences: `stereo eval` scores the float estimate; the KITTI devkits read the 16-bit PNG
(round(d * 256) / 256), so a few pixels near a threshold can flip: the table lists every figure
with its difference; the tolerance is 0.01 (pp or px).

--golden writes the `stereo eval` figures of this run (pipeline spec, per scene and metric) for
tests/apps/eval_golden_test.cc, which re-runs `stereo eval` in CI and compares without the
devkits. --table writes the comparison table (markdown). Exit code 1 when a figure differs by
more than the tolerance. Needs g++, libpng-dev, libpng++-dev (apt), python3-numpy, python3-pil.
"""
import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile

import numpy as np
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
TOLERANCE = 0.01
# Cheap and stable: census + SGM + WTA + left-right check, so that the estimates have holes
# (invalid pixels exercise the devkits' interpolation and MiddEval3's "invalid").
# The first has sub-pixel estimates (KITTI's 1/256 px PNG rounding shows); the second only
# integer ones, which a KITTI PNG holds exactly, so there every figure must agree exactly.
DEFAULT_SPECS = ["census > sgm(paths=4) > wta(subpixel=parabola,right=true) > lr_check(max_diff=1)",
                 "census > sgm(paths=4) > wta(right=true) > lr_check(max_diff=1)"]


def run(cmd, **kwargs):
    result = subprocess.run(cmd, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        sys.exit(f"failed ({result.returncode}): {' '.join(cmd)}\n{result.stdout}\n{result.stderr}")
    return result.stdout


def require(path, what):
    if not os.path.exists(path):
        sys.exit(f"{path}: not found ({what})")
    return path


def build_tools(args, work):
    """Compiles evaldisp (with its imageLib) and the two KITTI drivers; returns their paths."""
    tools = {}
    code = args.middeval3
    require(os.path.join(code, "evaldisp.cpp"), "--middeval3 must be the SDK's code/ folder")
    lib = os.path.join(code, "imageLib")
    objects = []
    for name in ["Convert", "Convolve", "Image", "ImageIO", "ImageIOpng", "RefCntMem"]:
        obj = os.path.join(work, f"imageLib_{name}.o")
        run(["g++", "-O2", "-w", "-c", os.path.join(lib, name + ".cpp"), "-o", obj])
        objects.append(obj)
    tools["evaldisp"] = os.path.join(work, "evaldisp")
    run(["g++", "-O2", "-w", "-include", os.path.join(HERE, "audit_metrics", "precise_printf.h"),
         "-I", lib, os.path.join(code, "evaldisp.cpp"), *objects, "-lpng", "-lz", "-o", tools["evaldisp"]])
    for kit, source in [("kitti2012", "evaluate_stereo.cpp"), ("kitti2015", "evaluate_scene_flow.cpp")]:
        folder = getattr(args, kit)
        require(os.path.join(folder, source), f"--{kit} must be the devkit's cpp/ folder")
        tools[kit] = os.path.join(work, kit + "_driver")
        # -O0: the devkits have functions that fall off their end (UB that -O2 turns into crashes).
        run(["g++", "-O0", "-w", "-I", folder, f'-DKITTI_DEVKIT_SOURCE="{os.path.join(folder, source)}"',
             os.path.join(HERE, "audit_metrics", kit + "_driver.cc"), "-lpng", "-o", tools[kit]])
    return tools


def safe_label(label):
    """eval::SafeLabel: the submission folder name of a pipeline label."""
    out = ""
    for c in label:
        if c.isascii() and (c.isalnum() or c in "._-"):
            out += c
        elif not out or out[-1] != "_":
            out += "_"
    out = out.rstrip("_.").lstrip(".")
    return out[:64] or "pipeline"


def read_pfm(path):
    with open(path, "rb") as f:
        if f.readline().strip() != b"Pf":
            sys.exit(f"{path}: not a 1-channel PFM")
        width, height = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    return np.flipud(data.reshape(height, width)).astype(np.float32)


def read_calib(path):
    calib = {}
    for line in open(path):
        if "=" in line:
            key, value = line.strip().split("=", 1)
            calib[key] = value
    return calib


def evaldisp(tool, est, gt, thresh, ndisp, isint, mask=None):
    cmd = [tool, est, gt, repr(thresh), str(ndisp), str(isint)] + ([mask] if mask else [])
    fields = run(cmd).split()
    # coverage, bad (valid estimates only), invalid, total bad (bad + invalid), avgErr
    cover, bad, invalid, totbad, avgerr = map(float, fields[:5])
    return {"totbad": totbad, "invalid": invalid, "avgerr": avgerr}


def middlebury_official(tools, scene_dir, est_path, scale):
    calib = read_calib(os.path.join(scene_dir, "calib.txt"))
    ndisp, isint = int(calib["ndisp"]), int(calib.get("isint", "0"))
    gt = os.path.join(scene_dir, "disp0GT.pfm")
    mask = os.path.join(scene_dir, "mask0nocc.png")
    all_ = evaldisp(tools["evaldisp"], est_path, gt, 2.0 / scale, ndisp, isint)
    figures = {"bad2.0_all": all_["totbad"], "avgerr": scale * all_["avgerr"], "invalid": all_["invalid"]}
    if os.path.exists(mask):
        figures["bad2.0_noc"] = evaldisp(tools["evaldisp"], est_path, gt, 2.0 / scale, ndisp, isint, mask)["totbad"]
    # rms: evaldisp has none; the website's rule (valid estimates, clipped, rounded if isint).
    d, g = read_pfm(est_path), read_pfm(gt)
    known = np.isfinite(g)
    valid = known & np.isfinite(d)
    e = np.clip(d[valid], 0, ndisp)
    if isint:
        e = np.floor(e + 0.5)
    err = scale * np.abs(e - g[valid]).astype(np.float64)
    figures["rms"] = float(np.sqrt(np.mean(err ** 2))) if err.size else float("nan")
    sources = {"bad2.0_all": "evaldisp", "bad2.0_noc": "evaldisp", "avgerr": "evaldisp",
               "invalid": "evaldisp", "rms": "numpy (evaldisp has no rms)"}
    return figures, sources


def make_generated_kitti2015(data, work):
    """A KITTI 2015 split "generated" with the shared frames plus what the shared data lacks: an
    obj_map (foreground = GT nearer than the frame's median GT disparity) and a disp_noc_0 (disp_occ_0
    without its left eighth, and every 7th pixel 1/256 px further, since the real disp_noc values
    differ slightly from disp_occ), so that D1_noc / D1_bg / D1_fg are audited too."""
    src = os.path.join(data, "kitti2015", "training")
    dst = os.path.join(work, "generated", "kitti2015", "generated")
    for sub in ("image_2", "image_3", "disp_occ_0", "disp_noc_0", "obj_map"):
        os.makedirs(os.path.join(dst, sub), exist_ok=True)
    for name in sorted(os.listdir(os.path.join(src, "disp_occ_0"))):
        for sub in ("image_2", "image_3", "disp_occ_0"):
            link = os.path.join(dst, sub, name)
            if not os.path.exists(link):
                os.symlink(os.path.join(src, sub, name), link)
        occ = np.asarray(Image.open(os.path.join(src, "disp_occ_0", name))).astype(np.int64)
        valid = occ > 0
        obj = (valid & (occ > np.median(occ[valid]))).astype(np.uint8)
        Image.fromarray(obj).save(os.path.join(dst, "obj_map", name))
        noc = occ.copy()
        noc[:, : occ.shape[1] // 8] = 0
        rows, cols = np.indices(occ.shape)
        noc[(noc > 0) & ((rows * occ.shape[1] + cols) % 7 == 0)] += 1
        Image.fromarray(noc.astype(np.uint16)).save(os.path.join(dst, "disp_noc_0", name))
    return os.path.dirname(dst)


def make_generated_isint(data, work, scene="Motorcycle"):
    """A copy of one MiddEval3 trainingQ scene whose calib.txt says isint=1 (no shared scene does),
    so that the rounding of estimates is audited against evaldisp's rounddisp."""
    src = os.path.join(data, "middlebury2014", "trainingQ", scene)
    dst = os.path.join(work, "generated", "middlebury2014", "trainingQ", scene + "-isint")
    os.makedirs(dst, exist_ok=True)
    for name in ("im0.png", "im1.png", "disp0GT.pfm", "mask0nocc.png"):
        link = os.path.join(dst, name)
        if not os.path.exists(link):
            os.symlink(os.path.join(src, name), link)
    calib = [line for line in open(os.path.join(src, "calib.txt")) if not line.startswith("isint=")]
    with open(os.path.join(dst, "calib.txt"), "w") as f:
        f.write("".join(calib) + "isint=1\n")
    return os.path.dirname(os.path.dirname(dst))


def kitti_frame_files(data_root, scene, kind):
    split, frame = scene.split("/")[1], scene.split("/")[2]
    base = os.path.join(data_root, kind, split)
    occ, noc = ("disp_occ", "disp_noc") if kind == "kitti2012" else ("disp_occ_0", "disp_noc_0")
    files = {"occ": os.path.join(base, occ, frame + ".png"), "noc": os.path.join(base, noc, frame + ".png"),
             "obj": os.path.join(base, "obj_map", frame + ".png")}
    return {k: (v if os.path.exists(v) else None) for k, v in files.items()}


def read_kitti_png(path):
    raw = np.asarray(Image.open(path), dtype=np.float64)
    return np.where(raw > 0, raw / 256.0, np.nan)


def png_flip_bound(ipol_path, gt_path, metric):
    """Percent of GT pixels whose devkit error lies within half a PNG step (1/512 px) of the
    metric's threshold: only those can be scored differently from the float estimate."""
    d, g = read_kitti_png(ipol_path), read_kitti_png(gt_path)
    known = np.isfinite(g)
    d = np.where(np.isfinite(d), d, -1.0)  # the devkit's leftover "invalid" value
    err = np.abs(d[known] - g[known])
    if metric.startswith("Out"):
        threshold = float(metric[3])
    elif metric.startswith("D1"):
        threshold = np.maximum(3.0, 0.05 * np.abs(g[known]))
    else:
        return None
    return 100.0 * np.count_nonzero(np.abs(err - threshold) <= 1.0 / 512 + 1e-6) / max(1, err.size)


def kitti_official(tools, files, est_path, kind, ipol_path):
    out12 = json.loads(run([tools["kitti2012"], est_path, files["occ"], files["noc"] or "-", ipol_path]))
    out15 = json.loads(run([tools["kitti2015"], est_path, files["occ"], files["noc"] or "-", files["obj"] or "-"]))
    pct = lambda errors, pixels: 100.0 * errors / pixels if pixels else float("nan")
    figures, sources = {}, {}
    if kind == "kitti2012":
        for tau in (2, 3, 4, 5):
            figures[f"Out{tau}_all"] = 100.0 * out12["occ_out"][2 * (tau - 1)]
            if files["noc"]:
                figures[f"Out{tau}_noc"] = 100.0 * out12["noc_out"][2 * (tau - 1)]
        figures["Avg_all"] = out12["occ_avg"][0]
        if files["noc"]:
            figures["Avg_noc"] = out12["noc_avg"][0]
        figures["density"] = 100.0 * out12["occ_out"][10]
        sources = {k: "KITTI 2012 devkit" for k in figures}
        figures["D1_all"] = pct(out15["occ"][8], out15["occ"][9])
        sources["D1_all"] = "KITTI 2015 devkit (D1 rule)"
    else:
        occ = out15["occ"]
        figures["D1_all"] = pct(occ[8], occ[9])
        if files["noc"]:
            figures["D1_noc"] = pct(out15["noc"][8], out15["noc"][9])
        if files["obj"]:
            figures["D1_bg"] = pct(occ[0], occ[1])
            figures["D1_fg"] = pct(occ[4], occ[5])
        figures["density"] = 100.0 * occ[12]
        sources = {k: "KITTI 2015 devkit" for k in figures}
        figures["EPE"] = out12["occ_avg"][0]
        sources["EPE"] = "KITTI 2012 devkit Avg-All (2015 has no EPE)"
    return figures, sources


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--middeval3", required=True)
    parser.add_argument("--kitti2012", required=True)
    parser.add_argument("--kitti2015", required=True)
    parser.add_argument("--stereo", default=os.path.join(REPO, "build", "bin", "stereo"))
    parser.add_argument("--data", default=os.path.join(REPO, "..", "shared", "data"))
    parser.add_argument("-p", "--pipeline", action="append",
                        help="pipeline spec (repeatable; default: the two in DEFAULT_SPECS)")
    parser.add_argument("--golden", help="write the stereo eval figures of the first pipeline here (JSON)")
    parser.add_argument("--table", help="write the comparison table here (markdown)")
    parser.add_argument("--work", help="build / output folder (default: a temp folder)")
    args = parser.parse_args()
    data = os.path.abspath(args.data)
    roots = [os.path.join(data, d) for d in ("kitti2012", "kitti2015", "middlebury2014")]
    for root in roots:
        require(root, "the data folder must hold kitti2012, kitti2015 and middlebury2014")
    work = args.work or tempfile.mkdtemp(prefix="stereo_audit_")
    os.makedirs(work, exist_ok=True)
    tools = build_tools(args, work)
    out_dir = os.path.join(work, "out")
    specs = args.pipeline or DEFAULT_SPECS
    generated = [make_generated_kitti2015(data, work), make_generated_isint(data, work)]
    doc = json.loads(run([args.stereo, "eval", "--data", ",".join(roots + generated), "-p", ",".join(specs),
                          "--threads", "2", "--json", "--out", out_dir]))
    rows, failures, explained = [], 0, 0
    worst = {spec: 0.0 for spec in specs}  # largest |difference| per pipeline
    golden = {"format": "stereo-eval-golden", "version": 1, "pipeline": specs[0],
              "data": ["kitti2012", "kitti2015", "middlebury2014"], "tolerance": 0.005, "scenes": []}
    for result in doc["results"]:
        scene, dataset, pipeline = result["scene"], result["dataset"], result["pipeline"]
        label = safe_label(pipeline)
        ours = {k: float(v) for k, v in result["metrics"].items()}
        is_generated = scene.split("/")[1] == "generated" or scene.endswith("-isint")
        if pipeline == specs[0] and not is_generated:  # the CI test sees ../shared/data only
            golden["scenes"].append({"scene": scene, "metrics": ours})
        if dataset in ("kitti2012", "kitti2015"):
            frame = scene.split("/")[-1]
            # (generated/<frame> and training/<frame> share this file: same images, same output)
            est = os.path.join(out_dir, label, "kitti2012" if dataset == "kitti2012" else "", "disp_0", frame + ".png")
            files = kitti_frame_files(os.path.join(work, "generated") if is_generated else data, scene, dataset)
            ipol = os.path.join(work, f"ipol_{label}_{dataset}_{frame}.png")
            official, sources = kitti_official(tools, files, est, dataset, ipol)
        elif dataset == "middlebury2014":
            tail = scene.split("/", 1)[1]
            scene_dir = os.path.join(os.path.join(work, "generated") if is_generated else data, "middlebury2014", tail)
            est = os.path.join(out_dir, label, tail, f"disp0{label}.pfm")
            split = tail.split("/")[0]
            scale = {"Q": 4, "H": 2}.get(split[-1], 1) if split.startswith(("training", "test")) else 1
            official, sources = middlebury_official(tools, scene_dir, est, scale)
        else:
            continue
        for metric, value in ours.items():
            if metric not in official:
                rows.append((pipeline, scene, metric, value, None, None, "not reported by the official code"))
                continue
            diff = value - official[metric]
            ok = abs(diff) <= TOLERANCE or (np.isnan(value) and np.isnan(official[metric]))
            if not np.isnan(diff):
                worst[pipeline] = max(worst[pipeline], abs(diff))
            note = ""
            if not ok and dataset.startswith("kitti"):
                # stereo eval scores the float map, the devkit the 1/256-px PNG: explained when no
                # more pixels differ than sit within half a PNG step of the threshold.
                gt = files["noc"] if metric.endswith("_noc") else files["occ"]
                bound = png_flip_bound(ipol, gt, metric)
                if bound is not None and abs(diff) <= bound + 1e-9:
                    ok = True
                    note = f"; PNG rounding: {bound:.4f} % of the pixels are within 1/512 px of the threshold"
                    explained += 1
            failures += 0 if ok else 1
            rows.append((pipeline, scene, metric, value, official[metric], diff,
                         sources[metric] + note + ("" if ok else "  **DIFFERS**")))
        for metric in official:
            if metric not in ours:
                rows.append((pipeline, scene, metric, None, official[metric], None, "missing in stereo eval  **DIFFERS**"))
                failures += 1

    cpu = platform.processor() or platform.machine()
    lines = [f"Audit of `stereo eval` against the official evaluation code ({datetime.date.today()}, {cpu}).",
             "",
             "Pipelines: " + "; ".join(f"P{i + 1} = `{spec}`" for i, spec in enumerate(specs)) + ".",
             "",
             f"Tolerance {TOLERANCE} (pp or px); largest difference "
             + ", ".join(f"P{i + 1} {worst[spec]:.4f}" for i, spec in enumerate(specs)) +
             f"; {explained} figure(s) beyond the tolerance "
             "explained by the KITTI PNG's 1/256 px rounding; "
             f"{failures} unexplained.",
             "",
             "| pipeline | scene | metric | stereo eval | official | difference | official source |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    fmt = lambda v: "-" if v is None else f"{v:.4f}"
    for pipeline, scene, metric, value, official, diff, source in rows:
        lines.append(f"| P{specs.index(pipeline) + 1} | {scene} | {metric} | {fmt(value)} | {fmt(official)} | "
                     f"{fmt(diff)} | {source} |")
    table = "\n".join(lines) + "\n"
    print(table)
    if args.table:
        with open(args.table, "w") as f:
            f.write(table)
    if args.golden:
        with open(args.golden, "w") as f:
            # NaN / INF as the strings stereo eval writes (OpenCV's JSON reader has no NaN).
            text = json.dumps(golden, indent=1, sort_keys=True)
            text = text.replace("NaN", '"nan"').replace("-Infinity", '"-inf"').replace("Infinity", '"inf"')
            f.write(text)
            f.write("\n")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/python3
"""The official LaC-GwcNet (PyTorch, CPU) next to `stereo bench-nn --model`, in the same run.

Usage (Debian's python3-torch; OpenMP OpenBLAS as bench_nn_torch.py):
  LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-openmp /usr/bin/python3 tools/bench_lac_torch.py \
      --official DIR --ours build/bin/stereo [--sizes 512x256] [--variants csr,dsr] [--runs 3] [--threads 2]
      [--train] [--json]

--official is a checkout of SpadeLiu/Lac-GwcNet (a work tree, or a bare git directory such as the one
the toolkit's `fetch` tool gives: its networks/ and loss_functions.py are then read with `git show`). The
official code is imported unmodified; only what a CPU run lacks is patched at run time (Tensor.cuda ->
no-op; empty torchvision / cv2 / matplotlib modules where they are imported but unused by the forward). The
fixed DSR call (see ../shared/lac_reference/README.md) is applied by wrapping the model's refine
module call for refine='dsr'.

Each (variant, size) runs in its own process, PyTorch first, then ours, so each peak RSS is the
model's own. Inference: eval(), no_grad, median of --runs after one warm-up. --train: one training
iteration as the official train script (train(), the loss inside the model, 0.1 * loss1 + loss2,
backward, Adam step).
"""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import types


def extract_official(path):
    """A directory with the official networks/ and loss_functions.py."""
    if os.path.isdir(os.path.join(path, "networks")):
        return path
    out = tempfile.mkdtemp(prefix="lac_official_")
    os.makedirs(os.path.join(out, "networks"))
    names = subprocess.run(["git", "--git-dir", path, "ls-tree", "-r", "--name-only", "HEAD"],
                           check=True, capture_output=True, text=True).stdout.split()
    for name in names:
        if name.startswith("networks/") and name.endswith(".py") or name == "loss_functions.py":
            data = subprocess.run(["git", "--git-dir", path, "show", "HEAD:" + name], check=True,
                                  capture_output=True).stdout
            with open(os.path.join(out, name), "wb") as f:
                f.write(data)
    open(os.path.join(out, "networks", "__init__.py"), "a").close()
    return out


def provide_unused_imports():
    for name in ("torchvision", "torchvision.models", "torchvision.transforms", "cv2", "matplotlib",
                 "matplotlib.pyplot"):
        if name not in sys.modules:
            try:
                __import__(name)
            except ImportError:
                sys.modules[name] = types.ModuleType(name)
    sys.modules["torchvision"].models = sys.modules["torchvision.models"]
    sys.modules["torchvision"].transforms = sys.modules["torchvision.transforms"]
    sys.modules["matplotlib"].pyplot = sys.modules["matplotlib.pyplot"]


def run_torch(args, variant, width, height):
    import torch
    torch.set_num_threads(args.threads)
    torch.Tensor.cuda = lambda self, *a, **k: self
    sys.path.insert(0, extract_official(args.official))
    provide_unused_imports()
    from networks.stackhourglass import PSMNet
    settings = {"win_w": 3, "win_h": 3, "dilation": [1, 2, 4, 8]}
    model = PSMNet(192, 4, "separate", settings, True, variant)
    if variant == "dsr":
        inner = model.refine_module
        class FixedDsr(torch.nn.Module):  # the one-line fix of the published DSR branch
            def __init__(self, m):
                super().__init__()
                self.m = m
            def forward(self, img, disp):
                return self.m(img, disp.squeeze(1))[0]
        model.refine_module = FixedDsr(inner)
    torch.manual_seed(1)
    left = torch.randn(1, 3, height, width)
    right = torch.randn(1, 3, height, width)
    gt = torch.rand(1, height, width) * 190 + 1
    times = []
    if args.train:
        model.train()
        opt = torch.optim.Adam(model.parameters(), lr=1e-3, betas=(0.9, 0.999))
        for i in range(args.runs + 1):
            start = time.perf_counter()
            opt.zero_grad()
            loss1, loss2 = model(left, right, gt)
            (0.1 * loss1 + loss2).backward()
            opt.step()
            if i > 0:
                times.append((time.perf_counter() - start) * 1000)
    else:
        model.eval()
        with torch.no_grad():
            for i in range(args.runs + 1):
                start = time.perf_counter()
                model(left, right, None)
                if i > 0:
                    times.append((time.perf_counter() - start) * 1000)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"median_ms": statistics.median(times), "min_ms": min(times), "peak_rss_mb": peak}


def run_ours(args, variant, width, height):
    cmd = [args.ours, "bench-nn", "--model", "lac_gwcnet(refine=%s)" % variant, "--size",
           "%dx%d" % (width, height), "--runs", str(args.runs), "--threads", str(args.threads), "--json"]
    if args.train:
        cmd.append("--train")
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--official", required=True)
    p.add_argument("--ours", required=True)
    p.add_argument("--sizes", default="512x256")
    p.add_argument("--variants", default="csr,dsr")
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--train", action="store_true")
    p.add_argument("--json", action="store_true")
    p.add_argument("--torch-only", nargs=3, metavar=("VARIANT", "W", "H"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.torch_only:
        v, w, h = args.torch_only
        print(json.dumps(run_torch(args, v, int(w), int(h))))
        return
    rows = []
    for size in args.sizes.split(","):
        w, h = (int(x) for x in size.split("x"))
        for variant in args.variants.split(","):
            cmd = [sys.executable, __file__, "--official", args.official, "--ours", args.ours, "--runs",
                   str(args.runs), "--threads", str(args.threads), "--torch-only", variant, str(w), str(h)]
            if args.train:
                cmd.insert(-4, "--train")
            done = subprocess.run(cmd, capture_output=True, text=True)
            ours = run_ours(args, variant, w, h)
            if done.returncode != 0:  # e.g. the official DSR training branch (it has no distribution)
                reason = (done.stderr.strip().splitlines() or ["no output"])[-1]
                print("PyTorch failed for %s %s: %s" % (variant, size, reason), file=sys.stderr)
                theirs = {"median_ms": float("nan"), "min_ms": float("nan"), "peak_rss_mb": float("nan")}
            else:
                theirs = json.loads(done.stdout)
            rows.append({"variant": variant, "size": size, "mode": "train" if args.train else "inference",
                         "torch": theirs, "ours": ours,
                         "speedup": theirs["median_ms"] / ours["median_ms"],
                         "memory_ratio": ours["peak_rss_mb"] / theirs["peak_rss_mb"]})
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print("| LaC-GwcNet variant | size | mode | PyTorch ms | ours ms | speed-up | PyTorch peak MiB | ours peak MiB | memory ratio |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print("| LSP+%s | %s | %s | %.0f | %.0f | %.2fx | %.0f | %.0f | %.2f |" % (
            r["variant"].upper(), r["size"], r["mode"], r["torch"]["median_ms"], r["ours"]["median_ms"],
            r["speedup"], r["torch"]["peak_rss_mb"], r["ours"]["peak_rss_mb"], r["memory_ratio"]))


if __name__ == "__main__":
    main()

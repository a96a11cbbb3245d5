#!/usr/bin/env python3
"""Per-split summaries of a `stereo eval --results FILE` run: for each split of
datasets/splits/preset_tuning.txt (train, held_out), each dataset and each pipeline, the mean of
each figure over the split's scenes (the benchmarks' table average), as a markdown table.

    build/bin/stereo eval --data ../shared/data -p sgm,adcensus,sgbm --results r.json
    python3 tools/split_report.py r.json [--split datasets/splits/preset_tuning.txt] [--metric D1_all]
    python3 tools/split_report.py r.json --per-scene train     # one row per train scene, with seconds

Without --metric each dataset family's headline figure is shown: Middlebury bad2.0_noc (else
bad2.0_all), KITTI D1_all, ETH3D bad1.0_noc (else bad1.0_all), SceneFlow bad3.
"""
import argparse
import json
import math
import os
import sys

HEADLINE = {
    "middlebury": ["bad2.0_noc", "bad2.0_all"],
    "kitti": ["D1_all"],
    "eth3d": ["bad1.0_noc", "bad1.0_all"],
    "sceneflow": ["bad3"],
}


def family(dataset):
    for name in HEADLINE:
        if dataset.startswith(name):
            return name
    return dataset


def headline(dataset, metrics, metric):
    """(name, value) of the figure shown for one result, or None."""
    names = [metric] if metric else HEADLINE.get(family(dataset), sorted(metrics)[:1])
    name = next((n for n in names if n in metrics and not math.isnan(float(metrics[n]))), None)
    return None if name is None else (name, float(metrics[name]))


def print_per_scene(run, split, part, metric):
    pipelines = run["pipelines"]
    cells = {}  # scene -> pipeline -> (figure name, value, seconds)
    for r in run["results"]:
        if split.get(r["scene"]) != part:
            continue
        shown = headline(r["dataset"], r["metrics"], metric)
        if shown is not None:
            cells.setdefault(r["scene"], {})[r["pipeline"]] = shown + (float(r.get("seconds", float("nan"))),)
    print("| scene | figure | " + " | ".join("`%s`" % p for p in pipelines) + " |")
    print("|---" * (2 + len(pipelines)) + "|")
    for scene in sorted(cells):
        row = cells[scene]
        best = min(v[1] for v in row.values())
        names = sorted({v[0] for v in row.values()})
        texts = []
        for p in pipelines:
            if p not in row:
                texts.append("-")
                continue
            value = "%.2f" % row[p][1]
            texts.append("%s (%.2f s)" % ("**%s**" % value if row[p][1] == best else value, row[p][2]))
        print("| %s | %s | %s |" % (scene, "/".join(names), " | ".join(texts)))


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("results", help="a results file written by `stereo eval --results`")
    parser.add_argument("--split", default=os.path.join(here, "..", "datasets", "splits", "preset_tuning.txt"))
    parser.add_argument("--metric", default="", help="one figure for every dataset instead of the headline ones")
    parser.add_argument("--per-scene", default="", metavar="SPLIT",
                        help="instead of the means: one row per scene of SPLIT (train or held_out), figure (seconds)")
    args = parser.parse_args()

    split = {}
    with open(args.split) as f:
        for line in f:
            line = line.strip()
            if line and not line.startswith("#"):
                part, scene = line.split(" ", 1)
                split[scene] = part
    with open(args.results) as f:
        run = json.load(f)
    if run.get("format") != "stereo-eval-results":
        sys.exit("error: '%s' is not a stereo eval results file" % args.results)
    pipelines = run["pipelines"]
    if args.per_scene:
        print_per_scene(run, split, args.per_scene, args.metric)
        return
    # (split, family) -> pipeline -> list of values of the chosen figure
    table = {}
    metric_of = {}
    missing = set()
    for r in run["results"]:
        part = split.get(r["scene"])
        if part is None:
            missing.add(r["scene"])
            continue
        fam = family(r["dataset"])
        shown = headline(r["dataset"], r["metrics"], args.metric)
        if shown is None:
            continue
        metric_of.setdefault((part, fam), set()).add(shown[0])
        table.setdefault((part, fam), {}).setdefault(r["pipeline"], []).append(shown[1])
    print("| split | datasets | figure (mean over scenes) | scenes | " + " | ".join("`%s`" % p for p in pipelines) + " |")
    print("|---" * (4 + len(pipelines)) + "|")
    for part in ("train", "held_out"):
        for fam in HEADLINE:
            cells = table.get((part, fam))
            if not cells:
                continue
            n = max(len(v) for v in cells.values())
            means = {p: sum(v) / len(v) for p, v in cells.items()}
            best = min(means.values())
            row = []
            for p in pipelines:
                if p not in means:
                    row.append("-")
                else:
                    text = "%.2f" % means[p]
                    row.append("**%s**" % text if means[p] == best else text)
            print("| %s | %s | %s | %d | %s |" % (part, fam, "/".join(sorted(metric_of[(part, fam)])), n,
                                                   " | ".join(row)))
    if missing:
        print("\n(not in the split file, left out: %s)" % ", ".join(sorted(missing)), file=sys.stderr)


if __name__ == "__main__":
    main()

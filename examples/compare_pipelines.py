#!/usr/bin/env python3
"""Three pipelines on one scene: disparities, error maps and the benchmark figures.

    PYTHONPATH=build/python python3 examples/compare_pipelines.py datasets/sample/tsukuba -o cmp.png
    PYTHONPATH=build/python python3 examples/compare_pipelines.py ../shared/data --scene teddy

Notebook-style: each block below can be pasted into a Jupyter cell as it is.
"""
import argparse
import sys

import matplotlib

if __name__ == "__main__" and "--show" not in sys.argv:
    matplotlib.use("Agg")  # write a file; no display needed
import matplotlib.pyplot as plt
import numpy as np

import stereo

# --- Arguments ----------------------------------------------------------------------------------
parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("data", help="a scene folder, a dataset or a tree of datasets (official layouts)")
parser.add_argument("--scene", default="", help="first scene whose name contains this (default: the first)")
parser.add_argument("-p", "--pipelines", default="sad,sgm,adcensus",
                    help="three (or more) pipelines, comma-separated presets or specs without commas")
parser.add_argument("-o", "--output", default="compare_pipelines.png", help="figure file")
parser.add_argument("--show", action="store_true", help="open a window instead of only writing the file")
args = parser.parse_args()

# --- The scene ----------------------------------------------------------------------------------
scene = next((s for s in stereo.load_dataset(args.data) if args.scene in s.name), None)
if scene is None:
    sys.exit("error: no scene under '%s' has '%s' in its name" % (args.data, args.scene))
if scene.ground_truth is None:
    sys.exit("error: scene '%s' has no ground truth" % scene.name)
print("scene %s: %dx%d, disparities [%d, %d)" % (scene.name, scene.left.shape[1], scene.left.shape[0],
                                                 scene.min_disp, scene.max_disp))

# --- Run every pipeline (built once each) and score it as `stereo eval` does -----------------------
results = []
for spec in args.pipelines.split(","):
    pipeline = stereo.Pipeline(spec)
    disparity = pipeline(scene)  # the scene's images and range
    figures = stereo.evaluate(disparity, scene)
    seconds = sum(t["wall_ms"] for t in pipeline.timings) / 1000.0
    results.append((pipeline.name, disparity, figures, seconds))
    print("%-10s %s  (%.2f s)" % (pipeline.name, "  ".join("%s %.2f" % kv for kv in figures.items()), seconds))

# --- Plot: left image and GT, then each pipeline's disparity and |error| --------------------------
gt = scene.ground_truth
vmin, vmax = np.nanpercentile(gt, 1), np.nanpercentile(gt, 99)  # the GT's range: outliers do not wash out
rows = 1 + len(results)
fig, axes = plt.subplots(rows, 2, figsize=(10, 3.2 * rows), squeeze=False)
left = scene.left[:, :, ::-1] if scene.left.ndim == 3 else scene.left  # BGR -> RGB for display
axes[0, 0].imshow(np.clip(left, 0, 255).astype(np.uint8), cmap="gray")
axes[0, 0].set_title("left image")
axes[0, 1].imshow(gt, cmap="turbo", vmin=vmin, vmax=vmax)
axes[0, 1].set_title("ground truth")
first_metric = next(iter(results[0][2]))
for row, (name, disparity, figures, seconds) in enumerate(results, start=1):
    axes[row, 0].imshow(disparity, cmap="turbo", vmin=vmin, vmax=vmax)  # NaN (invalid) stays blank
    axes[row, 0].set_title("%s: %s %.2f, %.2f s" % (name, first_metric, figures[first_metric], seconds))
    error = np.abs(disparity - gt)
    image = axes[row, 1].imshow(error, cmap="magma", vmin=0, vmax=4)
    axes[row, 1].set_title("%s: |error| px" % name)  # blank: no GT or no estimate
fig.colorbar(image, ax=axes[:, 1].tolist(), shrink=0.6, label="|error| px")
for ax in axes.flat:
    ax.axis("off")
fig.suptitle("%s (white: no ground truth or no estimate)" % scene.name)
fig.savefig(args.output, dpi=80)
print("wrote", args.output)
if args.show:
    plt.show()

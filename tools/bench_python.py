#!/usr/bin/env python3
"""Cost of calling the toolkit from Python: the same pipeline on the same pair through
stereo.Pipeline (NumPy in and out) and through the C++ `stereo bench`, in one run.

    PYTHONPATH=build/python python3 tools/bench_python.py LEFT RIGHT -p sgm --max-disp 128 --runs 9

Prints, per input kind (a path, uint8 arrays as cv2.imread gives them, canonical float32
arrays), the median wall ms of the Python call, the median of the C++ stage times inside those
calls (Pipeline.timings), the difference (binding overhead: conversion, GIL, array wrapping) and
the ratio to the `stereo bench` median (3 warm runs per call, in a fresh process each time) of the
same pipeline, run alternately in between. The overhead column is the like-for-like figure: the
same process, the same pipeline object, C++ time measured inside the call.
"""
import argparse
import json
import statistics
import subprocess
import time

import numpy as np

import stereo

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("left")
parser.add_argument("right")
parser.add_argument("-p", "--pipeline", default="sgm")
parser.add_argument("--max-disp", type=int, default=128)
parser.add_argument("--runs", type=int, default=7)
parser.add_argument("--threads", type=int, default=-1)
parser.add_argument("--cli", default="build/bin/stereo", help="the stereo binary (the C++ peer)")
args = parser.parse_args()

pipeline = stereo.Pipeline(args.pipeline)
inputs = {"path": (args.left, args.right)}


def as_u8(path):
    """The 8-bit BGR (or gray) array cv2.imread would give, read with matplotlib (8-bit PNGs)."""
    import matplotlib.image as mpimg
    a = mpimg.imread(path)
    if a.dtype != np.uint8:
        a = np.rint(a * 255.0).astype(np.uint8)
    if a.ndim == 3:
        a = np.ascontiguousarray(a[:, :, 2::-1])  # RGB(A) -> BGR
    return a


u8 = (as_u8(args.left), as_u8(args.right))
inputs["uint8 arrays"] = u8
inputs["float32 arrays"] = tuple(np.ascontiguousarray(a, dtype=np.float32) for a in u8)

cli_ms = []
rows = {name: ([], []) for name in inputs}
command = [args.cli, "bench", args.left, args.right, "-p", args.pipeline, "--max-disp", str(args.max_disp),
           "--runs", "3", "--no-baseline", "--json", "--threads", str(args.threads)]
for name, (l, r) in inputs.items():  # warm-up
    pipeline(l, r, max_disp=args.max_disp, threads=args.threads)
for run in range(args.runs):
    cli_ms.append(json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)["median_ms"])
    for name, (l, r) in inputs.items():
        start = time.perf_counter()
        pipeline(l, r, max_disp=args.max_disp, threads=args.threads)
        rows[name][0].append(1000.0 * (time.perf_counter() - start))
        rows[name][1].append(sum(t["wall_ms"] for t in pipeline.timings))

peer = statistics.median(cli_ms)
print("pipeline %s, %s, max_disp %d, %d runs, medians (ms)" % (pipeline.spec, args.left, args.max_disp, args.runs))
print("%-16s %10s %10s %10s %12s" % ("input", "python", "c++ stages", "overhead", "vs stereo bench"))
for name, (wall, inner) in rows.items():
    w, i = statistics.median(wall), statistics.median(inner)
    print("%-16s %10.1f %10.1f %10.1f %11.2fx" % (name, w, i, w - i, w / peer))
print("%-16s %10.1f   (C++ `stereo bench`, same pipeline, run alternately; spread %.1f-%.1f)"
      % ("stereo bench", peer, min(cli_ms), max(cli_ms)))

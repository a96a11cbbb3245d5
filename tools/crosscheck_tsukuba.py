#!/usr/bin/python3
"""Independent cross-check of `stereo eval` on the bundled tsukuba pair.

Re-computes the Middlebury figures (bad-2.0 on non-occluded and all pixels, avg error, rms) of a
disparity written by `stereo match` with numpy and PIL only, so the C++ metrics and loaders can
be checked by hand:

  build/bin/stereo match datasets/sample/tsukuba/imL.png datasets/sample/tsukuba/imR.png \
      --max-disp 16 -o /tmp/tsukuba.pfm
  tools/crosscheck_tsukuba.py /tmp/tsukuba.pfm
  build/bin/stereo eval --data datasets/sample        # same numbers in the table

Needs Debian's python3-numpy and python3-pil.
"""
import sys

import numpy as np
from PIL import Image

SAMPLE = "datasets/sample/tsukuba/"


def read_pfm(path):
    with open(path, "rb") as f:
        if f.readline().strip() != b"Pf":
            sys.exit(f"{path}: not a 1-channel PFM")
        width, height = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    return np.flipud(data.reshape(height, width))  # PFM rows are bottom-to-top


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    estimate = read_pfm(sys.argv[1]).astype(np.float64)
    # Palette PNG: gray value / 16 is the disparity, 0 = unknown (info.txt: scale 16, max 15).
    gt = np.asarray(Image.open(SAMPLE + "groundtruth.png").convert("L")).astype(np.float64) / 16
    nonocc = np.asarray(Image.open(SAMPLE + "nonocc.png").convert("L")) == 255
    known = gt > 0
    invalid = ~np.isfinite(estimate)
    clipped = np.clip(np.where(invalid, 0, estimate), 0, 16)  # Middlebury SDK clips to [0, ndisp]
    for region, mask in (("noc", known & nonocc), ("all", known)):
        err = np.abs(clipped - gt)
        bad = ((err > 2.0) | invalid)[mask].mean() * 100
        valid = mask & ~invalid
        print(f"{region}: pixels {mask.sum()}  bad2.0 {bad:.3f}  avgerr {err[valid].mean():.3f}  "
              f"rms {np.sqrt((err[valid] ** 2).mean()):.3f}  invalid {invalid[mask].mean() * 100:.3f}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Parameters and multiply-accumulates of the official GANet-deep at a given input size, counted
on PyTorch's meta device (shapes only, no arithmetic) with forward hooks: every conv / transposed
conv (out elements x Cin x kernel taps, resp. in elements x Cout x taps), SGA (5 MACs per element
and direction, 4 directions) and LGA (75 MACs per output element and pass).

    /usr/bin/python3 tools/ganet_complexity.py --ganet-git /path/to/GANet/.git [--size 960x576] [--maxdisp 192]
"""
import argparse
import os
import sys

import torch
import torch.nn as nn


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ganet-git", required=True)
    ap.add_argument("--size", default="960x576")
    ap.add_argument("--maxdisp", type=int, default=192)
    args = ap.parse_args()
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import make_ganet_reference as ref
    official = ref.load_official_model(args.ganet_git)
    model = official.GANet(maxdisp=args.maxdisp)
    params = sum(p.numel() for p in model.parameters())
    model = model.to("meta").eval()
    macs = {"conv2d": 0, "conv3d": 0, "sga": 0, "lga": 0}

    def conv_hook(m, inp, out):
        taps = 1
        for k in m.kernel_size:
            taps *= k
        key = "conv3d" if isinstance(m, (nn.Conv3d, nn.ConvTranspose3d)) else "conv2d"
        if isinstance(m, (nn.ConvTranspose2d, nn.ConvTranspose3d)):
            macs[key] += inp[0].numel() * m.out_channels * taps // m.groups
        else:
            macs[key] += out.numel() * (m.in_channels // m.groups) * taps
    for m in model.modules():
        if isinstance(m, (nn.Conv2d, nn.Conv3d, nn.ConvTranspose2d, nn.ConvTranspose3d)):
            m.register_forward_hook(conv_hook)
        if isinstance(m, ref.SGA):
            m.register_forward_hook(lambda m, inp, out: macs.__setitem__("sga", macs["sga"] + 4 * 5 * out.numel()))
        if isinstance(m, ref.LGA2):
            m.register_forward_hook(lambda m, inp, out: macs.__setitem__("lga", macs["lga"] + 2 * 75 * out.numel()))
    w, h = (int(v) for v in args.size.split("x"))
    with torch.no_grad():
        model(torch.empty(1, 3, h, w, device="meta"), torch.empty(1, 3, h, w, device="meta"))
    total = sum(macs.values())
    print(f"GANet-deep {args.size}, maxdisp {args.maxdisp}: {params:,} parameters, {total / 1e9:.1f} GMAC "
          f"(conv3d {macs['conv3d'] / 1e9:.1f}, conv2d {macs['conv2d'] / 1e9:.1f}, SGA {macs['sga'] / 1e9:.2f}, "
          f"LGA {macs['lga'] / 1e9:.2f})")


if __name__ == "__main__":
    main()

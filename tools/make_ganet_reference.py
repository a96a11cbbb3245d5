#!/usr/bin/env python3
"""Writes tests/data/nn/ganet_reference.safetensors: the output of the *official* GANet-deep
forward (feihuzhang/GANet@0d9d94f, models/GANet_deep.py imported from a fetched checkout) on a
real Middlebury crop, for tests/nn/ganet_parity_test.cc.

    /usr/bin/python3 tools/make_ganet_reference.py --ganet-git /path/to/GANet/.git \
        [--data ../shared/data] [--out tests/data/nn/ganet_reference.safetensors]

The official code needs its compiled CUDA ops and SyncBN; this script imports the official model
file unchanged and supplies, under the official import paths, a pure-PyTorch re-implementation of
those pieces written here from the spec (../shared/ganet_reference.md sections 2-4):
SGA (four directions, in-place style recursion with the max term, element-wise max of the
directions), LGA2 (two 5x5x3 passes, centre value for out-of-range neighbours), the cost volume,
the regression, and BatchNorm with the SyncBN eval formula sqrt((rv + rm^2) - rm^2 + eps).

Everything runs in float64 on the CPU (Debian's python3-torch). Weights are not stored: every
parameter is drawn from stereo::nn::Rng (SplitMix64), seeded with the FNV-1a hash of its official
name, U(-b, b) with b = sqrt(6 / (shape[0] * kernel taps)) for convolutions and U(0.8, 1.2) /
U(-0.1, 0.1) for BN weight / bias, rounded to float32; the C++ test draws the same numbers. BN
running statistics come from real activations: one calibration pass sets each BN's statistics
to the (biased) batch statistics of its input on this crop, and they are stored.

Stored: left/right raw crops (F32, 0..255) and their per-image normalisation (F64), every BN
buffer under its official name, and the outputs: eval disparity (disp2), the final cost before
LGA at 1/3 of the planes (every third one, to keep the file small), the three training-mode
disparities, the loss 0.2/0.6/1.0 smooth-L1 against a fixed target, and the gradients of a few
parameters (exact SGA gradient: autograd through the re-implementation).
"""
import argparse
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import types

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from PIL import Image

MAXDISP = 48          # multiple of 12: 17 planes at 1/3
CROP = (96, 144)      # H, W: multiples of 48
CROP_AT = (120, 96)   # (y, x) of the crop's top-left corner in tsukuba (384x288)


# ---- stereo::nn::Rng (SplitMix64) and the name hash -------------------------------------------
def fnv1a64(name):
    h = 0xcbf29ce484222325
    for b in name.encode():
        h ^= b
        h = (h * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def rng_uniform(seed, n, lo, hi):
    with np.errstate(over="ignore"):
        i = np.arange(1, n + 1, dtype=np.uint64)
        z = np.uint64(seed) + i * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    u = (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
    return lo + (hi - lo) * u


def draw_parameter(name, shape):
    n = int(np.prod(shape))
    if name.endswith("weight") and len(shape) >= 2:
        taps = int(np.prod(shape[2:]))
        b = math.sqrt(6.0 / (shape[0] * taps))
        v = rng_uniform(fnv1a64(name), n, -b, b)
    elif name.endswith("weight"):
        v = rng_uniform(fnv1a64(name), n, 0.8, 1.2)
    else:
        v = rng_uniform(fnv1a64(name), n, -0.1, 0.1)
    return torch.from_numpy(v.astype(np.float32).astype(np.float64).reshape(shape))


# ---- The CUDA ops and SyncBN, re-implemented in PyTorch from the spec ---------------------------
def sga_direction(x, k, reverse):
    """Recursion along H (down, or up when reverse): x N,C,D,H,W; k N,C,5,H,W."""
    h = x.shape[3]
    rows = [None] * h
    order = range(h - 1, -1, -1) if reverse else range(h)
    prev = None
    for y in order:
        c = x[:, :, :, y, :]
        w = [k[:, :, i, y, :].unsqueeze(2) for i in range(5)]
        if prev is None:
            t = c * w[0]
            t = t + c * w[1]
            t = t + c * w[2]
            t = t + c * w[3]
            t = t + c * w[4]
        else:
            a_minus = torch.cat([c[:, :, :1], prev[:, :, :-1]], dim=2)
            a_plus = torch.cat([prev[:, :, 1:], c[:, :, -1:]], dim=2)
            # The first argmax (the kernel's strict '<' scan): ties send the gradient there only.
            m = prev.gather(2, prev.argmax(dim=2, keepdim=True))
            t = c * w[0]
            t = t + prev * w[1]
            t = t + a_minus * w[2]
            t = t + a_plus * w[3]
            t = t + m * w[4]
        rows[y] = t
        prev = t
    return torch.stack(rows, dim=3)


def sga(x, k1, k2, k3, k4):
    down = sga_direction(x, k1, False)
    up = sga_direction(x, k2, True)
    xt = x.transpose(3, 4)
    right = sga_direction(xt, k3.transpose(3, 4), False).transpose(3, 4)
    left = sga_direction(xt, k4.transpose(3, 4), True).transpose(3, 4)
    out = down
    for a in (up, right, left):
        out = torch.where(out < a, a, out)  # ties stay with the earlier direction
    return out


def lga(x, g):
    """One LGA pass: x N,D,H,W; g N,75,H,W."""
    n, d, h, w = x.shape
    xp = F.pad(x.unsqueeze(1), (2, 2, 2, 2, 1, 1))[:, 0]
    mp = F.pad(torch.ones_like(x).unsqueeze(1), (2, 2, 2, 2, 1, 1))[:, 0]
    out = torch.zeros_like(x)
    for dd in (-1, 0, 1):
        for i in range(-2, 3):
            for j in range(-2, 3):
                o = 25 * (dd + 1) + 5 * (i + 2) + (j + 2)
                sl = (slice(None), slice(1 + dd, 1 + dd + d), slice(2 + i, 2 + i + h), slice(2 + j, 2 + j + w))
                v = torch.where(mp[sl] > 0, xp[sl], x)
                out = out + g[:, o:o + 1] * v
    return out


class SGA(nn.Module):
    def forward(self, x, k1, k2, k3, k4):
        return sga(x, k1, k2, k3, k4)


class LGA2(nn.Module):
    def __init__(self, radius=2):
        super().__init__()
        assert radius == 2

    def forward(self, x, g):
        return lga(lga(x, g), g)


class Unused(nn.Module):
    def __init__(self, *args, **kwargs):
        super().__init__()

    def forward(self, *args):
        raise RuntimeError("not used by GANet-deep")


class GetCostVolume(nn.Module):
    def __init__(self, maxdisp):
        super().__init__()
        self.maxdisp = maxdisp + 1

    def forward(self, x, y):
        n, c, h, w = x.shape
        cost = x.new_zeros(n, 2 * c, self.maxdisp, h, w)
        for i in range(self.maxdisp):
            if i > 0:
                cost[:, :c, i, :, i:] = x[:, :, :, i:]
                cost[:, c:, i, :, i:] = y[:, :, :, :-i]
            else:
                cost[:, :c, i] = x
                cost[:, c:, i] = y
        return cost


class DisparityRegression(nn.Module):
    def __init__(self, maxdisp):
        super().__init__()
        self.maxdisp = maxdisp + 1

    def forward(self, x):
        disp = torch.arange(self.maxdisp, dtype=x.dtype, device=x.device).reshape(1, self.maxdisp, 1, 1)
        return torch.sum(x * disp, 1)


class GanetBN(nn.modules.batchnorm._BatchNorm):
    """SyncBN on one CPU: batch statistics in training, the kernel's eval formula otherwise;
    with calibrate set, the running statistics become this input's biased batch statistics."""
    calibrate = False

    def forward(self, x):
        dims = [0] + list(range(2, x.dim()))
        shape = [1, -1] + [1] * (x.dim() - 2)
        if self.training and not GanetBN.calibrate:
            mean = x.mean(dim=dims)
            var = x.var(dim=dims, unbiased=False)
            y = (x - mean.reshape(shape)) / torch.sqrt(var.reshape(shape) + self.eps)
        else:
            if GanetBN.calibrate:
                with torch.no_grad():
                    self.running_mean.copy_(x.mean(dim=dims))
                    self.running_var.copy_(x.var(dim=dims, unbiased=False))
            rm, rv = self.running_mean, self.running_var
            std = torch.sqrt((rv + rm * rm) - rm * rm + self.eps)
            y = (x - rm.reshape(shape)) / std.reshape(shape)
        return y * self.weight.reshape(shape) + self.bias.reshape(shape)


class BatchNorm2d(GanetBN):
    pass


class BatchNorm3d(GanetBN):
    pass


def install_stubs():
    def module(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        sys.modules[name] = m
        return m
    for pkg in ("libs", "libs.GANet", "libs.GANet.modules", "libs.sync_bn", "libs.sync_bn.modules"):
        module(pkg, __path__=[])
    module("libs.GANet.modules.GANet", DisparityRegression=DisparityRegression, GetCostVolume=GetCostVolume,
           MyNormalize=Unused, SGA=SGA, LGA=Unused, LGA2=LGA2, LGA3=Unused)
    module("libs.sync_bn.modules.sync_bn", BatchNorm2d=BatchNorm2d, BatchNorm3d=BatchNorm3d)


def load_official_model(git_dir):
    source = subprocess.run(["git", "--git-dir", git_dir, "show", "0d9d94f:models/GANet_deep.py"],
                            check=True, capture_output=True, text=True).stdout
    install_stubs()
    tmp = tempfile.mkdtemp(prefix="ganet_official_")
    os.makedirs(os.path.join(tmp, "models"))
    open(os.path.join(tmp, "models", "__init__.py"), "w").close()
    with open(os.path.join(tmp, "models", "GANet_deep.py"), "w") as f:
        f.write(source)
    sys.path.insert(0, tmp)
    import models.GANet_deep as official  # noqa: E402  (the official file, unchanged)
    return official


# ---- Images ------------------------------------------------------------------------------------
def crop(path):
    img = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)
    y, x = CROP_AT
    return img[y:y + CROP[0], x:x + CROP[1]].transpose(2, 0, 1).copy()  # 3 x H x W, 0..255


def normalise(img):
    out = np.empty_like(img)
    for c in range(3):
        out[c] = (img[c] - img[c].mean()) / img[c].std()
    return out


# ---- safetensors (written by hand; no extra package) -------------------------------------------
def write_safetensors(path, tensors, metadata):
    header, blobs, offset = {"__metadata__": metadata}, [], 0
    for name in sorted(tensors):
        t = tensors[name].detach().contiguous()
        dtype = {torch.float32: "F32", torch.float64: "F64", torch.int64: "I64"}[t.dtype]
        data = t.numpy().tobytes()
        header[name] = {"dtype": dtype, "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for b in blobs:
            f.write(b)
    os.replace(tmp, path)


GRAD_KEYS = ["cost_agg.disp2.conv32x1.weight", "guidance.weight_lg1.1.weight", "cost_agg.sga1.conv_refine.conv.weight",
             "feature.conv_start.0.conv.weight"]


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ganet-git", required=True, help="git dir of a feihuzhang/GANet clone (has commit 0d9d94f)")
    ap.add_argument("--data", default=os.path.join(here, "..", "..", "shared", "data"))
    ap.add_argument("--out", default=os.path.join(here, "..", "tests", "data", "nn", "ganet_reference.safetensors"))
    args = ap.parse_args()

    torch.set_default_dtype(torch.float64)
    torch.set_num_threads(2)
    torch.manual_seed(0)
    official = load_official_model(args.ganet_git)
    model = official.GANet(maxdisp=MAXDISP)
    with torch.no_grad():
        for name, p in model.named_parameters():
            p.copy_(draw_parameter(name, tuple(p.shape)))
    n_params = sum(p.numel() for p in model.parameters())

    scene = os.path.join(args.data, "middlebury2001", "tsukuba")
    raw_l, raw_r = crop(os.path.join(scene, "imL.png")), crop(os.path.join(scene, "imR.png"))
    left = torch.from_numpy(normalise(raw_l)).unsqueeze(0)
    right = torch.from_numpy(normalise(raw_r)).unsqueeze(0)

    # BN statistics from real activations, then the eval forward.
    model.eval()
    with torch.no_grad():
        GanetBN.calibrate = True
        model(left, right)
        GanetBN.calibrate = False
        disp2 = model(left, right)

    # The final cost before LGA: conv32x1 + trilinear of the last SGA block's output.
    cost_holder = {}

    def grab(module, inputs):
        x = inputs[0]
        c = F.interpolate(module.conv32x1(x), [MAXDISP + 1, x.size()[3] * 3, x.size()[4] * 3], mode="trilinear",
                          align_corners=False)
        cost_holder["cost"] = torch.squeeze(c, 1)
    h = model.cost_agg.disp2.register_forward_pre_hook(grab)
    with torch.no_grad():
        model(left, right)
    h.remove()

    # Training mode: batch statistics, three outputs, loss against a fixed target, gradients.
    model.train()
    outs = model(left, right)
    gen = torch.Generator().manual_seed(5)
    target = torch.rand(1, CROP[0], CROP[1], generator=gen) * MAXDISP
    mask = target < MAXDISP
    loss = sum(wt * F.smooth_l1_loss(o[mask], target[mask]) for wt, o in zip((0.2, 0.6, 1.0), outs))
    loss.backward()
    named = dict(model.named_parameters())

    tensors = {
        "left_raw": torch.from_numpy(raw_l).unsqueeze(0).float(),
        "right_raw": torch.from_numpy(raw_r).unsqueeze(0).float(),
        "left": left, "right": right,
        "disp2": disp2,
        "cost_every3": cost_holder["cost"][:, ::3].contiguous(),
        "train.disp0": outs[0].detach(), "train.disp1": outs[1].detach(), "train.disp2": outs[2].detach(),
        "train.target": target, "train.loss": loss.detach().reshape([]),
    }
    for k in GRAD_KEYS:
        tensors["grad." + k] = named[k].grad
    # The unused cost_agg.deconv0b gets no gradient (norm 0).
    grad_norms = torch.stack([named[k].grad.norm() if named[k].grad is not None else torch.zeros(())
                              for k in sorted(named)])
    tensors["grad_norms"] = grad_norms
    for name, b in model.named_buffers():
        if "running" in name:
            tensors["bn." + name] = b
    meta = {"source": "feihuzhang/GANet@0d9d94f models/GANet_deep.py, CUDA ops re-implemented in PyTorch",
            "maxdisp": str(MAXDISP), "crop": "middlebury2001/tsukuba imL/imR rows %d.., cols %d.., %dx%d" %
            (CROP_AT[0], CROP_AT[1], CROP[1], CROP[0]), "parameters": str(n_params),
            "grad_norm_keys": ",".join(sorted(named)), "torch": torch.__version__}
    write_safetensors(args.out, tensors, meta)
    d = disp2.flatten()
    print("wrote %s: %d parameters, disp2 range [%.3f, %.3f], loss %.6f" % (args.out, n_params, d.min(), d.max(),
                                                                           loss.item()))


if __name__ == "__main__":
    main()

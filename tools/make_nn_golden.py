#!/usr/bin/env python3
"""Writes tests/data/nn/golden.safetensors: inputs, outputs and gradients of stereo::nn ops
computed by PyTorch (float64), for tests/nn/golden_test.cc.

Run with the Debian PyTorch:  /usr/bin/python3 tools/make_nn_golden.py
Every case stores "<case>.in<k>" inputs, "<case>.out" and, for differentiable cases, a random
"<case>.probe" with "<case>.grad<k>" = d sum(out * probe) / d in<k>. The op parameters are fixed
here and repeated in golden_test.cc. The safetensors file is written by hand (no extra package).
"""
import json
import os
import struct
import sys

import torch
import torch.nn.functional as F

torch.manual_seed(1234)
torch.set_default_dtype(torch.float64)
CASES = {}


def rnd(*shape, lo=-1.0, hi=1.0):
    return (torch.rand(*shape) * (hi - lo) + lo).requires_grad_(True)


def case(name, fn, inputs, grad=True):
    out = fn(*inputs)
    CASES[name + ".out"] = out.detach()
    for k, x in enumerate(inputs):
        CASES[f"{name}.in{k}"] = x.detach()
    if grad:
        probe = torch.rand(out.shape) * 2 - 1
        CASES[name + ".probe"] = probe
        diff = [x for x in inputs if x.requires_grad]
        grads = torch.autograd.grad((out * probe).sum(), diff, allow_unused=True)
        gi = 0
        for k, x in enumerate(inputs):
            if x.requires_grad:
                g = grads[gi]
                gi += 1
                CASES[f"{name}.grad{k}"] = torch.zeros_like(x) if g is None else g


# GwcNet's volume builders, written the straightforward way (per-disparity slicing).
def concat_volume(l, r, maxdisp):
    b, c, h, w = l.shape
    vol = l.new_zeros(b, 2 * c, maxdisp, h, w)
    for i in range(maxdisp):
        if i > 0:
            vol[:, :c, i, :, i:] = l[:, :, :, i:]
            vol[:, c:, i, :, i:] = r[:, :, :, :-i]
        else:
            vol[:, :c, i] = l
            vol[:, c:, i] = r
    return vol


def gwc_volume(l, r, maxdisp, groups):
    b, c, h, w = l.shape
    cpg = c // groups
    vol = l.new_zeros(b, groups, maxdisp, h, w)
    for i in range(maxdisp):
        if i > 0:
            vol[:, :, i, :, i:] = (l[:, :, :, i:] * r[:, :, :, :-i]).view(b, groups, cpg, h, w - i).mean(2)
        else:
            vol[:, :, i] = (l * r).view(b, groups, cpg, h, w).mean(2)
    return vol


def lsp(x, k, dil):
    f = F.normalize(x, dim=1)
    b, c, h, w = f.shape
    r = k // 2
    pad = F.pad(f, (r * dil, r * dil, r * dil, r * dil))
    outs = []
    for i in range(k):
        for j in range(k):
            if i == r and j == r:
                continue
            nb = pad[:, :, i * dil:i * dil + h, j * dil:j * dil + w]
            outs.append((f * nb).sum(1))
    return torch.stack(outs, 1)


def laplacian_ce(logp, gt, mask, b=2.0):
    d = torch.arange(logp.shape[1], dtype=logp.dtype).view(1, -1, 1, 1)
    q = torch.exp(-(d - gt.unsqueeze(1)).abs() / b)
    q = q / q.sum(1, keepdim=True)
    per_pixel = -(q * logp).sum(1)
    return per_pixel[mask > 0].mean()


def main():
    out_path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "nn", "golden.safetensors")
    case("conv2d", lambda x, w, b: F.conv2d(x, w, b, stride=(2, 1), padding=(1, 2), dilation=(1, 2)),
         [rnd(2, 3, 9, 11), rnd(4, 3, 3, 3), rnd(4)])
    case("conv2d_groups", lambda x, w: F.conv2d(x, w, None, stride=(1, 2), padding=1, groups=2),
         [rnd(1, 4, 7, 8), rnd(6, 2, 3, 3)])
    case("conv3d", lambda x, w, b: F.conv3d(x, w, b, stride=(1, 2, 1), padding=(1, 0, 1), dilation=(2, 1, 1)),
         [rnd(1, 2, 5, 7, 9), rnd(3, 2, 3, 3, 3), rnd(3)])
    case("conv_transpose3d", lambda x, w, b: F.conv_transpose3d(x, w, b, stride=2, padding=1, output_padding=1),
         [rnd(1, 3, 3, 4, 5), rnd(3, 2, 3, 3, 3), rnd(2)])
    # Batch norm in training mode: output, gradients and the updated running statistics.
    rm, rv = torch.rand(3) * 0.2, torch.rand(3) + 0.5
    CASES["batchnorm_train.running_mean_before"] = rm.clone()
    CASES["batchnorm_train.running_var_before"] = rv.clone()
    case("batchnorm_train", lambda x, w, b: F.batch_norm(x, rm, rv, w, b, training=True, momentum=0.1, eps=1e-5),
         [rnd(2, 3, 4, 5, 3, lo=-2, hi=3), rnd(3), rnd(3)])
    CASES["batchnorm_train.running_mean_after"] = rm.clone()
    CASES["batchnorm_train.running_var_after"] = rv.clone()
    rm2, rv2 = torch.rand(3) * 0.2, torch.rand(3) + 0.5
    CASES["batchnorm_eval.running_mean"] = rm2
    CASES["batchnorm_eval.running_var"] = rv2
    case("batchnorm_eval", lambda x, w, b: F.batch_norm(x, rm2, rv2, w, b, training=False, eps=1e-5),
         [rnd(2, 3, 5, 7), rnd(3), rnd(3)])
    case("softmax", lambda x: F.softmax(x, dim=1), [rnd(2, 5, 3, 4, lo=-3, hi=3)])
    case("log_softmax", lambda x: F.log_softmax(x, dim=1), [rnd(2, 5, 3, 4, lo=-3, hi=3)])
    case("leaky_relu_sigmoid", lambda x: torch.sigmoid(F.leaky_relu(x, 0.2)), [rnd(3, 4, 5, lo=-3, hi=3)])
    case("max_pool2d", lambda x: F.max_pool2d(x, 3, 2, 1), [rnd(2, 3, 9, 11)])
    case("upsample_nearest", lambda x: F.interpolate(x, scale_factor=2, mode="nearest"), [rnd(1, 2, 3, 5)])
    for ac in (True, False):
        tag = "ac" if ac else "noac"
        case("bilinear_" + tag, lambda x: F.interpolate(x, size=(11, 6), mode="bilinear", align_corners=ac),
             [rnd(2, 3, 5, 7)])
        case("trilinear_" + tag, lambda x: F.interpolate(x, size=(7, 3, 13), mode="trilinear", align_corners=ac),
             [rnd(1, 2, 3, 5, 7)])
        case("grid_sample_" + tag,
             lambda x, g: F.grid_sample(x, g, mode="bilinear", padding_mode="zeros", align_corners=ac),
             [rnd(2, 3, 5, 7), rnd(2, 4, 6, 2, lo=-1.2, hi=1.2)])
    case("normalize", lambda x: F.normalize(x, dim=1), [rnd(2, 5, 3, 4)])
    case("concat_volume", lambda l, r: concat_volume(l, r, 6), [rnd(2, 3, 4, 9), rnd(2, 3, 4, 9)])
    case("gwc_volume", lambda l, r: gwc_volume(l, r, 6, 2), [rnd(1, 8, 4, 9), rnd(1, 8, 4, 9)])
    for dil in (1, 2, 4, 8):
        case(f"lsp_d{dil}", lambda x: lsp(x, 3, dil), [rnd(1, 4, 11, 13)])
    mask = (torch.rand(2, 4, 5) > 0.3).double()
    target = torch.rand(2, 4, 5) * 6 - 3
    case("smooth_l1", lambda p, t, m: F.smooth_l1_loss(p[m > 0], t[m > 0], reduction="mean"),
         [rnd(2, 4, 5, lo=-3, hi=3), target, mask])
    gt = torch.rand(2, 4, 5) * 8
    case("laplacian_ce", lambda x, g, m: laplacian_ce(F.log_softmax(x, dim=1), g, m),
         [rnd(2, 9, 4, 5, lo=-2, hi=2), gt, mask])
    index = torch.randint(0, 4, (2, 3, 5))
    CASES["gather.index"] = index
    case("gather", lambda x: torch.gather(x, 1, index), [rnd(2, 4, 5)])

    header, blobs, offset = {}, [], 0
    for name in sorted(CASES):
        t = CASES[name].contiguous()
        if t.dtype == torch.int64:
            dtype, data = "I64", t.numpy().astype("<i8").tobytes()
        else:
            dtype, data = "F64", t.double().numpy().astype("<f8").tobytes()
        header[name] = {"dtype": dtype, "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = {"generator": "tools/make_nn_golden.py", "torch": torch.__version__}
    text = json.dumps(header, separators=(",", ":"))
    text += " " * ((8 - (8 + len(text)) % 8) % 8)
    with open(out_path + ".tmp", "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text.encode("utf-8"))
        for b in blobs:
            f.write(b)
    os.replace(out_path + ".tmp", out_path)
    print(f"wrote {out_path}: {len(CASES)} tensors, {offset} data bytes", file=sys.stderr)


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""PyTorch (CPU) counterpart of `stereo bench-nn`: same ops, shapes, timing rule and JSON.

Run with Debian's PyTorch and the OpenMP OpenBLAS:
  LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-openmp /usr/bin/python3 tools/bench_nn_torch.py \
      [--quick] [--runs N] [--threads N] [--json] [--ours build/bin/stereo]

--ours BIN also runs our benchmark, `BIN bench-nn` (same --quick/--runs/--threads, one op at a time,
interleaved with PyTorch's run of the same op) and prints, per op, our time / PyTorch time
ratios (< 1 means we are faster) and both GFLOP/s, in one report.
fwd_ms is the median forward time (fwd_cpu_ms: process CPU time, all threads); bwd_ms the median time of the input + weight (+ bias)
gradients, computed with torch.autograd.grad so both run (as in our backward-data +
backward-weight); dx_ms / dw_ms time the two halves alone (grad of only x, or only w and b; printed
as a split table beside ours with --ours). GFLOP/s and peak_fraction are for the forward pass; the peak is taken from our
binary's FMA micro-benchmark (median over its per-op runs) when --ours is given (PyTorch has
none), else reported as null.
Non-convolution ops (lsp_k3_d*, gwc_volume_g40, concat_volume_c12, trilinear_up4, softmax_d192,
log_softmax_d192, sum_d192, grid_sample_disp, relu_3d, add_3d, mul_bcast_3d) are written the way LaC/GwcNet's
PyTorch code computes them (LSP: F.normalize + shifted products; the volumes: GwcNet's
build_gwc_volume / build_concat_volume loops); their gflops/peak_fraction are 0 and
fwd_gbps/bwd_gbps give the minimal bytes moved per second. --only OP runs one op.
"""
import argparse
import json
import statistics
import subprocess
import sys
import time

import torch
import torch.nn.functional as F


def median_ms(runs, fn):
    """(median wall ms, median process CPU ms) of `runs` calls after a warm-up."""
    fn()  # warm-up: allocations, oneDNN primitive creation
    times, cpu = [], []
    for _ in range(runs):
        cpu_start = time.process_time()
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
        cpu.append((time.process_time() - cpu_start) * 1e3)
    return statistics.median(times), statistics.median(cpu)


def conv_flops(n, k, c_per_group, kernel, out_spatial):
    flops = 2.0 * n * k * c_per_group
    for v in kernel:
        flops *= v
    for v in out_spatial:
        flops *= v
    return flops


def dims(shape):
    return "x".join(str(v) for v in shape)


def bench_op(name, runs, x_shape, w_shape, out_channels, forward, flops_fn, shape_suffix):
    torch.manual_seed(0)
    x = (torch.rand(x_shape) * 2 - 1).requires_grad_(True)
    w = (torch.rand(w_shape) * 2 - 1).requires_grad_(True)
    b = (torch.rand(out_channels) * 2 - 1).requires_grad_(True)
    with torch.no_grad():
        y = forward(x, w, b)
    dy = torch.rand(y.shape) * 2 - 1

    def fwd():
        with torch.no_grad():
            forward(x, w, b)

    def bwd():
        # Time forward + grad() on a fresh graph; bwd_ms = this minus the no-grad forward time.
        out = forward(x, w, b)
        torch.autograd.grad(out, (x, w, b), dy)

    def bwd_only(inputs):
        # One half of the backward: autograd.grad of only these inputs makes the convolution's
        # backward compute only their gradients (its output mask follows the requested edges).
        def run():
            out = forward(x, w, b)
            torch.autograd.grad(out, inputs, dy)
        return run

    fwd_ms, fwd_cpu_ms = median_ms(runs, fwd)
    fwd_bwd_ms, fwd_bwd_cpu_ms = median_ms(runs, bwd)
    dx_ms, dx_cpu_ms = median_ms(runs, bwd_only((x,)))
    dw_ms, dw_cpu_ms = median_ms(runs, bwd_only((w, b)))
    flops = flops_fn(y.shape)
    return {
        "dx_ms": round(max(dx_ms - fwd_ms, 0.0), 3),
        "dw_ms": round(max(dw_ms - fwd_ms, 0.0), 3),
        "dx_cpu_ms": round(max(dx_cpu_ms - fwd_cpu_ms, 0.0), 3),
        "dw_cpu_ms": round(max(dw_cpu_ms - fwd_cpu_ms, 0.0), 3),
        "fwd_cpu_ms": round(fwd_cpu_ms, 3),
        "bwd_cpu_ms": round(max(fwd_bwd_cpu_ms - fwd_cpu_ms, 0.0), 3),
        "name": name,
        "shape": dims(x_shape) + " -> " + dims(tuple(y.shape)) + shape_suffix,
        "fwd_ms": round(fwd_ms, 3),
        "bwd_ms": round(max(fwd_bwd_ms - fwd_ms, 0.0), 3),
        "gflops": round(flops / (fwd_ms * 1e6), 2),
        "bwd_gflops": round(2 * flops / (max(fwd_bwd_ms - fwd_ms, 1e-6) * 1e6), 2),
    }


def bench_generic(name, runs, inputs, forward, shape, grad_inputs=None):
    """A non-convolution op: fwd_ms under no_grad; bwd_ms = (forward + autograd.grad of every input)
    minus the no-grad forward, as for the convolutions. gflops / peak_fraction are 0 (as ours);
    fwd_gbps / bwd_gbps = minimal bytes moved (inputs once + output once; dy + inputs + grads) per s."""
    count = len(inputs) if grad_inputs is None else grad_inputs
    leaves = [t.detach().requires_grad_(i < count) for i, t in enumerate(inputs)]
    grad_leaves = leaves[:count]
    with torch.no_grad():
        y = forward(leaves)
    dy = torch.rand(y.shape) * 2 - 1
    in_bytes = sum(t.numel() * t.element_size() for t in inputs)
    out_bytes = y.numel() * y.element_size()
    del y

    def fwd():
        with torch.no_grad():
            forward(leaves)

    def bwd():
        out = forward(leaves)
        torch.autograd.grad(out, grad_leaves, dy)

    fwd_ms, fwd_cpu_ms = median_ms(runs, fwd)
    fwd_bwd_ms, fwd_bwd_cpu_ms = median_ms(runs, bwd)
    bwd_ms = max(fwd_bwd_ms - fwd_ms, 0.0)
    return {
        "fwd_cpu_ms": round(fwd_cpu_ms, 3),
        "bwd_cpu_ms": round(max(fwd_bwd_cpu_ms - fwd_cpu_ms, 0.0), 3),
        "name": name,
        "shape": shape,
        "fwd_ms": round(fwd_ms, 3),
        "bwd_ms": round(bwd_ms, 3),
        "gflops": 0.0,
        "bwd_gflops": 0.0,
        "fwd_gbps": round((in_bytes + out_bytes) / (fwd_ms * 1e6), 2),
        "bwd_gbps": round((out_bytes + 2 * in_bytes) / (max(bwd_ms, 1e-6) * 1e6), 2),
    }


def lsp(x, dilation):
    """LaC's LSP as PyTorch code would write it: F.normalize over channels, then for each of the
    8 neighbours of the 3x3 window at `dilation` the channel sum of the shifted product (zero
    padding outside the image), stacked in row-major order without the centre."""
    n = F.normalize(x, dim=1)
    h, w = x.shape[2], x.shape[3]
    padded = F.pad(n, (dilation, dilation, dilation, dilation))
    out = []
    for i in range(3):
        for j in range(3):
            if i == 1 and j == 1:
                continue
            shifted = padded[:, :, i * dilation:i * dilation + h, j * dilation:j * dilation + w]
            out.append((n * shifted).sum(1))
    return torch.stack(out, 1)


def gwc_volume(left, right, maxdisp, groups):
    """GwcNet's build_gwc_volume (models/submodule.py)."""
    b, c, h, w = left.shape
    cpg = c // groups
    volume = left.new_zeros([b, groups, maxdisp, h, w])
    for i in range(maxdisp):
        if i > 0:
            volume[:, :, i, :, i:] = (left[:, :, :, i:] * right[:, :, :, :-i]).view(b, groups, cpg, h, w - i).mean(2)
        else:
            volume[:, :, i, :, :] = (left * right).view(b, groups, cpg, h, w).mean(2)
    return volume.contiguous()


def concat_volume(left, right, maxdisp):
    """GwcNet's build_concat_volume."""
    b, c, h, w = left.shape
    volume = left.new_zeros([b, 2 * c, maxdisp, h, w])
    for i in range(maxdisp):
        if i > 0:
            volume[:, :c, i, :, i:] = left[:, :, :, i:]
            volume[:, c:, i, :, i:] = right[:, :, :, :-i]
        else:
            volume[:, :c, i, :, :] = left
            volume[:, c:, i, :, :] = right
    return volume.contiguous()


def other_ops_table(quick, runs):
    """The non-convolution ops, same names/shapes as bench_ops.cc."""
    scale = 4 if quick else 1
    fh, fw, ih, iw, disp = 64 // scale, 128 // scale, 256 // scale, 512 // scale, 48 // scale
    torch.manual_seed(0)

    def rand(shape, lo=-1.0, hi=1.0):
        return torch.rand(shape) * (hi - lo) + lo

    table = []
    for dil in (1, 2, 4, 8):
        name = "lsp_k3_d%d" % dil
        table.append((name, lambda dil=dil, name=name: bench_generic(
            name, runs, [rand((1, 64, fh, fw))], lambda t, dil=dil: lsp(t[0], dil),
            "%s -> %s k3 d%d" % (dims((1, 64, fh, fw)), dims((1, 8, fh, fw)), dil))))
    table.append(("gwc_volume_g40", lambda: bench_generic(
        "gwc_volume_g40", runs, [rand((1, 320, fh, fw)), rand((1, 320, fh, fw))],
        lambda t: gwc_volume(t[0], t[1], disp, 40),
        "2x %s -> %s" % (dims((1, 320, fh, fw)), dims((1, 40, disp, fh, fw))))))
    table.append(("concat_volume_c12", lambda: bench_generic(
        "concat_volume_c12", runs, [rand((1, 12, fh, fw)), rand((1, 12, fh, fw))],
        lambda t: concat_volume(t[0], t[1], disp),
        "2x %s -> %s" % (dims((1, 12, fh, fw)), dims((1, 24, disp, fh, fw))))))
    table.append(("trilinear_up4", lambda: bench_generic(
        "trilinear_up4", runs, [rand((1, 1, disp, fh, fw))],
        lambda t: F.interpolate(t[0], size=(4 * disp, ih, iw), mode="trilinear", align_corners=False),
        "%s -> %s align_corners=0" % (dims((1, 1, disp, fh, fw)), dims((1, 1, 4 * disp, ih, iw))))))
    table.append(("softmax_d192", lambda: bench_generic(
        "softmax_d192", runs, [rand((1, 4 * disp, ih, iw), -5, 5)], lambda t: F.softmax(t[0], dim=1),
        "%s dim 1" % dims((1, 4 * disp, ih, iw)))))
    table.append(("log_softmax_d192", lambda: bench_generic(
        "log_softmax_d192", runs, [rand((1, 4 * disp, ih, iw), -5, 5)], lambda t: F.log_softmax(t[0], dim=1),
        "%s dim 1" % dims((1, 4 * disp, ih, iw)))))
    table.append(("sum_d192", lambda: bench_generic(
        "sum_d192", runs, [rand((1, 4 * disp, ih, iw))], lambda t: t[0].sum(1),
        "%s dim 1" % dims((1, 4 * disp, ih, iw)))))
    def disparity_grid():
        """Each pixel's own position (2 samples per pixel) plus a uniform +-3 px offset, as LaC's
        refinement samples the disparity at learned offsets (align_corners=True coordinates)."""
        ys = torch.arange(ih, dtype=torch.float32).view(ih, 1).expand(ih, 2 * iw)
        xs = (torch.arange(2 * iw) // 2).to(torch.float32).view(1, 2 * iw).expand(ih, 2 * iw)
        sx = xs + rand((ih, 2 * iw), -3, 3)
        sy = ys + rand((ih, 2 * iw), -3, 3)
        return torch.stack([sx / (iw - 1) * 2 - 1, sy / (ih - 1) * 2 - 1], -1).unsqueeze(0).contiguous()

    table.append(("grid_sample_disp", lambda: bench_generic(
        "grid_sample_disp", runs, [rand((1, 1, ih, iw), 0, 48), disparity_grid()],
        lambda t: F.grid_sample(t[0], t[1], mode="bilinear", padding_mode="zeros", align_corners=True),
        "%s grid %s (own pixel +-3 px) align_corners=1" % (dims((1, 1, ih, iw)), dims((1, ih, 2 * iw, 2))))))
    act = (1, 32, disp, fh, fw)
    table.append(("relu_3d", lambda: bench_generic(
        "relu_3d", runs, [rand(act)], lambda t: F.relu(t[0]), dims(act))))
    table.append(("sigmoid_3d", lambda: bench_generic(
        "sigmoid_3d", runs, [rand(act, -6, 6)], lambda t: torch.sigmoid(t[0]), dims(act))))
    table.append(("add_3d", lambda: bench_generic(
        "add_3d", runs, [rand(act), rand(act)], lambda t: t[0] + t[1], "2x " + dims(act))))
    table.append(("mul_bcast_3d", lambda: bench_generic(
        "mul_bcast_3d", runs, [rand(act), rand((1, 32, 1, 1, 1))], lambda t: t[0] * t[1],
        "%s * %s" % (dims(act), dims((1, 32, 1, 1, 1))))))
    running_mean, running_var = torch.zeros(32), torch.ones(32)
    table.append(("batchnorm3d_train", lambda: bench_generic(
        "batchnorm3d_train", runs, [rand(act), rand((32,), 0.5, 1.5), rand((32,))],
        lambda t: F.batch_norm(t[0], running_mean, running_var, t[1], t[2], training=True, momentum=0.1, eps=1e-5),
        dims(act) + " affine, batch statistics")))
    table.append(("concat_features", lambda: bench_generic(
        "concat_features", runs, [rand((1, 64, fh, fw)), rand((1, 128, fh, fw)), rand((1, 128, fh, fw))],
        lambda t: torch.cat(t, 1), "%s + 2x %s dim 1" % (dims((1, 64, fh, fw)), dims((1, 128, fh, fw))))))
    table.append(("l2norm_features", lambda: bench_generic(
        "l2norm_features", runs, [rand((1, 64, fh, fw))], lambda t: F.normalize(t[0], dim=1, eps=1e-12),
        dims((1, 64, fh, fw)) + " over channels")))
    table.append(("bilinear_up4", lambda: bench_generic(
        "bilinear_up4", runs, [rand((1, 8, fh, fw))],
        lambda t: F.interpolate(t[0], size=(ih, iw), mode="bilinear", align_corners=False),
        "%s -> %s align_corners=0" % (dims((1, 8, fh, fw)), dims((1, 8, ih, iw))))))
    # GwcNet's loss: smooth-L1 over the pixels with 0 < gt < maxdisp (boolean-mask indexing).
    gt = rand((1, ih, iw), -20, 4 * disp + 20)
    mask = (gt > 0) & (gt < 4 * disp)
    table.append(("smooth_l1_masked", lambda: bench_generic(
        "smooth_l1_masked", runs, [rand((1, ih, iw), 0, 4 * disp), gt],
        lambda t: F.smooth_l1_loss(t[0][mask], t[1][mask], reduction="mean"),
        "%s mask 0<gt<%d" % (dims((1, ih, iw)), 4 * disp), grad_inputs=1)))

    def laplacian_ce(t):
        d = torch.arange(4 * disp, dtype=torch.float32).view(1, -1, 1, 1)
        q = F.softmax(-(d - t[1].unsqueeze(1)).abs() / 2.0, dim=1)
        return -(q * t[0]).sum(1)[mask].mean()
    table.append(("laplacian_ce_d192", lambda: bench_generic(
        "laplacian_ce_d192", runs, [F.log_softmax(rand((1, 4 * disp, ih, iw), -5, 5), 1), gt], laplacian_ce,
        "%s log-probabilities, b=2" % dims((1, 4 * disp, ih, iw)), grad_inputs=1)))
    return table


def op_table(quick, runs):
    """(name, thunk) per op; each thunk benchmarks that op and returns its result dict."""
    scale = 4 if quick else 1
    d, h, w = 48 // scale, 64 // scale, 128 // scale
    table = []
    for c_in, c_out, stride, name in [(64, 32, 1, "conv3d_3x3x3_64to32"), (32, 32, 1, "conv3d_3x3x3_32to32"),
                                      (32, 64, 2, "conv3d_3x3x3_32to64_s2")]:
        table.append((name, lambda c_in=c_in, c_out=c_out, stride=stride, name=name: bench_op(
            name, runs, (1, c_in, d, h, w), (c_out, c_in, 3, 3, 3), c_out,
            lambda x, wt, b: F.conv3d(x, wt, b, stride=stride, padding=1),
            lambda y_shape: conv_flops(1, y_shape[1], c_in, (3, 3, 3), y_shape[2:]),
            " k3x3x3 s%d p1" % stride)))
    # Transposed: input 64 x (d/2, h/2, w/2), weight c_in x c_out x 3x3x3; flops of the adjoint conv.
    table.append(("convtranspose3d_3x3x3_64to32_s2", lambda: bench_op(
        "convtranspose3d_3x3x3_64to32_s2", runs, (1, 64, d // 2, h // 2, w // 2), (64, 32, 3, 3, 3), 32,
        lambda x, wt, b: F.conv_transpose3d(x, wt, b, stride=2, padding=1, output_padding=1),
        lambda y_shape: conv_flops(1, 64, 32, (3, 3, 3), (d // 2, h // 2, w // 2)),
        " k3x3x3 s2 p1 op1")))
    table.append(("conv2d_3x3_32to32", lambda: bench_op(
        "conv2d_3x3_32to32", runs, (1, 32, 128 // scale, 256 // scale), (32, 32, 3, 3), 32,
        lambda x, wt, b: F.conv2d(x, wt, b, padding=1),
        lambda y_shape: conv_flops(1, 32, 32, (3, 3), y_shape[2:]),
        " k3x3 s1 p1")))
    # The 2-D backbone of LaC-GwcNet at 256x512 (as bench_nn.cc): firstconv, layer2/3/4, lastconv.
    for name, c, h, w, k, stride, dil in (("conv2d_3x3_3to32_s2", 3, 256, 512, 32, 2, 1),
                                          ("conv2d_3x3_64to64_q", 64, 64, 128, 64, 1, 1),
                                          ("conv2d_3x3_128to128_d2_q", 128, 64, 128, 128, 1, 2),
                                          ("conv2d_3x3_368to128_q", 368, 64, 128, 128, 1, 1)):
        table.append((name, (lambda name, c, h, w, k, stride, dil: lambda: bench_op(
            name, runs, (1, c, h // scale, w // scale), (k, c, 3, 3), k,
            lambda x, wt, b: F.conv2d(x, wt, b, stride=stride, padding=dil, dilation=dil),
            lambda y_shape: conv_flops(1, c, k, (3, 3), y_shape[2:]),
            " k3x3 s%d p%d d%d" % (stride, dil, dil)))(name, c, h, w, k, stride, dil)))
    return table + other_ops_table(quick, runs)


def run_ours(binary, args, only=None):
    cmd = [binary, "bench-nn", "--json", "--runs", str(args.runs), "--threads", str(args.threads)]
    if args.quick:
        cmd.append("--quick")
    if only:
        cmd += ["--only", only]
    return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shapes divided by 4 per spatial dim")
    parser.add_argument("--runs", type=int, default=3, help="timed runs per pass (median)")
    parser.add_argument("--threads", type=int, default=2, help="torch.set_num_threads")
    parser.add_argument("--json", action="store_true", help="print JSON only")
    parser.add_argument("--ours", metavar="BIN", help="our stereo CLI: also run `stereo bench-nn` and print ratios")
    parser.add_argument("--only", metavar="OP", help="run only the op of this name")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    # With --ours, each op runs ours then PyTorch back to back, so that both see the same machine
    # load (on a shared machine the load drifts over a whole run); our peak is measured per op too.
    ops, ours_ops, peaks = [], [], []
    for name, thunk in op_table(args.quick, args.runs):
        if args.only and name != args.only:
            continue
        if args.ours:
            mine = run_ours(args.ours, args, only=name)
            ours_ops += mine["ops"]
            peaks.append(mine["peak_gflops"])
        ops.append(thunk())
    peak = statistics.median(peaks) if peaks else None
    for op in ops:
        op["peak_fraction"] = round(op["gflops"] / peak, 4) if peak and op["gflops"] else (0.0 if peak else None)
    result = {"peak_gflops": peak, "threads": args.threads, "torch": torch.__version__,
              "mkldnn": torch.backends.mkldnn.is_available(), "ops": ops}
    if args.ours:
        by_name = {op["name"]: op for op in ours_ops}
        result["ours"] = {"peak_gflops_per_op": peaks, "ops": ours_ops}
        result["ratios"] = [{
            "name": op["name"],
            "fwd_ratio": round(by_name[op["name"]]["fwd_ms"] / op["fwd_ms"], 3),
            "bwd_ratio": round(by_name[op["name"]]["bwd_ms"] / op["bwd_ms"], 3) if op["bwd_ms"] > 0 else None,
            "fwd_cpu_ratio": round(by_name[op["name"]]["fwd_cpu_ms"] / op["fwd_cpu_ms"], 3),
            "bwd_cpu_ratio": (round(by_name[op["name"]]["bwd_cpu_ms"] / op["bwd_cpu_ms"], 3)
                              if op["bwd_cpu_ms"] > 0 else None),
        } for op in ops]
    ours = args.ours

    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    print("torch %s (mkldnn=%s), %d threads; peak %s GFLOP/s" % (
        torch.__version__, result["mkldnn"], args.threads, "%.1f" % peak if peak else "n/a"))
    header = "%-34s %10s %10s %9s" % ("op", "fwd ms", "bwd ms", "fwd GF/s")
    if ours:
        header += " %10s %10s %9s %9s %9s %9s %9s" % ("ours fwd", "ours bwd", "ours GF/s", "fwd ratio",
                                                       "bwd ratio", "fwd cpu r", "bwd cpu r")
    print(header)
    for i, op in enumerate(ops):
        line = "%-34s %10.2f %10.2f %9.1f" % (op["name"], op["fwd_ms"], op["bwd_ms"], op["gflops"])
        if ours:
            mine = by_name[op["name"]]
            ratio = result["ratios"][i]
            line += " %10.2f %10.2f %9.1f %9.2f %9s %9.2f %9s" % (
                mine["fwd_ms"], mine["bwd_ms"], mine["gflops"], ratio["fwd_ratio"],
                "%.2f" % ratio["bwd_ratio"] if ratio["bwd_ratio"] is not None else "n/a",
                ratio["fwd_cpu_ratio"],
                "%.2f" % ratio["bwd_cpu_ratio"] if ratio["bwd_cpu_ratio"] is not None else "n/a")
        print(line)
    if ours:
        print("ratio = our time / PyTorch time (< 1: we are faster); cpu r = same with process CPU time")
        split = [op for op in ops if "dx_ms" in op and by_name[op["name"]].get("dx_ms")]
        if split:
            print("backward split (each half timed alone; PyTorch: forward + grad of only x, or only w and b,"
                  " minus the forward)")
            print("%-34s %9s %9s %9s %9s %9s %9s %9s %9s" % ("op", "dx ms", "ours dx", "dx ratio", "dx cpu r",
                                                             "dw ms", "ours dw", "dw ratio", "dw cpu r"))
            for op in split:
                mine = by_name[op["name"]]
                def r(a, b):
                    return "%.2f" % (a / b) if b > 0 else "n/a"
                print("%-34s %9.2f %9.2f %9s %9s %9.2f %9.2f %9s %9s" % (
                    op["name"], op["dx_ms"], mine["dx_ms"], r(mine["dx_ms"], op["dx_ms"]),
                    r(mine["dx_cpu_ms"], op["dx_cpu_ms"]), op["dw_ms"], mine["dw_ms"], r(mine["dw_ms"], op["dw_ms"]),
                    r(mine["dw_cpu_ms"], op["dw_cpu_ms"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())

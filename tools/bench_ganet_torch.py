#!/usr/bin/env python3
"""GANet-deep: our engine (build/bin/stereo_bench_ganet) next to the official model in Debian's
PyTorch (models/GANet_deep.py from a fetched feihuzhang/GANet checkout, its CUDA ops replaced by
the PyTorch re-implementation of tools/make_ganet_reference.py), float32 on the CPU, in the same
run: inference and training-iteration median wall and process CPU time and peak RSS, with the ratios.

    /usr/bin/python3 tools/bench_ganet_torch.py --ganet-git /path/to/GANet/.git \
        --ours build/bin/stereo_bench_ganet [--size 528x240] [--train] [--runs 3] [--threads 2]
    /usr/bin/python3 tools/bench_ganet_torch.py --ganet-git /path/to/GANet/.git \
        --ours build/bin/stereo --model lac_ganet [--size 528x240] [--train]

With --ours pointing at the `stereo` CLI, our side is `stereo bench-nn --model MODEL(maxdisp=..)`
(MODEL ganet_deep or lac_ganet; one warm-up run; no CPU time of its own, so the process CPU time of
the whole child is shown); the PyTorch side is always the official GANet-deep (no LaC + GANet
exists in PyTorch).

Each side runs in its own process (so peak RSS is per side); the two alternate, ours first.
Ratio = ours / PyTorch (below 1 = we are faster / smaller).
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time


def torch_side(args):
    import torch
    import torch.nn.functional as F
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import make_ganet_reference as ref
    torch.set_num_threads(args.threads)
    official = ref.load_official_model(args.ganet_git)
    model = official.GANet(maxdisp=args.maxdisp)
    w, h = (int(v) for v in args.size.split("x"))
    gen = torch.Generator().manual_seed(1)
    left, right = torch.randn(1, 3, h, w, generator=gen), torch.randn(1, 3, h, w, generator=gen)
    gt = torch.rand(1, h, w, generator=gen) * (args.maxdisp - 1)
    times, cpu = [], []
    if args.train:
        model.train()
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        for r in range(args.warmup + args.runs):
            t0, c0 = time.perf_counter(), time.process_time()
            opt.zero_grad()
            outs = model(left, right)
            mask = gt < args.maxdisp
            loss = sum(wt * F.smooth_l1_loss(o[mask], gt[mask]) for wt, o in zip((0.2, 0.6, 1.0), outs))
            loss.backward()
            opt.step()
            if r >= args.warmup:
                times.append((time.perf_counter() - t0) * 1e3)
                cpu.append((time.process_time() - c0) * 1e3)
    else:
        model.eval()
        with torch.no_grad():
            for r in range(args.warmup + args.runs):
                t0, c0 = time.perf_counter(), time.process_time()
                model(left, right)
                if r >= args.warmup:
                    times.append((time.perf_counter() - t0) * 1e3)
                    cpu.append((time.process_time() - c0) * 1e3)
    times.sort()
    cpu.sort()
    print(json.dumps({"median_ms": times[len(times) // 2], "min_ms": times[0], "max_ms": times[-1],
                      "cpu_ms": cpu[len(cpu) // 2],
                      "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                      "torch": torch.__version__}))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ganet-git", required=True)
    ap.add_argument("--ours", default="build/bin/stereo_bench_ganet")
    ap.add_argument("--size", default="528x240")
    ap.add_argument("--maxdisp", type=int, default=192)
    ap.add_argument("--train", action="store_true")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1, help="untimed runs first")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--model", default="ganet_deep", help="our network when --ours is the stereo CLI")
    ap.add_argument("--torch-side", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.torch_side:
        torch_side(args)
        return
    common = ["--size", args.size, "--maxdisp", str(args.maxdisp), "--runs", str(args.runs), "--warmup",
              str(args.warmup)]
    if args.train:
        common.append("--train")
    if os.path.basename(args.ours) == "stereo":
        cmd = [args.ours, "bench-nn", "--model", f"{args.model}(maxdisp={args.maxdisp})", "--json", "--threads",
               str(args.threads), "--size", args.size, "--runs", str(args.runs)] + (["--train"] if args.train else [])
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        ours = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu_ms = ((after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)) * 1e3
        ours.update(max_ms=ours["median_ms"], cpu_ms=cpu_ms, peak_rss_mib=ours["peak_rss_mb"])
    else:
        ours = json.loads(subprocess.run([args.ours, "--json", "--threads", str(args.threads)] + common, check=True,
                                         capture_output=True, text=True).stdout)
    theirs = json.loads(subprocess.run([sys.executable, os.path.abspath(__file__), "--torch-side", "--ganet-git",
                                        args.ganet_git, "--threads", str(args.threads)] + common, check=True,
                                       capture_output=True, text=True).stdout.strip().splitlines()[-1])
    mode = "training iteration" if args.train else "inference"
    ours_name = args.model if os.path.basename(args.ours) == "stereo" else "ganet_deep"
    print(f"ours: {ours_name}, PyTorch: GANet-deep; {args.size}, maxdisp {args.maxdisp}, {mode}, "
          f"{args.threads} threads, median of {args.runs}")
    print(f"{'':10s} {'median ms':>10s} {'min..max ms':>18s} {'CPU ms':>10s} {'peak RSS MiB':>13s}")
    for name, r in (("ours", ours), ("PyTorch", theirs)):
        print(f"{name:10s} {r['median_ms']:10.1f} {r['min_ms']:8.1f}..{r['max_ms']:<8.1f} {r['cpu_ms']:10.1f} "
              f"{r['peak_rss_mib']:13.0f}")
    print(f"ratio ours/PyTorch: wall {ours['median_ms'] / theirs['median_ms']:.2f}, "
          f"CPU {ours['cpu_ms'] / theirs['cpu_ms']:.2f}, "
          f"peak RSS {ours['peak_rss_mib'] / theirs['peak_rss_mib']:.2f}  (PyTorch {theirs['torch']})")


if __name__ == "__main__":
    main()

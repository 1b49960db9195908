"""Would bfloat16 speed up lock-step DDPG on this machine?  fp32 vs bf16, side by side.

A profile of one lock-step episode puts the stacked matmuls and their backward
at about two thirds of the time, so the cheapest way to train faster would be
lower-precision kernels.  This measures, in one run and interleaved, one
forward + backward pass of the K-stacked networks of the paper's size (actor
200-100, critic 200-100 / 100, minibatch ``--batch``) in three ways:

* ``fp32``: float32 weights and activations (what the trainer does);
* ``autocast_bf16``: float32 master weights under
  ``torch.autocast("cpu", dtype=torch.bfloat16)`` (the mixed-precision recipe);
* ``bf16``: weights and activations stored in bfloat16 (an upper bound on what
  bf16 kernels can give, without the casts).

Each is timed ``--repeats`` times; the JSON gives the medians and the ratios to
fp32 measured in the same run, and what the CPU and torch report (torch's
vector ISA, whether the CPU advertises AMX / AVX-512 BF16).

Usage::

    python benchmarks/bench_bf16.py [--threads 1] [--out benchmarks/results/bench_bf16.json]
"""

import argparse
import json
import os
import platform
import time

import numpy as np
import torch

SHAPES = {"actor": [(3, 200), (200, 100), (100, 1)],
          "critic": [(4, 200), (200, 100), (100, 1)]}
"""Layer shapes (in, out) of one agent's networks (observation cos, sin, omega)."""


def _cpu_flags():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return {k: k in flags for k in ("avx512f", "avx512_bf16", "amx_bf16",
                                                    "amx_tile")}
    except OSError:
        pass
    return {}


def _networks(K, batch, dtype, seed=0):
    g = torch.Generator().manual_seed(seed)
    nets = {}
    for name, layers in SHAPES.items():
        ws = [(torch.randn(K, i, o, generator=g) / np.sqrt(i)).to(dtype).requires_grad_()
              for i, o in layers]
        x = torch.randn(K, batch, layers[0][0], generator=g).to(dtype)
        nets[name] = (ws, x)
    return nets


def _pass(nets, autocast):
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
        loss = 0.0
        for ws, x in nets.values():
            h = x
            for j, w in enumerate(ws):
                h = torch.bmm(h, w)
                if j < len(ws) - 1:
                    h = torch.relu(h)
            loss = loss + h.float().square().mean()
    loss.backward()
    for ws, _ in nets.values():
        for w in ws:
            w.grad = None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--agents", type=int, default=10)
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--passes", type=int, default=50, help="passes per timing")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    variants = {"fp32": (torch.float32, False), "autocast_bf16": (torch.float32, True),
                "bf16": (torch.bfloat16, False)}
    nets = {k: _networks(args.agents, args.batch, dt) for k, (dt, _) in variants.items()}
    for k, (_, ac) in variants.items():                      # warm-up
        _pass(nets[k], ac)
    times = {k: [] for k in variants}
    for _ in range(args.repeats):                            # interleaved, side by side
        for k, (_, ac) in variants.items():
            t0 = time.perf_counter()
            for _ in range(args.passes):
                _pass(nets[k], ac)
            times[k].append((time.perf_counter() - t0) / args.passes * 1e3)
    med = {k: float(np.median(v)) for k, v in times.items()}
    res = {"agents": args.agents, "batch_size": args.batch, "threads": args.threads,
           "repeats": args.repeats, "passes": args.passes,
           "torch": torch.__version__, "cpu_capability": torch.backends.cpu.get_cpu_capability(),
           "cpu": platform.processor() or platform.machine(), "cpu_flags": _cpu_flags(),
           "median_ms": med, "ratio_to_fp32": {k: med[k] / med["fp32"] for k in med},
           "times_ms": times}
    for k in variants:
        print(f"{k:14s} {med[k]:8.3f} ms per forward+backward   x{med[k] / med['fp32']:.2f} "
              f"of fp32")
    print("torch CPU capability:", res["cpu_capability"], " flags:", res["cpu_flags"])
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            json.dump(res, f, indent=1)
    return res


if __name__ == "__main__":
    main()

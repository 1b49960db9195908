"""Benchmark: the FERL closed loop, 1600 pendulums x 400 steps x K MLP policies.

Policies of the paper's size (obs 3 -> 200 -> 100 -> 1, ReLU, tanh output) with
random weights; fusion "fcm" with the agreement rule on.  Measured side by side
in one run (median of ``--repeat``):

* ``limit``: plain float32 matmuls of the same shapes (the policies' layers,
  preallocated outputs, no bias/activation), i.e. the practical limit;
* ``bank``: ``PolicyBank.act`` alone, 400 calls;
* ``closed_loop``: ``fc.rollout(plant, ensemble, ...)``, the whole loop
  (observation, K policies, memberships, agreement, fusion, plant step);
* ``rollout_overhead``: the same rollout with a trivial controller;
* ``naive_loop``: one ``MLPPolicy.act`` per policy in a Python loop (K = 10);
* ``python_control``: ``ct.input_output_response`` of the interconnected
  blocks for a few plants, extrapolated to 1600.

    python benchmarks/bench_ensemble.py --out benchmarks/results/bench_ensemble.json
"""

import argparse
import json
import os
import platform
import time

import control as ct
import numpy as np
import torch

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

SIZES = (3, 200, 100, 1)


def _median(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), [round(t, 4) for t in times]


def _bank(k, seed=0, u_max=50.0):
    rng = np.random.default_rng(seed)
    pols = []
    for _ in range(k):
        Ws = [rng.normal(0, 1 / np.sqrt(a), (b, a)) for a, b in zip(SIZES[:-1], SIZES[1:])]
        bs = [rng.normal(0, 0.1, b) for b in SIZES[1:]]
        pols.append(fc.MLPPolicy(Ws, bs, u_max=u_max))
    return fc.PolicyBank(pols)


def _flops_per_step(k, n):
    return 2.0 * k * n * sum(a * b for a, b in zip(SIZES[:-1], SIZES[1:]))


def _limit(k, n, steps):
    """Plain float32 matmuls of the policies' shapes, outputs preallocated."""
    w0, o, c0 = torch.randn(k * SIZES[1], SIZES[0]), torch.randn(SIZES[0], n), \
        torch.empty(k * SIZES[1], n)
    mats = [(torch.randn(k, b, a), torch.randn(k, a, n), torch.empty(k, b, n))
            for a, b in zip(SIZES[1:-1], SIZES[2:])]

    def run():
        with torch.inference_mode():
            for _ in range(steps):
                torch.mm(w0, o, out=c0)
                for w, h, c in mats:
                    torch.bmm(w, h, out=c)
    return run


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="benchmarks/results/bench_ensemble.json")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--clusters", type=int, nargs="+", default=[10, 30])
    ap.add_argument("--pc-plants", type=int, default=2, help="plants for python-control")
    ap.add_argument("--pc-steps", type=int, default=100,
                    help="steps per python-control run (extrapolated to --steps)")
    ap.add_argument("--naive-steps", type=int, default=40,
                    help="steps of the naive per-policy loop (extrapolated to --steps)")
    ap.add_argument("--agreement-tol", type=float, default=0.2,
                    help="agreement tolerance as a fraction of the action range")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    plant = pendulum.plant(u_max=50.0)
    space = plant.default_space
    psi = space.grid(40)
    n, steps = psi.shape[0], args.steps
    x0 = np.tile([np.pi, 0.0], (n, 1))
    out = {"machine": platform.platform(), "processor": platform.processor(),
           "cpu_count": os.cpu_count(), "torch": torch.__version__,
           "torch_threads": torch.get_num_threads(), "loadavg_start": os.getloadavg(),
           "n_plants": n, "steps": steps, "policy_sizes": SIZES,
           "fusion": "fcm", "agreement_tol_range_fraction": args.agreement_tol, "K": {}}

    med, times = _median(lambda: fc.rollout(plant, lambda x, p: np.zeros((len(x), 1)), psi,
                                            x0, steps), args.repeat)
    out["rollout_overhead_s"] = {"median_s": med, "times_s": times}

    for k in args.clusters:
        res = _bench_k(k, args, plant, psi, x0)
        out["K"][str(k)] = res
        print(f"K={k}: limit {res['limit']['median_s']:.2f} s "
              f"({res['limit']['gflops']:.0f} GFLOP/s), bank {res['bank']['median_s']:.2f} s, "
              f"closed loop {res['closed_loop']['median_s']:.2f} s "
              f"({res['closed_loop']['gflops']:.0f} GFLOP/s, "
              f"{res['closed_loop']['ratio_to_limit']:.2f}x limit)", flush=True)
    out["loadavg_end"] = os.getloadavg()
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps({k: v for k, v in out.items() if k != "K"}))


def _bench_k(k, args, plant, psi, x0):
    """All measurements for K policies."""
    space, n, steps = plant.default_space, psi.shape[0], args.steps
    res = {}
    gflop = _flops_per_step(k, n) * steps / 1e9
    res["gflop_total"] = gflop
    part = fc.fcm(psi, k, space=space, seed=0, n_init=2)
    bank = _bank(k)
    ens = fc.FuzzyEnsemble(bank, part, fusion="fcm", agreement_tol=args.agreement_tol,
                           agreement_units="range")

    lim = _limit(k, n, steps)
    lim()
    med, times = _median(lim, args.repeat)
    res["limit"] = {"median_s": med, "gflops": gflop / med, "times_s": times}

    xs = np.random.default_rng(0).uniform(-np.pi, np.pi, (n, 2))

    def bank_only():
        for _ in range(steps):
            bank.act(xs)
    bank_only()
    med, times = _median(bank_only, args.repeat)
    res["bank"] = {"median_s": med, "gflops": gflop / med, "times_s": times}

    def closed():
        return fc.rollout(plant, ens, psi, x0, steps)
    closed()
    med, times = _median(closed, args.repeat)
    res["closed_loop"] = {"median_s": med, "gflops": gflop / med, "times_s": times,
                          "ratio_to_limit": med / res["limit"]["median_s"]}

    if k == min(args.clusters):
        pols = list(bank)

        def naive():
            for _ in range(args.naive_steps):
                np.stack([p.act(xs) for p in pols])
        med, times = _median(naive, 1)
        med *= steps / args.naive_steps
        res["naive_loop"] = {"median_s": med, "gflops": gflop / med, "times_s": times,
                             "measured_steps": args.naive_steps, "extrapolated_to": steps}

        ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
        loop = ct.interconnect([plant.to_iosys(), ctrl], inputs=[], outputs=["theta"])
        T = np.arange(args.pc_steps + 1) * plant.dt
        t0 = time.perf_counter()
        for i in range(args.pc_plants):
            ct.input_output_response(loop, T, 0, x0[i],
                                     params=dict(zip(plant.param_names, psi[i])))
        per = (time.perf_counter() - t0) / args.pc_plants * steps / args.pc_steps
        res["python_control"] = {"plants": args.pc_plants, "steps_measured": args.pc_steps,
                                 "s_per_plant_400_steps": per, "extrapolated_1600_s": per * n}
    return res


if __name__ == "__main__":
    main()

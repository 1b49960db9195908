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
* ``naive_bmm``: the same stacked weights evaluated plainly (row layout,
  ``baddbmm`` bias adds, new tensors every step), for comparison;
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


def _naive_bmm(bank, xs, steps):
    """Stacked weights but a plain implementation: row layout, bias adds, allocations."""
    Ws = [torch.stack([p.weights[i].T for p in bank]) for i in range(len(SIZES) - 1)]
    bs = [torch.stack([p.biases[i] for p in bank])[:, None, :] for i in range(len(SIZES) - 1)]
    k = len(bank)

    def run():
        with torch.inference_mode():
            for _ in range(steps):
                obs = torch.tensor(fc.policy.observe("pendulum_cos_sin", xs),
                                   dtype=torch.float32)
                h = obs.expand(k, *obs.shape)
                for i, (W, b) in enumerate(zip(Ws, bs)):
                    h = torch.baddbmm(b, h, W)
                    h = torch.relu(h) if i < len(Ws) - 1 else 50.0 * torch.tanh(h)
                h.double().numpy()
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
        lim, bank, cl = res["limit"], res["bank"], res["closed_loop"]
        print(f"K={k} (best of {args.repeat}): limit {lim['best_s']:.2f} s "
              f"({lim['gflops_best']:.0f} GFLOP/s), bank {bank['best_s']:.2f} s "
              f"({bank['ratio_to_limit_best']:.2f}x), closed loop {cl['best_s']:.2f} s "
              f"({cl['gflops_best']:.0f} GFLOP/s, {cl['ratio_to_limit_best']:.2f}x limit)",
              flush=True)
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
    xs = np.random.default_rng(0).uniform(-np.pi, np.pi, (n, 2))

    def bank_only():
        for _ in range(steps):
            bank.act(xs)

    def closed():
        return fc.rollout(plant, ens, psi, x0, steps)

    # interleaved rounds, so the three see the same load on a shared machine
    runs = {"limit": lim, "bank": bank_only, "closed_loop": closed,
            "naive_bmm": _naive_bmm(bank, xs, steps)}
    times = {name: [] for name in runs}
    for fn in runs.values():
        fn()                                            # warm-up
    for _ in range(args.repeat):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    for name, ts in times.items():
        best, med = float(np.min(ts)), float(np.median(ts))
        res[name] = {"best_s": best, "median_s": med, "gflops_best": gflop / best,
                     "times_s": [round(t, 4) for t in ts]}
    for name in ("bank", "closed_loop", "naive_bmm"):
        res[name]["ratio_to_limit_best"] = res[name]["best_s"] / res["limit"]["best_s"]
        res[name]["ratio_to_limit_median"] = res[name]["median_s"] / res["limit"]["median_s"]

    if k == min(args.clusters):
        pols = list(bank)

        def naive():
            for _ in range(args.naive_steps):
                np.stack([p.act(xs) for p in pols])
        med, times = _median(naive, 1)
        med *= steps / args.naive_steps
        res["naive_loop"] = {"median_s": med, "gflops": gflop / med, "times_s": times,
                             "ratio_to_closed_loop": med / res["closed_loop"]["best_s"],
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

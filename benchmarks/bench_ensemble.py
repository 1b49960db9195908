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

``--block`` measures the python-control block and the thread choice instead,
on the shipped bank ``pendulum-c10`` (K = 10, MLPs 3-200-100-1), side by side
(medians of interleaved rounds):

* ``ct_loop``: ``ct.input_output_response`` of plant + ensemble block, 400
  steps, against the same loop with ONE numpy MLP of the same size as a plain
  ``ct.nlsys`` (goal: ratio <= 2);
* ``contention``: with one busy process started by the benchmark, default
  torch threads against one thread, for the ct loop and the 1600-plant x
  400-step rollout (goal: default never more than 1.1x slower);
* ``rollout``: the 1600 x 400 x K = 10 rollout in float32 and bfloat16 against
  the float32 matmul limit of the same shapes (the faster of default threads
  and one thread; goal: within 1.3x) and the bfloat16 one, and the failure
  rates (final offset > 0.1 rad, the paper's FERL with agreement 0.5 of the
  range) of float32, bfloat16 and float64 over the grid.

    python benchmarks/bench_ensemble.py --block --out benchmarks/results/bench_ensemble_block.json
"""

import argparse
import json
import os
import platform
import subprocess
import sys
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


def _mlp_block(pol, plant):
    """One numpy float64 MLP as a plain ct.nlsys (the comparison for the ensemble block)."""
    W, b, u_max = pol.weights64, pol.biases64, float(pol.u_max[0])

    def out(t, x, u, prm):
        u = np.asarray(u, dtype=float)
        h = np.array([np.cos(u[0]), np.sin(u[0]), u[1]])
        for i in range(len(W) - 1):
            h = np.maximum(W[i] @ h + b[i], 0.0)
        return u_max * np.tanh(W[-1] @ h + b[-1])

    return ct.nlsys(None, out, inputs=list(plant.state_names), outputs=list(plant.input_names),
                    dt=plant.dt, name="mlp")


def _rounds(runs, repeat):
    """Interleaved rounds (one warm-up): name -> {median_s, times_s}."""
    for fn in runs.values():
        fn()
    times = {name: [] for name in runs}
    for _ in range(repeat):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: {"median_s": float(np.median(ts)), "times_s": [round(t, 4) for t in ts]}
            for name, ts in times.items()}


def _with_threads(n, fn):
    def run():
        old = torch.get_num_threads()
        torch.set_num_threads(n)
        try:
            return fn()
        finally:
            torch.set_num_threads(old)
    return run


def _limit_bf16(k, n, steps):
    """Inner 200 x 100 layers in bfloat16, the rest in float32 (precision='bfloat16')."""
    w0, o, c0 = torch.randn(k * SIZES[1], SIZES[0]), torch.randn(SIZES[0], n), \
        torch.empty(k * SIZES[1], n)
    w1, h1, c1 = torch.randn(k, SIZES[2], SIZES[1]).bfloat16(), \
        torch.randn(k, SIZES[1], n).bfloat16(), torch.empty(k, SIZES[2], n, dtype=torch.bfloat16)
    w2, h2, c2 = torch.randn(k, SIZES[3], SIZES[2]), torch.randn(k, SIZES[2], n), \
        torch.empty(k, SIZES[3], n)

    def run():
        with torch.inference_mode():
            for _ in range(steps):
                torch.mm(w0, o, out=c0)
                torch.bmm(w1, h1, out=c1)
                torch.bmm(w2, h2, out=c2)
    return run


def block_main(args):
    """The python-control block, thread choice under contention, precisions."""
    from ferl_ctrl.metrics import final_offset

    plant = pendulum.plant(u_max=50.0)
    pre = fc.pretrained.load("pendulum-c10")
    k = len(pre.bank)
    default_threads = torch.get_num_threads()
    out = {"machine": platform.platform(), "cpu_count": os.cpu_count(),
           "torch": torch.__version__, "control": ct.__version__,
           "torch_threads_default": default_threads, "loadavg_start": os.getloadavg(),
           "bank": "pendulum-c10", "K": k, "repeat": args.repeat}
    psi1 = {"l": 7.0, "m": 1.5}
    T = np.arange(args.steps + 1) * plant.dt

    def ens_for(precision="float32"):
        return fc.FuzzyEnsemble(pre.bank, pre.partition, fusion="fcm", agreement_tol=0.5,
                                agreement_units="range", check_centers=False,
                                param_names=plant.param_names, precision=precision)

    loops = {"ensemble_block": ct.interconnect(
        [plant.to_iosys(), fc.create_ensemble_iosystem(ens_for(), plant, scheduling="fixed")],
        inputs=[], outputs=["theta"]),
        "one_mlp_block": ct.interconnect([plant.to_iosys(), _mlp_block(pre.bank[0], plant)],
                                         inputs=[], outputs=["theta"])}

    def ct_run(loop):
        return lambda: ct.input_output_response(loop, T, 0, [np.pi, 0.0], params=psi1)

    # (a) the ct loop, quiet(er) machine
    res = _rounds({n: ct_run(lp) for n, lp in loops.items()}, args.ct_repeat)
    res["ratio_median"] = res["ensemble_block"]["median_s"] / res["one_mlp_block"]["median_s"]
    out["ct_loop"] = res
    print(f"(a) ct loop: ensemble {res['ensemble_block']['median_s']:.3f} s, one MLP "
          f"{res['one_mlp_block']['median_s']:.3f} s, ratio {res['ratio_median']:.2f}", flush=True)

    psi = plant.default_space.grid(40)
    n = psi.shape[0]
    x0 = np.tile([np.pi, 0.0], (n, 1))
    ens32, ensbf, ens64 = ens_for("float32"), ens_for("bfloat16"), ens_for("float64")

    def roll(ens):
        return lambda: fc.rollout(plant, ens, psi, x0, args.steps)

    # (c) rollout vs the matmul limit, precisions, failure rates
    res = _rounds({"limit_float32": _limit(k, n, args.steps),
                   "limit_float32_1thread": _with_threads(1, _limit(k, n, args.steps)),
                   "limit_bfloat16": _limit_bf16(k, n, args.steps),
                   "rollout_float32": roll(ens32), "rollout_bfloat16": roll(ensbf)}, args.repeat)
    # the limit: the faster of the default thread count and one thread, in this run
    lim = min(res["limit_float32"]["median_s"], res["limit_float32_1thread"]["median_s"])
    res["limit_float32_best_median_s"] = lim
    for p_ in ("float32", "bfloat16"):
        res[f"ratio_rollout_{p_}_to_limit_float32"] = res[f"rollout_{p_}"]["median_s"] / lim
    res["ratio_bfloat16_to_float32"] = \
        res["rollout_bfloat16"]["median_s"] / res["rollout_float32"]["median_s"]
    fail = {}
    for p_, ens in (("float32", ens32), ("bfloat16", ensbf), ("float64", ens64)):
        off = final_offset(fc.rollout(plant, ens, psi, x0, args.steps), hold=5.0)
        fail[p_] = float(np.mean(~(off <= 0.1)))
    res["failure_rate"] = fail
    res["failure_pp_bfloat16_minus_float32"] = 100 * (fail["bfloat16"] - fail["float32"])
    res["failure_pp_float32_minus_float64"] = 100 * (fail["float32"] - fail["float64"])
    out["rollout"] = res
    print(f"(c) rollout f32 {res['rollout_float32']['median_s']:.2f} s "
          f"({res['ratio_rollout_float32_to_limit_float32']:.2f}x limit), bf16 "
          f"{res['rollout_bfloat16']['median_s']:.2f} s; failures {fail}", flush=True)

    # (b) one competing busy process, default threads vs one thread
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        ct_loop = ct_run(loops["ensemble_block"])
        res = _rounds({"ct_loop_default": ct_loop, "ct_loop_1thread": _with_threads(1, ct_loop),
                       "rollout_default": roll(ens32),
                       "rollout_1thread": _with_threads(1, roll(ens32))}, args.repeat)
    finally:
        busy.kill()
        busy.wait()
    for what in ("ct_loop", "rollout"):
        res[f"ratio_{what}_default_to_1thread"] = \
            res[f"{what}_default"]["median_s"] / res[f"{what}_1thread"]["median_s"]
    out["contention"] = res
    print(f"(b) busy neighbour: ct loop default/1 thread "
          f"{res['ratio_ct_loop_default_to_1thread']:.2f}, rollout "
          f"{res['ratio_rollout_default_to_1thread']:.2f}", flush=True)
    out["loadavg_end"] = os.getloadavg()
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--block", action="store_true",
                    help="measure the python-control block, threads and precisions")
    ap.add_argument("--ct-repeat", type=int, default=5, help="rounds of the ct loop (--block)")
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
    if args.block:
        args.out = args.out or "benchmarks/results/bench_ensemble_block.json"
        return block_main(args)
    args.out = args.out or "benchmarks/results/bench_ensemble.json"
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

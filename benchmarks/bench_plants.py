"""Benchmark: stepping 1600 pendulums x 400 steps with each backend.

Writes JSON (median of ``--repeat`` runs, and ratios to the fastest backend measured
side by side in the same run) and one python-control closed loop of 20 s for comparison.

    python benchmarks/bench_plants.py --out benchmarks/results/bench_plants.json
"""

import argparse
import json
import os
import platform
import time

import control as ct
import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum


def _median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), [float(t) for t in times]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="benchmarks/results/bench_plants.json")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--steps", type=int, default=400)
    args = ap.parse_args()

    plant = pendulum.plant()
    psi = plant.default_space.grid(40)
    n = psi.shape[0]
    x0 = np.tile([np.pi, 0.0], (n, 1))
    u = np.full((n, 1), 10.0)
    out = {"machine": platform.platform(), "processor": platform.processor(),
           "n_plants": n, "steps": args.steps, "substeps": plant.substeps, "backends": {}}
    for backend in ("numpy", "casadi", "casadi-map"):
        def run(backend=backend):
            x = x0
            for _ in range(args.steps):
                x = plant._step_batch(x, u, psi, plant.dt, backend)
            return x

        run()  # warm-up (builds the map)
        med, all_t = _median_time(run, args.repeat)
        out["backends"][backend] = {"median_s": med, "times_s": all_t}

    def batched_rollout():
        fc.rollout(plant, lambda x, p: -x @ np.array([[300.0], [150.0]]), psi, x0, args.steps)

    med, all_t = _median_time(batched_rollout, args.repeat)
    out["rollout_numpy_1600_closed_loop"] = {"median_s": med, "times_s": all_t}

    p = {"l": 7.0, "m": 1.0}
    K = np.array([[300.0, 150.0]])
    ctrl = ct.nlsys(None, lambda t, x, u, params: -K @ np.asarray(u), inputs=["theta", "omega"],
                    outputs=["u"], dt=plant.dt, name="k")
    loop = ct.interconnect([plant.to_iosys(params=p), ctrl], inputs=[], outputs=["theta"])
    tt = np.arange(args.steps + 1) * plant.dt
    med, all_t = _median_time(lambda: ct.input_output_response(loop, tt, 0, X0=[0.3, 0.0]),
                              args.repeat)
    out["python_control_one_trajectory"] = {"median_s": med, "times_s": all_t,
                                            "extrapolated_1600_s": med * n}
    fastest = min(v["median_s"] for v in out["backends"].values())
    for v in out["backends"].values():
        v["ratio_to_fastest"] = v["median_s"] / fastest
    out["python_control_1600_over_numpy_rollout"] = (
        out["python_control_one_trajectory"]["extrapolated_1600_s"]
        / out["rollout_numpy_1600_closed_loop"]["median_s"])
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=2)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()

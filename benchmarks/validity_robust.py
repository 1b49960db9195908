"""Validity maps rebuilt for random starts and scheduling errors (issue 29, item 6).

The shipped map of ``pendulum-c10`` was built from hanging starts with exact
parameters.  This script rebuilds it with :func:`ferl_ctrl.build_validity_map`

* ``random-starts``: the same 2000 validation plants, each from a random start
  (theta ~ U[-pi, pi), omega ~ U[-1, 1] rad/s);
* ``robust``: the same starts, and ``psi_factors=(0.9, 1.1)``: a policy counts
  as working at a validation point only if it works on the 9 plants an
  estimate 10 % off (per parameter) could hide,

and measures every map (:class:`ferl_ctrl.ValidatedEnsemble`), FERL (``fusion="fcm"``, the
agreement rule off) and the best single policy on 1000 *fresh* plants of the box
(a seed no map or training used), each from a fresh random start, scheduled on
psi, psi x 0.9 and psi x 1.1 (both parameters scaled together, the estimator's
error).  Failure = not within 0.1 rad of upright over the final 5 s of 20 s at
50 N m.  Rates with 95 % Wilson intervals (:func:`ferl_ctrl.stats.wilson_interval`).

Run (about 10 min on one core)::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/validity_robust.py

Writes ``docs/results/validity-robust/validity-robust.json``.
"""

import json
import os
import sys
import time
import warnings

import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.stats import wilson_interval

OUT = os.path.join(os.path.dirname(__file__), "..", "docs", "results", "validity-robust")
TEST_SEED, START_SEED, N_TEST = 29_0629, 29_0630, 1000
SCALES = (1.0, 0.9, 1.1)
FACTORS = (0.9, 1.1)
COMMAND = "OMP_NUM_THREADS=1 .venv/bin/python benchmarks/validity_robust.py"


def random_starts(n, rng):
    """theta ~ U[-pi, pi), omega ~ U[-1, 1] rad/s."""
    return np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.0, 1.0, n)])


def rate(fail):
    k, n = int(np.sum(fail)), int(np.size(fail))
    lo, hi = wilson_interval(k, n)
    return {"failures": k, "plants": n, "rate": k / n, "wilson95": [lo, hi]}


def main():
    t0 = time.time()
    pre = fc.pretrained.load("pendulum-c10")
    task = pendulum.swingup_task(u_max=50.0)
    plant, space = task.plant, pre.partition.space
    shipped = pre.validity
    maps = {"shipped": shipped}
    for label, factors in (("random-starts", None), ("robust", FACTORS)):
        t = time.time()
        maps[label] = fc.build_validity_map(task, pre.bank, plants=shipped.plants, space=space,
                                            x0=random_starts, psi_factors=factors)
        print(f"built {label} map in {time.time() - t:.0f} s (k = {maps[label].k})",
              flush=True)
    psi = space.sample(N_TEST, seed=np.random.SeedSequence(TEST_SEED))
    x0 = random_starts(N_TEST, np.random.default_rng(START_SEED))
    best = int(np.argmin(maps["random-starts"].failure_of_each()))    # chosen on validation

    def fails(ctrl, scale):
        def scheduled(x, p):
            return ctrl(x, p * scale)
        if hasattr(ctrl, "reset"):
            scheduled.reset = ctrl.reset
        res = fc.rollout(plant, scheduled, psi, x0, task.steps)
        return ~task.success(res.states)

    results = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)      # psi x 1.1 leaves the box at times
        for label, vmap in maps.items():
            ens = fc.ValidatedEnsemble(pre.bank, pre.partition, vmap,
                                       param_names=plant.param_names)
            results[f"map:{label}"] = {f"x{s:g}": rate(fails(ens, s)) for s in SCALES}
            print(label, {k: round(v["rate"] * 100, 2)
                          for k, v in results[f"map:{label}"].items()}, flush=True)
        ferl = fc.FuzzyEnsemble(pre.bank, pre.partition, param_names=plant.param_names)
        results["ferl"] = {f"x{s:g}": rate(fails(ferl, s)) for s in SCALES}
        pol = pre.bank[best]
        single = rate(fails(lambda x, p: pol(x), 1.0))
        results[f"single-{best}"] = {f"x{s:g}": single for s in SCALES}
    out = {
        "command": COMMAND,
        "bank": "pendulum-c10",
        "task": {"name": task.name, "u_max": 50.0, "steps": task.steps, "dt": task.dt,
                 "success_tol": task.success_tol, "success_window": task.success_window},
        "starts": "theta ~ U[-pi, pi), omega ~ U[-1, 1] rad/s",
        "validation_plants": int(shipped.n_plants),
        "psi_factors": list(FACTORS),
        "test": {"plants": N_TEST, "plant_seed": TEST_SEED, "start_seed": START_SEED,
                 "scales": list(SCALES)},
        "k": {label: int(m.k) for label, m in maps.items()},
        "validation_failure_of_each": {label: m.failure_of_each().round(4).tolist()
                                       for label, m in maps.items()},
        "best_single": best,
        "results": results,
        "versions": {"ferl_ctrl": fc.__version__, "numpy": np.__version__,
                     "python": sys.version.split()[0]},
        "wall_time_s": round(time.time() - t0, 1),
    }
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, "validity-robust.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
        fh.write("\n")
    print(f"wrote {path} in {out['wall_time_s']} s")


if __name__ == "__main__":
    main()

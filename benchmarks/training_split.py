"""Where a lock-step DDPG run's time goes, by phase, for a bank and for a DR policy.

Runs a few episodes of the shipped training configuration (``DDPGConfig()``, one
thread) for two groups on the paper's pendulum task, side by side in one process:

* a K = 10 bank group, each agent validated on its centre and 64 cell plants;
* a DR policy, validated on 640 random plants of the box (the fair DR of the trials).

and writes the shares of ``LockstepDDPG.timing`` (:data:`ferl_ctrl.rl.ddpg_state.TIMING`).
Shares, not absolute times: the machine is shared.  The first episode collects without
updates (``learning_starts``), so the shares are taken over the episodes after it.

Usage::

    python benchmarks/training_split.py --episodes 4 --out docs/results/train-split/split.json
"""

import argparse
import json
import os
import platform
import time

import numpy as np
import torch


def _group(task, K, E, seed, space):
    from ferl_ctrl.rl import DDPGConfig, LockstepDDPG

    rng = np.random.default_rng(seed)
    lo, hi = np.array([6.0, 0.5]), np.array([8.0, 2.5])
    params = lo + (hi - lo) * rng.random((K, 2))
    ev = lo + (hi - lo) * rng.random((K, E, 2))
    return LockstepDDPG(task, params, seeds=list(range(K)), config=DDPGConfig(),
                        eval_params=ev, space=space)


def measure(episodes, seed=0):
    from ferl_ctrl.models import pendulum

    torch.set_num_threads(1)
    task = pendulum.swingup_task(u_max=50.0)
    groups = {"bank K=10, 65 validation plants each": _group(task, 10, 65, seed, None),
              "DR policy, 641 validation plants": _group(task, 1, 641, seed,
                                                         pendulum.default_space())}
    out = {}
    for name, tr in groups.items():
        tr.train_episode()                      # learning_starts: no update yet
        tr._after_evaluation(*tr.evaluate())
        base = dict(tr.timing)
        t0 = time.perf_counter()
        for _ in range(episodes):          # what LockstepDDPG.run does per episode
            tr.train_episode()
            t1 = time.perf_counter()
            tr._after_evaluation(*tr.evaluate())
            tr.timing["validation"] += time.perf_counter() - t1
        wall = time.perf_counter() - t0
        spent = {k: tr.timing[k] - base.get(k, 0.0) for k in tr.timing}
        total = sum(spent.values())
        out[name] = {"episodes": episodes, "agents": tr.K,
                     "validation_plants": int(tr.eval_params.shape[1]),
                     "shares": {k: v / total for k, v in spent.items()},
                     "accounted_of_wall": total / wall}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--out", default="docs/results/train-split/split.json")
    args = ap.parse_args(argv)
    res = {"command": f"python benchmarks/training_split.py --episodes {args.episodes}",
           "machine": platform.processor() or platform.machine(), "threads": 1,
           "groups": measure(args.episodes)}
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1)
    for name, g in res["groups"].items():
        print(name + ": " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in
                                      sorted(g["shares"].items(), key=lambda kv: -kv[1])))


if __name__ == "__main__":
    main()

"""Reliability of DDPG swing-up: successes out of 10 seeds within a step budget.

The issue's goal: at the nominal plant (m = 1, l = 9.81, 30 N m) and the two
extreme plants of the test box at 50 N m (m = 2.5, l = 8 and m = 0.5, l = 6),
10 seeds each, 60k environment steps each; report successes/10 and the median
number of steps to the first greedy success (|theta| <= 0.1 rad over the
final 5 s).

Run one plant per process (they are independent)::

    python benchmarks/reliability_ddpg.py --plant nominal --out benchmarks/results/
    python benchmarks/reliability_ddpg.py --plant heavy ...
    python benchmarks/reliability_ddpg.py --plant light ...
    python benchmarks/reliability_ddpg.py --merge benchmarks/results/

Config overrides: ``--set noise_sigma=0.3 --set pre_tanh_penalty=0``.
"""

import argparse
import ast
import glob
import json
import os
import platform
import time

import numpy as np
import torch

from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, train_ddpg

PLANTS = {
    "nominal": ({"l": 9.81, "m": 1.0}, 30.0),
    "heavy": ({"l": 8.0, "m": 2.5}, 50.0),
    "light": ({"l": 6.0, "m": 0.5}, 50.0),
}


def run(plant, seeds, overrides, out, tag):
    params, u_max = PLANTS[plant]
    task = pendulum.swingup_task(u_max=u_max)
    cfg = DDPGConfig(**{"total_steps": 60_000, **overrides})
    row = [params[n] for n in task.plant.param_names]
    t0 = time.perf_counter()
    res = train_ddpg(task, np.tile(row, (len(seeds), 1)), seeds, cfg, progress=True)
    wall = time.perf_counter() - t0
    ok = res.success
    steps = res.steps_to_success[ok]
    data = {
        "plant": plant, "params": params, "u_max": u_max, "seeds": list(seeds),
        "config": cfg.to_dict(), "successes": int(ok.sum()), "n": len(seeds),
        "steps_to_success": res.steps_to_success.tolist(),
        "median_steps": float(np.median(steps)) if len(steps) else None,
        "max_steps": int(steps.max()) if len(steps) else None,
        "best_return": res.best_return.tolist(), "wall_time_s": wall,
        "updates": res.extra["updates"], "torch": torch.__version__,
        "machine": platform.machine(), "threads": torch.get_num_threads(),
    }
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, f"reliability_{tag}_{plant}.json")
    with open(path, "w") as f:
        json.dump(data, f, indent=1)
    print(json.dumps({k: data[k] for k in ("plant", "successes", "median_steps", "max_steps",
                                            "wall_time_s")}))


def merge(folder, tag):
    rows = []
    for path in sorted(glob.glob(os.path.join(folder, f"reliability_{tag}_*.json"))):
        with open(path) as f:
            rows.append(json.load(f))
    with open(os.path.join(folder, f"reliability_{tag}.json"), "w") as f:
        json.dump(rows, f, indent=1)
    for r in rows:
        print(f"{r['plant']:8s} {r['successes']}/{r['n']}  median {r['median_steps']}  "
              f"max {r['max_steps']}  wall {r['wall_time_s']:.0f}s")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", choices=sorted(PLANTS))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], help="config override k=v")
    ap.add_argument("--out", default="benchmarks/results")
    ap.add_argument("--tag", default="default")
    ap.add_argument("--merge", metavar="FOLDER")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    if a.merge:
        return merge(a.merge, a.tag)
    torch.set_num_threads(a.threads)
    overrides = {}
    for item in a.set:
        k, v = item.split("=", 1)
        try:
            overrides[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            overrides[k] = v
    run(a.plant, list(range(a.seed0, a.seed0 + a.seeds)), overrides, a.out, a.tag)


if __name__ == "__main__":
    main()

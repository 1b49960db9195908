"""
Train the paper's pendulum policies: one DDPG agent per fuzzy centre
====================================================================

A long script (tens of minutes on a laptop core; not run in CI nor by the
documentation build, which only shows it).  It clusters
the paper's test box with fuzzy c-means (K = 10), trains one DDPG agent per
centre in lock-step (``seeds_per_center`` seeds each, the best kept), saves the
PolicyBank and the training report, and checks every kept policy at its
centre with a batched rollout.

Usage::

    python examples/train_pendulum_ddpg.py --clusters 10 --seeds 2 --out pendulum-c10
    python examples/train_pendulum_ddpg.py --executor processes   # one group per core
    python examples/train_pendulum_ddpg.py --dr                    # domain-randomisation baseline
"""

import argparse
import os

import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum


def main():
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--clusters", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=2, help="seeds per centre")
    ap.add_argument("--steps", type=int, default=60_000, help="env steps per agent")
    ap.add_argument("--executor", default="serial", choices=["serial", "processes", "ray"])
    ap.add_argument("--dr", action="store_true", help="train the DR baseline instead")
    ap.add_argument("--out", default=os.path.join(
        os.environ.get("FERL_EXAMPLES_OUT", "out/examples"), "pendulum-bank"),
        help="output folder ($FERL_EXAMPLES_OUT/pendulum-bank by default)")
    a = ap.parse_args()

    task = pendulum.swingup_task(u_max=pendulum.U_MAX_TRAIN)      # 30 N m, as in the paper
    space = task.plant.default_space                              # l in [6, 8], m in [0.5, 2.5]
    config = fc.rl.DDPGConfig(total_steps=a.steps)
    ckpt = os.path.join(a.out, "checkpoints")
    if a.dr:
        bank, report = fc.train_policies(task, None, algo="dr", config=config, space=space,
                                         seeds_per_center=a.seeds, executor=a.executor,
                                         checkpoint_dir=ckpt)
    else:
        psi = space.grid(40)
        part = fc.fcm(psi, n_clusters=a.clusters, q=2.0, space=space, seed=0)
        bank, report = fc.train_policies(task, part.centers, config=config,
                                         seeds_per_center=a.seeds, executor=a.executor,
                                         checkpoint_dir=ckpt)
    print(report.summary())
    bank.save(os.path.join(a.out, "bank"))
    report.save(os.path.join(a.out, "report.json"))

    # every kept policy, greedy, at its own centre
    k = np.arange(len(bank))

    def own_policy(x, psi):
        return bank.act(x)[k, k]          # plant k driven by policy k

    res = fc.rollout(task.plant, own_policy, report.centers, task.x0, task.steps)
    print("success at the centres:", task.success(res.states).astype(int).tolist())


if __name__ == "__main__":
    main()

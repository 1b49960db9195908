"""Training throughput: lock-step DDPG for K = 1, 10, 30 agents vs Stable-Baselines3.

Measures, in one run and on the paper's networks (actor 200-100, two-branch
critic 200-100 / 100), with minibatch 256:

* ``update_ms``: one stacked gradient update of all K agents (critic, actor,
  targets);
* ``agent_updates_per_s`` = K / update time;
* ``agent_steps_per_s``: the whole training loop (act, step K plants, store,
  update) in environment steps of all agents per second;
* Stable-Baselines3 DDPG on :class:`ferl_ctrl.rl.PlantEnv` with the same
  hyper-parameters (``train_freq=1``, one gradient step per env step), when
  stable-baselines3 is installed;
* the compute floor: the floating-point operations of one agent's update
  (counted by :class:`torch.utils.flop_counter.FlopCounterMode`, not by hand),
  the rate the update reaches (``update_gflops``), and, in rounds alternating
  with the updates (medians), the rate of one stacked matrix product of the
  update's largest layer shape (``bmm_gflops``).  ``ceiling_vs_sb3`` is SB3's
  time per step over the time one agent update would take if every operation
  ran at ``bmm_gflops``: no lock-step trainer of these networks and batch can
  beat SB3 by more on this core, whatever its Python overhead;
* ``precision``: the K = 10 update and training loop in float32 and with
  ``DDPGConfig(precision="bfloat16")`` (autocast), in alternating rounds of the
  same run, and the bfloat16 speed-up (it depends on the CPU: bfloat16 matrix
  instructions, or emulation).

Usage::

    python benchmarks/bench_training.py [--threads 1] [--out benchmarks/results/bench_training.json]
"""

import argparse
import json
import os
import platform
import time

import numpy as np
import torch

from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, LockstepDDPG, PlantEnv

ROUNDS = 5
"""Alternating rounds of the update and the stacked product (medians reported)."""


def bench_bmm(K, batch, n_in, n_out, repeats=200):
    """GFLOP/s of ``torch.baddbmm`` on K stacked (batch, n_in) @ (n_in, n_out) products."""
    a, b = torch.randn(K, batch, n_in), torch.randn(K, n_in, n_out)
    c = torch.randn(K, 1, n_out)
    for _ in range(5):
        torch.baddbmm(c, a, b)
    t0 = time.perf_counter()
    for _ in range(repeats):
        torch.baddbmm(c, a, b)
    return 2 * K * batch * n_in * n_out / ((time.perf_counter() - t0) / repeats) / 1e9


def update_flops(trainer):
    """Floating-point operations of one update of all the trainer's agents."""
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter:
        trainer.update(0)
    return counter.get_total_flops()


def _trainer(task, K, batch, precision="float32"):
    cfg = DDPGConfig(batch_size=batch, learning_starts=0, total_steps=10_000,
                     updates_per_step=1,                # one update per step, as SB3 below
                     precision=precision)
    tr = LockstepDDPG(task, np.tile([9.81, 1.0], (K, 1)), list(range(K)), cfg)
    tr.train_episode()                                  # fills the buffer, warms up
    for _ in range(5):
        tr.update(0)
    return tr, cfg


def bench_precisions(task, K, batch, n_updates, precisions=("float32", "bfloat16")):
    """Update time and whole-loop rate per precision, in alternating rounds (medians)."""
    trainers = {p: _trainer(task, K, batch, p)[0] for p in precisions}
    upd = {p: [] for p in precisions}
    loop = {p: [] for p in precisions}
    for _ in range(ROUNDS):
        for p, tr in trainers.items():
            t0 = time.perf_counter()
            for i in range(n_updates // ROUNDS):
                tr.update(i % task.steps)
            upd[p].append((time.perf_counter() - t0) / (n_updates // ROUNDS))
    for _ in range(3):
        for p, tr in trainers.items():
            t0 = time.perf_counter()
            tr.train_episode()
            loop[p].append(time.perf_counter() - t0)
    out = {p: {"update_ms": float(np.median(upd[p])) * 1e3,
               "agent_steps_per_s": K * task.steps / float(np.median(loop[p]))}
           for p in precisions}
    base = out[precisions[0]]
    for p in precisions:
        out[p]["update_speedup"] = base["update_ms"] / out[p]["update_ms"]
        out[p]["loop_speedup"] = out[p]["agent_steps_per_s"] / base["agent_steps_per_s"]
    return {"K": K, "batch_size": batch, "rounds": ROUNDS, "episodes": 3, "by": out}


def bench_lockstep(task, K, batch, n_updates, n_steps):
    tr, cfg = _trainer(task, K, batch)
    shape = max(((cfg.actor_hidden[0], cfg.actor_hidden[1]),
                 (cfg.critic_obs_hidden[0], cfg.critic_obs_hidden[1])), key=np.prod)
    flops = update_flops(tr)
    upds, bmms = [], []
    for _ in range(ROUNDS):             # alternate, so both see the same machine
        t0 = time.perf_counter()
        for i in range(n_updates // ROUNDS):
            tr.update(i % task.steps)
        upds.append((time.perf_counter() - t0) / (n_updates // ROUNDS))
        bmms.append(bench_bmm(K, batch, *shape, repeats=50))
    upd, bmm = float(np.median(upds)), float(np.median(bmms))
    ratio = float(np.median(flops / np.array(upds) / 1e9 / np.array(bmms)))
    # whole loop: one episode (task.steps env steps per agent, each with an update)
    t0 = time.perf_counter()
    tr.train_episode()
    loop = time.perf_counter() - t0
    return {"K": K, "batch_size": batch, "update_ms": upd * 1e3,
            "agent_updates_per_s": K / upd,
            "agent_steps_per_s": K * task.steps / loop,
            "episode_s": loop, "flops_per_agent_update": flops / K,
            "update_gflops": flops / upd / 1e9, "bmm_gflops": bmm,
            "update_share_of_bmm_rate": ratio, "rounds": ROUNDS,
            "bmm_shape": [K, batch, *shape]}


def bench_sb3(task, batch, n_steps):
    try:
        from stable_baselines3 import DDPG
        from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise
    except ImportError:
        return {"skipped": "stable-baselines3 is not installed (extra 'sb3')"}
    env = PlantEnv(task, params={"l": 9.81, "m": 1.0})
    noise = OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.6 * np.ones(1), theta=0.15, dt=1.0)
    model = DDPG("MlpPolicy", env, learning_rate=1e-3, buffer_size=100_000,
                 learning_starts=batch, batch_size=batch, tau=0.005, gamma=0.99,
                 train_freq=1, gradient_steps=1, action_noise=noise, seed=0, device="cpu",
                 policy_kwargs={"net_arch": {"pi": [200, 100], "qf": [200, 100]}}, verbose=0)
    model.actor.optimizer.param_groups[0]["lr"] = 1e-4
    model.learn(batch + 50)                             # warm-up
    t0 = time.perf_counter()
    model.learn(n_steps, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    import stable_baselines3

    return {"env_steps_per_s": n_steps / dt, "ms_per_step": dt / n_steps * 1e3,
            "version": stable_baselines3.__version__, "n_steps": n_steps}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--updates", type=int, default=100)
    ap.add_argument("--sb3-steps", type=int, default=2000)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "bench_training.json"))
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    task = pendulum.swingup_task()
    rows = []
    for K in (1, 10, 30):
        r = bench_lockstep(task, K, a.batch, a.updates, task.steps)
        rows.append(r)
        print(f"K={K:3d}: update {r['update_ms']:.2f} ms ({r['agent_updates_per_s']:.0f} "
              f"agent-updates/s), {r['agent_steps_per_s']:.0f} agent-steps/s")
    prec = bench_precisions(task, 10, a.batch, a.updates)
    for p, r in prec["by"].items():
        print(f"K=10 {p}: update {r['update_ms']:.2f} ms (x{r['update_speedup']:.2f}), "
              f"{r['agent_steps_per_s']:.0f} agent-steps/s (x{r['loop_speedup']:.2f})")
    sb3 = bench_sb3(task, a.batch, a.sb3_steps)
    print("SB3 DDPG:", sb3)
    k10 = next(r for r in rows if r["K"] == 10)
    floor_ms = k10["flops_per_agent_update"] / (k10["bmm_gflops"] * 1e9) * 1e3
    ceiling = sb3["ms_per_step"] / floor_ms if "ms_per_step" in sb3 else None
    print(f"K=10 update at {k10['update_gflops']:.1f} GFLOP/s, "
          f"{k10['update_share_of_bmm_rate']:.0%} of the stacked product's "
          f"{k10['bmm_gflops']:.1f}; floor {floor_ms:.2f} ms per agent update"
          + (f", ceiling {ceiling:.1f}x SB3" if ceiling else ""))
    out = {
        "lockstep": rows, "sb3": sb3,
        "speedup_K10_vs_sb3": (k10["agent_steps_per_s"] / sb3["env_steps_per_s"]
                               if "env_steps_per_s" in sb3 else None),
        "floor_ms_per_agent_update_K10": floor_ms,
        "update_share_of_bmm_rate_K10": k10["update_share_of_bmm_rate"],
        "ceiling_vs_sb3": ceiling,
        "precision": prec,
        "speedup_K10_bf16_vs_sb3": (prec["by"]["bfloat16"]["agent_steps_per_s"]
                                    / sb3["env_steps_per_s"]
                                    if "env_steps_per_s" in sb3 else None),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "threads": a.threads, "torch": torch.__version__, "machine": platform.machine(),
        "processor": platform.processor(), "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(out, f, indent=1)
    print("wrote", a.out)


if __name__ == "__main__":
    main()

"""The short demo behind ``ferl demo``: the pipeline on shipped defaults.

It simulates the paper's 1600-pendulum family (l in [6, 8] m, m in [0.5, 2.5] kg)
in one batched rollout, compares a single LQR designed at the centre of the box
with a per-plant (gain-scheduled by the true parameters) LQR, and writes a
figure and a table.
"""

import json
import os
from dataclasses import asdict, dataclass

import control as ct
import numpy as np

from ..sim import rollout

__all__ = ["DemoConfig", "run_demo"]


@dataclass
class DemoConfig:
    """Settings of the demo."""

    grid: int = 40
    """Plants per parameter axis (40 gives the paper's 1600)."""
    theta0: float = 0.6
    """Initial angle (rad) from upright."""
    steps: int = 400
    """Samples (20 s at 0.05 s)."""
    u_max: float = 50.0
    """Torque limit (N m)."""
    tol: float = 0.1
    """Success: |theta| <= tol over the final 5 s."""


def _lqr(plant, p):
    lin = plant.linearize([0.0, 0.0], [0.0], p, dt=plant.dt)
    K, _, _ = ct.dlqr(lin, np.diag([10.0, 1.0]), np.array([[1e-3]]))
    return np.asarray(K)


def run_demo(out_dir="out/demo", config=None):
    """Run the demo; write ``demo.png``, ``table.md`` and ``summary.json``.

    Parameters
    ----------
    out_dir : str
        Output folder (created).
    config : DemoConfig, optional

    Returns
    -------
    dict
        The summary (also written as JSON).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ferl_ctrl.models import pendulum

    cfg = config or DemoConfig()
    os.makedirs(out_dir, exist_ok=True)
    plant = pendulum.plant(u_max=cfg.u_max)
    space = plant.default_space
    psi = space.grid(cfg.grid)
    centre = dict(zip(space.names, space.center()))
    K0 = _lqr(plant, centre)
    gains = np.stack([_lqr(plant, dict(zip(space.names, row)))[0] for row in psi])

    def fixed(x, p):
        return -x @ K0.T

    def scheduled(x, p):
        return -np.sum(x * gains, axis=1, keepdims=True)

    x0 = [cfg.theta0, 0.0]
    results = {
        "LQR at the centre": rollout(plant, fixed, psi, x0, cfg.steps),
        "LQR per plant": rollout(plant, scheduled, psi, x0, cfg.steps),
    }
    hold = int(round(5.0 / plant.dt))
    rows = []
    for name, res in results.items():
        th = np.abs(pendulum.wrap(res.state("theta")[:, -hold:]))
        ok = np.all(th <= cfg.tol, axis=1)
        rows.append({"controller": name, "success_rate": float(ok.mean()),
                     "peak_torque": float(np.max(np.abs(res.actions)))})
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, (name, res) in zip(axes, results.items()):
        for i in range(0, psi.shape[0], 40):
            ax.plot(res.time, res.state("theta")[i], lw=0.6, color="C0", alpha=0.6)
        ax.set_title(name)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(r"$\theta$ (rad)")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "demo.png"), dpi=120)
    plt.close(fig)
    table = ["| controller | success rate | peak torque (N m) |", "|---|---|---|"]
    table += [f"| {r['controller']} | {r['success_rate']:.3f} | {r['peak_torque']:.1f} |"
              for r in rows]
    with open(os.path.join(out_dir, "table.md"), "w") as fh:
        fh.write("\n".join(table) + "\n")
    summary = {"config": asdict(cfg), "n_plants": int(psi.shape[0]), "results": rows}
    with open(os.path.join(out_dir, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    print("\n".join(table))
    return summary

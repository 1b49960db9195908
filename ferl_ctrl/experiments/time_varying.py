"""The paper's time-varying swing-up against DR (Fig. "resp_var").

The pendulum starts hanging with l = 7 m and m = 2 kg; the mass steps to 3 kg
at t = 2 s and the length to 8 m at t = 4 s.  The controllers compared are

* ``"ferl+rls"`` -- the fuzzy ensemble scheduled on online RLS estimates
  (initial guesses l = 6 m, m = 2.5 kg, forgetting 0.998, change detection on):
  the adaptive gain-scheduled controller of the paper;
* ``"ferl (true params)"`` -- the same ensemble scheduled on the true,
  time-varying parameters (what perfect identification would give);
* ``"dr"`` -- the domain-randomisation policy (no parameters needed);
* ``"oracle+rls"`` -- :class:`ferl_ctrl.EnergySwingUp` on the same estimates.

All run as one batched :func:`ferl_ctrl.rollout` each over the 20 s episode
at 50 N m; the result holds the trajectories, the estimates, the swing-up
success (final 5 s within 0.1 rad) and a figure.
"""

import json
import os
from dataclasses import asdict, dataclass, field

import numpy as np

__all__ = ["TimeVaryingConfig", "run_time_varying", "plot_response"]


@dataclass
class TimeVaryingConfig:
    """The paper's scenario (defaults)."""

    params0: dict = field(default_factory=lambda: {"l": 7.0, "m": 2.0})
    """True parameters at t = 0."""
    schedule: dict = field(default_factory=lambda: {"m": [(2.0, 3.0)], "l": [(4.0, 8.0)]})
    """Parameter steps (time, value)."""
    guess: dict = field(default_factory=lambda: {"l": 6.0, "m": 2.5})
    """Initial RLS estimates."""
    forgetting: float = 0.998
    """RLS forgetting factor."""
    u_max: float = 50.0
    """Torque limit (N m)."""
    steps: int = 400
    """Samples (20 s)."""
    agreement_tol: float = 0.5
    """Agreement threshold as a fraction of the action range (None: off)."""
    noise_std: tuple = (3.3e-5, 1e-3)
    """Encoder noise on (theta, omega) seen by the controllers (16-bit encoder)."""
    seed: int = 0
    """Seed of the measurement noise."""


def run_time_varying(bank, partition, dr_policy=None, config=None, out_dir=None):
    """Run the scenario; optionally write ``time_varying.png`` and ``.json``.

    Parameters
    ----------
    bank : PolicyBank
        The ensemble's policies (one per centre of ``partition``).
    partition : FuzzyPartition
    dr_policy : Policy, optional
    config : TimeVaryingConfig, optional
    out_dir : str, optional

    Returns
    -------
    dict
        ``success`` per controller, ``time``, ``theta``/``u`` trajectories and
        the RLS ``estimates`` (T, 2) of the FERL loop.
    """
    from ..baselines import EnergySwingUp
    from ..ensemble import FuzzyEnsemble
    from ..estimator import EstimatorInTheLoop, ModelEstimator
    from ..metrics import swingup_success
    from ..models import pendulum
    from ..sim import rollout

    cfg = config or TimeVaryingConfig()
    plant = pendulum.plant(u_max=cfg.u_max)
    units = "range" if cfg.agreement_tol is not None else "action"

    def ensemble():
        return FuzzyEnsemble(bank, partition, fusion="fcm", agreement_tol=cfg.agreement_tol,
                             agreement_units=units, check_centers=False, param_names=plant)

    def estimator():
        return ModelEstimator(pendulum, n_batch=1, forgetting=cfg.forgetting,
                              params0=cfg.guess, u_max=cfg.u_max)

    loops = {"ferl+rls": EstimatorInTheLoop(ensemble(), estimator(), u_max=cfg.u_max),
             "ferl (true params)": ensemble()}
    if dr_policy is not None:
        loops["dr"] = lambda x, psi: dr_policy(x)
    loops["oracle+rls"] = EstimatorInTheLoop(EnergySwingUp(u_max=cfg.u_max), estimator(),
                                             u_max=cfg.u_max)
    out = {"config": asdict(cfg), "success": {}, "theta": {}, "u": {}}
    for name, ctrl in loops.items():
        res = rollout(plant, ctrl, cfg.params0, [np.pi, 0.0], cfg.steps,
                      schedule=cfg.schedule, noise_std=cfg.noise_std, seed=cfg.seed)
        out["success"][name] = bool(swingup_success(res)[0])
        out["theta"][name] = res.state("theta")[0]
        out["u"][name] = np.clip(res.actions[0, :, 0], -cfg.u_max, cfg.u_max)
        if name == "ferl+rls":
            out["estimates"] = ctrl.estimates_array()[0]
            out["truth"] = res.params[0, :-1]
    out["time"] = res.time
    if out_dir is not None:
        _write(out, out_dir)
    return out


def plot_response(out, theta_ax=None, torque_ax=None, estimate_ax=None):
    """Draw a :func:`run_time_varying` result on the given axes.

    Parameters
    ----------
    out : dict
        The result.
    theta_ax, torque_ax, estimate_ax : matplotlib.axes.Axes, optional
        Where the angles, the torques and the RLS estimates go (skipped when None).
    """
    t = out["time"]
    for name, th in out["theta"].items():
        ok = "ok" if out["success"][name] else "failed"
        if theta_ax is not None:
            theta_ax.plot(t, th, label=f"{name} ({ok})")
        if torque_ax is not None:
            torque_ax.plot(t[:-1], out["u"][name], lw=0.8)
    if theta_ax is not None:
        theta_ax.set_ylabel(r"$\theta$ (rad)")
        theta_ax.legend(fontsize=7)
    if torque_ax is not None:
        torque_ax.set_ylabel("u (N m)")
    if estimate_ax is not None:
        for j, (name, c) in enumerate((("l", "C0"), ("m", "C1"))):
            estimate_ax.plot(t[:-1], out["estimates"][:, j], c, label=f"{name} estimate")
            estimate_ax.plot(t[:-1], out["truth"][:, j], c + "--", label=f"{name} true")
        estimate_ax.set_ylabel("l (m), m (kg)")
        estimate_ax.set_xlabel("t (s)")
        estimate_ax.legend(fontsize=7, ncol=2)


def _write(out, out_dir):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    plot_response(out, *axes)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "time_varying.png"), dpi=120)
    plt.close(fig)
    with open(os.path.join(out_dir, "time_varying.json"), "w") as fh:
        json.dump({"config": out["config"], "success": out["success"]}, fh, indent=2)

"""The paper's slung-load experiment, in simulation.

Paper, "Real-World Experiments": policies trained for cable lengths
L = 0.5 m and L = 1 m fly a quadrotor whose load hangs on L = 0.75 m, then
their fuzzy ensemble does, then the ensemble under wind.  The schedule is

=============  ==============================================
t (s)          controller
=============  ==============================================
0 - 20         lead-in (the L = 0.5 m policy; not scored)
20 - 35        policy trained at L = 0.5 m
35 - 50        policy trained at L = 1.0 m
50 - 65        fuzzy ensemble (memberships at L = 0.75 m)
65 - 80        fuzzy ensemble, wind on (:func:`~ferl_ctrl.models.slung_load.gust_wind`)
=============  ==============================================

and the result is the tracking RMSE per axis and in 3-D over each 15 s
window (the paper's Table "Tracking RMSE"), a figure of x(t) with its
reference and the 3-D path of the last cycle, a JSON file and a markdown
table.  The same batched rollout also flies each controller alone over the
whole schedule (rows ``"policy L=0.5"``, ``"policy L=1"``, ``"ensemble"``),
so every window can be compared controller by controller, wind included.

The plant is :func:`ferl_ctrl.models.slung_load.tracking_plant` (velocity
commands, inner loop, reference generator and clock in one CasADi model);
the policies are DDPG agents trained by :func:`ferl_ctrl.train_policies` on
:func:`~ferl_ctrl.models.slung_load.tracking_task` at the two centres
(``policies="ddpg"``), or -- labelled as such in every output -- model-based
LQR policies designed on the hover linearisation at each centre
(``policies="lqr"``, the CI / quick mode).

Examples
--------
>>> cfg = SlungLoadConfig(policies="lqr", figure=False)
>>> res = run_slung_load(cfg, out_dir=None)
>>> res.policies, list(res.table)
('lqr', ['x', 'y', 'z', '3d'])
>>> len(res.table["3d"]), res.weights.round(2).tolist()
(4, [0.5, 0.5])
"""

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass, field

import control as ct
import numpy as np

from .. import safeio
from ..checks import choice, positive, positive_int
from ..exceptions import FerlValueError

__all__ = ["SlungLoadConfig", "SlungLoadResult", "run_slung_load", "lqr_bank", "train_bank",
           "train_agents", "main"]

WINDOW_LABELS = ("policy L=0.5", "policy L=1", "ensemble", "ensemble + wind")
"""Controller of each scored window of the paper's schedule."""
ROWS = ("schedule", "policy L=0.5", "policy L=1", "ensemble")
"""Closed loops of the batched rollout (row 0: the paper's schedule)."""


@dataclass
class SlungLoadConfig:
    """Settings of the slung-load experiment (paper defaults)."""

    L_train: tuple = (0.5, 1.0)
    """Cable lengths of the two policies (m), the paper's."""
    L_true: float = 0.75
    """Cable length of the flown plant (m), the paper's test length."""
    switch_times: tuple = (20.0, 35.0, 50.0, 65.0)
    """Start of: policy L_train[0], policy L_train[1], ensemble, wind (s)."""
    t_end: float = 80.0
    """End of the flight (s)."""
    window: float = 15.0
    """RMSE window (s), the paper's table."""
    policies: str = "ddpg"
    """"ddpg" (trained, or loaded from ``bank``) or "lqr" (model-based fallback)."""
    bank: str = None
    """Folder of a saved PolicyBank of the two DDPG policies, or "pretrained" for the shipped
    ``slung-load-L0.5`` and ``slung-load-L1.0`` banks (trained when None)."""
    train_steps: int = 50_000
    """Environment steps per DDPG agent when training."""
    noise_sigma: float = 0.3
    """OU noise scale on the normalised action (paper: "noise variance 0.6")."""
    seeds_per_center: int = 1
    """DDPG seeds per centre (best kept)."""
    seed: int = 0
    """Base seed of training."""
    fusion: str = "fcm"
    """Ensemble fusion ("fcm": memberships, the paper's eq.; or "nearest")."""
    agreement_tol: float = None
    """Agreement threshold on the velocity commands (m/s); None: off."""
    wind_mean: tuple = (0.3, 0.3, 0.0)
    """Mean wind force from the wind start (N)."""
    wind_gust: tuple = (0.6, 0.6, -0.2)
    """Peak of the 1-cosine gusts on top (N)."""
    wind_period: float = 5.0
    """Gust period (s)."""
    lqr_q: tuple = (20.0, 20.0, 20.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1)
    """LQR state weights (x y z alpha beta vx vy vz alpha_dot beta_dot), fallback only."""
    lqr_r: float = 1.0
    """LQR weight on the velocity command, fallback only."""
    quick: bool = False
    """CI mode: DDPG training capped at 800 steps (mechanics only, not a result)."""
    figure: bool = True
    """Write the figure (matplotlib)."""

    def __post_init__(self):
        choice(self.policies, "policies", ("ddpg", "lqr"))
        choice(self.fusion, "fusion", ("fcm", "nearest"))
        self.L_train = tuple(positive(v, "L_train") for v in self.L_train)
        if len(self.L_train) != 2:
            raise FerlValueError(f"L_train must hold two lengths, got {self.L_train!r}")
        self.L_true = positive(self.L_true, "L_true")
        ts = tuple(positive(v, "switch_times", strict=False) for v in self.switch_times)
        if len(ts) != 4 or any(b <= a for a, b in zip(ts, ts[1:])) or \
                positive(self.t_end, "t_end") <= ts[-1]:
            raise FerlValueError(f"switch_times must be 4 increasing times before t_end "
                                 f"({self.t_end}), got {self.switch_times!r}")
        self.switch_times = ts
        self.window = positive(self.window, "window")
        self.train_steps = positive_int(self.train_steps, "train_steps")
        self.seeds_per_center = positive_int(self.seeds_per_center, "seeds_per_center")
        if self.quick and self.bank is None and self.policies == "ddpg":
            self.train_steps = min(self.train_steps, 800)


@dataclass
class SlungLoadResult:
    """What :func:`run_slung_load` measured.

    Attributes
    ----------
    table : dict
        The paper's table: ``{"x"|"y"|"z"|"3d": [RMSE per window]}`` (m)
        for the scheduled flight, windows :data:`WINDOW_LABELS`.
    rows : dict
        The same per controller flown alone: ``{row: {axis: [...]}}``.
    windows : list of (float, float)
    policies : str
        ``"ddpg"`` or ``"lqr"`` (model-based fallback).
    weights : ndarray (2,)
        Ensemble weights at the true plant.
    rollout : ferl_ctrl.RolloutResult
        Rows :data:`ROWS`.
    config : dict
    info : dict
        Training summary, timings, file paths.
    """

    table: dict
    rows: dict
    windows: list
    policies: str
    weights: np.ndarray
    rollout: object = field(repr=False)
    config: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def to_dict(self):
        """JSON-ready summary (no trajectories)."""
        return {"table": self.table, "rows": self.rows, "windows": self.windows,
                "window_labels": list(WINDOW_LABELS), "policies": self.policies,
                "policy_kind": _kind(self.policies), "weights": self.weights.tolist(),
                "config": self.config, "info": self.info}

    def markdown(self):
        """The RMSE table as markdown (the paper's layout plus the wind window)."""
        head = [f"{a:g} <= t < {b:g}" for a, b in self.windows]
        lines = [f"Tracking RMSE (m), {_kind(self.policies)}, true L = "
                 f"{self.config.get('L_true', 0.75)} m", "",
                 "| | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|",
                 "| controller | " + " | ".join(WINDOW_LABELS) + " |"]
        for ax in ("x", "y", "z", "3d"):
            lines.append(f"| {ax} | " + " | ".join(f"{v:.4f}" for v in self.table[ax]) + " |")
        lines += ["", "Each controller alone over the same windows (3-D RMSE, m; wind in the "
                  "last):", "", "| controller | " + " | ".join(head) + " |",
                  "|---" * (len(head) + 1) + "|"]
        for row in ROWS[1:]:
            lines.append(f"| {row} | " + " | ".join(f"{v:.4f}" for v in self.rows[row]["3d"])
                         + " |")
        return "\n".join(lines) + "\n"


def _kind(policies):
    return ("DDPG policies" if policies == "ddpg"
            else "model-based LQR policies (fallback, not RL)")


# ------------------------------------------------------------------------ policies
def lqr_bank(L_values, plant=None, q=SlungLoadConfig.lqr_q, r=SlungLoadConfig.lqr_r):
    """Model-based stand-ins for the RL policies: LQR per length.

    ``ct.dlqr`` on the sampled hover linearisation of the velocity-commanded
    plant at each L (states x..beta_dot), written on the tracking
    observation with the reference velocity as feed-forward:
    :math:`v_c = v_r - K_p e_p - K_v e_v - K_s [\\alpha, \\beta, \\dot\\alpha,
    \\dot\\beta]`.

    Parameters
    ----------
    L_values : sequence of float
        Cable lengths (m).
    plant : ferl_ctrl.Plant, optional
        A :func:`~ferl_ctrl.models.slung_load.tracking_plant`.
    q : sequence of 10 floats, optional
        Diagonal state weights.
    r : float, optional
        Input weight.

    Returns
    -------
    ferl_ctrl.PolicyBank
        :class:`ferl_ctrl.LinearPolicy` members on the tracking observation.

    Examples
    --------
    >>> bank = lqr_bank([0.5, 1.0])
    >>> len(bank), bank[0].K.shape, bank[0].metadata["algo"]
    (2, (3, 13), 'lqr')
    """
    from ..bank import PolicyBank
    from ..models import slung_load as sl
    from ..policy import LinearPolicy

    plant = sl.tracking_plant() if plant is None else plant
    pols, x0 = [], sl.tracking_x0(plant.constants["reference"])
    for L in L_values:
        p = {"L": positive(L, "L")}
        lin = plant.linearize(x0, np.zeros(3), p, dt=plant.dt)
        K, _, _ = ct.dlqr(lin.A[:10, :10], lin.B[:10], np.diag(q), r * np.eye(3))
        K = np.asarray(K)
        Ko = np.hstack([K[:, 0:3], K[:, 5:8], -np.eye(3), K[:, 3:5], K[:, 8:10]])
        meta = {"algo": "lqr", "center": dict(zip(sl.PARAM_NAMES, plant.param_array(p)[0]
                                                  .tolist())),
                "note": "model-based fallback: ct.dlqr on the hover linearisation"}
        pols.append(LinearPolicy(Ko, u_max=plant.constants["v_max"],
                                 observation=sl.TRACKING_OBSERVATION, metadata=meta))
    return PolicyBank(pols)


def train_bank(config, out_dir=None, progress=False):
    """Train the two DDPG policies (:func:`ferl_ctrl.train_policies`).

    The paper's networks (actor 200 -> 100, two-branch critic; the trainer's
    defaults) on :func:`~ferl_ctrl.models.slung_load.tracking_task`; each
    agent keeps its best-evaluated snapshot over the whole budget.  As in the paper (and the shipped
    ``slung-load-L*`` banks) each policy is checked at its own centre only:
    no cell validation plants and no retry round.

    Returns
    -------
    bank : ferl_ctrl.PolicyBank
    report : ferl_ctrl.TrainingReport
    """
    ck = None if out_dir is None else os.path.join(out_dir, "checkpoints")
    bank, report = train_agents(config, checkpoint_dir=ck, progress=progress)
    if out_dir is not None:
        bank.save(os.path.join(out_dir, "bank"))
        report.save(os.path.join(out_dir, "training_report.json"))
    return bank, report


def train_agents(config, repeats=1, executor="serial", n_workers=None, checkpoint_dir=None,
                 progress=False):
    """The agents of :func:`train_bank`, ``repeats`` independent pairs in one lock-step run.

    Centre ``2 r + i`` is the length ``config.L_train[i]`` of repeat ``r``; its
    agent seed is :func:`ferl_ctrl.rl.agent_seed` ``(config.seed, 2 r + i, 0)``,
    so repeat 0 is :func:`train_bank`'s pair.  One batched update serves all
    the agents of a group (how :mod:`~ferl_ctrl.experiments.slung_trials`
    trains its trials).

    Returns
    -------
    bank : ferl_ctrl.PolicyBank
        ``2 repeats`` policies, in centre order.
    report : ferl_ctrl.TrainingReport
    """
    import torch

    from ..models import slung_load as sl
    from ..rl import DDPGConfig
    from ..rl.train import train_policies

    torch.set_num_threads(1)
    task = sl.tracking_task(L=config.L_train[0])
    cfg = DDPGConfig(total_steps=config.train_steps, noise_sigma=config.noise_sigma,
                     threads=1, seed=config.seed,
                     learning_starts=min(1000, config.train_steps // 2))
    centers = [[sl.M_Q, sl.M_L, L] for _ in range(positive_int(repeats, "repeats"))
               for L in config.L_train]
    return train_policies(task, centers, config=cfg, seeds_per_center=config.seeds_per_center,
                          executor=executor, n_workers=n_workers, validation=0, retries=0,
                          checkpoint_dir=checkpoint_dir, progress=progress)


# ------------------------------------------------------------------------ the flight
class _ScheduledController:
    """Per row: policy 0, policy 1 or the ensemble, by the clock."""

    def __init__(self, ensemble, switch_times, modes):
        self.ens = ensemble
        self.t1, self.t2 = switch_times[1], switch_times[2]
        self.modes = np.asarray(modes)          # per row: -1 scheduled, 0, 1 or 2

    def __call__(self, x, psi):
        ex = self.ens.explain(x, psi)
        options = np.concatenate([ex["actions"], ex["u"][None]])     # (3, N, 3)
        t = x[:, -1]
        sched = np.where(t < self.t1 - 1e-9, 0, np.where(t < self.t2 - 1e-9, 1, 2))
        mode = np.where(self.modes < 0, sched, self.modes)
        return options[mode, np.arange(x.shape[0])]


def run_slung_load(config=None, out_dir="out/slung_load"):
    """Run the experiment; write JSON, markdown and the figure.

    Parameters
    ----------
    config : SlungLoadConfig, optional
        The paper's settings by default (trains two DDPG agents unless
        ``config.bank`` names a saved bank).
    out_dir : str or None, optional
        Output folder (created); None writes nothing.

    Returns
    -------
    SlungLoadResult
    """
    from ..bank import PolicyBank
    from ..ensemble import FuzzyEnsemble
    from ..fuzzy import FuzzyPartition
    from ..metrics import tracking_rmse
    from ..models import slung_load as sl
    from ..sim import rollout

    cfg = SlungLoadConfig() if config is None else config
    t_start = time.perf_counter()
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
    info = {}
    wind = sl.gust_wind(start=cfg.switch_times[3], mean=cfg.wind_mean, gust=cfg.wind_gust,
                        period=cfg.wind_period)
    plant = sl.tracking_plant(wind=wind)
    if cfg.policies == "lqr":
        bank = lqr_bank(cfg.L_train, plant, cfg.lqr_q, cfg.lqr_r)
    elif cfg.bank == "pretrained":
        from .. import pretrained

        pres = [pretrained.load(f"slung-load-L{L:.1f}") for L in cfg.L_train]
        bank = PolicyBank([p.bank[0] for p in pres])
        info["bank"] = [p.name for p in pres]
        info["training"] = {"success": [p.manifest["success"] for p in pres],
                            "steps_to_success": [p.manifest["steps_to_success"] for p in pres]}
    elif cfg.bank is not None:
        sl.tracking_task()                          # registers the observation
        bank = PolicyBank.load(cfg.bank)
        info["bank"] = os.fspath(cfg.bank)
        rep = os.path.join(os.path.dirname(os.path.abspath(cfg.bank)), "training_report.json")
        if os.path.exists(rep):
            with open(rep) as f:
                r = json.load(f)
            info["training"] = {k: r.get(k) for k in ("success", "steps_to_success",
                                                      "best_return", "env_steps", "wall_time")}
    else:
        bank, report = train_bank(cfg, out_dir)
        info["training"] = report.summary()
    info["policy_metadata"] = [
        {"center": m.get("center"),
         **{k: m.get(k) for k in ("algo", "seed", "success", "greedy_return", "env_steps")}}
        for m in bank.metadata]
    centers = np.array([[sl.M_Q, sl.M_L, L] for L in cfg.L_train])
    part = FuzzyPartition(centers, space=plant.default_space)
    ens = FuzzyEnsemble(bank, part, fusion=cfg.fusion, agreement_tol=cfg.agreement_tol,
                        param_names=plant.param_names, check_centers=False)
    psi = plant.param_array({"L": cfg.L_true})
    weights = ens.weights(psi)[0]

    ctrl = _ScheduledController(ens, cfg.switch_times, [-1, 0, 1, 2])
    steps = int(round(cfg.t_end / plant.dt))
    x0 = sl.tracking_x0(plant.constants["reference"])
    res = rollout(plant, ctrl, np.repeat(psi, len(ROWS), axis=0), x0, steps)
    if np.any(res.terminated >= 0):
        info["terminated"] = {ROWS[i]: float(res.time[k]) for i, k in
                              enumerate(res.terminated) if k >= 0}
    pos, ref = res.states[:, :, 0:3], res.states[:, :, 10:13]
    rm = tracking_rmse(pos, ref, res.time, window=cfg.window, start=cfg.switch_times[0])
    windows = [(float(a), float(b)) for a, b in zip(rm["t0"], rm["t1"])]
    axes = ("x", "y", "z", "3d")
    table = {ax: [float(v) for v in rm[ax][0]] for ax in axes}
    rows = {row: {ax: [float(v) for v in rm[ax][i]] for ax in axes}
            for i, row in enumerate(ROWS) if i > 0}
    info["wind"] = wind
    info["reference"] = plant.constants["reference"].to_dict()
    c = plant.constants
    info["inner_loop"] = {"k_v": c["k_v"], "k_swing": c["k_swing"], "v_max": c["v_max"],
                          "dt": plant.dt}
    info["max_swing_deg"] = float(np.rad2deg(np.nanmax(np.abs(res.states[0, :, 3:5]))))
    out = SlungLoadResult(table, rows, windows, cfg.policies, weights, res,
                          config=safeio.jsonable(asdict(cfg), "SlungLoadConfig"), info=info)
    if out_dir is not None:
        if cfg.figure:
            info["figure"] = _figure(out, cfg, os.path.join(out_dir, "slung_load.png"))
        info["wall_time"] = time.perf_counter() - t_start
        safeio.write_json(os.path.join(out_dir, "results.json"), out.to_dict())
        safeio.write_file(os.path.join(out_dir, "table.md"), out.markdown())
    info["wall_time"] = time.perf_counter() - t_start
    return out


def _figure(result, cfg, path):
    """x(t) with its reference and phases; the last cycle in 3-D."""
    from ..plotting import figure

    res = result.rollout
    t, s = res.time, res.states[0]
    fig = figure(figsize=(11, 4.2))
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(t, s[:, 10], "k--", lw=1, label="reference")
    ax.plot(t, s[:, 0], "C0", lw=1.2, label="quadrotor x")
    edges = (*cfg.switch_times, cfg.t_end)
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        ax.axvspan(a, b, color=f"C{i + 1}", alpha=0.08, lw=0)
        ax.text((a + b) / 2, 1.02, WINDOW_LABELS[i], transform=ax.get_xaxis_transform(),
                ha="center", fontsize=7)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("x (m)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8)
    ax.set_title(f"x position, true L = {cfg.L_true} m ({_kind(result.policies)})",
                 fontsize=8, pad=14)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    m = t >= cfg.switch_times[3]
    ax3.plot(s[m, 10], s[m, 11], s[m, 12], "k--", lw=1, label="reference")
    ax3.plot(s[m, 0], s[m, 1], s[m, 2], "C0", lw=1.2, label="ensemble + wind")
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.legend(fontsize=8)
    ax3.set_title(f"last cycle, {cfg.switch_times[3]:g} <= t <= {cfg.t_end:g} s", fontsize=8)
    fig.tight_layout()
    safeio.save_figure(fig, path)
    return os.fspath(path)


def main(argv=None):
    """``ferl reproduce slung-load [options]`` (the shipped policies unless told otherwise)."""
    ap = argparse.ArgumentParser(prog="ferl reproduce slung-load",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/slung_load", help="output folder")
    ap.add_argument("--policies", choices=("ddpg", "lqr"), default="ddpg")
    ap.add_argument("--bank", default="pretrained",
                    help="saved PolicyBank folder, or 'pretrained' for the shipped policies "
                         "(default %(default)s; --train trains new ones)")
    ap.add_argument("--train", action="store_true",
                    help="train the two DDPG policies (--train-steps each) instead of loading")
    ap.add_argument("--train-steps", type=int, default=SlungLoadConfig.train_steps)
    ap.add_argument("--seeds-per-center", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="CI mode (no long training)")
    args = ap.parse_args(argv)
    bank = None if args.train else args.bank
    cfg = SlungLoadConfig(policies=args.policies, bank=bank, train_steps=args.train_steps,
                          seeds_per_center=args.seeds_per_center, quick=args.quick)
    res = run_slung_load(cfg, out_dir=args.out)
    print(res.markdown())
    return res

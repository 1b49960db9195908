"""Train and export the shipped policy banks (``ferl train``).

* ``pendulum-c10`` / ``pendulum-c30``: fuzzy c-means over the paper's
  1600-plant grid (l in [6, 8] m, m in [0.5, 2.5] kg, normalised axes), one
  DDPG swing-up policy per centre at the simulation torque limit (50 N m),
  trained in lock-step by :func:`ferl_ctrl.train_policies`;
* ``pendulum-dr``: one DDPG policy with the plant drawn from the same box
  every episode (the paper's domain-randomisation baseline);
* ``slung-load-L0.5`` / ``slung-load-L1.0``: the two tracking policies of the
  slung-load experiment (:mod:`ferl_ctrl.experiments.slung_load`), exported
  from a trained bank folder;
* any plant: ``ferl train --model package.module:function`` clusters the box
  of the task that function returns (its plant's ``default_space``) and trains
  one policy per centre for that task; the manifest records the spec
  (``"model"``), so :func:`ferl_ctrl.pretrained.load` gives the task back
  (importing the module only with ``trusted=True``).

Training is long (minutes to hours on two cores); the shipped banks were made
with exactly these functions and their manifests record the budget, the
seeds and the success of every policy.
"""

import argparse
import os
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from .. import pretrained
from ..cells import VALIDATION
from ..checks import choice, positive, positive_int

__all__ = ["PretrainConfig", "ALGOS", "check_box", "pendulum_box", "check_algo",
           "default_total_steps", "model_grid",
           "train_pendulum_bank", "refine_pendulum_bank", "train_pendulum_dr",
           "export_slung_load", "evaluate_task_bank", "task_markdown", "HELDOUT_SEED",
           "main"]

HELDOUT_SEED = 20261224
"""Seed of the held-out plants and start states of :func:`evaluate_task_bank`
(``numpy.random.default_rng(20261224)``), distinct from the training seeds (cell
validation ``SeedSequence([seed, 0xCE11])``, agents ``SeedSequence([seed, centre,
index])``) and from the validity maps' :data:`ferl_ctrl.validity.VALIDITY_SEED`."""


@dataclass
class PretrainConfig:
    """Settings of a pendulum bank.

    The fields named as a field of the learner's config (:class:`~ferl_ctrl.rl.DDPGConfig`
    or :class:`~ferl_ctrl.rl.QLearningConfig`: ``total_steps``, ``seed``, ...) are passed
    to it; a :class:`~ferl_ctrl.experiments.trials.TrialsConfig` holds one as ``bank``.
    The options of ``ferl train`` and of the trials runner are made from these fields.

    Examples
    --------
    >>> cfg = PretrainConfig()
    >>> cfg.n_clusters, cfg.algo, cfg.total_steps, cfg.train_on
    (10, 'ddpg', 60000, 'center')
    >>> cfg = PretrainConfig(n_clusters=30, algo="qlearning", train_on="cell")
    >>> cfg.total_steps, cfg.train_on                # the Q-learning budget
    (400000, 'cell')
    >>> PretrainConfig(total_steps=100)
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: total_steps=100 is less than one 400-step ...
    """

    n_clusters: int = 10
    """Fuzzy clusters = policies, at least 2 (the paper: 10 and 30)."""
    u_max: float = 50.0
    """Torque limit of the pendulum in N m (the paper's simulations use 50; a model's task
    brings its own)."""
    total_steps: int = None
    """Environment steps per agent; the DR policy gets K x this (None: 60000 for DDPG,
    400000 for Q-learning)."""
    algo: str = "ddpg"
    """Learner of the local policies: "ddpg" (the paper's main one) or "qlearning"
    (tabular, :func:`ferl_ctrl.rl.train_qlearning`; the paper's second)."""
    qlearning: dict = None
    """Further :class:`~ferl_ctrl.rl.QLearningConfig` fields when ``algo="qlearning"``
    (e.g. ``{"bins": [41, 41], "n_actions": 9}``; None: its defaults); on the command
    line KEY=VALUE with VALUE in JSON, e.g. bins=[41,41] or n_actions=9 (repeat for
    several)."""
    seeds_per_center: int = 1
    """Agents per centre, the best on its cell is kept."""
    seed: int = 0
    """Base seed of the trainer (a training trial)."""
    fcm_seed: int = 0
    """Seed of fuzzy c-means (kept fixed across trials: same partition, new policies)."""
    grid: int = 40
    """Plants per axis of the clustered grid (40: the paper's 1600)."""
    q: float = 2.0
    """Fuzzifier of fuzzy c-means."""
    updates_per_step: int = 2
    """Gradient updates per environment step (DDPGConfig's default; 1 is plain DDPG)."""
    validation: int = VALIDATION
    """Validation plants per centre drawn from its fuzzy cell (0: the centre only, the
    paper); the DR policy gets K x this."""
    train_on: str = "center"
    """Where each episode's plant comes from: "center" (the paper) or "cell"."""
    patience: int = 10
    """Stop an agent after this many evaluations in a row at 100 % validation success
    (0: the whole budget)."""
    settle_after: int = 0
    """Stop an agent once its kept snapshot passes all its validation plants and this many
    evaluations have not beaten it (``settle_after`` of :class:`~ferl_ctrl.rl.DDPGConfig`;
    0: off)."""
    budget: str = "agent"
    """How a bank's lock-step group spends its steps: "agent" (each agent stops at
    ``total_steps``) or "pooled" (the steps agents leave by stopping early go to those still
    training; ``budget`` of :class:`~ferl_ctrl.rl.DDPGConfig`)."""
    pool_cap: float = 2.0
    """With budget "pooled": the most steps one agent may take, as a multiple of
    ``total_steps``."""
    retries: int = 1
    """Rounds of retraining, with new seeds, the centres that fail a validation plant (0:
    none)."""
    success_margin: float = 0.0
    """Seconds before the test's deadline by which validation asks each success to arrive
    (``success_margin`` of :class:`~ferl_ctrl.rl.DDPGConfig`; 0: the task's own test)."""
    threads: int = 1
    """torch threads of the trainer."""
    target_failure: float = None
    """Refine (:func:`ferl_ctrl.refine_ensemble`) until the validation failure is at most
    this, e.g. 0.5% or 0.005."""
    refine_budget: int = None
    """Environment steps the refinement may spend (None: 4 x total_steps)."""
    refine_action: str = "auto"
    """Moves of the refinement: "auto" (per cell: focus, then retrain or add), "focus",
    "add" or "retrain" (see :func:`ferl_ctrl.refine_ensemble`)."""
    refine_agreement: float = 0.5
    """Agreement threshold of the refined ensemble, a fraction of the action range (None:
    off); the trials evaluate with 0.5."""
    refine_validation: int = 1000
    """Random plants where the refinement looks for failures and judges its moves (never
    the test grid)."""
    refine_check: int = None
    """Random check plants on which the refinement decides to stop (None: as many as
    refine_validation; 0: stop on the validation plants)."""
    features: str = None
    """Coordinates of clustering and memberships: None (normalised l, m; the paper) or a
    name of :data:`ferl_ctrl.features.FEATURES`, e.g. "pendulum_dimensionless"."""
    box: dict = None
    """Parameter box ``{"l": (lo, hi), "m": (lo, hi)}`` clustered (and randomised by DR),
    on the command line l=LO:HI,m=LO:HI (None: the paper's l in [6, 8] m, m in [0.5, 2.5]
    kg, :func:`pendulum_box`)."""
    model: str = None
    """A model spec ``package.module:function`` whose function returns the task (any
    plant; :func:`ferl_ctrl.pretrained.model_task`; the module is imported, i.e. its code
    runs; None: the pendulum swing-up).  Its plant's box
    is clustered on :func:`model_grid` points (``grid`` per axis for d <= 2); ``u_max``,
    ``box`` and ``features`` are the pendulum's and are refused with it."""

    def __post_init__(self):
        from ..exceptions import FerlValueError

        self.box = check_box(self.box)
        if self.model is not None:
            self.model = pretrained.check_model_spec(self.model, "model")
            bad = [n for n, v in (("box", self.box), ("features", self.features)) if v]
            if bad:
                raise FerlValueError(f"{', '.join(bad)} belong to the pendulum; with "
                                     f"model={self.model!r} the task's own plant and box "
                                     f"are used: leave {', '.join(bad)} out")

        self.n_clusters = positive_int(self.n_clusters, "n_clusters", 2)
        self.algo, self.qlearning = check_algo(self.algo, self.qlearning)
        if self.total_steps is None:
            self.total_steps = default_total_steps(self.algo)
        self.total_steps = positive_int(self.total_steps, "total_steps")
        if self.total_steps < 400:
            raise FerlValueError(
                f"total_steps={self.total_steps} is less than one 400-step swing-up episode; "
                "give at least 400"
            )
        self.seeds_per_center = positive_int(self.seeds_per_center, "seeds_per_center")
        self.validation = positive_int(self.validation, "validation", minimum=0)
        self.patience = positive_int(self.patience, "patience", minimum=0)
        self.settle_after = positive_int(self.settle_after, "settle_after", minimum=0)
        from ..rl.ddpg_config import BUDGETS

        choice(self.budget, "budget", BUDGETS)
        self.pool_cap = positive(self.pool_cap, "pool_cap")
        self.success_margin = positive(self.success_margin, "success_margin", strict=False)
        self.retries = positive_int(self.retries, "retries", minimum=0)
        self.grid = positive_int(self.grid, "grid", 2)
        self.u_max = positive(self.u_max, "u_max")
        self.updates_per_step = positive_int(self.updates_per_step, "updates_per_step")
        self.refine_validation = positive_int(self.refine_validation, "refine_validation")
        if self.refine_check is not None:
            self.refine_check = positive_int(self.refine_check, "refine_check", minimum=0)
        from ..features import check_features

        self.features = check_features(self.features)
        from ..refine import ACTIONS

        if self.refine_action not in ACTIONS:
            raise FerlValueError(f"refine_action must be one of {list(ACTIONS)}, got "
                                 f"{self.refine_action!r}")
        if self.refine_budget is not None:
            self.refine_budget = positive_int(self.refine_budget, "refine_budget", minimum=0)
        if self.train_on not in ("center", "cell"):
            raise FerlValueError(f"train_on must be 'center' or 'cell', got {self.train_on!r}")
        if self.target_failure is not None and not 0 <= self.target_failure < 1:
            raise FerlValueError(
                f"target_failure is a share in [0, 1) (0.005 = 0.5 %), got {self.target_failure!r}"
            )
        if self.target_failure is not None and self.algo != "ddpg":
            raise FerlValueError(f"refinement (target_failure) trains DDPG policies; it needs "
                                 f"algo='ddpg', got algo={self.algo!r}")


ALGOS = ("ddpg", "qlearning")
"""Learners a pendulum bank can be trained with."""


def check_box(box):
    """A pendulum parameter box checked: None or ``{"l": [lo, hi], "m": [lo, hi]}``.

    Both bounds of each parameter must be finite and positive with ``lo < hi``;
    the result has lists of floats (as the JSON of a manifest stores it).

    Examples
    --------
    >>> check_box(None) is None
    True
    >>> check_box({"m": (0.5, 2.5), "l": (1, 8)})
    {'l': [1.0, 8.0], 'm': [0.5, 2.5]}
    >>> check_box({"l": (1, 8)})
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: box must give bounds for exactly l and m, ...
    """
    from ..exceptions import FerlValueError

    if box is None:
        return None
    if not isinstance(box, dict) or set(box) != {"l", "m"}:
        raise FerlValueError(f"box must give bounds for exactly l and m, e.g. "
                             f"{{'l': [1, 8], 'm': [0.5, 2.5]}}, got {box!r}")
    out = {}
    for name in ("l", "m"):
        try:
            lo, hi = (float(v) for v in box[name])
        except (TypeError, ValueError) as err:
            raise FerlValueError(f"box[{name!r}] must be two numbers (lo, hi), got "
                                 f"{box[name]!r}") from err
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise FerlValueError(f"box[{name!r}] must be finite with 0 < lo < hi, got "
                                 f"{[lo, hi]}")
        out[name] = [lo, hi]
    return out


def pendulum_box(box=None):
    """The :class:`~ferl_ctrl.ParameterSpace` of a pendulum box (None: the paper's).

    Examples
    --------
    >>> pendulum_box()
    ParameterSpace(l=(6, 8), m=(0.5, 2.5))
    >>> pendulum_box({"l": [1, 8], "m": [0.5, 2.5]})
    ParameterSpace(l=(1, 8), m=(0.5, 2.5))
    """
    from ..models import pendulum
    from ..params import ParameterSpace

    box = check_box(box)
    if box is None:
        return pendulum.default_space()
    return ParameterSpace(l=tuple(box["l"]), m=tuple(box["m"]))


def check_algo(algo, qlearning=None):
    """``(algo, qlearning)`` checked: a name of :data:`ALGOS` and a dict of QLearningConfig
    fields (only with ``"qlearning"``; ``total_steps`` and ``seed`` come from the caller's
    own fields).

    Examples
    --------
    >>> check_algo("ddpg")
    ('ddpg', None)
    >>> check_algo("qlearning", {"bins": [41, 41], "n_actions": 9})
    ('qlearning', {'bins': [41, 41], 'n_actions': 9})
    >>> check_algo("ddpg", {"bins": [41, 41]})
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: qlearning options are for algo='qlearning', ...
    """
    from ..exceptions import FerlValueError

    if algo not in ALGOS:
        raise FerlValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    if qlearning is None:
        return algo, None
    if algo != "qlearning":
        raise FerlValueError(f"qlearning options are for algo='qlearning', got algo={algo!r}")
    if not isinstance(qlearning, dict):
        raise FerlValueError(f"qlearning must be a dict of QLearningConfig fields, got "
                             f"{type(qlearning).__name__}")
    from dataclasses import fields

    from ..rl.qlearning import QLearningConfig

    known = {f.name for f in fields(QLearningConfig)} - {"total_steps", "seed"}
    bad = sorted(set(qlearning) - known)
    if bad:
        raise FerlValueError(f"unknown qlearning options {bad}; accepted: {sorted(known)} "
                             f"(total_steps and seed are set by the bank's own fields)")
    QLearningConfig(**qlearning)                         # the values are checked there
    return algo, dict(qlearning)


def model_grid(space, grid=40):
    """Clustering points of a model's box: ``grid`` per axis up to d = 2, about 1728 beyond.

    A full-factorial grid of ``grid`` points per axis for one or two
    parameters (the paper's 1600 for the pendulum); for d >= 3 the points per
    axis are ``round(1728 ** (1 / d))`` (12 for three parameters), so fuzzy
    c-means stays fast.

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> model_grid(fc.ParameterSpace(a=(0, 1), b=(0, 1))).shape
    (1600, 2)
    >>> model_grid(fc.ParameterSpace(a=(0, 1), b=(0, 1), c=(1, 2))).shape
    (1728, 3)
    """
    d = len(space.names)
    return space.grid(grid if d <= 2 else max(2, int(round(1728 ** (1.0 / d)))))


def default_total_steps(algo):
    """Environment steps per agent when none are given: 60 000 (DDPG), 400 000 (Q-learning).

    Examples
    --------
    >>> default_total_steps("ddpg"), default_total_steps("qlearning")
    (60000, 400000)
    """
    if algo == "qlearning":
        from ..rl.qlearning import QLearningConfig

        return QLearningConfig.total_steps
    return 60_000


def _agreement(cfg):
    """The refined ensemble's agreement keywords (as the trials evaluate it)."""
    if cfg.refine_agreement is None:
        return {"agreement_tol": None}
    return {"agreement_tol": cfg.refine_agreement, "agreement_units": "range"}


def _agent_config(cfg, algo=None):
    """The learner's configuration of a bank: DDPGConfig or QLearningConfig (``algo``;
    None: the bank's), given every field of ``cfg`` that has a learner field's name
    (``total_steps``, ``seed``, and for DDPG ``updates_per_step``, ``patience``,
    ``settle_after``, ``budget``, ``pool_cap``, ``success_margin``, ``threads``)."""
    from dataclasses import fields

    from ..rl.ddpg_config import DDPGConfig
    from ..rl.qlearning import QLearningConfig

    cls, opts = DDPGConfig, {}
    if (algo or cfg.algo) == "qlearning":
        cls, opts = QLearningConfig, {"stop_on_success": False, **(cfg.qlearning or {})}
    return cls(**{f.name: getattr(cfg, f.name) for f in fields(cls) if hasattr(cfg, f.name)},
               **opts)


def _pretrain_dict(cfg):
    """The config as the manifest stores it (a model bank drops the pendulum's fields)."""
    out = asdict(cfg)
    if cfg.model is None:
        out.pop("model")
    else:
        for name in ("u_max", "box", "features"):
            out.pop(name)
    return out


def _manifest(kind, cfg, task, report, extra=None):
    out = {"name": kind, "task": task.name, "algo": report.algo,
           "pretrain": _pretrain_dict(cfg),
           "config": report.config, "centers": np.asarray(report.centers).tolist(),
           "param_names": list(report.param_names),
           "success": np.asarray(report.success).tolist(),
           "steps_to_success": np.asarray(report.steps_to_success).tolist(),
           "env_steps": np.asarray(report.env_steps).tolist(),
           "env_steps_total": int(np.asarray(report.env_steps).sum()),
           "per_center": report.to_dict()["per_center"],
           "train_on": report.train_on,
           "wall_time_s": float(report.wall_time),
           "timing_s": {k: float(v) for k, v in (report.timing or {}).items()},
           "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    out.update(extra or {})
    return out


def train_pendulum_bank(out_dir, config=None, executor="serial", checkpoint_dir=None,
                        progress=True):
    """Cluster the pendulum box (or a model's) and train one DDPG policy per centre.

    Parameters
    ----------
    out_dir : str
        Folder written in the shipped layout (:func:`ferl_ctrl.pretrained.save`).
    config : PretrainConfig, optional
        With ``model`` set, the task of that spec and its plant's box (the
        bank is named ``<plant>-c<K>`` and its manifest records the spec).
    executor : str, optional
        See :func:`ferl_ctrl.train_policies`.
    checkpoint_dir : str, optional
        Resumable checkpoints.
    progress : bool, optional

    Returns
    -------
    ferl_ctrl.pretrained.Pretrained
    """
    from ..fuzzy import fcm
    from ..models import pendulum
    from ..rl.train import train_policies

    cfg = config or PretrainConfig()
    pretrained.check_target(out_dir)               # refuse a bad --out before hours of training
    if cfg.model is not None:
        task = pretrained.model_task(cfg.model, "model")
        space = task.plant.default_space
        points = model_grid(space, cfg.grid)
        kind = f"{task.plant.name}-c{cfg.n_clusters}"
    else:
        task = pendulum.swingup_task(u_max=cfg.u_max)
        space = pendulum_box(cfg.box)
        points = space.grid(cfg.grid)
        kind = f"pendulum-c{cfg.n_clusters}"
    features = None
    if cfg.features is not None:
        from ..features import get_feature_map

        kw = {"u_max": cfg.u_max} if cfg.features == "pendulum_dimensionless" else {}
        features = get_feature_map(cfg.features, **kw)
    part = fcm(points, cfg.n_clusters, q=cfg.q, space=space, seed=cfg.fcm_seed,
               features=features)
    bank, report = train_policies(task, part, algo=cfg.algo, config=_agent_config(cfg),
                                  seeds_per_center=cfg.seeds_per_center, executor=executor,
                                  checkpoint_dir=checkpoint_dir, progress=progress,
                                  validation=cfg.validation, train_on=cfg.train_on,
                                  retries=cfg.retries)
    extra = {}
    if cfg.target_failure is not None:
        from ..refine import refine_ensemble

        budget = cfg.refine_budget if cfg.refine_budget is not None else 4 * cfg.total_steps
        bank, part, history = refine_ensemble(
            task, part, bank, target=cfg.target_failure, budget=budget,
            n_validation=cfg.refine_validation, n_check=cfg.refine_check,
            config=_agent_config(cfg, "ddpg"),
            cell_validation=cfg.validation, action=cfg.refine_action, executor=executor,
            progress=progress, **_agreement(cfg))
        extra = {"refinement": history,
                 "env_steps_total": int(np.asarray(report.env_steps).sum())
                 + int(history[-1]["env_steps"])}
    if cfg.model is not None:
        extra = {**extra, "model": cfg.model, "space": space.bounds}
    manifest = _manifest(kind, cfg, task, report, extra)
    pretrained.save(out_dir, bank, part, manifest)
    return pretrained.load(manifest["name"], path=out_dir, task=task)


def refined_per_center(rows, history):
    """The per-centre table of a bank after the moves of a refinement.

    Parameters
    ----------
    rows : list of dict or None
        The first stage's ``per_center`` rows (one per centre), each given
        ``"stage": "train"``; None when the source manifest has none (then
        only the refinement's rows are known and the others are None).
    history : list of dict
        :func:`ferl_ctrl.refine_ensemble`'s history.

    Returns
    -------
    list of dict or None
        One row per centre of the refined bank, in bank order: a kept
        ``"add"`` appends its agent's row, a kept ``"focus"`` or ``"retrain"``
        replaces the cell's; each refined row has ``"stage": "refine round r"``.
        None when the source had no rows and nothing was kept.

    Examples
    --------
    >>> from ferl_ctrl.experiments.pretrain import refined_per_center
    >>> rows = [{"cell_success": 0.9}, {"cell_success": 1.0}]
    >>> hist = [{"round": 0, "action": "add", "kept": "new",
    ...          "per_center": {"cell_success": 1.0}}, {"round": 1}]
    >>> [r["stage"] for r in refined_per_center(rows, hist)]
    ['train', 'train', 'refine round 0']
    """
    kept = [h for h in history if h.get("kept") == "new" and "per_center" in h]
    if rows is None and not kept:
        return None
    if rows is None:
        rows = [None] * int(history[0]["n_clusters"])
    out = [None if r is None else {**r, "stage": "train"} for r in rows]
    for h in kept:
        row = {**h["per_center"], "stage": f"refine round {h['round']}"}
        if h["action"] == "add":
            out.append(row)
        else:
            out[int(h["cell"])] = row
    return out


def refine_pendulum_bank(source, out_dir, config=None, executor="serial", progress=True):
    """Refine a saved pendulum bank (:func:`ferl_ctrl.refine_ensemble`) without retraining it.

    Parameters
    ----------
    source : str
        A shipped name (e.g. ``"pendulum-c10"``) or a folder in the shipped
        layout; it must hold a partition.
    out_dir : str
        Where the refined bank goes (may not be ``source``'s folder when that
        is a shipped bank being read).
    config : PretrainConfig, optional
        ``target_failure`` (default 0.5 %), ``refine_budget`` (default 4 x
        ``total_steps``), ``refine_validation`` and the DDPG settings of the
        new agents; ``u_max`` must be the bank's.
    executor : str, optional
    progress : bool, optional

    Returns
    -------
    ferl_ctrl.pretrained.Pretrained
        Its manifest is the source's, with ``refinement`` (the history),
        ``refined_from``, the new ``centers``, the summed ``env_steps_total``
        and ``per_center`` describing the refined bank
        (:func:`refined_per_center`); the per-agent arrays (``success``,
        ``env_steps``, ...) stay the first stage's.
    """
    from ..exceptions import FerlValueError
    from ..models import pendulum
    from ..refine import refine_ensemble

    cfg = config or PretrainConfig(target_failure=0.005)
    pretrained.check_target(out_dir)
    pre = pretrained.load_ref(source, "source")
    if pre.partition is None or pre.partition.space is None:
        raise FerlValueError(f"{source!r} holds no partition with a space; refinement needs one")
    u_bank = (pre.manifest.get("pretrain") or {}).get("u_max", cfg.u_max)
    if float(u_bank) != float(cfg.u_max):
        raise FerlValueError(f"{source!r} was trained at u_max={u_bank}, but the refinement "
                             f"asks for u_max={cfg.u_max}; pass --u-max {u_bank}")
    task = pendulum.swingup_task(u_max=cfg.u_max)
    target = 0.005 if cfg.target_failure is None else cfg.target_failure
    budget = cfg.refine_budget if cfg.refine_budget is not None else 4 * cfg.total_steps
    t0 = time.perf_counter()
    bank, part, history = refine_ensemble(
        task, pre.partition, pre.bank, target=target, budget=budget,
        n_validation=cfg.refine_validation, n_check=cfg.refine_check,
        config=_agent_config(cfg, "ddpg"),
        cell_validation=cfg.validation, action=cfg.refine_action, executor=executor,
        progress=progress, **_agreement(cfg))
    manifest = dict(pre.manifest)
    manifest.update(
        name=f"pendulum-c{part.n_clusters}", refined_from=pre.name,
        per_center=refined_per_center(pre.manifest.get("per_center"), history),
        centers=np.asarray(part.centers).tolist(), refinement=history,
        refine_config={"target_failure": target, "budget": budget,
                       "n_validation": cfg.refine_validation,
                       "n_check": (cfg.refine_validation if cfg.refine_check is None
                                   else cfg.refine_check),
                       "validation": cfg.validation,
                       "action": cfg.refine_action, "agreement": cfg.refine_agreement,
                       "seed": cfg.seed, "total_steps": cfg.total_steps},
        refine_wall_time_s=time.perf_counter() - t0,
        env_steps_total=int(pre.manifest.get("env_steps_total", 0))
        + int(history[-1]["env_steps"]),
        created=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    pretrained.save(out_dir, bank, part, manifest)
    return pretrained.load(manifest["name"], path=out_dir)


def train_pendulum_dr(out_dir, config=None, checkpoint_dir=None, progress=True):
    """Train the domain-randomisation baseline over the pendulum box."""
    cfg = config or PretrainConfig(n_clusters=2)
    return train_pendulum_dr_seeds([out_dir], [cfg], checkpoint_dir=checkpoint_dir,
                                   progress=progress)[0]


def train_pendulum_dr_seeds(out_dirs, configs, checkpoint_dir=None, executor="serial",
                            progress=True):
    """Train several DR baselines, one per configuration, in one lock-step run.

    Each bank equals the one :func:`train_pendulum_dr` writes for its
    configuration alone (``train_policies(..., dr_seeds=...)``): the seeds
    share the batched updates instead of a process each.

    Parameters
    ----------
    out_dirs : sequence of str
        One bank folder per configuration.
    configs : sequence of PretrainConfig
        Equal but for ``seed``.
    checkpoint_dir : str, optional
        Resumable checkpoints of the whole run.
    executor : str, optional
        See :func:`ferl_ctrl.train_policies` (``"processes"``: the seeds split
        over the cores).
    progress : bool, optional

    Returns
    -------
    list of ferl_ctrl.pretrained.Pretrained

    Notes
    -----
    With several seeds, each manifest's ``wall_time_s`` is the run's wall
    time shared by env steps (what the seed cost at the run's throughput), and
    ``lockstep`` records the run (its seeds and whole wall time).
    """
    from ..bank import PolicyBank
    from ..exceptions import FerlValueError
    from ..models import pendulum
    from ..rl.train import train_policies

    configs, out_dirs = list(configs), [os.fspath(d) for d in out_dirs]
    if not configs or len(configs) != len(out_dirs):
        raise FerlValueError(f"give one bank folder per configuration, got {len(out_dirs)} "
                             f"folders for {len(configs)} configurations")
    base = replace(configs[0], seed=0)
    for c in configs:
        if replace(c, seed=0) != base:
            raise FerlValueError(f"the configurations of one DR run may differ only in seed; "
                                 f"{asdict(c)} differs from {asdict(configs[0])}")
        if c.algo != "ddpg":
            raise FerlValueError(f"the DR baseline is one DDPG policy; it needs "
                                 f"algo='ddpg', got algo={c.algo!r}")
    for d in out_dirs:
        pretrained.check_target(d)
    task = pendulum.swingup_task(u_max=base.u_max)
    bank, report = train_policies(task, None, algo="dr", config=_agent_config(configs[0], "ddpg"),
                                  space=pendulum_box(base.box), executor=executor,
                                  checkpoint_dir=checkpoint_dir, progress=progress,
                                  validation=base.validation,
                                  dr_seeds=[c.seed for c in configs])
    kept = report.env_steps.sum(axis=1).astype(float)
    share = kept / kept.sum() if kept.sum() > 0 else np.full(len(kept), 1 / len(kept))
    run = {"seeds": [int(c.seed) for c in configs], "wall_time_s": float(report.wall_time),
           "executor": executor}
    extra = {"space": pendulum_box(base.box).bounds}
    if len(configs) > 1:
        extra["lockstep"] = run
    out = []
    for j, (cfg, d) in enumerate(zip(configs, out_dirs)):
        manifest = _manifest("pendulum-dr", cfg, task,
                             report.rows(j, wall_time=share[j] * report.wall_time), extra)
        manifest["pretrain"].pop("n_clusters")
        pretrained.save(d, PolicyBank([bank[j]]), None, manifest)
        out.append(pretrained.load("pendulum-dr", path=d))
    return out


def export_slung_load(bank_dir, out_root=None):
    """Split a two-policy slung-load bank into ``slung-load-L<L>`` entries.

    Parameters
    ----------
    bank_dir : str
        A :class:`ferl_ctrl.PolicyBank` folder whose policies carry a
        ``"center"`` with ``L`` in their metadata.
    out_root : str, optional
        Where the entries go (the shipped folder by default).

    Returns
    -------
    list of str
        The names written.
    """
    from ..bank import PolicyBank

    bank = PolicyBank.load(bank_dir)
    names = []
    for pol in bank:
        meta = dict(pol.metadata)
        center = meta["center"]
        L = float(center["L"])
        name = f"slung-load-L{L:.1f}"
        manifest = {"name": name, "task": "slung_load_tracking", "algo": meta.get("algo"),
                    "center": center, "success": meta.get("success"),
                    "steps_to_success": meta.get("steps_to_success"),
                    "config": meta.get("config"), "source": os.path.basename(bank_dir)}
        pretrained.save(os.path.join(out_root or pretrained.root(), name), PolicyBank([pol]),
                        None, manifest)
        names.append(name)
    return names


def _share(text):
    """``"0.5%"`` -> 0.005, ``"0.005"`` -> 0.005 (argparse type)."""
    t = str(text).strip()
    try:
        return float(t[:-1]) / 100 if t.endswith("%") else float(t)
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"expected a share such as 0.5% or 0.005, got {text!r}") from err


def _q_option(text):
    """``KEY=VALUE`` of a QLearningConfig field; VALUE is JSON (``bins=[41,41]``)."""
    import json

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (e.g. n_actions=9), got {text!r}")
    try:
        return key.strip(), json.loads(value)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(
            f"the value of {key!r} must be JSON (a number, [41, 41], true), got "
            f"{value!r}") from err


class _QOptions(argparse.Action):
    def __call__(self, parser, namespace, value, option_string=None):
        opts = dict(getattr(namespace, self.dest, None) or {})
        opts[value[0]] = value[1]
        setattr(namespace, self.dest, opts)


TRAINING = ("algo", "qlearning", "total_steps", "train_on", "validation", "retries",
            "settle_after", "budget", "pool_cap", "success_margin", "features")
"""The :class:`PretrainConfig` fields that ``ferl train`` and the trials runner both expose."""
REFINING = ("target_failure", "refine_budget", "refine_action", "refine_validation",
            "refine_check")
"""The refinement fields, also exposed by both."""


def add_bank_options(ap, *names):
    """Add the options of the :class:`PretrainConfig` fields ``names``, in this order.

    The one table of option names of a bank's settings (``n_clusters`` is
    ``--clusters``, ``total_steps`` ``--steps``, ``qlearning`` ``--q-option``,
    the others their field's name); help and default come from the field
    (:func:`~ferl_ctrl.experiments.cli_args.add_config_options`).

    Returns
    -------
    list of str
        The fields added.
    """
    from ..features import FEATURES
    from ..refine import ACTIONS
    from .cli_args import add_config_options

    flags = {"n_clusters": "--clusters", "total_steps": "--steps", "qlearning": "--q-option"}
    kw = {"model": {"type": str, "metavar": "package.module:function"},
          "algo": {"choices": list(ALGOS)}, "total_steps": {"type": int},
          "qlearning": {"type": _q_option, "action": _QOptions, "metavar": "KEY=VALUE"},
          "train_on": {"choices": ["center", "cell"]}, "success_margin": {"metavar": "SECONDS"},
          "budget": {"choices": ["agent", "pooled"]},
          "features": {"type": str, "choices": sorted(FEATURES)},
          "target_failure": {"type": _share}, "refine_budget": {"type": int},
          "refine_action": {"choices": list(ACTIONS)}, "refine_check": {"type": int},
          "box": {"type": str, "metavar": "l=LO:HI,m=LO:HI"}}
    return add_config_options(ap, PretrainConfig, {
        n: (flags.get(n, "--" + n.replace("_", "-")), kw.get(n, {})) for n in names})


def main(argv=None):
    """``ferl train``: train a pendulum bank, the DR baseline, or a bank of any ``--model``."""
    from .cli_args import FerlArgumentParser, plain_text

    ap = FerlArgumentParser(prog="ferl train", description=plain_text(__doc__.splitlines()[0]))
    names = add_bank_options(ap, "model", "n_clusters")
    ap.add_argument("--dr", action="store_true", help="train the DR baseline instead")
    names += add_bank_options(ap, *TRAINING, "seeds_per_center", "seed", "u_max",
                              "updates_per_step", "patience", *REFINING)
    ap.add_argument("--from", dest="source", default=None, metavar="BANK",
                    help="refine this saved bank (folder or shipped name) instead of training "
                         "one; needs --target-failure")
    ap.add_argument("--executor", default="serial", choices=["serial", "processes", "ray"],
                    help="where the agents train")
    ap.add_argument("--checkpoint-dir", default=None,
                    help="resumable checkpoints here (a rerun continues)")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--keep-partial", action="store_true",
                    help="keep a bank some of whose policies fail their own centre (exit 0); "
                         "without it such a run exits with status 1, says which centres "
                         "failed and leaves --out as it was")
    args = ap.parse_args(argv)
    given = {n: getattr(args, n) for n in names if hasattr(args, n)}
    if "model" in given:
        bad = [o for o, n in (("--dr", args.dr), ("--from", args.source is not None),
                              ("--u-max", "u_max" in given),
                              ("--features", "features" in given)) if n]
        if bad:
            ap.error(f"{', '.join(bad)} belong to the pendulum banks; with --model the "
                     f"task's own plant, force limits and box are used: leave "
                     f"{', '.join(bad)} out")
    cfg = PretrainConfig(**{**given, "n_clusters": 2} if args.dr else given)
    if args.source is not None:
        if args.dr or cfg.target_failure is None:
            ap.error("--from refines a bank: give --target-failure, and not --dr")
        pre = refine_pendulum_bank(args.source, args.out, cfg, executor=args.executor)
        last = pre.manifest["refinement"][-1]
        check = last.get("check_failure")
        print(f"{pre.manifest['name']}: validation failure {last['failure']:.2%}"
              + ("" if check is None else f", check {check:.2%}")
              + f" after {last['env_steps']} env steps ({last['action']}) -> {args.out}")
        return 0
    import shutil
    import sys
    import tempfile

    pretrained.check_target(args.out)               # refuse a bad --out before training
    staging = tempfile.mkdtemp(prefix="ferl-train-")    # --out stays untouched until the end
    try:
        if args.dr:
            pre = train_pendulum_dr(staging, cfg, checkpoint_dir=args.checkpoint_dir)
        else:
            pre = train_pendulum_bank(staging, cfg, executor=args.executor,
                                      checkpoint_dir=args.checkpoint_dir)
        failed = failed_centres(pre.manifest)
        n = len(pre.bank)
        if failed and not args.keep_partial:
            where = "; ".join(f"centre {k} ({_centre_text(c)})" for k, c in failed[:5])
            more = f" and {len(failed) - 5} more" if len(failed) > 5 else ""
            resume = (f"rerun with the same --checkpoint-dir {args.checkpoint_dir!r} and "
                      f"--keep-partial to keep it without training again, "
                      if args.checkpoint_dir else "")
            print(f"ferl: error: {len(failed)} of {n} policies fail their own centre "
                  f"({where}{more}) after {cfg.total_steps} env steps per agent, so the "
                  f"bank is partial and was not written to {args.out!r}; train longer "
                  f"(--steps) or with more agents per centre (--seeds-per-center), "
                  f"{resume}or give --keep-partial to keep a partial bank",
                  file=sys.stderr)
            return 1
        pretrained.save(args.out, pre.bank, pre.partition, pre.manifest, pre.validity)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    kept = f" (partial bank kept: centres {[k for k, _ in failed]} fail their own centre)" \
        if failed else ""
    goal = "swing up" if cfg.model is None else "succeed on"
    print(f"{pre.manifest['name']}: {n - len(failed)}/{n} policies {goal} their own "
          f"centre{kept} -> {args.out}")
    return 0


def failed_centres(manifest):
    """The centres whose policy fails its own centre plant, from a bank's manifest.

    Parameters
    ----------
    manifest : dict
        A training manifest: its ``per_center`` rows (``center_success``), or
        else its ``success`` (K x agents) table.

    Returns
    -------
    list of (int, dict)
        ``(index, centre parameters)`` of each failing centre, in order.

    Examples
    --------
    >>> failed_centres({"per_center": [
    ...     {"center": {"l": 6.5, "m": 1.0}, "center_success": True},
    ...     {"center": {"l": 7.5, "m": 2.0}, "center_success": False}]})
    [(1, {'l': 7.5, 'm': 2.0})]
    >>> failed_centres({"success": [[False, True], [False, False]], "centers": [[6, 1], [8, 2]],
    ...                 "param_names": ["l", "m"]})
    [(1, {'l': 8, 'm': 2})]
    """
    rows = manifest.get("per_center")
    if rows:
        return [(k, dict(r.get("center") or {})) for k, r in enumerate(rows)
                if not r.get("center_success", True)]
    names = manifest.get("param_names") or []
    centres = manifest.get("centers") or []
    return [(k, dict(zip(names, centres[k])) if k < len(centres) else {})
            for k, s in enumerate(manifest.get("success") or []) if not np.any(s)]


def _centre_text(centre):
    return ", ".join(f"{n} = {v:.3g}" for n, v in centre.items()) or "?"


def _per_plant_lqr(task, psi):
    """Per-plant discrete LQR at the task's target (true parameters), saturated; or None.

    Designed with the task's own weights (``Q = diag(state_cost)``, ``R =
    diag(input_cost)``) on the zero-order-hold linearisation at ``target``,
    ``u = 0``; None (with the reason) when the target is no equilibrium at zero
    input or an input weight is zero.
    """
    from ..baselines import dlqr_batch, linearize_batch, zoh_batch

    plant = task.plant
    u0 = np.zeros(plant.n_inputs)
    if np.any(task.input_cost <= 0):
        return None, "an input weight of the task is zero (LQR needs R > 0)"
    if not plant.discrete:
        drift = np.abs(plant.rhs(np.tile(task.target, (len(psi), 1)),
                                 np.zeros((len(psi), plant.n_inputs)), psi)).max()
        if drift > 1e-9:
            return None, f"the target is no equilibrium at zero input (|xdot| = {drift:.3g})"
        A, B = linearize_batch(plant, task.target, u0, psi)
        A, B = zoh_batch(A, B, plant.dt)
    else:
        A, B = linearize_batch(plant, task.target, u0, psi)
    K, _ = dlqr_batch(A, B, np.diag(task.state_cost), np.diag(task.input_cost))
    lo, hi = plant.input_bounds

    def law(x, _psi):
        return np.clip(-np.einsum("nij,nj->ni", K, task.wrapped(x - task.target)), lo, hi)

    return law, None


def evaluate_task_bank(bank, partition, task, validity=None, plants=500, seed=HELDOUT_SEED,
                       lqr=True):
    """Held-out failure statistics of a bank on its task (any plant).

    Random plants drawn uniformly from the partition's box and random start
    states from the task's start-state distribution (both from
    ``default_rng(seed)``), the same for every method; each method is one
    batched :func:`ferl_ctrl.rollout` of the task's episode, judged by the
    task's success test.  Methods: ``"ferl"`` (fuzzy c-means fusion),
    ``"ferl_hull"``, ``"nearest"``, ``"ferl_validated"`` (with a validity map),
    every policy alone (``"single-<k>"``, the best reported as
    ``"best_single"``), and ``"lqr"``: a per-plant discrete LQR designed on the
    true parameters at the task's target with the task's weights, saturated at
    the input bounds (when the target is an equilibrium at zero input).

    Parameters
    ----------
    bank : PolicyBank
    partition : FuzzyPartition
    task : ferl_ctrl.rl.Task
    validity : ValidityMap, optional
    plants : int, optional
        Held-out plants.
    seed : int, optional
    lqr : bool, optional
        Include the per-plant LQR reference.

    Returns
    -------
    dict
        JSON-ready: ``methods`` (failures, n, failure share and its 95 %
        Wilson interval per method), ``best_single``, ``plants`` and ``x0``
        (the held-out set), ``success`` (per plant and method), ``lqr_note``.

    Examples
    --------
    Five LQR gains designed at the centres of the cart-pole box, as a bank, on
    20 held-out plants:

    >>> import ferl_ctrl as fc
    >>> from ferl_ctrl.models import cartpole
    >>> task = cartpole.task()
    >>> space = task.plant.default_space
    >>> part = fc.fcm(space.grid(4), 5, space=space, seed=0)
    >>> bank = fc.PolicyBank([fc.LinearPolicy(fc.LQR(task.plant, Q=task.state_cost, R=1e-3,
    ...                                               params=c).K, u_max=15.0)
    ...                       for c in part.centers])
    >>> res = evaluate_task_bank(bank, part, task, plants=20)
    >>> res["n_plants"], res["methods"]["ferl"]["failures"], res["methods"]["lqr"]["failures"]
    (20, 0, 0)
    >>> sorted(m for m in res["methods"] if not m.startswith("single"))
    ['ferl', 'ferl_hull', 'lqr', 'nearest']

    ``skipped`` says which fusions could not be built (the hull needs d + 1
    centres spanning the box).
    """
    from ..ensemble import FuzzyEnsemble
    from ..exceptions import FerlValueError
    from ..sim import rollout
    from ..stats import wilson_interval
    from ..validity import ValidatedEnsemble

    n = positive_int(plants, "plants")
    space = partition.space if partition.space is not None else task.plant.default_space
    rng = np.random.default_rng(seed)
    psi = space.sample(n, rng)
    x0 = task.sample_x0(n, rng)
    ctrls, skipped = {}, {}
    for method, fusion in (("ferl", "fcm"), ("ferl_hull", "hull"), ("nearest", "nearest")):
        try:
            ctrls[method] = FuzzyEnsemble(bank, partition, fusion=fusion, check_centers=False)
        except FerlValueError as err:             # the hull needs d + 1 spanning centres
            skipped[method] = str(err)
    if validity is not None:
        ctrls["ferl_validated"] = ValidatedEnsemble(bank, partition, validity, check_centers=False)
    for k, pol in enumerate(bank):
        ctrls[f"single-{k}"] = (lambda x, _psi, pol=pol: pol(x))
    note = None
    if lqr:
        law, note = _per_plant_lqr(task, psi)
        if law is not None:
            ctrls["lqr"] = law
    methods, success = {}, {}
    for name, ctrl in ctrls.items():
        res = rollout(task.plant, ctrl, psi, x0, steps=task.steps)
        ok = task.success(res.states)
        fails = int((~ok).sum())
        lo, hi = wilson_interval(fails, n)
        methods[name] = {"failures": fails, "n": n, "failure": fails / n,
                         "wilson95": [lo, hi]}
        success[name] = ok.astype(bool).tolist()
    singles = [m for m in methods if m.startswith("single-")]
    best = min(singles, key=lambda m: (methods[m]["failure"], m))
    return {"task": task.name, "n_plants": n, "seed": int(seed), "units": "fractions",
            "test": {"steps": task.steps, "dt": task.dt, "success_tol": task.success_tol,
                     "success_window": task.success_window,
                     "success_states": [task.plant.state_names[i]
                                        for i in task.success_states],
                     "random_start": task.random_start},
            "param_names": list(space.names), "methods": methods,
            "best_single": {"method": best, **methods[best]},
            "lqr_note": note, "skipped": skipped, "plants": psi.tolist(), "x0": x0.tolist(),
            "success": success}


def task_markdown(result):
    """A Markdown table of :func:`evaluate_task_bank`'s failure rates (single policies
    summarised by the best).

    Examples
    --------
    >>> print(task_markdown({"task": "t", "n_plants": 10, "methods": {
    ...     "ferl": {"failures": 1, "n": 10, "failure": 0.1, "wilson95": [0.018, 0.404]}},
    ...     "best_single": {"method": "single-0", "failures": 2, "n": 10, "failure": 0.2,
    ...                     "wilson95": [0.057, 0.51]}}))
    | t, 10 held-out plants | failures | failure % [95 % Wilson] |
    |---|---|---|
    | ferl | 1 | 10.00 [1.80, 40.40] |
    | best single (single-0) | 2 | 20.00 [5.70, 51.00] |
    """
    rows = [f"| {result['task']}, {result['n_plants']} held-out plants | failures | "
            f"failure % [95 % Wilson] |", "|---|---|---|"]

    def row(label, m):
        lo, hi = m["wilson95"]
        return f"| {label} | {m['failures']} | {100 * m['failure']:.2f} " \
               f"[{100 * lo:.2f}, {100 * hi:.2f}] |"

    for name, m in result["methods"].items():
        if not name.startswith("single-"):
            rows.append(row(name, m))
    b = result["best_single"]
    rows.append(row(f"best single ({b['method']})", b))
    return "\n".join(rows)

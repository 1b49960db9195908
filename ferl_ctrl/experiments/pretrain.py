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

import os
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from .. import pretrained
from ..cells import VALIDATION
from ..checks import choice, positive, positive_int

__all__ = ["PretrainConfig", "ALGOS", "check_box", "pendulum_box", "check_agent", "model_grid",
           "train_pendulum_bank", "refine_pendulum_bank", "train_pendulum_dr",
           "export_slung_load"]

@dataclass
class PretrainConfig:
    """Settings of a pendulum bank: the clustering, the cells, the refinement, and the
    learner's own config as ``agent``.

    Every setting of the learner (budget per agent ``total_steps``, base seed ``seed``,
    ``updates_per_step``, the stop rules ``patience`` and ``settle_after``, ``budget``,
    ``success_margin``, ``threads``, ...) lives in ``agent``, a
    :class:`~ferl_ctrl.rl.DDPGConfig` or :class:`~ferl_ctrl.rl.QLearningConfig`; a
    :class:`~ferl_ctrl.experiments.trials_config.TrialsConfig` holds one PretrainConfig as
    ``bank``.  The options of ``ferl train`` and of the trials runner are made from the
    fields of both.

    Examples
    --------
    >>> cfg = PretrainConfig()
    >>> cfg.n_clusters, cfg.algo, cfg.agent.total_steps, cfg.train_on
    (10, 'ddpg', 60000, 'center')
    >>> cfg = PretrainConfig(n_clusters=30, algo="qlearning", train_on="cell")
    >>> cfg.agent.total_steps, cfg.agent.stop_on_success   # the Q-learning budget
    (400000, False)
    >>> PretrainConfig(agent={"total_steps": 1200, "learning_starts": 400}).agent.total_steps
    1200
    >>> PretrainConfig(agent={"total_steps": 100, "learning_starts": 50})
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: total_steps=100 is less than one 400-step ...
    """

    n_clusters: int = 10
    """Fuzzy clusters = policies, at least 2 (the paper: 10 and 30)."""
    u_max: float = 50.0
    """Torque limit of the pendulum in N m (the paper's simulations use 50; a model's task
    brings its own)."""
    algo: str = "ddpg"
    """Learner of the local policies: "ddpg" (the paper's main one) or "qlearning"
    (tabular, :func:`ferl_ctrl.rl.train_qlearning`; the paper's second)."""
    agent: object = None
    """The learner's config: a :class:`~ferl_ctrl.rl.DDPGConfig` (algo "ddpg") or
    :class:`~ferl_ctrl.rl.QLearningConfig` (algo "qlearning"), or a dict of its fields
    (the others at their defaults); None: the learner's defaults, Q-learning's with
    ``stop_on_success=False`` (a bank keeps training to choose a snapshot on its cell).
    Its ``total_steps`` is the budget of one agent (the DR policy gets K x this) and its
    ``seed`` the base seed of a training trial."""
    seeds_per_center: int = 1
    """Agents per centre, the best on its cell is kept."""
    fcm_seed: int = 0
    """Seed of fuzzy c-means (kept fixed across trials: same partition, new policies)."""
    grid: int = 40
    """Plants per axis of the clustered grid (40: the paper's 1600)."""
    q: float = 2.0
    """Fuzzifier of fuzzy c-means."""
    validation: int = VALIDATION
    """Validation plants per centre drawn from its fuzzy cell (0: the centre only, the
    paper); the DR policy gets K x this."""
    train_on: str = "center"
    """Where each episode's plant comes from: "center" (the paper) or "cell"."""
    retries: int = 1
    """Rounds of retraining, with new seeds, the centres that fail a validation plant (0:
    none)."""
    target_failure: float = None
    """Refine (:func:`ferl_ctrl.refine_ensemble`) until the validation failure is at most
    this, e.g. 0.5% or 0.005."""
    refine_budget: int = None
    """Environment steps the refinement may spend (None: 4 x the agent's total_steps)."""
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
        self.algo, self.agent = check_agent(self.algo, self.agent)
        if self.agent.total_steps < 400:
            raise FerlValueError(
                f"total_steps={self.agent.total_steps} is less than one 400-step swing-up "
                "episode; give at least 400"
            )
        self.seeds_per_center = positive_int(self.seeds_per_center, "seeds_per_center")
        self.validation = positive_int(self.validation, "validation", minimum=0)
        self.retries = positive_int(self.retries, "retries", minimum=0)
        self.grid = positive_int(self.grid, "grid", 2)
        self.u_max = positive(self.u_max, "u_max")
        self.refine_validation = positive_int(self.refine_validation, "refine_validation")
        if self.refine_check is not None:
            self.refine_check = positive_int(self.refine_check, "refine_check", minimum=0)
        from ..features import check_features

        self.features = check_features(self.features)
        from ..refine import ACTIONS

        choice(self.refine_action, "refine_action", ACTIONS)
        if self.refine_budget is not None:
            self.refine_budget = positive_int(self.refine_budget, "refine_budget", minimum=0)
        choice(self.train_on, "train_on", ("center", "cell"))
        if self.target_failure is not None and not 0 <= self.target_failure < 1:
            raise FerlValueError(
                f"target_failure is a share in [0, 1) (0.005 = 0.5 %), got {self.target_failure!r}"
            )
        if self.target_failure is not None and self.algo != "ddpg":
            raise FerlValueError(f"refinement (target_failure) trains DDPG policies; it needs "
                                 f"algo='ddpg', got algo={self.algo!r}")

    def with_agent(self, **changes):
        """A copy whose agent has ``changes`` (e.g. ``seed=3``), everything else equal.

        Examples
        --------
        >>> PretrainConfig().with_agent(seed=3, total_steps=2000).agent.seed
        3
        """
        return replace(self, agent=replace(self.agent, **changes))

    @property
    def refine_steps(self):
        """The refinement's budget: ``refine_budget``, or else 4 x the agent's total_steps."""
        return 4 * self.agent.total_steps if self.refine_budget is None else self.refine_budget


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


ALGOS = ("ddpg", "qlearning")
"""Learners a pendulum bank can be trained with."""


def check_agent(algo, agent=None):
    """``(algo, agent)`` checked: a name of :data:`ALGOS` and that learner's config.

    ``agent`` may be the learner's config, a dict of its fields (the others at their
    defaults) or None (the defaults; Q-learning's with ``stop_on_success=False``).

    Examples
    --------
    >>> check_agent("ddpg")[1].total_steps
    60000
    >>> check_agent("qlearning", {"bins": [41, 41], "n_actions": 9})[1].bins
    (41, 41)
    >>> check_agent("ddpg", {"bins": [41, 41]})
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: bins is not a field of DDPGConfig (algo='ddpg'); ...
    """
    from dataclasses import fields

    from ..exceptions import FerlValueError
    from ..rl.ddpg_config import DDPGConfig
    from ..rl.qlearning import QLearningConfig

    choice(algo, "algo", ALGOS)
    learners = {"ddpg": DDPGConfig, "qlearning": QLearningConfig}
    cls = learners[algo]
    if isinstance(agent, cls):
        return algo, agent
    if agent is not None and not isinstance(agent, dict):
        raise FerlValueError(f"agent must be a {cls.__name__} (algo={algo!r}), a dict of its "
                             f"fields or None, got {type(agent).__name__}")
    opts = {"stop_on_success": False} if cls is QLearningConfig else {}
    opts.update(agent or {})
    known = [f.name for f in fields(cls)]
    bad = sorted(set(opts) - set(known))
    if bad:
        (other, ocls), = [(a, c) for a, c in learners.items() if a != algo]
        hint = f"; it is a field of {ocls.__name__}: give algo={other!r}" \
            if set(bad) <= {f.name for f in fields(ocls)} else ""
        raise FerlValueError(f"{', '.join(bad)} is not a field of {cls.__name__} "
                             f"(algo={algo!r}){hint}; accepted: {known}")
    return algo, cls(**opts)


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


def _agreement(cfg):
    """The refined ensemble's agreement keywords (as the trials evaluate it)."""
    if cfg.refine_agreement is None:
        return {"agreement_tol": None}
    return {"agreement_tol": cfg.refine_agreement, "agreement_units": "range"}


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
    bank, report = train_policies(task, part, algo=cfg.algo, config=cfg.agent,
                                  seeds_per_center=cfg.seeds_per_center, executor=executor,
                                  checkpoint_dir=checkpoint_dir, progress=progress,
                                  validation=cfg.validation, train_on=cfg.train_on,
                                  retries=cfg.retries)
    extra = {}
    if cfg.target_failure is not None:
        from ..refine import refine_ensemble

        budget = cfg.refine_steps
        bank, part, history = refine_ensemble(
            task, part, bank, target=cfg.target_failure, budget=budget,
            n_validation=cfg.refine_validation, n_check=cfg.refine_check,
            config=cfg.agent,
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
    budget = cfg.refine_steps
    t0 = time.perf_counter()
    bank, part, history = refine_ensemble(
        task, pre.partition, pre.bank, target=target, budget=budget,
        n_validation=cfg.refine_validation, n_check=cfg.refine_check,
        config=cfg.agent,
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
                       "seed": cfg.agent.seed, "total_steps": cfg.agent.total_steps},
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
        Equal but for the agent's ``seed``.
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
    base = configs[0].with_agent(seed=0)
    for c in configs:
        if c.with_agent(seed=0) != base:
            raise FerlValueError(f"the configurations of one DR run may differ only in seed; "
                                 f"{asdict(c)} differs from {asdict(configs[0])}")
        if c.algo != "ddpg":
            raise FerlValueError(f"the DR baseline is one DDPG policy; it needs "
                                 f"algo='ddpg', got algo={c.algo!r}")
    for d in out_dirs:
        pretrained.check_target(d)
    task = pendulum.swingup_task(u_max=base.u_max)
    bank, report = train_policies(task, None, algo="dr", config=configs[0].agent,
                                  space=pendulum_box(base.box), executor=executor,
                                  checkpoint_dir=checkpoint_dir, progress=progress,
                                  validation=base.validation,
                                  dr_seeds=[c.agent.seed for c in configs])
    kept = report.env_steps.sum(axis=1).astype(float)
    share = kept / kept.sum() if kept.sum() > 0 else np.full(len(kept), 1 / len(kept))
    run = {"seeds": [int(c.agent.seed) for c in configs], "wall_time_s": float(report.wall_time),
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

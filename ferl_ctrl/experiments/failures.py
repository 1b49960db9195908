"""The paper's failure statistics over 1600 pendulums (Fig. "box2").

For each training trial (a bank of K policies trained at the centres of a
fuzzy partition, plus a domain-randomisation policy), every plant of the
40 x 40 grid over l in [6, 8] m, m in [0.5, 2.5] kg starts hanging
(:math:`\\theta = \\pi`) and is controlled for 400 samples (20 s) at 50 N m by

* ``"ferl"`` -- the fuzzy ensemble, :math:`u = \\sum_i \\mu_i \\pi_i` (eq. combo),
  with the agreement rule;
* ``"ferl_hull"`` -- FERLHull, the Delaunay simplex of centres around the plant;
* ``"nearest"`` -- the policy of the nearest centre (the paper's baseline);
* ``"ferl_switched"`` -- beyond the paper: the nearest centre's policy while the
  pendulum swings up and the fuzzy blend (with the agreement rule) within
  ``upright_angle`` of upright (:func:`ferl_ctrl.models.pendulum.near_upright`);
* ``"ferl_validated"`` -- beyond the paper: the policy the bank's
  :class:`~ferl_ctrl.ValidityMap` chooses (``fusion="validated"``; only with a map);
* ``"dr"`` -- the domain-randomisation policy;
* ``"oracle"`` -- :class:`ferl_ctrl.EnergySwingUp` with the true parameters (what
  any controller within the torque limit could do; not in the paper).

A plant fails unless :math:`|\\operatorname{wrap}\\theta| \\le 0.1` rad over the
final 5 s (:func:`ferl_ctrl.swingup_success`).  The result is the
failure rate per method and trial, its median and quartiles across trials, a
two-sided Mann-Whitney U test of FERL against every other method, a box plot,
a failure map over (l, m) and a markdown table.  All 1600 plants of one method
are one batched :func:`ferl_ctrl.rollout`.

The memberships use the true parameters by default, as in the paper's
statistics; ``estimate="rls"`` schedules on online RLS estimates instead.

Beyond the paper, :func:`evaluate_offsets` returns every plant's *final
offset* (:func:`ferl_ctrl.metrics.final_offset`, the largest
:math:`|\\operatorname{wrap}\\theta|` over the final window) so that success at
any tolerance can be recomputed, optionally for each single policy of the bank
(``"single-<k>"``) and on any plant set, e.g. the held-out sample
:func:`heldout_plants`; :func:`offset_summary` turns offsets into the failure
rate, the failure-vs-tolerance curve (:data:`TOLERANCES`) and the median offset
of the successes.  :mod:`ferl_ctrl.experiments.trials` runs this over training
trials.
"""

import json
import os
from dataclasses import asdict, dataclass, field

import numpy as np

from .._validate import choice, positive, positive_int
from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..models.pendulum.dynamics import UPRIGHT_ANGLE

__all__ = ["FailureConfig", "FailureResult", "evaluate_methods", "evaluate_offsets",
           "offset_summary", "heldout_plants", "run_failure_stats", "center_oracle_bank",
           "TOLERANCES", "HELDOUT_SEED"]

METHODS = ("ferl", "ferl_hull", "nearest", "ferl_switched", "ferl_validated", "dr", "oracle")
_ENSEMBLES = {"ferl": "fcm", "ferl_hull": "hull", "nearest": "nearest", "ferl_switched": "fcm",
              "ferl_validated": "validated"}
"""The methods that are a FuzzyEnsemble of the bank, with their fusion."""
TOLERANCES = (0.02, 0.03, 0.05, 0.07, 0.1)
"""Tolerances (rad) of the failure-vs-tolerance curve."""
HELDOUT_SEED = 20261212
"""The test seed of the held-out plants: ``numpy.random.SeedSequence(20261212)``.

Distinct from every seed of training and selection: the training trainers draw
their cell validation plants from ``SeedSequence([config.seed, 0xCE11])``, the
agents from ``SeedSequence([seed, centre, index])`` and the refinement its
validation plants from ``default_rng([7919, 1])``; no plant chosen with those
is reused here.
"""


@dataclass
class FailureConfig:
    """Settings of the failure statistics (the paper's values by default).

    Examples
    --------
    >>> cfg = FailureConfig(grid=4, methods=("ferl", "oracle"))
    >>> cfg.grid ** 2, cfg.steps * 0.05, cfg.tol, cfg.hold     # 16 plants, 20 s episodes
    (16, 20.0, 0.1, 5.0)
    >>> FailureConfig().methods
    ('ferl', 'ferl_hull', 'nearest', 'dr', 'oracle')
    """

    grid: int = 40
    """Plants per axis (40 x 40 = 1600)."""
    u_max: float = 50.0
    """Torque limit of the simulated plants (N m)."""
    steps: int = 400
    """Samples per episode (20 s at 0.05 s)."""
    tol: float = 0.1
    """Success bound on ``abs(wrap(theta))`` (rad)."""
    hold: float = 5.0
    """Final window of the success test (s)."""
    agreement_tol: float = 0.5
    """Agreement threshold as a fraction of the action range (None: off)."""
    methods: tuple = ("ferl", "ferl_hull", "nearest", "dr", "oracle")
    """Methods evaluated (those needing a missing bank are skipped)."""
    upright_angle: float = UPRIGHT_ANGLE
    """Half-width (rad) of the region where ``"ferl_switched"`` blends; outside it the
    nearest centre's policy acts (:data:`ferl_ctrl.models.pendulum.dynamics.UPRIGHT_ANGLE`)."""
    estimate: str = "true"
    """Memberships from the "true" parameters or from online "rls" estimates."""
    rls_params0: dict = field(default_factory=lambda: {"l": 7.0, "m": 1.5})
    """Initial RLS guesses when estimate="rls" (the centre of the box)."""
    box: dict = None
    """Parameter box of the grid, ``{"l": (lo, hi), "m": (lo, hi)}`` (None: the paper's;
    :func:`ferl_ctrl.experiments.pretrain.check_box`)."""

    def __post_init__(self):
        self.validate()

    def validate(self):
        """Check every setting (at construction, and again before an evaluation).

        Raises
        ------
        FerlArgument, FerlValueError
            A setting of the wrong type or outside its range; the message
            shows the value and what is accepted.
        """
        positive_int(self.grid, "grid")
        positive_int(self.steps, "steps")
        for name in ("u_max", "tol", "hold", "upright_angle"):
            positive(getattr(self, name), name)
        if self.agreement_tol is not None:
            positive(self.agreement_tol, "agreement_tol", strict=False)
        if isinstance(self.methods, str):
            raise FerlArgument(f"methods must be a tuple of names, got the string "
                               f"{self.methods!r}; accepted names {list(METHODS)}")
        unknown = sorted(set(self.methods) - set(METHODS))
        if unknown:
            raise FerlArgument(f"unknown methods {unknown}; accepted {list(METHODS)}")
        choice(self.estimate, "estimate", ("true", "rls"))
        from .pretrain import check_box

        self.box = check_box(self.box)


@dataclass
class FailureResult:
    """Failure rates per method and trial, and the per-plant outcomes of trial 0."""

    config: dict
    n_clusters: int
    failure_rates: dict
    statistics: dict
    tests: dict
    psi: np.ndarray
    success: dict

    def markdown(self):
        """The table (median [quartiles] of the failure rate, %)."""
        lines = [f"| method (K = {self.n_clusters}) | trials | median failure % | "
                 "quartiles % | p vs FERL |", "|---|---|---|---|---|"]
        for m, rates in self.failure_rates.items():
            st = self.statistics[m]
            p = self.tests.get(m, {}).get("pvalue")
            lines.append(f"| {m} | {len(rates)} | {100 * st['median']:.2f} | "
                         f"{100 * st['q1']:.2f} - {100 * st['q3']:.2f} | "
                         f"{'-' if p is None else f'{p:.3g}'} |")
        return "\n".join(lines) + "\n"

    def to_dict(self):
        """The figures as a dict (values may be NumPy scalars)."""
        return {"config": self.config, "n_clusters": self.n_clusters,
                "failure_rates": self.failure_rates, "statistics": self.statistics,
                "tests": self.tests}

    def save_json(self, path):
        """Write :meth:`to_dict` as JSON (NumPy values as numbers and lists)."""
        with open(path, "w") as fh:
            json.dump(self.to_dict(), fh, indent=2,
                      default=lambda v: v.tolist() if isinstance(v, (np.ndarray, np.generic))
                      else str(v))


def center_oracle_bank(partition, u_max=50.0):
    """Model-based stand-ins for trained policies: one swing-up per centre.

    Each member is :class:`ferl_ctrl.EnergySwingUp` designed for its centre's
    parameters (not the plant's), wrapped as a
    :class:`ferl_ctrl.CallablePolicy`.  It lets the fusion machinery be run
    and tested in seconds without training; results made with it are labelled
    ``policies="centre-oracle"``.

    Parameters
    ----------
    partition : FuzzyPartition
        Over the pendulum's ("l", "m") (any column order).
    u_max : float, optional

    Returns
    -------
    PolicyBank

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    >>> bank = center_oracle_bank(part)
    >>> len(bank), bank[0].metadata["algo"]
    (3, 'centre-oracle')
    >>> {k: round(v, 2) for k, v in bank[0].metadata["center"].items()}
    {'l': 6.61, 'm': 0.89}
    >>> bank[0](np.array([[np.pi, 0.0]])).tolist()      # hanging at rest: full torque
    [[50.0]]
    """
    from ..baselines import EnergySwingUp
    from ..policy import CallablePolicy, PolicyBank

    order = [list(partition.names).index(n) for n in ("l", "m")]
    pols = []
    for c in partition.centers:
        centre = np.asarray(c, float)[order]
        law = EnergySwingUp(u_max=u_max)

        def fn(x, law=law, centre=centre):
            return law(x, np.broadcast_to(centre, (x.shape[0], 2)))

        pols.append(CallablePolicy(fn, 1, u_max=u_max, metadata={
            "algo": "centre-oracle", "center": dict(zip(("l", "m"), centre.tolist()))}))
    return PolicyBank(pols)


def _controllers(bank, partition, dr_policy, cfg, validity=None):
    from ..baselines import EnergySwingUp
    from ..ensemble import FuzzyEnsemble
    from ..models import pendulum

    out = {}
    tol = cfg.agreement_tol
    units = "range" if tol is not None else "action"
    for method, fusion in _ENSEMBLES.items():
        if method in cfg.methods and bank is not None and \
                (fusion != "validated" or validity is not None):
            region = pendulum.near_upright(cfg.upright_angle) \
                if method == "ferl_switched" else None
            out[method] = FuzzyEnsemble(bank, partition, fusion=fusion, agreement_tol=tol,
                                        agreement_units=units, check_centers=False,
                                        param_names=("l", "m"), region=region,
                                        fusion_outside="nearest",
                                        validity=validity if fusion == "validated" else None)
    if "dr" in cfg.methods and dr_policy is not None:
        out["dr"] = lambda x, psi: dr_policy(x)
    if "oracle" in cfg.methods:
        out["oracle"] = EnergySwingUp(u_max=cfg.u_max)
    return out


def heldout_plants(n=1000, seed=HELDOUT_SEED, space=None):
    """A held-out random sample of the pendulum box (the test plants).

    Parameters
    ----------
    n : int, optional
        Plants (1000 by default).
    seed : int, optional
        Entropy of ``numpy.random.SeedSequence``; :data:`HELDOUT_SEED` by
        default (never used in training, validation or refinement).
    space : ParameterSpace, optional
        The box over ("l", "m"); the paper's by default.

    Returns
    -------
    ndarray, shape (n, 2)
        Columns ("l", "m"), uniform over the box (by default l in [6, 8] m,
        m in [0.5, 2.5] kg).

    Examples
    --------
    >>> psi = heldout_plants(3)
    >>> psi.shape, bool(((psi >= [6, 0.5]) & (psi <= [8, 2.5])).all())
    ((3, 2), True)
    """
    from .._validate import positive_int
    from ..models import pendulum

    n = positive_int(n, "n", 1)
    space = pendulum.default_space() if space is None else space
    if tuple(space.names) != ("l", "m"):
        raise FerlValueError(f"space must be over ('l', 'm'), got {tuple(space.names)}")
    return space.sample(n, seed=np.random.SeedSequence(int(seed)))


def evaluate_offsets(bank, partition, dr_policy=None, config=None, psi=None, singles=False,
                     validity=None):
    """Final offset of every plant under every method (one trial).

    Parameters
    ----------
    bank : PolicyBank or None
        K policies at the partition's centres.
    partition : FuzzyPartition
    dr_policy : Policy, optional
        The domain-randomisation policy.
    config : FailureConfig, optional
    psi : array_like, shape (N, 2), optional
        The plants (columns "l", "m"); the ``config.grid`` grid by default.
    singles : bool, optional
        Also run each policy of the bank alone on every plant (``"single-<k>"``).
    validity : ValidityMap, optional
        The bank's map, for ``"ferl_validated"`` (skipped without one).

    Returns
    -------
    psi : ndarray, shape (N, 2)
    offsets : dict
        ``method -> (N,)`` largest ``abs(wrap(theta))`` over the final
        ``config.hold`` seconds (``inf`` where the state became NaN); a plant
        succeeds when its offset is at most the tolerance
        (:func:`ferl_ctrl.metrics.success_within`).

    Examples
    --------
    Two plants, the fuzzy ensemble of model-based stand-ins
    (:func:`center_oracle_bank`), the oracle and each policy of the bank alone:

    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    >>> cfg = FailureConfig(methods=("ferl", "oracle"))
    >>> psi, off = evaluate_offsets(center_oracle_bank(part), part, config=cfg,
    ...                             psi=[[7.0, 1.5], [6.2, 2.4]], singles=True)
    >>> psi.shape, list(off)
    ((2, 2), ['ferl', 'oracle', 'single-0', 'single-1', 'single-2'])
    >>> {m: (o <= cfg.tol).tolist() for m, o in off.items()}
    {'ferl': [True, True], 'oracle': [True, True], 'single-0': [False, False],
     'single-1': [True, True], 'single-2': [True, True]}
    """
    from ..estimator import EstimatorInTheLoop, ModelEstimator
    from ..metrics import final_offset
    from ..models import pendulum
    from ..params import as_param_array
    from ..sim import rollout

    cfg = config or FailureConfig()
    cfg.validate()                                  # fields may have changed since
    if bank is not None and len(bank) != partition.n_clusters:
        raise FerlDimension(f"bank has {len(bank)} policies, partition "
                            f"{partition.n_clusters} centres")
    plant = pendulum.plant(u_max=cfg.u_max)
    if psi is None:
        from .pretrain import pendulum_box

        psi = pendulum_box(cfg.box).grid(cfg.grid)
    else:
        psi = as_param_array(psi, ("l", "m"), "psi")[0]
        if psi.shape[0] == 0:
            raise FerlDimension(f"psi must be (N, 2) plants with N >= 1, got {psi.shape}")
    x0 = np.tile([np.pi, 0.0], (psi.shape[0], 1))
    ctrls = _controllers(bank, partition, dr_policy, cfg, validity)
    if singles and bank is not None:
        for k, pol in enumerate(bank):
            ctrls[f"single-{k}"] = lambda x, p, pol=pol: pol(x)
    offsets = {}
    for method, ctrl in ctrls.items():
        if cfg.estimate == "rls" and (method in _ENSEMBLES or method == "oracle"):
            est = ModelEstimator(pendulum, n_batch=psi.shape[0], params0=cfg.rls_params0,
                                 u_max=cfg.u_max)
            ctrl = EstimatorInTheLoop(ctrl, est, u_max=cfg.u_max)
        res = rollout(plant, ctrl, psi, x0, cfg.steps)
        offsets[method] = final_offset(res, hold=cfg.hold)
    return psi, offsets


def offset_summary(offsets, tol=0.1, tolerances=TOLERANCES):
    """Failure rate, failure-vs-tolerance curve and median offset of the successes.

    Parameters
    ----------
    offsets : array_like, shape (N,)
        Final offsets (NaN or inf: never a success).
    tol : float, optional
        Tolerance of the failure rate (rad).
    tolerances : sequence of float, optional
        Tolerances of the curve.

    Returns
    -------
    dict
        ``failure`` (share at ``tol``), ``failure_vs_tol`` (``{str(tol): share}``),
        ``median_offset_success`` (median offset over the plants that succeed
        at ``tol``; None if none does), ``n``.

    Examples
    --------
    >>> s = offset_summary([0.01, 0.04, 0.08, 3.0], tolerances=(0.02, 0.05, 0.1))
    >>> s["failure"], s["failure_vs_tol"], round(s["median_offset_success"], 3)
    (0.25, {'0.02': 0.75, '0.05': 0.5, '0.1': 0.25}, 0.04)
    """
    from ..metrics import failure_rate, success_within

    off = np.asarray(offsets, dtype=float).ravel()
    if off.size == 0:
        raise FerlValueError("offset_summary needs at least one plant")
    ok = success_within(off, tol)
    return {"failure": failure_rate(ok),
            "failure_vs_tol": {repr(float(t)): failure_rate(success_within(off, t))
                               for t in tolerances},
            "median_offset_success": float(np.median(off[ok])) if ok.any() else None,
            "n": int(off.size)}


def evaluate_methods(bank, partition, dr_policy=None, config=None, validity=None):
    """Success of every method on the plant grid (one trial).

    Parameters
    ----------
    bank : PolicyBank or None
        K policies at the partition's centres.
    partition : FuzzyPartition
    dr_policy : Policy, optional
        The domain-randomisation policy.
    config : FailureConfig, optional
    validity : ValidityMap, optional
        The bank's map, for ``"ferl_validated"``.

    Returns
    -------
    psi : ndarray, shape (N, 2)
        The plants, columns ("l", "m").
    success : dict
        ``method -> bool (N,)``, success within ``config.tol`` over the final
        ``config.hold`` seconds (:func:`ferl_ctrl.swingup_success`).

    Examples
    --------
    A 4 x 4 grid; the DR stand-in is the swing-up designed for the centre of the box:

    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    >>> law = fc.EnergySwingUp(u_max=50.0)
    >>> swing = fc.CallablePolicy(lambda x: law(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
    ...                           u_max=50.0)
    >>> cfg = FailureConfig(grid=4, methods=("ferl", "nearest", "dr", "oracle"))
    >>> psi, ok = evaluate_methods(center_oracle_bank(part), part, dr_policy=swing,
    ...                            config=cfg)
    >>> psi.shape, {m: int(s.sum()) for m, s in ok.items()}      # successes of 16
    ((16, 2), {'ferl': 11, 'nearest': 11, 'dr': 11, 'oracle': 16})
    """
    from ..metrics import success_within

    cfg = config or FailureConfig()
    psi, offsets = evaluate_offsets(bank, partition, dr_policy, cfg, validity=validity)
    return psi, {m: success_within(o, cfg.tol) for m, o in offsets.items()}


def run_failure_stats(trials, dr_policies=None, config=None, out_dir=None, label=None):
    """Failure statistics over training trials; figures, JSON and table.

    Parameters
    ----------
    trials : list of (PolicyBank, FuzzyPartition) or (PolicyBank, FuzzyPartition, ValidityMap)
        One entry per training trial (same K); the map, if any, is what
        ``"ferl_validated"`` uses.
    dr_policies : list of Policy, optional
        One DR policy per trial (``None`` entries allowed).
    config : FailureConfig, optional
    out_dir : str, optional
        Writes ``failures.json``, ``failures.md``, ``failures_box.png`` and
        ``failure_map.png`` (trial 0) when given.
    label : str, optional
        What the policies are (e.g. ``"ddpg"`` or ``"centre-oracle"``), stored
        in the outputs.

    Returns
    -------
    FailureResult

    Examples
    --------
    Two trials on a 4 x 4 grid: model-based stand-ins (:func:`center_oracle_bank`)
    and a bank that never acts, each with the same DR stand-in:

    >>> import os, tempfile
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    >>> law = fc.EnergySwingUp(u_max=50.0)
    >>> swing = fc.CallablePolicy(lambda x: law(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
    ...                           u_max=50.0)
    >>> idle = fc.PolicyBank([fc.LinearPolicy([[0.0, 0.0]], u_max=50.0)] * 3)
    >>> cfg = FailureConfig(grid=4, methods=("ferl", "nearest", "dr", "oracle"))
    >>> out = tempfile.mkdtemp()
    >>> res = run_failure_stats([(center_oracle_bank(part), part), (idle, part)],
    ...                         dr_policies=[swing, swing], config=cfg, out_dir=out,
    ...                         label="demo")
    >>> res.failure_rates
    {'ferl': [0.3125, 1.0], 'nearest': [0.3125, 1.0], 'dr': [0.3125, 0.3125],
     'oracle': [0.0, 0.0]}
    >>> print(res.markdown())
    | method (K = 3) | trials | median failure % | quartiles % | p vs FERL |
    |---|---|---|---|---|
    | ferl | 2 | 65.62 | 48.44 - 82.81 | - |
    | nearest | 2 | 65.62 | 48.44 - 82.81 | 1 |
    | dr | 2 | 31.25 | 31.25 - 31.25 | 0.617 |
    | oracle | 2 | 0.00 | 0.00 - 0.00 | 0.221 |
    <BLANKLINE>
    >>> res.psi.shape, int(res.success["ferl"].sum()), res.config["policies"]  # trial 0
    ((16, 2), 11, 'demo')
    >>> sorted(os.listdir(out))
    ['failure_map.png', 'failures.json', 'failures.md', 'failures_box.png']
    """
    from ..metrics import failure_rate, mann_whitney, summary_statistics

    cfg = config or FailureConfig()
    if not trials:
        raise FerlArgument("trials must hold at least one (bank, partition) pair")
    dr_policies = list(dr_policies or [None] * len(trials))
    if len(dr_policies) != len(trials):
        raise FerlDimension(f"{len(dr_policies)} DR policies for {len(trials)} trials")
    rates, first = {}, None
    for trial, dr in zip(trials, dr_policies):
        bank, part, validity = (tuple(trial) + (None,))[:3]
        psi, success = evaluate_methods(bank, part, dr, cfg, validity)
        first = first or (psi, success, part)
        for m, s in success.items():
            rates.setdefault(m, []).append(failure_rate(s))
    stats = {m: summary_statistics(np.asarray(v)) for m, v in rates.items()}
    tests = {m: mann_whitney(rates["ferl"], v) for m, v in rates.items()
             if m != "ferl" and "ferl" in rates and len(v) > 1 and len(rates["ferl"]) > 1}
    conf = asdict(cfg)
    conf["policies"] = label
    result = FailureResult(conf, trials[0][1].n_clusters, rates, stats, tests, first[0],
                           first[1])
    if out_dir is not None:
        _write(result, first[2], out_dir)
    return result


def _write(result, partition, out_dir):
    from ..plotting import figure, plot_partition

    os.makedirs(out_dir, exist_ok=True)
    result.save_json(os.path.join(out_dir, "failures.json"))
    with open(os.path.join(out_dir, "failures.md"), "w") as fh:
        fh.write(result.markdown())
    fig = figure(figsize=(6, 3.5))
    ax = fig.subplots()
    names = list(result.failure_rates)
    ax.boxplot([100 * np.asarray(result.failure_rates[m]) for m in names])
    ax.set_xticks(range(1, len(names) + 1), names)
    ax.set_ylabel("failure rate (%)")
    ax.set_title(f"{result.psi.shape[0]} pendulums, K = {result.n_clusters}")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "failures_box.png"), dpi=120)
    if "ferl" in result.success:
        ax = plot_partition(partition, result.psi, failed=~result.success["ferl"],
                            ax=figure(figsize=(5, 4)).subplots())
        ax.set_title(f"FERL failures, K = {result.n_clusters}")
        ax.figure.savefig(os.path.join(out_dir, "failure_map.png"), dpi=120)

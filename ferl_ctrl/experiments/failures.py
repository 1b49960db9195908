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
  :class:`~ferl_ctrl.ValidityMap` chooses (a ``ValidatedEnsemble``; only with a map);
* ``"dr"`` -- the domain-randomisation policy;
* ``"oracle"`` -- :class:`ferl_ctrl.EnergySwingUp` with the true parameters (what
  any controller within the torque limit could do; not in the paper).

A plant fails unless :math:`|\\operatorname{wrap}\\theta| \\le 0.1` rad over the
final 5 s (:func:`ferl_ctrl.swingup_success`).  The result is the
failure rate per method and trial, its median and quartiles across trials, a
two-sided Mann-Whitney U test of FERL against every other method, a box plot,
a failure map over (l, m) and a markdown table.  All 1600 plants of one method
are one batched :func:`ferl_ctrl.rollout`.

The memberships use the true parameters by default (``estimate=None``), as in the
paper's statistics; ``estimate="rls"`` schedules on online RLS estimates instead.

Every table states the test it reports (grid, box, start, duration, torque limit and
success tolerance, :meth:`FailureResult.conditions`); one bank (one training trial)
gets a one-bank table (failure % and count per method) and a bar chart, several
trials the medians, quartiles and tests across trials and a box plot.  The JSON
stores every rate as a fraction of the plants (0 to 1) and says so in its
``units`` entry.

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

import os
import sys
from dataclasses import asdict, dataclass, field

import numpy as np

from .. import safeio
from ..checks import choice, positive, positive_int
from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..models.pendulum.dynamics import UPRIGHT_ANGLE

__all__ = ["FailureConfig", "FailureResult", "evaluate_methods", "evaluate_offsets",
           "offset_summary", "heldout_plants", "run_failure_stats", "center_oracle_bank",
           "TOLERANCES", "HELDOUT_SEED", "UNITS"]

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
    estimate: str = None
    """Where the memberships come from: None, the true parameters (the paper's), or
    ``"rls"``, online RLS estimates.  ``"true"`` is accepted for None (older JSON)."""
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
        if isinstance(self.estimate, str) and self.estimate == "true":
            self.estimate = None                    # the spelling of older results
        choice(self.estimate, "estimate", (None, "rls"))
        from .pretrain import check_box

        self.box = check_box(self.box)


UNITS = {
    "failure_rates": "fraction of the plants that fail (0 to 1), one per trial",
    "failed_plants": "number of plants that fail, one per trial",
    "statistics": "fractions of the plants (0 to 1) across trials; n: number of trials",
    "tests": "two-sided Mann-Whitney U test of FERL's failure fractions against the "
             "method's, across trials (pvalue: probability, 0 to 1)",
}
"""What each number of ``failures.json`` is (stored in it as ``units``): every rate is a
fraction of the plants; the tables print percentages."""


@dataclass
class FailureResult:
    """Failure rates per method and trial, and the per-plant outcomes of trial 0.

    Attributes
    ----------
    config : dict
        The :class:`FailureConfig` fields, with ``policies`` (the label).
    n_clusters : int
    failure_rates : dict
        ``method -> [fraction of the plants that fail, one per trial]`` (0 to 1).
    statistics : dict
        ``method -> summary`` (median, quartiles, ... of the fractions across trials).
    tests : dict
        ``method -> Mann-Whitney U test against "ferl"`` (only with several trials).
    psi : ndarray, shape (N, 2)
        The plants (columns "l", "m").
    success : dict
        ``method -> bool (N,)`` of trial 0.
    failed_plants : dict
        ``method -> [number of plants that fail, one per trial]``.
    """

    config: dict
    n_clusters: int
    failure_rates: dict
    statistics: dict
    tests: dict
    psi: np.ndarray
    success: dict
    failed_plants: dict = None

    def __post_init__(self):
        if self.failed_plants is None:
            n = self.psi.shape[0]
            self.failed_plants = {m: [int(round(r * n)) for r in v]
                                  for m, v in self.failure_rates.items()}

    @property
    def n_trials(self):
        """Training trials (banks) evaluated."""
        return max((len(v) for v in self.failure_rates.values()), default=0)

    def test_conditions(self):
        """The test the rates are from, as typed values with their units in the keys.

        Returns
        -------
        dict
            ``plants``, ``grid`` ([n, n]), ``box`` (``{"l": [lo, hi] (m), "m":
            [lo, hi] (kg)}``), ``x0`` ([theta (rad), omega (rad/s)]: hanging at
            rest), ``steps``, ``dt_s``, ``duration_s``, ``u_max_N_m``,
            ``tol_rad``, ``hold_s``, ``memberships`` (``"true parameters"`` or
            ``"rls estimates"``).
        """
        from ..models.pendulum.dynamics import DT

        c = self.config
        box = c.get("box") or {"l": [6.0, 8.0], "m": [0.5, 2.5]}
        return {"plants": int(self.psi.shape[0]), "grid": [int(c["grid"])] * 2,
                "box": {k: [float(v) for v in b] for k, b in box.items()},
                "x0": [float(np.pi), 0.0], "steps": int(c["steps"]), "dt_s": DT,
                "duration_s": float(c["steps"] * DT), "u_max_N_m": float(c["u_max"]),
                "tol_rad": float(c["tol"]), "hold_s": float(c["hold"]),
                "memberships": "true parameters" if c.get("estimate") is None
                else "rls estimates"}

    def conditions(self):
        """The test in one sentence (the first line of :meth:`markdown`)."""
        t = self.test_conditions()
        box = ", ".join(f"{n} in [{lo:g}, {hi:g}] {u}" for (n, (lo, hi)), u in
                        zip(t["box"].items(), ("m", "kg")))
        return (f"Test: {t['plants']} pendulums on a {t['grid'][0]} x {t['grid'][1]} grid "
                f"({box}), each starting at theta = pi (hanging at rest), "
                f"{t['duration_s']:g} s ({t['steps']} samples of {t['dt_s']:g} s) at "
                f"{t['u_max_N_m']:g} N m; a plant fails unless |theta| <= {t['tol_rad']:g} "
                f"rad over the final {t['hold_s']:g} s; memberships from the "
                f"{t['memberships']}.")

    def markdown(self):
        """The table, after a line stating the test.

        One trial (one bank): failure % and failed plants per method.  Several
        trials: median and quartiles of the failure % across trials and the
        p-value of the Mann-Whitney U test against FERL.
        """
        n = self.psi.shape[0]
        head = self.conditions()
        if self.n_trials <= 1:
            lines = [head, "", f"| method (K = {self.n_clusters}, one bank) | failure % | "
                     "failed plants |", "|---|---|---|"]
            for m, rates in self.failure_rates.items():
                lines.append(f"| {m} | {100 * rates[0]:.2f} | {self.failed_plants[m][0]} of "
                             f"{n} |")
            return "\n".join(lines) + "\n"
        lines = [head + f" Over {self.n_trials} training trials: median and quartiles across "
                 f"trials, p of a two-sided Mann-Whitney U test against FERL.", "",
                 f"| method (K = {self.n_clusters}) | trials | median failure % | "
                 "quartiles % | p vs FERL |", "|---|---|---|---|---|"]
        for m, rates in self.failure_rates.items():
            st = self.statistics[m]
            p = self.tests.get(m, {}).get("pvalue")
            lines.append(f"| {m} | {len(rates)} | {100 * st['median']:.2f} | "
                         f"{100 * st['q1']:.2f} - {100 * st['q3']:.2f} | "
                         f"{'-' if p is None else f'{p:.3g}'} |")
        return "\n".join(lines) + "\n"

    def to_dict(self):
        """The figures as a dict (values may be NumPy scalars).

        Every rate is a fraction of the plants (0 to 1), as ``units`` says
        (:data:`UNITS`); ``test_conditions`` holds the test with the unit of each
        value in its key; ``config["estimate"]`` is None (true parameters) or
        ``"rls"``.
        """
        return {"config": self.config, "test_conditions": self.test_conditions(),
                "n_clusters": self.n_clusters, "n_trials": self.n_trials,
                "failure_rates": self.failure_rates, "failed_plants": self.failed_plants,
                "statistics": self.statistics, "tests": self.tests, "units": dict(UNITS)}

    def save_json(self, path):
        """Write :meth:`to_dict` as JSON (NumPy values as numbers and lists)."""
        safeio.write_json(path, self.to_dict(), indent=2)


class _Progress:
    """Progress of the rollouts on stderr: a tqdm bar, one step per method and trial."""

    def __init__(self, total, desc):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=desc, unit="rollout", file=sys.stderr,
                        dynamic_ncols=True)

    def start(self, label):
        self.bar.set_postfix_str(label, refresh=True)

    def done(self):
        self.bar.update(1)

    def close(self):
        self.bar.close()


def _methods_run(cfg, bank, dr_policy, validity):
    """How many controllers :func:`evaluate_offsets` runs (for the progress bar)."""
    n = sum(1 for m, f in _ENSEMBLES.items() if m in cfg.methods and bank is not None
            and (f != "validated" or validity is not None))
    return n + ("dr" in cfg.methods and dr_policy is not None) + ("oracle" in cfg.methods)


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
    from ..bank import PolicyBank
    from ..models.pendulum.swingup import EnergySwingUp
    from ..policy import CallablePolicy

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
    from ..ensemble import FuzzyEnsemble, SwitchedEnsemble
    from ..models import pendulum
    from ..models.pendulum.swingup import EnergySwingUp
    from ..validity import ValidatedEnsemble

    out = {}
    tol = cfg.agreement_tol
    kw = {"agreement_tol": tol, "agreement_units": "range" if tol is not None else "action",
          "check_centers": False, "param_names": ("l", "m")}
    for method, fusion in _ENSEMBLES.items():
        if method not in cfg.methods or bank is None or fusion == "validated" and validity is None:
            continue
        if fusion == "validated":
            out[method] = ValidatedEnsemble(bank, partition, validity, **kw)
        elif method == "ferl_switched":
            out[method] = SwitchedEnsemble(bank, partition, pendulum.near_upright(
                cfg.upright_angle), fusion=fusion, **kw)
        else:
            out[method] = FuzzyEnsemble(bank, partition, fusion=fusion, **kw)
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
    from ..checks import positive_int
    from ..models import pendulum

    n = positive_int(n, "n", 1)
    space = pendulum.default_space() if space is None else space
    if tuple(space.names) != ("l", "m"):
        raise FerlValueError(f"space must be over ('l', 'm'), got {tuple(space.names)}")
    return space.sample(n, seed=np.random.SeedSequence(int(seed)))


def evaluate_offsets(bank, partition, dr_policy=None, config=None, psi=None, singles=False,
                     validity=None, progress=False):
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
    progress : bool, optional
        Show a progress bar on stderr, one step per method (each a batched
        rollout of every plant).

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
    from ..estimator import ModelEstimator
    from ..estimator_loop import EstimatorInTheLoop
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
    bar = progress if isinstance(progress, _Progress) else \
        _Progress(len(ctrls), f"{psi.shape[0]} plants") if progress else None
    for method, ctrl in ctrls.items():
        if bar is not None:
            bar.start(method)
        if cfg.estimate == "rls" and (method in _ENSEMBLES or method == "oracle"):
            est = ModelEstimator(pendulum.RLS_MODEL, n_batch=psi.shape[0], params0=cfg.rls_params0,
                                 u_max=cfg.u_max)
            ctrl = EstimatorInTheLoop(ctrl, est, u_max=cfg.u_max)
        res = rollout(plant, ctrl, psi, x0, cfg.steps)
        offsets[method] = final_offset(res, hold=cfg.hold)
        if bar is not None:
            bar.done()
    if bar is not None and bar is not progress:
        bar.close()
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
    return {"failure": float(failure_rate(ok)),
            "failure_vs_tol": {repr(float(t)): float(failure_rate(success_within(off, t)))
                               for t in tolerances},
            "median_offset_success": float(np.median(off[ok])) if ok.any() else None,
            "n": int(off.size)}


def evaluate_methods(bank, partition, dr_policy=None, config=None, validity=None,
                     progress=False):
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
    progress : bool, optional
        Show a progress bar on stderr, one step per method.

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
    psi, offsets = evaluate_offsets(bank, partition, dr_policy, cfg, validity=validity,
                                    progress=progress)
    return psi, {m: success_within(o, cfg.tol) for m, o in offsets.items()}


def run_failure_stats(trials, dr_policies=None, config=None, out_dir=None, label=None,
                      progress=False):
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
        Writes ``failures.json``, ``failures.md``, ``failure_map.png`` (trial 0)
        and, with several trials, ``failures_box.png`` (the failure % across
        trials per method), with one trial ``failures_bar.png`` (its failure %
        per method) when given.
    label : str, optional
        What the policies are (e.g. ``"ddpg"`` or ``"centre-oracle"``), stored
        in the outputs.
    progress : bool, optional
        Show a progress bar on stderr, one step per method and trial (each a
        batched rollout of every plant; ``ferl evaluate`` shows it).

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
    Test: 16 pendulums on a 4 x 4 grid (l in [6, 8] m, m in [0.5, 2.5] kg), each starting
    at theta = pi (hanging at rest), 20 s (400 samples of 0.05 s) at 50 N m; a plant fails
    unless |theta| <= 0.1 rad over the final 5 s; memberships from the true parameters.
    Over 2 training trials: median and quartiles across trials, p of a two-sided
    Mann-Whitney U test against FERL.
    <BLANKLINE>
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

    One bank: its failure % and count per method, and a bar chart:

    >>> one = run_failure_stats([(center_oracle_bank(part), part)], dr_policies=[swing],
    ...                         config=cfg, out_dir=out)
    >>> print(one.markdown())
    Test: 16 pendulums on a 4 x 4 grid ... memberships from the true parameters.
    <BLANKLINE>
    | method (K = 3, one bank) | failure % | failed plants |
    |---|---|---|
    | ferl | 31.25 | 5 of 16 |
    | nearest | 31.25 | 5 of 16 |
    | dr | 31.25 | 5 of 16 |
    | oracle | 0.00 | 0 of 16 |
    <BLANKLINE>
    >>> "failures_bar.png" in os.listdir(out), one.to_dict()["units"]["failure_rates"]
    (True, 'fraction of the plants that fail (0 to 1), one per trial')
    """
    from ..metrics import failure_rate, mann_whitney, summary_statistics

    cfg = config or FailureConfig()
    if not trials:
        raise FerlArgument("trials must hold at least one (bank, partition) pair")
    dr_policies = list(dr_policies or [None] * len(trials))
    if len(dr_policies) != len(trials):
        raise FerlDimension(f"{len(dr_policies)} DR policies for {len(trials)} trials")
    unpacked = [(tuple(trial) + (None,))[:3] for trial in trials]
    bar = None
    if progress:
        total = sum(_methods_run(cfg, bank, dr, validity)
                    for (bank, _, validity), dr in zip(unpacked, dr_policies))
        bar = _Progress(total, f"{len(trials)} trial{'s' if len(trials) > 1 else ''} x "
                               f"{cfg.grid ** 2} plants")
    rates, counts, first = {}, {}, None
    try:
        for t, ((bank, part, validity), dr) in enumerate(zip(unpacked, dr_policies)):
            if bar is not None and len(trials) > 1:
                bar.bar.set_description(f"trial {t + 1} of {len(trials)}, "
                                        f"{cfg.grid ** 2} plants")
            psi, success = evaluate_methods(bank, part, dr, cfg, validity, progress=bar)
            first = first or (psi, success, part)
            for m, s in success.items():
                r = failure_rate(s)
                rates.setdefault(m, []).append(float(r))
                counts.setdefault(m, []).append(r.count)
    finally:
        if bar is not None:
            bar.close()
    stats = {m: summary_statistics(np.asarray(v)) for m, v in rates.items()}
    tests = {m: mann_whitney(rates["ferl"], v) for m, v in rates.items()
             if m != "ferl" and "ferl" in rates and len(v) > 1 and len(rates["ferl"]) > 1}
    conf = asdict(cfg)
    conf["policies"] = label
    result = FailureResult(conf, trials[0][1].n_clusters, rates, stats, tests, first[0],
                           first[1], counts)
    if out_dir is not None:
        _write(result, first[2], out_dir)
    return result


def _write(result, partition, out_dir):
    from ..plotting import figure, plot_partition

    os.makedirs(out_dir, exist_ok=True)
    result.save_json(os.path.join(out_dir, "failures.json"))
    safeio.write_file(os.path.join(out_dir, "failures.md"), result.markdown())
    t = result.test_conditions()
    grid = f"{t['grid'][0]} x {t['grid'][1]} grid"
    fig = figure(figsize=(6, 3.5))
    ax = fig.subplots()
    names = list(result.failure_rates)
    if result.n_trials > 1:
        ax.boxplot([100 * np.asarray(result.failure_rates[m]) for m in names])
        ax.set_xticks(range(1, len(names) + 1), names)
        ax.set_ylabel("failure rate (%)")
        ax.set_title(f"{t['plants']} pendulums ({grid}), K = {result.n_clusters}, "
                     f"{result.n_trials} trials", fontsize=10)
        name = "failures_box.png"
    else:                                     # one value per method: bars, not boxes
        values = [100 * result.failure_rates[m][0] for m in names]
        bars = ax.bar(range(len(names)), values, color="tab:blue")
        ax.bar_label(bars, labels=[f"{v:.2f} %" for v in values], fontsize=8)
        ax.set_xticks(range(len(names)), names)
        ax.set_ylabel("failure (% of the plants)")
        ax.set_ylim(0, max(max(values) * 1.2, 1.0))
        ax.set_title(f"{t['plants']} pendulums ({grid}), K = {result.n_clusters}, one bank",
                     fontsize=10)
        name = "failures_bar.png"
    ax.tick_params(axis="x", labelsize=8)
    fig.tight_layout()
    safeio.save_figure(fig, os.path.join(out_dir, name))
    if "ferl" in result.success:
        ax = plot_partition(partition, result.psi, failed=~result.success["ferl"],
                            ax=figure(figsize=(5, 4)).subplots(), units={"l": "m", "m": "kg"})
        n_failed = int((~result.success["ferl"]).sum())
        ax.set_title(f"FERL failures: {n_failed} of {t['plants']} ({grid}), "
                     f"K = {result.n_clusters}", fontsize=10)
        ax.figure.tight_layout()
        safeio.save_figure(ax.figure, os.path.join(out_dir, "failure_map.png"))

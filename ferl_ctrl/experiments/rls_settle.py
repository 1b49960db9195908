"""How fast the estimator settles after a parameter step (``docs/guide/estimation.rst``).

:func:`run_rls_settle` measures the seconds to within 2 % after the mass and the length
step of the paper's scenario (:data:`PAPER_STEPS`) per estimator form and encoder noise, on
validation and test noise seeds; :func:`choose_default_estimator` chooses the estimator's
default form on the validation scenarios :data:`VALIDATION_STEPS`.
:func:`ferl_ctrl.experiments.time_varying.reproduce` runs it beside the time-varying
swing-ups and writes ``rls_settle.json``.
"""

import os
from dataclasses import asdict, dataclass

import numpy as np

from .. import safeio

__all__ = ["RLSSettleConfig", "run_rls_settle", "PAPER_STEPS", "VALIDATION_STEPS",
           "choose_default_estimator"]


@dataclass
class RLSSettleConfig:
    """The estimation scenario of ``docs/guide/estimation.rst`` over noise seeds.

    Examples
    --------
    >>> cfg = RLSSettleConfig()
    >>> cfg.n_seeds, [label for label, _ in cfg.noises], len(cfg.estimators), cfg.goal_noise
    (10, ['noise-free', '16-bit', '12-bit'], 6, '16-bit')
    """

    n_seeds: int = 10
    """Noise realisations per case (one batched rollout)."""
    validation_seed: int = 101
    """Seed of the validation noise (options chosen here)."""
    test_seed: int = 1
    """Seed of the test noise (the reported medians; the docs table's seed)."""
    noises: tuple = (("noise-free", None), ("16-bit", (3.3e-5, 1e-3)),
                     ("12-bit", (4.4e-4, 1e-2)))
    """(label, (sigma_theta, sigma_omega)) encoder noises."""
    estimators: tuple = (
        ("plain RLS (paper, difference)", {"change_detection": False,
                                           "regression": "difference"}),
        ("change detection, difference", {"regression": "difference",
                                          "change_isolation": False}),
        ("change detection, integral", {"regression": "integral",
                                        "change_isolation": False}),
        ("change detection, double", {"regression": "double", "change_isolation": False}),
        ("change detection, integral, isolation", {"regression": "integral",
                                                   "change_isolation": True}),
        ("change detection, double, isolation", {"regression": "double",
                                                 "change_isolation": True}),
    )
    """(label, ModelEstimator options)."""
    t_end: float = 10.0
    """Length of the run (s)."""
    goal_noise: str = "16-bit"
    """Noise label of the goal (issue 11: both steps within 2 % inside 1 s)."""
    goal_seconds: float = 1.0
    """Goal on the larger of the two medians (s)."""


PAPER_STEPS = {"label": "paper: m 2 -> 3 at 2 s, l 7 -> 8 at 4 s", "params0": {"l": 7.0, "m": 2.0},
               "schedule": {"m": [(2.0, 3.0)], "l": [(4.0, 8.0)]}, "guess": {"l": 6.0, "m": 2.5}}
"""The estimation scenario of ``docs/guide/estimation.rst`` (the paper's steps)."""

VALIDATION_STEPS = (
    PAPER_STEPS,
    {"label": "down: m 2 -> 1 at 2 s, l 7.5 -> 6.5 at 4 s", "params0": {"l": 7.5, "m": 2.0},
     "schedule": {"m": [(2.0, 1.0)], "l": [(4.0, 6.5)]}, "guess": {"l": 7.0, "m": 1.5}},
    {"label": "small: m 1 -> 1.4 at 2.5 s, l 6.5 -> 7 at 5 s", "params0": {"l": 6.5, "m": 1.0},
     "schedule": {"m": [(2.5, 1.4)], "l": [(5.0, 7.0)]}, "guess": {"l": 6.5, "m": 1.0}},
    {"label": "far guess: m 2.5 -> 1.5 at 3 s, l 6 -> 7.5 at 5.5 s",
     "params0": {"l": 6.0, "m": 2.5}, "schedule": {"m": [(3.0, 1.5)], "l": [(5.5, 7.5)]},
     "guess": {"l": 8.0, "m": 0.5}},
)
"""Scenarios (two steps each) on which :func:`choose_default_estimator` chooses the
estimator's default form; none of them is a test of the goal."""


def _settle(opts, noise, seed, n, t_end, scenario=PAPER_STEPS):
    from ..estimator import ModelEstimator
    from ..estimator_loop import EstimatorInTheLoop
    from ..metrics import time_to_tolerance
    from ..models import pendulum
    from ..models.pendulum.swingup import EnergySwingUp
    from ..sim import rollout

    dt = 0.05
    est = ModelEstimator(pendulum.RLS_MODEL, n_batch=n, forgetting=0.998, params0=scenario["guess"],
                         dt=dt, **opts)
    loop = EstimatorInTheLoop(EnergySwingUp(u_max=50.0, dt=dt), est, u_max=50.0)
    events = sorted(t for steps in scenario["schedule"].values() for t, _ in steps)
    res = rollout(pendulum.plant(u_max=50.0), loop, scenario["params0"],
                  np.tile([np.pi, 0.0], (n, 1)), int(round(t_end / dt)), dt=dt,
                  schedule=scenario["schedule"],
                  noise_std=None if noise is None else list(noise), seed=seed)
    return time_to_tolerance(res.time[:-1], res.extra["estimates"], res.params[:, :-1],
                             events)


def choose_default_estimator(config=None, scenarios=VALIDATION_STEPS, out_dir=None):
    """Choose the estimator's default form on validation scenarios with noise.

    Every estimator of ``config.estimators`` runs every scenario under every
    noise of ``config.noises`` except the noise-free one, on the validation
    seeds only; its score is the worst, over scenarios and noises, of the larger
    median settle time (first or second step); the smallest score wins (the
    first on ties; never settling scores inf).

    Returns
    -------
    dict
        ``"scores"`` (seconds per estimator; None for never), ``"rows"``
        (per scenario, noise and estimator the two medians), ``"chosen"``; also
        written to ``out_dir/choice.json``.
    """
    cfg = config or RLSSettleConfig()
    rows, worst = [], {label: 0.0 for label, _ in cfg.estimators}
    for sc in scenarios:
        for noise_name, noise in cfg.noises:
            if noise is None:
                continue
            for label, opts in cfg.estimators:
                med = np.median(_settle(dict(opts), noise, cfg.validation_seed, cfg.n_seeds,
                                        cfg.t_end, sc), axis=0)
                rows.append({"scenario": sc["label"], "noise": noise_name,
                             "estimator": label, "median": _seconds(med)})
                worst[label] = max(worst[label], float(np.max(med)))
    chosen = min(worst, key=lambda k: worst[k])
    out = {"config": asdict(cfg), "scenarios": [dict(sc) for sc in scenarios],
           "split": "validation seeds only", "rule": "smallest worst-case larger median",
           "scores": {k: _seconds([v])[0] for k, v in worst.items()}, "rows": rows,
           "chosen": chosen}
    if out_dir is not None:
        safeio.write_json(os.path.join(out_dir, "choice.json"), out, indent=2)
    return out


def run_rls_settle(config=None, out_dir=None):
    """Seconds to within 2 % after the mass and the length step, per estimator.

    The estimator of the goal is chosen on the validation seeds: the one whose
    larger median (m or l step) at ``goal_noise`` is smallest (the first in
    ``estimators`` on a tie); the test seeds only report it.

    Returns
    -------
    dict
        ``{split: {noise: {estimator: {"median": [m, l], "worst": [m, l]}}}}``
        for ``validation`` and ``test``, seconds after the m and the l step
        (None: never within 2 % before the next step or the end), and
        ``goal``: the chosen estimator, its medians on both splits and whether
        the larger test median is at most ``goal_seconds``.

    Examples
    --------
    One estimator, one noise, two noise seeds per split and 6 s runs:

    >>> cfg = RLSSettleConfig(n_seeds=2, noises=(("16-bit", (3.3e-5, 1e-3)),),
    ...                       estimators=(("double", {"regression": "double",
    ...                                              "change_isolation": False}),), t_end=6.0)
    >>> out = run_rls_settle(cfg)
    >>> out["test"]["16-bit"]["double"]                # seconds after the m and l steps
    {'median': [1.125, 0.725], 'worst': [1.15, 0.85]}
    >>> out["goal"]["estimator"], out["goal"]["met_on_test"]
    ('double', False)
    """
    cfg = config or RLSSettleConfig()
    out = {"config": asdict(cfg)}
    for split, seed in (("validation", cfg.validation_seed), ("test", cfg.test_seed)):
        out[split] = {}
        for noise_name, noise in cfg.noises:
            row = out[split][noise_name] = {}
            for label, opts in cfg.estimators:
                tt = _settle(dict(opts), noise, seed, cfg.n_seeds, cfg.t_end)
                row[label] = {"median": _seconds(np.median(tt, axis=0)),
                              "worst": _seconds(np.max(tt, axis=0))}
    if cfg.goal_noise in out["validation"]:
        val = out["validation"][cfg.goal_noise]

        def larger(label):
            return max(np.inf if v is None else v for v in val[label]["median"])

        chosen = min(val, key=larger)           # min keeps the first of equal ones
        test = out["test"][cfg.goal_noise][chosen]["median"]
        out["goal"] = {"estimator": chosen, "noise": cfg.goal_noise,
                       "seconds": cfg.goal_seconds,
                       "validation_median": val[chosen]["median"], "test_median": test,
                       "met_on_test": bool(all(v is not None and v <= cfg.goal_seconds
                                               for v in test))}
    if out_dir is not None:
        safeio.write_json(os.path.join(out_dir, "rls_settle.json"), out, indent=2)
    return out


def _seconds(values):
    """Times rounded to 1 ms; None (JSON null) for never (inf)."""
    return [round(float(v), 3) if np.isfinite(v) else None for v in values]

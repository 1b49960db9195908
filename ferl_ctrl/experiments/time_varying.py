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

On the paper's scenario every controller succeeds, even the ensemble held at
its initial guess, so it shows no adaptation.  :func:`run_adaptation` adds a
family of random time-varying profiles inside ``pendulum.default_space()``
(:func:`draw_profiles`: l and m each start at a random value, then step or
ramp once to another at a random time before or during the swing-up),
batched in one rollout per controller, with Wilson intervals, paired
bootstrap intervals of the differences and exact McNemar tests; RLS options
are chosen on validation profiles (their own seed), the rates reported on test
profiles.  With the bank's :class:`~ferl_ctrl.ValidityMap` the same three
FERL controllers are also run as a :class:`~ferl_ctrl.ValidatedEnsemble`
(``"ferl-validated+rls"`` and its fixed-guess and true-parameter counterparts).
:func:`run_rls_settle` measures the estimation scenario of ``docs/guide/estimation.rst``
(time to 2 % after each step) on validation and test noise seeds.  :func:`reproduce` runs all
three and writes ``docs/results/time-varying/``.
"""

import os
from dataclasses import asdict, dataclass, field

import numpy as np

from .. import safeio
from ..stats import mcnemar_exact, paired_bootstrap_difference, wilson_interval

__all__ = ["TimeVaryingConfig", "run_time_varying", "plot_response", "AdaptationConfig",
           "draw_profiles", "ProfileSchedule", "run_adaptation", "RLSSettleConfig",
           "run_rls_settle", "PAPER_STEPS", "VALIDATION_STEPS", "choose_default_estimator",
           "reproduce"]


@dataclass
class TimeVaryingConfig:
    """The paper's scenario (defaults).

    Examples
    --------
    >>> cfg = TimeVaryingConfig()
    >>> cfg.params0, cfg.schedule, cfg.steps * 0.05
    ({'l': 7.0, 'm': 2.0}, {'m': [(2.0, 3.0)], 'l': [(4.0, 8.0)]}, 20.0)
    """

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
        ``success`` and ``final_offset`` (largest ``abs(wrap(theta))`` over the final
        5 s, rad) per controller, ``time``, ``theta``/``u`` trajectories and the RLS
        ``estimates`` (T, 2) of the FERL loop.

    Examples
    --------
    With model-based stand-ins for the bank
    (:func:`~ferl_ctrl.experiments.failures.center_oracle_bank`) and, as DR policy,
    the swing-up designed for the centre of the box: the 3 kg mass is outside the
    box, and only the oracle on the RLS estimates swings it up.

    >>> import os, tempfile
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.experiments.failures import center_oracle_bank
    >>> from ferl_ctrl.models import pendulum
    >>> space = pendulum.default_space()
    >>> part = fc.fcm(space.grid(8), 3, space=space, seed=0)
    >>> law = fc.EnergySwingUp(u_max=50.0)
    >>> swing = fc.CallablePolicy(lambda x: law(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
    ...                           u_max=50.0)
    >>> out_dir = tempfile.mkdtemp()
    >>> out = run_time_varying(center_oracle_bank(part), part, dr_policy=swing,
    ...                        out_dir=out_dir)
    >>> out["success"]
    {'ferl+rls': False, 'ferl (true params)': False, 'dr': False, 'oracle+rls': True}
    >>> out["time"].shape, out["estimates"].shape, out["estimates"][-1].round(2).tolist()
    ((401,), (400, 2), [8.0, 3.0])
    >>> sorted(os.listdir(out_dir))
    ['time_varying.json', 'time_varying.png']
    """
    from ..ensemble import FuzzyEnsemble
    from ..estimator import ModelEstimator
    from ..estimator_loop import EstimatorInTheLoop
    from ..metrics import final_offset, swingup_success
    from ..models import pendulum
    from ..models.pendulum.swingup import EnergySwingUp
    from ..sim import rollout

    cfg = config or TimeVaryingConfig()
    plant = pendulum.plant(u_max=cfg.u_max)
    units = "range" if cfg.agreement_tol is not None else "action"

    def ensemble():
        return FuzzyEnsemble(bank, partition, fusion="fcm", agreement_tol=cfg.agreement_tol,
                             agreement_units=units, check_centers=False,
                             param_names=plant.param_names)

    def estimator():
        return ModelEstimator(pendulum.RLS_MODEL, n_batch=1, forgetting=cfg.forgetting,
                              params0=cfg.guess, u_max=cfg.u_max)

    loops = {"ferl+rls": EstimatorInTheLoop(ensemble(), estimator(), u_max=cfg.u_max),
             "ferl (true params)": ensemble()}
    if dr_policy is not None:
        loops["dr"] = lambda x, psi: dr_policy(x)
    loops["oracle+rls"] = EstimatorInTheLoop(EnergySwingUp(u_max=cfg.u_max), estimator(),
                                             u_max=cfg.u_max)
    out = {"config": asdict(cfg), "success": {}, "final_offset": {}, "theta": {}, "u": {}}
    for name, ctrl in loops.items():
        res = rollout(plant, ctrl, cfg.params0, [np.pi, 0.0], cfg.steps,
                      schedule=cfg.schedule, noise_std=cfg.noise_std, seed=cfg.seed)
        out["success"][name] = bool(swingup_success(res)[0])
        out["final_offset"][name] = float(final_offset(res)[0])
        out["theta"][name] = res.state("theta")[0]
        out["u"][name] = np.clip(res.actions[0, :, 0], -cfg.u_max, cfg.u_max)
        if name == "ferl+rls":
            out["estimates"] = res.extra["estimates"][0]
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
    from ..plotting import pi_ticks

    t = out["time"]
    for name, th in out["theta"].items():
        ok = "ok" if out["success"][name] else "failed"
        if theta_ax is not None:             # unwrapped: a full turn is not a jump
            theta_ax.plot(t, np.unwrap(np.asarray(th, float)), label=f"{name} ({ok})")
        if torque_ax is not None:
            torque_ax.step(t[:-1], out["u"][name], where="post", lw=0.8)
    if theta_ax is not None:
        theta_ax.set_ylabel(r"$\theta$ (rad, unwrapped)")
        pi_ticks(theta_ax)
        theta_ax.legend(fontsize=7)
    if torque_ax is not None:
        torque_ax.set_ylabel("u applied (N m)")
    if estimate_ax is not None:
        for j, (name, c) in enumerate((("l", "C0"), ("m", "C1"))):
            estimate_ax.plot(t[:-1], out["estimates"][:, j], c, label=f"{name} estimate")
            estimate_ax.plot(t[:-1], out["truth"][:, j], c + "--", label=f"{name} true")
        estimate_ax.set_ylabel("l (m), m (kg)")
        estimate_ax.set_xlabel("t (s)")
        estimate_ax.legend(fontsize=7, ncol=2)


def _write(out, out_dir):
    from ..plotting import figure

    os.makedirs(out_dir, exist_ok=True)
    fig = figure(figsize=(7, 7))
    axes = fig.subplots(3, 1, sharex=True)
    plot_response(out, *axes)
    fig.tight_layout()
    safeio.save_figure(fig, os.path.join(out_dir, "time_varying.png"))
    safeio.write_json(os.path.join(out_dir, "time_varying.json"),
                      {"config": out["config"], "success": out["success"],
                       "final_offset": out["final_offset"]}, indent=2)


# ---------------------------------------------------------------- random profiles
@dataclass
class AdaptationConfig:
    """Random time-varying profiles: which, how many, and the loop settings.

    Examples
    --------
    >>> cfg = AdaptationConfig(n_profiles=20)
    >>> cfg.n_profiles, cfg.validation_seed, cfg.test_seed
    (20, 1, 2)
    >>> [label for label, _ in cfg.rls_candidates]
    ['integral', 'double', 'double+isolation']
    """

    n_profiles: int = 500
    """Profiles per split (validation and test each)."""
    validation_seed: int = 1
    """Seed of the validation profiles and their noise (RLS options chosen here)."""
    test_seed: int = 2
    """Seed of the test profiles and their noise (the reported rates)."""
    change_window: tuple = (0.0, 8.0)
    """Start times of the changes are uniform here (s): before and during the swing-up."""
    ramp_duration: tuple = (0.5, 4.0)
    """Durations of the ramps are uniform here (s)."""
    p_ramp: float = 0.5
    """Probability that a parameter ramps (else it steps)."""
    guess: dict = None
    """Fixed guess and initial RLS estimate (None: the centre of the space)."""
    box: dict = None
    """Parameter box of the profiles, ``{"l": (lo, hi), "m": (lo, hi)}`` (None: the paper's,
    ``pendulum.default_space()``); the RLS estimates are clipped to half its lower and
    twice its upper bounds."""
    rls_candidates: tuple = (("integral", {"regression": "integral",
                                           "change_isolation": False}),
                             ("double", {"regression": "double", "change_isolation": False}),
                             ("double+isolation", {"regression": "double",
                                                   "change_isolation": True}))
    """(label, ModelEstimator options) tried on the validation profiles."""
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
    n_boot: int = 10_000
    """Bootstrap resamples of the paired differences."""
    boot_seed: int = 20240611
    """Seed of the bootstrap."""


def draw_profiles(n, seed, space=None, change_window=(0.0, 8.0), ramp_duration=(0.5, 4.0),
                  p_ramp=0.5):
    """Random step/ramp profiles of every parameter inside a parameter space.

    Each parameter of each profile starts at a value uniform in its range and
    changes once, at a time uniform in ``change_window``, to another value
    uniform in its range: a step (duration 0) or, with probability ``p_ramp``,
    a linear ramp of a duration uniform in ``ramp_duration``.  Every value
    along the way is inside the space (a ramp is a convex combination).

    Parameters
    ----------
    n : int
        Number of profiles.
    seed : int
        Seed of the draw.
    space : ParameterSpace, optional
        ``pendulum.default_space()`` by default.
    change_window, ramp_duration : (float, float), optional
    p_ramp : float, optional

    Returns
    -------
    dict
        ``names``, ``start``, ``end`` (n, d), ``t0`` and ``duration`` (n, d) in s.

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> pr = draw_profiles(4, seed=0)
    >>> pr["names"], pr["start"].shape, pr["duration"].round(2).tolist()   # 0: a step
    (('l', 'm'), (4, 2), [[0.0, 3.03], [0.0, 0.0], [0.0, 0.0], [0.0, 1.75]])
    >>> space = pendulum.default_space()
    >>> bool(all(((pr[k] >= space.low) & (pr[k] <= space.high)).all() for k in ("start", "end")))
    True
    """
    from ..checks import positive_int
    from ..exceptions import FerlValueError
    from ..models import pendulum

    n = positive_int(n, "n")
    space = space or pendulum.default_space()
    lo, hi = np.asarray(space.low, float), np.asarray(space.high, float)
    (a, b), (ra, rb) = change_window, ramp_duration
    if not (0.0 <= a <= b and 0.0 < ra <= rb and 0.0 <= p_ramp <= 1.0):
        raise FerlValueError(f"need 0 <= change_window, 0 < ramp_duration (ordered) and "
                             f"p_ramp in [0, 1], got {change_window}, {ramp_duration}, "
                             f"{p_ramp}")
    rng = np.random.default_rng(seed)
    d = lo.size
    start = lo + (hi - lo) * rng.random((n, d))
    end = lo + (hi - lo) * rng.random((n, d))
    t0 = a + (b - a) * rng.random((n, d))
    ramp = rng.random((n, d)) < p_ramp
    duration = np.where(ramp, ra + (rb - ra) * rng.random((n, d)), 0.0)
    return {"names": tuple(space.names), "start": start, "end": end, "t0": t0,
            "duration": duration}


class ProfileSchedule:
    """A :func:`draw_profiles` result as a rollout schedule ``f(t, base)``.

    A step takes its new value from ``t0`` on (inclusive, as a dict schedule);
    a ramp goes linearly from ``start`` at ``t0`` to ``end`` at ``t0 + duration``.

    Parameters
    ----------
    profiles : dict
        From :func:`draw_profiles`.

    Examples
    --------
    One profile: l ramps from 6 to 8 m over 1 s to 3 s, m steps from 1 to 2 kg at 2 s.

    >>> import numpy as np
    >>> pr = {"names": ("l", "m"), "start": np.array([[6.0, 1.0]]),
    ...       "end": np.array([[8.0, 2.0]]), "t0": np.array([[1.0, 2.0]]),
    ...       "duration": np.array([[2.0, 0.0]])}
    >>> sched = ProfileSchedule(pr)
    >>> [sched(t).tolist() for t in (0.0, 1.0, 2.0, 3.0)]
    [[[6.0, 1.0]], [[6.0, 1.0]], [[7.0, 2.0]], [[8.0, 2.0]]]
    >>> sched = ProfileSchedule(draw_profiles(5, seed=1))   # as a rollout's ``schedule``
    >>> sched(0.0).shape
    (5, 2)
    """

    def __init__(self, profiles):
        self.profiles = profiles

    def __call__(self, t, base=None):
        pr = self.profiles
        dur = pr["duration"]
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(dur > 0, (t - pr["t0"]) / np.where(dur > 0, dur, 1.0),
                            np.where(t >= pr["t0"], 1.0, 0.0))
        frac = np.clip(frac, 0.0, 1.0)
        return pr["start"] + (pr["end"] - pr["start"]) * frac


def _adaptation_rollouts(cfg, bank, partition, dr_policy, profiles, seed, rls_options,
                         methods, validity=None):
    """Success (N,) of each named method on the profiles (one rollout each)."""
    from ..ensemble import FuzzyEnsemble
    from ..estimator import ModelEstimator
    from ..estimator_loop import EstimatorInTheLoop
    from ..metrics import swingup_success
    from ..models import pendulum
    from ..models.pendulum.swingup import EnergySwingUp
    from ..sim import rollout
    from ..validity import ValidatedEnsemble
    from .pretrain import pendulum_box

    plant = pendulum.plant(u_max=cfg.u_max)
    n = profiles["start"].shape[0]
    space = pendulum_box(cfg.box)
    bounds = {k: (0.5 * lo, 2.0 * hi) for k, (lo, hi) in space.bounds.items()}
    guess = cfg.guess or dict(zip(space.names, 0.5 * (np.asarray(space.low, float)
                                                      + np.asarray(space.high, float))))
    fixed = np.tile([guess[k] for k in plant.param_names], (n, 1))
    units = "range" if cfg.agreement_tol is not None else "action"

    def ens(fusion="fcm"):
        kw = {"agreement_tol": cfg.agreement_tol, "agreement_units": units,
              "check_centers": False, "param_names": plant.param_names}
        if fusion == "validated":
            return ValidatedEnsemble(bank, partition, validity, **kw)
        return FuzzyEnsemble(bank, partition, **kw)

    def est():
        return ModelEstimator(pendulum.RLS_MODEL, n_batch=n, forgetting=cfg.forgetting,
                              params0=guess, u_max=cfg.u_max,
                              **{"param_bounds": bounds, **rls_options})

    def build(name):
        fusion = "validated" if name.startswith("ferl-validated") else "fcm"
        if name in ("ferl+rls", "ferl-validated+rls"):
            return EstimatorInTheLoop(ens(fusion), est(), u_max=cfg.u_max)
        if name in ("ferl (fixed guess)", "ferl-validated (fixed guess)"):
            e = ens(fusion)
            return lambda x, psi: e(x, fixed)
        if name in ("ferl (true params)", "ferl-validated (true params)"):
            return ens(fusion)
        if name == "dr":
            return lambda x, psi: dr_policy(x)
        if name == "oracle+rls":
            return EstimatorInTheLoop(EnergySwingUp(u_max=cfg.u_max), est(), u_max=cfg.u_max)
        if name == "oracle (true params)":
            return EnergySwingUp(u_max=cfg.u_max)
        raise KeyError(name)

    sched = ProfileSchedule(profiles)
    x0 = np.tile([np.pi, 0.0], (n, 1))
    out = {}
    for name in methods:
        res = rollout(plant, build(name), profiles["start"], x0, cfg.steps, schedule=sched,
                      noise_std=cfg.noise_std, seed=seed)
        out[name] = np.asarray(swingup_success(res), bool)
    return out


METHODS = ("ferl+rls", "ferl (fixed guess)", "ferl (true params)", "ferl-validated+rls",
           "ferl-validated (fixed guess)", "ferl-validated (true params)", "dr", "oracle+rls",
           "oracle (true params)")
"""Controllers of :func:`run_adaptation` (``dr`` only with a DR policy, ``ferl-validated``
-- a ``ValidatedEnsemble`` of the bank -- only with a validity map)."""


def run_adaptation(config=None, bank=None, partition=None, dr_policy=None, out_dir=None,
                   validity=None):
    """Random time-varying profiles: does scheduling on RLS estimates pay?

    Protocol: each RLS candidate of ``config.rls_candidates`` runs FERL + RLS on
    the validation profiles (``validation_seed``); the best success rate (first
    on ties) is chosen; then every controller runs on the test profiles
    (``test_seed``, other profiles and other noise).  Rates carry 95 % Wilson
    intervals; FERL + RLS is compared, paired by profile, with the fixed guess
    and with the true parameters (difference with a paired bootstrap interval,
    exact McNemar p value).

    Parameters
    ----------
    config : AdaptationConfig, optional
    bank : PolicyBank
        The ensemble's policies (an argument: re-run with any bank).
    partition : FuzzyPartition
    dr_policy : Policy, optional
    out_dir : str, optional
        Writes ``adaptation.json`` and ``adaptation.png``.
    validity : ValidityMap, optional
        The bank's map: adds the ``ferl-validated`` controllers (the same
        bank as a ``ValidatedEnsemble``; the RLS form chosen for FERL +
        RLS), their comparisons and goals.

    Returns
    -------
    dict
        ``validation``, ``chosen``, ``test`` (rates, intervals, comparisons) and
        ``success`` (the test successes per method, (N,) bool arrays).
    """
    from ..exceptions import FerlArgument

    if bank is None or partition is None:
        raise FerlArgument("run_adaptation needs a bank and its partition")
    from .pretrain import pendulum_box

    cfg = config or AdaptationConfig()
    draw = dict(change_window=cfg.change_window, ramp_duration=cfg.ramp_duration,
                p_ramp=cfg.p_ramp, space=pendulum_box(cfg.box))
    val = draw_profiles(cfg.n_profiles, cfg.validation_seed, **draw)
    validation = {}
    for label, opts in cfg.rls_candidates:
        ok = _adaptation_rollouts(cfg, bank, partition, dr_policy, val, cfg.validation_seed,
                                  dict(opts), ("ferl+rls",))["ferl+rls"]
        validation[label] = float(ok.mean())
    chosen = max(validation, key=lambda k: (validation[k], -list(validation).index(k)))
    opts = dict(dict(cfg.rls_candidates)[chosen])
    test = draw_profiles(cfg.n_profiles, cfg.test_seed, **draw)
    methods = [m for m in METHODS if (m != "dr" or dr_policy is not None)
               and (not m.startswith("ferl-validated") or validity is not None)]
    succ = _adaptation_rollouts(cfg, bank, partition, dr_policy, test, cfg.test_seed, opts,
                                methods, validity)
    n = cfg.n_profiles
    rates = {}
    for name, ok in succ.items():
        lo, hi = wilson_interval(int(ok.sum()), n)
        rates[name] = {"rate": float(ok.mean()), "successes": int(ok.sum()), "lo": lo,
                       "hi": hi}
    pairs = [("ferl+rls", "ferl (fixed guess)"), ("ferl+rls", "ferl (true params)")]
    if validity is not None:
        pairs += [("ferl-validated+rls", "ferl-validated (fixed guess)"),
                  ("ferl-validated+rls", "ferl-validated (true params)"),
                  ("ferl-validated+rls", "ferl+rls")]
    paired = {}
    for a, b in pairs:
        d = paired_bootstrap_difference(succ[a], succ[b], cfg.n_boot, cfg.boot_seed)
        paired[f"{a} - {b}"] = {**d, "mcnemar": mcnemar_exact(succ[a], succ[b])}
    r = {k: v["rate"] for k, v in rates.items()}
    goals = {}
    for name in ("ferl", "ferl-validated") if validity is not None else ("ferl",):
        who = "" if name == "ferl" else f"{name}+rls "     # the paper's keys unprefixed
        rls = r[f"{name}+rls"]
        goals.update({
            f"{name}+rls >= 99 %": rls >= 0.99,
            f"{who}within 0.5 pp of true params": rls >= r[f"{name} (true params)"] - 0.005,
            f"{who}>= 20 pp above fixed guess": rls >= r[f"{name} (fixed guess)"] + 0.20})
    out = {"config": asdict(cfg), "interval": "Wilson score, 95 %",
           "paired": "paired percentile bootstrap over profiles (95 %) and exact McNemar",
           "validation": validation, "chosen": chosen, "test": {"n": n, "rates": rates,
                                                                "paired": paired},
           "goals": goals, "success": succ}
    if out_dir is not None:
        _write_adaptation(out, out_dir)
    return out


def _write_adaptation(out, out_dir):
    from ..plotting import figure

    os.makedirs(out_dir, exist_ok=True)
    rates = out["test"]["rates"]
    names = list(rates)
    r = np.array([rates[k]["rate"] for k in names]) * 100
    err = np.array([[rates[k]["rate"] - rates[k]["lo"], rates[k]["hi"] - rates[k]["rate"]]
                    for k in names]).T * 100
    fig = figure(figsize=(7, 1.0 + 0.35 * len(names)))
    ax = fig.subplots()
    ax.barh(names, r, xerr=err, color="C0", capsize=3)
    for i, v in enumerate(r):
        ax.text(1, i, f"{v:.1f} %", va="center", color="w", fontsize=8)
    ax.set_xlim(0, 100)
    ax.invert_yaxis()
    ax.set_xlabel(f"swing-up success on {out['test']['n']} random profiles (%, 95 % Wilson)")
    fig.tight_layout()
    safeio.save_figure(fig, os.path.join(out_dir, "adaptation.png"))
    safeio.write_json(os.path.join(out_dir, "adaptation.json"),
                      {k: v for k, v in out.items() if k != "success"}, indent=2)


# ---------------------------------------------------------------- RLS settle time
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


def reproduce(out_dir="docs/results/time-varying", bank="pendulum-c10"):
    """Run the paper's scenario, the random profiles and the RLS settle times.

    Parameters
    ----------
    out_dir : str, optional
        Where the JSON files and figures go.
    bank : str or Pretrained, optional
        A shipped bank's name or a loaded :class:`ferl_ctrl.pretrained.Pretrained`.

    Returns
    -------
    dict
        ``scenario``, ``adaptation`` and ``settle`` results.
    """
    from .. import pretrained

    pre = pretrained.load(bank) if isinstance(bank, str) else bank
    dr = pretrained.load("pendulum-dr").bank[0]
    scen = run_time_varying(pre.bank, pre.partition, dr, out_dir=out_dir)
    adapt = run_adaptation(AdaptationConfig(), pre.bank, pre.partition, dr, out_dir=out_dir,
                           validity=pre.validity)
    settle = run_rls_settle(out_dir=out_dir)
    return {"scenario": scen, "adaptation": adapt, "settle": settle}

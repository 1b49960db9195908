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
:func:`~ferl_ctrl.experiments.rls_settle.run_rls_settle` measures the estimation scenario
of ``docs/guide/estimation.rst`` (time to 2 % after each step) on validation and test noise
seeds.  :func:`reproduce` runs all three and writes ``docs/results/time-varying/``.
"""

import os
from dataclasses import asdict, dataclass, field

import numpy as np

from .. import safeio
from ..stats import mcnemar_exact, paired_bootstrap_difference, wilson_interval

__all__ = ["TimeVaryingConfig", "run_time_varying", "plot_response", "AdaptationConfig",
           "draw_profiles", "ProfileSchedule", "run_adaptation", "reproduce"]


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
    from .rls_settle import run_rls_settle

    pre = pretrained.load(bank) if isinstance(bank, str) else bank
    dr = pretrained.load("pendulum-dr").bank[0]
    scen = run_time_varying(pre.bank, pre.partition, dr, out_dir=out_dir)
    adapt = run_adaptation(AdaptationConfig(), pre.bank, pre.partition, dr, out_dir=out_dir,
                           validity=pre.validity)
    settle = run_rls_settle(out_dir=out_dir)
    return {"scenario": scen, "adaptation": adapt, "settle": settle}

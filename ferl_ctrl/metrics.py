"""Scores of closed-loop trajectories: success, tracking RMSE, statistics.

* :func:`~ferl_ctrl.swingup_success` - did each pendulum of a batch end upright and stay
  there?  The default is the criterion of the paper's statistics (hold
  :math:`|\\operatorname{wrap}\\theta| \\le 0.1` rad over the final 5 s of the
  20 s episode); ``criterion="benchmark"`` is the looser test of the
  generalisation benchmark the paper cites (:math:`\\pi/3` over the final 100
  steps).  A trajectory with NaN in its window (a plant that left its valid
  region) is a failure.
* :func:`~ferl_ctrl.failure_rate`, :func:`~ferl_ctrl.failure_map` - over a parameter grid;
  the rate is a :class:`Rate`, a float that prints as a percentage with its count.
* :func:`~ferl_ctrl.tracking_rmse` - RMSE per axis and in 3-D, over consecutive time
  windows (the paper's table uses 15 s windows).
* :func:`time_to_tolerance` - how long after each parameter step an estimator's
  estimates take to stay within a relative tolerance of the truth.
* :func:`final_offset` - the largest :math:`|\\operatorname{wrap}\\theta|` over the
  final window, so that success at any tolerance is
  :func:`success_within` ``(final_offset(...), tol)``.
* :func:`~ferl_ctrl.summary_statistics`, :func:`~ferl_ctrl.mann_whitney` - median, quartiles and a
  two-sided Mann-Whitney U test (:func:`scipy.stats.mannwhitneyu`) across trials
  (defined in :mod:`ferl_ctrl.stats`, with the paired tests).

.. math::

    \\text{success}_i = \\bigwedge_{k \\ge T - n_h}
        |\\operatorname{wrap}(\\theta_{i,k})| \\le \\text{tol}, \\qquad
    \\text{RMSE}_w = \\sqrt{\\tfrac{1}{|w|}\\textstyle\\sum_{k \\in w}
        \\lVert p_k - p^{\\rm ref}_k \\rVert^2}

Examples
--------
>>> import numpy as np
>>> from ferl_ctrl import metrics
>>> theta = np.zeros((2, 401)); theta[1, -1] = 0.5   # the second falls at the end
>>> metrics.swingup_success(theta, dt=0.05).tolist()
[True, False]
"""

import numpy as np

from .angles import wrap_angle
from .checks import _show, choice, finite_array, finite_scalar, no_extra_kwargs, positive
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .rls import real_array
from .stats import mann_whitney, summary_statistics  # noqa: F401 (re-exported)

__all__ = [
    "SUCCESS_TOL",
    "SUCCESS_HOLD",
    "BENCHMARK_TOL",
    "BENCHMARK_STEPS",
    "swingup_success",
    "swingup_time",
    "final_offset",
    "success_within",
    "failure_rate",
    "Rate",
    "failure_map",
    "tracking_rmse",
    "time_to_tolerance",
    "summary_statistics",
    "mann_whitney",
]

SUCCESS_TOL = 0.1
"""Default angle bound of the swing-up success test (rad)."""
SUCCESS_HOLD = 5.0
"""Default final window of the swing-up success test (s of the 20 s episode)."""
BENCHMARK_TOL = np.pi / 3
"""Angle bound of the cited generalisation benchmark (rad)."""
BENCHMARK_STEPS = 100
"""Final window of the cited generalisation benchmark (steps)."""


def _wrap(theta):
    return wrap_angle(theta)


def _angles(traj, angle):
    """Angle trajectories (N, T+1) from an array or a RolloutResult."""
    if hasattr(traj, "states") and hasattr(traj, "state_names"):
        if angle not in traj.state_names:
            raise FerlDimension(
                f"angle state {angle!r} is not among the states {traj.state_names}"
            )
        return np.asarray(traj.state(angle), dtype=float), float(traj.time[1] - traj.time[0])
    try:
        arr = np.asarray(traj, dtype=float)
    except (TypeError, ValueError) as err:
        raise FerlArgument(
            f"trajectories must be a RolloutResult or a numeric array, got {_show(traj)}"
        ) from err
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim == 3:  # states (N, T+1, n_x): theta is the first column
        arr = arr[:, :, 0]
    if arr.ndim != 2:
        raise FerlDimension(
            f"angle trajectories must have shape (T+1,), (N, T+1) or (N, T+1, n_x), "
            f"got {arr.shape}"
        )
    return arr, None


def swingup_success(trajectories, dt=None, tol=SUCCESS_TOL, hold=SUCCESS_HOLD,
                    criterion="paper", angle="theta", **kwargs):
    """Which swing-ups ended upright and held there.

    Parameters
    ----------
    trajectories : RolloutResult or array_like
        A :class:`ferl_ctrl.RolloutResult` (its ``angle`` state is used), an
        array of angles (N, T+1) or (T+1,), or states (N, T+1, n_x) whose
        first column is the angle.
    dt : float, optional
        Sample time (s); taken from a RolloutResult, otherwise required
        unless ``criterion="benchmark"``.
    tol : float, optional
        Bound on :math:`|\\operatorname{wrap}\\theta|` (rad), 0.1 by default.
    hold : float, optional
        Length of the final window (s), 5 by default.
    criterion : {"paper", "benchmark"}, optional
        ``"paper"`` uses ``tol`` and ``hold``; ``"benchmark"`` the cited
        generalisation benchmark's :math:`\\pi/3` over the final 100 samples
        (``tol`` and ``hold`` ignored).
    angle : str, optional
        State name of the angle in a RolloutResult.

    Returns
    -------
    ndarray of bool, shape (N,)
        True where every sample of the final window (the last
        ``round(hold / dt) + 1`` samples, so that the 5 s window of a 400-step
        episode is t in [15, 20] s) satisfies the bound.  NaN anywhere in the
        window counts as failure.

    Examples
    --------
    >>> import numpy as np
    >>> th = np.full((3, 401), 0.05)
    >>> th[1, 350] = np.nan          # left its valid region: failure
    >>> th[2, :] = np.pi / 4         # fine for the benchmark only
    >>> swingup_success(th, dt=0.05).tolist()
    [True, False, False]
    >>> swingup_success(th, criterion="benchmark").tolist()
    [True, False, True]
    """
    no_extra_kwargs(kwargs, "swingup_success")
    choice(criterion, "criterion", {"paper", "benchmark"})
    if criterion == "benchmark":
        win = _window(trajectories, angle, None, None, BENCHMARK_STEPS)
        tol = BENCHMARK_TOL
    else:
        tol = positive(tol, "tol")
        win = _window(trajectories, angle, dt, hold, None)
    with np.errstate(invalid="ignore"):
        ok = np.abs(_wrap(win)) <= tol * (1 + 1e-12)  # inclusive, robust to the wrap
    return np.all(ok & np.isfinite(win), axis=1)


def _window(trajectories, angle, dt, hold, n_hold):
    """The final-window angles (N, n_hold) of :func:`~ferl_ctrl.swingup_success`."""
    theta, dt_traj = _angles(trajectories, angle)
    if n_hold is None:
        hold = positive(hold, "hold", strict=False)
        dt = dt_traj if dt is None else positive(dt, "dt")
        if dt is None:
            raise FerlArgument("swingup_success needs dt (s) unless given a RolloutResult")
        n_hold = int(round(hold / dt)) + 1
        if n_hold > theta.shape[1]:
            raise FerlValueError(
                f"hold = {hold:g} s is longer than the trajectories: the final window of "
                f"{n_hold} samples at dt = {dt:g} s exceeds their {theta.shape[1]} samples; "
                f"accepted: hold <= {(theta.shape[1] - 1) * dt:g} s"
            )
    if n_hold > theta.shape[1]:
        raise FerlValueError(
            f"the final window ({n_hold} samples) is longer than the trajectories "
            f"({theta.shape[1]} samples)"
        )
    return theta[:, theta.shape[1] - n_hold:]


def final_offset(trajectories, dt=None, hold=SUCCESS_HOLD, angle="theta"):
    """Largest :math:`|\\operatorname{wrap}\\theta|` over the final window, per trajectory.

    The window is that of :func:`~ferl_ctrl.swingup_success` (the last
    ``round(hold / dt) + 1`` samples), so ``success_within(final_offset(tr),
    tol)`` equals ``swingup_success(tr, tol=tol)`` for every ``tol``: storing
    the offsets keeps success at any tolerance recomputable.

    Parameters
    ----------
    trajectories : RolloutResult or array_like
        As for :func:`~ferl_ctrl.swingup_success`.
    dt : float, optional
        Sample time (s); taken from a RolloutResult.
    hold : float, optional
        Length of the final window (s), 5 by default.
    angle : str, optional
        State name of the angle in a RolloutResult.

    Returns
    -------
    ndarray, shape (N,)
        In [0, pi]; ``inf`` where the window holds NaN or inf (a plant that
        left its valid region never succeeds).

    Examples
    --------
    >>> import numpy as np
    >>> th = np.zeros((2, 401)); th[0, -5] = 0.07; th[1, 390] = np.nan
    >>> final_offset(th, dt=0.05).round(6).tolist()
    [0.07, inf]
    """
    win = _window(trajectories, angle, dt, hold, None)
    with np.errstate(invalid="ignore"):
        off = np.abs(_wrap(win)).max(axis=1)
    return np.where(np.isfinite(win).all(axis=1), off, np.inf)


def success_within(offsets, tol=SUCCESS_TOL):
    """Success from final offsets: ``offset <= tol``.

    Inclusive, as :func:`~ferl_ctrl.swingup_success`.

    Parameters
    ----------
    offsets : array_like
        From :func:`final_offset`; NaN (e.g. a JSON ``null``) or inf fail.
    tol : float, optional

    Examples
    --------
    >>> success_within([0.05, 0.1, 0.2, None], 0.1).tolist()
    [True, True, False, False]
    """
    tol = positive(tol, "tol")
    off = np.asarray(offsets, dtype=float)
    with np.errstate(invalid="ignore"):
        return off <= tol * (1 + 1e-12)


def swingup_time(trajectories, dt=None, tol=SUCCESS_TOL, angle="theta"):
    """Time from which each pendulum stays upright to the end (capture time).

    Parameters
    ----------
    trajectories : RolloutResult or array_like
        As for :func:`~ferl_ctrl.swingup_success`.
    dt : float, optional
        Sample time (s); taken from a RolloutResult.
    tol : float, optional
        Bound on :math:`|\\operatorname{wrap}\\theta|` (rad).
    angle : str, optional
        State name of the angle in a RolloutResult.

    Returns
    -------
    ndarray, shape (N,)
        The first sample time after which every sample satisfies the bound;
        ``inf`` if the last sample does not (or is NaN).

    Examples
    --------
    >>> import numpy as np
    >>> th = np.array([[3.0, 1.0, 0.05, 0.0, 0.0], [3.0, 0.0, 0.0, 0.0, 0.5]])
    >>> swingup_time(th, dt=0.5).tolist()
    [1.0, inf]
    """
    theta, dt_traj = _angles(trajectories, angle)
    dt = dt_traj if dt is None else positive(dt, "dt")
    if dt is None:
        raise FerlArgument("swingup_time needs dt (s) unless given a RolloutResult")
    tol = positive(tol, "tol")
    with np.errstate(invalid="ignore"):
        out = ~(np.abs(_wrap(theta)) <= tol * (1 + 1e-12))        # NaN counts as out
    T = theta.shape[1]
    last_out = np.where(out.any(axis=1), T - 1 - np.argmax(out[:, ::-1], axis=1), -1)
    t = (last_out + 1) * dt
    return np.where(last_out == T - 1, np.inf, t)


class Rate(float):
    """A share of trials: a float (the fraction, 0 to 1) that prints as a percentage.

    ``repr`` and ``str`` are ``"1.00 % (16 of 1600)"``: the percentage to two
    decimals and the count it comes from.  Everything else is the float's:
    arithmetic and comparisons (with numbers and NumPy arrays) give plain
    floats or arrays, ``round(rate, 4)``, ``f"{rate:.3f}"``,
    ``f"{100 * rate:.2f} %"`` and ``json.dumps`` see the fraction
    (``0.010000000000000009``), and it pickles.

    Parameters
    ----------
    value : float
        The fraction.
    count : int
        Trials counted (e.g. failures).
    total : int
        Trials in all.

    Attributes
    ----------
    count, total : int

    Examples
    --------
    >>> import json
    >>> r = Rate(1 - 0.99, 16, 1600)
    >>> r
    1.00 % (16 of 1600)
    >>> print("failure:", r)
    failure: 1.00 % (16 of 1600)
    >>> r < 0.02, round(r, 4), f"{100 * r:.1f} %", json.dumps({"failure": r})
    (True, 0.01, '1.0 %', '{"failure": 0.010000000000000009}')
    >>> r.count, r.total, type(2 * r).__name__
    (16, 1600, 'float')
    """

    __slots__ = ("count", "total")

    def __new__(cls, value, count, total):
        self = super().__new__(cls, value)
        self.count, self.total = int(count), int(total)
        return self

    def __repr__(self):
        return f"{100 * float(self):.2f} % ({self.count} of {self.total})"

    __str__ = __repr__

    def __format__(self, spec):
        return repr(self) if not spec else float(self).__format__(spec)

    def __reduce__(self):
        return (type(self), (float(self), self.count, self.total))


def failure_rate(success):
    """Fraction of failures in a boolean success array.

    Parameters
    ----------
    success : array_like of bool
        One entry per trial (any shape, at least one entry).

    Returns
    -------
    Rate
        A float, the fraction of failures (``1 - mean(success)``), that
        prints as a percentage with the count: ``1.00 % (16 of 1600)``.  Use
        it as any float (``100 * rate``, ``rate < 0.02``, ``json.dumps``);
        ``float(rate)`` drops the count.

    Examples
    --------
    >>> rate = failure_rate([True, True, False, True])
    >>> rate
    25.00 % (1 of 4)
    >>> rate == 0.25, rate.count, rate.total
    (True, 1, 4)
    """
    s = np.asarray(success)
    if s.size == 0:
        raise FerlValueError("failure_rate needs at least one trial, got an empty array")
    if s.dtype != bool:
        raise FerlArgument(f"success must be booleans, got dtype {s.dtype}")
    return Rate(float(1.0 - s.mean()), int(s.size - np.count_nonzero(s)), int(s.size))


def failure_map(success, psi, names=("l", "m")):
    """Failures over a two-parameter grid, ready for ``pcolormesh``.

    Parameters
    ----------
    success : array_like of bool, shape (N,)
    psi : array_like, shape (N, 2)
        Parameters of each trial (a full grid, e.g. ``space.grid(40)``).
    names : (str, str), optional
        Names of the two columns (reported back).

    Returns
    -------
    dict
        ``{names[0]: (n0,) grid values, names[1]: (n1,) grid values,
        "failed": (n1, n0) bool array, "rate": Rate}``; ``failed[j, i]`` is the
        trial at ``(values0[i], values1[j])``, NaN-free; missing grid points
        are reported as failures.

    Examples
    --------
    >>> import numpy as np
    >>> psi = np.array([[6.0, 1.0], [8.0, 1.0], [6.0, 2.0], [8.0, 2.0]])
    >>> fm = failure_map([True, False, True, True], psi)
    >>> fm["failed"].astype(int).tolist(), fm["rate"]
    ([[0, 1], [0, 0]], 25.00 % (1 of 4))
    """
    s = np.asarray(success)
    if s.dtype != bool:
        raise FerlArgument(f"success must be booleans (one per trial), got dtype {s.dtype}: "
                           f"{_show(s)}")
    if s.ndim != 1:
        raise FerlDimension(f"success must be 1-D (one bool per trial), got shape {s.shape}")
    if isinstance(names, (str, bytes)) or not hasattr(names, "__iter__"):
        raise FerlArgument(f"names must be two str (one per column of psi), got {names!r}")
    names = tuple(names)
    if len(names) != 2 or not all(isinstance(n, str) for n in names):
        raise FerlDimension(f"names must be two str (one per column of psi), got "
                            f"{list(names)!r}")
    if names[0] in (names[1], "failed", "rate") or names[1] in ("failed", "rate"):
        raise FerlValueError(f"names must be two distinct str other than 'failed' and "
                             f"'rate' (keys of the result), got {list(names)!r}")
    p = finite_array(psi, "psi")
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] != s.shape[0]:
        raise FerlDimension(
            f"psi must have shape (N, 2) with N = len(success) = {s.shape[0]}, got {p.shape}"
        )
    v0, i0 = np.unique(p[:, 0], return_inverse=True)
    v1, i1 = np.unique(p[:, 1], return_inverse=True)
    failed = np.ones((v1.size, v0.size), dtype=bool)
    failed[i1, i0] = ~s
    return {names[0]: v0, names[1]: v1, "failed": failed, "rate": failure_rate(s)}


def tracking_rmse(position, reference, time=None, window=15.0, start=0.0, axes=("x", "y", "z"),
                  **kwargs):
    """Tracking RMSE per axis and in 3-D, per time window.

    Parameters
    ----------
    position, reference : array_like, shape (T, n_a) or (N, T, n_a)
        Tracked and desired positions (``n_a`` axes, usually 3).
    time : array_like, shape (T,), optional
        Sample times; without it the whole trajectory is one window.
    window : float or None, optional
        Window length (s); 15 s (the paper's table) by default; ``None``
        for one window over everything after ``start``.
    start : float, optional
        Time where the first window begins.
    axes : sequence of str, optional
        Axis names (keys of the result).

    Returns
    -------
    dict
        ``"t0"``, ``"t1"``: window bounds, shape (W,); one entry per axis and
        ``"3d"``, each (W,) or (N, W).  Windows are half open
        :math:`[t_0, t_1)`; the last full window may end exactly at the final
        sample.  Incomplete windows at the end are dropped.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(1501) * 0.02                     # 0 .. 30 s
    >>> ref = np.zeros((t.size, 3))
    >>> pos = np.c_[np.full(t.size, 0.1), np.zeros(t.size), np.where(t < 15, 0.0, 0.2)]
    >>> r = tracking_rmse(pos, ref, t, window=15.0)
    >>> r["x"].round(3).tolist(), r["z"].round(3).tolist(), r["3d"].round(4).tolist()
    ([0.1, 0.1], [0.0, 0.2], [0.1, 0.2236])
    """
    no_extra_kwargs(kwargs, "tracking_rmse")
    pos = finite_array(position, "position")
    ref = finite_array(reference, "reference")
    start = finite_scalar(start, "start")
    if pos.shape != ref.shape or pos.ndim not in (2, 3):
        raise FerlDimension(
            f"position and reference must have the same shape (T, n_a) or (N, T, n_a), got "
            f"{pos.shape} and {ref.shape}"
        )
    axes = tuple(axes)
    if len(axes) != pos.shape[-1]:
        raise FerlDimension(f"axes {axes} do not match {pos.shape[-1]} columns")
    T = pos.shape[-2]
    if T == 0:
        raise FerlDimension(f"position and reference need at least one sample, got shape "
                            f"{pos.shape}")
    err2 = (pos - ref) ** 2
    if time is None:
        t = np.arange(T, dtype=float)
    else:
        t = finite_array(time, "time")
        if t.shape != (T,):
            raise FerlDimension(f"time must have shape ({T},), got {t.shape}")
        if T > 1 and not np.all(np.diff(t) > 0):
            k = int(np.flatnonzero(~(np.diff(t) > 0))[0])
            raise FerlValueError(
                f"time must be strictly increasing sample times, got {_show(t)} "
                f"(time[{k + 1}] = {t[k + 1]:g} after time[{k}] = {t[k]:g})"
            )
    if time is None or window is None:
        masks = [t >= start]
        if not masks[0].any():
            raise FerlValueError(f"start = {start:g} is after the last sample "
                                 f"(t = {t[-1]:g}): no samples to average")
        t0, t1 = np.array([max(start, t[0])]), np.array([t[-1]])
    else:
        window = positive(window, "window")
        eps = 1e-9 * window
        n_win = int(np.floor((t[-1] - start + eps) / window))
        if n_win < 1:
            raise FerlValueError(
                f"the trajectory ({t[0]:g}..{t[-1]:g} s) is shorter than one window "
                f"({window:g} s from {start:g} s)"
            )
        t0 = start + window * np.arange(n_win)
        t1 = t0 + window
        masks = [(t >= a - eps) & (t < b - eps) for a, b in zip(t0, t1)]
        if not masks[-1].any():  # pragma: no cover - defensive
            masks[-1] = (t >= t0[-1] - eps) & (t <= t1[-1] + eps)
    out = {"t0": t0, "t1": t1}
    per_axis = np.stack([err2[..., m, :].mean(axis=-2) for m in masks], axis=-1)  # (..., n_a, W)
    for j, name in enumerate(axes):
        out[name] = np.sqrt(per_axis[..., j, :])
    out["3d"] = np.sqrt(per_axis.sum(axis=-2))
    return out


def time_to_tolerance(time, estimates, truth, events, tol=0.02, end=None):
    """Time after each event until every relative error stays below tol.

    .. math::

        \\tau_i = \\min\\{\\tau \\ge 0 : |\\hat p_j(t)/p_j(t) - 1| < \\text{tol}
        \\;\\forall j,\\; t \\in [t_i + \\tau, t_{i+1})\\}

    Parameters
    ----------
    time : array_like, (T,)
        Sample times.
    estimates, truth : array_like, (T, d) or (N, T, d)
        Estimated and true parameters at those times.
    events : sequence of float
        Times of the parameter steps; each window ends at the next event
        (the last at ``end``, the end of the data by default).
    tol : float, optional
        Relative error bound (2 % by default).
    end : float, optional
        End of the last window.

    Returns
    -------
    ndarray, (n_events,) or (N, n_events)
        Seconds after each event; ``inf`` when the errors are not all below
        ``tol`` by the end of its window.

    Examples
    --------
    >>> t = np.arange(10) * 0.5
    >>> truth = np.where(t < 2.0, 1.0, 1.5)[:, None]
    >>> est = np.where(t < 2.5, 1.0, 1.5)[:, None]
    >>> time_to_tolerance(t, est, truth, events=[0.0, 2.0])
    array([0. , 0.5])
    >>> time_to_tolerance(t, np.ones((10, 1)), truth, events=[0.0, 2.0]).tolist()
    [0.0, inf]
    """
    t = real_array(time, "time", "a 1-D array of sample times")
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)):
        raise FerlDimension(f"time must be a non-empty finite 1-D array, got {_show(t)}")
    est = real_array(estimates, "estimates")
    tru = real_array(truth, "truth")
    if est.ndim not in (2, 3) or tru.ndim not in (2, 3):
        raise FerlDimension(
            f"estimates and truth must be (T, d) or (N, T, d), got {est.shape} and {tru.shape}"
        )
    if not np.all(np.isfinite(tru)) or np.any(tru == 0):
        raise FerlValueError(
            f"truth must be finite and nonzero (the errors are relative), got {_show(tru)}"
        )
    tol = positive(tol, "tol")
    ev = real_array(events, "events", "a sequence of event times")
    if ev.ndim != 1:
        raise FerlDimension(f"events must be a 1-D sequence of times, got shape {ev.shape}")
    if not np.all(np.isfinite(ev)):
        raise FerlValueError(f"events must be finite times, got {_show(ev)}")
    if end is not None:
        end = real_array(end, "end", "a real number")
        if end.ndim != 0 or not np.isfinite(end):
            raise FerlValueError(f"end must be a finite time, got {_show(end)}")
    single = est.ndim == 2
    est, tru = np.atleast_3d(est[None] if single else est), np.asarray(
        tru[None] if tru.ndim == 2 else tru)
    if est.shape[1] != t.shape[0] or tru.shape[-2:] != est.shape[-2:]:
        raise FerlDimension(
            f"estimates {est.shape} and truth {tru.shape} must be (N, T, d) with T = "
            f"{t.shape[0]} samples"
        )
    err = np.max(np.abs(est / tru - 1.0), axis=-1)
    edges = [float(e) for e in ev] + [t[-1] + 1e-9 if end is None else float(end)]
    out = np.full((err.shape[0], len(ev)), np.inf)
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        sel = (t >= a - 1e-9) & (t < b)
        ts = t[sel]
        for n, e in enumerate(err[:, sel]):
            bad = np.flatnonzero(~(e < tol))
            if bad.size == 0:
                out[n, i] = 0.0
            elif bad[-1] < e.size - 1:
                out[n, i] = ts[bad[-1] + 1] - a
    return out[0] if single else out

"""The RLS recursion and its options (plain, batched, change detection).

The paper identifies the plant parameters online with recursive least squares
with forgetting factor :math:`\\lambda` (eq. rls and the two that follow):

.. math::

    \\hat\\psi(t) = \\hat\\psi(t-1) + L(t)\\,[y(t) - \\varphi^T(t)\\hat\\psi(t-1)]

    L(t) = \\frac{P(t-1)\\varphi(t)}{\\lambda + \\varphi^T(t) P(t-1) \\varphi(t)}

    P(t) = \\frac{1}{\\lambda}\\left[P(t-1) - \\frac{P(t-1)\\varphi(t)\\varphi^T(t)
    P(t-1)}{\\lambda + \\varphi^T(t) P(t-1)\\varphi(t)}\\right]

Engine.  The recursion is written here in vectorised NumPy (``einsum`` over
N plants), not delegated to ``filterpy``: the failure statistics run it on 1600
plants at once, and ``filterpy.kalman.KalmanFilter`` is one filter per Python
object (a Python loop over plants) with no place for the safeguards below.
RLS with forgetting is a Kalman filter with F = I, Q = 0, R = 1, H = phi^T and
fading memory ``alpha = 1/sqrt(lambda)``; the tests check that this module
matches ``filterpy``'s ``predict(); update()`` step for step to 1e-10.

Safeguards (each an option with a default; on well-excited data and with the
covariance inside its bound none of them acts, so ``RLS(n, forgetting,
theta0, P0)`` is exactly the paper's recursion):

* ``trace_max`` -- covariance bound: when ``trace(P) >= trace_max`` forgetting
  is stopped (lambda = 1 for that sample), so ``trace(P) <= trace_max /
  lambda`` forever, however long the regressor carries no information
  (without it P grows like :math:`\\lambda^{-k}`);
* ``dead_zone`` -- a sample whose regressor satisfies ``|phi_i| <= dead_zone_i``
  for every i carries no information: it is skipped (no update, no
  forgetting) and counted in ``n_dead``;
* NaN/inf in ``phi`` or ``y`` -- the sample is skipped, the estimate held, and
  ``n_skipped`` incremented; the estimate is never NaN;
* an update that would overflow (e.g. ``phi = [1e308, 1e308]``) or leave P
  not symmetric positive definite (rounding, with P huge against phi) is
  refused the same way: the whole state of that row is kept and
  ``n_skipped`` incremented, so theta, P and the detector's statistics stay
  finite and P stays positive definite at every sample;
* ``bounds`` -- projection of the estimate onto a box; the pendulum block also
  clips the *physical* estimates (``l_hat``, ``m_hat``) to a valid range.

Tracking abrupt changes.  Once P has converged, lambda = 0.998 remembers about
500 samples (25 s at 0.05 s), so plain RLS follows a parameter step slowly.
``change_detection=True`` adds a two-sided CUSUM on the normalised innovation

.. math::

    z_k = \\frac{y_k - \\varphi_k^T \\hat\\psi_{k-1}}
              {\\hat\\sigma_k \\sqrt{1 + \\varphi_k^T P_{k-1} \\varphi_k / \\lambda}},
    \\quad
    g^\\pm_k = \\max(0,\\; g^\\pm_{k-1} \\pm \\operatorname{clip}(z_k, \\pm z_c) - \\kappa)

with :math:`\\hat\\sigma` a winsorised running estimate of the noise scale
(frozen while a change is building up).  When :math:`\\max g^\\pm > h` the
covariance is reset to ``P_reset`` *before* the sample is used, so the new
data dominates at once; after an alarm the detector holds off for a few
samples.  A reset relative to the estimate (``reset_scale``) is bounded by
``reset_max`` (default ``100 * P0_ii``): on noise-free data the noise scale
sits at its floor and the unbounded reset, about ``theta^2 / 1e-18``, lost
positive definiteness in the next update.  See :class:`~ferl_ctrl.ChangeDetection` for
the defaults.

:class:`BatchRLS` advances N independent estimators with ``einsum`` (no
Python loop over plants); :class:`RLS` is the one-estimator view; every front
end (:class:`~ferl_ctrl.ModelEstimator`, :class:`~ferl_ctrl.EstimatorInTheLoop`,
the python-control block) calls the same functional step :func:`~ferl_ctrl.rls.rls_step`.

Examples
--------
>>> import numpy as np, ferl_ctrl as fc
>>> rng = np.random.default_rng(0)
>>> rls = fc.RLS(2, forgetting=1.0, P0=1e6)
>>> for _ in range(50):
...     phi = rng.standard_normal(2)
...     _ = rls.update(phi, phi @ [2.0, -1.0])
>>> rls.theta.round(6)
array([ 2., -1.])
"""

import numbers

import numpy as np

from .change_detection import as_detector
from .checks import _show, no_extra_kwargs, positive, positive_int
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["BatchRLS", "RLS", "rls_step"]

_RESET_HEADROOM = 100.0
"""Default bound of a relative reset, in units of the prior: ``P_ii <= 100 * P0_ii``
(the same factor as the default ``trace_max = 100 * trace(P0)``)."""


def _forgetting(value):
    if not isinstance(value, (bool, numbers.Real)):
        raise FerlArgument(f"forgetting must be a real number in (0, 1], got {_show(value)}")
    if isinstance(value, bool) or not np.isfinite(value) or not 0 < value <= 1:
        raise FerlValueError(f"forgetting must be in (0, 1], got {value!r}")
    return float(value)


def real_array(value, name, accepted="a real number or an array of real numbers"):
    """``value`` as a float array; strings, objects and complex numbers are refused.

    Parameters
    ----------
    value : array_like
    name, accepted : str
        The argument's name and what is accepted, for the error.

    Returns
    -------
    ndarray of float

    Examples
    --------
    >>> real_array([1, 2], "phi"), real_array(1j, "y")
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlArgument: y must be a real number or an array of real numbers, ...
    """
    if np.iscomplexobj(value):
        raise FerlArgument(f"{name} must be {accepted}, got complex {_show(value)}")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise FerlArgument(f"{name} must be {accepted}, got {_show(value)}") from err


def as_theta(value, n, n_batch, name="theta0"):
    """An estimate as a finite (N, n) array (one (n,) row is repeated).

    Parameters
    ----------
    value : array_like, (n,) or (N, n)
    n, n_batch : int
        Parameters per estimator and number of estimators N.
    name : str, optional
        For the error.

    Examples
    --------
    >>> as_theta([1.0, 2.0], 2, 3).shape
    (3, 2)
    """
    th = real_array(value, name)
    if th.shape == (n,):
        th = np.broadcast_to(th, (n_batch, n))
    if th.shape != (n_batch, n):
        raise FerlDimension(
            f"{name} must have shape ({n},) or ({n_batch}, {n}), got {np.shape(value)}"
        )
    if not np.all(np.isfinite(th)):
        raise FerlValueError(f"{name} must be finite (no NaN or inf), got {_show(th)}")
    return np.array(th)


def as_covariance(P, n, n_batch, name):
    """A covariance as (N, n, n), checked symmetric positive definite.

    Parameters
    ----------
    P : float or array_like
        Scalar (times I), (n,) diagonal, (n, n) or (N, n, n); None: 1e3 * I.
    n, n_batch : int
        Parameters per estimator and number of estimators N.
    name : str
        For the error.

    Examples
    --------
    >>> as_covariance([1.0, 4.0], 2, 1, "P0")
    array([[[1., 0.],
            [0., 4.]]])
    """
    if P is None:
        P = 1e3
    arr = real_array(P, name, "numeric (a scalar or an array of real numbers)")
    if not np.all(np.isfinite(arr)):
        raise FerlValueError(f"{name} must be finite, got {_show(arr)}")
    if arr.ndim == 0:
        arr = arr * np.eye(n)
    elif arr.ndim == 1 and arr.shape == (n,):
        arr = np.diag(arr)
    if arr.shape == (n, n):
        arr = np.broadcast_to(arr, (n_batch, n, n))
    if arr.shape != (n_batch, n, n):
        raise FerlDimension(
            f"{name} must be a scalar, ({n},) diagonal, ({n}, {n}) or ({n_batch}, {n}, {n}), "
            f"got shape {np.shape(P)}"
        )
    if not np.all(np.isfinite(arr)):
        raise FerlValueError(f"{name} must be finite, got {_show(arr)}")
    if not np.allclose(arr, np.swapaxes(arr, 1, 2), rtol=1e-10, atol=1e-12):
        raise FerlValueError(f"{name} must be symmetric, got {_show(arr)}")
    eig = np.linalg.eigvalsh(arr)
    if np.any(eig <= 0):
        raise FerlValueError(
            f"{name} must be positive definite, got smallest eigenvalue {eig.min():.3g}"
        )
    return np.array(arr, dtype=float)


def as_vector(value, n, name, allow_none=True):
    """A per-parameter option as an (n,) array (a scalar is repeated).

    Parameters
    ----------
    value : float, array_like or None
    n : int
        Number of parameters.
    name : str
        For the error.
    allow_none : bool, optional
        Whether None passes through (as None).

    Examples
    --------
    >>> as_vector(0.5, 2, "dead_zone")
    array([0.5, 0.5])
    """
    if value is None and allow_none:
        return None
    arr = real_array(value, name, f"a real scalar or a ({n},) array")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise FerlDimension(f"{name} must be a scalar or shape ({n},), got {np.shape(value)}")
    return arr


class BatchRLS:
    """RLS with forgetting for N independent regressions at once.

    Parameters
    ----------
    n_params : int
        Length n of the regressor / parameter vector.
    n_batch : int, optional
        Number N of independent estimators (plants).
    forgetting : float, optional
        Forgetting factor lambda in (0, 1]; 1 is ordinary recursive least squares.
    theta0 : array_like, optional
        Initial estimate, (n,) or (N, n); zeros by default.
    P0 : float or array_like, optional
        Initial covariance: scalar (times I), (n,) diagonal, (n, n) or (N, n, n);
        symmetric positive definite; 1e3 * I by default.
    trace_max : float, optional
        Covariance bound (forgetting stops while ``trace(P) >= trace_max``);
        default ``100 * max(trace(P0), trace(P_reset))``.  ``np.inf`` disables it.
    dead_zone : float or array_like, optional
        Skip samples with ``|phi_i| <= dead_zone_i`` for all i; default 0
        (only an all-zero regressor is skipped).
    bounds : (array_like, array_like), optional
        Box (lo, hi) the estimate is projected onto after each update.
    change_detection : bool, dict or ChangeDetection, optional
        CUSUM change detection with covariance resetting (off by default).
    n_relative : int, optional
        How many leading parameters a relative reset (``reset_scale``) scales;
        the others (e.g. the offsets of :class:`~ferl_ctrl.ModelEstimator`'s
        summed regressions, whose estimate is near 0) reset to ``P_reset``.
        All of them by default.

    Attributes
    ----------
    theta : ndarray (N, n)
        Current estimates.
    P : ndarray (N, n, n)
        Current covariances.
    n_skipped, n_dead, n_alarms : ndarray of int (N,)
        Samples skipped (NaN/inf in the data, or an update refused because it
        would overflow or leave P not positive definite), samples in the dead
        zone, change alarms.
    alarm : ndarray of bool (N,)
        Whether the last update raised an alarm.

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> est = fc.BatchRLS(2, n_batch=3, forgetting=1.0, P0=1e6)
    >>> truth = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    >>> rng = np.random.default_rng(1)
    >>> for _ in range(20):
    ...     phi = rng.standard_normal((3, 2))
    ...     _ = est.update(phi, np.einsum("ni,ni->n", phi, truth))
    >>> est.theta.round(6)
    array([[1., 2.],
           [3., 4.],
           [5., 6.]])
    """

    def __init__(self, n_params, n_batch=1, forgetting=0.998, theta0=None, P0=None,
                 trace_max=None, dead_zone=0.0, bounds=None, change_detection=False,
                 n_relative=None, **kwargs):
        no_extra_kwargs(kwargs, "BatchRLS")
        self.n_params = n = positive_int(n_params, "n_params")
        self.n_relative = n if n_relative is None else positive_int(n_relative, "n_relative")
        if self.n_relative > n:
            raise FerlValueError(f"n_relative must be at most n_params = {n}, got {n_relative}")
        self.n_batch = N = positive_int(n_batch, "n_batch")
        self.forgetting = _forgetting(forgetting)
        self.theta0 = as_theta(np.zeros(n) if theta0 is None else theta0, n, N)
        self.P0 = as_covariance(P0, n, N, "P0")
        self.detector = as_detector(change_detection)
        pr = None if self.detector is None else self.detector.P_reset
        self.P_reset = self.P0.copy() if pr is None else as_covariance(pr, n, N, "P_reset")
        if trace_max is None:
            trace_max = 100.0 * max(np.trace(self.P0, axis1=1, axis2=2).max(),
                                    np.trace(self.P_reset, axis1=1, axis2=2).max())
        self.trace_max = np.inf if isinstance(trace_max, numbers.Real) and \
            trace_max == np.inf else positive(trace_max, "trace_max")
        dz = as_vector(dead_zone, n, "dead_zone", allow_none=False)
        if not np.all(np.isfinite(dz)) or np.any(dz < 0):
            raise FerlValueError(f"dead_zone must be finite and >= 0, got {_show(dz)}")
        self.dead_zone = dz
        if bounds is None:
            self.bounds = None
        else:
            try:
                lo, hi = bounds
            except (TypeError, ValueError) as err:
                raise FerlArgument(f"bounds must be a pair (lo, hi), got {bounds!r}") from err
            lo, hi = as_vector(lo, n, "bounds[0]"), as_vector(hi, n, "bounds[1]")
            if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
                raise FerlValueError(f"bounds need lo <= hi, got {_show(lo)}, {_show(hi)}")
            self.bounds = (lo, hi)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, theta0=None):
        """Back to the initial estimate and covariance (or a new ``theta0``).

        Parameters
        ----------
        theta0 : array_like, optional
            New initial estimate, (n,) or (N, n), finite; it replaces the old
            one for later resets too.
        """
        if theta0 is not None:
            self.theta0 = as_theta(theta0, self.n_params, self.n_batch)
        self.state = self.initial_state()

    def initial_state(self, theta0=None):
        """The recursion's state at the start, as a new dict (nothing is changed).

        Parameters
        ----------
        theta0 : array_like, optional
            Initial estimate, (n,) or (N, n); the stored ``theta0`` by default.

        Returns
        -------
        dict
            ``theta`` (N, n), ``P`` (N, n, n), the counters and the detector's
            statistics, each an (N,) array; the state :func:`~ferl_ctrl.rls.rls_step` advances.

        Examples
        --------
        >>> import ferl_ctrl as fc
        >>> st = fc.BatchRLS(2, n_batch=3).initial_state([1.0, 2.0])
        >>> st["theta"].shape, st["P"].shape, sorted(st)[:3]
        ((3, 2), (3, 2, 2), ['P', 'alarm', 'g_neg'])
        """
        n, N = self.n_params, self.n_batch
        theta = self.theta0.copy() if theta0 is None else as_theta(theta0, n, N)
        return {
            "theta": theta,
            "P": self.P0.copy(),
            "n_skipped": np.zeros(N),
            "n_dead": np.zeros(N),
            "n_alarms": np.zeros(N),
            "alarm": np.zeros(N),
            "sigma2": np.zeros(N),
            "n_info": np.zeros(N),
            "g_pos": np.zeros(N),
            "g_neg": np.zeros(N),
            "hold": np.zeros(N),
        }

    @property
    def theta(self):
        """Current estimates, shape (N, n)."""
        return self.state["theta"].copy()

    @property
    def P(self):
        """Current covariances, shape (N, n, n)."""
        return self.state["P"].copy()

    @property
    def n_skipped(self):
        """Samples skipped (NaN/inf data or a refused update), shape (N,)."""
        return self.state["n_skipped"].astype(int)

    @property
    def n_dead(self):
        """Samples skipped by the dead zone, shape (N,)."""
        return self.state["n_dead"].astype(int)

    @property
    def n_alarms(self):
        """Change alarms (covariance resets) so far, shape (N,)."""
        return self.state["n_alarms"].astype(int)

    @property
    def alarm(self):
        """Whether the last update raised a change alarm, shape (N,)."""
        return self.state["alarm"] > 0

    @property
    def noise_std(self):
        """Running noise-scale estimate of the detector, shape (N,)."""
        return np.sqrt(self.state["sigma2"])

    # ------------------------------------------------------------------ update
    def update(self, phi, y):
        """One recursion step for every estimator.

        Parameters
        ----------
        phi : array_like, (N, n)
            Regressors (NaN/inf rows are skipped and counted).
        y : array_like, (N,)
            Measured outputs.  A row whose update would overflow or leave P not
            positive definite is refused the same way: its whole state is kept.

        Returns
        -------
        ndarray, (N, n)
            The new estimates (a copy).
        """
        N, n = self.n_batch, self.n_params
        phi = real_array(phi, "phi", f"a ({N}, {n}) array of real numbers")
        y = real_array(y, "y", f"a ({N},) array of real numbers")
        if phi.shape == (n,) and N == 1:
            phi = phi[None]
        if y.ndim == 0 or y.shape == (N, 1):
            y = y.reshape(-1)
        if phi.shape != (N, n) or y.shape != (N,):
            raise FerlDimension(
                f"phi must have shape ({N}, {n}) and y ({N},), got {phi.shape} and {y.shape}"
            )
        self.state = rls_step(self.state, phi, y, self)
        return self.theta


def _positive_definite(P):
    """Rows of P (N, n, n), symmetric, that are positive definite.

    Sylvester's criterion in closed form for n <= 3 (the pendulum's 2 and 3
    parameters: a few vector operations, not a batched eigensolver), else a
    batched Cholesky with a per-row eigenvalue fallback.
    """
    n = P.shape[1]
    a = P[:, 0, 0]
    if n == 1:
        return a > 0.0
    m2 = a * P[:, 1, 1] - P[:, 0, 1] * P[:, 1, 0]
    if n == 2:
        return (a > 0.0) & (m2 > 0.0)
    if n == 3:
        det = (a * (P[:, 1, 1] * P[:, 2, 2] - P[:, 1, 2] * P[:, 2, 1])
               - P[:, 0, 1] * (P[:, 1, 0] * P[:, 2, 2] - P[:, 1, 2] * P[:, 2, 0])
               + P[:, 0, 2] * (P[:, 1, 0] * P[:, 2, 1] - P[:, 1, 1] * P[:, 2, 0]))
        return (a > 0.0) & (m2 > 0.0) & (det > 0.0)
    try:
        np.linalg.cholesky(P)
        return np.ones(P.shape[0], dtype=bool)
    except np.linalg.LinAlgError:
        return np.linalg.eigvalsh(P).min(axis=1) > 0.0


def rls_step(st, phi, y, cfg, dead=None, active=None, on_alarm=None):
    """One RLS step on a state dict, pure (shared by every front end).

    Parameters
    ----------
    st : dict
        The state (:meth:`~ferl_ctrl.BatchRLS.initial_state`); not changed.
    phi : ndarray, (N, n)
        Regressors (NaN/inf rows are skipped and counted).
    y : ndarray, (N,)
        Measured outputs.
    cfg : BatchRLS
        The options (forgetting, bounds, detector, ...); its own state is not used.
    dead : ndarray of bool, (N,), optional
        Rows with no information (overrides the dead-zone test).
    active : ndarray of bool, (N,), optional
        Rows outside it are returned unchanged (not even counted).
    on_alarm : callable, optional
        ``on_alarm(alarm, theta, P, phi, y, sigma2) -> (theta, P, phi, y)`` may
        rewrite the state and the sample of rows whose covariance was just reset.

    Returns
    -------
    dict
        The state after the sample.

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> cfg = fc.BatchRLS(2, forgetting=1.0, P0=1e6)
    >>> st = rls_step(cfg.initial_state(), np.array([[1.0, 0.0]]), np.array([3.0]), cfg)
    >>> st["theta"].round(4), cfg.theta
    (array([[3., 0.]]), array([[0., 0.]]))
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        new, info = _rls_step_raw(st, phi, y, cfg, dead, on_alarm)
        # refuse a row whose update overflowed or lost positive definiteness (it
        # can only by rounding: huge regressors, or P huge against phi): the
        # row's state is kept.  The statistics are summed: finite iff all are.
        N = info.shape[0]
        stats = new["sigma2"] + new["g_pos"] + new["g_neg"]
        ok = np.isfinite(np.concatenate([new["theta"], new["P"].reshape(N, -1),
                                         stats[:, None]], axis=1)).all(axis=1)
        refused = ~ok | (info & ~_positive_definite(new["P"]))
    if np.any(refused):
        for key in new:
            if key in st and key != "n_skipped":
                r = refused.reshape((-1,) + (1,) * (np.ndim(st[key]) - 1))
                new[key] = np.where(r, st[key], new[key])
        new["n_skipped"] = np.where(refused, st["n_skipped"] + 1, new["n_skipped"])
        new["alarm"] = np.where(refused, 0.0, new["alarm"])
    if active is not None:
        for key in st:
            a = active.reshape((-1,) + (1,) * (np.ndim(st[key]) - 1))
            new[key] = np.where(a, new[key], st[key])
    return new


def _rls_step_raw(st, phi, y, cfg, dead, on_alarm):
    """The recursion without the final guard (see :func:`~ferl_ctrl.rls.rls_step`); also
    returns the rows that carried information (the only ones whose P moved)."""
    lam = cfg.forgetting
    theta, P = st["theta"], st["P"]
    valid = np.all(np.isfinite(phi), axis=1) & np.isfinite(y)
    phi = np.where(valid[:, None], phi, 0.0)
    y = np.where(valid, y, 0.0)
    if dead is None:
        dead = np.all(np.abs(phi) <= cfg.dead_zone, axis=1)
    dead = valid & dead
    info = valid & ~dead
    trace = np.trace(P, axis1=1, axis2=2)
    lam_k = np.where(trace < cfg.trace_max, lam, 1.0)
    e = y - np.einsum("ni,ni->n", phi, theta)
    new = dict(st)
    new["n_skipped"] = st["n_skipped"] + ~valid
    new["n_dead"] = st["n_dead"] + dead
    alarm = np.zeros(theta.shape[0], dtype=bool)

    det = cfg.detector
    if det is not None:
        # innovation variance (KF view, R = 1): sigma^2 (1 + phi' P phi / lambda)
        # P is positive definite, so s >= 1; the clamp keeps rounding from a sqrt(< 0)
        s = np.maximum(1.0 + np.einsum("ni,nij,nj->n", phi, P, phi) / lam_k, 1.0)
        e2 = e * e / s
        n_info = st["n_info"] + info
        if det.noise_std is not None:
            sigma2 = np.full_like(e2, det.noise_std**2)
        else:
            floor = det.noise_floor**2
            old = st["sigma2"]
            warm = n_info <= det.warmup
            quiet = np.maximum(st["g_pos"], st["g_neg"]) < 0.5 * det.threshold
            wins = np.minimum(e2, det.clip**2 * np.maximum(old, floor))
            w = np.maximum(1.0 - det.noise_memory, 1.0 / np.maximum(n_info, 1.0))
            upd = np.where(warm, old + (e2 - old) / np.maximum(n_info, 1.0),
                           old + w * (wins - old))
            sigma2 = np.where(info & (warm | quiet), upd, old)
            sigma2 = np.maximum(sigma2, floor)
        z = np.clip(e / np.sqrt(sigma2 * s), -det.clip, det.clip)
        armed = info & (n_info > det.warmup) & (st["hold"] <= 0)
        g_pos = np.where(armed, np.maximum(0.0, st["g_pos"] + z - det.drift), 0.0)
        g_neg = np.where(armed, np.maximum(0.0, st["g_neg"] - z - det.drift), 0.0)
        alarm = armed & (np.maximum(g_pos, g_neg) > det.threshold)
        g_pos = np.where(alarm, 0.0, g_pos)
        g_neg = np.where(alarm, 0.0, g_neg)
        hold = np.where(alarm, float(det.holdoff), st["hold"] - info)
        new.update(sigma2=np.where(info, sigma2, st["sigma2"]), n_info=n_info,
                   g_pos=np.where(info, g_pos, st["g_pos"]),
                   g_neg=np.where(info, g_neg, st["g_neg"]), hold=np.maximum(hold, 0.0),
                   n_alarms=st["n_alarms"] + alarm)
        P_reset = cfg.P_reset
        if det.reset_scale is not None and np.any(alarm):
            k = cfg.n_relative
            idx = np.arange(k)
            P_reset = np.array(np.broadcast_to(P_reset, P.shape))
            P_reset[:, :k, :] = 0.0
            P_reset[:, :, :k] = 0.0
            rel = (det.reset_scale * theta[:, :k]) ** 2 / sigma2[:, None]
            prior = cfg.P0[:, idx, idx]
            cap = _RESET_HEADROOM * prior if det.reset_max is None \
                else np.full_like(prior, det.reset_max)
            P_reset[:, idx, idx] = np.clip(rel, np.minimum(1e-6 * prior, cap), cap)
        P = np.where(alarm[:, None, None], P_reset, P)
        if on_alarm is not None and np.any(alarm):
            theta, P, phi, y = on_alarm(alarm, theta, P, phi, y, sigma2)
            e = y - np.einsum("ni,ni->n", phi, theta)
    new["alarm"] = alarm.astype(float)

    Pphi = np.einsum("nij,nj->ni", P, phi)
    den = lam_k + np.einsum("ni,ni->n", phi, Pphi)
    gain = Pphi / den[:, None]
    theta_new = theta + gain * e[:, None]
    # phi' P phi overflowed (gain 0 by x / inf, or NaN): not a valid update
    theta_new = np.where(np.isfinite(den)[:, None], theta_new, np.nan)
    P_new = (P - gain[:, :, None] * Pphi[:, None, :]) / lam_k[:, None, None]
    P_new = 0.5 * (P_new + np.swapaxes(P_new, 1, 2))
    if cfg.bounds is not None:
        theta_new = np.clip(theta_new, cfg.bounds[0], cfg.bounds[1])
    new["theta"] = np.where(info[:, None], theta_new, theta)
    new["P"] = np.where(info[:, None, None], P_new, P)
    return new, info


class RLS(BatchRLS):
    """RLS with forgetting for one regression (the paper's recursion).

    Same options as :class:`BatchRLS` with ``n_batch = 1``; ``theta`` is
    (n,), ``P`` is (n, n) and ``update(phi, y)`` takes phi (n,) and a scalar.

    Parameters
    ----------
    n_params : int
        Number of parameters n.
    forgetting : float, optional
        Forgetting factor lambda in (0, 1].
    theta0 : array_like, optional
        Initial estimate (n,).
    P0 : float or array_like, optional
        Initial covariance (scalar * I, (n,) diagonal or (n, n)).
    **options
        ``trace_max``, ``dead_zone``, ``bounds``, ``change_detection`` as in
        :class:`BatchRLS`.

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> rls = fc.RLS(2, forgetting=0.998, theta0=[0.0, 0.0], P0=100.0)
    >>> rls.update([1.0, 0.0], 3.0).round(4)
    array([2.9704, 0.    ])
    >>> rls.update([float("nan"), 1.0], 1.0).round(4), rls.n_skipped
    (array([2.9704, 0.    ]), 1)
    """

    def __init__(self, n_params, forgetting=0.998, theta0=None, P0=None, **options):
        if "n_batch" in options:
            raise FerlArgument("RLS is one estimator; use BatchRLS(n_params, n_batch, ...)")
        super().__init__(n_params, 1, forgetting, theta0, P0, **options)

    @property
    def theta(self):
        """Current estimate, shape (n,)."""
        return self.state["theta"][0].copy()

    @property
    def P(self):
        """Current covariance, shape (n, n)."""
        return self.state["P"][0].copy()

    @property
    def n_skipped(self):
        """Samples skipped (NaN/inf data or a refused update)."""
        return int(self.state["n_skipped"][0])

    @property
    def n_dead(self):
        """Samples skipped by the dead zone."""
        return int(self.state["n_dead"][0])

    @property
    def n_alarms(self):
        """Change alarms (covariance resets) so far."""
        return int(self.state["n_alarms"][0])

    @property
    def alarm(self):
        """Whether the last update raised a change alarm."""
        return bool(self.state["alarm"][0] > 0)

    def update(self, phi, y):
        """One recursion step; returns the new estimate (n,).

        Parameters
        ----------
        phi : array_like, (n,)
            Regressor (a NaN/inf sample is skipped and counted).
        y : float
            Measured output.

        Returns
        -------
        ndarray, (n,)
        """
        phi = real_array(phi, "phi", f"a ({self.n_params},) array of real numbers")
        if phi.shape != (self.n_params,):
            raise FerlDimension(f"phi must have shape ({self.n_params},), got {phi.shape}")
        y = real_array(y, "y", "a real scalar")
        if np.ndim(y) != 0 and np.shape(y) != (1,):
            raise FerlDimension(f"y must be a scalar, got shape {np.shape(y)}")
        self.state = rls_step(self.state, phi[None], y.reshape(1), self)
        return self.theta

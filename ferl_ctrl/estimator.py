"""Online identification: RLS with forgetting, batched, and as a ct block.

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
samples.  See :class:`ChangeDetection` for the defaults.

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
from dataclasses import asdict, dataclass, fields

import control as ct
import numpy as np

from ._validate import _show, no_extra_kwargs, positive, positive_int
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["ChangeDetection", "BatchRLS", "RLS", "ModelEstimator", "EstimatorInTheLoop",
           "create_rls_estimator", "time_to_tolerance"]


@dataclass(frozen=True)
class ChangeDetection:
    """Options of the CUSUM change detector with covariance resetting.

    Attributes
    ----------
    threshold : float
        CUSUM alarm level h (in units of the noise scale).
    drift : float
        CUSUM drift kappa: innovation bias (in sigma) below which no alarm builds up.
    clip : float
        Per-sample clip z_c of the normalised innovation (robustness to outliers:
        one sample alone can never raise an alarm when clip - drift < threshold).
    noise_memory : float
        Forgetting factor of the running noise-variance estimate, in (0, 1).
    noise_std : float or None
        Fixed noise scale of y instead of the running estimate.
    noise_floor : float
        Lower bound of the noise scale (keeps z finite on noise-free data).
    warmup : int
        Informative samples used to initialise the noise scale before alarms may fire.
    holdoff : int
        Informative samples after an alarm during which no new alarm can fire.
    P_reset : float, array_like or None
        Covariance after an alarm (scalar * I or (n, n)); None: ``P0``.
    reset_scale : float or None
        If set, the covariance after an alarm is instead relative to the
        estimate: standard deviation ``reset_scale * |theta_i|`` for each
        parameter (diagonal, in units of the estimated noise variance, so
        ``P_ii = (reset_scale * theta_i)^2 / sigma^2``).  Scale-free, and keeps
        poorly excited directions near the last estimate instead of letting
        them jump; :class:`ModelEstimator` uses 0.5.
    """

    threshold: float = 5.0
    drift: float = 1.0
    clip: float = 4.0
    noise_memory: float = 0.98
    noise_std: float = None
    noise_floor: float = 1e-9
    warmup: int = 10
    holdoff: int = 10
    P_reset: object = None
    reset_scale: float = None

    def __post_init__(self):
        for name in ("threshold", "drift", "clip", "noise_floor"):
            positive(getattr(self, name), name)
        if self.reset_scale is not None:
            positive(self.reset_scale, "reset_scale")
        nm = self.noise_memory
        if not isinstance(nm, numbers.Real) or not 0 < nm < 1:
            raise FerlValueError(f"noise_memory must be in (0, 1), got {nm!r}")
        if self.noise_std is not None:
            positive(self.noise_std, "noise_std")
        positive_int(self.warmup, "warmup", minimum=0)
        positive_int(self.holdoff, "holdoff", minimum=0)


def _as_detector(change_detection):
    if change_detection is False or change_detection is None:
        return None
    if change_detection is True:
        return ChangeDetection()
    if isinstance(change_detection, ChangeDetection):
        return change_detection
    if isinstance(change_detection, dict):
        names = {f.name for f in fields(ChangeDetection)}
        unknown = sorted(set(change_detection) - names)
        if unknown:
            raise FerlArgument(
                f"change_detection got unknown option(s) {unknown}; accepted {sorted(names)}"
            )
        return ChangeDetection(**change_detection)
    raise FerlArgument(
        f"change_detection must be True, False, a dict or a ChangeDetection, got "
        f"{change_detection!r}"
    )


def _forgetting(value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
            not np.isfinite(value) or not 0 < value <= 1:
        raise FerlValueError(f"forgetting must be in (0, 1], got {value!r}")
    return float(value)


def _covariance(P, n, n_batch, name):
    """P as (N, n, n), checked symmetric positive definite."""
    if P is None:
        P = 1e3
    try:
        arr = np.asarray(P, dtype=float)
    except (TypeError, ValueError) as err:
        raise FerlArgument(f"{name} must be numeric, got {_show(P)}") from err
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


def _vector_option(value, n, name, allow_none=True):
    if value is None and allow_none:
        return None
    arr = np.asarray(value, dtype=float)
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

    Attributes
    ----------
    theta : ndarray (N, n)
        Current estimates.
    P : ndarray (N, n, n)
        Current covariances.
    n_skipped, n_dead, n_alarms : ndarray of int (N,)
        Samples skipped for NaN/inf, samples in the dead zone, change alarms.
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
                 **kwargs):
        no_extra_kwargs(kwargs, "BatchRLS")
        self.n_params = n = positive_int(n_params, "n_params")
        self.n_batch = N = positive_int(n_batch, "n_batch")
        self.forgetting = _forgetting(forgetting)
        if theta0 is None:
            theta0 = np.zeros(n)
        th = np.asarray(theta0, dtype=float)
        if th.shape == (n,):
            th = np.broadcast_to(th, (N, n))
        if th.shape != (N, n):
            raise FerlDimension(f"theta0 must have shape ({n},) or ({N}, {n}), got {th.shape}")
        if not np.all(np.isfinite(th)):
            raise FerlValueError(f"theta0 must be finite, got {_show(th)}")
        self.theta0 = np.array(th)
        self.P0 = _covariance(P0, n, N, "P0")
        self.detector = _as_detector(change_detection)
        pr = None if self.detector is None else self.detector.P_reset
        self.P_reset = self.P0.copy() if pr is None else _covariance(pr, n, N, "P_reset")
        if trace_max is None:
            trace_max = 100.0 * max(np.trace(self.P0, axis1=1, axis2=2).max(),
                                    np.trace(self.P_reset, axis1=1, axis2=2).max())
        self.trace_max = np.inf if trace_max == np.inf else positive(trace_max, "trace_max")
        dz = _vector_option(dead_zone, n, "dead_zone", allow_none=False)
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
            lo, hi = _vector_option(lo, n, "bounds[0]"), _vector_option(hi, n, "bounds[1]")
            if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
                raise FerlValueError(f"bounds need lo <= hi, got {_show(lo)}, {_show(hi)}")
            self.bounds = (lo, hi)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, theta0=None):
        """Back to the initial estimate and covariance (or a new ``theta0``)."""
        n, N = self.n_params, self.n_batch
        if theta0 is not None:
            th = np.asarray(theta0, dtype=float)
            self.theta0 = np.array(np.broadcast_to(th, (N, n)))
        self.state = {
            "theta": self.theta0.copy(),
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
        """Samples skipped because of NaN/inf, shape (N,)."""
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
            Measured outputs.

        Returns
        -------
        ndarray, (N, n)
            The new estimates (a copy).
        """
        N, n = self.n_batch, self.n_params
        phi = np.asarray(phi, dtype=float)
        y = np.asarray(y, dtype=float)
        if phi.shape == (n,) and N == 1:
            phi = phi[None]
        if y.ndim == 0 or y.shape == (N, 1):
            y = y.reshape(-1)
        if phi.shape != (N, n) or y.shape != (N,):
            raise FerlDimension(
                f"phi must have shape ({N}, {n}) and y ({N},), got {phi.shape} and {y.shape}"
            )
        self.state = _rls_step(self.state, phi, y, self)
        return self.theta


def _rls_step(st, phi, y, cfg, dead=None, active=None, on_alarm=None):
    """Functional RLS step on the state dict (shared by every front end).

    ``dead`` overrides the dead-zone test (rows with no information);
    rows outside ``active`` are returned unchanged (not even counted);
    ``on_alarm(alarm, theta, P, phi, y, sigma2) -> (theta, P, phi, y)`` may
    rewrite the state and the sample of rows whose covariance was just reset.
    """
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
        s = 1.0 + np.einsum("ni,nij,nj->n", phi, P, phi) / lam_k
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
            k = getattr(cfg, "_n_relative", theta.shape[1])
            idx = np.arange(k)
            P_reset = np.array(np.broadcast_to(P_reset, P.shape))
            P_reset[:, :k, :] = 0.0
            P_reset[:, :, :k] = 0.0
            rel = (det.reset_scale * theta[:, :k]) ** 2 / sigma2[:, None]
            P_reset[:, idx, idx] = np.maximum(rel, 1e-6 * cfg.P0[:, idx, idx])
        P = np.where(alarm[:, None, None], P_reset, P)
        if on_alarm is not None and np.any(alarm):
            theta, P, phi, y = on_alarm(alarm, theta, P, phi, y, sigma2)
            e = y - np.einsum("ni,ni->n", phi, theta)
    new["alarm"] = alarm.astype(float)

    Pphi = np.einsum("nij,nj->ni", P, phi)
    den = lam_k + np.einsum("ni,ni->n", phi, Pphi)
    gain = Pphi / den[:, None]
    theta_new = theta + gain * e[:, None]
    P_new = (P - gain[:, :, None] * Pphi[:, None, :]) / lam_k[:, None, None]
    P_new = 0.5 * (P_new + np.swapaxes(P_new, 1, 2))
    if cfg.bounds is not None:
        theta_new = np.clip(theta_new, cfg.bounds[0], cfg.bounds[1])
    new["theta"] = np.where(info[:, None], theta_new, theta)
    new["P"] = np.where(info[:, None, None], P_new, P)
    if active is not None:
        for key in st:
            a = active.reshape((-1,) + (1,) * (np.ndim(st[key]) - 1))
            new[key] = np.where(a, new[key], st[key])
    return new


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
        """Samples skipped because of NaN/inf."""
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
        phi = np.asarray(phi, dtype=float)
        if phi.shape != (self.n_params,):
            raise FerlDimension(f"phi must have shape ({self.n_params},), got {phi.shape}")
        if np.ndim(y) != 0 and np.shape(y) != (1,):
            raise FerlDimension(f"y must be a scalar, got shape {np.shape(y)}")
        self.state = _rls_step(self.state, phi[None], np.asarray(y, float).reshape(1), self)
        return self.theta


# ---------------------------------------------------------------------- model front end
def _model_hooks(model):
    missing = [f for f in ("params_to_rls", "rls_regression", "rls_to_params")
               if not callable(getattr(model, f, None))]
    if missing:
        raise FerlArgument(
            f"model must provide params_to_rls, rls_regression and rls_to_params (e.g. "
            f"ferl_ctrl.models.pendulum); {model!r} lacks {missing}"
        )
    return model


def _default_bounds(model, names):
    space = model.default_space() if callable(getattr(model, "default_space", None)) else None
    if space is None:
        return None
    lo, hi = np.asarray(space.low, float), np.asarray(space.high, float)
    return {n: (0.5 * lo[i], 2.0 * hi[i]) for i, n in enumerate(space.names) if n in names}


_C_VAR = 1.0
"""Prior variance of the integral form's offset, in units of the noise variance."""


def _augment(P, n, name):
    """Covariance of [psi', c] from one of psi' (offset independent, variance 1)."""
    arr = np.asarray(P, dtype=float) if P is not None else np.asarray(1e4)
    if arr.shape == (n + 1, n + 1):
        return arr
    base = _covariance(arr, n, 1, name)[0]
    out = np.zeros((n + 1, n + 1))
    out[:n, :n] = base
    out[n, n] = _C_VAR
    return out


class ModelEstimator:
    """Physical parameters of N plants from measured states, by RLS.

    Wraps :class:`BatchRLS` with a model's regression
    (``model.rls_regression``), parametrisation (``model.params_to_rls``)
    and post-processing (``model.rls_to_params`` with clipping).  Feed it
    the measured state and the torque applied over the last sample.

    Two forms of the same regression (``regression=``):

    * ``"difference"`` -- the paper's: :math:`y_k = \\varphi_k^T\\psi'` with
      :math:`y_k = (\\omega_k - \\omega_{k-1})/dt`.  Differencing the
      measured rate doubles its noise and makes it a moving average
      (:math:`(v_k - v_{k-1})/dt`), which least squares handles poorly.
    * ``"integral"`` (default) -- the running sum of the same equation,

      .. math::

          \\frac{\\omega_k - \\omega_a}{dt} = \\sum_{a < j \\le k} y_j
          = \\psi'^T \\sum_{a < j \\le k} \\varphi_j + c,

      summed from an anchor sample a, with the offset :math:`c` (minus the
      anchor's rate noise over dt) as an extra RLS parameter of prior
      variance one noise variance.  Same parameters, same recursion, but the
      error is the white noise of :math:`\\omega_k` instead of its
      difference: more accurate on noisy data.  The sums are re-anchored (the offset
      forgotten) at a change alarm and after a missing (NaN) sample.

    Parameters
    ----------
    model : module
        E.g. ``ferl_ctrl.models.pendulum``.
    n_batch : int, optional
        Number of plants N.
    forgetting : float, optional
        Forgetting factor lambda (paper: 0.998).
    params0 : dict, optional
        Initial physical guesses, e.g. ``{"l": 6.0, "m": 2.5}`` (scalars or
        (N,) arrays); the centre of ``model.default_space()`` by default.
    theta0 : array_like, optional
        Initial RLS vector psi' instead of ``params0``.
    P0 : float or array_like, optional
        Initial covariance of psi' (default 1e4 * I; the offset of the
        integral form gets the largest diagonal entry).
    dt : float, optional
        Sample time of the measurements (s).
    change_detection : bool, dict or ChangeDetection, optional
        On by default (the FERL loop needs to follow steps); ``True`` means
        ``ChangeDetection(reset_scale=0.5)`` (covariance reset relative to
        the estimate).
    regression : {"integral", "difference"}, optional
        Form of the regression (see above).
    param_bounds : dict or None, optional
        ``{name: (lo, hi)}`` clip of the physical estimates; default half the
        lower and twice the upper bound of ``model.default_space()``.
    dead_zone : float or array_like, optional
        Skip samples whose regressor increment has ``|phi_i| <= dead_zone_i``
        for all i (pendulum default ``(0.05, 0.01)``: ``|u| <= 0.05`` N m and
        ``|sin theta| <= 0.01`` carry no information).
    u_max : float, optional
        Saturate the torque before it enters the regressor.
    **options
        Further :class:`BatchRLS` options (``trace_max``, ``bounds``).

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> est = fc.ModelEstimator(pendulum, params0={"l": 6.0, "m": 2.5})
    >>> x, truth = np.array([[2.0, 0.0]]), {"l": 7.0, "m": 2.0}
    >>> est.reset(x)
    >>> for k in range(20):
    ...     u = np.array([[50.0 * (-1) ** (k // 5)]])
    ...     x = plant.step(x, u, truth)
    ...     _ = est.update(x, u)
    >>> {k: round(float(v[0]), 2) for k, v in est.params().items()}
    {'l': 7.0, 'm': 2.0}
    """

    def __init__(self, model, n_batch=1, forgetting=0.998, params0=None, theta0=None, P0=1e4,
                 dt=0.05, change_detection=True, regression="integral",
                 param_bounds="default", dead_zone="default", u_max=None,
                 **options):
        self.model = _model_hooks(model)
        self.dt = positive(dt, "dt")
        self.u_max = None if u_max is None else positive(u_max, "u_max")
        if regression not in ("integral", "difference"):
            raise FerlValueError(
                f"regression must be one of ['difference', 'integral'], got {regression!r}"
            )
        self.regression = regression
        if theta0 is None:
            if params0 is None:
                space = model.default_space()
                params0 = dict(zip(space.names, 0.5 * (np.asarray(space.low, float)
                                                       + np.asarray(space.high, float))))
            theta0 = model.params_to_rls(params0)
        theta0 = np.asarray(theta0, dtype=float)
        n = self.n_model = theta0.shape[-1]
        self.param_names = tuple(model.rls_to_params(np.ones(n)))
        if isinstance(param_bounds, str) and param_bounds == "default":
            param_bounds = _default_bounds(model, self.param_names)
        self.param_bounds = param_bounds
        if isinstance(dead_zone, str) and dead_zone == "default":
            dead_zone = (0.05, 0.01) if getattr(model, "__name__", "").endswith("pendulum") \
                else 0.0
        self.dead_zone = _vector_option(dead_zone, n, "dead_zone", allow_none=False)
        if np.any(self.dead_zone < 0) or not np.all(np.isfinite(self.dead_zone)):
            raise FerlValueError(f"dead_zone must be finite and >= 0, got {dead_zone!r}")
        if change_detection is True:
            change_detection = ChangeDetection(reset_scale=0.5)
        det = _as_detector(change_detection)
        if regression == "integral":
            th0 = np.concatenate([np.broadcast_to(theta0, (n_batch, n)) if theta0.ndim == 2
                                  else np.broadcast_to(theta0, (int(n_batch), n)),
                                  np.zeros((int(n_batch), 1))], axis=1) \
                if isinstance(n_batch, numbers.Integral) else theta0
            P0 = _augment(P0, n, "P0")
            if det is not None and det.P_reset is not None:
                det = ChangeDetection(**{**asdict(det),
                                         "P_reset": _augment(det.P_reset, n, "P_reset")})
            self._c_var = _C_VAR
            theta0 = th0
        self.rls = BatchRLS(theta0.shape[-1], n_batch, forgetting, theta0, P0,
                            change_detection=det if det is not None else False, **options)
        self.rls._n_relative = n
        self.reset()

    @property
    def n_batch(self):
        """Number of plants N."""
        return self.rls.n_batch

    @property
    def state(self):
        """The whole recursion state (dict of (N, ...) arrays)."""
        return self.rls.state

    def reset(self, x0=None, theta0=None):
        """Restart from the initial estimate; remember ``x0`` (N, n_x) if given."""
        if theta0 is not None and self.regression == "integral":
            theta0 = np.concatenate([np.broadcast_to(theta0, (self.n_batch, self.n_model)),
                                     np.zeros((self.n_batch, 1))], axis=1)
        self.rls.reset(theta0)
        st = self.rls.state
        N = self.n_batch
        st["started"] = np.zeros(N)
        st["x_prev"] = np.zeros((N, 0))
        if self.regression == "integral":
            st.update(Phi=np.zeros((N, self.n_model)), Y=np.zeros(N), gap=np.zeros(N))
        if x0 is not None:
            x0 = np.array(np.broadcast_to(np.atleast_2d(x0), (N, np.shape(x0)[-1])), float)
            st["x_prev"], st["started"] = x0, np.ones(N)

    def _step(self, st, x, u_prev):
        """Pure step: state dict, measured x (N, n_x), held u (N, n_u) -> state."""
        N, n = self.n_batch, self.n_model
        x = np.array(np.broadcast_to(np.atleast_2d(np.asarray(x, float)),
                                     (N, np.shape(x)[-1])))
        started = st["started"] > 0.5
        if not np.any(started):
            return {**st, "x_prev": x, "started": np.ones(N)}
        x_prev = st["x_prev"] if st["x_prev"].shape == x.shape else x
        with np.errstate(invalid="ignore"):
            phi, y = self.model.rls_regression(x_prev, x, u_prev, self.dt, u_max=self.u_max)
        phi = np.array(np.broadcast_to(np.atleast_2d(phi), (N, n)))
        y = np.array(np.broadcast_to(np.atleast_1d(y), (N,)))
        ok = np.all(np.isfinite(phi), axis=1) & np.isfinite(y)
        dead = np.all(np.abs(np.nan_to_num(phi)) <= self.dead_zone, axis=1)
        if self.regression == "integral":
            inc = ok & started
            dphi, dy = np.nan_to_num(phi), np.nan_to_num(y)
            # re-anchor the sums after a gap: the old offset is forgotten
            anchor = inc & (st["gap"] > 0)
            Phi = np.where(anchor[:, None], 0.0, st["Phi"])
            Y = np.where(anchor, 0.0, st["Y"])
            Phi = np.where(inc[:, None], Phi + dphi, Phi)
            Y = np.where(inc, Y + dy, Y)
            theta, P = st["theta"].copy(), st["P"].copy()
            if np.any(anchor):
                theta[anchor, n] = 0.0
                P[anchor, n, :] = 0.0
                P[anchor, :, n] = 0.0
                P[anchor, n, n] = self._c_var
            reg = np.where(ok[:, None], np.concatenate([Phi, np.ones((N, 1))], axis=1), np.nan)
            out = np.where(ok, Y, np.nan)
            rows = {}

            def on_alarm(alarm, th, P, ph, yy, sigma2):
                # re-anchor at the alarm: the sums restart from this sample
                rows["alarm"] = alarm
                th = np.where(alarm[:, None], np.concatenate([th[:, :n], np.zeros((N, 1))],
                                                             axis=1), th)
                ph = np.where(alarm[:, None], np.concatenate([dphi, np.ones((N, 1))], axis=1),
                              ph)
                return th, P, ph, np.where(alarm, dy, yy)

            new = _rls_step({**st, "theta": theta, "P": P}, reg, out, self.rls, dead=dead,
                            active=started, on_alarm=on_alarm)
            if "alarm" in rows:
                Phi = np.where(rows["alarm"][:, None], dphi, Phi)
                Y = np.where(rows["alarm"], dy, Y)
            new.update(Phi=Phi, Y=Y,
                       gap=np.where(started & ~ok, 1.0, np.where(inc, 0.0, st["gap"])))
        else:
            new = _rls_step(st, phi, y, self.rls, dead=dead, active=started)
        new["x_prev"], new["started"] = x, np.ones(N)
        return new

    def update(self, x, u_prev):
        """Feed the measured state x_k and the torque held over [k-1, k].

        The first call after :meth:`reset` without ``x0`` only stores ``x``.

        Parameters
        ----------
        x : array_like, (N, n_x)
        u_prev : array_like, (N, n_u)

        Returns
        -------
        ndarray, (N, d)
            Clipped physical estimates, columns :attr:`param_names`.
        """
        self.rls.state = self._step(self.rls.state, x, u_prev)
        return self.estimates()

    def params(self, state=None):
        """Clipped physical estimates as a dict of (N,) arrays."""
        st = self.rls.state if state is None else state
        return self.model.rls_to_params(st["theta"][:, :self.n_model], bounds=self.param_bounds)

    def estimates(self, state=None):
        """Clipped physical estimates, shape (N, d), columns :attr:`param_names`."""
        p = self.params(state)
        return np.stack([np.atleast_1d(p[k]) for k in self.param_names], axis=-1)


class EstimatorInTheLoop:
    """A rollout controller scheduled on online estimates instead of the truth.

    At each sample it feeds the measured state and the last applied torque
    to a :class:`ModelEstimator` and calls ``controller(x, psi_hat)``; the
    true parameters that :func:`ferl_ctrl.rollout` hands it are ignored.
    A stateful controller's ``reset(x0, psi_hat0)`` is called on reset.
    The estimates are recorded in :attr:`history` (list of (N, d)).

    Parameters
    ----------
    controller : callable
        ``(x, psi) -> u`` with psi in the estimator's ``param_names`` order.
    estimator : ModelEstimator
        Its ``n_batch`` must match the rollout's N.
    u_max : float, optional
        Saturation applied to the controller's output before it is fed back
        to the estimator (the plant saturates too).

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> est = fc.ModelEstimator(pendulum, params0={"l": 6.0, "m": 2.5})
    >>> loop = fc.EstimatorInTheLoop(lambda x, p: 50.0 * np.sign(x[:, 1:] + 1e-9), est)
    >>> res = fc.rollout(pendulum.plant(), loop, {"l": 7.0, "m": 2.0}, [3.0, 0.0], 40)
    >>> np.round(loop.history[-1], 2)
    array([[7., 2.]])
    """

    def __init__(self, controller, estimator, u_max=None):
        if not callable(controller):
            raise FerlArgument(f"controller must be callable, got {controller!r}")
        if not isinstance(estimator, ModelEstimator):
            raise FerlArgument(f"estimator must be a ModelEstimator, got {estimator!r}")
        self.controller, self.estimator = controller, estimator
        self.u_max = None if u_max is None else positive(u_max, "u_max")
        self.history, self._u = [], None

    def reset(self, x0, psi0=None):
        """Restart the estimator; the first call stores the first measurement."""
        n = np.atleast_2d(x0).shape[0]
        if n != self.estimator.n_batch:
            raise FerlDimension(
                f"the rollout has {n} plants but the estimator n_batch={self.estimator.n_batch}"
            )
        self.estimator.reset()
        self.history, self._u = [], None
        if hasattr(self.controller, "reset"):
            self.controller.reset(x0, self.estimator.estimates())

    def estimates_array(self):
        """Recorded estimates as one array (N, T, d) (sample k: after x_k)."""
        if not self.history:
            return np.zeros((self.estimator.n_batch, 0, len(self.estimator.param_names)))
        return np.stack(self.history, axis=1)

    def __call__(self, x, psi=None):
        u_prev = np.zeros((np.shape(x)[0], 1)) if self._u is None else self._u
        psi_hat = self.estimator.update(x, u_prev)
        self.history.append(psi_hat)
        u = np.asarray(self.controller(x, psi_hat), dtype=float)
        if u.ndim == 1:
            u = u[:, None]
        if self.u_max is not None:
            u = np.clip(u, -self.u_max, self.u_max)
        self._u = u
        return u


# ---------------------------------------------------------------------- ct block
def _flat_layout(state):
    """Names and slices of a (1, ...) state dict flattened into one vector."""
    layout, names, off = [], [], 0
    for key in sorted(state):
        shape = np.shape(state[key])[1:]
        if key == "P":
            k = shape[0]
            iu = np.triu_indices(k)
            size = len(iu[0])
            names += [f"P[{i},{j}]" for i, j in zip(*iu)]
        else:
            size = int(np.prod(shape)) if shape else 1
            names += [key] if not shape else [f"{key}[{i}]" for i in range(size)]
        layout.append((key, shape, off, size))
        off += size
    return layout, names


def create_rls_estimator(model_or_regressors, forgetting=0.998, theta0=None, P0=1e4,
                         dt=0.05, params0=None, change_detection=True, name="rls",
                         inputs=("theta", "omega", "u"), outputs=None, n_inputs=1,
                         regression="integral", param_bounds="default", dead_zone="default",
                         u_max=None, **options):
    """RLS estimator as a discrete ``ct.NonlinearIOSystem``.

    Inputs are the measured state and the applied control (by signal name,
    ``theta, omega, u`` for the pendulum); outputs the clipped physical
    estimates (``l_hat, m_hat``), which include the current measurement
    (direct feedthrough from the measured state only, never from ``u``, so
    the block closes a loop with a controller without an algebraic loop).
    States: the RLS vector ``theta[i]`` (psi', plus the offset of the
    integral form), the upper triangle of ``P``, the previous measurement
    and control (for the finite difference), the running sums, counters and
    the detector's statistics.  The recursion is :class:`ModelEstimator`'s
    (one implementation for every front end).

    Parameters
    ----------
    model_or_regressors : module
        A model providing ``params_to_rls``, ``rls_regression`` and
        ``rls_to_params`` (e.g. ``ferl_ctrl.models.pendulum``).
    forgetting : float, optional
        Forgetting factor lambda in (0, 1].
    theta0 : array_like, optional
        Initial RLS vector psi' (overrides ``params0``).
    P0 : float or array_like, optional
        Initial covariance.
    dt : float, optional
        Sample time (s); the block is discrete at ``dt``.
    params0 : dict, optional
        Initial physical guesses, e.g. ``{"l": 6.0, "m": 2.5}``.
    change_detection : bool, dict or ChangeDetection, optional
        On by default here (the FERL loop).
    name : str, optional
        System name.
    inputs : sequence of str, optional
        Measured states then controls.
    outputs : sequence of str, optional
        Default ``<param>_hat`` for each parameter (``l_hat, m_hat``).
    n_inputs : int, optional
        How many of ``inputs`` are controls (at the end).
    regression, param_bounds, dead_zone, u_max, **options
        As in :class:`ModelEstimator`.

    Returns
    -------
    control.NonlinearIOSystem
        Its attribute ``x0(params0=None)`` returns the initial state for
        ``ct.input_output_response`` (optionally from new physical guesses);
        ``estimator`` is the underlying :class:`ModelEstimator`.

    Examples
    --------
    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> est = fc.create_rls_estimator(pendulum, params0={"l": 6.0, "m": 2.5})
    >>> est.input_labels, est.output_labels
    (['theta', 'omega', 'u'], ['l_hat', 'm_hat'])
    >>> plant = pendulum.plant().to_iosys(varying=("l", "m"))
    >>> T = np.arange(41) * 0.05
    >>> U = np.vstack([50.0 * np.sign(np.sin(T)), np.full_like(T, 7.0), np.full_like(T, 2.0)])
    >>> sys = ct.interconnect([plant, est], inplist=["u", "l", "m"],
    ...                       outlist=["l_hat", "m_hat"], dt=0.05)
    >>> resp = ct.input_output_response(sys, T, U, np.concatenate([[3.0, 0.0], est.x0()]))
    >>> resp.outputs[:, -1].round(2)
    array([7., 2.])
    """
    est = ModelEstimator(model_or_regressors, 1, forgetting, params0, theta0, P0, dt,
                         change_detection, regression, param_bounds, dead_zone, u_max,
                         **options)
    n_u = positive_int(n_inputs, "n_inputs")
    inputs = list(inputs)
    n_x = len(inputs) - n_u
    if n_x < 1:
        raise FerlDimension(f"inputs {inputs} must list measured states then {n_u} control(s)")
    outputs = list(outputs) if outputs is not None else [f"{k}_hat" for k in est.param_names]
    if len(outputs) != len(est.param_names):
        raise FerlDimension(f"outputs must name {len(est.param_names)} signals, got {outputs}")

    def initial(theta0=None):
        est.reset(theta0=theta0)
        st = dict(est.state)
        st["x_prev"] = np.zeros((1, n_x))
        st["u_prev"] = np.zeros((1, n_u))
        return st

    layout, names = _flat_layout(initial())

    def pack(st):
        parts = []
        for key, shape, _off, _size in layout:
            v = np.asarray(st[key], float)[0]
            parts.append(v[np.triu_indices(shape[0])] if key == "P" else v.reshape(-1))
        return np.concatenate(parts)

    def unpack(x):
        x = np.asarray(x, float).reshape(-1)
        st = {}
        for key, shape, off, size in layout:
            v = x[off:off + size]
            if key == "P":
                k = shape[0]
                P = np.zeros((k, k))
                P[np.triu_indices(k)] = v
                v = P + np.triu(P, 1).T
            st[key] = v.reshape((1,) + shape)
        return st

    def advance(x, u):
        st = unpack(x)
        u = np.asarray(u, float).reshape(-1)
        u_prev = st.pop("u_prev")
        new = est._step(st, u[:n_x][None], u_prev)
        new["u_prev"] = u[n_x:][None]
        return new

    def updfcn(t, x, u, params):
        return pack(advance(x, u))

    def outfcn(t, x, u, params):
        return est.estimates(advance(x, u))[0]

    sys = ct.nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs, states=names, dt=dt,
                   name=name)
    init = pack(initial())

    def x0(params0=None):
        """Initial state, optionally from new physical guesses."""
        if params0 is None:
            return init.copy()
        return pack(initial(np.atleast_2d(est.model.params_to_rls(params0))))

    sys.x0 = x0
    sys.estimator = est
    return sys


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
    t = np.asarray(time, dtype=float)
    est, tru = np.asarray(estimates, dtype=float), np.asarray(truth, dtype=float)
    single = est.ndim == 2
    est, tru = np.atleast_3d(est[None] if single else est), np.asarray(
        tru[None] if tru.ndim == 2 else tru)
    if est.shape[1] != t.shape[0] or tru.shape[-2:] != est.shape[-2:]:
        raise FerlDimension(
            f"estimates {est.shape} and truth {tru.shape} must be (N, T, d) with T = "
            f"{t.shape[0]} samples"
        )
    err = np.max(np.abs(est / tru - 1.0), axis=-1)
    edges = [float(e) for e in events] + [t[-1] + 1e-9 if end is None else float(end)]
    out = np.full((err.shape[0], len(events)), np.inf)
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

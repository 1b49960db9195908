"""Options of the RLS change detector: a CUSUM on the normalised innovation.

:class:`ChangeDetection` holds the detector's options (threshold, drift, clip, noise
scale, warm-up, hold-off and the covariance reset after an alarm);
:func:`as_detector` reads what a ``change_detection=`` argument stands for.  The
detector itself runs inside the recursion (:func:`ferl_ctrl.rls.rls_step`); the
module docstring of :mod:`ferl_ctrl.rls` gives its equations.
"""

import numbers
from dataclasses import dataclass, fields

from .checks import _show, positive, positive_int
from .exceptions import FerlArgument, FerlValueError

__all__ = ["ChangeDetection", "as_detector"]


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
        them jump; :class:`~ferl_ctrl.ModelEstimator` uses 0.5.
    reset_max : float or None
        Upper bound of each diagonal entry of the relative reset (units of P);
        None: ``100 * P0_ii``, the headroom of the default ``trace_max``
        (``100 * trace(P0)``), so with the defaults the covariance after a
        reset stays inside the covariance bound.  Equivalently a floor on the
        noise scale the relative reset divides by,
        ``sigma_i >= reset_scale * |theta_i| / sqrt(reset_max_i)``.  Without it
        a noise-free run, whose noise scale sits at ``noise_floor``, reset P
        to about ``theta^2 / 1e-18`` and the next update lost positive
        definiteness to rounding (and the detector to a NaN).

    Examples
    --------
    The first parameter jumps from 1 to 3 after 200 samples; the detector raises
    one alarm three samples later and resets the covariance, so the estimate
    follows at once (with forgetting alone it is still near 1.1 ten samples on):

    >>> import numpy as np, ferl_ctrl as fc
    >>> rng = np.random.default_rng(0)
    >>> rls = fc.RLS(2, theta0=[0.0, 0.0], P0=100.0,
    ...              change_detection=ChangeDetection(threshold=5.0))
    >>> alarms = []
    >>> for t in range(400):
    ...     phi = rng.normal(size=2)
    ...     theta = [1.0, 2.0] if t < 200 else [3.0, 2.0]
    ...     _ = rls.update(phi, phi @ theta + 0.01 * rng.normal())
    ...     if rls.alarm:
    ...         alarms.append(t)
    >>> alarms, rls.theta.round(2)
    ([202], array([3., 2.]))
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
    reset_max: float = None

    def __post_init__(self):
        for name in ("threshold", "drift", "clip", "noise_floor"):
            positive(getattr(self, name), name)
        for name in ("reset_scale", "reset_max"):
            if getattr(self, name) is not None:
                positive(getattr(self, name), name)
        nm = self.noise_memory
        if isinstance(nm, bool) or not isinstance(nm, numbers.Real):
            raise FerlArgument(f"noise_memory must be a real number in (0, 1), got {_show(nm)}")
        if not 0 < nm < 1:
            raise FerlValueError(f"noise_memory must be in (0, 1), got {nm!r}")
        if self.noise_std is not None:
            positive(self.noise_std, "noise_std")
        positive_int(self.warmup, "warmup", minimum=0)
        positive_int(self.holdoff, "holdoff", minimum=0)


def as_detector(change_detection):
    """The detector options ``change_detection`` stands for, or None (off).

    Parameters
    ----------
    change_detection : bool, None, dict or ChangeDetection
        ``True``: the defaults; a dict: :class:`ChangeDetection` fields.

    Examples
    --------
    >>> as_detector({"threshold": 3.0}).threshold, as_detector(False)
    (3.0, None)
    """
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

"""Online identification of a plant's physical parameters, in the loop.

:class:`RLSModel` is what a plant model declares for it (its regression and
parametrisation); :class:`ModelEstimator` runs the recursion of
:mod:`ferl_ctrl.rls` on a model's regression for N plants (the integral and
double-summed forms, change isolation); :class:`EstimatorInTheLoop` is the one
scheduled composition of a controller and the estimator, a stateful controller of
the contract (:mod:`ferl_ctrl.controller`) that :func:`ferl_ctrl.rollout` and the
python-control adapter both drive; :func:`~ferl_ctrl.create_rls_estimator` is the estimator
alone as a python-control block.

Examples
--------
>>> import numpy as np, ferl_ctrl as fc
>>> from ferl_ctrl.models import pendulum
>>> loop = fc.EstimatorInTheLoop(fc.EnergySwingUp(u_max=50.0),
...                              fc.ModelEstimator(pendulum.RLS_MODEL), u_max=50.0)
>>> res = fc.rollout(pendulum.plant(u_max=50.0), loop, {"l": 7.0, "m": 2.0},
...                  [np.pi, 0.0], 60)
>>> res.extra["estimates"].shape, np.round(res.extra["estimates"][0, -1], 2)
((1, 60, 2), array([7., 2.]))
"""

import numbers
from dataclasses import asdict, dataclass

import numpy as np

from .checks import _show, positive, positive_int, signal_list
from .controller import create_controller_iosystem, is_stateful
from .exceptions import FerlArgument, FerlDimension, FerlError, FerlValueError
from .rls import (
    RLS,
    BatchRLS,
    ChangeDetection,
    as_covariance,
    as_detector,
    as_theta,
    as_vector,
    real_array,
    rls_step,
)

__all__ = ["ChangeDetection", "BatchRLS", "RLS", "RLSModel", "ModelEstimator",
           "EstimatorInTheLoop", "create_rls_estimator", "time_to_tolerance",
           "double_sum_step"]



# ---------------------------------------------------------------------- model front end
@dataclass(frozen=True)
class RLSModel:
    """What the adaptive observer needs from a plant model, as one explicit object.

    A model module declares one (``ferl_ctrl.models.pendulum.RLS_MODEL``), and
    :class:`ModelEstimator` and :func:`~ferl_ctrl.create_rls_estimator` take it.

    Parameters
    ----------
    name : str
        For messages.
    params_to_rls : callable
        ``params_to_rls(params) -> theta`` (N, n): physical parameters (a
        dict of scalars or (N,) arrays) to the RLS vector.
    rls_regression : callable
        ``rls_regression(x_prev, x, u_prev, dt, u_max=None) -> (phi (N, n), y (N,))``.
    rls_to_params : callable
        ``rls_to_params(theta, bounds=None) -> {name: (N,)}`` (the inverse,
        with clipping).
    rls_angle_regression : callable, optional
        The hook of ``regression="double"`` (see :class:`ModelEstimator`).
    dead_zone : float or tuple, optional
        Default dead zone of the regressor increment (0: none).
    default_space : callable, optional
        ``default_space() -> ParameterSpace``: the default guess (its centre)
        and clip bounds.

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> pendulum.RLS_MODEL.name, pendulum.RLS_MODEL.dead_zone
    ('pendulum', (0.05, 0.01))
    """

    name: str
    params_to_rls: object
    rls_regression: object
    rls_to_params: object
    rls_angle_regression: object = None
    dead_zone: object = 0.0
    default_space: object = None

    def __post_init__(self):
        for f in ("params_to_rls", "rls_regression", "rls_to_params"):
            if not callable(getattr(self, f)):
                raise FerlArgument(f"RLSModel {self.name!r}: {f} must be callable, got "
                                   f"{type(getattr(self, f)).__name__}")
        for f in ("rls_angle_regression", "default_space"):
            v = getattr(self, f)
            if v is not None and not callable(v):
                raise FerlArgument(f"RLSModel {self.name!r}: {f} must be callable or None, "
                                   f"got {type(v).__name__}")


def _as_model(model):
    """``model`` if it is an :class:`RLSModel`, else a typed error naming what is accepted."""
    if isinstance(model, RLSModel):
        return model
    hint = (f"; the module declares one: pass "
            f"{getattr(model, '__name__', 'the module')}.RLS_MODEL"
            if isinstance(getattr(model, "RLS_MODEL", None), RLSModel) else "")
    raise FerlArgument(f"model must be an RLSModel (its hooks params_to_rls, rls_regression "
                       f"and rls_to_params; e.g. ferl_ctrl.models.pendulum.RLS_MODEL), got "
                       f"{_show(model)}{hint}")


def _default_bounds(model, names):
    space = model.default_space() if model.default_space is not None else None
    if space is None:
        return None
    lo, hi = np.asarray(space.low, float), np.asarray(space.high, float)
    return {n: (0.5 * lo[i], 2.0 * hi[i]) for i, n in enumerate(space.names) if n in names}


_C_VAR = 1.0
"""Prior variance of the integral form's offset, in units of the noise variance."""


_SQRT2 = float(np.sqrt(2.0))
DOUBLE_ANCHOR_WINDOW = 100
"""Samples between re-anchorings of the double-summed regression (5 s at 0.05 s)."""


_ISO_STEP = 1e-6
"""Step in ln p of the central difference that linearises a hypothesis."""

_ISO_NEWTON = 3
"""Gauss-Newton iterations per sample of each hypothesis (warm-started)."""

ISOLATION_THRESHOLD = 9.0
"""Default chi-square level below which a single-parameter hypothesis is accepted."""

_Q_NEVER = float(np.finfo(float).max)
"""The chi-square statistic of a hypothesis that cannot be evaluated (finite, for the block)."""


def _augment(P, n, name, c_vars=(_C_VAR,)):
    """Covariance of [psi', c...] from one of psi' (offsets independent, given variances)."""
    arr = real_array(P, name, "numeric (a scalar or an array of real numbers)") \
        if P is not None else np.asarray(1e4)
    k = len(c_vars)
    if arr.shape == (n + k, n + k):
        return arr
    base = as_covariance(arr, n, 1, name)[0]
    out = np.zeros((n + k, n + k))
    out[:n, :n] = base
    out[np.arange(n, n + k), np.arange(n, n + k)] = c_vars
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
    * ``"integral"`` -- the running sum of the same equation,

      .. math::

          \\frac{\\omega_k - \\omega_a}{dt} = \\sum_{a < j \\le k} y_j
          = \\psi'^T \\sum_{a < j \\le k} \\varphi_j + c,

      summed from an anchor sample a, with the offset :math:`c` (minus the
      anchor's rate noise over dt) as an extra RLS parameter of prior
      variance one noise variance.  Same parameters, same recursion, but the
      error is the white noise of :math:`\\omega_k` instead of its
      difference: more accurate on noisy data.  The sums are re-anchored (the offset
      forgotten) at a change alarm and after a missing (NaN) sample.
    * ``"double"`` -- the angle equation summed twice (needs the model hook
      ``rls_angle_regression``, e.g. ``pendulum.rls_angle_regression``):

      .. math::

          \\frac{\\theta_k - \\theta_a}{dt^2} - (k - a)\\frac{\\omega_a}{dt}
          = \\psi'^T \\sum_{a < j \\le k}\\Bigl(\\tilde\\varphi_j
          + \\sum_{a < i < j}\\varphi_i\\Bigr) + (k - a)\\,c_1 + c_0,

      with :math:`\\theta` the unwrapped measured angle, :math:`\\omega_a` the
      measured rate at the anchor and two offsets as extra RLS parameters:
      :math:`c_1` (minus the anchor's rate noise over dt, prior variance
      ``rate_noise_ratio**2``) and :math:`c_0` (minus the anchor's angle noise
      over dt^2, prior variance 1), in units of the angle noise over dt^2.
      The error is the white *angle* noise over dt^2: the measured rate enters
      only at the anchor, and on an encoder the angle carries far less
      relative noise than the differenced rate.  A parameter step changes only
      the offsets of the true regression, and the model error of a sample
      (the plant's RK4 error, the quadrature) accumulates twice, so the sums
      are re-anchored (offsets forgotten, the covariance of psi' kept) every
      ``anchor_window`` samples, at a change alarm and after a missing sample.

    Change isolation (``change_isolation=True``, needs change detection).
    After a change alarm the recursion restarts from a wide covariance, and
    over the first second a bang-bang swing-up hardly separates the two
    regressors, so the unconstrained estimate is poor even when the data
    already fix the one combination that moved.  Isolation tests, at every
    sample after an alarm, the hypotheses "only physical parameter p_j
    changed" (the others at their values before the change) against the RLS
    posterior :math:`(\\hat\\psi', S)` of psi' (the offsets marginalised):

    .. math::

        u_j = \\arg\\min_u\\, r_j(u)^T S^{-1} r_j(u), \\quad
        r_j(u) = \\psi'(p^{(0)}_{-j},\\, p_j = e^u) - \\hat\\psi', \\quad
        q_j = r_j(u_j)^T S^{-1} r_j(u_j) / \\hat\\sigma^2,

    with :math:`\\psi'(p)` the model's ``params_to_rls`` (its derivative in
    ln p_j by a central difference), the minimum by Gauss-Newton warm-started
    at the last sample's :math:`u_j`, clipped to ``param_bounds``, and
    :math:`\\hat\\sigma^2` the detector's noise scale.  :math:`q_j` is the
    likelihood-ratio (chi-square) statistic of the constraint; the reported
    estimate is :math:`\\psi'(u_j)` of the hypothesis with the smallest
    :math:`q_j` if it is at most ``isolation_threshold``, else the RLS estimate.
    :math:`p^{(0)}`, the values before the change, is the reported estimate
    after the last sample at which both CUSUM statistics were zero (the
    detector's change time), so the samples between the change and the alarm
    do not enter it.  The recursion itself (estimate, covariance, detector) is
    unchanged; only what :meth:`params` reports differs.

    Parameters
    ----------
    model : RLSModel
        The model's hooks, e.g. ``ferl_ctrl.models.pendulum.RLS_MODEL``.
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
    regression : {"auto", "integral", "difference", "double"}, optional
        Form of the regression (see above); ``"auto"`` (default) is ``"double"``
        when the model has the ``rls_angle_regression`` hook (the pendulum does),
        else ``"integral"``: the form that settled fastest with encoder noise on the
        validation scenarios of
        :func:`ferl_ctrl.experiments.time_varying.choose_default_estimator`
        (``docs/results/rls-default/choice.json``).
    param_bounds : dict or None, optional
        ``{name: (lo, hi)}`` clip of the physical estimates; default half the
        lower and twice the upper bound of ``model.default_space()``.
    dead_zone : float or array_like, optional
        Skip samples whose regressor increment has ``|phi_i| <= dead_zone_i``
        for all i; ``"default"``: the model's ``RLS_DEAD_ZONE`` (the pendulum's
        ``(0.05, 0.01)``: ``|u| <= 0.05`` N m and ``|sin theta| <= 0.01`` carry no
        information), 0 for a model without one.
    u_max : float, optional
        Saturate the torque before it enters the regressor.
    anchor_window : int, optional
        ``"double"`` only: re-anchor the sums after this many samples.
    rate_noise_ratio : float, optional
        ``"double"`` only: :math:`\\sigma_\\omega dt / \\sigma_\\theta`, the
        rate noise against the angle noise (sets the prior of :math:`c_1`);
        sqrt(2) by default, the rate of an encoder differenced over dt.
    change_isolation : bool or "auto", optional
        Report the estimate of the accepted single-parameter hypothesis
        after a change alarm (see above).  Needs change detection and
        ``param_bounds``; ``"auto"`` (default) turns it on when both are there
        and the model has more than one parameter (with ``"double"``, the
        only form that settled within its window in every validation scenario
        and noise).
    isolation_threshold : float, optional
        Largest chi-square statistic :math:`q_j` at which a hypothesis is
        accepted (default 9, about 3 sigma for the one constraint of the
        pendulum's two parameters).
    **options
        Further :class:`BatchRLS` options (``trace_max``, ``bounds``).

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> est = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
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
                 dt=0.05, change_detection=True, regression="auto",
                 param_bounds="default", dead_zone="default", u_max=None,
                 anchor_window=DOUBLE_ANCHOR_WINDOW, rate_noise_ratio=_SQRT2,
                 change_isolation="auto", isolation_threshold=ISOLATION_THRESHOLD,
                 **options):
        self.model = model = _as_model(model)
        self.dt = positive(dt, "dt")
        self.u_max = None if u_max is None else positive(u_max, "u_max")
        if not isinstance(regression, str):
            raise FerlArgument(
                f"regression must be 'auto', 'integral', 'difference' or 'double', got "
                f"{_show(regression)}"
            )
        if regression not in ("auto", "integral", "difference", "double"):
            raise FerlValueError(
                f"regression must be one of ['auto', 'difference', 'double', 'integral'], "
                f"got {regression!r}"
            )
        if regression == "auto":                # the fastest with noise, where it exists
            regression = "double" if model.rls_angle_regression is not None else "integral"
        if regression == "double" and model.rls_angle_regression is None:
            raise FerlArgument(f"regression='double' needs the model hook "
                               f"rls_angle_regression; model {model.name!r} lacks it")
        self.regression = regression
        self.anchor_window = positive_int(anchor_window, "anchor_window")
        self.rate_noise_ratio = positive(rate_noise_ratio, "rate_noise_ratio")
        if theta0 is None:
            if params0 is None:
                if model.default_space is None:
                    raise FerlArgument(f"model {model.name!r} has no default_space: give "
                                       f"params0 or theta0")
                space = model.default_space()
                params0 = dict(zip(space.names, 0.5 * (np.asarray(space.low, float)
                                                       + np.asarray(space.high, float))))
            elif isinstance(params0, dict):
                params0 = {k: real_array(v, f"params0[{k!r}]") for k, v in params0.items()}
                bad = [k for k, v in params0.items() if not np.all(np.isfinite(v))]
                if bad:
                    raise FerlValueError(
                        f"params0 must be finite (no NaN or inf), got "
                        f"{ {k: _show(params0[k]) for k in bad} }"
                    )
            else:
                params0 = real_array(params0, "params0", "a dict {name: value} or an array")
                if not np.all(np.isfinite(params0)):
                    raise FerlValueError(f"params0 must be finite (no NaN or inf), got "
                                         f"{_show(params0)}")
            try:
                theta0 = model.params_to_rls(params0)
            except FerlError as err:
                raise type(err)(f"params0 is not accepted by the model: {err}") from err
        theta0 = real_array(theta0, "theta0")
        if theta0.ndim not in (1, 2) or theta0.shape[-1] < 1:
            raise FerlDimension(f"theta0 must have shape (n,) or (N, n), got {theta0.shape}")
        if not np.all(np.isfinite(theta0)):
            raise FerlValueError(f"theta0 must be finite (no NaN or inf), got {_show(theta0)}")
        n = self.n_model = theta0.shape[-1]
        try:
            self.param_names = tuple(model.rls_to_params(np.ones(n)))
        except FerlError as err:
            raise type(err)(f"theta0 of shape {theta0.shape} does not fit the model "
                            f"({n} entries per row): {err}") from err
        if isinstance(param_bounds, str) and param_bounds == "default":
            param_bounds = _default_bounds(model, self.param_names)
        elif param_bounds is not None:     # checked now by the model, not at the first update
            try:
                model.rls_to_params(np.ones(n), bounds=param_bounds)
            except (FerlError, TypeError, ValueError, KeyError) as err:
                kind = type(err) if isinstance(err, FerlError) else FerlValueError
                raise kind(f"param_bounds {param_bounds!r} is not accepted by the model: "
                           f"{err}") from err
        self.param_bounds = param_bounds
        if isinstance(dead_zone, str) and dead_zone == "default":
            dead_zone = model.dead_zone                           # the model's declared hook
        self.dead_zone = as_vector(dead_zone, n, "dead_zone", allow_none=False)
        if np.any(self.dead_zone < 0) or not np.all(np.isfinite(self.dead_zone)):
            raise FerlValueError(f"dead_zone must be finite and >= 0, got {dead_zone!r}")
        if change_detection is True:
            change_detection = ChangeDetection(reset_scale=0.5)
        det = as_detector(change_detection)
        self._c_vars = {"integral": (_C_VAR,),
                        "double": (self.rate_noise_ratio**2, _C_VAR)}.get(regression, ())
        if self._c_vars:
            k = len(self._c_vars)
            th0 = np.concatenate([np.broadcast_to(theta0, (n_batch, n)) if theta0.ndim == 2
                                  else np.broadcast_to(theta0, (int(n_batch), n)),
                                  np.zeros((int(n_batch), k))], axis=1) \
                if isinstance(n_batch, numbers.Integral) else theta0
            P0 = _augment(P0, n, "P0", self._c_vars)
            if det is not None and det.P_reset is not None:
                det = ChangeDetection(**{**asdict(det), "P_reset": _augment(
                    det.P_reset, n, "P_reset", self._c_vars)})
            self._c_var = _C_VAR
            theta0 = th0
        if isinstance(change_isolation, str) and change_isolation == "auto":
            change_isolation = det is not None and param_bounds is not None and n > 1
        if not isinstance(change_isolation, bool):
            raise FerlArgument(f"change_isolation must be True, False or 'auto', got "
                               f"{_show(change_isolation)}")
        if change_isolation and det is None:
            raise FerlArgument("change_isolation needs change_detection (its hypotheses "
                               "start at a change alarm)")
        if change_isolation and param_bounds is None:
            raise FerlArgument("change_isolation needs param_bounds (its hypotheses live "
                               "in log physical coordinates, clipped to the bounds)")
        self.change_isolation = change_isolation
        self.isolation_threshold = positive(isolation_threshold, "isolation_threshold")
        self.rls = BatchRLS(theta0.shape[-1], n_batch, forgetting, theta0, P0,
                            change_detection=det if det is not None else False, n_relative=n,
                            **options)
        self.reset()

    @property
    def n_batch(self):
        """Number of plants N."""
        return self.rls.n_batch

    @property
    def state(self):
        """The whole recursion state (dict of (N, ...) arrays)."""
        return self.rls.state

    def initial_state(self, theta0=None, n_states=0):
        """The whole recursion state at the start, as a new dict (nothing is changed).

        Parameters
        ----------
        theta0 : array_like, (d,) or (N, d), optional
            Initial RLS vector psi' (finite); the stored one by default.
        n_states : int, optional
            Width of the stored previous measurement (``x_prev``, zeros until the
            first sample).

        Returns
        -------
        dict of (N, ...) arrays
            The state :meth:`step` advances.

        Examples
        --------
        >>> import ferl_ctrl as fc
        >>> from ferl_ctrl.models import pendulum
        >>> st = fc.ModelEstimator(pendulum.RLS_MODEL).initial_state(n_states=2)
        >>> st["theta"].shape, st["x_prev"].shape, st["started"]
        ((1, 4), (1, 2), array([0.]))
        """
        st = self.rls.initial_state(None if theta0 is None else self._theta0(theta0))
        N = self.n_batch
        st["started"] = np.zeros(N)
        st["x_prev"] = np.zeros((N, n_states))
        if self.regression == "integral":
            st.update(Phi=np.zeros((N, self.n_model)), Y=np.zeros(N), gap=np.zeros(N))
        elif self.regression == "double":
            st.update(Phi=np.zeros((N, self.n_model)), Phi2=np.zeros((N, self.n_model)),
                      Q=np.zeros(N), K=np.zeros(N), rate_a=np.zeros(N), gap=np.ones(N))
        if self.change_isolation:
            d, psi0 = len(self.param_names), st["theta"][:, :self.n_model].copy()
            st.update(iso_on=np.zeros(N), iso_base=np.zeros((N, d)), iso_u=np.zeros((N, d)),
                      iso_q=np.zeros((N, d)), iso_selected=np.zeros(N), psi_sel=psi0,
                      psi_calm=psi0.copy())
        return st

    def _theta0(self, theta0):
        """psi' (d,) or (N, d) checked, with the offsets' zeros appended."""
        theta0 = as_theta(theta0, self.n_model, self.n_batch)
        if self._c_vars:
            theta0 = np.concatenate([theta0, np.zeros((self.n_batch, len(self._c_vars)))],
                                    axis=1)
        return theta0

    def reset(self, x0=None, theta0=None):
        """Restart from the initial estimate; remember ``x0`` (N, n_x) if given.

        Parameters
        ----------
        x0 : array_like, (n_x,) or (N, n_x), optional
            First measured state (finite); without it the first update only
            stores its state.
        theta0 : array_like, (d,) or (N, d), optional
            New initial RLS vector psi' (finite), kept for later resets.
        """
        if theta0 is not None:
            self.rls.reset(self._theta0(theta0))
        if x0 is not None:
            x0 = self._states(x0, "x0")
            if not np.all(np.isfinite(x0)):
                raise FerlValueError(f"x0 must be finite (no NaN or inf), got {_show(x0)}")
        st = self.initial_state()
        if x0 is not None:
            st["x_prev"], st["started"] = x0, np.ones(self.n_batch)
        self.rls.state = st

    def _states(self, x, name, width=None):
        """``x`` as a float (N, width) array (one row is repeated for every plant)."""
        N = self.n_batch
        arr = real_array(x, name, "an array of real numbers")
        if arr.ndim == 1:
            arr = arr[None]
        if arr.ndim != 2 or arr.shape[0] not in (1, N) or arr.shape[1] < 1 or \
                (width is not None and arr.shape[1] != width):
            w = "n" if width is None else width
            raise FerlDimension(
                f"{name} must have shape ({w},), (1, {w}) or ({N}, {w}), got {np.shape(x)}"
            )
        return np.array(np.broadcast_to(arr, (N, arr.shape[1])))

    def step(self, st, x, u_prev):
        """One sample of the recursion, pure: the state after it, as a new dict.

        Parameters
        ----------
        st : dict
            The state (:meth:`initial_state`); not changed.
        x : ndarray, (N, n_x)
            Measured state x_k (NaN/inf: a missing measurement).
        u_prev : ndarray, (N, n_u)
            Control held over [k-1, k].

        Returns
        -------
        dict
            The state after x_k; :meth:`estimates` reads the estimates from it.

        Examples
        --------
        >>> import numpy as np, ferl_ctrl as fc
        >>> from ferl_ctrl.models import pendulum
        >>> est = fc.ModelEstimator(pendulum.RLS_MODEL)
        >>> st = est.step(est.initial_state(), np.array([[2.0, 0.0]]), np.zeros((1, 1)))
        >>> st["started"], est.state["started"]
        (array([1.]), array([0.]))
        """
        N, n = self.n_batch, self.n_model
        x = np.array(np.broadcast_to(np.atleast_2d(np.asarray(x, float)),
                                     (N, np.shape(x)[-1])))
        started = st["started"] > 0.5
        if not np.any(started):
            return {**st, "x_prev": x, "started": np.ones(N)}
        x_prev = st["x_prev"] if st["x_prev"].shape == x.shape else x
        if self.regression == "double":
            new = self._double_step(st, x_prev, x, u_prev, started)
            new["x_prev"], new["started"] = x, np.ones(N)
            return new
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

            new = rls_step({**st, "theta": theta, "P": P}, reg, out, self.rls, dead=dead,
                            active=started, on_alarm=on_alarm)
            if "alarm" in rows:                 # an alarm the step's guard refused is none
                re = rows["alarm"] & (new["alarm"] > 0)
                Phi = np.where(re[:, None], dphi, Phi)
                Y = np.where(re, dy, Y)
            new.update(Phi=Phi, Y=Y,
                       gap=np.where(started & ~ok, 1.0, np.where(inc, 0.0, st["gap"])))
        else:
            new = rls_step(st, phi, y, self.rls, dead=dead, active=started)
        if self.change_isolation:
            self._isolate(st, new)
        new["x_prev"], new["started"] = x, np.ones(N)
        return new

    def _double_step(self, st, x_prev, x, u_prev, started):
        """The ``"double"`` form's step (see the class notes)."""
        N, n, dt = self.n_batch, self.n_model, self.dt
        with np.errstate(invalid="ignore"):
            phi, _y, phi_w, dq, rate = self.model.rls_angle_regression(
                x_prev, x, u_prev, dt, u_max=self.u_max)
        phi = np.array(np.broadcast_to(np.atleast_2d(phi), (N, n)))
        phi_w = np.array(np.broadcast_to(np.atleast_2d(phi_w), (N, n)))
        dq = np.array(np.broadcast_to(np.atleast_1d(dq), (N,)))
        rate = np.array(np.broadcast_to(np.atleast_1d(rate), (N,)))
        ok = np.all(np.isfinite(phi) & np.isfinite(phi_w), axis=1) & np.isfinite(dq) \
            & np.isfinite(rate)
        dead = np.all(np.abs(np.nan_to_num(phi)) <= self.dead_zone, axis=1)
        inc = ok & started
        phi, phi_w = np.nan_to_num(phi), np.nan_to_num(phi_w)
        dq, rate = np.nan_to_num(dq), np.nan_to_num(rate)
        fresh = {"Phi": np.zeros((N, n)), "Phi2": np.zeros((N, n)), "Q": np.zeros(N),
                 "K": np.zeros(N), "rate_a": rate}
        anchor = inc & ((st["gap"] > 0) | (st["K"] >= self.anchor_window))
        sums = {k: np.where(anchor.reshape((-1,) + (1,) * (v.ndim - 1)), v, st[k])
                for k, v in fresh.items()}
        theta, P = st["theta"].copy(), st["P"].copy()
        if np.any(anchor):
            theta, P = self._forget_offsets(anchor, theta, P)
        step = double_sum_step(sums, phi, phi_w, dq, dt)
        first = double_sum_step(fresh, phi, phi_w, dq, dt)
        reg = np.where(ok[:, None], step["phi"], np.nan)
        out = np.where(ok, step["y"], np.nan)
        rows = {}

        def on_alarm(alarm, th, P, ph, yy, sigma2):
            # re-anchor at the alarm: the sums restart from this sample
            rows["alarm"] = alarm
            th, P = self._forget_offsets(alarm, th, P)
            ph = np.where(alarm[:, None], first["phi"], ph)
            return th, P, ph, np.where(alarm, first["y"], yy)

        new = rls_step({**st, "theta": theta, "P": P}, reg, out, self.rls, dead=dead,
                        active=started, on_alarm=on_alarm)
        sums = {k: np.where(inc.reshape((-1,) + (1,) * (np.ndim(v) - 1)), v, sums[k])
                for k, v in step["sums"].items()}
        if "alarm" in rows:                     # an alarm the step's guard refused is none
            re = rows["alarm"] & (new["alarm"] > 0)
            sums = {k: np.where(re.reshape((-1,) + (1,) * (np.ndim(v) - 1)), v, sums[k])
                    for k, v in first["sums"].items()}
        new.update(sums)
        new["gap"] = np.where(started & ~ok, 1.0, np.where(inc, 0.0, st["gap"]))
        if self.change_isolation:
            self._isolate(st, new)
        return new

    def _forget_offsets(self, rows, theta, P):
        """Offsets of ``rows`` back to their prior (mean 0), psi' and its covariance kept."""
        n, k = self.n_model, len(self._c_vars)
        theta, P = theta.copy(), P.copy()
        r = rows.reshape(-1)
        theta[r, n:] = 0.0
        P[r, n:, :] = 0.0
        P[r, :, n:] = 0.0
        idx = np.arange(n, n + k)
        P[np.ix_(np.flatnonzero(r), idx, idx)] = np.diag(self._c_vars)
        return theta, P

    # ------------------------------------------------------------ change isolation
    def _log_bounds(self):
        """(lo, hi) of the log physical parameters, (d,) each."""
        b = self.param_bounds
        lo = np.log([float(b[k][0]) for k in self.param_names])
        hi = np.log([float(b[k][1]) for k in self.param_names])
        return lo, hi

    def _hypothesis_psi(self, base, u):
        """psi' of the single-parameter hypotheses and its derivative in ln p_j.

        ``base`` (N, d): log physical parameters before the change; ``u``
        (N, d): ln p_j under hypothesis j (the other parameters at ``base``).
        Returns psi' (N, d, n) and d psi'/d ln p_j (N, d, n), the latter by a
        central difference of the model's ``params_to_rls`` (the one place
        the physics lives).
        """
        N, d = base.shape
        lnP = np.repeat(base[:, None, :], d, axis=1)
        idx = np.arange(d)
        lnP[:, idx, idx] = u
        shifts = np.array([0.0, _ISO_STEP, -_ISO_STEP])
        pts = lnP[None] + shifts[:, None, None, None] * np.eye(d)
        psi = np.asarray(self.model.params_to_rls(
            {k: np.exp(pts[..., i]).reshape(-1) for i, k in enumerate(self.param_names)}),
            float).reshape(3, N, d, self.n_model)
        return psi[0], (psi[1] - psi[2]) / (2.0 * _ISO_STEP)

    @staticmethod
    def _calm_psi(st):
        """The selected psi' before the change the CUSUM is accumulating.

        The estimate after the last sample at which both CUSUM statistics were
        zero (no evidence of a change building up) -- the detector's estimate
        of the change time -- so the samples between the change and the alarm
        do not enter the hypotheses' values before the change.
        """
        calm = (st["g_pos"] <= 0.0) & (st["g_neg"] <= 0.0)
        return np.where(calm[:, None], st["psi_sel"], st["psi_calm"])

    def _isolate(self, st, new):
        """Test the single-parameter hypotheses on the posterior; select the estimate.

        See ``change_isolation`` of :class:`ModelEstimator`.  Writes into
        ``new``: ``psi_sel`` (the reported psi'), ``psi_calm``, ``iso_on`` (an
        alarm has happened), ``iso_base`` (log physical parameters before the
        last change), ``iso_u`` (ln p_j of each hypothesis j), ``iso_q`` (their
        chi-square statistics) and ``iso_selected`` (0: the unconstrained
        estimate, j + 1: hypothesis j).
        """
        N, n, d = self.n_batch, self.n_model, len(self.param_names)
        psi_calm = self._calm_psi(st)
        base, u = st["iso_base"].copy(), st["iso_u"].copy()
        fork = new["alarm"] > 0
        on = (st["iso_on"] > 0.5) | fork
        if np.any(fork):
            calm = self.model.rls_to_params(psi_calm, bounds=self.param_bounds)
            lnp = np.log(np.stack([np.atleast_1d(calm[k]) for k in self.param_names], -1))
            base[fork] = lnp[fork]
            u[fork] = lnp[fork]
        theta = new["theta"][:, :n]
        psi_sel, q, best = theta.copy(), np.zeros((N, d)), np.zeros(N, int)
        if np.any(on):
            W = np.linalg.inv(new["P"][:, :n, :n])[:, None]    # (N, 1, n, n)
            lo, hi = self._log_bounds()
            for _ in range(_ISO_NEWTON):                       # Gauss-Newton in ln p_j
                psi, J = self._hypothesis_psi(base, u)
                WJ = np.einsum("ndij,ndj->ndi", W, J)
                with np.errstate(divide="ignore", invalid="ignore"):
                    step = -np.einsum("ndi,ndi->nd", WJ, psi - theta[:, None]) / \
                        np.einsum("ndi,ndi->nd", WJ, J)
                u = np.where(on[:, None], np.clip(u + np.where(np.isfinite(step), step, 0.0),
                                                  lo, hi), base)
            psi, _ = self._hypothesis_psi(base, u)
            r = psi - theta[:, None]
            sigma2 = np.maximum(new["sigma2"], self.rls.detector.noise_floor**2)
            q = np.einsum("ndi,ndij,ndj->nd", r, W, r) / sigma2[:, None]
            q = np.where(on[:, None] & np.isfinite(q), q, _Q_NEVER)
            best = np.argmin(q, axis=1)
            pick = on & (q[np.arange(N), best] <= self.isolation_threshold)
            psi_sel[pick] = psi[pick, best[pick]]
            best = np.where(pick, best + 1, 0)
        new.update(iso_on=on.astype(float), iso_base=base, iso_u=u,
                   iso_q=np.where(on[:, None], q, 0.0), iso_selected=best.astype(float),
                   psi_sel=psi_sel, psi_calm=psi_calm)

    def update(self, x, u_prev):
        """Feed the measured state x_k and the torque held over [k-1, k].

        The first call after :meth:`reset` without ``x0`` only stores ``x``.

        Parameters
        ----------
        x : array_like, (N, n_x) or (n_x,)
            Measured state; a NaN/inf entry is a missing measurement (the
            samples that use it are skipped and counted in ``n_skipped``).
        u_prev : array_like, (N, n_u)
            Torque held over the last sample.

        Returns
        -------
        ndarray, (N, d)
            Clipped physical estimates, columns ``param_names``.
        """
        prev = self.rls.state["x_prev"]
        x = self._states(x, "x", prev.shape[1] if prev.shape[1] else None)
        u_prev = real_array(u_prev, "u_prev", "a real array (the model checks its shape)")
        self.rls.state = self.step(self.rls.state, x, u_prev)
        return self.estimates()

    def params(self, state=None):
        """Clipped physical estimates as a dict of (N,) arrays."""
        st = self.rls.state if state is None else state
        psi = st["psi_sel"] if self.change_isolation else st["theta"][:, :self.n_model]
        return self.model.rls_to_params(psi, bounds=self.param_bounds)

    def estimates(self, state=None):
        """Clipped physical estimates, shape (N, d), columns ``param_names``."""
        p = self.params(state)
        return np.stack([np.atleast_1d(p[k]) for k in self.param_names], axis=-1)


class EstimatorInTheLoop:
    """A controller scheduled on online estimates, as one stateful controller.

    At sample k the estimator takes the measured state and the control held
    over the last sample; the controller gets the estimates instead of the
    true parameters (which :func:`ferl_ctrl.rollout` hands it; they are ignored):
    :math:`s_k = \\text{RLS}(s_{k-1}; x_k, u_{k-1})`,
    :math:`u_k = \\operatorname{sat}(c(x_k, \\hat\\psi(s_k)))`.

    The stateful form of the contract (:mod:`ferl_ctrl.controller`): the rows
    (N, n_s) hold the recursion's state (estimate, covariance, previous sample,
    sums, counters, detector, the reported estimates), then the controller's
    own state when it is stateful; the object keeps none, so ``rollout`` and
    :func:`ferl_ctrl.create_controller_iosystem` (``scheduling=None``) run the
    same law.  The RLS step runs once per sample: :meth:`update` reuses the
    step :meth:`output` made (the last few are remembered by the value of
    their inputs).  ``rollout`` keeps :meth:`record` of every state:
    ``res.extra["estimates"]`` (N, T, d), the estimates u_k was computed from,
    and ``res.extra["alarm"]`` (N, T).  With ``controller=None`` it is the
    estimator alone (the law of :func:`~ferl_ctrl.create_rls_estimator`): it measures the
    states then the applied controls and outputs the estimates.

    Parameters
    ----------
    controller : static map, stateful controller or None
        ``(x, psi) -> u``, psi in the estimator's ``param_names`` order, or the
        stateful form.  A static map's ``reset(x0, psi0)`` is called by
        :meth:`initial_state` with the initial estimates (as ``rollout`` does).
    estimator : ModelEstimator
        The recursion (not changed); its ``n_batch`` is the number of plants.
    u_max : float, optional
        Saturation of the controller's output (what the estimator is fed).
    n_states : int, optional
        Number of measured states, needed for ``state_names`` (else
        :meth:`initial_state` takes it from ``x0``).
    n_inputs : int, optional
        Number of controls; with ``controller=None`` the last measured signals.

    Examples
    --------
    The energy swing-up on the estimates, in a rollout and as a python-control block:

    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant(u_max=50.0)
    >>> est = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    >>> loop = fc.EstimatorInTheLoop(fc.EnergySwingUp(u_max=50.0), est, u_max=50.0,
    ...                              n_states=2)
    >>> res = fc.rollout(plant, loop, {"l": 7.0, "m": 2.0}, [3.0, 0.0], 40)
    >>> np.round(res.extra["estimates"][:, -1], 2)
    array([[7., 2.]])
    >>> blk = fc.create_controller_iosystem(loop, plant, scheduling=None)
    >>> sys = ct.interconnect([plant.to_iosys(params={"l": 7.0, "m": 2.0}), blk],
    ...                       inputs=[], outputs=["u"])
    >>> resp = ct.input_output_response(sys, res.time[:-1], 0,
    ...                                 np.concatenate([[3.0, 0.0], blk.x0()]))
    >>> bool(np.allclose(resp.outputs, res.actions[0, :, 0], atol=1e-8))
    True
    """

    MEMO = 4
    """Steps remembered (python-control asks for outputs at a few inputs per sample)."""

    def __init__(self, controller, estimator, u_max=None, n_states=None, n_inputs=1):
        if controller is not None and not (callable(controller) or is_stateful(controller)):
            raise FerlArgument(f"controller must be a static map (x, psi) -> u, a stateful "
                               f"controller or None, got {_show(controller)}")
        if not isinstance(estimator, ModelEstimator):
            raise FerlArgument(f"estimator must be a ModelEstimator, got {_show(estimator)}")
        self.controller, self.estimator, self.dt = controller, estimator, estimator.dt
        self.u_max = None if u_max is None else positive(u_max, "u_max")
        self.n_states = None if n_states is None else positive_int(n_states, "n_states")
        self.n_inputs = positive_int(n_inputs, "n_inputs")
        self._inner = controller is not None and is_stateful(controller)
        self._n_c = len(controller.state_names) if self._inner else 0
        st = {**estimator.initial_state(), "u_prev": np.zeros((1, self.n_inputs)),
              "psi_hat": np.zeros((1, len(estimator.param_names)))}
        del st["x_prev"]                          # last but the controller's: its width varies
        self._layout, self._names, off = [], [], 0     # (key, kind, offset, size, P's index)
        for key in sorted(st, key=lambda k: (np.ndim(st[k]) > 1, k)):   # the scalars first
            shape = np.shape(st[key])[1:]
            if key == "P":
                k = shape[0]
                iu = np.triu_indices(k)
                tri = np.zeros((k, k), int)
                tri[iu] = np.arange(len(iu[0]))
                idx = (off + np.maximum(tri, tri.T)).reshape(-1), iu, k
                self._names += [f"P[{i},{j}]" for i, j in zip(*iu)]
                size = len(iu[0])
            else:
                idx, size = None, int(np.prod(shape)) if shape else 1
                self._names += [key] if not shape else [f"{key}[{i}]" for i in range(size)]
            self._layout.append((key, 2 if key == "P" else int(bool(shape)), off, size, idx))
            off += size
        self._n_fixed, self._memo, self._last, self._adv = off, {}, (None, None), None
        self._scalars = [key for key, kind, *_ in self._layout if kind == 0]
        cols = {key: (off, size) for key, _kind, off, size, _idx in self._layout}
        self._record = cols["alarm"][0], cols["psi_hat"]

    @property
    def time_varying(self):
        """Whether the controller takes the time ``t``."""
        return bool(getattr(self.controller, "time_varying", False))

    @property
    def state_names(self):
        """Names of the state's columns (needs ``n_states``)."""
        if self.n_states is None:
            raise FerlValueError("EstimatorInTheLoop: give n_states= (the number of measured "
                                 "states) to name its states")
        return tuple(self._names + [f"x_prev[{i}]" for i in range(self.n_states)]
                     + [f"ctrl_{n}" for n in (self.controller.state_names if self._inner
                                              else ())])

    def pack(self, st):
        """A state dict (:meth:`unpack`) as rows (N, n_s)."""
        x_prev, end = st["x_prev"], self._n_fixed + st["x_prev"].shape[1]
        out = np.empty((x_prev.shape[0], end + self._n_c))
        n_sc = len(self._scalars)
        np.stack([st[key] for key in self._scalars], axis=1, out=out[:, :n_sc])
        for key, kind, off, size, idx in self._layout[n_sc:]:
            out[:, off:off + size] = st[key] if kind == 1 else st[key][:, idx[1][0], idx[1][1]]
        out[:, self._n_fixed:end] = x_prev
        if self._inner:
            out[:, end:] = st["ctrl"]
        return out

    def unpack(self, X):
        """Rows (N, n_s) as a dict: the recursion's state (:meth:`ModelEstimator.step`),
        ``u_prev``, ``psi_hat`` (the reported estimates), ``ctrl`` (a stateful
        controller's state)."""
        X = np.asarray(X, float)
        N, est = X.shape[0], self.estimator
        if X.ndim != 2 or N != est.n_batch or X.shape[1] <= self._n_fixed + self._n_c:
            raise FerlDimension(f"EstimatorInTheLoop runs {est.n_batch} estimator(s) with more "
                                f"than {self._n_fixed + self._n_c} state columns, got shape "
                                f"{np.shape(X)}")
        # contiguous copies: the same arrays (and roundings) as the recursion's own
        st = {key: X[:, off].copy() if kind == 0 else X[:, off:off + size].copy() if kind == 1
              else X[:, idx[0]].reshape(N, idx[2], idx[2])
              for key, kind, off, size, idx in self._layout}
        end = X.shape[1] - self._n_c
        st["x_prev"] = X[:, self._n_fixed:end].copy()
        if self._inner:
            st["ctrl"] = X[:, end:].copy()
        return st

    def initial_state(self, n, x0=None, psi0=None, params0=None):
        """Initial rows (n, n_s), from the estimator's guesses or ``params0``.

        Parameters
        ----------
        n : int
            Number of plants (the estimator's ``n_batch``).
        x0 : array_like, (n, n_x), optional
            Initial states (their width is ``n_states`` when that is not given).
        psi0 : ignored
            The true parameters.
        params0 : dict, optional
            New physical guesses, e.g. ``{"l": 7.5, "m": 1.0}``.

        Returns
        -------
        ndarray, (n, n_s)
        """
        est = self.estimator
        if n != est.n_batch:
            raise FerlDimension(f"the rollout has {n} plants but the estimator "
                                f"n_batch={est.n_batch}")
        if self.n_states is None and x0 is None:
            raise FerlValueError("EstimatorInTheLoop.initial_state: give x0 or n_states=")
        theta0 = None if params0 is None else np.atleast_2d(est.model.params_to_rls(params0))
        st = est.initial_state(theta0, self.n_states or np.shape(np.atleast_2d(x0))[1])
        st.update(u_prev=np.zeros((n, self.n_inputs)), psi_hat=est.estimates(st))
        if self._inner:
            st["ctrl"] = np.asarray(self.controller.initial_state(n, x0, st["psi_hat"]), float)
        elif hasattr(self.controller, "reset"):
            self.controller.reset(x0, st["psi_hat"])
        out = self.pack(st)
        self._last = out, st
        return out

    def _advance(self, s, x):
        """The state dict after x_k (a controller's state not advanced), remembered.

        ``rollout`` hands back the rows :meth:`update` made and the same ``x`` to
        :meth:`output` and :meth:`update` (found by identity: rows are never changed
        in place); python-control's calls are found by value."""
        s, x = np.asarray(s, float), np.asarray(x, float)
        x = x[:, :x.shape[1] - self.n_inputs] if self.controller is None else x
        if self._adv is not None and self._adv[0] is s and self._adv[1] is x:
            return self._adv[2]
        if s is self._last[0]:
            hit = self._step(dict(self._last[1]), x)
            self._adv = s, x, hit
            return hit
        key = s.tobytes() + x.tobytes()        # the step does not depend on this u
        hit = self._memo.pop(key, None)
        if hit is None:
            hit = self._step(self.unpack(s), x)
            if len(self._memo) >= self.MEMO:
                del self._memo[next(iter(self._memo))]
        self._memo[key] = hit
        return hit

    def _step(self, st, x):
        own = {k: st.pop(k) for k in ("u_prev", "psi_hat", "ctrl") if k in st}
        hit = {**self.estimator.step(st, x, own["u_prev"]), **own}
        hit["psi_hat"] = self.estimator.estimates(hit)
        return hit

    def output(self, s, x, psi=None, t=None):
        """The control u_k (N, n_u); the estimates (N, d) with ``controller=None``.

        Parameters
        ----------
        s : ndarray, (N, n_s)
            State.
        x : ndarray, (N, n_x)
            Measured states (then the applied controls with ``controller=None``).
        psi : ignored
            The true parameters.
        t : float, optional
            Time, for a time-varying controller.

        Returns
        -------
        ndarray
        """
        st = self._advance(s, x)
        if self.controller is None:
            return st["psi_hat"].copy()
        at = {"t": t} if self.time_varying else {}
        u = np.asarray(self.controller.output(st["ctrl"], x, st["psi_hat"], **at) if self._inner
                       else self.controller(x, st["psi_hat"], **at), dtype=float)
        u = u[:, None] if u.ndim == 1 else u
        return u if self.u_max is None else np.clip(u, -self.u_max, self.u_max)

    def update(self, s, x, psi, u, t=None):
        """The state after sample k, rows (N, n_s).

        Parameters
        ----------
        s, x, psi, t
            As in :meth:`output`.
        u : ndarray, (N, n_u)
            The output at this sample (the applied control).

        Returns
        -------
        ndarray
        """
        st, x = {**self._advance(s, x)}, np.asarray(x, float)
        if self.controller is None:
            st["u_prev"] = x[:, x.shape[1] - self.n_inputs:]
        else:
            st["u_prev"] = np.asarray(u, dtype=float).reshape(x.shape[0], self.n_inputs)
        if self._inner:
            st["ctrl"] = np.asarray(self.controller.update(
                st["ctrl"], x, st["psi_hat"], st["u_prev"],
                **({"t": t} if self.time_varying else {})), dtype=float)
        out = self.pack(st)
        self._last = out, st
        return out

    def record(self, s):
        """``{"estimates": (N, d), "alarm": (N,)}`` of a state (what ``rollout`` keeps).

        Parameters
        ----------
        s : ndarray, (N, n_s)
            State.

        Returns
        -------
        dict
        """
        a, (p, d) = self._record
        return {"estimates": np.array(s[:, p:p + d], float), "alarm": s[:, a] > 0}


def create_rls_estimator(model, forgetting=0.998, theta0=None, P0=1e4,
                         dt=None, params0=None, change_detection=True, name="rls",
                         inputs=None, outputs=None, n_inputs=None,
                         regression="auto", param_bounds="default", dead_zone="default",
                         u_max=None, states=None, params=None, plant=None, **options):
    """RLS estimator as a discrete ``ct.NonlinearIOSystem``.

    Inputs are the measured state and the applied control (by signal name,
    ``theta, omega, u`` for the pendulum); outputs the clipped physical
    estimates (``l_hat, m_hat``), which include the current measurement
    (direct feedthrough from the measured state only, never from ``u``, so
    the block closes a loop with a controller without an algebraic loop).
    States: the RLS vector ``theta[i]`` (psi', plus the offsets of the
    summed forms), the upper triangle of ``P``, the previous measurement
    and control, the running sums, counters, the detector's statistics and
    the reported estimates.  The law is :class:`EstimatorInTheLoop` without a
    controller, the recursion :class:`ModelEstimator`'s (one implementation
    for every front end).

    Parameters
    ----------
    model : RLSModel
        The regression model, e.g. ``ferl_ctrl.models.pendulum.RLS_MODEL``.
    forgetting : float, optional
        Forgetting factor lambda in (0, 1].
    theta0 : array_like, optional
        Initial RLS vector psi' (overrides ``params0``).
    P0 : float or array_like, optional
        Initial covariance.
    dt : float, optional
        Sample time (s); the block is discrete at ``dt``.  By default the
        ``plant``'s sample time, else 0.05 s (the paper's agent rate).
    params0 : dict, optional
        Initial physical guesses, e.g. ``{"l": 6.0, "m": 2.5}``.
    change_detection : bool, dict or ChangeDetection, optional
        On by default here (the FERL loop).
    name : str, optional
        System name.
    inputs : sequence of str, optional
        Measured states then controls; by default the ``plant``'s state and
        input names, else ``("theta", "omega", "u")``.
    outputs : sequence of str, optional
        Default ``<param>_hat`` for each parameter (``l_hat, m_hat``).
    n_inputs : int, optional
        How many of ``inputs`` are controls (at the end); by default the
        ``plant``'s number of inputs, else 1.
    regression, param_bounds, dead_zone, u_max, **options
        As in :class:`ModelEstimator`.
    states : list of str, optional
        Override the state names (same number as the default names).
    params : dict, optional
        Stored as the system's ``params`` (the recursion does not use them).
    plant : ferl_ctrl.Plant or python-control system, optional
        The plant whose parameters are estimated (converted by
        :func:`ferl_ctrl.as_plant`): the sample time, the signal names, the
        number of controls and the torque limit (``u_max``) come from it
        unless given.

    Returns
    -------
    ferl_ctrl.ControllerIOSystem
        ``sys.x0(params0=None)`` returns the initial state for
        ``ct.input_output_response`` (optionally from new physical guesses);
        ``sys.controller`` is the law (:class:`EstimatorInTheLoop`),
        ``sys.controller.estimator`` the :class:`ModelEstimator`.

    Examples
    --------
    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> est = fc.create_rls_estimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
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
    if plant is not None:
        from .convert import as_plant

        plant = as_plant(plant, where="create_rls_estimator", dt=dt)
        if dt is None:
            dt = plant.dt
        if inputs is None:
            inputs = tuple(plant.state_names) + tuple(plant.input_names)
        if n_inputs is None:
            n_inputs = plant.n_inputs
        if u_max is None and getattr(plant, "u_max", None) is not None \
                and np.all(np.isfinite(plant.u_max)) and np.size(plant.u_max) == 1:
            u_max = float(np.asarray(plant.u_max).reshape(-1)[0])
    dt = 0.05 if dt is None else dt
    inputs = ("theta", "omega", "u") if inputs is None else inputs
    n_inputs = 1 if n_inputs is None else n_inputs
    est = ModelEstimator(model, 1, forgetting, params0, theta0, P0, dt,
                         change_detection, regression, param_bounds, dead_zone, u_max,
                         **options)
    n_u = positive_int(n_inputs, "n_inputs")
    inputs = signal_list(inputs, "inputs")
    n_x = len(inputs) - n_u
    if n_x < 1:
        raise FerlDimension(f"inputs {inputs} must list measured states then {n_u} control(s)")
    outputs = signal_list(outputs, "outputs") if outputs is not None else \
        [f"{k}_hat" for k in est.param_names]
    if len(outputs) != len(est.param_names):
        raise FerlDimension(f"outputs must name {len(est.param_names)} signals, got {outputs}")
    law = EstimatorInTheLoop(None, est, n_states=n_x, n_inputs=n_u)
    names = list(law.state_names)
    if states is not None:
        states = signal_list(states, "states")
        if len(states) != len(names):
            raise FerlDimension(f"states must name {len(names)} states, got {len(states)}")
        names = list(states)
    if params is not None and not isinstance(params, dict):
        raise FerlArgument(f"params must be a dict or None, got {_show(params)}")
    return create_controller_iosystem(law, None, dt=dt, name=name, inputs=inputs,
                                      outputs=outputs, states=names, params=params,
                                      scheduling=None)


def double_sum_step(sums, phi, phi_w, dq, dt):
    """Advance the sums of the double-summed regression by one sample.

    With anchor sample a and :math:`K = k - a`,

    .. math::

        \\Phi_k = \\Phi_{k-1} + \\varphi_k, \\quad
        \\Phi^{(2)}_k = \\Phi^{(2)}_{k-1} + \\Phi_{k-1} + \\tilde\\varphi_k, \\quad
        Q_k = Q_{k-1} + \\Delta\\theta_k,

    regressor :math:`[\\Phi^{(2)}_k,\\; K,\\; 1]` and output
    :math:`y_k = Q_k/dt^2 - K\\,\\omega_a/dt`.  If every sample satisfies
    :math:`(\\omega_j - \\omega_{j-1})/dt = \\varphi_j^T\\psi'` and
    :math:`\\Delta\\theta_j/dt^2 = \\omega_{j-1}/dt + \\tilde\\varphi_j^T\\psi'`
    exactly, then :math:`y_k = [\\Phi^{(2)}_k, K, 1]^T[\\psi', c_1, c_0]`
    exactly with :math:`c_1 = (\\omega_a^{true} - \\omega_a)/dt` and
    :math:`c_0 = 0`.

    Parameters
    ----------
    sums : dict
        ``Phi`` (N, n), ``Phi2`` (N, n), ``Q`` (N,), ``K`` (N,) and the anchor
        rate ``rate_a`` (N,); zeros (and the anchor's rate) at an anchor.
    phi, phi_w : ndarray, (N, n)
        Mean and weighted regressors of the sample
        (``model.rls_angle_regression``).
    dq : ndarray, (N,)
        Angle increment over the sample.
    dt : float
        Sample time (s).

    Returns
    -------
    dict
        ``sums`` (the advanced sums), ``phi`` (N, n + 2) and ``y`` (N,).
    """
    Phi2 = sums["Phi2"] + sums["Phi"] + phi_w
    Phi = sums["Phi"] + phi
    Q = sums["Q"] + dq
    K = sums["K"] + 1.0
    new = {"Phi": Phi, "Phi2": Phi2, "Q": Q, "K": K, "rate_a": sums["rate_a"]}
    reg = np.concatenate([Phi2, K[:, None], np.ones((K.shape[0], 1))], axis=1)
    return {"sums": new, "phi": reg, "y": Q / dt**2 - K * sums["rate_a"] / dt}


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

"""Online identification of physical parameters: the estimator.

:class:`~ferl_ctrl.RLSModel` is what a plant model declares for it (its regression
and parametrisation); :class:`~ferl_ctrl.ModelEstimator` runs the recursion of
:mod:`ferl_ctrl.rls` on a model's regression for N plants, in the paper's
difference form or a summed form (:mod:`ferl_ctrl.summed_regression`), with
change isolation after an alarm (:mod:`ferl_ctrl.change_isolation`).  In the
loop with a controller it is :class:`~ferl_ctrl.EstimatorInTheLoop`
(:mod:`ferl_ctrl.estimator_loop`); as a python-control block
:func:`~ferl_ctrl.create_rls_estimator` (:mod:`ferl_ctrl.estimator_block`).

Examples
--------
>>> import numpy as np, ferl_ctrl as fc
>>> from ferl_ctrl.models import pendulum
>>> est = fc.ModelEstimator(pendulum.RLS_MODEL)
>>> est.regression, est.change_isolation, est.param_names
('double', True, ('l', 'm'))
"""

import numbers
from dataclasses import asdict, dataclass

import numpy as np

from .change_detection import ChangeDetection, as_detector
from .change_isolation import ISOLATION_THRESHOLD, ChangeIsolation
from .checks import _show, positive, positive_int
from .exceptions import FerlArgument, FerlDimension, FerlError, FerlValueError
from .rls import BatchRLS, as_theta, as_vector, real_array, rls_step
from .summed_regression import (
    DOUBLE_ANCHOR_WINDOW,
    augment_covariance,
    double_step,
    initial_sums,
    integral_step,
    offset_variances,
)

__all__ = ["RLSModel", "ModelEstimator"]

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



_SQRT2 = float(np.sqrt(2.0))
"""The default ``rate_noise_ratio``: the rate of an encoder differenced over dt."""


class ModelEstimator:
    """Physical parameters of N plants from measured states, by RLS.

    Wraps :class:`BatchRLS` with a model's regression
    (``model.rls_regression``), parametrisation (``model.params_to_rls``)
    and post-processing (``model.rls_to_params`` with clipping).  Feed it
    the measured state and the torque applied over the last sample.

    Three forms of the same regression (``regression=``; the summed ones in
    :mod:`ferl_ctrl.summed_regression`):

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

    Change isolation (``change_isolation=True``, needs change detection;
    :class:`~ferl_ctrl.change_isolation.ChangeIsolation`).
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
        :func:`ferl_ctrl.experiments.rls_settle.choose_default_estimator`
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
        self._c_vars = offset_variances(regression, self.rate_noise_ratio)
        if self._c_vars:
            k = len(self._c_vars)
            th0 = np.concatenate([np.broadcast_to(theta0, (n_batch, n)) if theta0.ndim == 2
                                  else np.broadcast_to(theta0, (int(n_batch), n)),
                                  np.zeros((int(n_batch), k))], axis=1) \
                if isinstance(n_batch, numbers.Integral) else theta0
            P0 = augment_covariance(P0, n, "P0", self._c_vars)
            if det is not None and det.P_reset is not None:
                det = ChangeDetection(**{**asdict(det), "P_reset": augment_covariance(
                    det.P_reset, n, "P_reset", self._c_vars)})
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
        self._isolation = ChangeIsolation(model, self.param_names, n, param_bounds,
                                          self.isolation_threshold) \
            if change_isolation else None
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
        st.update(initial_sums(self.regression, N, self.n_model))
        if self._isolation is not None:
            st.update(self._isolation.initial_state(st["theta"][:, :self.n_model]))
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
            new = double_step(st, x_prev, x, u_prev, started, self.model, self.rls,
                              self._c_vars, self.dt, self.u_max, self.dead_zone,
                              self.anchor_window)
        else:
            with np.errstate(invalid="ignore"):
                phi, y = self.model.rls_regression(x_prev, x, u_prev, self.dt,
                                                   u_max=self.u_max)
            phi = np.array(np.broadcast_to(np.atleast_2d(phi), (N, n)))
            y = np.array(np.broadcast_to(np.atleast_1d(y), (N,)))
            ok = np.all(np.isfinite(phi), axis=1) & np.isfinite(y)
            dead = np.all(np.abs(np.nan_to_num(phi)) <= self.dead_zone, axis=1)
            if self.regression == "integral":
                new = integral_step(st, phi, y, ok, dead, started, self.rls)
            else:
                new = rls_step(st, phi, y, self.rls, dead=dead, active=started)
        if self._isolation is not None:
            self._isolation.isolate(st, new, self.rls.detector.noise_floor)
        new["x_prev"], new["started"] = x, np.ones(N)
        return new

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


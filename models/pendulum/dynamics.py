"""The paper's inverted pendulum with time-varying mass and length.

.. math::

    \\dot\\theta = \\omega, \\qquad
    \\dot\\omega = \\frac{g}{l} \\sin\\theta + \\frac{\\operatorname{sat}(u)}{m l^2}

with :math:`\\theta = 0` upright, torque saturated at ``u_max`` and
:math:`g = 9.81`.  The angle is wrapped where it is observed: the outputs of
``plant.to_iosys()`` and the states reported by ``plant.step`` and
``ferl_ctrl.rollout`` (what an encoder reads) lie in [-pi, pi]; the state
update itself is not wrapped, so hanging (theta = pi) and upright (theta = 0)
are equilibria of both ``to_iosys(dt=0)`` and ``to_iosys(dt>0)``.  The paper
simulates at 50 N m and trains at 30 N m; the default parameter space is
l in [6, 8] m, m in [0.5, 2.5] kg and the nominal plant is m = 1 kg, l = 9.81 m.

Examples
--------
>>> from ferl_ctrl.models import pendulum
>>> plant = pendulum.plant(u_max=50.0)
>>> plant.state_names, plant.input_names, plant.param_names
(('theta', 'omega'), ('u',), ('l', 'm'))
>>> plant.linearize([0.0, 0.0], [0.0], {"l": 9.81, "m": 1.0}).A
array([[0., 1.],
       [1., 0.]])
"""

import casadi as ca
import numpy as np

from ferl_ctrl.angles import wrap_angle
from ferl_ctrl.checks import no_extra_kwargs, positive
from ferl_ctrl.estimator import RLSModel
from ferl_ctrl.exceptions import FerlDimension, FerlValueError
from ferl_ctrl.params import ParameterSpace
from ferl_ctrl.plant import Plant

__all__ = [
    "G",
    "NOMINAL",
    "U_MAX_SIM",
    "U_MAX_TRAIN",
    "DT",
    "default_space",
    "plant",
    "swingup_task",
    "wrap",
    "near_upright",
    "UprightRegion",
    "UPRIGHT_ANGLE",
    "params_to_rls",
    "rls_regression",
    "rls_to_params",
    "rls_angle_regression",
    "RLS_DEAD_ZONE",
    "RLS_MODEL",
]

G = 9.81
"""Gravitational acceleration used by the paper (m/s^2)."""
NOMINAL = {"l": 9.81, "m": 1.0}
"""The nominal plant (the paper's Matlab pendulum: g/l = 1)."""
U_MAX_SIM = 50.0
"""Torque limit of the paper's simulations (N m)."""
U_MAX_TRAIN = 30.0
"""Torque limit of the paper's training runs (N m)."""
DT = 0.05
"""Agent sample time of the paper (s); 400 steps make a 20 s episode."""
RLS_DEAD_ZONE = (0.05, 0.01)
"""The RLS hook's dead zone of the regressor ``(u, sin theta)``: samples with
``|u| <= 0.05`` N m and ``|sin theta| <= 0.01`` carry no information
(:class:`ferl_ctrl.ModelEstimator` reads it as its default ``dead_zone``)."""


def default_space():
    """The paper's test box, l in [6, 8] m and m in [0.5, 2.5] kg.

    Examples
    --------
    >>> default_space()
    ParameterSpace(l=(6, 8), m=(0.5, 2.5))
    """
    return ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


UPRIGHT_ANGLE = 0.6
"""Half-width (rad) of the default region of :func:`ferl_ctrl.models.pendulum.near_upright`:
the states where a switched ensemble blends its policies (chosen on the selection plants;
see the deviations page)."""


class UprightRegion:
    """States within ``angle`` of upright, ``|wrap(theta)| <= angle``.

    The ``region`` of a switched :class:`~ferl_ctrl.FuzzyEnsemble`; made by
    :func:`ferl_ctrl.models.pendulum.near_upright`.  A small class rather than a closure so
    that it pickles (process executors) and prints.

    Parameters
    ----------
    angle : float, optional
        Half-width in rad, in (0, pi].

    Examples
    --------
    >>> import numpy as np
    >>> region = UprightRegion(0.5)
    >>> region, region(np.array([[0.2, 0.0], [3.0, 0.0], [2 * np.pi - 0.1, 1.0]]))
    (near_upright(0.5), array([ True, False,  True]))
    """

    def __init__(self, angle=UPRIGHT_ANGLE):
        self.angle = positive(angle, "angle")
        if self.angle > np.pi:
            raise FerlValueError(f"angle is a half-width in (0, pi] rad, got {angle!r}")

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] < 1:
            raise FerlDimension(f"states must have shape (N, n_x) with theta first, got "
                                f"{x.shape}")
        return np.abs(wrap(x[:, 0])) <= self.angle

    def __repr__(self):
        return f"near_upright({self.angle!r})"


def near_upright(angle=UPRIGHT_ANGLE):
    """The region ``|wrap(theta)| <= angle`` of the pendulum's states.

    Parameters
    ----------
    angle : float, optional
        Half-width in rad, in (0, pi] (default
        :data:`~ferl_ctrl.models.pendulum.dynamics.UPRIGHT_ANGLE`).

    Returns
    -------
    UprightRegion
        ``region(x) -> (N,) bool`` for states ``x`` (N, 2) = (theta, omega).

    Examples
    --------
    >>> r = near_upright(0.6)
    >>> r(np.array([[0.1, 0.0], [np.pi, 0.0], [2 * np.pi - 0.2, 5.0]]))
    array([ True, False,  True])
    """
    return UprightRegion(angle)


def wrap(theta):
    """Wrap angles to [-pi, pi).

    Examples
    --------
    >>> float(wrap(3 * np.pi / 2))
    -1.5707963267948966
    """
    return wrap_angle(theta)


def plant(u_max=U_MAX_SIM, dt=DT, substeps=2, g=G, **kwargs):
    """Build the pendulum :class:`ferl_ctrl.Plant`.

    Parameters
    ----------
    u_max : float, optional
        Torque saturation (N m); 50 (simulation) by default, 30 for training.
    dt : float, optional
        Sample time of the discrete step (s).
    substeps : int, optional
        RK4 substeps per sample.
    g : float, optional
        Gravitational acceleration (m/s^2).

    Returns
    -------
    ferl_ctrl.Plant
        States ``theta, omega``; input ``u``; parameters ``l, m``.

    Examples
    --------
    >>> p = plant(u_max=30.0)
    >>> p.step([np.pi, 0.0], [0.0], {"l": 7.0, "m": 1.0}).round(6)
    array([-3.141593,  0.      ])
    >>> p.step([np.pi, 0.0], [0.0], {"l": 7.0, "m": 1.0}, wrap=False).round(6)
    array([3.141593, 0.      ])
    >>> p.constants["g"]
    9.81
    """
    no_extra_kwargs(kwargs, "pendulum.plant")
    u_max = positive(u_max, "u_max")
    g = positive(g, "g")
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    p = ca.SX.sym("p", 2)
    theta, omega = x[0], x[1]
    l, m = p[0], p[1]
    torque = ca.fmin(ca.fmax(u[0], -u_max), u_max)
    xdot = ca.vertcat(omega, g / l * ca.sin(theta) + torque / (m * l**2))
    return Plant(
        "pendulum", x, u, p, xdot,
        state_names=("theta", "omega"), input_names=("u",), param_names=("l", "m"),
        default_params=NOMINAL, default_space=default_space(), dt=dt, substeps=substeps,
        wrap_states=("theta",), input_bounds=(-u_max, u_max),
        description=f"inverted pendulum, theta = 0 upright, |u| <= {u_max:g} N m",
        constants={"g": g},
    )


def swingup_task(u_max=U_MAX_TRAIN, steps=400, observation="pendulum_cos_sin", dt=DT,
                 success_tol=0.1, success_time=5.0, **kwargs):
    """The paper's swing-up training task (start hanging, 20 s episodes).

    Reward :math:`r = -(\\theta^2 + 0.1\\dot\\theta^2 + 0.0001 u_{t-1}^2)`,
    start :math:`\\theta = \\pi, \\dot\\theta = 0`; success when
    :math:`|\\theta| \\le` ``success_tol`` over the last ``success_time`` seconds.

    Parameters
    ----------
    u_max : float, optional
        Torque limit (N m); the paper trains at 30.
    steps : int, optional
        Steps per episode (400 = 20 s at 0.05 s).
    observation : {"pendulum_cos_sin", "pendulum_wrap"}, optional
        What the policy sees: ``[cos θ, sin θ, θ̇]`` or ``[wrap(θ), θ̇]``.
    dt : float, optional
        Agent sample time (s).
    success_tol : float, optional
        Angle bound of the success test (rad).
    success_time : float, optional
        Final window of the success test (s).

    Returns
    -------
    ferl_ctrl.rl.Task

    Examples
    --------
    >>> task = swingup_task()
    >>> task.steps, task.observation, float(task.u_max[0])
    (400, 'pendulum_cos_sin', 30.0)
    """
    from ferl_ctrl.rl.task import Task

    no_extra_kwargs(kwargs, "pendulum.swingup_task")
    u_max = positive(u_max, "u_max")
    window = int(round(positive(success_time, "success_time") / positive(dt, "dt")))
    factory = (swingup_task,
               {"u_max": u_max, "steps": steps, "observation": observation, "dt": dt,
                "success_tol": success_tol, "success_time": success_time})
    return Task(name="pendulum-swingup", plant=plant(u_max=u_max, dt=dt),
                x0=np.array([np.pi, 0.0]), steps=steps, observation=observation,
                state_cost=np.array([1.0, 0.1]), input_cost=np.array([1e-4]),
                success_tol=positive(success_tol, "success_tol"), success_window=window,
                factory=factory)


# ---------------------------------------------------------------- online identification
def _rls_pair(params):
    """(l, m) arrays from a dict or an (.., 2) array in ``("l", "m")`` order."""
    from ferl_ctrl.checks import _show
    from ferl_ctrl.exceptions import FerlDimension, FerlValueError

    if isinstance(params, dict):
        unknown = sorted(set(params) - {"l", "m"})
        if unknown or not {"l", "m"} <= set(params):
            raise FerlDimension(
                f"pendulum parameters must be a dict with keys 'l' and 'm', got keys "
                f"{sorted(params)}"
            )
        l, m = np.asarray(params["l"], float), np.asarray(params["m"], float)
    else:
        arr = np.asarray(params, float)
        if arr.shape[-1:] != (2,):
            raise FerlDimension(
                f"pendulum parameters as an array must have shape (2,) or (N, 2) in "
                f"('l', 'm') order, got shape {arr.shape}"
            )
        l, m = arr[..., 0], arr[..., 1]
    if not (np.all(np.isfinite(l)) and np.all(np.isfinite(m))) or np.any(l <= 0) \
            or np.any(m <= 0):
        raise FerlValueError(
            f"pendulum l and m must be finite and > 0, got l={_show(l)}, m={_show(m)}"
        )
    return np.broadcast_arrays(l, m)


def params_to_rls(params, g=G):
    """Physical (l, m) to the RLS parameter vector psi'.

    .. math::

        \\psi' = \\left[\\frac{1}{m l^2},\\; \\frac{g}{l}\\right]

    Parameters
    ----------
    params : dict or array_like
        ``{"l": .., "m": ..}`` (scalars or (N,) arrays) or an array (2,) /
        (N, 2) in ``("l", "m")`` order.
    g : float, optional
        Gravitational acceleration.

    Returns
    -------
    ndarray, shape (2,) or (N, 2)

    Examples
    --------
    >>> params_to_rls({"l": 7.0, "m": 2.0}).round(6)
    array([0.010204, 1.401429])
    """
    l, m = _rls_pair(params)
    return np.stack([1.0 / (m * l**2), positive(g, "g") / l], axis=-1)


def rls_regression(x_prev, x, u_prev, dt, scheme="average", u_max=None, g=G):
    """One RLS regression sample from two measured states.

    The paper's linear regression of the pendulum is

    .. math::

        y = \\ddot\\theta = \\varphi^T \\psi', \\qquad
        \\varphi = [u,\\; \\sin\\theta], \\quad \\psi' = [1/(m l^2),\\; g/l].

    ``y`` is the finite difference of the measured rate over one sample,
    :math:`y_k = (\\omega_k - \\omega_{k-1}) / dt`, which is the *mean* of
    :math:`\\ddot\\theta` over the interval.  Under zero-order hold the torque
    term is then exact (``u_prev`` is constant over the interval); the
    gravity term needs the mean of :math:`\\sin\\theta`, approximated by

    * ``"average"`` (default): the mean of :math:`\\sin\\theta` over the
      interval for a quadratic :math:`\\theta(t)` through both samples with
      curvature :math:`\\ddot\\theta \\approx y`,

      .. math::

          \\overline{\\sin\\theta} \\approx \\sin\\bar\\theta\\,
          \\operatorname{sinc}\\!\\left(\\frac{\\Delta\\theta}{2}\\right)
          - \\cos\\bar\\theta\\, \\frac{y\\,dt^2}{12}, \\quad
          \\bar\\theta = \\theta_{k-1} + \\frac{\\Delta\\theta}{2}, \\;
          \\Delta\\theta = \\operatorname{wrap}(\\theta_k - \\theta_{k-1}),

      bias :math:`O(dt^3)` (residual < 1e-6 rad/s^2 on a 50 N m swing at
      dt = 0.05 s, the plant's own RK4 error);
    * ``"midpoint"``: :math:`\\sin\\bar\\theta`, bias :math:`O(dt^2)`:
      relative error of the gravity term about :math:`(\\omega\\,dt)^2/24 +
      |\\ddot\\theta|\\,dt^2/8` (0.02 % on l in that swing);
    * ``"start"``: :math:`\\sin\\theta_{k-1}`, bias :math:`O(dt)`: about
      :math:`\\tfrac{dt}{2}\\,\\omega\\cos\\theta` in the regressor (1.7 % on
      the mass in that swing).

    Parameters
    ----------
    x_prev, x : array_like, (2,) or (N, 2)
        Measured ``[theta, omega]`` at samples k-1 and k (theta may be
        wrapped; the difference is unwrapped).
    u_prev : array_like, scalar, (1,), (N,) or (N, 1)
        Torque applied over the interval (held).
    dt : float
        Sample time (s).
    scheme : {"average", "midpoint", "start"}, optional
        How the mean of :math:`\\sin\\theta` over the interval is formed.
    u_max : float, optional
        If given, ``u_prev`` is saturated to +-u_max first (pass the plant's
        limit when ``u_prev`` is the controller's request, not the applied
        torque).
    g : float, optional
        Unused by the regression; accepted for symmetry with
        :func:`params_to_rls`.

    Returns
    -------
    phi : ndarray, shape (2,) or (N, 2)
    y : float or ndarray (N,)
        NaN in a measurement gives NaN in ``phi``/``y`` (the estimator skips
        and counts such samples).

    Examples
    --------
    >>> p = plant()
    >>> x0, u0 = np.array([1.0, 0.5]), np.array([10.0])
    >>> x1 = p.step(x0, u0, {"l": 7.0, "m": 2.0})
    >>> phi, y = rls_regression(x0, x1, u0, 0.05)
    >>> theta = params_to_rls({"l": 7.0, "m": 2.0})
    >>> bool(abs(phi @ theta - y) < 1e-6 * abs(y))
    True
    """
    from ferl_ctrl.checks import _show, choice
    from ferl_ctrl.exceptions import FerlDimension, FerlValueError

    dt = positive(dt, "dt")
    choice(scheme, "scheme", {"average", "midpoint", "start"})
    xp, xk = np.asarray(x_prev, float), np.asarray(x, float)
    single = xp.ndim == 1 and xk.ndim == 1
    xp, xk = np.atleast_2d(xp), np.atleast_2d(xk)
    if xp.shape[-1] != 2 or xk.shape[-1] != 2 or xp.ndim != 2 or xk.ndim != 2:
        raise FerlDimension(
            f"x_prev and x must have shape (2,) or (N, 2) ([theta, omega]), got "
            f"{np.shape(x_prev)} and {np.shape(x)}"
        )
    n = max(xp.shape[0], xk.shape[0])
    u = np.asarray(u_prev, float).reshape(-1)
    if u.shape[0] not in (1, n) or (xp.shape[0] not in (1, n)) or (xk.shape[0] not in (1, n)):
        raise FerlDimension(
            f"u_prev has {u.shape[0]} values and the states {xp.shape[0]} and {xk.shape[0]} "
            f"rows; expected 1 or N of each"
        )
    if u_max is not None:
        u_max = positive(u_max, "u_max")
        u = np.clip(u, -u_max, u_max)
    elif np.any(np.isinf(u)):
        raise FerlValueError(f"u_prev must not be infinite, got {_show(u)}")
    dtheta = wrap_angle(xk[:, 0] - xp[:, 0])
    y = (xk[:, 1] - xp[:, 1]) / dt
    if scheme == "start":
        s = np.sin(xp[:, 0])
    else:
        mid = xp[:, 0] + 0.5 * dtheta
        s = np.sin(mid)
        if scheme == "average":
            s = s * np.sinc(dtheta / (2 * np.pi)) - np.cos(mid) * y * dt**2 / 12
    phi = np.stack(np.broadcast_arrays(u, s), axis=-1)
    y = np.broadcast_to(y, (phi.shape[0],)).copy()
    return (phi[0], float(y[0])) if single else (phi, y)


_GAUSS3 = (np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)]), np.array([5.0, 8.0, 5.0]) / 9.0)
"""Three-point Gauss-Legendre nodes and weights on [-1, 1]."""


def rls_angle_regression(x_prev, x, u_prev, dt, u_max=None, g=G):
    """Both per-sample regressions of the pendulum: the rate and the angle.

    For the sample :math:`[t_{k-1}, t_k]` under zero-order hold,

    .. math::

        \\frac{\\omega_k - \\omega_{k-1}}{dt} = \\varphi_k^T\\psi', \\qquad
        \\frac{\\theta_k - \\theta_{k-1}}{dt^2} = \\frac{\\omega_{k-1}}{dt}
        + \\tilde\\varphi_k^T\\psi',

    with :math:`\\varphi_k` the mean of :math:`[u, \\sin\\theta]` over the
    sample (:func:`rls_regression`, ``scheme="average"``) and
    :math:`\\tilde\\varphi_k = \\frac{1}{dt^2}\\int_0^{dt} (dt - \\tau)
    [u, \\sin\\theta(t_{k-1} + \\tau)]\\,d\\tau = [u/2,\\; \\tilde s_k]`,
    the weighted mean that Taylor's formula with integral remainder gives.
    :math:`\\tilde s_k` is the three-point Gauss-Legendre quadrature of that
    integral for the quadratic :math:`\\theta(\\tau)` through both samples
    with curvature :math:`y_k = (\\omega_k - \\omega_{k-1})/dt` (the same
    model of the sample as ``"average"``).  :class:`ferl_ctrl.ModelEstimator`
    sums these twice (``regression="double"``), so the measured angle enters
    the regression and the rate only at the anchor sample.

    Parameters
    ----------
    x_prev, x : array_like, (2,) or (N, 2)
        Measured ``[theta, omega]`` at samples k-1 and k.
    u_prev : array_like
        Torque held over the sample (as in :func:`rls_regression`).
    dt : float
        Sample time (s).
    u_max : float, optional
        Saturate ``u_prev`` first.
    g : float, optional
        Unused (symmetry with :func:`params_to_rls`).

    Returns
    -------
    phi : ndarray, (N, 2)
        Mean regressor of the rate equation.
    y : ndarray, (N,)
        :math:`(\\omega_k - \\omega_{k-1})/dt`.
    phi_w : ndarray, (N, 2)
        Weighted regressor :math:`\\tilde\\varphi_k` of the angle equation.
    dq : ndarray, (N,)
        Unwrapped angle increment :math:`\\theta_k - \\theta_{k-1}`.
    rate_prev : ndarray, (N,)
        :math:`\\omega_{k-1}`.

    Examples
    --------
    >>> p = plant()
    >>> x0, u0 = np.array([1.0, 0.5]), np.array([10.0])
    >>> x1 = p.step(x0, u0, {"l": 7.0, "m": 2.0})
    >>> phi, y, phi_w, dq, w0 = rls_angle_regression(x0, x1, u0, 0.05)
    >>> psi = params_to_rls({"l": 7.0, "m": 2.0})
    >>> lhs, rhs = dq[0] / 0.05**2, w0[0] / 0.05 + phi_w[0] @ psi
    >>> bool(abs(lhs - rhs) < 1e-6 * abs(lhs))
    True
    """
    phi, y = rls_regression(np.atleast_2d(np.asarray(x_prev, float)),
                            np.atleast_2d(np.asarray(x, float)), u_prev, dt, u_max=u_max)
    xp = np.broadcast_to(np.atleast_2d(np.asarray(x_prev, float)), (phi.shape[0], 2))
    xk = np.broadcast_to(np.atleast_2d(np.asarray(x, float)), (phi.shape[0], 2))
    dq = wrap_angle(xk[:, 0] - xp[:, 0])
    nodes, weights = _GAUSS3
    xi = 0.5 * (1.0 + nodes)                               # (3,) on [0, 1]
    curv = 0.5 * y[:, None] * dt**2                        # quadratic through both samples
    th = xp[:, :1] + dq[:, None] * xi + curv * xi * (xi - 1.0)
    s_w = np.sin(th) @ (0.5 * weights * (1.0 - xi))        # (1/dt^2) int (dt - tau) sin
    phi_w = np.stack([0.5 * phi[:, 0], s_w], axis=-1)
    return phi, y, phi_w, dq, xp[:, 1].copy()


def rls_to_params(theta, g=G, bounds=None):
    """RLS parameter vector psi' back to physical (l, m).

    .. math::

        l = g / \\psi'_2, \\qquad m = 1 / (\\psi'_1 l^2)

    Parameters
    ----------
    theta : array_like, (2,) or (N, 2)
        ``[1/(m l^2), g/l]``.
    g : float, optional
        Gravitational acceleration.
    bounds : dict, optional
        ``{"l": (lo, hi), "m": (lo, hi)}``: clip the physical estimates (a
        non-positive psi' component then maps to the bound it tends to).
        Without bounds a non-positive or non-finite psi' raises.

    Returns
    -------
    dict
        ``{"l": .., "m": ..}``, floats or (N,) arrays.

    Raises
    ------
    FerlValueError
        A component of ``theta`` is <= 0 or not finite and no ``bounds``.

    Examples
    --------
    >>> est = rls_to_params(params_to_rls({"l": 8.0, "m": 3.0}))
    >>> round(est["l"], 12), round(est["m"], 12)
    (8.0, 3.0)
    >>> rls_to_params([-1.0, 1.0], bounds={"l": (3, 16), "m": (0.25, 5)})["m"]
    5.0
    """
    from ferl_ctrl.checks import _show
    from ferl_ctrl.exceptions import FerlDimension, FerlValueError

    g = positive(g, "g")
    th = np.asarray(theta, float)
    if th.shape[-1:] != (2,) or th.ndim > 2:
        raise FerlDimension(f"theta must have shape (2,) or (N, 2), got {th.shape}")
    a, b = th[..., 0], th[..., 1]
    if bounds is None:
        if not np.all(np.isfinite(th)) or np.any(th <= 0):
            raise FerlValueError(
                f"psi' = [1/(m l^2), g/l] must be finite and > 0 to give physical "
                f"parameters, got {_show(th)}; pass bounds=... to clip instead"
            )
        l = g / b
        m = 1.0 / (a * l**2)
    else:
        try:
            (l_lo, l_hi), (m_lo, m_hi) = bounds["l"], bounds["m"]
        except (KeyError, TypeError, ValueError) as err:
            raise FerlDimension(
                f"bounds must be {{'l': (lo, hi), 'm': (lo, hi)}}, got {bounds!r}"
            ) from err
        if not 0 < l_lo <= l_hi or not 0 < m_lo <= m_hi:
            raise FerlValueError(f"bounds must satisfy 0 < lo <= hi, got {bounds!r}")
        with np.errstate(divide="ignore", invalid="ignore"):
            l = np.where(b > 0, g / np.where(b > 0, b, 1.0), l_hi)
            l = np.clip(np.nan_to_num(l, nan=l_hi, posinf=l_hi), l_lo, l_hi)
            m = np.where(a > 0, 1.0 / (np.where(a > 0, a, 1.0) * l**2), m_hi)
            m = np.clip(np.nan_to_num(m, nan=m_hi, posinf=m_hi), m_lo, m_hi)
    if np.ndim(l) == 0:
        return {"l": float(l), "m": float(m)}
    return {"l": l, "m": m}


RLS_MODEL = RLSModel(name="pendulum", params_to_rls=params_to_rls,
                     rls_regression=rls_regression, rls_to_params=rls_to_params,
                     rls_angle_regression=rls_angle_regression, dead_zone=RLS_DEAD_ZONE,
                     default_space=default_space)
"""The pendulum's hooks for :class:`ferl_ctrl.ModelEstimator` (the adaptive observer)."""

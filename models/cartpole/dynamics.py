"""The cart-pole: a pole on a force-driven cart, with uncertain masses and length.

The pole is a point mass ``m`` at distance ``l`` from a frictionless pivot on
a cart of mass ``M``; the horizontal force ``F`` on the cart is saturated at
``F_max``.  With the angle :math:`\\theta` measured from upright (positive
when the pole leans towards positive ``pos``) the Lagrange equations

.. math::

    (M + m)\\,\\ddot x + m l \\cos\\theta\\,\\ddot\\theta
        - m l \\dot\\theta^2 \\sin\\theta = \\operatorname{sat}(F), \\qquad
    \\cos\\theta\\,\\ddot x + l\\,\\ddot\\theta - g \\sin\\theta = 0

solved for the accelerations give

.. math::

    \\ddot x = \\frac{F + m \\sin\\theta\\,(l\\dot\\theta^2 - g\\cos\\theta)}
                    {M + m \\sin^2\\theta}, \\qquad
    \\ddot\\theta = \\frac{(M + m)\\, g \\sin\\theta - \\cos\\theta\\,
                    (F + m l \\dot\\theta^2 \\sin\\theta)}{l\\,(M + m \\sin^2\\theta)}.

The cart runs on a track of half-length ``rail`` (2.4 m) with soft end stops,
a spring-damper :math:`-k\\,d - c\\,\\dot x\\,[d \\ne 0]` on the cart where
:math:`d = \\operatorname{sign}(x)\\max(0, |x| - \\text{rail})` (k = 400 N/m,
c = 20 N s/m), added to ``F``: it keeps a cart pushed away bounded, so every
episode's cost stays bounded; inside the track the model is the textbook one.
States ``pos, vel, theta, omega`` (m, m/s, rad, rad/s), input ``F`` (N),
parameters ``M, m, l`` (kg, kg, m); ``theta`` is wrapped where it is
observed, never in the state update.  Upright is an equilibrium for every
parameter, with the linearisation

.. math::

    A = \\begin{bmatrix} 0 & 1 & 0 & 0 \\\\ 0 & 0 & -m g / M & 0 \\\\
                         0 & 0 & 0 & 1 \\\\ 0 & 0 & (M + m) g / (M l) & 0 \\end{bmatrix},
    \\qquad
    B = \\begin{bmatrix} 0 \\\\ 1 / M \\\\ 0 \\\\ -1 / (M l) \\end{bmatrix}.

Examples
--------
>>> import numpy as np
>>> from ferl_ctrl.models import cartpole
>>> p = cartpole.plant()
>>> p.state_names, p.input_names, p.param_names
(('pos', 'vel', 'theta', 'omega'), ('F',), ('M', 'm', 'l'))
>>> p.linearize(np.zeros(4), [0.0], {"M": 1.0, "m": 0.1, "l": 0.5}).B.ravel().tolist()
[0.0, 1.0, 0.0, -2.0]
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ferl_ctrl.angles import wrap_angle
from ferl_ctrl.checks import no_extra_kwargs, positive, positive_int
from ferl_ctrl.params import ParameterSpace
from ferl_ctrl.plant import Plant
from ferl_ctrl.rl.task import Task

__all__ = ["G", "NOMINAL", "F_MAX", "DT", "STEPS", "THETA0", "SUCCESS_TOL", "SUCCESS_TIME",
           "POS_TOL", "RAIL", "STOP_STIFFNESS", "STOP_DAMPING", "end_stop_force", "STATE_NAMES",
           "BalanceTask",
           "PARAM_NAMES", "BOX", "default_space", "plant", "task", "accelerations",
           "upright_linearization"]

G = 9.81
"""Gravitational acceleration (m/s^2)."""
STATE_NAMES = ("pos", "vel", "theta", "omega")
"""Cart position and velocity, pole angle from upright and its rate."""
PARAM_NAMES = ("M", "m", "l")
"""Cart mass, pole (tip) mass, pole length."""
BOX = {"M": (0.5, 2.0), "m": (0.05, 0.5), "l": (0.3, 1.0)}
"""The uncertain box: cart 0.5-2 kg, pole 0.05-0.5 kg, pole 0.3-1 m (a tenfold mass
ratio m / M from 0.025 to 1 and a pole time constant from 0.15 to 0.32 s)."""
NOMINAL = {"M": 1.0, "m": 0.2, "l": 0.6}
"""A plant inside the box, the default parameters."""
F_MAX = 15.0
"""Force limit on the cart (N)."""
DT = 0.05
"""Agent sample time (s)."""
STEPS = 200
"""Samples per episode (10 s)."""
THETA0 = 0.3
"""Start angles are drawn uniformly from [-THETA0, THETA0] rad, the cart at rest at 0."""
SUCCESS_TOL = 0.1
"""Success: ``|theta| <= 0.1`` rad ..."""
POS_TOL = 0.5
"""... and ``|pos| <= 0.5`` m (the cart near the middle of its +-2.4 m track) ..."""
SUCCESS_TIME = 2.0
"""... over the final 2 s of the episode."""
RAIL = 2.4
"""Half-length of the track (m); beyond it the end stops act."""
STOP_STIFFNESS = 400.0
"""Spring constant of the end stops (N/m)."""
STOP_DAMPING = 20.0
"""Damping of the end stops (N s/m)."""


def default_space():
    """The cart-pole's uncertain box :data:`BOX` as a :class:`~ferl_ctrl.ParameterSpace`.

    Examples
    --------
    >>> default_space()
    ParameterSpace(M=(0.5, 2), m=(0.05, 0.5), l=(0.3, 1))
    """
    return ParameterSpace(**BOX)


def accelerations(theta, omega, F, M, m, l, g=G, lib=np):
    """Cart and pole accelerations :math:`(\\ddot x, \\ddot\\theta)` of the cart-pole.

    The one formula of the model: :func:`plant` calls it on CasADi symbols
    (``lib=casadi``), and it evaluates on NumPy arrays as well.

    Parameters
    ----------
    theta, omega : array_like or casadi.SX
        Pole angle from upright (rad) and rate (rad/s).
    F : array_like or casadi.SX
        Force on the cart (N), already saturated.
    M, m, l : array_like or casadi.SX
        Cart mass, pole mass, pole length.
    g : float, optional
    lib : module, optional
        ``numpy`` or ``casadi`` (for ``sin`` and ``cos``).

    Returns
    -------
    (xddot, thetaddot)

    Examples
    --------
    >>> [round(float(a), 4) for a in accelerations(0.1, 0.0, 0.0, 1.0, 0.1, 0.5)]
    [-0.0974, 2.1525]
    """
    s, c = lib.sin(theta), lib.cos(theta)
    den = M + m * s**2
    xdd = (F + m * s * (l * omega**2 - g * c)) / den
    thdd = ((M + m) * g * s - c * (F + m * l * omega**2 * s)) / (l * den)
    return xdd, thdd


def end_stop_force(pos, vel, rail=RAIL, lib=np):
    """Force of the track's end stops on the cart (N): zero on the track ``|pos| <= rail``.

    Examples
    --------
    >>> bool(end_stop_force(0.5, 3.0) == 0), round(float(end_stop_force(2.5, 1.0)), 6)
    (True, -60.0)
    """
    over = lib.fmax(pos - rail, 0) + lib.fmin(pos + rail, 0)
    beyond = lib.fmax(lib.fabs(pos) - rail, 0) > 0
    return -STOP_STIFFNESS * over - STOP_DAMPING * vel * beyond


def upright_linearization(M, m, l, g=G):
    """The analytic ``(A, B)`` of the cart-pole at upright, at rest, zero force.

    Examples
    --------
    >>> A, B = upright_linearization(1.0, 0.1, 0.5)
    >>> A[3, 2].round(4), B[3, 0]
    (np.float64(21.582), np.float64(-2.0))
    """
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, 0.0, -m * g / M, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, (M + m) * g / (M * l), 0.0]])
    B = np.array([[0.0], [1.0 / M], [0.0], [-1.0 / (M * l)]])
    return A, B


def plant(F_max=F_MAX, dt=DT, substeps=2, g=G, **kwargs):
    """Build the cart-pole :class:`ferl_ctrl.Plant`.

    Parameters
    ----------
    F_max : float, optional
        Force limit (N); the applied force is ``clip(F, -F_max, F_max)``.
    dt : float, optional
        Sample time of the discrete step (s).
    substeps : int, optional
        RK4 substeps per sample.
    g : float, optional
        Gravitational acceleration (m/s^2).

    Returns
    -------
    ferl_ctrl.Plant
        States ``pos, vel, theta, omega``; input ``F``; parameters ``M, m, l``.

    Examples
    --------
    >>> p = plant()
    >>> p.step([0.0, 0.0, 0.0, 0.0], [100.0], NOMINAL).round(4)     # saturated at 15 N
    array([ 0.0188,  0.7509, -0.0314, -1.26  ])
    >>> p.u_max, p.default_space.names
    (array([15.]), ('M', 'm', 'l'))
    """
    no_extra_kwargs(kwargs, "cartpole.plant")
    F_max = positive(F_max, "F_max")
    g = positive(g, "g")
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 1)
    p = ca.SX.sym("p", 3)
    force = ca.fmin(ca.fmax(u[0], -F_max), F_max) + end_stop_force(x[0], x[1], lib=ca)
    xdd, thdd = accelerations(x[2], x[3], force, p[0], p[1], p[2], g=g, lib=ca)
    xdot = ca.vertcat(x[1], xdd, x[3], thdd)
    return Plant(
        "cartpole", x, u, p, xdot,
        state_names=STATE_NAMES, input_names=("F",), param_names=PARAM_NAMES,
        default_params=NOMINAL, default_space=default_space(), dt=dt,
        substeps=positive_int(substeps, "substeps"), wrap_states=("theta",),
        input_bounds=(-F_max, F_max),
        description=f"cart-pole, theta = 0 upright, |F| <= {F_max:g} N",
        constants={"g": g},
    )


@dataclass(eq=False)
class BalanceTask(Task):
    """The cart-pole's task: its success test has a tolerance per state.

    A :class:`~ferl_ctrl.rl.Task` whose success reads the pole angle (state
    2, wrapped) with ``success_tol`` (rad) and the cart position (state 0)
    with ``pos_tol`` (m): :meth:`final_offset` is the larger of
    :math:`|\theta|` and :math:`|x| \\cdot` ``success_tol / pos_tol`` over the
    window, in radians, so ``final_offset <= success_tol`` is both tests at
    once and every consumer of the offset (training validation, validity
    maps, evaluation) applies both.  Made by :func:`task`.

    Parameters
    ----------
    pos_tol : float
        Tolerance on the cart position (m); the other parameters are
        :class:`~ferl_ctrl.rl.Task`'s.

    Examples
    --------
    >>> import numpy as np
    >>> t = task()
    >>> s = np.zeros((3, t.steps + 1, 4))
    >>> s[1, -1, 0], s[2, -1, 2] = 0.4, 0.12       # cart 0.4 m off; pole 0.12 rad off
    >>> t.final_offset(s).round(3).tolist(), t.success(s).tolist()
    ([0.0, 0.08, 0.12], [True, True, False])
    """

    pos_tol: float = POS_TOL

    def __post_init__(self):
        super().__post_init__()
        self.pos_tol = positive(self.pos_tol, "pos_tol")

    def final_offset(self, states, window=None):
        """Largest of ``|wrap theta|`` and ``|pos| * success_tol / pos_tol`` over the window."""
        window = self.success_window if window is None else positive_int(window, "window")
        s = np.asarray(states, dtype=float)[:, -window:]
        theta = np.abs(wrap_angle(s[..., 2] - self.target[2])).max(axis=1)
        pos = np.abs(s[..., 0] - self.target[0]).max(axis=1) * (self.success_tol / self.pos_tol)
        return np.nan_to_num(np.maximum(theta, pos), nan=np.inf)


def task(F_max=F_MAX, dt=DT, steps=STEPS, theta0=THETA0, success_tol=SUCCESS_TOL,
         success_time=SUCCESS_TIME, pos_tol=POS_TOL, **kwargs):
    """The cart-pole's balance-and-recover task.

    Every episode starts with the pole tilted, ``theta`` uniform in
    ``[-theta0, theta0]`` rad, the cart at rest at ``pos = 0``; success when
    both ``|theta| <= success_tol`` (rad) and ``|pos| <= pos_tol`` (m)
    over the final ``success_time`` seconds of the ``steps``-sample episode
    (:class:`BalanceTask`).
    The reward is :math:`-(x^2 + 0.1 v^2 + \\theta^2 + 0.1\\omega^2 +
    10^{-3} F^2)`; the observation is ``[pos, vel, cos theta, sin theta,
    omega]`` (:meth:`ferl_ctrl.rl.Task.from_names`' default).

    Parameters
    ----------
    F_max : float, optional
        Force limit (N).
    dt : float, optional
        Agent sample time (s).
    steps : int, optional
        Samples per episode.
    theta0 : float, optional
        Half-width of the start angles (rad).
    success_tol : float, optional
        Angle tolerance (rad).
    success_time : float, optional
        Final window of the success test (s).
    pos_tol : float, optional
        Cart position tolerance (m).

    Returns
    -------
    BalanceTask
        Rebuilt from this function when pickled (process executors).

    Examples
    --------
    >>> t = task()
    >>> t.name, t.steps, t.success_window, t.observation, t.random_start
    ('cartpole-balance', 200, 40, 'cos_sin[2]', True)
    >>> t.x0_low.tolist(), t.x0_high.tolist()
    ([0.0, 0.0, -0.3, 0.0], [0.0, 0.0, 0.3, 0.0])
    """
    from dataclasses import fields

    no_extra_kwargs(kwargs, "cartpole.task")
    dt = positive(dt, "dt")
    theta0 = positive(theta0, "theta0")
    steps = positive_int(steps, "steps")
    window = int(round(positive(success_time, "success_time") / dt))
    kw = {"F_max": float(F_max), "dt": dt, "steps": steps, "theta0": theta0,
          "success_tol": float(success_tol), "success_time": float(success_time),
          "pos_tol": float(pos_tol)}
    t = Task.from_names(plant(F_max=F_max, dt=dt), ["theta", "pos"], tol=success_tol,
                        window=window, steps=steps, start={"theta": (-theta0, theta0)},
                        state_cost={"pos": 1.0, "vel": 0.1, "theta": 1.0, "omega": 0.1},
                        input_cost=1e-3, name="cartpole-balance")
    base = {f.name: getattr(t, f.name) for f in fields(Task)}
    return BalanceTask(**{**base, "factory": (task, kw)}, pos_tol=pos_tol)

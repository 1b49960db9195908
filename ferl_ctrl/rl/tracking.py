"""Tracking tasks: the reference inside the plant, time-invariant.

The trainer (:mod:`ferl_ctrl.rl.ddpg`) sees a time-invariant Markov problem:
``x -> observe(x) -> u -> x'`` with a reward of ``(x', u)``.  A tracking
problem is made time-invariant by *augmenting* the plant's CasADi model with
the states of a reference generator (and a clock, for time-scheduled
disturbances), so the reference is part of the state, enters the observation
and is advanced by the same generated RK4 step as the physics:

.. math::

    \\dot r = v_r, \\qquad \\dot v_r = -\\Omega^2 (r - c), \\qquad \\dot t = 1,
    \\qquad r_i(t) = c_i + A_i \\sin(\\omega_i t + \\varphi_i)

(:class:`HarmonicReference`: one harmonic oscillator per axis, a Lissajous
curve; exact under RK4 to the integrator's error).  :func:`augment_plant`
builds the augmented :class:`ferl_ctrl.Plant`; :class:`TrackingTask` is a
:class:`ferl_ctrl.rl.Task` whose reward and success test are written on the
tracking error :math:`e_p = p - r`, :math:`e_v = \\dot p - v_r`:

.. math::

    r_t = -\\big(w_p\\, \\rho(\\lVert e_p \\rVert^2) + w_v\\, \\rho(\\lVert e_v \\rVert^2)
        + x_t^\\top Q x_t + u_{t-1}^\\top R\\, u_{t-1}\\big), \\qquad
    \\rho(s) = \\frac{s}{1 + s / c^2}

(:math:`\\rho(s) = s` without an ``error_scale`` :math:`c`), and success
means a 3-D tracking RMSE at most ``success_tol`` over the last
``success_window`` samples.  :func:`tracking_observation` builds the
observation ``[e_p, e_v, v_r, extra states]`` (NumPy and torch), which is
translation invariant: the policy sees where the reference is relative to the
vehicle and how fast it moves, not the absolute position or the clock.

Examples
--------
>>> import numpy as np
>>> ref = HarmonicReference(center=(0, 0, 1), amplitude=(0.5, 0, 0), omega=(1.0, 0, 0))
>>> ref.position(np.pi / 2).round(6).tolist(), ref.initial_state().tolist()
([0.5, 0.0, 1.0], [0.0, 0.0, 1.0, 0.5, 0.0, 0.0])
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..checks import _show, choice, finite_array, positive
from ..exceptions import FerlDimension, FerlValueError
from ..plant import Plant
from .task import Task

__all__ = [
    "REFERENCE_STATE_NAMES",
    "HarmonicReference",
    "augment_plant",
    "tracking_observation",
    "TrackingTask",
]

REFERENCE_STATE_NAMES = ("x_ref", "y_ref", "z_ref", "vx_ref", "vy_ref", "vz_ref", "t")
"""Names of the states :func:`augment_plant` appends (reference, its rate, clock)."""


def _vec3(value, name, nonneg=False):
    arr = finite_array(value, name).reshape(-1)
    if arr.shape != (3,):
        raise FerlDimension(f"{name} must have 3 entries (x, y, z), got {_show(value)}")
    if nonneg and np.any(arr < 0):
        raise FerlValueError(f"{name} must be >= 0, got {_show(arr)}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class HarmonicReference:
    """A 3-D Lissajous reference from three harmonic oscillators.

    :math:`r_i(t) = c_i + A_i \\sin(\\omega_i t + \\varphi_i)`, generated
    inside the plant by :math:`\\ddot r = -\\Omega^2 (r - c)`.

    Parameters
    ----------
    center : (3,) floats
        Centre :math:`c` (m).
    amplitude : (3,) floats
        Amplitudes :math:`A \\ge 0` (m).
    omega : (3,) floats
        Angular frequencies :math:`\\omega \\ge 0` (rad/s).
    phase : (3,) floats
        Phases :math:`\\varphi` (rad).

    Examples
    --------
    >>> ref = HarmonicReference((0, 0, 1), (0.6, 0.3, 0.2), (0.4, 0.8, 0.4), (0, 0, 1.0))
    >>> ref.velocity(0.0).round(3).tolist()
    [0.24, 0.24, 0.043]
    """

    center: tuple = (0.0, 0.0, 1.0)
    """Centre of the curve (m)."""
    amplitude: tuple = (0.5, 0.5, 0.0)
    """Amplitude per axis (m)."""
    omega: tuple = (0.5, 0.5, 0.0)
    """Angular frequency per axis (rad/s)."""
    phase: tuple = (0.0, np.pi / 2, 0.0)
    """Phase per axis (rad)."""

    def __post_init__(self):
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        object.__setattr__(self, "amplitude", _vec3(self.amplitude, "amplitude", True))
        object.__setattr__(self, "omega", _vec3(self.omega, "omega", True))
        object.__setattr__(self, "phase", _vec3(self.phase, "phase"))

    def position(self, t):
        """Reference position at time(s) ``t``: (3,) or (T, 3)."""
        t = np.asarray(t, dtype=float)
        arg = np.multiply.outer(t, self.omega) + self.phase
        return np.asarray(self.center) + np.asarray(self.amplitude) * np.sin(arg)

    def velocity(self, t):
        """Reference velocity at time(s) ``t``: (3,) or (T, 3)."""
        t = np.asarray(t, dtype=float)
        arg = np.multiply.outer(t, self.omega) + self.phase
        return np.asarray(self.amplitude) * np.asarray(self.omega) * np.cos(arg)

    def acceleration(self, t):
        """Reference acceleration at time(s) ``t``: (3,) or (T, 3)."""
        t = np.asarray(t, dtype=float)
        arg = np.multiply.outer(t, self.omega) + self.phase
        return -np.asarray(self.amplitude) * np.square(self.omega) * np.sin(arg)

    def jerk(self, t):
        """Third derivative of the reference at time(s) ``t``: (3,) or (T, 3)."""
        t = np.asarray(t, dtype=float)
        arg = np.multiply.outer(t, self.omega) + self.phase
        return -np.asarray(self.amplitude) * np.power(self.omega, 3) * np.cos(arg)

    def __call__(self, t):
        """``(position, velocity, acceleration)`` at time(s) ``t``."""
        return self.position(t), self.velocity(t), self.acceleration(t)

    def initial_state(self, t0=0.0):
        """Generator state ``[r, v_r]`` (6,) at time ``t0``."""
        return np.concatenate([self.position(t0), self.velocity(t0)])

    def rhs(self, r, v):
        """CasADi right-hand side ``(dr, dv)`` of the generator."""
        c = ca.DM(self.center)
        w2 = ca.DM(np.square(self.omega))
        return v, -w2 * (r - c)

    def to_dict(self):
        """JSON-ready dict."""
        return {"center": list(self.center), "amplitude": list(self.amplitude),
                "omega": list(self.omega), "phase": list(self.phase)}


def augment_plant(name, x, u, p, xdot, reference, clock, state_names, input_names,
                  param_names, **plant_kwargs):
    """Append a reference generator and a clock to a CasADi model.

    Parameters
    ----------
    name : str
        Plant name.
    x, u, p : casadi.SX
        Column symbols of the base model (state, input, parameters).
    xdot : casadi.SX
        Base right-hand side; may depend on ``clock`` (e.g. a wind profile).
    reference : HarmonicReference
    clock : casadi.SX
        Scalar symbol of time; becomes the last state, :math:`\\dot t = 1`.
    state_names, input_names, param_names : sequence of str
        Names of the base model; :data:`REFERENCE_STATE_NAMES` is appended
        to the states.
    **plant_kwargs
        Passed to :class:`ferl_ctrl.Plant` (``default_params``,
        ``default_space``, ``dt``, ``substeps``, ``input_bounds``, ``valid``,
        ``outputs``, ...).

    Returns
    -------
    ferl_ctrl.Plant
        States ``state_names + REFERENCE_STATE_NAMES``.

    Examples
    --------
    >>> import casadi as ca, ferl_ctrl as fc
    >>> x, u, p, t = ca.SX.sym("x", 2), ca.SX.sym("u"), ca.SX.sym("p"), ca.SX.sym("t")
    >>> ref = HarmonicReference((0, 0, 0), (1, 0, 0), (1, 0, 0), (0, 0, 0))
    >>> pl = augment_plant("dbl", x, u, p, ca.vertcat(x[1], u), ref, t, ("q", "qd"), ("u",),
    ...                    ("m",), default_params={"m": 1.0},
    ...                    default_space=fc.ParameterSpace(m=(0.5, 2.0)), dt=0.1, substeps=4)
    >>> x0 = np.r_[0.0, 0.0, ref.initial_state(), 0.0]
    >>> xs = x0
    >>> for _ in range(10):
    ...     xs = pl.step(xs, [0.0])
    >>> bool(abs(xs[2] - np.sin(1.0)) < 1e-6), round(float(xs[-1]), 9)
    (True, 1.0)
    """
    if not isinstance(reference, HarmonicReference):
        raise FerlValueError(f"reference must be a HarmonicReference, got {reference!r}")
    r = ca.SX.sym("r", 3)
    v = ca.SX.sym("v_r", 3)
    dr, dv = reference.rhs(r, v)
    xa = ca.vertcat(x, r, v, clock)
    fa = ca.vertcat(xdot, dr, dv, ca.SX(1.0))
    return Plant(name, xa, u, p, fa, state_names=tuple(state_names) + REFERENCE_STATE_NAMES,
                 input_names=input_names, param_names=param_names, **plant_kwargs)


def _cat(parts):
    import torch

    if isinstance(parts[0], torch.Tensor):
        return torch.cat(parts, dim=1)
    return np.concatenate(parts, axis=1)


def tracking_observation(position, reference, velocity, reference_velocity, extra=(),
                         clip=None):
    """Observation ``[p - r, v - v_r, v_r, x[extra]]`` as a function.

    Parameters
    ----------
    position, reference, velocity, reference_velocity : sequence of int
        State indices (same length each).
    extra : sequence of int, optional
        Further states passed through (e.g. swing angles and rates).
    clip : float, optional
        Clip the two errors to ``[-clip, clip]`` per axis, so a vehicle far
        from its reference looks like one ``clip`` away (keeps the networks
        out of their saturated regions).

    Returns
    -------
    fn : callable
        ``fn(x (N, n_x)) -> (N, 3 len(position) + len(extra))``, for NumPy
        arrays and torch tensors (so policy Jacobians use autograd).
    width : int
        Width of the observation.

    Examples
    --------
    >>> fn, w = tracking_observation([0], [2], [1], [3], extra=[4])
    >>> fn(np.array([[1.0, 2.0, 0.5, 1.5, 9.0]])), w
    (array([[0.5, 0.5, 1.5, 9. ]]), 4)
    >>> fn, _ = tracking_observation([0], [2], [1], [3], clip=0.25)
    >>> fn(np.array([[1.0, 2.0, 0.5, 1.5]]))
    array([[0.25, 0.25, 1.5 ]])
    """
    idx = [list(map(int, a)) for a in (position, reference, velocity, reference_velocity)]
    if len({len(a) for a in idx}) != 1:
        raise FerlDimension(f"position, reference, velocity and reference_velocity need the "
                            f"same length, got {[len(a) for a in idx]}")
    pos, ref, vel, rvel = idx
    extra = list(map(int, extra))
    c = None if clip is None else positive(clip, "clip")

    def _clip(e):
        if c is None:
            return e
        if isinstance(e, np.ndarray):
            return np.clip(e, -c, c)
        return e.clamp(-c, c)

    def fn(x):
        parts = [_clip(x[:, pos] - x[:, ref]), _clip(x[:, vel] - x[:, rvel]), x[:, rvel]]
        if extra:
            parts.append(x[:, extra])
        return _cat(parts)

    return fn, 3 * len(pos) + len(extra)


@dataclass(eq=False)
class TrackingTask(Task):
    """A :class:`~ferl_ctrl.rl.Task` scored on a tracking error.

    Parameters
    ----------
    name, plant, x0, steps, observation, state_cost, input_cost : see Task
        ``state_cost`` weights further states (e.g. swing angles) and
        ``input_cost`` the physical action.
    success_tol : float
        Success when the 3-D tracking RMSE over the last ``success_window``
        samples is at most this (m).
    success_window : int
        Samples of the success window.
    position_states, reference_states : tuple of int
        Indices of the tracked position and of its reference.
    velocity_states, reference_velocity_states : tuple of int
        Indices of the velocity and of the reference velocity.
    position_cost : float
        :math:`w_p` (per m^2).
    velocity_cost : float
        :math:`w_v` (per (m/s)^2).
    error_scale : float, optional
        :math:`c`: with it each squared error :math:`s = \\lVert e \\rVert^2` in
        the reward becomes :math:`s / (1 + s / c^2)`
        (quadratic near the reference, bounded by :math:`c^2` far from it), so
        one bad exploratory episode cannot blow up the critic's targets.
    penalty : {"square", "abs"}, optional
        ``"abs"`` uses the error norms :math:`\\lVert e \\rVert` instead of their
        squares (bounded as :math:`n / (1 + n / c)`): a constant pull towards
        the reference near zero error, where squares give almost none.

    Notes
    -----
    ``success_state`` is unused (kept for the base class).
    """

    position_states: tuple = ()
    reference_states: tuple = ()
    velocity_states: tuple = ()
    reference_velocity_states: tuple = ()
    position_cost: float = 1.0
    velocity_cost: float = 0.0
    error_scale: float = None
    penalty: str = "square"

    def __post_init__(self):
        super().__post_init__()
        n = self.plant.n_states
        groups = (self.position_states, self.reference_states, self.velocity_states,
                  self.reference_velocity_states)
        groups = tuple(tuple(int(i) for i in g) for g in groups)
        if len({len(g) for g in groups}) != 1 or not groups[0] or \
                any(not 0 <= i < n for g in groups for i in g):
            raise FerlDimension(f"tracking indices must be non-empty, of one length and in "
                                f"[0, {n}), got {groups}")
        (self.position_states, self.reference_states, self.velocity_states,
         self.reference_velocity_states) = groups
        self.position_cost = positive(self.position_cost, "position_cost", strict=False)
        self.velocity_cost = positive(self.velocity_cost, "velocity_cost", strict=False)
        self.success_tol = positive(self.success_tol, "success_tol")
        if self.error_scale is not None:
            self.error_scale = positive(self.error_scale, "error_scale")
        choice(self.penalty, "penalty", ("square", "abs"))

    def _bounded(self, e2):
        c = self.error_scale
        if self.penalty == "abs":
            e = np.sqrt(e2)
            return e if c is None else e / (1.0 + e / c)
        return e2 if c is None else e2 / (1.0 + e2 / c**2)

    def position_error(self, x):
        """Tracking error ``p - r`` of states (..., n_x) -> (..., 3)."""
        x = np.asarray(x, dtype=float)
        return x[..., list(self.position_states)] - x[..., list(self.reference_states)]

    def velocity_error(self, x):
        """Velocity error ``v - v_r`` of states (..., n_x) -> (..., 3)."""
        x = np.asarray(x, dtype=float)
        return x[..., list(self.velocity_states)] - x[..., list(self.reference_velocity_states)]

    def reward(self, x_next, u):
        """Reward (N,) after applying ``u`` (N, n_u) and reaching ``x_next``."""
        x = np.asarray(x_next, dtype=float)
        ep, ev = self.position_error(x), self.velocity_error(x)
        return -(self.position_cost * self._bounded(np.sum(ep**2, axis=-1))
                 + self.velocity_cost * self._bounded(np.sum(ev**2, axis=-1))
                 + self.wrapped(x) ** 2 @ self.state_cost
                 + np.asarray(u, dtype=float) ** 2 @ self.input_cost)

    def rmse(self, states, window=None):
        """3-D tracking RMSE of trajectories (N, T+1, n_x) over the last samples."""
        s = np.asarray(states, dtype=float)
        w = self.success_window if window is None else int(window)
        ep = self.position_error(s[:, -w:])
        return np.sqrt(np.mean(np.sum(ep**2, axis=-1), axis=-1))

    def final_offset(self, states, window=None):
        """The tracking task's offset: 3-D RMSE over the final window, (N,) (NaN: ``inf``).

        What the trainer's greedy evaluations compare with ``success_tol``
        (:meth:`ferl_ctrl.rl.Task.final_offset` is the largest angle for a
        swing-up); ``window`` (samples) replaces ``success_window``.
        """
        return np.nan_to_num(self.rmse(states, window), nan=np.inf)

    def success(self, states):
        """3-D RMSE over the final window at most ``success_tol`` -> bool (N,)."""
        return self.final_offset(states) <= self.success_tol


"""Slung-load position tracker: LQR with integral action on the hover model.

Exported through :mod:`ferl_ctrl.baselines`.  The classical baseline of the
paper's second example: a discrete LQR designed on the exact hover
linearisation of ``ferl_ctrl.models.slung_load.plant()`` (inputs
:math:`F_x, F_y, F_z`; the wind inputs are disturbances), augmented with
integrators of the position error, with a feed-forward from the reference
acceleration (the force of the rigid pair and the steady load angles of the
near-hover model):

.. math::

    u_d = F_0 + M \\ddot p_r, \\quad
    \\alpha_r = -\\ddot x_r / g, \\quad \\beta_r = -\\ddot y_r / g, \\qquad
    F = \\operatorname{sat}\\big(u_d - K_x (x - x_d) - K_i z\\big), \\quad
    z_{k+1} = z_k + dt\\,(p_k - p_{r,k})

with :math:`F_0 = (0, 0, M g)`, :math:`M = m_q + m_l` and saturation at the
plant's force box (thrust-to-weight 1.9).  The integrator is frozen while the
force saturates (clamping anti-windup).  The load-swing damping comes from the
LQR gain on :math:`\\alpha, \\beta, \\dot\\alpha, \\dot\\beta`.
"""

import control as ct
import numpy as np

from ferl_ctrl.checks import _show, finite_array, positive
from ferl_ctrl.exceptions import FerlArgument, FerlDimension

__all__ = ["circle_reference", "SlungLoadTracker", "create_slung_load_tracker_iosystem"]

_STATES = ("x", "y", "z", "alpha", "beta", "vx", "vy", "vz", "alpha_dot", "beta_dot")
_DEFAULT_Q = (40.0, 40.0, 40.0, 1.0, 1.0, 4.0, 4.0, 4.0, 0.1, 0.1, 20.0, 20.0, 20.0)


def circle_reference(radius=0.5, period=20.0, center=(0.0, 0.0, 1.0)):
    """A slow horizontal circle through ``center`` at t = 0.

    :math:`p_r(t) = c + r\\,(\\sin\\omega t,\\; 1 - \\cos\\omega t,\\; 0)`,
    :math:`\\omega = 2\\pi/T`; with the defaults the speed is 0.157 m/s and
    the centripetal acceleration 0.049 m/s^2.

    Parameters
    ----------
    radius : float, optional
        Radius (m).
    period : float, optional
        Time of one lap (s).
    center : (3,) floats, optional
        Start point (m); the circle's centre is ``center + (0, radius, 0)``.

    Returns
    -------
    ferl_ctrl.rl.tracking.HarmonicReference
        The circle as a special case of the harmonic reference (amplitudes
        ``(r, r, 0)``, one frequency, a quarter period between x and y), with
        ``position(t)``, ``velocity(t)``, ``acceleration(t)``, ``jerk(t)``.

    Examples
    --------
    >>> ref = circle_reference()
    >>> ref.position([0.0, 5.0]).round(3).tolist()
    [[0.0, 0.0, 1.0], [0.5, 0.5, 1.0]]
    """
    from ferl_ctrl.rl.tracking import HarmonicReference

    r = positive(radius, "radius")
    w = 2 * np.pi / positive(period, "period")
    c = finite_array(center, "center").reshape(-1)
    if c.shape != (3,):
        raise FerlDimension(f"center must have 3 entries, got {_show(center)}")
    return HarmonicReference(center=(c[0], c[1] + r, c[2]), amplitude=(r, r, 0.0),
                             omega=(w, w, 0.0), phase=(0.0, -np.pi / 2, 0.0))


def _derivs(ref, t, h=1e-3):
    """Position, velocity, acceleration, jerk of a reference at time t."""
    if callable(getattr(ref, "position", None)):
        p = np.asarray(ref.position(t), float)
        v = np.asarray(ref.velocity(t), float) if hasattr(ref, "velocity") else \
            (np.asarray(ref.position(t + h)) - np.asarray(ref.position(t - h))) / (2 * h)
        vel = ref.velocity if hasattr(ref, "velocity") else None
        if hasattr(ref, "acceleration"):
            a = np.asarray(ref.acceleration(t), float)
        elif vel is not None:
            a = (np.asarray(vel(t + h)) - np.asarray(vel(t - h))) / (2 * h)
        else:
            a = (np.asarray(ref.position(t + h)) - 2 * p + np.asarray(ref.position(t - h))) / h**2
        if hasattr(ref, "jerk"):
            j = np.asarray(ref.jerk(t), float)
        elif hasattr(ref, "acceleration"):
            acc = ref.acceleration
            j = (np.asarray(acc(t + h)) - np.asarray(acc(t - h))) / (2 * h)
        elif vel is not None:
            j = (np.asarray(vel(t + h)) - 2 * v + np.asarray(vel(t - h))) / h**2
        else:
            j = np.zeros(3)
        return p, v, a, j
    if callable(ref):
        p, v, a = (np.asarray(q, float).reshape(3) for q in ref(t))
        a_p, a_m = (np.asarray(ref(t + s)[2], float).reshape(3) for s in (h, -h))
        return p, v, a, (a_p - a_m) / (2 * h)
    raise FerlArgument("reference must have position(t)/velocity(t) methods or be a callable "
                       f"t -> (p, v, a), got {type(ref).__name__}")


class SlungLoadTracker:
    """LQR position tracker with integral action for the slung-load plant.

    Parameters
    ----------
    plant : ferl_ctrl.Plant or python-control system
        ``ferl_ctrl.models.slung_load.plant()`` (force inputs + wind), or a
        system :func:`ferl_ctrl.as_plant` converts (e.g. its ``to_iosys()``).
    reference : object or callable, optional
        ``position(t)``, ``velocity(t)`` (and optionally ``acceleration``,
        ``jerk``) or ``t -> (p, v, a)``;
        :func:`~ferl_ctrl.models.slung_load.circle_reference` by default.
    params : dict, optional
        Design parameters (the plant's defaults: the paper's rig, L = 0.75 m).
    Q : array_like, optional
        Weights of the 10 states and 3 integrators (diagonal (13,) or matrix).
    R : array_like, optional
        Weight of the three forces (0.1 I).
    dt : float, optional
        Sample time (``plant.dt``).
    integral : bool, optional
        Include the position integrators (default True).
    wind : callable, optional
        ``t -> (3,)`` wind force put on the plant's wind inputs when used
        with :func:`ferl_ctrl.rollout` (every plant input comes from the
        controller there); zero by default.

    Notes
    -----
    Stateful: :func:`ferl_ctrl.rollout` calls :meth:`reset`; time is counted
    in samples since the reset.  Batched over N plants (all with the design's
    gains).

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models.slung_load.tracker import SlungLoadTracker
    >>> from ferl_ctrl.models import slung_load
    >>> plant = slung_load.plant()
    >>> trk = SlungLoadTracker(plant)
    >>> res = fc.rollout(plant, trk, slung_load.NOMINAL, np.r_[0, 0, 1.0, np.zeros(7)], 500)
    >>> err = res.states[0, :, :3] - trk.reference.position(res.time)
    >>> bool(np.sqrt(np.mean(np.sum(err[250:] ** 2, axis=1))) < 0.01)
    True
    """

    def __init__(self, plant, reference=None, params=None, Q=None, R=None, dt=None,
                 integral=True, wind=None):
        from ferl_ctrl.convert import as_plant

        plant = as_plant(plant, where="SlungLoadTracker", dt=dt)
        if tuple(plant.state_names) != _STATES or plant.n_inputs < 3:
            raise FerlDimension(f"SlungLoadTracker needs the slung-load force plant with states "
                                f"{_STATES}, got {plant.state_names}")
        self.plant = plant
        self.dt = plant.dt if dt is None else positive(dt, "dt")
        self.reference = circle_reference() if reference is None else reference
        _derivs(self.reference, 0.0)  # validates
        if wind is not None and not callable(wind):
            raise FerlArgument(f"wind must be a callable t -> (3,), got {type(wind).__name__}")
        self.wind = wind
        self.params = plant.param_array(params)[0]
        m_q, m_l = self.params[0], self.params[1]
        self.g = float(plant.constants.get("g", 9.81))
        self.mass = m_q + m_l
        self.integral = bool(integral)
        n_i = 3 if self.integral else 0
        u0 = np.zeros(plant.n_inputs)
        u0[2] = self.mass * self.g
        self.u_hover = u0[:3].copy()
        sysd = plant.linearize(np.zeros(10), u0, self.params, dt=self.dt)
        A, B = sysd.A, sysd.B[:, :3]
        Aa = np.zeros((10 + n_i, 10 + n_i))
        Aa[:10, :10] = A
        Ba = np.zeros((10 + n_i, 3))
        Ba[:10] = B
        if n_i:
            Aa[10:, 10:] = np.eye(3)
            Aa[10:, :3] = self.dt * np.eye(3)
        q = np.asarray(_DEFAULT_Q if Q is None else finite_array(Q, "Q"), dtype=float)
        q = q[: 10 + n_i] if q.ndim == 1 and Q is None else q
        self.Q = np.diag(q) if q.ndim == 1 else q
        self.R = 0.1 * np.eye(3) if R is None else np.atleast_2d(finite_array(R, "R"))
        if self.R.shape == (1, 1):
            self.R = self.R[0, 0] * np.eye(3)
        if self.Q.shape != (10 + n_i, 10 + n_i) or self.R.shape != (3, 3):
            raise FerlDimension(f"Q must be ({10 + n_i},) or square of that size and R (3, 3), "
                                f"got {self.Q.shape} and {self.R.shape}")
        K, _, E = ct.dlqr(Aa, Ba, self.Q, self.R)
        self.K, self.E = np.asarray(K), np.asarray(E)
        self.Kx, self.Ki = self.K[:, :10], self.K[:, 10:]
        lo, hi = plant.input_bounds
        self.f_lo, self.f_hi = lo[:3].copy(), hi[:3].copy()
        self.n_act = plant.n_inputs
        self._z = None
        self._k = 0

    def reset(self, x0=None, psi0=None):
        """Zero the integrators and the clock."""
        n = 1 if x0 is None else np.atleast_2d(x0).shape[0]
        self._z = np.zeros((n, 3))
        self._k = 0
        return self

    def desired(self, t):
        """Desired state x_d (10,) and force u_d (3,) at time ``t``."""
        p, v, a, j = _derivs(self.reference, float(t))
        g = self.g
        xd = np.r_[p, -a[0] / g, -a[1] / g, v, -j[0] / g, -j[1] / g]
        ud = self.u_hover + self.mass * a
        return xd, ud

    def force(self, t, x, z):
        """Forces (N, 3) and next integrator state from states (N, 10), pure."""
        xd, ud = self.desired(t)
        e = x - xd
        v = ud - e @ self.Kx.T
        if self.integral:
            v = v - z @ self.Ki.T
        F = np.clip(v, self.f_lo, self.f_hi)
        if self.integral:
            sat = np.any(F != v, axis=1, keepdims=True)
            z = np.where(sat, z, z + self.dt * e[:, :3])
        return F, z

    def __call__(self, x, psi=None):
        """Plant inputs (N, n_u): forces, then the wind (zero by default)."""
        xb = np.atleast_2d(np.asarray(x, dtype=float))
        if self._z is None or self._z.shape[0] != xb.shape[0]:
            self.reset(xb)
        t = self._k * self.dt
        F, self._z = self.force(t, xb, self._z)
        self._k += 1
        u = np.zeros((xb.shape[0], self.n_act))
        u[:, :3] = F
        if self.wind is not None and self.n_act >= 6:
            u[:, 3:6] = np.asarray(self.wind(t), dtype=float).reshape(1, 3)
        return u

    def __repr__(self):
        return f"SlungLoadTracker(dt={self.dt:g}, integral={self.integral}, ref={self.reference!r})"


def create_slung_load_tracker_iosystem(plant, reference=None, params=None, Q=None, R=None,
                                       dt=None, integral=True, name=None, inputs=None,
                                       outputs=None, states=None):
    """The slung-load tracker as a discrete python-control block.

    The reference is generated inside from the simulation time ``t``.

    Parameters
    ----------
    plant, reference, params, Q, R, dt, integral
        As for :class:`SlungLoadTracker`.
    name : str, optional
    inputs : list of str, optional
        The 10 plant state names (default).
    outputs : list of str, optional
        ``["Fx", "Fy", "Fz"]``.
    states : list of str, optional
        Integrator names ``["z_x", "z_y", "z_z"]``.

    Returns
    -------
    ferl_ctrl.ControllerIOSystem
        ``sys.controller.tracker`` is the :class:`SlungLoadTracker`.

    Examples
    --------
    >>> from ferl_ctrl.models import slung_load
    >>> blk = create_slung_load_tracker_iosystem(slung_load.plant())
    >>> blk.output_labels, blk.nstates, blk.dt
    (['Fx', 'Fy', 'Fz'], 3, 0.02)
    """
    from ferl_ctrl.controller import create_controller_iosystem
    from ferl_ctrl.convert import as_plant

    plant = as_plant(plant, where="create_slung_load_tracker_iosystem", dt=dt)
    trk = SlungLoadTracker(plant, reference=reference, params=params, Q=Q, R=R, dt=dt,
                           integral=integral)
    law = _TrackerLaw(trk) if trk.integral else _TrackerMap(trk)
    return create_controller_iosystem(
        law, None, dt=trk.dt, name=name or "slung_tracker",
        inputs=list(inputs or plant.state_names), outputs=list(outputs or plant.input_names[:3]),
        states=(list(states or _TrackerLaw.state_names) if trk.integral else None),
        scheduling=None)


class _TrackerMap:
    """The tracker without integrators: forces from the states at time ``t`` (static)."""

    time_varying = True

    def __init__(self, tracker):
        self.tracker, self.dt = tracker, tracker.dt

    def __call__(self, x, psi=None, t=0.0):
        return self.tracker.force(t, x, np.zeros((x.shape[0], 3)))[0]


class _TrackerLaw(_TrackerMap):
    """The tracker with integrators z (states ``z_x, z_y, z_z``), stateful form."""

    state_names = ("z_x", "z_y", "z_z")

    def initial_state(self, n, x0=None, psi0=None):
        return np.zeros((n, 3))

    def output(self, s, x, psi=None, t=0.0):
        return self.tracker.force(t, x, s)[0]

    def update(self, s, x, psi, u, t=0.0):
        return self.tracker.force(t, x, s)[1]

"""Model-based swing-up oracle for the pendulum: :class:`~ferl_ctrl.EnergySwingUp`.

It lives next to the pendulum model (it is this plant's physics) and is
exported through :mod:`ferl_ctrl.baselines` and ``ferl_ctrl``.  It answers "could any
controller within the torque limit have swung this pendulum up in time?":
it knows the plant's m and l (true values, or RLS estimates fed as ψ) and is
built to be close to time-optimal.  With :math:`a = g/l`,
:math:`b = 1/(m l^2)` and the energy per unit inertia

.. math::

    E = \\tfrac12 \\dot\\theta^2 - a (1 - \\cos\\theta), \\qquad
    \\dot E = b\\, u\\, \\dot\\theta

(:math:`E = 0` upright at rest, :math:`-2a` hanging), the swing phase is
bang-bang with one switching surface.  Let :math:`s = \\operatorname{sign}\\dot\\theta`
and :math:`d \\in (0, 2\\pi]` the angle still to travel to the top in the
direction of motion.  Since :math:`dE = b\\, u\\, d\\theta`, full braking
(:math:`u = -s\\,u_{\\max}`) over the remaining arc removes exactly
:math:`b\\, u_{\\max} d`, so the pendulum arrives at the top at rest when
:math:`w = E / (b\\, u_{\\max} d) = 1` (the braking curve).  The law

.. math::

    u = s\\, u_{\\max} \\cdot \\begin{cases}
      +1 & w < 1 - \\beta \\quad \\text{(pump: maximal } \\dot E) \\\\
      1 - 2 (w - 1 + \\beta)/\\beta & 1 - \\beta \\le w < 1 \\\\
      -1 & w \\ge 1 \\quad \\text{(brake onto the top)}
    \\end{cases}

pumps energy at the maximal rate, then brakes along the curve that ends at
the upright (the boundary layer :math:`\\beta` = ``blend`` avoids chattering at
the 20 Hz sample rate).  Greedy pumping maximises the energy of each swing but
not the time: a swing that cannot reach the top even at full torque
(:math:`E + b\\,u_{\\max} d < 0`) creeps towards the saddle where gravity
balances the torque and wastes seconds there.  **Early reversal** turns the
torque around (:math:`u = -s\\,u_{\\max}`) on such a swing once it is within
``reverse_angle`` of the top and slower than ``reverse_rate``
:math:`\\cdot\\sqrt a`, so the next swing starts sooner.  Near upright the
oracle switches to a discrete LQR designed on each plant's own sampled
linearisation (batched Riccati solution), once the unstable mode
:math:`z = \\dot\\theta + \\sqrt a\\,\\theta` is within ``catch_margin`` of what the
saturated torque can still recover, :math:`|z| < b\\,u_{\\max}/\\sqrt a`, and
:math:`|\\theta| <` ``catch_angle``.

With ``plan=True`` the oracle also plans: at :meth:`~ferl_ctrl.EnergySwingUp.reset` (or its
first call) it simulates its own model of every plant from the current state
under a few reversal settings (:data:`PLAN_CANDIDATES`, batched) and keeps, per
plant, the one that is upright and stays there soonest.

Measured on the paper's 1600-plant grid (``default_space().grid(40)``, start
hanging, 400 steps at 0.05 s, success = :math:`|\\theta| \\le 0.1` over the final
5 s):

=========================  ===========  ===========
oracle                     50 N m       30 N m
=========================  ===========  ===========
crude energy pumping       98.9 %       71.8 %
greedy (no reversal)       99.75 %      73.8 %
default (early reversal)   100 %        79.4 %
``plan=True``              100 %        85.5 %
=========================  ===========  ===========

On 2000 plants drawn uniformly from the box (not the tuning grid): 100 % /
80.9 % (default) and 100 % / 86.7 % (``plan=True``).
With planning, every failure at 30 N m is a long heavy plant with
:math:`u_{\\max}/(m g l) < 0.23`, for which pumping the energy takes longer
than the 15 s before the success window.
"""

import numpy as np

from ferl_ctrl.angles import wrap_angle
from ferl_ctrl.baselines.lqr_design import _check_weight, dlqr_batch, zoh_batch
from ferl_ctrl.checks import _show, batch, choice, finite_array, positive
from ferl_ctrl.exceptions import FerlArgument, FerlDimension, FerlValueError
from ferl_ctrl.policy import Policy
from ferl_ctrl.sim import Stepper

from .dynamics import G as _G

__all__ = ["EnergySwingUp", "create_swingup_iosystem", "PLAN_CANDIDATES"]


PLAN_CANDIDATES = ((0.3, 2.8), (0.2, 2.8), (0.5, 2.8), (0.35, 2.8), (0.0, 0.0))
"""Reversal settings ``(reverse_rate, reverse_angle)`` tried by ``plan=True``:
the default and a greedy cover of a 33-setting search on the 1600-plant grid
at 30 and 50 N m (``(0, 0)`` is pure greedy pumping)."""


class EnergySwingUp(Policy):
    """Energy-based pendulum swing-up with an LQR catch (the oracle).

    Parameters
    ----------
    u_max : float, optional
        Torque limit (N m), 50 by default (the paper's simulations; 30 in
        training).  Match the plant's ``u_max``.
    dt : float, optional
        Sample time of the catching LQR design (s).
    g : float, optional
        Gravitational acceleration of the model (m/s^2).
    Q, R : array_like, optional
        Weights of the catching LQR (``Q = diag(10, 1)``, ``R = 1e-3``).
    catch_angle : float, optional
        Largest :math:`|\\theta|` (rad) at which the LQR takes over (0.3).
    catch_margin : float, optional
        Fraction of the recoverable unstable-mode range at which the LQR
        takes over (0.9).
    blend : float, optional
        Width :math:`\\beta` of the boundary layer at the braking curve (0.1).
    reverse_rate : float, optional
        Early reversal below this speed, in units of :math:`\\sqrt{g/l}`
        (0.3); 0 disables early reversal (greedy pumping).
    reverse_angle : float, optional
        Early reversal only within this angle of the top (rad), 2.8.
    plan : bool, optional
        Choose the reversal setting per plant by simulating the model from the
        state at :meth:`reset` (or the first call); False by default.
    plan_horizon : float, optional
        Length of the planning simulations (s), 20.
    params : dict, optional
        Parameters used when no ψ is given (:meth:`act`); the nominal
        ``{"l": 9.81, "m": 1.0}`` by default.

    Notes
    -----
    ``oracle(x, psi)`` takes plant states (N, 2) and ψ (N, 2) in the pendulum's
    ``("l", "m")`` order: true parameters for the oracle, or estimates
    (rows with a non-positive estimate use ``params`` instead).  The catching gains are
    recomputed only when ψ changes.

    Examples
    --------
    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant(u_max=30.0)
    >>> oracle = fc.EnergySwingUp(u_max=30.0)
    >>> res = fc.rollout(plant, oracle, pendulum.NOMINAL, [np.pi, 0.0], steps=400)
    >>> bool(fc.metrics.swingup_success(res)[0])
    True
    """

    def __init__(self, u_max=50.0, dt=0.05, g=_G, Q=(10.0, 1.0), R=1e-3, catch_angle=0.3,
                 catch_margin=0.9, blend=0.1, reverse_rate=0.3, reverse_angle=2.8, plan=False,
                 plan_horizon=20.0, params=None):
        self.dt = positive(dt, "dt")
        self.g = positive(g, "g")
        self.catch_angle = positive(catch_angle, "catch_angle")
        if self.catch_angle > np.pi:
            raise FerlValueError(f"catch_angle is an angle from upright in (0, pi] rad, got "
                                 f"{catch_angle!r}")
        self.catch_margin = positive(catch_margin, "catch_margin")
        self.blend = positive(blend, "blend")
        if self.blend > 1:
            raise FerlValueError(f"blend must lie in (0, 1], got {blend!r}")
        q = finite_array(Q, "Q")
        self.Q = np.diag(q) if q.ndim == 1 else q
        self.R = np.atleast_2d(finite_array(R, "R"))
        if self.Q.shape != (2, 2) or self.R.shape != (1, 1):
            raise FerlDimension(f"Q must be (2,) or (2, 2) and R scalar, got {self.Q.shape} "
                                f"and {self.R.shape}")
        _check_weight(self.Q, "Q", False)
        _check_weight(self.R, "R", True)
        self._init_common(1, positive(u_max, "u_max"), "identity", {"baseline": "EnergySwingUp"})
        self.obs_dim = 2
        if params is not None and not isinstance(params, dict):
            raise FerlArgument(f"params must be a dict {{'l': ..., 'm': ...}} or None, got "
                               f"{type(params).__name__}")
        p = {"l": 9.81, "m": 1.0, **(params or {})}
        bad = sorted(set(p) - {"l", "m"})
        if bad:
            raise FerlDimension(f"params names must be 'l' and 'm', got extra {bad}")
        self.params = np.array([[positive(p["l"], "l"), positive(p["m"], "m")]])
        self.reverse_rate = positive(reverse_rate, "reverse_rate", strict=False)
        self.reverse_angle = positive(reverse_angle, "reverse_angle", strict=False)
        if self.reverse_angle > np.pi:
            raise FerlValueError(f"reverse_angle is an angle from hanging in [0, pi] rad, got "
                                 f"{reverse_angle!r}")
        self.plan = bool(plan)
        self.plan_horizon = positive(plan_horizon, "plan_horizon")
        self._rev = None        # per-plant (rate, angle) chosen by planning
        self._key = None
        self._K = None

    def reset(self, x0=None, psi0=None):
        """Forget the plan; with ``plan=True`` plan from ``x0`` and ``psi0``."""
        self._rev = None
        if self.plan and x0 is not None:
            x0, _ = batch(x0, 2, "x0")
            self._rev = self._make_plan(x0, self._psi(psi0, x0.shape[0]))
        return self

    def _make_plan(self, x0, psi):
        """Per-plant reversal settings (2, N) with the earliest capture."""
        from ferl_ctrl.models import pendulum

        n, cands = x0.shape[0], np.array(PLAN_CANDIDATES, dtype=float)
        k = cands.shape[0]
        plant = pendulum.plant(u_max=self.torque_limit, dt=self.dt, g=self.g)
        loop = Stepper(plant, np.tile(x0, (k, 1)), np.tile(psi, (k, 1)), self.dt, terminate=False)
        rev = np.repeat(cands.T, n, axis=1)
        steps = int(round(self.plan_horizon / self.dt))
        last_out = np.zeros(k * n, dtype=int)
        for j in range(steps):
            x = loop.step(self._law(loop.x, loop.psi, rev))
            last_out = np.where(np.abs(wrap_angle(x[:, 0])) > 0.1, j + 1, last_out)
        t_cap = last_out.reshape(k, n).astype(float)
        t_cap[t_cap >= steps] = np.inf
        best = np.argmin(t_cap, axis=0)                  # ties: the earlier candidate
        return cands[best].T.copy()

    @property
    def torque_limit(self):
        """The torque limit u_max (N m), a float."""
        return float(self.u_max[0])

    def _psi(self, psi, n):
        if psi is None:
            return np.repeat(self.params, n, axis=0)
        p = finite_array(psi, "psi")
        p = p.reshape(1, -1) if p.ndim == 1 else p
        if p.ndim != 2 or p.shape[1] != 2:
            raise FerlDimension(f"psi must have shape (N, 2) with columns (l, m), got "
                                f"{_show(p)}")
        if p.shape[0] == 1 and n > 1:
            p = np.repeat(p, n, axis=0)
        if p.shape[0] != n:
            raise FerlDimension(f"psi has {p.shape[0]} rows but the states have {n}")
        bad = np.any(p <= 0, axis=1)
        if np.any(bad):
            p = p.copy()
            p[bad] = self.params[0]
        return p

    def gains(self, psi):
        """Catching LQR gains (N, 2), one per plant (batched ``dlqr``)."""
        if psi is None:
            psi = self.params
        psi = self._psi(psi, np.atleast_2d(finite_array(psi, "psi")).shape[0])
        if self._key is not None and self._key.shape == psi.shape and \
                np.array_equal(self._key, psi):
            return self._K
        l, m = psi[:, 0], psi[:, 1]
        N = l.shape[0]
        A = np.zeros((N, 2, 2))
        A[:, 0, 1] = 1.0
        A[:, 1, 0] = self.g / l
        B = np.zeros((N, 2, 1))
        B[:, 1, 0] = 1.0 / (m * l**2)
        Ad, Bd = zoh_batch(A, B, self.dt)
        K, _ = dlqr_batch(Ad, Bd, self.Q, self.R)
        self._key, self._K = psi.copy(), K[:, 0, :]
        return self._K

    def energy(self, x, psi=None):
        """Energy per unit inertia E (N,), zero upright at rest."""
        xb, _ = batch(x, 2, "states")
        a = self.g / self._psi(psi, xb.shape[0])[:, 0]
        return 0.5 * xb[:, 1] ** 2 - a * (1.0 - np.cos(xb[:, 0]))

    def catching(self, x, psi=None):
        """Boolean mask (N,): which plants are under the catching LQR."""
        xb, _ = batch(x, 2, "states")
        p = self._psi(psi, xb.shape[0])
        th = wrap_angle(xb[:, 0])
        a, b = self.g / p[:, 0], 1.0 / (p[:, 1] * p[:, 0] ** 2)
        z = xb[:, 1] + np.sqrt(a) * th
        return (np.abs(th) < self.catch_angle) & \
            (np.abs(z) < self.catch_margin * b * self.torque_limit / np.sqrt(a))

    def _law(self, xb, p, rev):
        u_max = self.torque_limit
        th = wrap_angle(xb[:, 0])
        om = xb[:, 1]
        a, b = self.g / p[:, 0], 1.0 / (p[:, 1] * p[:, 0] ** 2)
        E = 0.5 * om**2 - a * (1.0 - np.cos(th))
        s = np.where(om >= 0, 1.0, -1.0)
        d = np.where(s * th < 0, np.abs(th), 2 * np.pi - np.abs(th))
        w = E / (b * u_max * np.maximum(d, 1e-9))
        lo = 1.0 - self.blend
        frac = np.where(w < lo, 1.0, np.where(w >= 1.0, -1.0, 1.0 - 2.0 * (w - lo) / self.blend))
        # early reversal of a swing that cannot reach the top
        short = E + b * u_max * d < 0
        slow = np.abs(om) < rev[0] * np.sqrt(a)
        frac = np.where(short & slow & (s * th < 0) & (np.abs(th) < rev[1]), -1.0, frac)
        u_swing = s * u_max * frac
        K = self.gains(p)
        u_lqr = -(K[:, 0] * th + K[:, 1] * om)
        z = om + np.sqrt(a) * th
        catch = (np.abs(th) < self.catch_angle) & \
            (np.abs(z) < self.catch_margin * b * u_max / np.sqrt(a))
        return np.clip(np.where(catch, u_lqr, u_swing), -u_max, u_max)[:, None]

    def __call__(self, x, psi=None):
        """Torques (N, 1) for states ``x`` (N, 2) and parameters ψ (N, 2)."""
        xb, single = batch(x, 2, "states [theta, omega]")
        p = self._psi(psi, xb.shape[0])
        if self.plan and (self._rev is None or self._rev.shape[1] != xb.shape[0]):
            self._rev = self._make_plan(xb, p)
        rev = self._rev if self.plan else \
            np.array([[self.reverse_rate], [self.reverse_angle]])
        u = self._law(xb, p, rev)
        return u[0] if single else u

    def act(self, x):
        """Torques for states ``x`` at the parameters given at construction."""
        return self(x, None)

    def _act_obs(self, obs):
        return self(obs, None)

    def __repr__(self):
        return f"EnergySwingUp(u_max={self.torque_limit:g}, dt={self.dt:g})"


def create_swingup_iosystem(u_max=50.0, dt=0.05, scheduling="input", params=None, name=None,
                            inputs=None, outputs=None, states=None, **kwargs):
    """The swing-up oracle as a discrete python-control block.

    Parameters
    ----------
    u_max, dt : float, optional
        As for :class:`EnergySwingUp`.
    scheduling : {"input", "fixed"}, optional
        ``"input"``: l and m are the inputs ``l_hat``, ``m_hat`` (as in
        :func:`ferl_ctrl.create_ensemble_iosystem`: an estimator's outputs, or
        the true values); ``"fixed"``: they are the block's ``params`` ``l``,
        ``m`` (overridable in ``ct.input_output_response``).
    params : dict, optional
        ``{"l": ..., "m": ...}`` for ``scheduling="fixed"`` (nominal by default).
    name : str, optional
    inputs : list of str, optional
        ``["theta", "omega"]`` (+ ``["l_hat", "m_hat"]`` when scheduled by input).
    outputs : list of str, optional
        ``["u"]``.
    states : None, optional
        Accepted for python-control's signature; the block is static.
    **kwargs
        Other :class:`EnergySwingUp` options (``Q``, ``R``, ``catch_angle``,
        ``catch_margin``, ``blend``, ``g``, ``reverse_rate``, ``reverse_angle``,
        ``plan``, ``plan_horizon``).

    Returns
    -------
    control.NonlinearIOSystem
        Static, discrete at ``dt``; ``sys.controller`` is the
        :class:`EnergySwingUp`.

    Examples
    --------
    >>> ctrl = create_swingup_iosystem(u_max=30.0)
    >>> ctrl.input_labels, ctrl.output_labels
    (['theta', 'omega', 'l_hat', 'm_hat'], ['u'])
    """
    allowed = {"Q", "R", "catch_angle", "catch_margin", "blend", "g", "reverse_rate",
               "reverse_angle", "plan", "plan_horizon"}
    bad = sorted(set(kwargs) - allowed)
    if bad:
        raise FerlArgument(f"create_swingup_iosystem() got unknown keyword(s) {bad}; "
                           f"accepted: {sorted(allowed)}")
    from ferl_ctrl.controller import create_controller_iosystem, static_states

    static_states(states, "swing-up")
    choice(scheduling, "scheduling", ("input", "fixed"))
    oracle = EnergySwingUp(u_max=u_max, dt=dt, params=params, **kwargs)
    fixed = {"l": float(oracle.params[0, 0]), "m": float(oracle.params[0, 1])}
    n_in = 4 if scheduling == "input" else 2
    in_names = list(inputs) if inputs is not None else \
        ["theta", "omega", "l_hat", "m_hat"][:n_in]
    out_names = list(outputs) if outputs is not None else ["u"]
    if len(in_names) != n_in or len(out_names) != 1:
        raise FerlDimension(f"expected {n_in} input names and 1 output name, got "
                            f"{in_names} and {out_names}")
    sys = create_controller_iosystem(
        oracle, None, dt=oracle.dt, name=name or "swingup", inputs=in_names[:2],
        outputs=out_names, params=fixed if scheduling == "fixed" else None,
        scheduling=scheduling, param_names=["l", "m"])
    if scheduling == "input":
        sys.set_inputs(in_names)
    return sys

"""Discrete PID baseline (batched) and its python-control block.

Exported through :mod:`ferl_ctrl.baselines`.  The textbook digital PID
(Astrom & Hagglund, *Advanced PID Control*, ch. 3): set-point weighting on the
proportional term, derivative on the measurement through a first-order
filter (backward difference, so a set-point step gives no derivative kick and
a one-sample measurement spike is attenuated by :math:`T_f/(T_f + dt)`),
output saturation and anti-windup by back-calculation (tracking time
:math:`T_t`) or by clamping (conditional integration).  At sample k:

.. math::

    P_k &= k_p (b\\, r_k - y_k), \\qquad
    D_k = \\frac{T_f}{T_f + dt} D_{k-1} - \\frac{k_d}{T_f + dt} (y_k - y_{k-1}) \\\\
    v_k &= P_k + I_k + D_k, \\qquad u_k = \\operatorname{sat}(v_k) \\\\
    I_{k+1} &= I_k + k_i\\, dt\\, (r_k - y_k) + \\frac{dt}{T_t} (u_k - v_k)
    \\quad \\text{(back-calculation)}

Batched over N loops (one row each); :class:`PID` is a rollout controller
(stateful: :func:`ferl_ctrl.rollout` calls :meth:`~ferl_ctrl.PID.reset` first).
"""

import numbers

import numpy as np

from ..angles import wrap_angle
from ..checks import (
    _show,
    choice,
    finite_array,
    finite_scalar,
    no_extra_kwargs,
    positive,
    signal_list,
)
from ..exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["PID", "create_pid_iosystem"]


def _wrap(a):
    return wrap_angle(a)


def _gain(value, name):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise FerlArgument(f"{name} must be a finite real >= 0, got {_show(value)} "
                           f"({type(value).__name__})")
    if not np.isfinite(value) or value < 0:
        raise FerlValueError(f"{name} must be a finite real >= 0, got {_show(value)}")
    return float(value)


def _int(value, name, minimum=0):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise FerlArgument(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise FerlValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _finite_signal(value, name):
    """A real, finite float array (set points, measurements)."""
    return finite_array(value, name)


class PID:
    """Discrete PID with filtered derivative on measurement and anti-windup.

    Parameters
    ----------
    kp, ki, kd : float, optional
        Proportional, integral (1/s) and derivative (s) gains, >= 0.  The
        control error is ``r - y``; with a plant whose input pushes the
        measurement the other way use a negative ``sign``.
    dt : float, optional
        Sample time (s).
    tf : float, optional
        Derivative filter time constant (s); default :math:`T_d / N` with
        :math:`T_d = k_d/k_p` and ``n_filter`` = N (``dt`` when ``kp = 0``).
        ``tf = 0`` is the unfiltered backward difference.
    n_filter : float, optional
        N of the default filter, 10.
    u_max : float, optional
        Output saturation ``[u_min, u_max]`` (none by default).
    u_min : float, optional
        Lower saturation (``-u_max`` by default).
    anti_windup : {"back-calculation", "clamping", None}, optional
        Integrator protection; back-calculation by default.
    tt : float, optional
        Tracking time constant of back-calculation (s); default
        :math:`\\sqrt{T_i T_d}` (:math:`T_i = k_p/k_i`), or :math:`T_i` without
        derivative action, at least ``dt``.
    b : float, optional
        Set-point weight of the proportional term (1).
    setpoint : float, array_like (N,) or callable, optional
        Set point r, or ``f(t) -> r`` of the time since :meth:`reset`.  Also an
        attribute that can be changed between calls.
    measurement : int, optional
        Column of the plant state that is measured (0: the pendulum angle).
    sign : {1, -1}, optional
        Multiplies the output (``-1`` for reverse-acting loops).
    wrap : bool, optional
        Wrap the error and measurement increments to [-pi, pi) (angles).
    n_inputs, input_index : int, optional
        Width of the plant input returned by ``__call__`` and the column the
        PID drives (the others are zero).

    Examples
    --------
    Hold the pendulum upright (the input pushes theta up, so the loop is
    reverse acting: error ``0 - theta`` with a positive gain works as is).

    >>> import ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> pid = fc.PID(kp=400.0, ki=50.0, kd=150.0, u_max=50.0, wrap=True)
    >>> res = fc.rollout(pendulum.plant(), pid, {"l": 7.0, "m": 1.0}, [0.2, 0.0], steps=400)
    >>> bool(abs(res.states[0, -1, 0]) < 1e-3)
    True
    """

    def __init__(self, kp=1.0, ki=0.0, kd=0.0, dt=0.05, tf=None, n_filter=10.0, u_max=None,
                 u_min=None, anti_windup="back-calculation", tt=None, b=1.0, setpoint=0.0,
                 measurement=0, sign=1, wrap=False, n_inputs=1, input_index=0, **kwargs):
        no_extra_kwargs(kwargs, "PID")
        self.kp, self.ki, self.kd = _gain(kp, "kp"), _gain(ki, "ki"), _gain(kd, "kd")
        self.dt = positive(dt, "dt")
        if anti_windup is not None:
            choice(anti_windup, "anti_windup", {"back-calculation", "clamping"})
        self.anti_windup = anti_windup
        if tf is None:
            n_filter = positive(n_filter, "n_filter")
            tf = self.kd / (self.kp * n_filter) if self.kp > 0 else self.dt
        self.tf = positive(tf, "tf", strict=False)
        if tt is None:
            if self.ki > 0 and self.kp > 0:
                ti = self.kp / self.ki
                tt = np.sqrt(ti * self.kd / self.kp) if self.kd > 0 else ti
            else:
                tt = self.dt
            tt = max(tt, self.dt)
        self.tt = positive(tt, "tt")
        self.u_max = np.inf if u_max is None else finite_scalar(u_max, "u_max")
        self.u_min = -self.u_max if u_min is None else finite_scalar(u_min, "u_min")
        if not self.u_min < self.u_max:
            raise FerlValueError(f"need u_min < u_max, got u_min = {self.u_min}, "
                                 f"u_max = {self.u_max}")
        self.b = finite_scalar(b, "b")
        if isinstance(sign, (bool, np.bool_)) or not isinstance(sign, numbers.Real) or \
                sign not in (1, -1):
            raise FerlValueError(f"sign must be 1 or -1, got {sign!r}")
        self.sign = float(sign)
        self.measurement = _int(measurement, "measurement (state column index)")
        self.wrap = bool(wrap)
        n_inputs = _int(n_inputs, "n_inputs", 1)
        input_index = _int(input_index, "input_index")
        if not input_index < n_inputs:
            raise FerlValueError(f"need 0 <= input_index < n_inputs, got {input_index!r} and "
                                 f"{n_inputs!r}")
        self.n_inputs, self.input_index = n_inputs, input_index
        self.n_act = self.n_inputs
        self.setpoint = setpoint
        self._state = None
        self._k = 0

    @property
    def setpoint(self):
        """Set point r: a finite scalar, an (N,) array or a callable ``f(t) -> r``."""
        return self._setpoint

    @setpoint.setter
    def setpoint(self, value):
        if not callable(value):
            arr = _finite_signal(value, "setpoint")
            if arr.ndim > 1:
                raise FerlDimension(f"setpoint must be a scalar, an (N,) array or a callable "
                                    f"f(t) -> r, got shape {arr.shape}")
            value = float(arr) if arr.ndim == 0 else arr.copy()
        self._setpoint = value

    # ---------------------------------------------------------------- state
    def reset(self, x0=None, psi0=None, y0=None):
        """Clear the integrator and filter; the first measurement is ``y0``.

        Parameters
        ----------
        x0 : array_like (N, n_x), optional
            Plant states (``rollout`` passes them); ``y0`` is its measured column.
        psi0 : ignored
        y0 : array_like (N,), optional
            Initial measurement, used when ``x0`` is not given.
        """
        if x0 is not None:
            xb = np.atleast_2d(_finite_signal(x0, "x0"))
            if xb.ndim != 2 or self.measurement >= xb.shape[1]:
                raise FerlDimension(f"x0 must be (N, n_x) with n_x > measurement column "
                                    f"{self.measurement}, got shape {xb.shape}")
            y0 = xb[:, self.measurement]
        if y0 is None:
            self._state = None
        else:
            y0 = np.atleast_1d(_finite_signal(y0, "y0")).copy()
            if y0.ndim != 1:
                raise FerlDimension(f"y0 must be a scalar or (N,), got shape {y0.shape}")
            self._state = {"i": np.zeros_like(y0), "d": np.zeros_like(y0), "y_prev": y0}
        self._k = 0
        return self

    @property
    def state(self):
        """Internal state ``{"i", "d", "y_prev"}`` (arrays of N), or None."""
        return self._state

    def _r(self, n):
        sp = self._setpoint
        if callable(sp):
            t = self._k * self.dt
            r = _finite_signal(sp(t), f"setpoint(t={t:g})")
        else:
            r = np.asarray(sp)
        if r.ndim == 0:
            return np.full(n, float(r))
        if r.shape != (n,):
            raise FerlDimension(f"setpoint must be a finite scalar or ({n},) for {n} loops, "
                                f"got {_show(r)} of shape {r.shape}")
        return r

    # ---------------------------------------------------------------- law
    def law(self, r, y, i, d, y_prev):
        """One PID sample on arrays: returns ``(u, i_next, d, v)`` (pure)."""
        a = self.tf / (self.tf + self.dt)
        dy = y - y_prev
        ep = self.b * r - y
        e = r - y
        if self.wrap:
            dy, ep, e = _wrap(dy), _wrap(ep), _wrap(e)
        d = a * d - self.kd / (self.tf + self.dt) * dy
        v = self.kp * ep + i + d
        u = np.clip(v, self.u_min, self.u_max)
        if self.anti_windup == "back-calculation":
            i_next = i + self.ki * self.dt * e + self.dt / self.tt * (u - v)
        elif self.anti_windup == "clamping":
            stop = ((v > self.u_max) & (e > 0)) | ((v < self.u_min) & (e < 0))
            i_next = np.where(stop, i, i + self.ki * self.dt * e)
        else:
            i_next = i + self.ki * self.dt * e
        return u, i_next, d, v

    def update(self, y, r=None):
        """Advance one sample from measurements ``y`` (N,) and set points ``r``.

        Returns
        -------
        ndarray (N,)
            The PID output (before ``sign``), saturated.
        """
        y = np.atleast_1d(_finite_signal(y, "y (PID measurement)"))
        if y.ndim != 1:
            raise FerlDimension(f"y must be a scalar or (N,) measurements, got shape {y.shape}")
        if self._state is None or self._state["i"].shape != y.shape:
            self.reset(y0=y)
        if r is None:
            r = self._r(y.shape[0])
        else:
            r = _finite_signal(r, "r (set point)")
            if r.ndim > 1 or r.size not in (1, y.shape[0]):
                raise FerlDimension(f"r must be a scalar or ({y.shape[0]},) like y, got "
                                    f"{_show(r)} of shape {r.shape}")
            r = np.broadcast_to(r.reshape(-1), y.shape)
        s = self._state
        u, s["i"], s["d"], _ = self.law(r, y, s["i"], s["d"], s["y_prev"])
        s["y_prev"] = y.copy()
        self._k += 1
        return u

    def __call__(self, x, psi=None):
        """Plant inputs (N, n_inputs) from plant states ``x`` (N, n_x)."""
        xb = np.atleast_2d(_finite_signal(x, "states"))
        if xb.ndim != 2:
            raise FerlDimension(f"states must have shape (N, n_x), got {xb.shape}")
        if self.measurement >= xb.shape[1]:
            raise FerlDimension(f"measurement column {self.measurement} is outside the state "
                                f"of width {xb.shape[1]}")
        u = self.sign * self.update(xb[:, self.measurement])
        out = np.zeros((xb.shape[0], self.n_inputs))
        out[:, self.input_index] = u
        return out

    act = __call__

    def __repr__(self):
        return (f"PID(kp={self.kp:g}, ki={self.ki:g}, kd={self.kd:g}, dt={self.dt:g}, "
                f"tf={self.tf:g}, anti_windup={self.anti_windup!r})")


def create_pid_iosystem(kp=1.0, ki=0.0, kd=0.0, dt=0.05, name=None, inputs=None, outputs=None,
                        states=None, params=None, **kwargs):
    """Discrete PID block (same law as :class:`PID`) for ``ct.interconnect``.

    Parameters
    ----------
    kp, ki, kd, dt : float
        As for :class:`PID`.
    name : str, optional
    inputs : list of 2 str, optional
        Set point and measurement (``["r", "y"]``).
    outputs : list of 1 str, optional
        Output (``["u"]``).
    states : list of 3 str, optional
        Integrator, filtered derivative, previous measurement
        (``["pid_i", "pid_d", "pid_y"]``).  Start the last at the initial
        measurement to avoid a derivative kick (as :meth:`PID.reset` does).
    params : dict, optional
        Block parameters (copied to ``sys.params``; ``kp``, ``ki``, ``kd``
        can be overridden at simulation time).
    **kwargs
        Any other :class:`PID` keyword (``tf``, ``u_max``, ``anti_windup``,
        ``tt``, ``b``, ``sign``, ``wrap``).

    Returns
    -------
    ferl_ctrl.ControllerIOSystem
        ``sys.controller.pid`` is the underlying :class:`PID`.

    Examples
    --------
    >>> import control as ct
    >>> pid = create_pid_iosystem(kp=2.0, ki=1.0, dt=0.1, u_max=1.0)
    >>> pid.input_labels, pid.output_labels, pid.state_labels, pid.dt
    (['r', 'y'], ['u'], ['pid_i', 'pid_d', 'pid_y'], 0.1)
    """
    allowed = {"tf", "n_filter", "u_max", "u_min", "anti_windup", "tt", "b", "sign", "wrap"}
    bad = sorted(set(kwargs) - allowed)
    if bad:
        raise FerlArgument(f"create_pid_iosystem() got unknown keyword(s) {bad}; PID options "
                           f"are {sorted(allowed)}")
    from ..controller import create_controller_iosystem

    pid = PID(kp=kp, ki=ki, kd=kd, dt=dt, **kwargs)
    if params is not None and not isinstance(params, dict):
        raise FerlArgument(f"params must be a dict or None, got {type(params).__name__}")
    sys_params = {"kp": pid.kp, "ki": pid.ki, "kd": pid.kd, **(params or {})}
    return create_controller_iosystem(
        _PIDLaw(pid), None, dt=pid.dt, name=name or "pid",
        inputs=signal_list(inputs or ["r", "y"], "inputs"),
        outputs=signal_list(outputs or ["u"], "outputs"),
        states=signal_list(states or ["pid_i", "pid_d", "pid_y"], "states"),
        params=sys_params, scheduling="fixed", param_names=list(_PIDLaw.param_names))


class _PIDLaw:
    """The PID block in the stateful form of the controller contract.

    Measured signals ``[r, y]``; state ``[i, d, y_prev]``; the gains
    ``kp, ki, kd`` are its (run-time) parameters.
    """

    param_names = ("kp", "ki", "kd")
    state_names = ("pid_i", "pid_d", "pid_y")

    def __init__(self, pid):
        self.pid, self.dt = pid, pid.dt
        self._by_gains = {(pid.kp, pid.ki, pid.kd): pid}

    def _with(self, gains):
        key = tuple(float(g) for g in gains)
        law = self._by_gains.get(key)
        if law is None:
            p = self.pid
            law = PID(kp=key[0], ki=key[1], kd=key[2], dt=p.dt, tf=p.tf,
                      u_max=None if np.isinf(p.u_max) else p.u_max,
                      u_min=None if np.isinf(p.u_min) else p.u_min, anti_windup=p.anti_windup,
                      tt=p.tt, b=p.b, sign=int(p.sign), wrap=p.wrap)
            if len(self._by_gains) > 16:
                self._by_gains.pop(next(iter(self._by_gains)))
            self._by_gains[key] = law
        return law

    def initial_state(self, n, x0=None, psi0=None):
        """Zero integrator and filter; the previous measurement is ``y`` of ``x0``."""
        s = np.zeros((n, 3))
        if x0 is not None:
            s[:, 2] = np.asarray(x0, dtype=float).reshape(n, -1)[:, 1]
        return s

    def _step(self, s, x, psi):
        law = self._with(psi[0]) if psi is not None else self.pid
        return law.law(x[:, 0], x[:, 1], s[:, 0], s[:, 1], s[:, 2])

    def output(self, s, x, psi):
        return (self.pid.sign * self._step(s, x, psi)[0])[:, None]

    def update(self, s, x, psi, u):
        _, i_next, d, _ = self._step(s, x, psi)
        return np.column_stack([i_next, d, x[:, 1]])

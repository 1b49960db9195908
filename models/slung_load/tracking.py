"""The slung-load tracking task: velocity commands, reference, wind.

The paper's quadrotor policy does velocity-level control ("Real-World
Experiments").  This module adds to the exact model of
:mod:`ferl_ctrl.models.slung_load.dynamics` an inner velocity loop (velocity
command -> saturated force), the reference generator and a clock, as one CasADi
model (:func:`~ferl_ctrl.models.slung_load.tracking_plant`), plus the wind profile and the
training task.
Every public name is also in :mod:`ferl_ctrl.models.slung_load`, where users
find it.
"""

import casadi as ca
import numpy as np

from ferl_ctrl.checks import finite_array, finite_scalar, no_extra_kwargs, positive, positive_int
from ferl_ctrl.exceptions import FerlArgument, FerlValueError

from .dynamics import (
    ALPHA_MAX,
    F_MAX,
    NOMINAL,
    PARAM_NAMES,
    STATE_NAMES,
    G,
    _equations,
    default_space,
)

__all__ = [
    "TRACK_DT",
    "V_MAX",
    "K_V",
    "K_SWING",
    "REFERENCE_PERIOD",
    "TRACK_STATE_NAMES",
    "TRACK_INPUT_NAMES",
    "TRACKING_OBSERVATION",
    "OBS_CLIP",
    "ERROR_SCALE",
    "reference",
    "gust_wind",
    "wind_force",
    "tracking_plant",
    "tracking_x0",
    "tracking_task",
]


TRACK_DT = 0.05
"""Agent sample time of the tracking task (s), the pendulum's 0.05 s."""
V_MAX = 1.0
"""Velocity-command limit per axis (m/s): the normalised action's scale."""
K_V = 3.0
"""Inner-loop velocity gain (1/s): :math:`F = M(g e_z + k_v (v_c - \\dot p)) + \\dots`."""
K_SWING = 1.0
"""Inner-loop load-swing gain (1/s) on the load's relative velocity."""
REFERENCE_PERIOD = 15.0
"""Period of the reference figure eight (s): one cycle per 15 s RMSE window."""
TRACK_STATE_NAMES = STATE_NAMES + ("x_ref", "y_ref", "z_ref", "vx_ref", "vy_ref", "vz_ref",
                                   "t")
"""States of :func:`~ferl_ctrl.models.slung_load.tracking_plant`: the plant's, the reference
and its rate, the clock."""
TRACK_INPUT_NAMES = ("vx_cmd", "vy_cmd", "vz_cmd")
"""Inputs of :func:`~ferl_ctrl.models.slung_load.tracking_plant`: the velocity command (the
policy's action)."""
OBS_CLIP = 1.0
"""Clip of the position (m) and velocity (m/s) errors in the observation."""
ERROR_SCALE = 1.0
"""Scale c (m, m/s) of the bounded error penalty of
:func:`~ferl_ctrl.models.slung_load.tracking_task`."""
TRACKING_OBSERVATION = "slung_load_tracking"
"""Name of the tracking observation (13 values, see
:func:`~ferl_ctrl.models.slung_load.tracking_task`)."""


def reference(period=REFERENCE_PERIOD, amplitude=(0.6, 0.3, 0.2), center=(0.0, 0.0, 1.0)):
    """The 3-D reference: a figure eight with a height wave.

    .. math::

        x_r = c_x + A_x \\sin\\omega t, \\quad y_r = c_y + A_y \\sin 2\\omega t, \\quad
        z_r = c_z + A_z \\cos\\omega t, \\qquad \\omega = 2\\pi / T

    Parameters
    ----------
    period : float, optional
        :math:`T` (s), 15 s: each of the paper's 15 s windows is one cycle.
    amplitude : (3,) floats, optional
        :math:`A` (m): 0.6, 0.3, 0.2 (peak speed 0.25 m/s in x and y).
    center : (3,) floats, optional
        :math:`c` (m).

    Returns
    -------
    ferl_ctrl.rl.tracking.HarmonicReference

    Examples
    --------
    >>> reference().position([0.0, 3.75]).round(3).tolist()
    [[0.0, 0.0, 1.2], [0.6, 0.0, 1.0]]
    """
    from ferl_ctrl.rl.tracking import HarmonicReference

    w = 2 * np.pi / positive(period, "period")
    return HarmonicReference(center=center, amplitude=amplitude, omega=(w, 2 * w, w),
                             phase=(0.0, 0.0, np.pi / 2))


def gust_wind(start=65.0, mean=(0.3, 0.3, 0.0), gust=(0.6, 0.6, -0.2), period=5.0, ramp=1.0):
    """Wind force profile (documented gust model), as a spec dict.

    .. math::

        w(t) = s(t)\\Big(w_0 + \\frac{w_g}{2}\\big(1 - \\cos\\tfrac{2\\pi (t - t_0)}{T_g}\\big)
        \\Big), \\qquad s(t) = \\operatorname{clip}\\big(\\tfrac{t - t_0}{t_r}, 0, 1\\big)

    a mean wind ramped in over ``ramp`` seconds plus a train of "1 - cosine"
    gusts (the discrete-gust shape of MIL-F-8785C) every ``period`` seconds.

    Parameters
    ----------
    start : float, optional
        :math:`t_0` (s), 65 s: the paper's wind phase.
    mean : (3,) floats, optional
        :math:`w_0` (N).
    gust : (3,) floats, optional
        Gust peak :math:`w_g` (N).
    period : float, optional
        :math:`T_g` (s).
    ramp : float, optional
        :math:`t_r` (s).

    Returns
    -------
    dict
        The profile (JSON-ready), accepted by :func:`tracking_plant`.

    Examples
    --------
    >>> w = gust_wind()
    >>> wind_force(w, [60.0, 67.5, 70.0]).round(2).tolist()
    [[0.0, 0.0, 0.0], [0.9, 0.9, -0.2], [0.3, 0.3, 0.0]]
    """
    from ferl_ctrl.rl.tracking import _vec3

    return {"start": finite_scalar(start, "start"), "mean": list(_vec3(mean, "mean")),
            "gust": list(_vec3(gust, "gust")), "period": positive(period, "period"),
            "ramp": positive(ramp, "ramp")}


_WIND_KEYS = ("start", "mean", "gust", "period", "ramp")


def _check_wind(wind):
    """A :func:`gust_wind` spec rebuilt through its checks (else a typed error)."""
    if not isinstance(wind, dict):
        raise FerlArgument(f"wind must be a gust_wind(...) profile (a dict), got "
                           f"{type(wind).__name__}")
    if set(wind) != set(_WIND_KEYS):
        raise FerlValueError(f"wind must be a gust_wind() profile with keys {list(_WIND_KEYS)}, "
                             f"got {wind!r:.120}")
    return gust_wind(**wind)


def _wind_expr(wind, t, lib):
    s = lib.fmin(lib.fmax((t - wind["start"]) / wind["ramp"], 0.0), 1.0)
    shape = 0.5 * (1 - lib.cos(2 * np.pi * (t - wind["start"]) / wind["period"]))
    return [s * (wind["mean"][i] + wind["gust"][i] * shape) for i in range(3)]


def wind_force(wind, t):
    """Wind force (T, 3) of a :func:`gust_wind` profile at ``t``.

    Parameters
    ----------
    wind : dict
        A :func:`gust_wind` profile.
    t : array_like, shape (T,)
        Times (s).

    Returns
    -------
    ndarray, shape (T, 3)
        Force on the load (N), x, y, z.

    Examples
    --------
    Calm before the start (65 s), the mean ramped in over a second, then gusts:

    >>> w = gust_wind()
    >>> wind_force(w, [0.0, 65.5, 66.0]).round(3).tolist()
    [[0.0, 0.0, 0.0], [0.179, 0.179, -0.01], [0.507, 0.507, -0.069]]
    """
    wind = _check_wind(wind)
    t = finite_array(t, "t")

    class _np:
        fmin, fmax, cos = np.minimum, np.maximum, np.cos

    return np.stack(np.broadcast_arrays(*_wind_expr(wind, t, _np)), axis=-1)


def register_tracking_observation():
    """Register the observation ``"slung_load_tracking"`` of the tracking policies (idempotent).

    ``import ferl_ctrl`` calls it, so saved tracking banks load in a fresh
    process.
    """
    from ferl_ctrl.policy import OBSERVATIONS, register_observation
    from ferl_ctrl.rl.tracking import tracking_observation

    if TRACKING_OBSERVATION in OBSERVATIONS:
        return
    n = len(STATE_NAMES)
    fn, width = tracking_observation(position=[0, 1, 2], reference=[n, n + 1, n + 2],
                                     velocity=[5, 6, 7], reference_velocity=[n + 3, n + 4, n + 5],
                                     extra=[3, 4, 8, 9], clip=OBS_CLIP)
    register_observation(TRACKING_OBSERVATION, fn, n_x=len(TRACK_STATE_NAMES), obs_dim=width)


def tracking_plant(dt=TRACK_DT, substeps=5, k_v=K_V, k_swing=K_SWING, v_max=V_MAX,
                   ref=None, wind=None, params=None, g=G, f_max=F_MAX,
                   alpha_max=ALPHA_MAX, **kwargs):
    """Velocity-commanded slung load with reference and clock.

    The action is a velocity command :math:`v_c` (saturated to
    :math:`\\pm v_{max}` per axis), tracked by a proportional inner loop with
    load-swing damping, as a rig's on-board velocity controller does:

    .. math::

        F = \\operatorname{sat}\\Big(M\\big(g e_z + k_v (v_c - \\dot p)\\big)
            + k_s M\\, \\dot r\\Big), \\qquad f = F + w(t)

    with :math:`M = m_q + m_l`, :math:`\\dot r` the load's velocity relative
    to the quadrotor (measured by motion capture on the rig) and
    :math:`w(t)` the wind of :func:`gust_wind`.  Near hover the swing term
    adds damping :math:`k_s M / m_q` to :math:`\\ddot\\alpha`.  The force
    enters the exact model of :func:`plant`; the state is augmented with the
    reference generator and a clock (:func:`ferl_ctrl.rl.tracking.augment_plant`),
    so the closed loop is time-invariant.

    Parameters
    ----------
    dt : float, optional
        Agent sample time (s), 0.05.
    substeps : int, optional
        RK4 substeps per sample (5: 0.01 s, as :func:`plant`'s 2 x 0.01 s).
    k_v, k_swing : float, optional
        Inner-loop gains (1/s), :data:`~ferl_ctrl.models.slung_load.tracking.K_V` and
        :data:`~ferl_ctrl.models.slung_load.tracking.K_SWING`.
    v_max : float, optional
        Velocity-command limit (m/s); also ``input_bounds``.
    ref : HarmonicReference, optional
        The reference (:func:`reference` by default).
    wind : dict, optional
        A :func:`gust_wind` profile; no wind by default.
    params : dict, optional
        Default parameters (:data:`~ferl_ctrl.models.slung_load.dynamics.NOMINAL` otherwise).
    g, f_max, alpha_max : float, optional
        As in :func:`plant`.

    Returns
    -------
    ferl_ctrl.Plant
        States :data:`~ferl_ctrl.models.slung_load.tracking.TRACK_STATE_NAMES`, inputs
        :data:`~ferl_ctrl.models.slung_load.tracking.TRACK_INPUT_NAMES`, parameters
        :data:`~ferl_ctrl.models.slung_load.dynamics.PARAM_NAMES`, outputs ``tension``, ``Fx``,
        ``Fy``, ``Fz`` (the saturated commanded force), ``wx``, ``wy``, ``wz``.

    Examples
    --------
    >>> pl = tracking_plant()
    >>> x0 = tracking_x0()
    >>> x1 = pl.step(x0, [0.2, 0.0, 0.0])               # command 0.2 m/s in x
    >>> x1[[0, 5, 16]].round(4).tolist()                # x, vx, clock
    [0.0007, 0.0284, 0.05]
    """
    from ferl_ctrl.rl.tracking import augment_plant

    no_extra_kwargs(kwargs, "slung_load.tracking_plant")
    k_v = positive(k_v, "k_v")
    k_swing = positive(k_swing, "k_swing", strict=False)
    v_max = positive(v_max, "v_max")
    f_max = positive(f_max, "f_max")
    g = positive(g, "g")
    alpha_max = positive(alpha_max, "alpha_max")
    if alpha_max >= np.pi / 2:
        raise FerlValueError(f"alpha_max must lie in (0, pi/2) rad, got {alpha_max!r}")
    ref = reference() if ref is None else ref
    if wind is not None:
        wind = _check_wind(wind)
    x = ca.SX.sym("x", 10)
    u = ca.SX.sym("v_cmd", 3)
    p = ca.SX.sym("p", 3)
    t = ca.SX.sym("t")
    m_q, m_l, L = p[0], p[1], p[2]
    M = m_q + m_l
    a, b, ad, bd = x[3], x[4], x[8], x[9]
    sa, cos_a, sb, cb = ca.sin(a), ca.cos(a), ca.sin(b), ca.cos(b)
    rdot = (L * cos_a * ad, L * (cos_a * cb * bd - sa * sb * ad),
            L * (sa * cb * ad + cos_a * sb * bd))
    vc = [ca.fmin(ca.fmax(u[i], -v_max), v_max) for i in range(3)]
    raw = [M * k_v * (vc[i] - x[5 + i]) + k_swing * M * rdot[i] for i in range(3)]
    raw[2] = raw[2] + M * g
    lo, hi = (-f_max, -f_max, 0.0), (f_max, f_max, f_max)
    force = [ca.fmin(ca.fmax(raw[i], lo[i]), hi[i]) for i in range(3)]
    w = _wind_expr(wind, t, ca) if wind is not None else [ca.SX(0.0)] * 3
    f = tuple(force[i] + w[i] for i in range(3))
    pdd, add, bdd, tension = _equations(x[0:5], x[5:10], f, (m_q, m_l, L), g)
    xdot = ca.vertcat(x[5:10], *pdd, add, bdd)
    outputs = {"tension": tension, "Fx": force[0], "Fy": force[1], "Fz": force[2],
               "wx": w[0], "wy": w[1], "wz": w[2]}
    defaults = {**NOMINAL, **dict(params or {})}
    pl = augment_plant(
        "slung_load_tracking", x, u, p, xdot, ref, t, STATE_NAMES, TRACK_INPUT_NAMES,
        PARAM_NAMES, default_params=defaults, default_space=default_space(), dt=dt,
        substeps=substeps, outputs=outputs, input_bounds=([-v_max] * 3, [v_max] * 3),
        valid=alpha_max - ca.fabs(x[3]),
        description=(f"velocity-commanded slung load (k_v {k_v:g}, k_swing {k_swing:g}, "
                     f"|v_c| <= {v_max:g} m/s) tracking a reference"
                     + (", with wind" if wind is not None else "")),
        constants={"k_v": k_v, "k_swing": k_swing, "v_max": v_max, "g": g, "f_max": f_max,
                   "alpha_max": alpha_max, "reference": ref, "wind": wind},
    )
    register_tracking_observation()
    return pl


def tracking_x0(ref=None, t0=0.0):
    """Start state: hovering at rest on the reference at time ``t0``.

    Examples
    --------
    >>> tracking_x0()[[0, 1, 2, 10, 11, 12, 16]].round(3).tolist()
    [0.0, 0.0, 1.2, 0.0, 0.0, 1.2, 0.0]
    """
    ref = reference() if ref is None else ref
    t0 = finite_scalar(t0, "t0")
    x0 = np.zeros(len(TRACK_STATE_NAMES))
    x0[0:3] = ref.position(t0)
    x0[10:16] = ref.initial_state(t0)
    x0[16] = t0
    return x0


def tracking_task(L=0.5, steps=400, position_cost=10.0, velocity_cost=0.5, swing_cost=0.5,
                  action_cost=0.01, error_scale=ERROR_SCALE, penalty="abs",
                  success_tol=0.05, success_time=10.0, dt=TRACK_DT, k_v=K_V, k_swing=K_SWING,
                  v_max=V_MAX, period=REFERENCE_PERIOD, **kwargs):
    """The paper's training task: track the reference at length L.

    **Action.** A velocity command :math:`v_c \\in [-v_{max}, v_{max}]^3`
    (normalised to [-1, 1] by the environments), tracked by the inner loop of
    :func:`tracking_plant` (the paper: "velocity control of the quadrotor").

    **Observation** (:data:`~ferl_ctrl.models.slung_load.tracking.TRACKING_OBSERVATION`,
    13 values):
    :math:`[p - r,\\ \\dot p - v_r,\\ v_r,\\ \\alpha, \\beta, \\dot\\alpha, \\dot\\beta]`,
    the two errors clipped to :math:`\\pm`
    :data:`~ferl_ctrl.models.slung_load.tracking.OBS_CLIP` per axis.

    **Reward.**

    .. math::

        r_t = -\\big(w_p \\rho(\\lVert p - r \\rVert) + w_v \\rho(\\lVert \\dot p - v_r \\rVert)
            + w_s (\\alpha^2 + \\beta^2) + w_u \\lVert v_c \\rVert^2\\big),
            \\qquad \\rho(n) = \\frac{n}{1 + n / c}

    on the error norms (``penalty="abs"``, the default; ``"square"`` puts
    :math:`\\lVert e \\rVert^2 / (1 + \\lVert e \\rVert^2 / c^2)` instead), with
    :math:`c` = ``error_scale``: a constant pull near the reference, bounded
    far from it (see :class:`~ferl_ctrl.rl.tracking.TrackingTask`).

    **Episode.** ``steps`` samples of ``dt`` (400 x 0.05 s = 20 s, the
    pendulum's) from hover on the reference (:func:`tracking_x0`); success:
    3-D RMSE at most ``success_tol`` over the last ``success_time`` seconds.

    Parameters
    ----------
    L : float, optional
        Cable length of the plant's defaults (the trainer's centres override it).
    steps : int, optional
    position_cost, velocity_cost, swing_cost, action_cost : float, optional
        :math:`w_p, w_v, w_s, w_u`.
    error_scale : float or None, optional
        :math:`c` of the bounded penalty (None: unbounded).
    penalty : {"abs", "square"}, optional
        Error norms (above) or their squares.
    success_tol : float, optional
        RMSE bound (m).
    success_time : float, optional
        Final window of the success test (s).
    dt, k_v, k_swing, v_max : float, optional
        See :func:`tracking_plant`.
    period : float, optional
        Reference period (s), see :func:`reference`.

    Returns
    -------
    ferl_ctrl.rl.tracking.TrackingTask

    Examples
    --------
    >>> task = tracking_task(L=1.0)
    >>> task.n_obs, task.u_max.tolist(), task.steps
    (13, [1.0, 1.0, 1.0], 400)
    >>> x0 = task.x0[None]
    >>> round(float(task.reward(x0, np.zeros((1, 3)))[0]), 4)   # v_ref(0) = (0.25, 0.25, 0)
    -0.1311
    """
    from ferl_ctrl.rl.tracking import TrackingTask

    no_extra_kwargs(kwargs, "slung_load.tracking_task")
    L = positive(L, "L")
    factory = (tracking_task,
               {"L": L, "steps": steps, "position_cost": position_cost,
                "velocity_cost": velocity_cost, "swing_cost": swing_cost,
                "action_cost": action_cost, "error_scale": error_scale, "penalty": penalty,
                "success_tol": success_tol,
                "success_time": success_time, "dt": dt, "k_v": k_v, "k_swing": k_swing,
                "v_max": v_max, "period": period})
    ref = reference(period)
    pl = tracking_plant(dt=dt, k_v=k_v, k_swing=k_swing, v_max=v_max, ref=ref,
                        params={"L": L})
    state_cost = np.zeros(len(TRACK_STATE_NAMES))
    state_cost[[3, 4]] = positive(swing_cost, "swing_cost", strict=False)
    window = max(1, min(int(round(positive(success_time, "success_time") / pl.dt)),
                        positive_int(steps, "steps")))
    n = len(STATE_NAMES)
    return TrackingTask(
        name=f"slung_load_tracking_L{L:g}", plant=pl, x0=tracking_x0(ref), steps=steps,
        observation=TRACKING_OBSERVATION, state_cost=state_cost,
        input_cost=positive(action_cost, "action_cost", strict=False), success_tol=success_tol,
        success_window=window, factory=factory, position_states=(0, 1, 2),
        reference_states=(n, n + 1, n + 2), velocity_states=(5, 6, 7),
        reference_velocity_states=(n + 3, n + 4, n + 5), position_cost=position_cost,
        velocity_cost=velocity_cost, error_scale=error_scale, penalty=penalty,
    )

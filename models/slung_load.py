"""Quadrotor with a slung load on a rigid cable: the exact model.

The quadrotor is a point mass :math:`m_q` at :math:`p = (x, y, z)` (z up,
gravity :math:`-g e_z`), driven by a world-frame force :math:`F` (the thrust
vector) plus a disturbance force :math:`w` (wind).  A point load :math:`m_l`
hangs on a massless rigid cable of length :math:`L` from the quadrotor's centre
of gravity, at offset

.. math::

    r = p_l - p = L \\begin{bmatrix} \\sin\\alpha \\\\ \\cos\\alpha\\sin\\beta \\\\
        -\\cos\\alpha\\cos\\beta \\end{bmatrix}, \\qquad
    |\\dot r|^2 = L^2 (\\dot\\alpha^2 + \\cos^2\\!\\alpha\\,\\dot\\beta^2),

:math:`\\alpha` the swing in the x-z plane and :math:`\\beta` the tilt of that
plane about the x axis.  With :math:`M = m_q + m_l` and the total force
:math:`f = \\operatorname{sat}(F) + w`:

.. math::

    \\ddot\\alpha &= -\\frac{f_x \\cos\\alpha - f_y \\sin\\alpha\\sin\\beta
        + f_z \\sin\\alpha\\cos\\beta}{m_q L} - \\dot\\beta^2 \\sin\\alpha\\cos\\alpha \\\\
    \\ddot\\beta &= \\frac{1}{\\cos\\alpha}\\Big(2\\dot\\alpha\\dot\\beta\\sin\\alpha
        - \\frac{f_y\\cos\\beta + f_z\\sin\\beta}{m_q L}\\Big) \\\\
    \\ddot p &= \\frac{f - m_l \\ddot r}{M} - g e_z
        = \\frac{f + T r / L}{m_q} - g e_z, \\qquad
    T = \\frac{m_l}{M}\\Big(\\frac{m_q |\\dot r|^2}{L} - \\frac{f \\cdot r}{L}\\Big)

with :math:`\\ddot r` the second derivative of the offset above (its three
components are written out in ``shared/reference/slung_load.md``) and
:math:`T` the cable tension (an extra output, ``"tension"``).  These are the
exact equations of motion; the paper's printed near-hover equations have sign
errors (listed in the user guide, "Plant models").  The angular equations do
not depend on :math:`m_l` or :math:`g`.

**How it is built and checked.**  The closed forms above are implemented
directly in CasADi ``SX``.  ``tests/test_slung_load.py`` verifies them against
the Euler-Lagrange equations derived symbolically from the Lagrangian
:math:`\\mathcal L = \\tfrac12 m_q|\\dot p|^2 + \\tfrac12 m_l|\\dot p + \\dot r|^2
- M g z - m_l g r_z` with CasADi Jacobians (accelerations agree to 1e-10 at
random states), against an independent Cartesian model whose cable tension
comes from the rigid-cable constraint, and through the conserved quantities
(:math:`E - f \\cdot p` for constant :math:`f`, momentum rate
:math:`f - M g e_z`).

**Choices** (see "Deviations from the paper"):

* parameters ``("m_q", "m_l", "L")``; the paper's rig is :data:`NOMINAL`
  (QDrone 1.264 kg, steel load 62 g, cable 0.75 m; the policies are trained at
  0.5 m and 1.0 m).  :func:`default_space` varies ``L`` over [0.5, 1.0] m and
  keeps narrow boxes (about +-5 %) around the rig's masses, since
  :class:`ferl_ctrl.ParameterSpace` needs ``low < high``;
* the commanded force is saturated *inside* the dynamics (like the pendulum's
  torque) to the box :math:`|F_x|, |F_y| \\le F_{max}`,
  :math:`0 \\le F_z \\le F_{max}`, :math:`F_{max} = 1.9\\, m_q g` (the QDrone's
  thrust-to-weight ratio, :data:`F_MAX` = 23.56 N); a box, not the thrust
  cone, so that it equals ``Plant.input_bounds``.  The wind is not saturated.
  ``plant(saturate=False)`` removes the saturation;
* sample time :data:`DT` = 0.02 s (50 Hz agent rate; the rig's motion capture
  runs at 250 Hz) with 2 RK4 substeps: over 5 s of a 0.5 rad swing at
  L = 0.5 m the discrete step stays within 2e-6 of CVODES (tested, bound 1e-5;
  ``substeps=4`` gives 1.3e-7);
* the chart is singular at :math:`\\cos\\alpha = 0`: states with
  :math:`|\\alpha| > 80^\\circ` are outside the model's valid region
  (``Plant(valid=...)``), so :meth:`ferl_ctrl.Plant.step` raises
  :class:`ferl_ctrl.FerlValueError` and :func:`ferl_ctrl.rollout` ends the
  episode.  A slack cable (:math:`T < 0`) is reported by the ``tension``
  output, not guarded.  No state is wrapped.

Examples
--------
>>> import numpy as np
>>> from ferl_ctrl.models import slung_load
>>> plant = slung_load.plant()
>>> plant.state_names
('x', 'y', 'z', 'alpha', 'beta', 'vx', 'vy', 'vz', 'alpha_dot', 'beta_dot')
>>> plant.input_names, plant.param_names
(('Fx', 'Fy', 'Fz', 'wx', 'wy', 'wz'), ('m_q', 'm_l', 'L'))
>>> u0 = slung_load.hover_input()
>>> float(np.abs(plant.rhs(np.zeros(10), u0)).max())
0.0
>>> plant.outputs(np.zeros(10), u0).round(4)     # tension at hover: m_l g
array([0.6082])
"""

import casadi as ca
import numpy as np

from ferl_ctrl._validate import _show, batch, no_extra_kwargs, positive, positive_int
from ferl_ctrl.exceptions import FerlDimension, FerlValueError
from ferl_ctrl.params import ParameterSpace, as_param_array
from ferl_ctrl.plant import Plant

__all__ = [
    "G",
    "M_Q",
    "M_L",
    "L_NOMINAL",
    "CABLE_LENGTHS",
    "NOMINAL",
    "THRUST_TO_WEIGHT",
    "F_MAX",
    "DT",
    "ALPHA_MAX",
    "STATE_NAMES",
    "INPUT_NAMES",
    "PARAM_NAMES",
    "default_space",
    "plant",
    "hover_force",
    "hover_input",
    "load_position",
    "angles_from_load",
    "energy",
    "momentum",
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

G = 9.81
"""Gravitational acceleration (m/s^2)."""
M_Q = 1.264
"""Mass of the paper's quadrotor, the Quanser QDrone (kg)."""
M_L = 0.062
"""Mass of the paper's mild-steel load (kg)."""
L_NOMINAL = 0.75
"""Cable length of the paper's test flights (m)."""
CABLE_LENGTHS = (0.5, 0.75, 1.0)
"""Cable lengths of the paper: the two training lengths and the test length (m)."""
NOMINAL = {"m_q": M_Q, "m_l": M_L, "L": L_NOMINAL}
"""The paper's rig (the default parameters)."""
THRUST_TO_WEIGHT = 1.9
"""Thrust-to-weight ratio of the QDrone (weight of the quadrotor alone)."""
F_MAX = THRUST_TO_WEIGHT * M_Q * G
"""Force limit per axis (N): ``THRUST_TO_WEIGHT * M_Q * G`` = 23.56 N."""
DT = 0.02
"""Default agent sample time (s), 50 Hz."""
ALPHA_MAX = float(np.deg2rad(80.0))
"""Largest swing angle :math:`|\\alpha|` of the valid region (rad), 80 degrees."""
STATE_NAMES = ("x", "y", "z", "alpha", "beta", "vx", "vy", "vz", "alpha_dot", "beta_dot")
"""State names, in order."""
INPUT_NAMES = ("Fx", "Fy", "Fz", "wx", "wy", "wz")
"""Input names: commanded world-frame force, then the wind force."""
PARAM_NAMES = ("m_q", "m_l", "L")
"""Parameter names, in order."""


def default_space():
    """The default box: L in [0.5, 1] m, masses within about 5 %.

    Returns
    -------
    ferl_ctrl.ParameterSpace
        ``m_q`` in [1.2, 1.33] kg, ``m_l`` in [0.055, 0.07] kg and ``L`` in
        [0.5, 1.0] m (the paper varies the cable length only).

    Examples
    --------
    >>> default_space()
    ParameterSpace(m_q=(1.2, 1.33), m_l=(0.055, 0.07), L=(0.5, 1))
    """
    return ParameterSpace(m_q=(1.2, 1.33), m_l=(0.055, 0.07), L=(0.5, 1.0))


# ---------------------------------------------------------------------- symbolic model
def _offset(a, b, L):
    """Cable offset r = p_load - p (NumPy arrays)."""
    sa, ca_, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    return L * sa, L * ca_ * sb, -L * ca_ * cb


def _equations(q, qd, f, prm, g):
    """Exact accelerations and tension as CasADi expressions.

    ``q = (x, y, z, a, b)``, ``qd`` its rates, ``f`` the total force (3),
    ``prm = (m_q, m_l, L)``.  Returns ``(pdd (3,), add, bdd, T)``.
    """
    a, b = q[3], q[4]
    ad, bd = qd[3], qd[4]
    m_q, m_l, L = prm
    M = m_q + m_l
    fx, fy, fz = f
    sa, cos_a, sb, cb = ca.sin(a), ca.cos(a), ca.sin(b), ca.cos(b)
    mqL = m_q * L
    add = -(fx * cos_a - fy * sa * sb + fz * sa * cb) / mqL - bd**2 * sa * cos_a
    bdd = (2 * ad * bd * sa - (fy * cb + fz * sb) / mqL) / cos_a
    rdd_x = L * (add * cos_a - ad**2 * sa)
    rdd_y = L * (bdd * cos_a * cb - add * sa * sb - (ad**2 + bd**2) * cos_a * sb
                 - 2 * ad * bd * sa * cb)
    rdd_z = L * (add * sa * cb + bdd * cos_a * sb + (ad**2 + bd**2) * cos_a * cb
                 - 2 * ad * bd * sa * sb)
    pdd = ((fx - m_l * rdd_x) / M, (fy - m_l * rdd_y) / M, (fz - m_l * rdd_z) / M - g)
    rx, ry, rz = L * sa, L * cos_a * sb, -L * cos_a * cb
    rd2 = L**2 * (ad**2 + cos_a**2 * bd**2)
    tension = m_l / M * (m_q * rd2 / L - (fx * rx + fy * ry + fz * rz) / L)
    return pdd, add, bdd, tension


def plant(dt=DT, substeps=2, g=G, f_max=F_MAX, saturate=True, alpha_max=ALPHA_MAX,
          **kwargs):
    """Build the quadrotor-slung-load :class:`ferl_ctrl.Plant`.

    Parameters
    ----------
    dt : float, optional
        Sample time of the discrete step (s); 0.02 by default.
    substeps : int, optional
        RK4 substeps per sample (2: step 0.01 s, within 2e-6 of CVODES
        over 5 s of a 0.5 rad swing at L = 0.5 m).
    g : float, optional
        Gravitational acceleration (m/s^2).
    f_max : float, optional
        Force limit (N): :math:`|F_x|, |F_y| \\le f_{max}` and
        :math:`0 \\le F_z \\le f_{max}`; :data:`F_MAX` (thrust-to-weight 1.9
        of the 1.264 kg QDrone) by default.  Also ``input_bounds``.
    saturate : bool, optional
        Saturate the commanded force inside the dynamics (default).  The wind
        inputs are never saturated.
    alpha_max : float, optional
        Bound of the valid region :math:`|\\alpha| \\le \\alpha_{max}` (rad),
        in (0, pi/2); 80 degrees by default.

    Returns
    -------
    ferl_ctrl.Plant
        States :data:`STATE_NAMES`, inputs :data:`INPUT_NAMES`, parameters
        :data:`PARAM_NAMES`, extra output ``"tension"`` (N).

    Raises
    ------
    FerlValueError
        Non-positive or non-finite ``dt``, ``g``, ``f_max``; ``alpha_max``
        outside (0, pi/2).
    FerlArgument
        Unknown keyword, or a non-integer ``substeps``.

    Examples
    --------
    >>> import numpy as np
    >>> p = plant()
    >>> x0 = np.zeros(10); x0[3] = 0.1                  # load swung 0.1 rad in x-z
    >>> x1 = p.step(x0, hover_input(), {"L": 0.5})
    >>> x1[[0, 3, 8]].round(4)                        # x, alpha, alpha_dot
    array([ 0.    ,  0.0996, -0.041 ])
    >>> p.input_bounds[1][:3].round(2)
    array([23.56, 23.56, 23.56])
    """
    no_extra_kwargs(kwargs, "slung_load.plant")
    dt = positive(dt, "dt")
    substeps = positive_int(substeps, "substeps")
    g = positive(g, "g")
    f_max = positive(f_max, "f_max")
    alpha_max = positive(alpha_max, "alpha_max")
    if alpha_max >= np.pi / 2:
        raise FerlValueError(
            f"alpha_max must lie in (0, pi/2) rad (the chart is singular at pi/2), "
            f"got {alpha_max!r}"
        )
    saturate = bool(saturate)

    x = ca.SX.sym("x", 10)
    u = ca.SX.sym("u", 6)
    p = ca.SX.sym("p", 3)
    q, qd = x[0:5], x[5:10]
    if saturate:
        cmd = (ca.fmin(ca.fmax(u[0], -f_max), f_max), ca.fmin(ca.fmax(u[1], -f_max), f_max),
               ca.fmin(ca.fmax(u[2], 0.0), f_max))
    else:
        cmd = (u[0], u[1], u[2])
    f = tuple(cmd[i] + u[3 + i] for i in range(3))
    pdd, add, bdd, tension = _equations(q, qd, f, (p[0], p[1], p[2]), g)
    xdot = ca.vertcat(qd, *pdd, add, bdd)
    lo = [-f_max, -f_max, 0.0, -np.inf, -np.inf, -np.inf]
    hi = [f_max, f_max, f_max, np.inf, np.inf, np.inf]
    pl = Plant(
        "slung_load", x, u, p, xdot,
        state_names=STATE_NAMES, input_names=INPUT_NAMES, param_names=PARAM_NAMES,
        default_params=NOMINAL, default_space=default_space(), dt=dt, substeps=substeps,
        outputs={"tension": tension}, input_bounds=(lo, hi),
        valid=alpha_max - ca.fabs(x[3]),
        description=(f"quadrotor + slung load (exact), force limit {f_max:.4g} N, "
                     f"|alpha| <= {np.rad2deg(alpha_max):.4g} deg"),
    )
    pl.g = g
    pl.f_max = f_max
    pl.alpha_max = alpha_max
    pl.saturate = saturate
    return pl


# ---------------------------------------------------------------------- numeric helpers
def _params(p, n=1, where="slung_load parameters"):
    """(N, 3) parameter array from a dict (defaults filled in) or an array."""
    if p is None:
        p = {}
    if isinstance(p, dict):
        unknown = sorted(set(p) - set(PARAM_NAMES))
        if unknown:
            raise FerlDimension(
                f"{where}: unknown name(s) {unknown}; accepted {list(PARAM_NAMES)}"
            )
        p = {**NOMINAL, **p}
    arr, _ = as_param_array(p, PARAM_NAMES, where=where)
    if np.any(arr <= 0):
        raise FerlValueError(f"{where} must be > 0 (names {PARAM_NAMES}), got {_show(arr)}")
    if arr.shape[0] == 1 and n > 1:
        arr = np.repeat(arr, n, axis=0)
    elif arr.shape[0] != n and n > 1:
        raise FerlDimension(f"{where}: {arr.shape[0]} rows of parameters for {n} states")
    return arr


def _states(x, p):
    xb, single = batch(x, len(STATE_NAMES), "x")
    pb = _params(p, xb.shape[0])
    if pb.shape[0] != xb.shape[0]:
        xb, single = np.repeat(xb, pb.shape[0], axis=0), False
    return xb, pb, single


def hover_force(p=None, g=G):
    """Hover force :math:`F = (0, 0, M g)`, M = m_q + m_l.

    Parameters
    ----------
    p : dict or array_like, optional
        Parameters (dict subset of :data:`PARAM_NAMES`, the rest from
        :data:`NOMINAL`), or an array (3,) / (N, 3).
    g : float, optional
        Gravitational acceleration.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)

    Examples
    --------
    >>> hover_force({"m_q": 1.0, "m_l": 0.3}).round(3)
    array([ 0.   ,  0.   , 12.753])
    """
    g = positive(g, "g")
    single = p is None or isinstance(p, dict) and all(np.ndim(v) == 0 for v in p.values()) \
        or np.ndim(p) == 1
    pb = _params(p)
    out = np.zeros((pb.shape[0], 3))
    out[:, 2] = (pb[:, 0] + pb[:, 1]) * g
    return out[0] if single else out


def hover_input(p=None, g=G):
    """Full plant input at hover: ``hover_force`` and zero wind.

    Parameters
    ----------
    p : dict or array_like, optional
        Parameters (see :func:`hover_force`).
    g : float, optional
        Gravitational acceleration.

    Returns
    -------
    ndarray, shape (6,) or (N, 6)

    Examples
    --------
    >>> hover_input().round(3)
    array([ 0.   ,  0.   , 13.008,  0.   ,  0.   ,  0.   ])
    """
    f = hover_force(p, g)
    return np.concatenate([f, np.zeros_like(f)], axis=-1)


def load_position(x, p=None):
    """Load position :math:`p + r(\\alpha, \\beta)` from the plant state.

    Parameters
    ----------
    x : array_like, (10,) or (N, 10)
        Plant states.
    p : dict or array_like, optional
        Parameters (only ``L`` is used).

    Returns
    -------
    ndarray, shape (3,) or (N, 3)

    Examples
    --------
    >>> load_position([1.0, 2.0, 3.0, 0, 0, 0, 0, 0, 0, 0], {"L": 0.5})
    array([1. , 2. , 2.5])
    """
    xb, pb, single = _states(x, p)
    r = np.stack(_offset(xb[:, 3], xb[:, 4], pb[:, 2]), axis=1)
    out = xb[:, :3] + r
    return out[0] if single else out


def angles_from_load(p_load, p_quad, L=None):
    """Swing angles from measured load and quadrotor positions.

    .. math::

        \\alpha = \\arcsin(r_x / L), \\qquad \\beta = \\operatorname{atan2}(r_y, -r_z),
        \\qquad r = p_l - p

    Parameters
    ----------
    p_load, p_quad : array_like, (3,) or (N, 3)
        Positions of the load and of the quadrotor (m).
    L : float or array_like, optional
        Cable length.  By default the measured distance :math:`|r|`, which
        keeps :math:`|r_x / L| \\le 1` under measurement noise.

    Returns
    -------
    alpha, beta : float or ndarray (N,)

    Raises
    ------
    FerlValueError
        If :math:`|r_x| > L` (by more than 1e-9 L) or the positions coincide.

    Examples
    --------
    >>> x = np.array([0, 0, 1.0, 0.3, -0.2, 0, 0, 0, 0, 0])
    >>> a, b = angles_from_load(load_position(x), x[:3])
    >>> round(a, 12), round(b, 12)
    (0.3, -0.2)
    """
    pl, single = batch(p_load, 3, "p_load")
    pq, single_q = batch(p_quad, 3, "p_quad")
    single = single and single_q
    r = pl - pq
    dist = np.linalg.norm(r, axis=1)
    if L is None:
        Lv = dist
    else:
        Lv = np.broadcast_to(np.asarray(L, dtype=float), dist.shape)
        if not np.all(np.isfinite(Lv)) or np.any(Lv <= 0):
            raise FerlValueError(f"L must be finite and > 0, got {_show(L)}")
    if np.any(Lv <= 0):
        raise FerlValueError("load and quadrotor positions coincide: the angles are undefined")
    s = r[:, 0] / Lv
    if np.any(np.abs(s) > 1 + 1e-9):
        raise FerlValueError(
            f"|r_x| = {_show(np.abs(r[:, 0]))} exceeds the cable length {_show(Lv)}"
        )
    alpha = np.arcsin(np.clip(s, -1.0, 1.0))
    beta = np.arctan2(r[:, 1], -r[:, 2])
    return (float(alpha[0]), float(beta[0])) if single else (alpha, beta)


def energy(x, p=None, g=G):
    """Total mechanical energy of quadrotor and load.

    .. math::

        E = \\tfrac12 m_q |\\dot p|^2 + \\tfrac12 m_l |\\dot p + \\dot r|^2
            + M g z + m_l g r_z

    For a constant total force :math:`f`, :math:`E - f \\cdot p` is conserved.

    Parameters
    ----------
    x : array_like, (10,) or (N, 10)
        Plant states.
    p : dict or array_like, optional
        Parameters.
    g : float, optional
        Gravitational acceleration.

    Returns
    -------
    float or ndarray (N,)

    Examples
    --------
    >>> round(energy(np.zeros(10), {"m_q": 1.0, "m_l": 0.5, "L": 1.0}, g=10.0), 12)
    -5.0
    """
    g = positive(g, "g")
    xb, pb, single = _states(x, p)
    m_q, m_l = pb[:, 0], pb[:, 1]
    v, rd = xb[:, 5:8], _offset_rate(xb, pb[:, 2])
    rz = _offset(xb[:, 3], xb[:, 4], pb[:, 2])[2]
    e = 0.5 * m_q * np.sum(v**2, axis=1) + 0.5 * m_l * np.sum((v + rd) ** 2, axis=1) \
        + (m_q + m_l) * g * xb[:, 2] + m_l * g * rz
    return float(e[0]) if single else e


def momentum(x, p=None):
    """Total linear momentum :math:`m_q \\dot p + m_l (\\dot p + \\dot r)`.

    Its rate is exactly :math:`f - M g e_z` (f the total force).

    Parameters
    ----------
    x : array_like, (10,) or (N, 10)
        Plant states.
    p : dict or array_like, optional
        Parameters.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)

    Examples
    --------
    >>> momentum([0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0], {"m_q": 1.0, "m_l": 0.5})
    array([1.5, 0. , 0. ])
    """
    xb, pb, single = _states(x, p)
    out = (pb[:, 0] + pb[:, 1])[:, None] * xb[:, 5:8] + pb[:, 1][:, None] * \
        _offset_rate(xb, pb[:, 2])
    return out[0] if single else out


def _offset_rate(xb, L):
    a, b, ad, bd = xb[:, 3], xb[:, 4], xb[:, 8], xb[:, 9]
    sa, cos_a, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    return np.stack([L * cos_a * ad,
                     L * (cos_a * cb * bd - sa * sb * ad),
                     L * (sa * cb * ad + cos_a * sb * bd)], axis=1)


# ====================================================================== tracking task
# Velocity-level action model, reference generator, wind, and the training task of
# the paper's experiment ("Real-World Experiments").  Everything below is one CasADi
# model: inner velocity loop -> saturated force -> exact dynamics above, augmented
# with the reference generator and a clock (ferl_ctrl.rl.tracking).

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
"""States of :func:`tracking_plant`: the plant's, the reference and its rate, the clock."""
TRACK_INPUT_NAMES = ("vx_cmd", "vy_cmd", "vz_cmd")
"""Inputs of :func:`tracking_plant`: the velocity command (the policy's action)."""
OBS_CLIP = 1.0
"""Clip of the position (m) and velocity (m/s) errors in the observation."""
ERROR_SCALE = 1.0
"""Scale c (m, m/s) of the bounded error penalty of :func:`tracking_task`."""
TRACKING_OBSERVATION = "slung_load_tracking"
"""Name of the tracking observation (13 values, see :func:`tracking_task`)."""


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

    return {"start": float(start), "mean": list(_vec3(mean, "mean")),
            "gust": list(_vec3(gust, "gust")), "period": positive(period, "period"),
            "ramp": positive(ramp, "ramp")}


def _wind_expr(wind, t, lib):
    s = lib.fmin(lib.fmax((t - wind["start"]) / wind["ramp"], 0.0), 1.0)
    shape = 0.5 * (1 - lib.cos(2 * np.pi * (t - wind["start"]) / wind["period"]))
    return [s * (wind["mean"][i] + wind["gust"][i] * shape) for i in range(3)]


def wind_force(wind, t):
    """Wind force (T, 3) of a :func:`gust_wind` profile at ``t``."""
    t = np.asarray(t, dtype=float)

    class _np:
        fmin, fmax, cos = np.minimum, np.maximum, np.cos

    return np.stack(np.broadcast_arrays(*_wind_expr(wind, t, _np)), axis=-1)


def _register_tracking_observation():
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
        Inner-loop gains (1/s), :data:`K_V` and :data:`K_SWING`.
    v_max : float, optional
        Velocity-command limit (m/s); also ``input_bounds``.
    ref : HarmonicReference, optional
        The reference (:func:`reference` by default).
    wind : dict, optional
        A :func:`gust_wind` profile; no wind by default.
    params : dict, optional
        Default parameters (:data:`NOMINAL` otherwise).
    g, f_max, alpha_max : float, optional
        As in :func:`plant`.

    Returns
    -------
    ferl_ctrl.Plant
        States :data:`TRACK_STATE_NAMES`, inputs :data:`TRACK_INPUT_NAMES`,
        parameters :data:`PARAM_NAMES`, outputs ``tension``, ``Fx``, ``Fy``,
        ``Fz`` (the saturated commanded force), ``wx``, ``wy``, ``wz``.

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
        unknown = sorted(set(wind) - {"start", "mean", "gust", "period", "ramp"})
        if unknown or len(wind) != 5:
            raise FerlValueError(f"wind must be a gust_wind() profile, got {wind!r}")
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
    )
    pl.k_v, pl.k_swing, pl.v_max, pl.g, pl.f_max = k_v, k_swing, v_max, g, f_max
    pl.alpha_max, pl.reference, pl.wind = alpha_max, ref, wind
    _register_tracking_observation()
    return pl


def tracking_x0(ref=None, t0=0.0):
    """Start state: hovering at rest on the reference at time ``t0``.

    Examples
    --------
    >>> tracking_x0()[[0, 1, 2, 10, 11, 12, 16]].round(3).tolist()
    [0.0, 0.0, 1.2, 0.0, 0.0, 1.2, 0.0]
    """
    ref = reference() if ref is None else ref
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

    **Observation** (:data:`TRACKING_OBSERVATION`, 13 values):
    :math:`[p - r,\\ \\dot p - v_r,\\ v_r,\\ \\alpha, \\beta, \\dot\\alpha, \\dot\\beta]`,
    the two errors clipped to :math:`\\pm` :data:`OBS_CLIP` per axis.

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
    factory = ("ferl_ctrl.models.slung_load", "tracking_task",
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

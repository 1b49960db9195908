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
  0.5 m and 1.0 m).  :func:`~ferl_ctrl.models.slung_load.default_space` varies ``L`` over
  [0.5, 1.0] m and keeps narrow boxes (about +-5 %) around the rig's masses, since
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

from ferl_ctrl.checks import _show, batch, no_extra_kwargs, positive, positive_int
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
        :math:`0 \\le F_z \\le f_{max}`;
        :data:`~ferl_ctrl.models.slung_load.dynamics.F_MAX` (thrust-to-weight 1.9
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
        States :data:`~ferl_ctrl.models.slung_load.dynamics.STATE_NAMES`, inputs
        :data:`~ferl_ctrl.models.slung_load.dynamics.INPUT_NAMES`, parameters
        :data:`~ferl_ctrl.models.slung_load.dynamics.PARAM_NAMES`, extra output ``"tension"``
        (N).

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
        constants={"g": g, "f_max": f_max, "alpha_max": alpha_max, "saturate": saturate},
    )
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
        Parameters (dict subset of :data:`~ferl_ctrl.models.slung_load.dynamics.PARAM_NAMES`,
        the rest from :data:`~ferl_ctrl.models.slung_load.dynamics.NOMINAL`), or an array
        (3,) / (N, 3).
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

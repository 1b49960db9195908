"""LQR baselines: fixed, gain-scheduled, and batched design helpers.

Exported through :mod:`ferl_ctrl.baselines`.  :class:`~ferl_ctrl.LQR` designs with
``ct.dlqr`` on the plant's zero-order-hold sampled linearisation
(:meth:`ferl_ctrl.Plant.linearize` with ``dt``); :func:`~ferl_ctrl.create_gainsched_lqr_iosystem`
hands the gains designed at the cluster centres to python-control's own
``ct.create_statefbk_iosystem(..., gainsched_indices=...)``.  The batched
helpers :func:`~ferl_ctrl.baselines.linearize_batch`, :func:`~ferl_ctrl.baselines.zoh_batch` and
:func:`~ferl_ctrl.baselines.dlqr_batch`
design one LQR per plant for thousands of plants without a Python loop
(a vectorised scaling-and-squaring matrix exponential and the
structure-preserving doubling algorithm for the discrete Riccati equation;
python-control and scipy solve one Riccati equation per call, and
:func:`scipy.linalg.expm` loops over a stack in Python).

.. math::

    u_k = u_{\\rm ref} - K (x_k \\ominus x_{\\rm ref}), \\qquad
    K = (R + B_d^\\top P B_d)^{-1} B_d^\\top P A_d

with :math:`\\ominus` the difference that wraps angle states to
:math:`[-\\pi, \\pi)` and :math:`P` the stabilising solution of the discrete
algebraic Riccati equation.
"""


import casadi as ca
import control as ct
import numpy as np

from ..angles import wrap_angle
from ..checks import _show, batch, choice, finite_array, positive, signal_list
from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..plant import Plant
from ..policy import Policy, central_jacobian

__all__ = [
    "linearize_batch",
    "zoh_batch",
    "dlqr_batch",
    "LQR",
    "GainScheduledLQR",
    "create_lqr_iosystem",
    "create_gainsched_lqr_iosystem",
]


def _wrap(a):
    return wrap_angle(a)


def _check_weight(arr, name, definite):
    """Check a (..., n, n) weight is symmetric and PSD (``definite=False``) or PD.

    The message shows the offending eigenvalue.
    """
    what = "positive definite" if definite else "positive semi-definite"
    scale = max(1.0, float(np.abs(arr).max())) if arr.size else 1.0
    asym = float(np.abs(arr - np.swapaxes(arr, -1, -2)).max()) if arr.size else 0.0
    if asym > 1e-10 * scale:
        raise FerlValueError(f"{name} must be symmetric {what} ({name} = {name}^T), got "
                             f"{_show(arr)} with |{name} - {name}^T| = {asym:.3g}")
    eig = np.linalg.eigvalsh(0.5 * (arr + np.swapaxes(arr, -1, -2)))
    lo = float(eig.min()) if eig.size else 1.0
    if (lo <= 0.0) if definite else (lo < -1e-12 * scale):
        bound = "> 0" if definite else ">= 0"
        raise FerlValueError(f"{name} must be symmetric {what} (every eigenvalue {bound}), "
                             f"got {_show(arr)} with smallest eigenvalue {lo:.6g}")
    return arr


def _weight(W, n, name, definite=False):
    """A weight matrix from None (identity), a vector (diagonal) or a matrix.

    ``Q``-like weights must be symmetric positive semi-definite, ``R``-like
    (``definite=True``) symmetric positive definite.
    """
    if W is None:
        return np.eye(n)
    arr = finite_array(W, name)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.ndim == 1:
        if arr.shape != (n,):
            raise FerlDimension(f"{name} must be ({n}, {n}), a ({n},) diagonal or a scalar, "
                                f"got shape {arr.shape}")
        arr = np.diag(arr)
    if arr.shape != (n, n):
        raise FerlDimension(f"{name} must be ({n}, {n}), a ({n},) diagonal or a scalar, "
                            f"got shape {arr.shape}")
    return _check_weight(arr, name, definite)


def _indices(names, all_names, what):
    if names is None:
        return list(range(len(all_names)))
    names = signal_list(names, what)
    bad = [n for n in names if n not in all_names]
    if bad:
        raise FerlDimension(f"{what} {bad} are not among {tuple(all_names)}")
    return [all_names.index(n) for n in names]


# ------------------------------------------------------------------------------ batched design
def _check_plant(plant, where, dt=None, continuous_only=False, param_names=None):
    """``plant`` as a :class:`ferl_ctrl.Plant` (:func:`ferl_ctrl.as_plant`, once, at the entry)."""
    from ..convert import as_plant

    plant = as_plant(plant, where=where, dt=dt, param_names=param_names)
    if continuous_only and plant.discrete:
        raise FerlValueError(f"{where} needs a continuous plant (it samples the Jacobians by "
                             f"zero-order hold); {plant.name!r} is a discrete map at dt = "
                             f"{plant.dt} s: use plant.linearize(x0, u0, params) per plant")
    return plant


def linearize_batch(plant, x0, u0, params):
    """Jacobians A (N, n, n) and B (N, n, m) of a plant at N points.

    Parameters
    ----------
    plant : ferl_ctrl.Plant or continuous python-control system
    x0 : array_like, (n_x,) or (N, n_x)
    u0 : array_like, (n_u,) or (N, n_u)
    params : dict or array_like
        One parameter vector or one row per plant (``plant.param_names`` order).

    Returns
    -------
    A, B : ndarray
        Continuous-time Jacobians, one per plant (same as
        :meth:`ferl_ctrl.Plant.linearize` row by row).

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> A, B = linearize_batch(pendulum.plant(), [0.0, 0.0], [0.0], [[9.81, 1.0], [4.905, 2.0]])
    >>> A[:, 1, 0].tolist(), B[:, 1, 0].round(5).tolist()
    ([1.0, 2.0], [0.01039, 0.02078])
    """
    plant = _check_plant(plant, "linearize_batch", plant.dt if isinstance(plant, Plant) else
                         None, continuous_only=True)
    xb, ub, pb, _ = plant._xup(x0, u0, params)
    fun = getattr(plant, "_ferl_jac_fun", None)
    if fun is None:
        fun = ca.Function(f"{plant.name}_jac", [plant._x, plant._u, plant._p],
                          [ca.jacobian(plant._xdot, plant._x), ca.jacobian(plant._xdot, plant._u)])
        plant._ferl_jac_fun = fun
    n, m, N = plant.n_states, plant.n_inputs, xb.shape[0]
    Ja, Jb = (np.array(v) for v in fun(xb.T, ub.T, pb.T))
    A = Ja.reshape(n, N, n).transpose(1, 0, 2)
    B = Jb.reshape(n, N, m).transpose(1, 0, 2)
    return A, B


def zoh_batch(A, B, dt):
    """Zero-order-hold discretisation of N linear systems at once.

    Parameters
    ----------
    A : array_like, (N, n, n)
    B : array_like, (N, n, m)
    dt : float

    Returns
    -------
    Ad, Bd : ndarray
        :math:`A_d = e^{A dt}`, :math:`B_d = \\int_0^{dt} e^{A s} ds\\, B`.

    Examples
    --------
    >>> Ad, Bd = zoh_batch([[[0.0, 1.0], [0.0, 0.0]]], [[[0.0], [1.0]]], 0.1)
    >>> Ad[0].tolist(), Bd[0].round(6).tolist()
    ([[1.0, 0.1], [0.0, 1.0]], [[0.005], [0.1]])
    """
    A, B = _systems(A, B)
    dt = positive(dt, "dt")
    N, n, m = B.shape
    M = np.zeros((N, n + m, n + m))
    M[:, :n, :n] = A
    M[:, :n, n:] = B
    E = _expm_batch(M * dt)
    return E[:, :n, :n], E[:, :n, n:]


def _systems(A, B):
    """A (N, n, n) and B (N, n, m) as finite float arrays of matching shapes."""
    A = finite_array(A, "A")
    B = finite_array(B, "B")
    if A.ndim != 3 or B.ndim != 3 or A.shape[1] != A.shape[2] or B.shape[:2] != A.shape[:2] \
            or min(B.shape[1:]) < 1:
        raise FerlDimension(f"A must have shape (N, n, n) and B (N, n, m) with n, m >= 1, "
                            f"got {A.shape} and {B.shape}")
    return A, B


def _expm_batch(M, order=18):
    """Matrix exponentials of a stack (N, k, k): scaling and squaring + Taylor.

    Vectorised over the stack (:func:`scipy.linalg.expm` loops over it in Python
    and calls LAPACK per matrix); with the norm scaled below 1/2 the
    truncation error of the order-18 Taylor polynomial is below 1e-22.
    """
    norm = np.max(np.sum(np.abs(M), axis=-1), axis=-1)            # inf-norm per matrix
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.5))).astype(int)
    s_max = int(s.max()) if s.size else 0
    X = M / (2.0 ** s)[:, None, None]
    eye = np.broadcast_to(np.eye(M.shape[-1]), M.shape)
    E = eye.copy()
    term = eye.copy()
    for j in range(1, order + 1):
        term = term @ X / j
        E = E + term
    for k in range(s_max):
        sq = E @ E
        E = np.where((s > k)[:, None, None], sq, E)
    return E


def dlqr_batch(A, B, Q, R, tol=1e-12, max_iter=60):
    """Discrete LQR gains of N systems at once (doubling algorithm).

    Solves :math:`P = A^\\top P A - A^\\top P B (R + B^\\top P B)^{-1} B^\\top P A + Q`
    for every system by the structure-preserving doubling algorithm
    (quadratic convergence), batched over the first axis.

    Parameters
    ----------
    A : array_like, (N, n, n)
    B : array_like, (N, n, m)
    Q : array_like, (n, n) or (N, n, n)
    R : array_like, (m, m) or (N, m, m)
    tol : float, optional
        Relative convergence tolerance on :math:`P`.
    max_iter : int, optional

    Returns
    -------
    K : ndarray, (N, m, n)
        Gains, :math:`u = -K x`; equal to ``ct.dlqr``'s to ~1e-9 relative.
    P : ndarray, (N, n, n)
        Riccati solutions.

    Raises
    ------
    FerlValueError
        If the iteration does not converge (a system not stabilisable).

    Examples
    --------
    >>> import numpy as np
    >>> import control as ct
    >>> A, B = np.array([[[1.0, 0.1], [0.0, 1.0]]]), np.array([[[0.005], [0.1]]])
    >>> K, P = dlqr_batch(A, B, np.eye(2), [[1.0]])
    >>> bool(np.allclose(K[0], ct.dlqr(A[0], B[0], np.eye(2), [[1.0]])[0]))
    True
    """
    A, B = _systems(A, B)
    N, n, m = B.shape
    Q, R = finite_array(Q, "Q"), finite_array(R, "R")
    for W, k, name in ((Q, n, "Q"), (R, m, "R")):
        if W.shape not in ((k, k), (N, k, k)):
            raise FerlDimension(f"{name} must have shape ({k}, {k}) or ({N}, {k}, {k}), got "
                                f"{W.shape}")
    _check_weight(Q, "Q", False)
    _check_weight(R, "R", True)
    Q = np.broadcast_to(Q, (N, n, n))
    R = np.broadcast_to(R, (N, m, m))
    BT = np.swapaxes(B, 1, 2)
    Ak = A.copy()
    Gk = B @ np.linalg.solve(R, BT)
    Hk = Q.copy()
    eye = np.eye(n)
    for _ in range(max_iter):
        W = eye + Gk @ Hk
        WA = np.linalg.solve(W, Ak)
        WG = np.linalg.solve(W, Gk)
        AT = np.swapaxes(Ak, 1, 2)
        H_new = Hk + AT @ Hk @ WA
        Gk = Gk + Ak @ WG @ AT
        Ak = Ak @ WA
        done = np.all(np.abs(H_new - Hk) <= tol * (1.0 + np.abs(H_new)))
        Hk = H_new
        if done:
            break
    else:
        raise FerlValueError(
            f"dlqr_batch: the Riccati iteration did not converge in {max_iter} iterations "
            "(is every (A, B) stabilisable and Q >= 0, R > 0?)"
        )
    if not np.all(np.isfinite(Hk)):
        raise FerlValueError("dlqr_batch: non-finite Riccati solution (unstabilisable system?)")
    K = np.linalg.solve(R + BT @ Hk @ B, BT @ Hk @ A)
    return K, Hk


def _embed(uc, u_eq, control_idx):
    """Full plant inputs (N, n_u): the controlled columns ``uc``, the rest at ``u_eq``."""
    if len(control_idx) == u_eq.shape[0]:
        return uc
    u = np.repeat(u_eq[None], uc.shape[0], axis=0)
    u[:, control_idx] = uc
    return u


# ------------------------------------------------------------------------------ fixed LQR
class LQR(Policy):
    """Discrete LQR on the plant's sampled linearisation (``ct.dlqr``).

    The design model is ``plant.linearize(x_eq, u_eq, params, dt)``; the gain
    comes from ``ct.dlqr(sys_d, Q, R)``.  The law is

    .. math:: u = \\operatorname{sat}\\big(u_{\\rm ref} - K (x \\ominus x_{\\rm ref})\\big)

    where the difference wraps the plant's angle states, ``x_ref`` defaults to
    the equilibrium and ``u_ref`` to the steady-state input of ``x_ref`` in
    the linear model (least squares), so a set point away from the
    equilibrium is held without offset where the linear model allows it.

    Parameters
    ----------
    plant : ferl_ctrl.Plant or python-control system
        Converted by :func:`ferl_ctrl.as_plant` (a continuous system at
        ``dt``; a discrete one, designed on its map's Jacobian, at its own).
    Q : array_like, optional
        State weight, (n_x, n_x), a diagonal (n_x,) or a scalar (identity).
    R : array_like, optional
        Input weight for the controlled inputs (identity).
    x_eq, u_eq : array_like, optional
        Linearisation point (zeros: the pendulum's upright).
    params : dict or array_like, optional
        Plant parameters of the design (the plant's defaults).
    dt : float, optional
        Sample time of the design (``plant.dt``).
    x_ref, u_ref : array_like, optional
        Set point and its feed-forward input (see above).
    u_max : float, array_like, "plant" or None, optional
        Saturation of the controlled inputs; ``"plant"`` (default) takes the
        plant's input bounds.
    control_inputs : sequence of str, optional
        Inputs the LQR drives (all by default); the others are held at
        ``u_eq`` (e.g. the slung load's wind inputs).

    Attributes
    ----------
    K : ndarray (m, n_x)
    S : ndarray (n_x, n_x)
        Riccati solution.
    E : ndarray (n_x,)
        Closed-loop eigenvalues of the sampled linearisation.
    sys : control.StateSpace
        The sampled design model (controlled inputs only).

    Examples
    --------
    >>> import numpy as np
    >>> import ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> lqr = fc.LQR(plant, Q=[10.0, 1.0], R=1e-3, params={"l": 7.0, "m": 1.0})
    >>> bool(np.all(np.abs(lqr.E) < 1))
    True
    >>> res = fc.rollout(plant, lqr, {"l": 7.0, "m": 1.0}, [0.3, 0.0], steps=100)
    >>> bool(abs(res.states[0, -1, 0]) < 1e-3)
    True
    """

    def __init__(self, plant, Q=None, R=None, x_eq=None, u_eq=None, params=None, dt=None,
                 x_ref=None, u_ref=None, u_max="plant", control_inputs=None):
        plant = _check_plant(plant, "LQR", dt)
        n, nu = plant.n_states, plant.n_inputs
        self.plant = plant
        self.dt = plant._sample_time(dt)
        self.x_eq = np.zeros(n) if x_eq is None else finite_array(x_eq, "x_eq").reshape(-1)
        self.u_eq = np.zeros(nu) if u_eq is None else finite_array(u_eq, "u_eq").reshape(-1)
        if self.x_eq.shape != (n,) or self.u_eq.shape != (nu,):
            raise FerlDimension(f"x_eq must have shape ({n},) and u_eq ({nu},), got "
                                f"{self.x_eq.shape} and {self.u_eq.shape}")
        self.control_idx = _indices(control_inputs, plant.input_names, "control_inputs")
        m = len(self.control_idx)
        if m == 0:
            raise FerlDimension(f"control_inputs must name at least one of "
                                f"{tuple(plant.input_names)}, got {control_inputs!r}")
        self.params = plant.param_array(params)[0]
        self.Q = _weight(Q, n, "Q")
        self.R = _weight(R, m, "R", definite=True)
        full = plant.linearize(self.x_eq, self.u_eq, self.params, dt=self.dt)
        self.sys = ct.ss(full.A, full.B[:, self.control_idx], full.C, full.D[:, self.control_idx],
                         self.dt, inputs=[plant.input_names[i] for i in self.control_idx],
                         outputs=list(plant.state_names), states=list(plant.state_names),
                         name=f"{plant.name}_lin_d")
        K, S, E = ct.dlqr(self.sys, self.Q, self.R)
        self.K, self.S, self.E = np.asarray(K), np.asarray(S), np.asarray(E)
        self._wrap_idx = [plant.state_names.index(s) for s in plant.wrap_states]
        if u_max is None:
            u_lim = None
        elif isinstance(u_max, str) and u_max == "plant":
            hi = plant.input_bounds[1][self.control_idx]
            u_lim = None if np.all(np.isinf(hi)) else np.where(np.isinf(hi), 1e300, hi)
        else:
            u_lim = u_max
        self._init_common(m, u_lim, "identity", {"baseline": "LQR"})
        self.obs_dim = n
        self.set_reference(x_ref, u_ref)

    def set_reference(self, x_ref=None, u_ref=None):
        """Set the set point ``x_ref`` (and feed-forward ``u_ref``).

        Without ``u_ref`` the least-squares steady-state input of ``x_ref``
        in the sampled linear model is used:
        :math:`B_d\\,\\delta u = (I - A_d)(x_{\\rm ref} - x_{\\rm eq})`.
        """
        n = self.plant.n_states
        self.x_ref = self.x_eq.copy() if x_ref is None else finite_array(x_ref, "x_ref").reshape(-1)
        if self.x_ref.shape != (n,):
            raise FerlDimension(f"x_ref must have shape ({n},), got {self.x_ref.shape}")
        u_eq = self.u_eq[self.control_idx]
        if u_ref is None:
            dx = self.x_ref - self.x_eq
            du = np.linalg.lstsq(self.sys.B, (np.eye(n) - self.sys.A) @ dx, rcond=None)[0]
            self.u_ref = u_eq + du
        else:
            self.u_ref = finite_array(u_ref, "u_ref").reshape(-1)
            if self.u_ref.shape != (self.n_act,):
                raise FerlDimension(f"u_ref must have shape ({self.n_act},), got "
                                    f"{self.u_ref.shape}")
        return self

    def to_linear_policy(self):
        """The same law as a :class:`ferl_ctrl.LinearPolicy` (saveable in a bank).

        The pendulum's wrapped angle becomes the ``"pendulum_wrap"``
        observation (exact for set points with :math:`|\\theta_{\\rm ref}|`
        well inside :math:`\\pi`); other plants with wrapped states are not
        supported.
        """
        from ..policy import LinearPolicy

        wraps = tuple(self.plant.wrap_states)
        if not wraps:
            obs = "identity"
        elif wraps == ("theta",) and self.plant.state_names[:1] == ("theta",) and \
                self.plant.n_states == 2:
            obs = "pendulum_wrap"
        else:
            raise FerlValueError(f"to_linear_policy supports no wrapped states or the "
                                 f"pendulum's theta, got wrap_states {wraps}")
        if len(self.control_idx) != self.plant.n_inputs:
            raise FerlValueError("to_linear_policy needs an LQR driving every plant input")
        return LinearPolicy(self.K, x_ref=self.x_ref, u_ref=self.u_ref, u_max=self.u_max,
                            observation=obs, metadata={"baseline": "LQR"})

    def error(self, x):
        """State error ``x - x_ref`` with angle states wrapped, (N, n_x)."""
        xb, _ = batch(x, self.plant.n_states, "states")
        return self._error(xb)

    def _error(self, x):
        e = x - self.x_ref
        if self._wrap_idx:
            e[:, self._wrap_idx] = _wrap(e[:, self._wrap_idx])
        return e

    def _act_obs(self, obs):
        return self._clip(self.u_ref - self._error(obs) @ self.K.T)

    def __call__(self, x, psi=None):
        """Plant inputs (N, n_u) for states ``x`` (N, n_x); ``psi`` ignored."""
        xb, single = batch(x, self.plant.n_states, "states")
        uc = self._act_obs(xb)
        u = _embed(uc, self.u_eq, self.control_idx)
        return u[0] if single else u

    act = __call__


def _lqr_signals(plant, control_idx, reference, inputs, outputs):
    xs = list(plant.state_names)
    us = [plant.input_names[i] for i in control_idx]
    if reference:
        default_in = [f"xd[{i}]" for i in range(len(xs))] + \
            [f"ud[{i}]" for i in range(len(us))] + xs
    else:
        default_in = xs
    in_names = default_in if inputs is None else signal_list(inputs, "inputs")
    out_names = us if outputs is None else signal_list(outputs, "outputs")
    if len(in_names) != len(default_in) or len(out_names) != len(us):
        raise FerlDimension(f"expected {len(default_in)} input names and {len(us)} output "
                            f"names, got {len(in_names)} and {len(out_names)}")
    return in_names, out_names


def create_lqr_iosystem(plant, Q=None, R=None, x_eq=None, u_eq=None, params=None, dt=None,
                        reference=False, u_max="plant", control_inputs=None, name=None,
                        inputs=None, outputs=None, states=None, **kwargs):
    """Discrete LQR controller block for ``ct.interconnect``.

    Parameters
    ----------
    plant : ferl_ctrl.Plant, python-control system or ct.StateSpace
        A plant system brings its parameters (the design point unless
        ``params`` is given) and sample time; any ``ct.nlsys`` is converted
        by :func:`ferl_ctrl.as_plant` (a continuous one needs ``dt``).  A linear ``ct.StateSpace``
        is used as it is (sampled by zero-order hold at ``dt`` when
        continuous); the block then measures its states and drives its
        inputs, ``u = u_eq - K (x - x_eq)``, saturated at ``u_max`` if given.
    Q, R, x_eq, u_eq, params, dt, u_max, control_inputs
        As for :class:`LQR` (the block evaluates the same :class:`LQR`;
        ``params`` is the design point of the linearisation).
    reference : bool, optional
        False (default): inputs are the plant's state names and the set point
        is ``x_eq``.  True: python-control's trajectory-generation pattern,
        inputs ``xd[i]``, ``ud[i]`` then the states, law
        :math:`u = u_d - K (x \\ominus x_d)` (saturated).
    name : str, optional
    inputs, outputs : list of str, optional
        Signal names (defaults above; outputs are the controlled inputs'
        names, e.g. ``u``).
    states : None, optional
        Accepted for python-control's signature; the block is static.

    Returns
    -------
    ferl_ctrl.ControllerIOSystem
        Static, discrete at ``dt``; ``ctrl.controller.lqr`` is the
        :class:`LQR`.

    Examples
    --------
    >>> import control as ct
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> ctrl = create_lqr_iosystem(plant, Q=[10.0, 1.0], R=1e-3)
    >>> ctrl.input_labels, ctrl.output_labels, ctrl.dt
    (['theta', 'omega'], ['u'], 0.05)
    """
    if kwargs:
        raise FerlArgument(f"create_lqr_iosystem() got unknown keyword(s) {sorted(kwargs)!r}")
    from ..controller import create_controller_iosystem, static_states

    static_states(states, "LQR")
    if isinstance(plant, ct.StateSpace):
        return _statespace_lqr(plant, Q, R, x_eq, u_eq, params, dt, u_max, control_inputs,
                               reference, name, inputs, outputs)
    plant, params, dt = _from_plant_system(plant, params, dt, "create_lqr_iosystem")
    lqr = LQR(plant, Q=Q, R=R, x_eq=x_eq, u_eq=u_eq, params=params, dt=dt, u_max=u_max,
              control_inputs=control_inputs)
    in_names, out_names = _lqr_signals(plant, lqr.control_idx, reference, inputs, outputs)
    return create_controller_iosystem(_LQRLaw(lqr, reference), None, dt=lqr.dt,
                                      name=name or "lqr", inputs=in_names, outputs=out_names,
                                      scheduling=None)


def _from_plant_system(plant, params, dt, where, param_names=None):
    """The Plant behind the system ``plant.to_iosys()`` made, with its parameters and dt as
    the defaults of ``params`` and ``dt``; anything else converted by
    :func:`ferl_ctrl.as_plant` (once, here)."""
    from ..plant import _PlantIOSystem

    if not isinstance(plant, _PlantIOSystem):
        return _check_plant(plant, where, dt, param_names=param_names), params, dt
    params = dict(plant.params) if params is None else params
    dt = (plant.dt if plant.dt not in (0, True) else None) if dt is None else dt
    return plant.plant, params, dt


def _statespace_lqr(sys, Q, R, x_eq, u_eq, params, dt, u_max, control_inputs, reference,
                    name, inputs, outputs):
    """LQR block of a linear ``ct.StateSpace`` (sampled by zero-order hold if continuous)."""
    from ..controller import _block_dt, create_controller_iosystem
    from ..policy import LinearPolicy

    if params is not None or control_inputs is not None or reference:
        raise FerlValueError(
            "a ct.StateSpace plant takes Q, R, x_eq, u_eq, dt, u_max, name, inputs, outputs; "
            f"params={params!r}, control_inputs={control_inputs!r}, reference={reference!r} "
            "need a ferl_ctrl.Plant"
        )
    if sys.isctime():
        if dt is None:
            raise FerlValueError("a continuous ct.StateSpace needs dt (the controller's sample "
                                 "time; the plant is sampled by zero-order hold)")
        sysd = ct.c2d(sys, _block_dt(dt), "zoh")
    else:
        if sys.dt is True:
            raise FerlValueError("the ct.StateSpace has an unspecified sample time (dt=True); "
                                 "give it a numeric dt")
        if dt is not None and not np.isclose(_block_dt(dt), sys.dt):
            raise FerlValueError(f"dt={dt!r} differs from the discrete system's dt={sys.dt!r}")
        sysd = sys
    n, m = sysd.nstates, sysd.ninputs
    K, _, _ = ct.dlqr(sysd.A, sysd.B, _weight(Q, n, "Q"), _weight(R, m, "R", definite=True))
    law = LinearPolicy(np.asarray(K), x_ref=np.zeros(n) if x_eq is None else x_eq,
                       u_ref=np.zeros(m) if u_eq is None else u_eq,
                       u_max=None if u_max in (None, "plant") else u_max,
                       metadata={"baseline": "LQR", "dt": float(sysd.dt)})
    return create_controller_iosystem(
        law, None, dt=float(sysd.dt), name=name or "lqr", scheduling=None,
        inputs=list(sys.state_labels) if inputs is None else signal_list(inputs, "inputs"),
        outputs=list(sys.input_labels) if outputs is None else signal_list(outputs, "outputs"))


class _LQRLaw:
    """The LQR block's static map: the controlled inputs from the states (and references).

    ``reference=False``: ``x -> sat(u_eq - K (x - x_eq))``; ``True``: inputs
    ``[xd, ud, x]`` and ``sat(ud - K (x - xd))`` (angle errors wrapped).
    """

    def __init__(self, lqr, reference):
        self.lqr, self.reference = lqr, bool(reference)
        self.dt = lqr.dt

    def __call__(self, x, psi=None):
        lqr = self.lqr
        if not self.reference:
            return lqr._act_obs(x)
        n, m = lqr.plant.n_states, lqr.n_act
        xd, ud, xs = x[:, :n], x[:, n:n + m], x[:, n + m:]
        e = xs - xd
        if lqr._wrap_idx:
            e[:, lqr._wrap_idx] = _wrap(e[:, lqr._wrap_idx])
        return lqr._clip(ud - e @ lqr.K.T)

    def __repr__(self):
        return f"_LQRLaw({self.lqr!r}, reference={self.reference})"


# ------------------------------------------------------------------------------ gain scheduled
def _interpolator(points, gains, method):
    from scipy import interpolate

    flat = gains.reshape(gains.shape[0], -1)
    if points.shape[1] == 1:
        kind = {"linear": "linear", "nearest": "nearest", "cubic": "cubic"}[method]
        lin = interpolate.interp1d(points[:, 0], flat, axis=0, kind=kind,
                                   bounds_error=False, fill_value=np.nan)
        near = interpolate.interp1d(points[:, 0], flat, axis=0, kind="nearest",
                                    bounds_error=False, fill_value=(flat[np.argmin(points[:, 0])],
                                                                    flat[np.argmax(points[:, 0])]))
        return (lambda mu: lin(mu[:, 0])), (lambda mu: near(mu[:, 0]))
    near = interpolate.NearestNDInterpolator(points, flat)
    if method == "nearest":
        return near, near
    if method == "linear":
        return interpolate.LinearNDInterpolator(points, flat), near
    return interpolate.CloughTocher2DInterpolator(points, flat), near


class GainScheduledLQR(Policy):
    """LQR gains designed at scheduling points, interpolated in ψ.

    The classical counterpart of FERL: one ``ct.dlqr`` design per cluster
    centre, and at run time the gain interpolated at the plant parameters ψ
    exactly as ``ct.create_statefbk_iosystem(..., gainsched_method=...)``
    does (``scipy.interpolate`` over the centres, nearest gain outside their
    convex hull).  ψ comes from the caller (true or RLS-estimated); batched
    over N plants.

    Parameters
    ----------
    plant : ferl_ctrl.Plant or python-control system
        Converted by :func:`ferl_ctrl.as_plant` (see :class:`LQR`).
    centers : array_like (K, d) or FuzzyPartition
        Scheduling points in ``plant.param_names`` order (a partition's
        centres, say).
    Q, R, x_eq, u_eq, dt, u_max, control_inputs
        As for :class:`LQR`.
    method : {"linear", "nearest", "cubic"}, optional
        Interpolation (python-control's ``gainsched_method``).
    gains : array_like (K, m, n_x), optional
        Gains to schedule instead of the ``ct.dlqr`` designs at the centres.

    Attributes
    ----------
    gains : ndarray (K, m, n_x)
    points : ndarray (K, d)
    lqrs : list of LQR

    Examples
    --------
    >>> import ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> gs = fc.GainScheduledLQR(plant, [[6.0, 1.0], [8.0, 1.0], [7.0, 2.0]], Q=[10, 1], R=1e-3)
    >>> gs([[0.1, 0.0], [0.1, 0.0]], [[6.0, 1.0], [7.0, 1.4]]).shape
    (2, 1)
    """

    def __init__(self, plant, centers, Q=None, R=None, x_eq=None, u_eq=None, dt=None,
                 u_max="plant", control_inputs=None, method="linear", gains=None):
        plant = _check_plant(plant, "GainScheduledLQR", dt,
                             param_names=getattr(centers, "names", None))
        pts = getattr(centers, "centers", centers)
        pts = finite_array(pts, "centers")
        pts = pts.reshape(-1, 1) if pts.ndim == 1 else pts
        if pts.ndim != 2 or pts.shape[1] != plant.n_params or pts.shape[0] < 1:
            raise FerlDimension(f"centers must have shape (K, {plant.n_params}) in "
                                f"{plant.param_names} order, got {_show(pts)}")
        self.method = choice(method, "method", {"linear", "nearest", "cubic"})
        self.plant = plant
        self.points = pts
        self.lqrs = [LQR(plant, Q=Q, R=R, x_eq=x_eq, u_eq=u_eq, params=p, dt=dt, u_max=u_max,
                         control_inputs=control_inputs) for p in pts]
        self.gains = np.stack([lq.K for lq in self.lqrs])
        if gains is not None:
            g = finite_array(gains, "gains")
            if g.shape != self.gains.shape:
                raise FerlDimension(f"gains must have shape {self.gains.shape} (K, m, n_x), "
                                    f"got {g.shape}")
            self.gains = g.copy()
        first = self.lqrs[0]
        self.dt, self.x_eq, self.u_eq = first.dt, first.x_eq, first.u_eq
        self.control_idx = first.control_idx
        self._ref = first
        self._init_common(first.n_act, first.u_max, "identity", {"baseline": "GainScheduledLQR"})
        self.obs_dim = plant.n_states
        if pts.shape[0] == 1:
            self._interp = self._nearest = lambda mu: np.repeat(
                self.gains.reshape(1, -1), mu.shape[0], axis=0)
        else:
            from scipy.spatial import QhullError

            try:
                self._interp, self._nearest = _interpolator(pts, self.gains, self.method)
            except QhullError as err:
                raise FerlValueError(
                    f"centers {_show(pts)} span no {pts.shape[1]}-D hull (collinear or "
                    f"repeated points), so method={self.method!r} cannot interpolate between "
                    f"them; use method='nearest' or centres in general position"
                ) from err

    def gain(self, psi):
        """Interpolated gains (N, m, n_x) at parameters ψ (N, d)."""
        mu = finite_array(psi, "psi")
        mu = mu.reshape(1, -1) if mu.ndim == 1 else mu
        if mu.shape[1] != self.points.shape[1]:
            raise FerlDimension(f"psi must have {self.points.shape[1]} columns "
                                f"{self.plant.param_names}, got shape {mu.shape}")
        K = np.asarray(self._interp(mu), dtype=float)
        bad = ~np.all(np.isfinite(K), axis=1)
        if np.any(bad):
            K[bad] = np.asarray(self._nearest(mu[bad]), dtype=float)
        return K.reshape(mu.shape[0], *self.gains.shape[1:])

    def __call__(self, x, psi=None):
        """Inputs (N, n_u); ψ (N, d) schedules the gain (the design defaults if None)."""
        xb, single = batch(x, self.plant.n_states, "states")
        if psi is None:
            psi = self.plant.param_array(None, xb.shape[0])
        K = self.gain(psi)
        if K.shape[0] == 1 and xb.shape[0] > 1:
            K = np.repeat(K, xb.shape[0], axis=0)
        e = xb - self.x_eq
        if self._ref._wrap_idx:
            e[:, self._ref._wrap_idx] = _wrap(e[:, self._ref._wrap_idx])
        uc = self._clip(self.u_eq[self.control_idx] - np.einsum("nmk,nk->nm", K, e))
        u = _embed(uc, self.u_eq, self.control_idx)
        return u[0] if single else u

    def jacobian(self, x, psi=None):
        """du/dx (n_u, n_x) at one state, the gain scheduled at ``psi`` (central differences,
        so saturation and angle wrapping are seen as the law applies them)."""
        x0 = finite_array(x, "state").reshape(-1)
        p = self.plant.param_array(None, 1) if psi is None else \
            finite_array(psi, "psi").reshape(1, -1)
        return central_jacobian(lambda pts: self(pts, np.repeat(p, len(pts), axis=0)), x0)

    def act(self, x):
        """Inputs for states ``x`` at the plant's default parameters."""
        return self(x, None)

    def _act_obs(self, obs):
        return self(obs, None)


def create_gainsched_lqr_iosystem(plant, centers, Q=None, R=None, x_eq=None, u_eq=None, dt=None,
                                  method="linear", control_inputs=None, gains=None, name=None,
                                  inputs=None, outputs=None, states=None, params=None,
                                  closed_loop=False, **kwargs):
    r"""Gain-scheduled LQR block: python-control's scheduled state feedback, discrete.

    One ``ct.dlqr`` gain per centre (see :class:`GainScheduledLQR`), the
    gain interpolated at the scheduling inputs as
    ``ct.create_statefbk_iosystem(sys, (gains, centers),
    gainsched_indices=..., gainsched_method=method)`` does (same
    ``scipy.interpolate`` scheme, nearest gain outside the centres' hull;
    tested equal to python-control's block), and python-control's law
    :math:`u = u_d - K(\mu)(x - x_d)`, discrete at ``dt``.

    Parameters
    ----------
    plant : ferl_ctrl.Plant or python-control system
        The system ``plant.to_iosys()`` made (its params and dt the
        defaults), or any system :func:`ferl_ctrl.as_plant` converts.
    centers : array_like (K, d) or FuzzyPartition
    Q, R, x_eq, u_eq, dt, control_inputs
        As for :class:`LQR`.
    method : {"linear", "nearest", "cubic"}, optional
        ``gainsched_method``.
    gains : array_like (K, m, n_x), optional
        Gains to schedule instead of the designs at the centres.
    name : str, optional
    inputs, outputs : list of str, optional
        Inputs default to ``xd[i]``, ``ud[i]``, ``<param>_hat`` for each
        parameter (the scheduling signals, named as in
        :func:`ferl_ctrl.create_ensemble_iosystem`) and the state names; outputs to the controlled
        input names.  Leave ``xd``/``ud`` unconnected for regulation to
        zero (python-control treats them as zero inputs; the linearisation
        point is *not* added: pass ``ud = u_eq`` when it is not zero).
    states : None, optional
        Accepted for python-control's signature; the block is static.
    params : dict, optional
        Design point of the plant system made for ``closed_loop`` (the
        plant's defaults).
    closed_loop : bool, optional
        Also return the closed loop with ``plant.to_iosys(dt)``, as
        ``ct.create_statefbk_iosystem`` does.

    Returns
    -------
    ctrl : ferl_ctrl.ControllerIOSystem
        The controller; ``ctrl.controller.gainsched`` is the
        :class:`GainScheduledLQR` holding the gains.
    clsys : control.InterconnectedSystem
        Only with ``closed_loop=True``: inputs ``xd``, ``ud`` and the
        scheduling signals, outputs the states and the controlled inputs.

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> ctrl = create_gainsched_lqr_iosystem(
    ...     plant, [[6.0, 1.0], [8.0, 1.0], [7.0, 2.0]], Q=[10, 1], R=1e-3)
    >>> ctrl.input_labels, ctrl.dt
    (['xd[0]', 'xd[1]', 'ud[0]', 'l_hat', 'm_hat', 'theta', 'omega'], 0.05)
    """
    if kwargs:
        raise FerlArgument(
            f"create_gainsched_lqr_iosystem() got unknown keyword(s) {sorted(kwargs)!r}")
    from ..controller import create_controller_iosystem, static_states

    static_states(states, "gain-scheduled LQR")
    plant, params, dt = _from_plant_system(plant, params, dt, "create_gainsched_lqr_iosystem",
                                           getattr(centers, "names", None))
    gs = GainScheduledLQR(plant, centers, Q=Q, R=R, x_eq=x_eq, u_eq=u_eq, dt=dt,
                          control_inputs=control_inputs, method=method, u_max=None, gains=gains)
    n = plant.n_states
    us = [plant.input_names[i] for i in gs.control_idx]
    default_in = [f"xd[{i}]" for i in range(n)] + [f"ud[{i}]" for i in range(len(us))] + \
        [f"{p}_hat" for p in plant.param_names] + list(plant.state_names)
    in_names = default_in if inputs is None else signal_list(inputs, "inputs")
    if len(in_names) != len(default_in):
        raise FerlDimension(f"expected {len(default_in)} input names {default_in}, got "
                            f"{len(in_names)}")
    out_names = us if outputs is None else signal_list(outputs, "outputs")
    ctrl = create_controller_iosystem(_GainSchedLaw(gs), None, dt=gs.dt,
                                      name=name or "gainsched_lqr", inputs=in_names,
                                      outputs=out_names, scheduling=None)
    if not closed_loop:
        return ctrl
    sys = plant.to_iosys(gs.dt, params=params)
    ext = in_names[: n + len(us) + plant.n_params]
    clsys = ct.interconnect([sys, ctrl], inplist=ext, inputs=ext,
                            outlist=list(sys.output_labels[:n]) + out_names,
                            outputs=list(sys.output_labels[:n]) + out_names,
                            name=f"{ctrl.name}_closed_loop")
    return ctrl, clsys


class _GainSchedLaw:
    """python-control's scheduled state feedback on ``[xd, ud, mu, x]``: ud - K(mu)(x - xd)."""

    def __init__(self, gs):
        self.gainsched, self.dt = gs, gs.dt
        self._n, self._m = gs.plant.n_states, len(gs.control_idx)
        self._d = gs.points.shape[1]

    def __call__(self, v, psi=None):
        n, m, d = self._n, self._m, self._d
        xd, ud, mu, x = v[:, :n], v[:, n:n + m], v[:, n + m:n + m + d], v[:, n + m + d:]
        K = self.gainsched.gain(mu)
        return ud - np.einsum("nmk,nk->nm", K, x - xd)

    def __repr__(self):
        return f"_GainSchedLaw(K={len(self.gainsched.points)} centres)"

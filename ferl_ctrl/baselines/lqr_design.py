"""Batched LQR design: one LQR per plant for thousands of plants without a Python loop.

:func:`~ferl_ctrl.baselines.linearize_batch` linearises a :class:`~ferl_ctrl.Plant` at
many parameter vectors at once, :func:`~ferl_ctrl.baselines.zoh_batch` samples the
linearisations with a vectorised scaling-and-squaring matrix exponential, and
:func:`~ferl_ctrl.baselines.dlqr_batch` solves their discrete Riccati equations with the
structure-preserving doubling algorithm
(hand-written: python-control and scipy solve one Riccati equation per call, and
:func:`scipy.linalg.expm` loops over a stack in Python).  The weight and index
checks here are shared by :mod:`~ferl_ctrl.baselines.lqr` and
:mod:`~ferl_ctrl.baselines.gainsched`.
"""

import casadi as ca
import numpy as np

from ..angles import wrap_angle
from ..checks import _show, finite_array, positive, signal_list
from ..exceptions import FerlDimension, FerlValueError
from ..plant import Plant

__all__ = ["linearize_batch", "zoh_batch", "dlqr_batch"]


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

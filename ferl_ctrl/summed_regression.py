"""Summed forms of the estimator's regression: sums and offsets.

:class:`~ferl_ctrl.ModelEstimator` fits a model's regression in one of three forms
(its notes give the equations): the paper's ``"difference"`` form runs
:func:`~ferl_ctrl.rls.rls_step` on each sample as it is; the ``"integral"`` form
(:func:`integral_step`) sums the rate equation from an anchor sample, with one
offset as an extra RLS parameter; the ``"double"`` form (:func:`double_step`,
:func:`double_sum_step`) sums the angle equation twice, with two offsets.  Both
summed forms re-anchor their sums (the offsets forgotten, the covariance of psi'
kept, :func:`forget_offsets`) at a change alarm and after a missing sample, the
double form also every ``anchor_window`` samples.  Each function is pure: it takes
the recursion's state dict and returns a new one.

Examples
--------
>>> import numpy as np
>>> from ferl_ctrl.summed_regression import initial_sums, offset_variances
>>> offset_variances("double", rate_noise_ratio=2.0), offset_variances("difference", 2.0)
((4.0, 1.0), ())
>>> sorted(initial_sums("integral", n_batch=3, n_model=2))
['Phi', 'Y', 'gap']
"""

import numpy as np

from .rls import as_covariance, real_array, rls_step

__all__ = ["C_VAR", "DOUBLE_ANCHOR_WINDOW", "offset_variances", "augment_covariance",
           "initial_sums", "forget_offsets", "integral_step", "double_step",
           "double_sum_step"]


C_VAR = 1.0
"""Prior variance of the integral form's offset, in units of the noise variance."""

DOUBLE_ANCHOR_WINDOW = 100
"""Samples between re-anchorings of the double-summed regression (5 s at 0.05 s)."""


def offset_variances(regression, rate_noise_ratio):
    """Prior variances of a form's offsets (none for difference).

    Parameters
    ----------
    regression : {"difference", "integral", "double"}
        The form.
    rate_noise_ratio : float
        ``"double"`` only: the rate noise against the angle noise (the prior of
        :math:`c_1` is its square; :math:`c_0` gets :data:`C_VAR`).

    Returns
    -------
    tuple of float
    """
    return {"integral": (C_VAR,),
            "double": (rate_noise_ratio**2, C_VAR)}.get(regression, ())


def augment_covariance(P, n, name, c_vars=(C_VAR,)):
    """Covariance of [psi', c...] from one of psi'.

    The offsets are independent of psi' and of each other.

    Parameters
    ----------
    P : float, array_like or None
        Covariance of psi' (a scalar, (n,), (n, n)) or already of [psi', c...]
        ((n + k, n + k), returned as it is); None: 1e4.
    n : int
        Number of entries of psi'.
    name : str
        For messages.
    c_vars : tuple of float, optional
        Prior variances of the k offsets.

    Returns
    -------
    ndarray, (n + k, n + k)
    """
    arr = real_array(P, name, "numeric (a scalar or an array of real numbers)") \
        if P is not None else np.asarray(1e4)
    k = len(c_vars)
    if arr.shape == (n + k, n + k):
        return arr
    base = as_covariance(arr, n, 1, name)[0]
    out = np.zeros((n + k, n + k))
    out[:n, :n] = base
    out[np.arange(n, n + k), np.arange(n, n + k)] = c_vars
    return out


def initial_sums(regression, n_batch, n_model):
    """The sums of a form at the start, as a new dict.

    Empty for ``"difference"``.

    Parameters
    ----------
    regression : {"difference", "integral", "double"}
        The form.
    n_batch : int
        Number of plants N.
    n_model : int
        Number of entries of psi'.

    Returns
    -------
    dict of (N, ...) arrays
    """
    N, n = n_batch, n_model
    if regression == "integral":
        return {"Phi": np.zeros((N, n)), "Y": np.zeros(N), "gap": np.zeros(N)}
    if regression == "double":
        return {"Phi": np.zeros((N, n)), "Phi2": np.zeros((N, n)), "Q": np.zeros(N),
                "K": np.zeros(N), "rate_a": np.zeros(N), "gap": np.ones(N)}
    return {}


def forget_offsets(rows, theta, P, c_vars):
    """Offsets of ``rows`` back to their prior, psi' kept.

    The offsets get mean 0 and their prior variances; psi' and its covariance
    are kept.

    Parameters
    ----------
    rows : ndarray of bool, (N,)
        The plants to re-anchor.
    theta : ndarray, (N, n + k)
        Estimates [psi', c...]; not changed.
    P : ndarray, (N, n + k, n + k)
        Their covariances; not changed.
    c_vars : tuple of float
        Prior variances of the k offsets.

    Returns
    -------
    tuple of ndarray
        New ``theta`` and ``P``.
    """
    k = len(c_vars)
    n = theta.shape[1] - k
    theta, P = theta.copy(), P.copy()
    r = rows.reshape(-1)
    theta[r, n:] = 0.0
    P[r, n:, :] = 0.0
    P[r, :, n:] = 0.0
    idx = np.arange(n, n + k)
    P[np.ix_(np.flatnonzero(r), idx, idx)] = np.diag(c_vars)
    return theta, P


def integral_step(st, phi, y, ok, dead, started, rls):
    """One sample of the integral form, pure: the new state.

    Parameters
    ----------
    st : dict
        The recursion's state with the sums ``Phi``, ``Y``, ``gap``; not changed.
    phi : ndarray, (N, n)
        The sample's regressor (``model.rls_regression``).
    y : ndarray, (N,)
        Its output.
    ok : ndarray of bool, (N,)
        Whether the sample is finite (else a gap: the sums re-anchor after it).
    dead : ndarray of bool, (N,)
        Samples in the dead zone.
    started : ndarray of bool, (N,)
        Plants that have a previous measurement.
    rls : BatchRLS
        The options of the recursion.

    Returns
    -------
    dict
    """
    N, n = phi.shape
    inc = ok & started
    dphi, dy = np.nan_to_num(phi), np.nan_to_num(y)
    # re-anchor the sums after a gap: the old offset is forgotten
    anchor = inc & (st["gap"] > 0)
    Phi = np.where(anchor[:, None], 0.0, st["Phi"])
    Y = np.where(anchor, 0.0, st["Y"])
    Phi = np.where(inc[:, None], Phi + dphi, Phi)
    Y = np.where(inc, Y + dy, Y)
    theta, P = st["theta"].copy(), st["P"].copy()
    if np.any(anchor):
        theta[anchor, n] = 0.0
        P[anchor, n, :] = 0.0
        P[anchor, :, n] = 0.0
        P[anchor, n, n] = C_VAR
    reg = np.where(ok[:, None], np.concatenate([Phi, np.ones((N, 1))], axis=1), np.nan)
    out = np.where(ok, Y, np.nan)
    rows = {}

    def on_alarm(alarm, th, P, ph, yy, sigma2):
        # re-anchor at the alarm: the sums restart from this sample
        rows["alarm"] = alarm
        th = np.where(alarm[:, None], np.concatenate([th[:, :n], np.zeros((N, 1))],
                                                     axis=1), th)
        ph = np.where(alarm[:, None], np.concatenate([dphi, np.ones((N, 1))], axis=1),
                      ph)
        return th, P, ph, np.where(alarm, dy, yy)

    new = rls_step({**st, "theta": theta, "P": P}, reg, out, rls, dead=dead,
                   active=started, on_alarm=on_alarm)
    if "alarm" in rows:                 # an alarm the step's guard refused is none
        re = rows["alarm"] & (new["alarm"] > 0)
        Phi = np.where(re[:, None], dphi, Phi)
        Y = np.where(re, dy, Y)
    new.update(Phi=Phi, Y=Y,
               gap=np.where(started & ~ok, 1.0, np.where(inc, 0.0, st["gap"])))
    return new


def double_step(st, x_prev, x, u_prev, started, model, rls, c_vars, dt, u_max, dead_zone,
                anchor_window):
    """One sample of the ``"double"`` form, pure: the state after it.

    Parameters
    ----------
    st : dict
        The recursion's state with the sums ``Phi``, ``Phi2``, ``Q``, ``K``,
        ``rate_a``, ``gap``; not changed.
    x_prev, x : ndarray, (N, n_x)
        Measured states x_{k-1} and x_k.
    u_prev : ndarray, (N, n_u)
        Control held over [k-1, k].
    started : ndarray of bool, (N,)
        Plants that have a previous measurement.
    model : RLSModel
        Its ``rls_angle_regression`` gives the sample's regressors.
    rls : BatchRLS
        The options of the recursion.
    c_vars : tuple of float
        Prior variances of the two offsets (:func:`offset_variances`).
    dt : float
        Sample time (s).
    u_max : float or None
        Saturation of the control in the regressor.
    dead_zone : ndarray, (n,)
        Skip samples whose regressor has ``|phi_i| <= dead_zone_i`` for all i.
    anchor_window : int
        Re-anchor the sums after this many samples.

    Returns
    -------
    dict
    """
    N, n = started.shape[0], st["theta"].shape[1] - len(c_vars)
    with np.errstate(invalid="ignore"):
        phi, _y, phi_w, dq, rate = model.rls_angle_regression(x_prev, x, u_prev, dt,
                                                              u_max=u_max)
    phi = np.array(np.broadcast_to(np.atleast_2d(phi), (N, n)))
    phi_w = np.array(np.broadcast_to(np.atleast_2d(phi_w), (N, n)))
    dq = np.array(np.broadcast_to(np.atleast_1d(dq), (N,)))
    rate = np.array(np.broadcast_to(np.atleast_1d(rate), (N,)))
    ok = np.all(np.isfinite(phi) & np.isfinite(phi_w), axis=1) & np.isfinite(dq) \
        & np.isfinite(rate)
    dead = np.all(np.abs(np.nan_to_num(phi)) <= dead_zone, axis=1)
    inc = ok & started
    phi, phi_w = np.nan_to_num(phi), np.nan_to_num(phi_w)
    dq, rate = np.nan_to_num(dq), np.nan_to_num(rate)
    fresh = {"Phi": np.zeros((N, n)), "Phi2": np.zeros((N, n)), "Q": np.zeros(N),
             "K": np.zeros(N), "rate_a": rate}
    anchor = inc & ((st["gap"] > 0) | (st["K"] >= anchor_window))
    sums = {k: np.where(anchor.reshape((-1,) + (1,) * (v.ndim - 1)), v, st[k])
            for k, v in fresh.items()}
    theta, P = st["theta"].copy(), st["P"].copy()
    if np.any(anchor):
        theta, P = forget_offsets(anchor, theta, P, c_vars)
    step = double_sum_step(sums, phi, phi_w, dq, dt)
    first = double_sum_step(fresh, phi, phi_w, dq, dt)
    reg = np.where(ok[:, None], step["phi"], np.nan)
    out = np.where(ok, step["y"], np.nan)
    rows = {}

    def on_alarm(alarm, th, P, ph, yy, sigma2):
        # re-anchor at the alarm: the sums restart from this sample
        rows["alarm"] = alarm
        th, P = forget_offsets(alarm, th, P, c_vars)
        ph = np.where(alarm[:, None], first["phi"], ph)
        return th, P, ph, np.where(alarm, first["y"], yy)

    new = rls_step({**st, "theta": theta, "P": P}, reg, out, rls, dead=dead,
                   active=started, on_alarm=on_alarm)
    sums = {k: np.where(inc.reshape((-1,) + (1,) * (np.ndim(v) - 1)), v, sums[k])
            for k, v in step["sums"].items()}
    if "alarm" in rows:                     # an alarm the step's guard refused is none
        re = rows["alarm"] & (new["alarm"] > 0)
        sums = {k: np.where(re.reshape((-1,) + (1,) * (np.ndim(v) - 1)), v, sums[k])
                for k, v in first["sums"].items()}
    new.update(sums)
    new["gap"] = np.where(started & ~ok, 1.0, np.where(inc, 0.0, st["gap"]))
    return new


def double_sum_step(sums, phi, phi_w, dq, dt):
    """Advance the sums of the double-summed regression by one sample.

    With anchor sample a and :math:`K = k - a`,

    .. math::

        \\Phi_k = \\Phi_{k-1} + \\varphi_k, \\quad
        \\Phi^{(2)}_k = \\Phi^{(2)}_{k-1} + \\Phi_{k-1} + \\tilde\\varphi_k, \\quad
        Q_k = Q_{k-1} + \\Delta\\theta_k,

    regressor :math:`[\\Phi^{(2)}_k,\\; K,\\; 1]` and output
    :math:`y_k = Q_k/dt^2 - K\\,\\omega_a/dt`.  If every sample satisfies
    :math:`(\\omega_j - \\omega_{j-1})/dt = \\varphi_j^T\\psi'` and
    :math:`\\Delta\\theta_j/dt^2 = \\omega_{j-1}/dt + \\tilde\\varphi_j^T\\psi'`
    exactly, then :math:`y_k = [\\Phi^{(2)}_k, K, 1]^T[\\psi', c_1, c_0]`
    exactly with :math:`c_1 = (\\omega_a^{true} - \\omega_a)/dt` and
    :math:`c_0 = 0`.

    Parameters
    ----------
    sums : dict
        ``Phi`` (N, n), ``Phi2`` (N, n), ``Q`` (N,), ``K`` (N,) and the anchor
        rate ``rate_a`` (N,); zeros (and the anchor's rate) at an anchor.
    phi, phi_w : ndarray, (N, n)
        Mean and weighted regressors of the sample
        (``model.rls_angle_regression``).
    dq : ndarray, (N,)
        Angle increment over the sample.
    dt : float
        Sample time (s).

    Returns
    -------
    dict
        ``sums`` (the advanced sums), ``phi`` (N, n + 2) and ``y`` (N,).
    """
    Phi2 = sums["Phi2"] + sums["Phi"] + phi_w
    Phi = sums["Phi"] + phi
    Q = sums["Q"] + dq
    K = sums["K"] + 1.0
    new = {"Phi": Phi, "Phi2": Phi2, "Q": Q, "K": K, "rate_a": sums["rate_a"]}
    reg = np.concatenate([Phi2, K[:, None], np.ones((K.shape[0], 1))], axis=1)
    return {"sums": new, "phi": reg, "y": Q / dt**2 - K * sums["rate_a"] / dt}


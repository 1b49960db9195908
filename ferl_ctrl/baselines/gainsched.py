"""The gain-scheduled LQR baseline.

:class:`~ferl_ctrl.GainScheduledLQR` designs one :class:`~ferl_ctrl.LQR` per cluster
centre and interpolates the gains in the parameters;
:func:`~ferl_ctrl.create_gainsched_lqr_iosystem` hands the gains designed at the
centres to python-control's own ``ct.create_statefbk_iosystem(...,
gainsched_indices=...)``.  Exported through :mod:`ferl_ctrl.baselines`.
"""

import control as ct
import numpy as np

from ..checks import _show, batch, choice, finite_array, signal_list
from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..policy import Policy, central_jacobian
from .lqr import LQR, _from_plant_system
from .lqr_design import _check_plant, _embed, _wrap

__all__ = ["GainScheduledLQR", "create_gainsched_lqr_iosystem"]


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

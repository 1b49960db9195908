"""The fixed LQR baseline.

:class:`~ferl_ctrl.LQR` designs with ``ct.dlqr`` on the plant's zero-order-hold
sampled linearisation (:meth:`ferl_ctrl.Plant.linearize` with ``dt``);
:func:`~ferl_ctrl.create_lqr_iosystem` is its python-control block.  Exported
through :mod:`ferl_ctrl.baselines`; the gain-scheduled LQR is
:mod:`~ferl_ctrl.baselines.gainsched`, the batched design
:mod:`~ferl_ctrl.baselines.lqr_design`.

.. math::

    u_k = u_{\\rm ref} - K (x_k \\ominus x_{\\rm ref}), \\qquad
    K = (R + B_d^\\top P B_d)^{-1} B_d^\\top P A_d

with :math:`\\ominus` the difference that wraps angle states to
:math:`[-\\pi, \\pi)` and :math:`P` the stabilising solution of the discrete
algebraic Riccati equation.
"""

import control as ct
import numpy as np

from ..checks import batch, finite_array, signal_list
from ..exceptions import FerlArgument, FerlDimension, FerlValueError
from ..policy import Policy
from .lqr_design import _check_plant, _embed, _indices, _weight, _wrap

__all__ = ["LQR", "create_lqr_iosystem"]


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
    from ..plant_iosys import PlantIOSystem

    if not isinstance(plant, PlantIOSystem):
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

"""The controller contract and its one python-control adapter.

Every controller of the toolbox is written once, batched and pure, in one of two forms:

* a **static map** ``ctrl(x, psi) -> u``: ``x`` the block's measured signals
  (N, n_in) -- the plant states for a policy or the ensemble --, ``psi`` the
  scheduling parameters (N, d) in ``ctrl.param_names`` order (or None for a
  controller that is not scheduled), ``u`` (N, n_u);
* a **stateful controller** with ``state_names`` and three methods,

  - ``initial_state(n, x0=None, psi0=None) -> s`` (N, n_s),
  - ``output(s, x, psi) -> u`` (N, n_u),
  - ``update(s, x, psi, u) -> s_next`` (N, n_s),

  none of which mutates the controller.

Optional hooks a controller may offer (the adapter uses them when present):
``input_names``, ``output_names`` (signal names when there is no plant to take
them from), ``param_names`` (its scheduling parameters), ``act64(x, psi)`` (the
same map evaluated in float64, for an exact ``ct.linearize``), ``block_map(names)``
(the float64 map of a scheduled block, taking ``psi`` checked and in the block's
order ``names``, so the controller settles its parameter order once per block),
``jacobian(x, psi)`` (du/dx at one point, exact) and ``time_varying = True``
(the law depends on time: ``__call__``, ``output`` and ``update`` then take the
keyword ``t``, the simulation time in seconds).

:func:`~ferl_ctrl.create_controller_iosystem` turns either form into a discrete
``ct.NonlinearIOSystem`` that works in ``ct.interconnect``; the public
factories (:func:`ferl_ctrl.create_ensemble_iosystem`, ...) are thin wrappers.
:func:`ferl_ctrl.rollout` drives both forms for N plants at once.

Hand-written because python-control has no notion of a batched controller: the
adapter is the seam between the two (signal names read from a
:class:`ferl_ctrl.Plant` or from the system ``plant.to_iosys()`` made, one
evaluation per distinct input however often python-control asks, the
scheduling parameters as inputs or as run-time system parameters).
"""

import numbers

import control as ct
import numpy as np

from .checks import _show, choice, no_extra_kwargs, signal_list, system_name
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["ControllerIOSystem", "create_controller_iosystem", "is_stateful",
           "plant_signals"]

SCHEDULING = ("input", "fixed", None)
CACHE_SIZE = 8
"""Distinct inputs (and their outputs) a block remembers (python-control evaluates an
output function about six times per sample, one of them at zero input)."""


def is_stateful(ctrl):
    """Whether ``ctrl`` follows the stateful form of the contract.

    Parameters
    ----------
    ctrl : object
        Any controller.

    Returns
    -------
    bool
        True when it has callable ``initial_state``, ``output`` and ``update``.

    Examples
    --------
    A PI law on the angle, written in the stateful form (the integral of
    theta is its state):

    >>> import numpy as np, ferl_ctrl as fc
    >>> class PIAngle:
    ...     state_names = ["z"]
    ...     def initial_state(self, n, x0=None, psi0=None):
    ...         return np.zeros((n, 1))
    ...     def output(self, s, x, psi):
    ...         return -300.0 * x[:, :1] - 150.0 * x[:, 1:2] - 20.0 * s
    ...     def update(self, s, x, psi, u):
    ...         return s + 0.05 * x[:, :1]
    >>> is_stateful(PIAngle()), is_stateful(fc.LinearPolicy([[1.0, 1.0]]))
    (True, False)
    """
    return all(callable(getattr(ctrl, m, None)) for m in ("initial_state", "output", "update"))


def plant_signals(plant, where="block"):
    """Signal names, parameters and sample time of a plant or its system.

    Parameters
    ----------
    plant : ferl_ctrl.Plant or control.NonlinearIOSystem
        A plant, the system made by ``plant.to_iosys()``, or any other
        discrete python-control system (its outputs are taken as the measured
        signals and its inputs as the controller's outputs).  A continuous
        system (dt = 0) is refused: the blocks are discrete, so it must be
        sampled first (:func:`ferl_ctrl.sample_system`).
    where : str, optional
        The caller, for error messages.

    Returns
    -------
    dict
        ``states`` (signals the controller measures), ``inputs`` (signals it
        drives), ``params`` (parameter names), ``defaults`` (their values),
        ``dt`` (sample time, None if unknown), ``fixed_dt`` (True when the
        plant is a discrete system, whose sample time the block must share).

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> sig = plant_signals(plant.to_iosys(varying=["m"]))
    >>> sig["states"], sig["inputs"], sig["params"]
    (['theta', 'omega'], ['u'], ['l', 'm'])
    """
    from .convert import ACCEPTED_PLANTS
    from .plant import Plant
    from .plant_iosys import PlantIOSystem

    if isinstance(plant, ct.InputOutputSystem) and not isinstance(plant.dt, bool) and \
            plant.dt == 0:
        raise FerlValueError(
            f"{where}: the plant system {plant.name!r} is continuous (dt = 0) and the block is "
            f"discrete, so python-control cannot interconnect them; sample the plant first: "
            f"fc.sample_system(sys, dt) (zero-order hold, RK4 substeps, same names and params)"
            f" and interconnect the sampled system (or pass the fc.Plant)")
    if isinstance(plant, PlantIOSystem):
        src = plant.plant
        dt = plant.dt if plant.dt not in (0, True) else src.dt
        return {"states": list(plant.output_labels[: src.n_states]),
                "inputs": list(plant.input_labels[: src.n_inputs]),
                "params": list(src.param_names),
                "defaults": {**src.default_params, **plant.params}, "dt": dt,
                "fixed_dt": plant.dt not in (0, True)}
    if isinstance(plant, Plant):
        return {"states": list(plant.state_names), "inputs": list(plant.input_names),
                "params": list(plant.param_names), "defaults": dict(plant.default_params),
                "dt": plant.dt, "fixed_dt": plant.discrete}
    if isinstance(plant, ct.InputOutputSystem):
        dt = plant.dt if isinstance(plant.dt, numbers.Real) and not isinstance(plant.dt, bool) \
            and plant.dt > 0 else None
        return {"states": list(plant.output_labels), "inputs": list(plant.input_labels),
                "params": list(getattr(plant, "params", {}) or {}),
                "defaults": dict(getattr(plant, "params", {}) or {}), "dt": dt,
                "fixed_dt": dt is not None}
    raise FerlArgument(f"{where}: plant must be {ACCEPTED_PLANTS}; got {_show(plant)} "
                       f"({type(plant).__name__})")


def static_states(states, what):
    """Refuse ``states`` for a static block (python-control's keyword accepted as None/0/[])."""
    if states not in (None, 0) and not (isinstance(states, (list, tuple)) and not states):
        raise FerlDimension(f"the {what} block is static (no states), got states={states!r}")


def _block_dt(dt):
    """A discrete block's sample time: a positive finite number (not True, not 0)."""
    if isinstance(dt, bool) or not isinstance(dt, numbers.Real):
        raise FerlArgument(
            f"dt must be a positive sample time in seconds (controllers are discrete at the "
            f"policy rate; dt=True and continuous dt=0 are refused), got {dt!r}"
        )
    if not np.isfinite(dt) or dt <= 0:
        raise FerlValueError(
            f"dt must be a positive sample time in seconds (controllers are discrete at the "
            f"policy rate; dt=True and continuous dt=0 are refused), got {dt!r}"
        )
    return float(dt)


class _LRU:
    """The last few distinct keys and their values, least recently used out first."""

    def __init__(self, size):
        self.size, self.data = size, {}

    def get(self, key, compute):
        val = self.data.pop(key, None)
        if val is None:
            val = compute()
            if len(self.data) >= self.size:
                del self.data[next(iter(self.data))]
        self.data[key] = val
        return val.copy()


class ControllerIOSystem(ct.NonlinearIOSystem):
    """A controller of the contract as a discrete python-control system.

    Made by :func:`create_controller_iosystem`.  ``linearize`` takes du/dx
    from the controller's ``jacobian`` when it has one (exact), otherwise
    from python-control's finite differences.

    Parameters
    ----------
    controller, scheduling, param_names
        Stored as the attributes below.
    n_meas : int
        Number of measured inputs (the columns ``jacobian`` gives).
    jacobian : callable or None
        ``jacobian(u0, params) -> (n_outputs, n_meas)`` at an input, or None.
    *args, **kwargs
        Passed to ``control.NonlinearIOSystem``.

    Attributes
    ----------
    controller : object
        The controller (static map or stateful form of the contract).
    scheduling : {"input", "fixed", None}
    param_names : list of str
        Scheduling parameters, in the order the controller takes them.

    Examples
    --------
    The LQR of the pendulum as a block scheduled at fixed parameters; its
    linearisation is the gain itself, ``D = -K``:

    >>> import numpy as np, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant(u_max=50.0)
    >>> lqr = fc.LQR(plant, Q=np.diag([10.0, 1.0]), R=0.01)
    >>> ctrl = fc.create_controller_iosystem(lqr, plant, scheduling="fixed",
    ...                                      params={"l": 7.0, "m": 1.0})
    >>> type(ctrl).__name__, ctrl.scheduling, ctrl.param_names, ctrl.x0()
    ('ControllerIOSystem', 'fixed', ['l', 'm'], array([], dtype=float64))
    >>> ctrl.linearize([], [0.0, 0.0]).D.round(1)
    array([[-192.5, -190.4]])
    """

    def __init__(self, controller, scheduling, param_names, n_meas, jacobian, *args,
                 **kwargs):
        super().__init__(*args, **kwargs)
        self.controller, self.scheduling = controller, scheduling
        self.param_names = list(param_names)
        self._n_meas, self._jacobian = n_meas, jacobian

    def x0(self, *args, **kwargs):
        """Initial state for ``ct.input_output_response``: ``initial_state(1, **kwargs)``.

        Keyword arguments only (e.g. the RLS block's ``params0=``); empty for a
        static map.
        """
        if args:
            raise FerlArgument(f"x0 takes keyword arguments only (e.g. params0={{...}}), got "
                               f"positional {_show(args[0])}")
        if not is_stateful(self.controller):
            return np.zeros(0)
        return np.asarray(self.controller.initial_state(1, **kwargs), dtype=float).reshape(-1)

    def linearize(self, x0, u0=None, t=0, params=None, eps=1e-6, copy_names=False, **kwargs):
        """Linearise at ``(x0, u0)`` (see ``control.linearize``); du/dx exact when known."""
        lin = super().linearize(x0, u0, t=t, params=params, eps=eps, copy_names=copy_names,
                                **kwargs)
        if self._jacobian is None:
            return lin
        if u0 is None:
            u0 = x0.inputs if isinstance(x0, ct.OperatingPoint) else 0.0
        u0 = np.asarray(u0, dtype=float).reshape(-1)
        u0 = np.broadcast_to(u0, (self.ninputs,)) if u0.size == 1 else u0
        prm = {**self.params, **dict(params or {})}
        lin.D[:, : self._n_meas] = self._jacobian(u0, prm)
        return lin


def create_controller_iosystem(ctrl, plant=None, *, dt=None, name=None, inputs=None,
                               outputs=None, states=None, params=None, scheduling="input",
                               estimate_labels="{name}_hat", param_names=None, **kwargs):
    """A controller of the contract as a discrete ``ct.NonlinearIOSystem``.

    Parameters
    ----------
    ctrl : static map or stateful controller
        See :mod:`ferl_ctrl.controller`: a policy, a
        :class:`~ferl_ctrl.FuzzyEnsemble`, a :class:`~ferl_ctrl.PID`, any
        callable ``(x, psi) -> u`` or any object with ``initial_state``,
        ``output`` and ``update``.
    plant : ferl_ctrl.Plant or control.NonlinearIOSystem, optional
        Where the signal names, parameter names and sample time come from: a
        plant, the system ``plant.to_iosys()`` made, or any python-control
        system (its outputs are measured, its inputs driven).  Without it the
        controller must declare ``input_names`` and ``output_names`` (or pass
        ``inputs`` and ``outputs``).
    dt : float, optional
        Sample time (the plant's, else ``ctrl.dt``).  ``dt=True`` and
        ``dt <= 0`` are refused: controllers run at the policy rate.
    name : str, optional
        System name (python-control's generated name by default).
    inputs : list of str, optional
        Measured signals (the plant's states or outputs); the scheduling
        inputs, if any, follow them and are named by ``estimate_labels``.
    outputs : list of str, optional
        Driven signals (the plant's inputs).
    states : list of str, optional
        Names of a stateful controller's states (``ctrl.state_names``).
    params : dict, optional
        Run-time system parameters: with ``scheduling="fixed"`` the
        scheduling parameters' default values (the plant's defaults
        otherwise); ``ct.input_output_response(..., params=...)`` overrides
        them.
    scheduling : {"input", "fixed", None}, optional
        How ``psi`` reaches the controller: ``"input"``: extra inputs (fed by
        an estimator, see :func:`ferl_ctrl.create_rls_estimator`);
        ``"fixed"``: system parameters named as the plant's; None: the
        controller is not scheduled (``psi`` is None).
    estimate_labels : str, optional
        Format of the scheduling inputs' names, ``"{name}_hat"`` (e.g.
        ``m_hat``), as :func:`ferl_ctrl.create_rls_estimator` names its outputs.
    param_names : list of str, optional
        Order of the scheduling inputs or parameters (``ctrl.param_names``,
        else the plant's); the controller still gets ``psi`` in its own
        ``param_names`` order.

    Returns
    -------
    ControllerIOSystem
        Static (no states) for a static map; ``sys.controller`` is ``ctrl``.

    Examples
    --------
    A linear state feedback on the sampled pendulum:

    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> ctrl = fc.create_controller_iosystem(fc.LinearPolicy([[300.0, 150.0]]), plant,
    ...                                      scheduling=None, name="K")
    >>> ctrl.input_labels, ctrl.output_labels, ctrl.dt
    (['theta', 'omega'], ['u'], 0.05)
    >>> loop = ct.interconnect([plant.to_iosys(params={"l": 7.0, "m": 1.0}), ctrl],
    ...                        inputs=[], outputs=["theta"])
    >>> res = ct.input_output_response(loop, np.arange(100) * 0.05, 0, [0.2, 0.0])
    >>> bool(abs(res.outputs.reshape(-1)[-1]) < 1e-3)
    True
    """
    no_extra_kwargs(kwargs, "create_controller_iosystem")
    system_name(name)
    scheduling = choice(scheduling, "scheduling", SCHEDULING)
    if not (callable(ctrl) or is_stateful(ctrl)):
        raise FerlArgument(
            f"ctrl must be a static map (x, psi) -> u or a stateful controller with "
            f"initial_state, output and update, got {type(ctrl).__name__}"
        )
    if not isinstance(estimate_labels, str) or "{name}" not in estimate_labels:
        raise FerlValueError(
            f"estimate_labels must be a format string holding '{{name}}', e.g. "
            f"'{{name}}_hat', got {estimate_labels!r}"
        )
    if params is not None and not isinstance(params, dict):
        raise FerlArgument(f"params must be a dict or None, got {type(params).__name__}")
    sig = plant_signals(plant, "create_controller_iosystem") if plant is not None else \
        {"states": None, "inputs": None, "params": [], "defaults": {}, "dt": None,
         "fixed_dt": False}
    meas = _names(inputs, getattr(ctrl, "input_names", None), sig["states"], "inputs")
    drive = _names(outputs, getattr(ctrl, "output_names", None), sig["inputs"], "outputs")
    own = getattr(ctrl, "param_names", None)
    pnames = list(param_names) if param_names is not None else list(own or sig["params"])
    perm = None
    if own is not None and list(own) != pnames:
        if sorted(own) != sorted(pnames):
            raise FerlDimension(f"param_names {pnames} must be the controller's parameters "
                                f"{list(own)} (in any order)")
        perm = np.array([pnames.index(n) for n in own])
    if scheduling is not None and not pnames:
        raise FerlValueError(
            f"scheduling={scheduling!r} needs parameter names (param_names, ctrl.param_names "
            f"or a plant); use scheduling=None for a controller that is not scheduled"
        )
    dt = dt if dt is not None else (sig["dt"] if sig["dt"] is not None
                                    else getattr(ctrl, "dt", None))
    if dt is None:
        raise FerlValueError("dt is required: no plant or ctrl.dt gives the sample time")
    dt = _block_dt(dt)
    if sig["fixed_dt"] and not np.isclose(dt, sig["dt"], rtol=1e-9, atol=0.0):
        raise FerlValueError(
            f"dt = {dt!r}: the plant is sampled at dt = {sig['dt']!r} s and a block at another "
            f"rate cannot be interconnected with it; accepted: dt=None or {sig['dt']!r} (for "
            f"another rate, sample the continuous plant with fc.sample_system(sys, dt))")
    defaults = {**sig["defaults"], **dict(params or {})}
    if scheduling == "fixed":
        unknown = sorted(set(params or {}) - set(pnames))
        if unknown:
            raise FerlValueError(f"params {unknown} are not scheduling parameters of the "
                                 f"controller; accepted: {pnames}")
        missing = [p for p in pnames if p not in defaults]
        if missing:
            raise FerlValueError(f"scheduling='fixed' needs default values of {missing} in "
                                 f"params, got {sorted(defaults)}")
        bad = {p: defaults[p] for p in pnames
               if not (isinstance(defaults[p], numbers.Real) and np.isfinite(defaults[p]))}
        if bad:
            raise FerlValueError(f"params must be finite numbers, got {bad}")
        sys_params = {**{k: v for k, v in (params or {}).items()},
                      **{p: float(defaults[p]) for p in pnames}}
    else:
        sys_params = dict(params or {})
    n_m, n_u = len(meas), len(drive)
    label = name or type(ctrl).__name__
    sched_in = [estimate_labels.format(name=p) for p in pnames] if scheduling == "input" else []
    in_names = meas + sched_in

    def split(u, prm):
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.shape != (len(in_names),):
            raise FerlDimension(f"{label} block takes {len(in_names)} inputs {in_names}, got "
                                f"{_show(u)}")
        if not np.all(np.isfinite(u)):
            raise FerlValueError(f"{label} block inputs {in_names} must be finite, got "
                                 f"{_show(u)}")
        if scheduling == "input":
            return u[:n_m], u[n_m:]
        if scheduling == "fixed":
            try:
                pv = np.array([float(prm.get(p, sys_params[p])) for p in pnames])
            except (TypeError, ValueError) as err:
                raise FerlArgument(f"{label} block: params {pnames} must be real numbers, got "
                                   f"{ {p: prm[p] for p in pnames if p in prm} }") from err
            if not np.all(np.isfinite(pv)):
                raise FerlValueError(f"{label} block: params {pnames} must be finite, got "
                                     f"{dict(zip(pnames, pv.tolist()))}")
            return u[:n_m], pv
        return u, None

    timed = bool(getattr(ctrl, "time_varying", False))

    def at(t):
        return {"t": float(t)} if timed else {}
    if scheduling is None:
        def psi_of(pv):
            return None
    else:
        def psi_of(pv):       # the controller's own order
            return (pv if perm is None else pv[perm])[None]
    f, f_psi = getattr(ctrl, "act64", None) or ctrl, psi_of
    if scheduling is not None and hasattr(ctrl, "block_map"):    # psi as split checked it
        f, f_psi = ctrl.block_map(pnames), lambda pv: pv[None]

    def check(y, what):
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.size != n_u:
            raise FerlDimension(f"the controller's {what} has {y.size} values, the block "
                                f"drives {n_u} signals {drive}")
        if not np.all(np.isfinite(y)):
            raise FerlValueError(f"the controller's {what} is not finite: {_show(y)}")
        return y

    jac = getattr(ctrl, "jacobian", None)
    jacobian = None
    if jac is not None and not is_stateful(ctrl):
        def jacobian(u0, prm):
            xm, pv = split(u0, prm)
            psi = None if pv is None else psi_of(pv)[0]
            return np.asarray(jac(xm, psi), dtype=float).reshape(n_u, n_m)

    cache = _LRU(CACHE_SIZE)
    if not is_stateful(ctrl):
        def outfcn(t, x, u, prm):
            xm, pv = split(u, prm)
            key = xm.tobytes() + (b"" if pv is None else pv.tobytes()) + \
                (np.float64(t).tobytes() if timed else b"")
            return cache.get(key, lambda: check(f(xm[None], f_psi(pv), **at(t)), "output"))

        return ControllerIOSystem(ctrl, scheduling, pnames, n_m, jacobian, None, outfcn,
                                  inputs=in_names, outputs=drive, dt=dt, name=name,
                                  params=sys_params)

    st = _names(states, getattr(ctrl, "state_names", None), None, "states")
    n_s = len(st)

    def state_of(x):
        s = np.asarray(x, dtype=float).reshape(1, -1)
        if s.shape[1] != n_s:
            raise FerlDimension(f"{label} block has {n_s} states {st}, got {_show(x)}")
        if not np.all(np.isfinite(s)):
            raise FerlValueError(f"{label} block states {st} must be finite, got {_show(x)}")
        return s

    def out_of(t, x, u, prm):
        xm, pv = split(u, prm)
        s = state_of(x)
        key = s.tobytes() + xm.tobytes() + (b"" if pv is None else pv.tobytes()) + \
            (np.float64(t).tobytes() if timed else b"")
        return cache.get(key, lambda: check(ctrl.output(s, xm[None], psi_of(pv), **at(t)),
                                            "output"))

    def updfcn(t, x, u, prm):
        xm, pv = split(u, prm)
        y = out_of(t, x, u, prm)
        nxt = np.asarray(ctrl.update(state_of(x), xm[None], psi_of(pv), y[None], **at(t)),
                         dtype=float)
        return nxt.reshape(-1)

    def outfcn(t, x, u, prm):
        return out_of(t, x, u, prm)

    return ControllerIOSystem(ctrl, scheduling, pnames, n_m, None, updfcn, outfcn,
                              inputs=in_names, outputs=drive, states=st, dt=dt, name=name,
                              params=sys_params)


def _names(given, declared, from_plant, what):
    names = given if given is not None else (declared if declared is not None else from_plant)
    if names is None:
        raise FerlValueError(
            f"{what}: give the signal names ({what}=[...]), a plant, or a controller that "
            f"declares them"
        )
    names = signal_list(names, what)
    if not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
        raise FerlValueError(f"{what} must be distinct strings, got {names!r}")
    return names

"""The ensemble in python-control: its block and the linearised closed loop.

:func:`~ferl_ctrl.create_ensemble_iosystem` makes a :class:`~ferl_ctrl.FuzzyEnsemble` (or any
ensemble over it) a static discrete ``ct.NonlinearIOSystem`` for ``ct.interconnect``,
scheduled on its inputs or on fixed parameters; :func:`~ferl_ctrl.linearize_closed_loop`
linearises the sampled loop of a plant and any static controller about an
equilibrium, exactly (CasADi's Jacobian of the plant, autograd's of the policy).
"""

import control as ct
import numpy as np

from .checks import choice, finite_array, no_extra_kwargs, positive, signal_list
from .ensemble import FuzzyEnsemble
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .policy import central_jacobian

__all__ = ["create_ensemble_iosystem", "linearize_closed_loop"]


def create_ensemble_iosystem(ensemble, plant, scheduling="input", dt=None, name="ferl",
                             inputs=None, outputs=None, params=None, states=None, **kwargs):
    """The ensemble as a static discrete ``ct.NonlinearIOSystem``.

    The block is made for python-control's one-trajectory loop:

    * it evaluates in **float64** (numpy, one plant, no torch threads), so
      ``ct.linearize`` and ``ct.find_operating_point`` see a smooth map, and
      its own ``linearize`` takes du/dx from autograd (exact; the scheduling
      inputs by python-control's differences);
    * it evaluates **once per distinct input**: python-control calls an
      output function several times per sample (about 6 in a plant +
      controller loop, one of them with zero inputs); the block is a pure
      function of its inputs and parameters (static, time-invariant), so the
      last few distinct ``(u, params)`` and their outputs are remembered
      (least recently used first out) and a changed input or parameter is
      always recomputed.  An ensemble changed after the block was made may
      still answer from this memory for inputs already seen: make a new
      block.

    ``fc.rollout`` of the ensemble with ``precision="float64"`` gives the same
    trajectory as ``ct.input_output_response`` of this block; with the
    default float32 the actions agree to about 1e-6 relative (long
    swing-up trajectories may then drift apart).

    Parameters
    ----------
    ensemble : FuzzyEnsemble
    plant : ferl_ctrl.Plant or discrete python-control system
        Supplies the signal names: inputs are ``plant.state_names`` (the
        plant block's outputs), the output is ``plant.input_names``.  A
        system (``plant.to_iosys()``, :func:`ferl_ctrl.sample_system`, any
        discrete ``ct.nlsys``) gives its outputs, inputs, ``params`` (the
        partition's names among them; the others stay fixed) and sample
        time; a continuous one is refused with the advice to sample it.
    scheduling : {"input", "fixed"}, optional
        ``"input"``: the parameters are extra inputs named ``<name>_hat``
        (e.g. fed by an estimator); ``"fixed"``: they are system parameters
        named as the plant's, so ``ct.input_output_response(...,
        params={"l": 7.0, "m": 1.0})`` schedules on the true plant.
    dt : float, optional
        Sample time: the ensemble's (:attr:`FuzzyEnsemble.dt`, the rate its
        policies were trained at; another is refused), else the plant's.
    name : str, optional
    inputs, outputs : list of str, optional
        Override the signal names.
    params : dict, optional
        Default parameter values for ``"fixed"`` (the plant's defaults);
        refused with ``"input"``, where they would have no effect.
    states : None or 0, optional
        Accepted for python-control's signature; the block is static.

    Returns
    -------
    control.NonlinearIOSystem
        (A subclass whose ``linearize`` is exact in the state inputs.)

    Examples
    --------
    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=plant.default_space)
    >>> ens = fc.FuzzyEnsemble([fc.LinearPolicy([[300.0, 150.0]])] * 2, part)
    >>> ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
    >>> loop = ct.interconnect([plant.to_iosys(), ctrl], inputs=[], outputs=["theta"])
    >>> res = ct.input_output_response(loop, np.arange(100) * 0.05, 0, [0.2, 0.0],
    ...                                params={"l": 7.0, "m": 1.0})
    >>> bool(abs(res.outputs.reshape(-1)[-1]) < 1e-3)
    True
    """
    no_extra_kwargs(kwargs, "create_ensemble_iosystem")
    from .controller import create_controller_iosystem, plant_signals, static_states
    from .plant import Plant

    static_states(states, "ensemble")
    if not isinstance(ensemble, FuzzyEnsemble):
        raise FerlArgument(f"ensemble must be a FuzzyEnsemble, got {type(ensemble).__name__}")
    choice(scheduling, "scheduling", ("input", "fixed"))
    sig = plant_signals(plant, "create_ensemble_iosystem")
    pnames = sig["params"]
    if set(ensemble.partition.names) < set(pnames):    # the system's other params stay fixed
        pnames = [n for n in pnames if n in ensemble.partition.names]
    if ensemble.dt is not None:
        want = ensemble.dt
        given = dt if dt is not None else (sig["dt"] if sig["fixed_dt"] else None)
        if given is not None and not np.isclose(positive(given, "dt"), want, rtol=1e-9,
                                                atol=0.0):
            raise FerlValueError(
                f"the ensemble's policies were trained at dt = {want!r} s; a block at dt = "
                f"{given!r} s would run them at another rate; accepted: dt=None or {want!r} "
                f"(sample the continuous plant at that rate: fc.sample_system(sys, {want!r}))")
        dt = want
    if sorted(ensemble.partition.names) != sorted(pnames):
        raise FerlDimension(f"the partition's names {list(ensemble.partition.names)} are not "
                            f"the plant's parameters {list(pnames)}")
    n_u = len(sig["inputs"])
    if ensemble.n_act != n_u:
        raise FerlDimension(f"the policies have {ensemble.n_act} actions, the plant has "
                            f"{n_u} inputs {sig['inputs']}")
    if params is not None and not isinstance(params, dict):
        raise FerlArgument(f"params must be a dict or None, got {type(params).__name__}")
    if params and scheduling == "input":
        raise FerlArgument(f"params={params!r} would have no effect with scheduling='input' "
                           f"(the parameters come from the inputs "
                           f"{[n + '_hat' for n in pnames]}); pass scheduling='fixed' to "
                           f"schedule on params, or leave params out")
    if scheduling == "fixed" and isinstance(plant, Plant):
        defaults = {**plant.default_params, **dict(params or {})}
        plant.param_array({k: v for k, v in defaults.items() if k in pnames})
    n_in = len(sig["states"]) + (len(pnames) if scheduling == "input" else 0)
    inputs = None if inputs is None else signal_list(inputs, "inputs")
    outputs = None if outputs is None else signal_list(outputs, "outputs")
    if inputs is not None and len(inputs) != n_in or \
            outputs is not None and len(outputs) != n_u:
        raise FerlDimension(f"expected {n_in} input and {n_u} output names, got "
                            f"{inputs!r} and {outputs!r}")
    in_names = None if inputs is None else list(inputs)[: len(sig["states"])]
    ensemble._outside_warned = False                 # warn once per block
    sys = create_controller_iosystem(
        ensemble, plant, dt=dt, name=name, inputs=in_names, outputs=outputs,
        params=params if scheduling == "fixed" else None, scheduling=scheduling,
        param_names=pnames)
    if inputs is not None and scheduling == "input":
        sys.set_inputs(list(inputs))
    return sys


def _jacobian(controller, x0, psi):
    if hasattr(controller, "jacobian"):
        return np.asarray(controller.jacobian(x0, psi), dtype=float)
    return central_jacobian(lambda pts: controller(pts, np.repeat(psi, len(pts), axis=0)), x0)


def linearize_closed_loop(plant, controller, x_eq, params=None, u_eq=None, dt=None):
    """Linearise the sampled closed loop x+ = F(x, pi(x, psi)) about x_eq.

    .. math::

        A_{cl} = A_d + B_d\\,\\frac{\\partial \\pi}{\\partial x}\\Big|_{x_{eq}}

    with :math:`(A_d, B_d)` the zero-order-hold sampled Jacobian linearisation
    of the plant and the policy's Jacobian from autograd (MLP, linear) or
    central differences (other callables).

    Parameters
    ----------
    plant : ferl_ctrl.Plant or python-control system
        Converted by :func:`ferl_ctrl.as_plant` (a continuous system at
        ``dt``, else the controller's ``dt``; a discrete one at its own).
    controller : Policy, FuzzyEnsemble or callable ``(x, psi) -> u``
        A generic callable gets ``psi`` in ``plant.param_names`` order.
    x_eq : array_like, (n_x,)
        Equilibrium state (e.g. upright, zeros).
    params : dict or array_like
        Plant parameters (``plant.param_names`` order for arrays); required
        for a plant with parameters.
    u_eq : array_like, optional
        Input at the equilibrium (``controller(x_eq, psi)`` by default).
    dt : float, optional
        Sample time (``plant.dt``).

    Returns
    -------
    control.StateSpace
        Discrete closed loop, as ``ct.linearize`` returns one system; input:
        an additive disturbance at the plant input; outputs: the states.  Its
        poles (``ct.poles(sys)``) are the closed-loop eigenvalues, stable
        inside the unit circle.  Exact: CasADi's Jacobian of the sampled plant
        and the float64 autograd Jacobian of learned policies.

    Examples
    --------
    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> plant = pendulum.plant()
    >>> sys = fc.linearize_closed_loop(plant, fc.LinearPolicy([[300.0, 150.0]]),
    ...                                [0.0, 0.0], params={"l": 7.0, "m": 1.0})
    >>> bool(np.all(np.abs(ct.poles(sys)) < 1))
    True
    """
    from .convert import as_plant

    plant = as_plant(plant, where="linearize_closed_loop",
                     dt=dt if dt is not None else getattr(controller, "dt", None),
                     param_names=getattr(controller, "param_names", None))
    dt = plant._sample_time(dt)
    if params is None and plant.n_params:
        raise FerlArgument(f"linearize_closed_loop needs params= for the plant's parameters "
                           f"{list(plant.param_names)}, e.g. "
                           f"params={dict.fromkeys(plant.param_names, 1.0)}")
    p = plant.param_array(params)
    x0 = finite_array(x_eq, "x_eq").reshape(-1)
    if x0.shape != (plant.n_states,):
        raise FerlDimension(f"x_eq must have shape ({plant.n_states},), got {x0.shape}")
    psi = dict(zip(plant.param_names, p[0])) if isinstance(controller, FuzzyEnsemble) else p
    if u_eq is None and isinstance(controller, FuzzyEnsemble):
        u_eq = controller._fuse(x0[None], psi, "float64")[1].reshape(-1)
    elif u_eq is None:
        u_eq = np.asarray(controller(x0[None], psi), dtype=float).reshape(-1)
    lin = plant.linearize(x0, u_eq, p[0], dt=dt)
    Kx = _jacobian(controller, x0, psi).reshape(plant.n_inputs, plant.n_states)
    A = lin.A + lin.B @ Kx
    sys = ct.ss(A, lin.B, np.eye(plant.n_states), np.zeros((plant.n_states, plant.n_inputs)),
                dt=dt, inputs=list(plant.input_names), outputs=list(plant.state_names),
                states=list(plant.state_names), name=f"{plant.name}_closed_loop")
    return sys

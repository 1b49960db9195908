"""The model estimator as a python-control block.

:func:`~ferl_ctrl.create_rls_estimator` makes a discrete ``ct.NonlinearIOSystem`` whose law is
:class:`~ferl_ctrl.EstimatorInTheLoop` without a controller, through the one
adapter :func:`~ferl_ctrl.create_controller_iosystem`: the recursion is
:class:`~ferl_ctrl.ModelEstimator`'s, the same as in :func:`ferl_ctrl.rollout`.

Examples
--------
>>> import ferl_ctrl as fc
>>> from ferl_ctrl.models import pendulum
>>> blk = fc.create_rls_estimator(pendulum.RLS_MODEL, plant=pendulum.plant())
>>> blk.input_labels, blk.output_labels, blk.dt
(['theta', 'omega', 'u'], ['l_hat', 'm_hat'], 0.05)
"""

import numpy as np

from .checks import _show, positive_int, signal_list
from .controller import create_controller_iosystem
from .convert import as_plant
from .estimator import ModelEstimator
from .estimator_loop import EstimatorInTheLoop
from .exceptions import FerlArgument, FerlDimension

__all__ = ["create_rls_estimator"]


def create_rls_estimator(model, forgetting=0.998, theta0=None, P0=1e4,
                         dt=None, params0=None, change_detection=True, name="rls",
                         inputs=None, outputs=None, n_inputs=None,
                         regression="auto", param_bounds="default", dead_zone="default",
                         u_max=None, states=None, params=None, plant=None, **options):
    """RLS estimator as a discrete ``ct.NonlinearIOSystem``.

    Inputs are the measured state and the applied control (by signal name,
    ``theta, omega, u`` for the pendulum); outputs the clipped physical
    estimates (``l_hat, m_hat``), which include the current measurement
    (direct feedthrough from the measured state only, never from ``u``, so
    the block closes a loop with a controller without an algebraic loop).
    States: the RLS vector ``theta[i]`` (psi', plus the offsets of the
    summed forms), the upper triangle of ``P``, the previous measurement
    and control, the running sums, counters, the detector's statistics and
    the reported estimates.  The law is :class:`EstimatorInTheLoop` without a
    controller, the recursion :class:`ModelEstimator`'s (one implementation
    for every front end).

    Parameters
    ----------
    model : RLSModel
        The regression model, e.g. ``ferl_ctrl.models.pendulum.RLS_MODEL``.
    forgetting : float, optional
        Forgetting factor lambda in (0, 1].
    theta0 : array_like, optional
        Initial RLS vector psi' (overrides ``params0``).
    P0 : float or array_like, optional
        Initial covariance.
    dt : float, optional
        Sample time (s); the block is discrete at ``dt``.  By default the
        ``plant``'s sample time, else 0.05 s (the paper's agent rate).
    params0 : dict, optional
        Initial physical guesses, e.g. ``{"l": 6.0, "m": 2.5}``.
    change_detection : bool, dict or ChangeDetection, optional
        On by default here (the FERL loop).
    name : str, optional
        System name.
    inputs : sequence of str, optional
        Measured states then controls; by default the ``plant``'s state and
        input names, else ``("theta", "omega", "u")``.
    outputs : sequence of str, optional
        Default ``<param>_hat`` for each parameter (``l_hat, m_hat``).
    n_inputs : int, optional
        How many of ``inputs`` are controls (at the end); by default the
        ``plant``'s number of inputs, else 1.
    regression, param_bounds, dead_zone, u_max, **options
        As in :class:`ModelEstimator`.
    states : list of str, optional
        Override the state names (same number as the default names).
    params : dict, optional
        Stored as the system's ``params`` (the recursion does not use them).
    plant : ferl_ctrl.Plant or python-control system, optional
        The plant whose parameters are estimated (converted by
        :func:`ferl_ctrl.as_plant`): the sample time, the signal names, the
        number of controls and the torque limit (``u_max``) come from it
        unless given.

    Returns
    -------
    ferl_ctrl.ControllerIOSystem
        ``sys.x0(params0=None)`` returns the initial state for
        ``ct.input_output_response`` (optionally from new physical guesses);
        ``sys.controller`` is the law (:class:`EstimatorInTheLoop`),
        ``sys.controller.estimator`` the :class:`ModelEstimator`.

    Examples
    --------
    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> from ferl_ctrl.models import pendulum
    >>> est = fc.create_rls_estimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    >>> est.input_labels, est.output_labels
    (['theta', 'omega', 'u'], ['l_hat', 'm_hat'])
    >>> plant = pendulum.plant().to_iosys(varying=("l", "m"))
    >>> T = np.arange(41) * 0.05
    >>> U = np.vstack([50.0 * np.sign(np.sin(T)), np.full_like(T, 7.0), np.full_like(T, 2.0)])
    >>> sys = ct.interconnect([plant, est], inplist=["u", "l", "m"],
    ...                       outlist=["l_hat", "m_hat"], dt=0.05)
    >>> resp = ct.input_output_response(sys, T, U, np.concatenate([[3.0, 0.0], est.x0()]))
    >>> resp.outputs[:, -1].round(2)
    array([7., 2.])
    """
    if plant is not None:
        plant = as_plant(plant, where="create_rls_estimator", dt=dt)
        if dt is None:
            dt = plant.dt
        if inputs is None:
            inputs = tuple(plant.state_names) + tuple(plant.input_names)
        if n_inputs is None:
            n_inputs = plant.n_inputs
        if u_max is None and getattr(plant, "u_max", None) is not None \
                and np.all(np.isfinite(plant.u_max)) and np.size(plant.u_max) == 1:
            u_max = float(np.asarray(plant.u_max).reshape(-1)[0])
    dt = 0.05 if dt is None else dt
    inputs = ("theta", "omega", "u") if inputs is None else inputs
    n_inputs = 1 if n_inputs is None else n_inputs
    est = ModelEstimator(model, 1, forgetting, params0, theta0, P0, dt,
                         change_detection, regression, param_bounds, dead_zone, u_max,
                         **options)
    n_u = positive_int(n_inputs, "n_inputs")
    inputs = signal_list(inputs, "inputs")
    n_x = len(inputs) - n_u
    if n_x < 1:
        raise FerlDimension(f"inputs {inputs} must list measured states then {n_u} control(s)")
    outputs = signal_list(outputs, "outputs") if outputs is not None else \
        [f"{k}_hat" for k in est.param_names]
    if len(outputs) != len(est.param_names):
        raise FerlDimension(f"outputs must name {len(est.param_names)} signals, got {outputs}")
    law = EstimatorInTheLoop(None, est, n_states=n_x, n_inputs=n_u)
    names = list(law.state_names)
    if states is not None:
        states = signal_list(states, "states")
        if len(states) != len(names):
            raise FerlDimension(f"states must name {len(names)} states, got {len(states)}")
        names = list(states)
    if params is not None and not isinstance(params, dict):
        raise FerlArgument(f"params must be a dict or None, got {_show(params)}")
    return create_controller_iosystem(law, None, dt=dt, name=name, inputs=inputs,
                                      outputs=outputs, states=names, params=params,
                                      scheduling=None)


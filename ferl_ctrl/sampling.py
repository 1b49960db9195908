"""Sampling a continuous python-control system: zero-order hold and RK4 substeps.

:func:`~ferl_ctrl.sample_system` is the one sampling helper: a continuous system becomes a
discrete ``ct.nlsys`` (zero-order hold on inputs and parameters, RK4 substeps)
with the same names and params, so it meets the discrete blocks of the FERL
loop in ``ct.interconnect``; its samples equal :func:`ferl_ctrl.rollout` of
the continuous plant at the same ``dt`` and ``substeps``
(:func:`~ferl_ctrl.as_plant` gives a sampled system's continuous plant back).
"""

import control as ct
import numpy as np

from .checks import positive, positive_int, system_name
from .exceptions import FerlArgument, FerlValueError
from .plant import Plant

__all__ = ["sample_system", "SampledIOSystem", "SUBSTEPS"]

SUBSTEPS = 2
"""Default RK4 substeps per sample of a converted continuous plant and of
:func:`~ferl_ctrl.sample_system` (the pendulum's, ``Plant``'s default)."""


class SampledIOSystem(ct.NonlinearIOSystem):
    """A continuous system sampled by :func:`~ferl_ctrl.sample_system` (a discrete ``ct.nlsys``).

    Parameters
    ----------
    continuous : control.NonlinearIOSystem
        The continuous system sampled.
    substeps : int
        RK4 substeps per sample.
    *args, **kwargs
        Passed to ``control.NonlinearIOSystem``.

    Attributes
    ----------
    continuous : control.NonlinearIOSystem
    substeps : int
    """

    def __init__(self, continuous, substeps, *args, **kwargs):
        self.continuous, self.substeps = continuous, substeps
        super().__init__(*args, **kwargs)


def sample_system(sys, dt, substeps=SUBSTEPS, name=None):
    """Sample a continuous system: zero-order hold and RK4 substeps.

    .. math::

        x_{k+1} = \\Phi_h^{\\text{substeps}}(x_k; u_k, p), \\qquad h = dt / \\text{substeps}

    with :math:`\\Phi_h` one classical RK4 step of the system's
    :math:`\\dot x = f(t, x, u, p)`, inputs and parameters held over the
    sample.  The result is a discrete ``ct.nlsys`` with the same state, input
    and output names and the same ``params`` (overridable in
    ``ct.input_output_response(..., params=...)``), so it meets the discrete
    blocks of the FERL loop (the ensemble, LQR, RLS) in ``ct.interconnect``.
    Its samples equal :func:`ferl_ctrl.rollout` of the continuous system at the
    same ``dt`` and ``substeps`` (both the same RK4), to rounding.  A
    ``ct.StateSpace`` is sampled exactly by python-control's zero-order hold
    (``ct.sample_system(sys, dt, "zoh")``).  The function need not trace: the
    sampling is numerical.

    Parameters
    ----------
    sys : control.NonlinearIOSystem or control.StateSpace
        A continuous system (``dt = 0``).
    dt : float
        Sample time > 0 (s).
    substeps : int, optional
        RK4 substeps per sample.
    name : str, optional
        Name of the sampled system (``sys.name + "_d"``).

    Returns
    -------
    SampledIOSystem or control.StateSpace
        Discrete at ``dt``; ``.continuous`` is ``sys``.

    Raises
    ------
    FerlArgument
        ``sys`` not a python-control system.
    FerlValueError
        A system that is already discrete, a bad ``dt``.

    Examples
    --------
    >>> import numpy as np, control as ct, ferl_ctrl as fc
    >>> lag = ct.nlsys(lambda t, x, u, p: (u - x) / p["tau"], None, states=["y"],
    ...                inputs=["u"], outputs=["y"], params={"tau": 2.0}, name="lag")
    >>> lagd = fc.sample_system(lag, 0.1)
    >>> lagd.dt, lagd.state_labels, lagd.params
    (0.1, ['y'], {'tau': 2.0})
    >>> resp = ct.input_output_response(lagd, np.arange(11) * 0.1, 1.0, X0=0.0)
    >>> bool(abs(resp.outputs[-1] - (1 - np.exp(-0.5))) < 1e-8)
    True

    The sampled-data loop next to the continuous plant: a pendulum written for
    python-control, held upright by a discrete state feedback at 20 Hz; the
    continuous plant (python-control's ODE solver), driven sample by sample by
    the same held inputs, passes through the sampled system's states.

    >>> def f(t, x, u, p):
    ...     return np.array([x[1], p["g"] / p["l"] * np.sin(x[0]) + u[0] / (p["m"] * p["l"] ** 2)])
    >>> pend = ct.nlsys(f, None, states=["theta", "omega"], inputs=["u"],
    ...                 outputs=["theta", "omega"], params={"g": 9.81, "l": 7.0, "m": 1.0})
    >>> pend_d = fc.sample_system(pend, 0.05, substeps=4)
    >>> K = ct.ss([], [], [], [[-300.0, -150.0]], dt=0.05, inputs=["theta", "omega"],
    ...           outputs=["u"])
    >>> loop = ct.interconnect([pend_d, K], inputs=[], outputs=["theta", "omega", "u"])
    >>> sampled = ct.input_output_response(loop, np.arange(41) * 0.05, 0, X0=[0.3, 0.0])
    >>> x, err = np.array([0.3, 0.0]), 0.0
    >>> for k in range(40):                           # zero-order hold, one sample at a time
    ...     seg = ct.input_output_response(pend, [0.0, 0.05], sampled.outputs[2, k], X0=x,
    ...                                    solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12})
    ...     x = seg.states[:, -1]
    ...     err = max(err, np.abs(x - sampled.states[:, k + 1]).max())
    >>> bool(err < 1e-7), bool(abs(sampled.states[0, -1]) < abs(sampled.states[0, 0]))
    (True, True)
    """
    if isinstance(sys, Plant):
        sys = sys.to_iosys(dt=0)
    if not isinstance(sys, ct.NonlinearIOSystem):
        raise FerlArgument(f"sys must be a continuous python-control system (ct.nlsys, "
                           f"ct.StateSpace) or a ferl_ctrl.Plant, got {type(sys).__name__}")
    if not sys.isctime(strict=True):
        raise FerlValueError(f"{sys.name!r} is already discrete (dt = {sys.dt!r}); "
                             f"sample_system takes a continuous system (dt = 0)")
    dt = positive(dt, "dt")
    substeps = positive_int(substeps, "substeps")
    system_name(name)
    name = name or f"{sys.name}_d"
    if isinstance(sys, ct.StateSpace):
        return ct.sample_system(sys, dt, "zoh", name=name)
    h = dt / substeps
    rhs = sys.updfcn if sys.updfcn is not None and not isinstance(
        sys, ct.InterconnectedSystem) else None
    base = dict(sys.params)

    def f(t, x, u, prm):
        if rhs is None:
            sys._update_params(prm)
            return np.asarray(sys._rhs(t, x, u), dtype=float).reshape(-1)
        return np.asarray(rhs(t, x, u, prm), dtype=float).reshape(-1)

    def updfcn(t, x, u, params):
        prm = {**base, **(params or {})}
        xk = np.asarray(x, dtype=float).reshape(-1)
        u = np.asarray(u, dtype=float).reshape(-1)
        for i in range(substeps):
            ti = t + i * h
            k1 = f(ti, xk, u, prm)
            k2 = f(ti + h / 2, xk + h / 2 * k1, u, prm)
            k3 = f(ti + h / 2, xk + h / 2 * k2, u, prm)
            k4 = f(ti + h, xk + h * k3, u, prm)
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return xk

    outfcn = None
    if sys.outfcn is not None or isinstance(sys, ct.InterconnectedSystem):
        def outfcn(t, x, u, params):
            prm = {**base, **(params or {})}
            if sys.outfcn is not None:
                return sys.outfcn(t, x, u, prm)
            sys._update_params(prm)
            return sys._out(t, x, u)
    return SampledIOSystem(sys, substeps, updfcn, outfcn, inputs=list(sys.input_labels),
                           outputs=list(sys.output_labels), states=list(sys.state_labels),
                           params=base, dt=dt, name=name)

"""A :class:`~ferl_ctrl.Plant` as a python-control system, with exact linearisation.

:func:`plant_iosys` is :meth:`ferl_ctrl.Plant.to_iosys`: the CasADi rhs (``dt=0``)
or the sampled RK4 step (``dt > 0``) as a ``ct.NonlinearIOSystem`` whose outputs
report the angle states wrapped and whose ``linearize`` is CasADi's Jacobian
(:class:`PlantIOSystem`), not python-control's finite differences.
"""

import control as ct
import numpy as np

from .angles import wrap_angle
from .checks import _show, positive, signal_list, system_name
from .exceptions import FerlArgument, FerlDimension, FerlValueError

__all__ = ["PlantIOSystem", "plant_iosys"]


def _wrap_observed(theta):
    """Angles in [-pi, pi] unchanged, others mapped to [-pi, pi) (ct outputs)."""
    return np.where(np.abs(theta) <= np.pi, theta, wrap_angle(theta))


def _iosys_dt(dt, default):
    """Timebase of :meth:`ferl_ctrl.Plant.to_iosys`: 0 (continuous) or a sample time > 0."""
    if dt is None:
        return default
    if isinstance(dt, (bool, np.bool_)):
        raise FerlArgument(
            f"dt must be 0 (continuous) or a sample time > 0 (s), got {dt!r}; python-control's "
            "dt=True (discrete, unspecified sample time) is not accepted: the sampled plant "
            "integrates over dt seconds"
        )
    if isinstance(dt, (int, float, np.integer, np.floating)) and dt == 0:
        return 0
    return positive(dt, "dt (0 for the continuous system, or a sample time > 0)")


def plant_iosys(plant, dt=None, params=None, varying=(), name=None, inputs=None,
                outputs=None, states=None):
    """The python-control system of ``plant``: :meth:`ferl_ctrl.Plant.to_iosys` (its
    parameters and examples)."""
    dt = _iosys_dt(dt, plant.dt)
    if plant.discrete:
        if dt == 0:
            raise FerlValueError(
                f"plant {plant.name!r} is a discrete map at dt = {plant.dt} s and has no "
                f"continuous system; accepted: dt=None or dt={plant.dt}")
        dt = plant._sample_time(dt)
    varying = tuple(varying)
    unknown = sorted(set(varying) - set(plant.param_names))
    if unknown:
        raise FerlDimension(f"varying {unknown} are not parameters {plant.param_names}")
    fixed = plant.param_array(params)[0]
    sys_params = dict(zip(plant.param_names, fixed.tolist()))
    n_u, vidx = plant.n_inputs, [plant.param_names.index(v) for v in varying]
    names, widx = plant.param_names, plant._wrap_idx

    def params_of(u, prm):
        try:
            vec = np.array([float(prm.get(k, sys_params[k])) for k in names])
        except (TypeError, ValueError) as err:
            got = {k: prm[k] for k in names if k in prm}
            raise FerlArgument(f"{plant.name} block: parameters {list(names)} must be "
                               f"real numbers, got {got}") from err
        for j, i in enumerate(vidx):
            vec[i] = u[n_u + j]
        if not (np.all(np.isfinite(vec)) and (not plant.positive_params or np.all(vec > 0))):
            raise FerlValueError(
                f"{plant.name} block: parameters must be finite"
                f"{' and > 0' if plant.positive_params else ''}, got "
                f"{dict(zip(names, vec.tolist()))}"
                + (f" ({list(varying)} come from the block's inputs)" if varying else ""))
        return vec

    def columns(x, u, prm):
        x = np.asarray(x, float).reshape(-1, 1)
        u = np.asarray(u, float).reshape(-1)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u[:n_u]))):
            raise FerlValueError(f"{plant.name} block: state and inputs must be finite, got "
                                 f"x = {_show(x[:, 0])}, u = {_show(u[:n_u])}")
        return x, u[:n_u].reshape(-1, 1), params_of(u, prm).reshape(-1, 1)

    def checked(out, x):
        if not np.all(np.isfinite(out)):
            raise FerlValueError(f"{plant.name}: state left the model's valid region from "
                                 f"x = {_show(np.ravel(x))}: {_show(out)}")
        return out

    if dt == 0:
        def updfcn(t, x, u, prm):
            return checked(plant._np_rhs(*columns(x, u, prm))[0][:, 0], x)
    else:
        def updfcn(t, x, u, prm):
            return checked(plant._np_step(*columns(x, u, prm), np.full((1, 1), dt))[0][:, 0],
                           x)

    def outfcn(t, x, u, prm):
        y = np.array(x, dtype=float).reshape(-1)
        y[widx] = _wrap_observed(y[widx])
        if plant._np_out is None:
            return y
        return np.concatenate([y, plant._np_out(*columns(x, u, prm))[0][:, 0]])

    system_name(name)
    in_names = signal_list(inputs, "inputs") if inputs is not None else \
        list(plant.input_names) + list(varying)
    out_names = signal_list(outputs, "outputs") if outputs is not None else \
        list(plant.state_names) + list(plant.output_names)
    st_names = signal_list(states, "states") if states is not None else \
        list(plant.state_names)
    if len(in_names) != n_u + len(varying) or len(st_names) != plant.n_states or \
            len(out_names) != plant.n_states + len(plant.output_names):
        raise FerlDimension(
            f"signal names: expected {n_u + len(varying)} inputs, {plant.n_states} states, "
            f"{plant.n_states + len(plant.output_names)} outputs; got {len(in_names)}, "
            f"{len(st_names)}, {len(out_names)}"
        )

    def jacobians(x, u, prm):
        """Exact (A, B, C, D) of the system at (x, u) from CasADi."""
        xc, uc, pc = columns(x, u, prm)
        fun = plant._jacobian_functions()
        args = (xc, uc, pc) if dt == 0 else (xc, uc, pc, dt)
        Jx, Ju, Jp = (np.array(m) for m in fun["rhs" if dt == 0 else "step"](*args))
        Yx, Yu, Yp = (np.array(m) for m in fun["out"](xc, uc, pc))
        A, B = Jx, np.hstack([Ju, Jp[:, vidx]])
        C = np.vstack([np.eye(plant.n_states), Yx])
        D = np.vstack([np.zeros((plant.n_states, B.shape[1])), np.hstack([Yu, Yp[:, vidx]])])
        return A, B, C, D

    return PlantIOSystem(jacobians, updfcn, outfcn, plant=plant, inputs=in_names,
                          outputs=out_names,
                          states=st_names, dt=dt, params=sys_params, name=name or plant.name)


class PlantIOSystem(ct.NonlinearIOSystem):
    """``ct.NonlinearIOSystem`` of a :class:`~ferl_ctrl.Plant` with an exact ``linearize``.

    python-control linearises a nonlinear system by forward differences
    unless the subclass defines the linearisation; this one evaluates the
    CasADi Jacobians of the model (``eps`` is accepted and ignored).
    """

    def __init__(self, jacobians, updfcn, outfcn, plant=None, **kwargs):
        self._jacobians = jacobians
        self.plant = plant
        """The :class:`~ferl_ctrl.Plant` the system was made from (its names and parameters)."""
        super().__init__(updfcn, outfcn, **kwargs)

    def linearize(self, x0, u0=None, t=0, params=None, eps=1e-6, copy_names=False, **kwargs):
        """Exact linearisation at (x0, u0) as a ``ct.StateSpace`` (see ``ct.linearize``)."""
        from control.statesp import StateSpace

        if isinstance(x0, ct.OperatingPoint):
            u0 = x0.inputs if u0 is None else u0
            x0 = x0.states
        x0 = np.broadcast_to(np.asarray(x0, float).reshape(-1), (self.nstates,))
        u0 = np.broadcast_to(np.asarray(0.0 if u0 is None else u0, float).reshape(-1),
                             (self.ninputs,))
        self._update_params(params)
        A, B, C, D = self._jacobians(x0, u0, self._current_params)
        linsys = StateSpace(A, B, C, D, self.dt, remove_useless_states=False)
        if copy_names:
            linsys._copy_names(self, prefix_suffix_name="linearized")
        return StateSpace(linsys, **kwargs)

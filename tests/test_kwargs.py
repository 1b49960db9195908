"""Meta-test in python-control's manner (its tests/kwargs_test.py): every public callable
that takes ``**kwargs`` refuses an unknown keyword with a typed error naming it, and the
table below covers every such callable."""

import inspect

import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
import ferl_ctrl.rl as rl
from ferl_ctrl.models import pendulum

# **kwargs that are data, not options: the bounds of a ParameterSpace are its keywords;
# Policy's are its subclasses' constructor options; ControllerIOSystem passes them to
# python-control's NonlinearIOSystem (which checks them itself).
EXEMPT = {"ParameterSpace", "Policy", "ControllerIOSystem"}


TINY = rl.DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)


def _plant():
    return pendulum.plant()


def _part():
    space = pendulum.default_space()
    return fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space)


def _ens():
    pol = fc.LinearPolicy([[300.0, 150.0]], u_max=50.0)
    return fc.FuzzyEnsemble([pol, pol], _part())


CALLS = {
    "PID": lambda kw: fc.PID(kp=1.0, **kw),
    "create_pid_iosystem": lambda kw: fc.create_pid_iosystem(kp=1.0, **kw),
    "create_lqr_iosystem": lambda kw: fc.create_lqr_iosystem(_plant(), **kw),
    "create_gainsched_lqr_iosystem": lambda kw: fc.create_gainsched_lqr_iosystem(
        _plant(), [[6.5, 1.0], [7.5, 1.0], [7.0, 2.0]], **kw),
    "create_swingup_iosystem": lambda kw: fc.create_swingup_iosystem(**kw),
    "swingup_success": lambda kw: fc.swingup_success(np.zeros((1, 200, 2)), 0.05, **kw),
    "tracking_rmse": lambda kw: fc.tracking_rmse(np.zeros((5, 3)), np.zeros((5, 3)), **kw),
    "train_policies": lambda kw: fc.train_policies(
        pendulum.swingup_task(steps=20, success_time=0.5), _part(), config=TINY, validation=1,
        retries=0, progress=False, **kw),
    "refine_ensemble": lambda kw: fc.refine_ensemble(
        pendulum.swingup_task(steps=20, success_time=0.5), _part(), _ens().bank, budget=0,
        n_validation=4, config=TINY, **kw),
    "BatchRLS": lambda kw: fc.BatchRLS(2, **kw),
    "ModelEstimator": lambda kw: fc.ModelEstimator(pendulum.RLS_MODEL, **kw),
    "RLS": lambda kw: fc.RLS(2, **kw),
    "create_rls_estimator": lambda kw: fc.create_rls_estimator(pendulum.RLS_MODEL, **kw),
    "FuzzyEnsemble": lambda kw: fc.FuzzyEnsemble(_ens().bank, _part(), **kw),
    "SwitchedEnsemble": lambda kw: fc.SwitchedEnsemble(_ens().bank, _part(),
                                                       pendulum.near_upright(), **kw),
    "ValidatedEnsemble": lambda kw: fc.ValidatedEnsemble(_ens().bank, _part(), fc.ValidityMap(
        [[7.0, 1.0]], [[0.0, 0.0]], pendulum.default_space(), k=1), **kw),
    "create_ensemble_iosystem": lambda kw: fc.create_ensemble_iosystem(_ens(), _plant(), **kw),
    "create_controller_iosystem": lambda kw: fc.create_controller_iosystem(
        fc.LinearPolicy([[1.0, 1.0]]), _plant(), **kw),
    "choose_n_clusters": lambda kw: fc.choose_n_clusters(
        pendulum.default_space().grid(4), [2, 3], **kw),
    "fcm": lambda kw: fc.fcm(pendulum.default_space().grid(4), 2, **kw),
    "as_plant": lambda kw: fc.as_plant(
        ct.nlsys(lambda t, x, u, p: -x + u, None, states=1, inputs=1, outputs=1), dt=0.1, **kw),
    "rollout": lambda kw: fc.rollout(_plant(), _ens(), {"l": 7.0, "m": 1.0}, [0.1, 0.0],
                                     steps=2, **kw),
}


def _with_kwargs():
    names = set()
    for mod in (fc, rl):
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isclass(obj) and issubclass(obj, BaseException):
                continue
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            try:
                sig = inspect.signature(obj.__init__ if inspect.isclass(obj) else obj)
            except (TypeError, ValueError):
                continue
            if any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values()):
                names.add(name)
    return names


def test_the_table_covers_every_callable_with_kwargs():
    assert _with_kwargs() - EXEMPT - set(CALLS) == set()


@pytest.mark.parametrize("name", sorted(CALLS))
def test_unknown_keyword_is_a_typed_error(name):
    CALLS[name]({})                          # the call itself is valid
    with pytest.raises(fc.FerlArgument, match="bogus_keyword"):
        CALLS[name]({"bogus_keyword": 1})

"""Bad input across the public API and the CLI: typed errors that name the argument.

Every case asserts that the error is a :class:`ferl_ctrl.FerlError` *and* the
built-in a caller would catch (``TypeError`` for a wrong kind of argument,
``ValueError`` for a wrong value or shape), that the message names the
offending argument, and, where practical, that it shows the bad value.  The CLI
cases assert exit status 2 and a single ``ferl: error: ...`` line on stderr.
"""

import functools
import json
import os
import re

import casadi as ca
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import metrics, pretrained
from ferl_ctrl._codegen import numpy_function
from ferl_ctrl.checks import _show
from ferl_ctrl.cli import main
from ferl_ctrl.models import pendulum
from ferl_ctrl.models import slung_load as sl

NAN, INF = float("nan"), float("inf")
P = {"l": 7.0, "m": 1.5}


# --- small shared objects (built once, never mutated by the cases) -------------------

@functools.cache
def space():
    return fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


@functools.cache
def part():
    return fc.fcm(space().grid(4), 4, space=space(), seed=0)


def bank():
    return fc.PolicyBank([fc.LinearPolicy([[400.0, 150.0]], u_max=50.0) for _ in range(4)])


def ens(**kw):
    return fc.FuzzyEnsemble(bank(), part(), **kw)


@functools.cache
def pend():
    return pendulum.plant()


@functools.cache
def slung():
    return sl.plant()


def lin():
    return fc.LinearPolicy([[400.0, 150.0]], u_max=50.0)


def mlp(**kw):
    args = dict(weights=[np.ones((3, 2)), np.ones((1, 3))], biases=[np.zeros(3), np.zeros(1)],
                u_max=5.0, observation="identity")
    args.update(kw)
    return fc.MLPPolicy(**args)


def roll(**kw):
    args = dict(plant=pend(), controller=lin(), params=P, x0=[0.1, 0.0], steps=3)
    args.update(kw)
    return fc.rollout(**args)


def task():
    return pendulum.swingup_task(steps=20, success_time=0.5)


SUCCESS_TRAJ = np.zeros((2, 200, 2))


def C(call, exc, name, value=None, id=None):
    """One bad input: ``call()`` must raise ``exc`` (TypeError/ValueError) naming ``name``."""
    return pytest.param(call, exc, name, value, id=id)


# --- the cases ---------------------------------------------------------------------

CASES = [
    # ParameterSpace
    C(lambda: fc.ParameterSpace(l=(8.0, 6.0)), ValueError, "l", "8", id="space-reversed"),
    C(lambda: fc.ParameterSpace(l=(6.0, NAN)), ValueError, "l", "nan", id="space-nan"),
    C(lambda: fc.ParameterSpace(l=(6.0, INF)), ValueError, "l", "inf", id="space-inf"),
    C(lambda: fc.ParameterSpace(l=(6.0,)), TypeError, "l", id="space-one-bound"),
    C(lambda: fc.ParameterSpace(l=(1.0, 2.0, 3.0)), TypeError, "l", id="space-three-bounds"),
    C(lambda: fc.ParameterSpace(l="ab"), TypeError, "l", "ab", id="space-string"),
    C(lambda: fc.ParameterSpace(l=(6.0, 6.0)), ValueError, "l", "6", id="space-empty-interval"),
    C(lambda: fc.ParameterSpace(l=(1 + 1j, 2.0)), TypeError, "l", id="space-complex"),
    C(lambda: fc.ParameterSpace(), TypeError, "bound", id="space-no-parameters"),
    C(lambda: space().grid(0), ValueError, "num", "0", id="space-grid-zero"),
    C(lambda: space().grid(-2), ValueError, "num", "-2", id="space-grid-negative"),
    C(lambda: space().grid(2.5), TypeError, "num", "2.5", id="space-grid-float"),
    C(lambda: space().sample(-1), ValueError, "n", "-1", id="space-sample-negative"),
    C(lambda: space().normalize([[7.0, 1.0, 3.0]]), ValueError, "parameters", "(1, 3)",
      id="space-normalize-width"),
    C(lambda: space().normalize([[NAN, 1.0]]), ValueError, "parameters", "nan",
      id="space-normalize-nan"),
    # fcm
    C(lambda: fc.fcm(space().grid(3), 1), ValueError, "n_clusters", "1", id="fcm-one-cluster"),
    C(lambda: fc.fcm(space().grid(2), 5), ValueError, "n_clusters", "5", id="fcm-too-many"),
    C(lambda: fc.fcm(space().grid(3), 0), ValueError, "n_clusters", "0", id="fcm-zero"),
    C(lambda: fc.fcm(space().grid(3), 2.5), TypeError, "n_clusters", "2.5", id="fcm-float-k"),
    C(lambda: fc.fcm(space().grid(3), 2, q=1.0), ValueError, "q", "1", id="fcm-q-one"),
    C(lambda: fc.fcm(space().grid(3), 2, q=0.5), ValueError, "q", "0.5", id="fcm-q-below-one"),
    C(lambda: fc.fcm(space().grid(3), 2, q=NAN), ValueError, "q", "nan", id="fcm-q-nan"),
    C(lambda: fc.fcm(space().grid(3), 2, tol=-1.0), ValueError, "tol", "-1", id="fcm-tol-neg"),
    C(lambda: fc.fcm(space().grid(3), 2, max_iter=0), ValueError, "max_iter", "0",
      id="fcm-max-iter-zero"),
    C(lambda: fc.fcm(space().grid(3), 2, n_init=0), ValueError, "n_init", "0",
      id="fcm-n-init-zero"),
    C(lambda: fc.fcm([[1.0, NAN], [2.0, 3.0], [4.0, 5.0]], 2), ValueError, "samples", "nan",
      id="fcm-nan-sample"),
    C(lambda: fc.fcm([[1.0, INF], [2.0, 3.0], [4.0, 5.0]], 2), ValueError, "samples", "inf",
      id="fcm-inf-sample"),
    C(lambda: fc.fcm([["a", "b"], ["c", "d"]], 2), TypeError, "samples", id="fcm-strings"),
    C(lambda: fc.fcm(np.zeros((2, 2, 2)), 2), ValueError, "samples", "shape", id="fcm-3d"),
    C(lambda: fc.fcm(np.zeros((0, 2)), 2), ValueError, "samples", id="fcm-empty"),
    C(lambda: fc.fcm(space().grid(3), 2, bogus=1), TypeError, "bogus", id="fcm-unknown-kw"),
    C(lambda: fc.fcm(space().grid(3), 2, init=np.ones((3, 2))), ValueError, "init",
      id="fcm-init-shape"),
    # FuzzyPartition
    C(lambda: fc.FuzzyPartition([[1.0, NAN], [2.0, 3.0]]), ValueError, "centers", "nan",
      id="part-nan-centre"),
    C(lambda: fc.FuzzyPartition([[1.0, 2.0], [3.0, 4.0]], q=1.0), ValueError, "q", "1",
      id="part-q-one"),
    C(lambda: fc.FuzzyPartition([1.0, 2.0, 3.0]), ValueError, "centers", "shape",
      id="part-1d"),
    C(lambda: fc.FuzzyPartition([["a", "b"], ["c", "d"]]), TypeError, "centers",
      id="part-strings"),
    C(lambda: part().memberships([7.0, NAN]), ValueError, "psi", "nan", id="part-mu-nan"),
    C(lambda: part().memberships([7.0, 1.0, 2.0]), ValueError, "psi", "shape",
      id="part-mu-width"),
    C(lambda: part().memberships([[7.0 + 1j, 1.0]]), TypeError, "psi", id="part-mu-complex"),
    C(lambda: part().memberships("ab"), TypeError, "psi", id="part-mu-string"),
    C(lambda: part().nearest([INF, 1.0]), ValueError, "psi", "inf", id="part-nearest-inf"),
    C(lambda: fc.FuzzyPartition.from_dict({"q": 2.0}), TypeError, "centers",
      id="part-from-dict-missing"),
    C(lambda: fc.FuzzyPartition.from_dict([1, 2]), TypeError, "dict", id="part-from-dict-list"),
    # FuzzyEnsemble
    C(lambda: ens(fusion="magic"), ValueError, "fusion", "magic", id="ens-fusion"),
    C(lambda: ens(agreement_tol=-0.5), ValueError, "agreement_tol", "-0.5", id="ens-tol-neg"),
    C(lambda: ens(agreement_tol=NAN), ValueError, "agreement_tol", "nan", id="ens-tol-nan"),
    C(lambda: ens(agreement_units="furlongs"), ValueError, "agreement_units", "furlongs",
      id="ens-units"),
    C(lambda: ens(bogus=1), TypeError, "bogus", id="ens-unknown-kw"),
    C(lambda: fc.FuzzyEnsemble(
      fc.PolicyBank([lin() for _ in range(3)]), part()), ValueError, "bank", "3",
      id="ens-bank-size"),
    C(lambda: fc.FuzzyEnsemble(bank(), "partition"), TypeError, "partition",
      id="ens-partition-type"),
    C(lambda: fc.FuzzyEnsemble(bank(), part(), param_names=("l",)), ValueError, "param_names",
      id="ens-param-names"),
    C(lambda: ens().act([0.1, 0.0], [7.0, NAN]), ValueError, "psi", "nan", id="ens-act-psi-nan"),
    C(lambda: ens().act([NAN, 0.0], [7.0, 1.5]), ValueError, "states", "nan", id="ens-act-x-nan"),
    C(lambda: ens().act([0.1, 0.0], [7.0, 1.5, 2.0]), ValueError, "psi", id="ens-act-psi-width"),
    C(lambda: ens().act(np.zeros((3, 2)), np.full((2, 2), 7.0)), ValueError, "psi",
      id="ens-act-batch-mismatch"),
    C(lambda: ens().act([0.1 + 1j, 0.0], [7.0, 1.5]), TypeError, "states", id="ens-act-complex"),
    C(lambda: ens().act("ab", [7.0, 1.5]), TypeError, "states", id="ens-act-string"),
    C(lambda: ens().weights([7.0, INF]), ValueError, "psi", "inf", id="ens-weights-inf"),
    # PolicyBank
    C(lambda: fc.PolicyBank([]), ValueError, "policy", id="bank-empty"),
    C(lambda: fc.PolicyBank([lin(), "x"]), TypeError, "policies", "str", id="bank-not-policy"),
    C(lambda: fc.PolicyBank([lin(), fc.LinearPolicy([[1.0, 2.0], [3.0, 4.0]])]), ValueError,
      "n_act", id="bank-mixed-actions"),
    C(lambda: bank().act([NAN, 0.0]), ValueError, "states", "nan", id="bank-act-nan"),
    C(lambda: fc.PolicyBank.load("/nonexistent/bank"), ValueError, "folder",
      "/nonexistent/bank",
      id="bank-load-missing"),
    # LinearPolicy
    C(lambda: fc.LinearPolicy([[NAN, 1.0]]), ValueError, "K", "nan", id="lin-k-nan"),
    C(lambda: fc.LinearPolicy([[INF, 1.0]]), ValueError, "K", "inf", id="lin-k-inf"),
    C(lambda: fc.LinearPolicy(np.empty((1, 0))), ValueError, "K", id="lin-k-empty"),
    C(lambda: fc.LinearPolicy(np.ones((1, 2, 2))), ValueError, "K", "shape", id="lin-k-3d"),
    C(lambda: fc.LinearPolicy([["a", "b"]]), TypeError, "K", id="lin-k-strings"),
    C(lambda: fc.LinearPolicy([[1 + 1j, 1.0]]), TypeError, "K", id="lin-k-complex"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], u_max=-1.0), ValueError, "u_max", "-1",
      id="lin-umax-neg"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], u_max=0.0), ValueError, "u_max", "0",
      id="lin-umax-zero"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], u_max=NAN), ValueError, "u_max", "nan",
      id="lin-umax-nan"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], x_ref=[0.0]), ValueError, "x_ref",
      id="lin-xref-shape"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], u_ref=[0.0, 1.0]), ValueError, "u_ref",
      id="lin-uref-shape"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], x_ref=[NAN, 0.0]), ValueError, "x_ref", "nan",
      id="lin-xref-nan"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], observation="no-such-obs"), ValueError,
      "observation", "no-such-obs", id="lin-observation"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], metadata=[1]), TypeError, "metadata",
      id="lin-metadata"),
    C(lambda: lin().act([NAN, 0.0]), ValueError, "states", "nan", id="lin-act-nan"),
    C(lambda: lin().act([0.0, 0.0, 0.0]), ValueError, "states", id="lin-act-width"),
    # CallablePolicy
    C(lambda: fc.CallablePolicy(42, 1), TypeError, "fn", "int", id="call-fn-not-callable"),
    C(lambda: fc.CallablePolicy(lambda x: x, 0), ValueError, "n_act", "0", id="call-n-act-zero"),
    C(lambda: fc.CallablePolicy(lambda x: x, 1.5), TypeError, "n_act", "1.5",
      id="call-n-act-float"),
    C(lambda: fc.CallablePolicy(lambda x: x, 1, u_max=-2.0), ValueError, "u_max", "-2",
      id="call-umax-neg"),
    C(lambda: fc.CallablePolicy(lambda x: x, 1, obs_dim=0), ValueError, "obs_dim", "0",
      id="call-obs-dim-zero"),
    C(lambda: fc.CallablePolicy(lambda x: x, 1, observation="nope"), ValueError,
      "observation", "nope", id="call-observation"),
    # MLPPolicy
    C(lambda: mlp(u_max=None), ValueError, "u_max", id="mlp-umax-required"),
    C(lambda: mlp(u_max=-1.0), ValueError, "u_max", "-1", id="mlp-umax-neg"),
    C(lambda: mlp(weights=[np.ones((3, 2))]), ValueError, "weights", id="mlp-count-mismatch"),
    C(lambda: mlp(weights=[np.ones((3, 2)), np.ones((1, 4))]), ValueError, "weight",
      id="mlp-shape-chain"),
    C(lambda: mlp(biases=[np.zeros(2), np.zeros(1)]), ValueError, "bias", id="mlp-bias-shape"),
    C(lambda: mlp(weights=[np.full((3, 2), NAN), np.ones((1, 3))]), ValueError, "weights",
      "nan", id="mlp-weights-nan"),
    C(lambda: mlp(hidden_activation="swish2"), ValueError, "hidden_activation", "swish2",
      id="mlp-hidden-act"),
    C(lambda: mlp(output_activation="cube"), ValueError, "output_activation", "cube",
      id="mlp-output-act"),
    C(lambda: mlp(weights=[], biases=[]), ValueError, "weights", id="mlp-no-layers"),
    C(lambda: mlp(weights="abc"), TypeError, "weights", id="mlp-weights-string"),
    C(lambda: mlp().act([0.1, NAN]), ValueError, "states", "nan", id="mlp-act-nan"),
    # rollout
    C(lambda: roll(plant=None), TypeError, "plant", "None", id="roll-plant-none"),
    C(lambda: roll(controller=None), TypeError, "controller", "None", id="roll-controller-none"),
    C(lambda: roll(controller=42), TypeError, "controller", "int", id="roll-controller-int"),
    C(lambda: roll(steps=0), ValueError, "steps", "0", id="roll-steps-zero"),
    C(lambda: roll(steps=-5), ValueError, "steps", "-5", id="roll-steps-neg"),
    C(lambda: roll(steps=2.5), TypeError, "steps", "2.5", id="roll-steps-float"),
    C(lambda: roll(dt=0.0), ValueError, "dt", "0", id="roll-dt-zero"),
    C(lambda: roll(dt=-0.1), ValueError, "dt", "-0.1", id="roll-dt-neg"),
    C(lambda: roll(dt=NAN), ValueError, "dt", "nan", id="roll-dt-nan"),
    C(lambda: roll(x0=[NAN, 0.0]), ValueError, "x0", "nan", id="roll-x0-nan"),
    C(lambda: roll(x0=[0.1, 0.0, 0.0]), ValueError, "x0", id="roll-x0-width"),
    C(lambda: roll(x0=[0.1 + 1j, 0.0]), TypeError, "x0", id="roll-x0-complex"),
    C(lambda: roll(x0="ab"), TypeError, "x0", id="roll-x0-string"),
    C(lambda: roll(params={"l": 7.0, "m": 1.5, "zz": 1.0}), ValueError, "zz",
      id="roll-params-unknown"),
    C(lambda: roll(params={"l": -7.0, "m": 1.5}), ValueError, "l", "-7", id="roll-params-neg"),
    C(lambda: roll(params={"l": NAN, "m": 1.5}), ValueError, "parameters", "nan",
      id="roll-params-nan"),
    C(lambda: roll(noise_std=[1.0, 2.0, 3.0]), ValueError, "noise_std", id="roll-noise-shape"),
    C(lambda: roll(noise_std=-1.0), ValueError, "noise_std", "-1", id="roll-noise-neg"),
    C(lambda: roll(noise_std=NAN), ValueError, "noise_std", "nan", id="roll-noise-nan"),
    C(lambda: roll(backend="fortran"), ValueError, "backend", "fortran", id="roll-backend"),
    C(lambda: roll(bogus=1), TypeError, "bogus", id="roll-unknown-kw"),
    C(lambda: roll(schedule={"l": [(NAN, 7.5)]}), ValueError, "schedule", "nan",
      id="roll-schedule-nan-time"),
    # pendulum plant
    C(lambda: pendulum.plant(u_max=-1.0), ValueError, "u_max", "-1", id="pend-umax-neg"),
    C(lambda: pendulum.plant(u_max=NAN), ValueError, "u_max", "nan", id="pend-umax-nan"),
    C(lambda: pendulum.plant(dt=0.0), ValueError, "dt", "0", id="pend-dt-zero"),
    C(lambda: pendulum.plant(dt=-0.05), ValueError, "dt", "-0.05", id="pend-dt-neg"),
    C(lambda: pendulum.plant(substeps=0), ValueError, "substeps", "0", id="pend-substeps-zero"),
    C(lambda: pendulum.plant(substeps=1.5), TypeError, "substeps", "1.5",
      id="pend-substeps-float"),
    C(lambda: pendulum.plant(g=-9.81), ValueError, "g", "-9.81", id="pend-g-neg"),
    C(lambda: pendulum.plant(bogus=1), TypeError, "bogus", id="pend-unknown-kw"),
    C(lambda: pend().rhs([NAN, 0.0], [0.0], P), ValueError, "x", "nan", id="pend-rhs-x-nan"),
    C(lambda: pend().rhs([0.0, 0.0, 0.0], [0.0], P), ValueError, "x", id="pend-rhs-x-width"),
    C(lambda: pend().rhs([0.0, 0.0], [NAN], P), ValueError, "u", "nan", id="pend-rhs-u-nan"),
    C(lambda: pend().rhs([0.0, 0.0], [[0.0, 1.0]], P), ValueError, "u", id="pend-rhs-u-width"),
    C(lambda: pend().rhs([0.0, 0.0], [0.0], {"l": 0.0, "m": 1.0}), ValueError, "l", "0",
      id="pend-rhs-l-zero"),
    C(lambda: pend().rhs([0.0, 0.0], [0.0], {"l": 7.0, "m": -1.0}), ValueError, "m", "-1",
      id="pend-rhs-m-neg"),
    C(lambda: pend().rhs([0.0 + 1j, 0.0], [0.0], P), TypeError, "x", id="pend-rhs-complex"),
    C(lambda: pend().step([NAN, 0.0], [0.0], P), ValueError, "x", "nan", id="pend-step-x-nan"),
    C(lambda: pend().step([0.0, 0.0], [INF], P), ValueError, "u", "inf", id="pend-step-u-inf"),
    C(lambda: pend().step([0.0, 0.0], [0.0], P, dt=0.0), ValueError, "dt", "0",
      id="pend-step-dt-zero"),
    C(lambda: pend().step([0.0, 0.0], [0.0], P, backend="fortran"), ValueError, "backend",
      "fortran", id="pend-step-backend"),
    C(lambda: pend().step([0.0, 0.0], [0.0], {"l": NAN, "m": 1.0}), ValueError, "parameters", "nan",
      id="pend-step-param-nan"),
    C(lambda: pend().linearize([0.0, 0.0], [0.0], P, dt=-1.0), ValueError, "dt", "-1",
      id="pend-lin-dt-neg"),
    C(lambda: pend().linearize([0.0, 0.0], [0.0], {"l": -1.0, "m": 1.0}), ValueError, "l",
      "-1", id="pend-lin-param-neg"),
    C(lambda: pend().to_iosys(dt=-0.1), ValueError, "dt", "-0.1", id="pend-iosys-dt-neg"),
    C(lambda: pend().to_iosys(params={"l": 7.0, "q": 1.0}), ValueError, "q",
      id="pend-iosys-params-unknown"),
    C(lambda: pend().to_iosys(varying=("zz",)), ValueError, "zz", id="pend-iosys-varying"),
    C(lambda: pend().to_iosys(inputs=["a", "b", "c"]), ValueError, "inputs",
      id="pend-iosys-inputs"),
    C(lambda: pend().to_iosys(params={"l": NAN, "m": 1.0}), ValueError, "parameters", "nan",
      id="pend-iosys-param-nan"),
    C(lambda: pend().param_array({"l": 7.0, "m": "heavy"}), TypeError, "m", "heavy",
      id="pend-param-string"),
    # slung-load model
    C(lambda: sl.plant(dt=0.0), ValueError, "dt", "0", id="slung-dt-zero"),
    C(lambda: sl.plant(substeps=0), ValueError, "substeps", "0", id="slung-substeps-zero"),
    C(lambda: sl.plant(f_max=-1.0), ValueError, "f_max", "-1", id="slung-fmax-neg"),
    C(lambda: sl.plant(alpha_max=2.0), ValueError, "alpha_max", "2", id="slung-alpha-max"),
    C(lambda: sl.plant(alpha_max=0.0), ValueError, "alpha_max", "0", id="slung-alpha-max-zero"),
    C(lambda: sl.plant(g=0.0), ValueError, "g", "0", id="slung-g-zero"),
    C(lambda: sl.plant(bogus=1), TypeError, "bogus", id="slung-unknown-kw"),
    C(lambda: sl.hover_force({"m_q": -1.0, "m_l": 0.06, "L": 0.75}), ValueError, "m_q", "-1",
      id="slung-hover-neg-mass"),
    C(lambda: sl.hover_force({"m_q": 1.2, "m_l": 0.06, "L": NAN}), ValueError, "parameters", "nan",
      id="slung-hover-nan"),
    C(lambda: sl.load_position(np.zeros(9)), ValueError, "x", id="slung-loadpos-width"),
    C(lambda: sl.energy(np.full(10, NAN)), ValueError, "x", "nan", id="slung-energy-nan"),
    C(lambda: slung().rhs(np.zeros(10), np.zeros(5), sl.NOMINAL), ValueError, "u",
      id="slung-rhs-u-width"),
    C(lambda: slung().step(np.zeros(9), np.zeros(6), sl.NOMINAL), ValueError, "x",
      id="slung-step-x-width"),
    C(lambda: slung().step(np.zeros(10), np.zeros(6), {**sl.NOMINAL, "L": 0.0}), ValueError,
      "L", "0", id="slung-step-L-zero"),
    # RLS and create_rls_estimator
    C(lambda: fc.RLS(0), ValueError, "n_params", "0", id="rls-zero-params"),
    C(lambda: fc.RLS(2.5), TypeError, "n_params", "2.5", id="rls-float-params"),
    C(lambda: fc.RLS(2, forgetting=0.0), ValueError, "forgetting", "0", id="rls-forget-zero"),
    C(lambda: fc.RLS(2, forgetting=1.5), ValueError, "forgetting", "1.5", id="rls-forget-big"),
    C(lambda: fc.RLS(2, forgetting=NAN), ValueError, "forgetting", "nan", id="rls-forget-nan"),
    C(lambda: fc.RLS(2, theta0=[1.0, 2.0, 3.0]), ValueError, "theta0", id="rls-theta0-shape"),
    C(lambda: fc.RLS(2, theta0=[NAN, 1.0]), ValueError, "theta0", "nan", id="rls-theta0-nan"),
    C(lambda: fc.RLS(2, P0=-1.0), ValueError, "P0", "-1", id="rls-p0-neg"),
    C(lambda: fc.RLS(2, P0=np.ones((3, 3))), ValueError, "P0", id="rls-p0-shape"),
    C(lambda: fc.RLS(2, bogus=1), TypeError, "bogus", id="rls-unknown-kw"),
    C(lambda: fc.RLS(2).reset(theta0=[1.0, 2.0, 3.0]), ValueError, "theta0",
      id="rls-reset-shape"),
    C(lambda: fc.RLS(2).reset(theta0=[NAN, NAN]), ValueError, "theta0", "nan",
      id="rls-reset-nan"),
    C(lambda: fc.RLS(2).update(["a", "b"], 1.0), TypeError, "phi", id="rls-update-strings"),
    C(lambda: fc.RLS(2).update([1.0, 2.0, 3.0], 1.0), ValueError, "phi", id="rls-update-width"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL,
                                      forgetting=2.0), ValueError, "forgetting", "2",
      id="rlsblk-forgetting"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL, dt=0.0), ValueError, "dt", "0",
      id="rlsblk-dt-zero"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL,
                                      regression="magic"), ValueError, "regression",
      "magic", id="rlsblk-regression"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL, P0=-1.0), ValueError, "P0", "-1",
      id="rlsblk-p0-neg"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL, bogus=1), TypeError, "bogus",
      id="rlsblk-unknown-kw"),
    C(lambda: fc.create_rls_estimator(42), TypeError, "model", "42", id="rlsblk-model-int"),
    # PID
    C(lambda: fc.PID(kp=NAN), ValueError, "kp", "nan", id="pid-kp-nan"),
    C(lambda: fc.PID(kp=INF), ValueError, "kp", "inf", id="pid-kp-inf"),
    C(lambda: fc.PID(kp="a"), TypeError, "kp", "a", id="pid-kp-string"),
    C(lambda: fc.PID(kp=1.0, dt=0.0), ValueError, "dt", "0", id="pid-dt-zero"),
    C(lambda: fc.PID(kp=1.0, dt=-0.1), ValueError, "dt", "-0.1", id="pid-dt-neg"),
    C(lambda: fc.PID(kp=1.0, setpoint=NAN), ValueError, "setpoint", "nan", id="pid-setpoint-nan"),
    C(lambda: fc.PID(kp=1.0, u_max=1.0, u_min=2.0), ValueError, "u_min", "2", id="pid-umin-gt"),
    C(lambda: fc.PID(kp=1.0, u_max=NAN), ValueError, "u_max", "nan", id="pid-umax-nan"),
    C(lambda: fc.PID(kp=1.0, anti_windup="magic"), ValueError, "anti_windup", "magic",
      id="pid-antiwindup"),
    C(lambda: fc.PID(kp=1.0, n_filter=0.0), ValueError, "n_filter", "0", id="pid-nfilter-zero"),
    C(lambda: fc.PID(kp=1.0, tf=-1.0), ValueError, "tf", "-1", id="pid-tf-neg"),
    C(lambda: fc.PID(kp=1.0, tt=0.0, ki=1.0), ValueError, "tt", "0", id="pid-tt-zero"),
    C(lambda: fc.PID(kp=1.0, sign=0), ValueError, "sign", "0", id="pid-sign"),
    C(lambda: fc.PID(kp=1.0, n_inputs=0), ValueError, "n_inputs", "0", id="pid-ninputs-zero"),
    C(lambda: fc.PID(kp=1.0, n_inputs=2, input_index=2), ValueError, "input_index", "2",
      id="pid-input-index"),
    C(lambda: fc.PID(kp=1.0, b=NAN), ValueError, "b", "nan", id="pid-b-nan"),
    C(lambda: fc.create_pid_iosystem(kp=1.0, dt=0.0), ValueError, "dt", "0",
      id="pidblk-dt-zero"),
    C(lambda: fc.create_pid_iosystem(kp=NAN), ValueError, "kp", "nan", id="pidblk-kp-nan"),
    C(lambda: fc.create_pid_iosystem(kp=1.0, bogus=1), TypeError, "bogus",
      id="pidblk-unknown-kw"),
    # LQR
    C(lambda: fc.LQR(pend(), Q=-1.0, params=P), ValueError, "Q", "-1", id="lqr-q-neg"),
    C(lambda: fc.LQR(pend(), R=0.0, params=P), ValueError, "R", "0", id="lqr-r-zero"),
    C(lambda: fc.LQR(pend(), R=-1.0, params=P), ValueError, "R", "-1", id="lqr-r-neg"),
    C(lambda: fc.LQR(pend(), Q=np.ones((3, 3)), params=P), ValueError, "Q", id="lqr-q-shape"),
    C(lambda: fc.LQR(pend(), Q=[[1.0, 0.0], [0.0, NAN]], params=P), ValueError, "Q", "nan",
      id="lqr-q-nan"),
    C(lambda: fc.LQR(pend(), R=NAN, params=P), ValueError, "R", "nan", id="lqr-r-nan"),
    C(lambda: fc.LQR(pend(), x_eq=[0.0], params=P), ValueError, "x_eq", id="lqr-xeq-shape"),
    C(lambda: fc.LQR(pend(), x_eq=[NAN, 0.0], params=P), ValueError, "x_eq", "nan",
      id="lqr-xeq-nan"),
    C(lambda: fc.LQR(pend(), params={"l": -1.0, "m": 1.0}), ValueError, "l", "-1",
      id="lqr-param-neg"),
    C(lambda: fc.LQR(pend(), params=P, dt=0.0), ValueError, "dt", "0", id="lqr-dt-zero"),
    C(lambda: fc.LQR(pend(), params=P, u_max=-1.0), ValueError, "u_max", "-1",
      id="lqr-umax-neg"),
    C(lambda: fc.LQR(pend(), params=P, control_inputs=["zz"]), ValueError, "zz",
      id="lqr-control-inputs"),
    C(lambda: fc.create_lqr_iosystem(pend(), R=0.0, params=P), ValueError, "R", "0",
      id="lqrblk-r-zero"),
    C(lambda: fc.create_lqr_iosystem(pend(), params=P, bogus=1), TypeError, "bogus",
      id="lqrblk-unknown-kw"),
    # EnergySwingUp
    C(lambda: fc.EnergySwingUp(u_max=0.0), ValueError, "u_max", "0", id="swing-umax-zero"),
    C(lambda: fc.EnergySwingUp(u_max=NAN), ValueError, "u_max", "nan", id="swing-umax-nan"),
    C(lambda: fc.EnergySwingUp(dt=-0.05), ValueError, "dt", "-0.05", id="swing-dt-neg"),
    C(lambda: fc.EnergySwingUp(g=0.0), ValueError, "g", "0", id="swing-g-zero"),
    C(lambda: fc.EnergySwingUp(catch_angle=-0.3), ValueError, "catch_angle", "-0.3",
      id="swing-catch-neg"),
    C(lambda: fc.EnergySwingUp(R=0.0), ValueError, "R", "0", id="swing-r-zero"),
    C(lambda: fc.EnergySwingUp(Q=(1.0,)), ValueError, "Q", id="swing-q-shape"),
    C(lambda: fc.EnergySwingUp(params={"l": -7.0, "m": 1.0}), ValueError, "l", "-7",
      id="swing-param-neg"),
    C(lambda: fc.EnergySwingUp(plan_horizon=0.0, plan=True), ValueError, "plan_horizon", "0",
      id="swing-horizon-zero"),
    C(lambda: fc.EnergySwingUp(params=P).act([NAN, 0.0]), ValueError, "states", "nan",
      id="swing-act-nan"),
    # metrics
    C(lambda: metrics.swingup_success(SUCCESS_TRAJ, dt=0.05, tol=-0.1), ValueError, "tol",
      "-0.1", id="succ-tol-neg"),
    C(lambda: metrics.swingup_success(SUCCESS_TRAJ, dt=0.0), ValueError, "dt", "0",
      id="succ-dt-zero"),
    C(lambda: metrics.swingup_success(SUCCESS_TRAJ, dt=0.05, hold=-1.0), ValueError, "hold",
      "-1", id="succ-hold-neg"),
    C(lambda: metrics.swingup_success(SUCCESS_TRAJ, dt=0.05, criterion="vibes"), ValueError,
      "criterion", "vibes", id="succ-criterion"),
    C(lambda: metrics.swingup_success(SUCCESS_TRAJ, dt=0.05, bogus=1), TypeError, "bogus",
      id="succ-unknown-kw"),
    C(lambda: metrics.swingup_success("abc", dt=0.05), TypeError, "trajectories",
      id="succ-string"),
    C(lambda: metrics.swingup_time(SUCCESS_TRAJ, dt=-0.05), ValueError, "dt", "-0.05",
      id="stime-dt-neg"),
    C(lambda: metrics.failure_rate([]), ValueError, "at least one", id="frate-empty"),
    C(lambda: metrics.failure_rate([0.5, 1.0]), TypeError, "success", "float64", id="frate-float"),
    C(lambda: metrics.failure_rate([2, 0]), TypeError, "success", "int64", id="frate-two"),
    C(lambda: metrics.failure_rate(["yes", "no"]), TypeError, "success", id="frate-strings"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.zeros((9, 3))), ValueError,
      "reference", id="rmse-shape"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.zeros((10, 3)), window=-1.0,
                                  time=np.arange(10) * 0.1),
      ValueError, "window", "-1", id="rmse-window-neg"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.zeros((10, 3)), time=np.ones(9)),
      ValueError, "time", id="rmse-time-shape"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.zeros((10, 3)), bogus=1), TypeError,
      "bogus", id="rmse-unknown-kw"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.zeros((10, 3)), axes=("x",)),
      ValueError, "axes", id="rmse-axes"),
    C(lambda: metrics.summary_statistics([]), ValueError, "at least one value", id="stats-empty"),
    C(lambda: metrics.mann_whitney([1.0, 2.0], [3.0, 4.0], alternative="sideways"), ValueError,
      "alternative", "sideways", id="mw-alternative"),
    C(lambda: metrics.mann_whitney([], [3.0, 4.0]), ValueError, "at least one", id="mw-empty"),
    C(lambda: metrics.failure_map(np.ones(4, bool), np.ones((3, 2))), ValueError, "psi",
      id="fmap-shape"),
    # rl configs and train_policies
    C(lambda: fc.rl.DDPGConfig(total_steps=0), ValueError, "total_steps", "0",
      id="ddpg-steps-zero"),
    C(lambda: fc.rl.DDPGConfig(gamma=1.5), ValueError, "gamma", "1.5", id="ddpg-gamma"),
    C(lambda: fc.rl.DDPGConfig(gamma=NAN), ValueError, "gamma", "nan", id="ddpg-gamma-nan"),
    C(lambda: fc.rl.DDPGConfig(tau=0.0), ValueError, "tau", "0", id="ddpg-tau-zero"),
    C(lambda: fc.rl.DDPGConfig(actor_lr=-1e-4), ValueError, "actor_lr", id="ddpg-lr-neg"),
    C(lambda: fc.rl.DDPGConfig(batch_size=0), ValueError, "batch_size", "0",
      id="ddpg-batch-zero"),
    C(lambda: fc.rl.DDPGConfig(noise="pink"), ValueError, "noise", "pink", id="ddpg-noise"),
    C(lambda: fc.rl.DDPGConfig(noise_sigma=-0.1), ValueError, "noise_sigma", "-0.1",
      id="ddpg-sigma-neg"),
    C(lambda: fc.rl.DDPGConfig(actor_hidden=(0, 10)), ValueError, "actor_hidden",
      id="ddpg-hidden-zero"),
    C(lambda: fc.rl.DDPGConfig(policy_delay=0), ValueError, "policy_delay", "0",
      id="ddpg-delay-zero"),
    C(lambda: fc.rl.DDPGConfig(total_steps=2.5), TypeError, "total_steps", "2.5",
      id="ddpg-steps-float"),
    C(lambda: fc.rl.QLearningConfig(alpha=0.0), ValueError, "alpha", "0", id="ql-alpha-zero"),
    C(lambda: fc.rl.QLearningConfig(gamma=-0.1), ValueError, "gamma", "-0.1", id="ql-gamma-neg"),
    C(lambda: fc.rl.QLearningConfig(bins=(31,)), ValueError, "bins", id="ql-bins-len"),
    C(lambda: fc.rl.QLearningConfig(bin_power=(2.0, 0.5)), ValueError, "bin_power", "0.5",
      id="ql-bin-power-below-one"),
    C(lambda: fc.rl.QLearningConfig(obs_low=(1.0, 1.0), obs_high=(0.0, 0.0)), ValueError,
      "obs_low", id="ql-obs-bounds"),
    C(lambda: fc.rl.QLearningConfig(epsilon_start=2.0), ValueError, "epsilon_start", "2",
      id="ql-eps-big"),
    C(lambda: fc.rl.QLearningConfig(total_steps=0), ValueError, "total_steps", "0",
      id="ql-steps-zero"),
    C(lambda: fc.rl.QLearningConfig(observation="nope"), ValueError, "observation", "nope",
      id="ql-observation"),
    C(lambda: fc.train_policies(None, part()), TypeError, "task", "None", id="train-task-none"),
    C(lambda: fc.train_policies(task(), part(), algo="ppo9"), ValueError, "algo", "ppo9",
      id="train-algo"),
    C(lambda: fc.train_policies(task(), part(), seeds_per_center=0), ValueError,
      "seeds_per_center", "0", id="train-seeds-zero"),
    C(lambda: fc.train_policies(task(), part(), executor="gpu-farm"), ValueError, "executor",
      "gpu-farm", id="train-executor"),
    C(lambda: fc.train_policies(task(), part(), train_on="box"), ValueError, "train_on", "box",
      id="train-on"),
    C(lambda: fc.train_policies(task(), part(), validation=-1), ValueError, "validation", "-1",
      id="train-validation-neg"),
    C(lambda: fc.train_policies(task(), [[7.0, NAN]]), ValueError, "centers", "nan",
      id="train-centres-nan"),
    C(lambda: fc.train_policies(task(), part(), config={"total_steps": 5}), TypeError,
      "DDPGConfig", "dict", id="train-config-dict"),
    C(lambda: fc.train_policies(task(), part(), bogus=1), TypeError, "bogus",
      id="train-unknown-kw"),
    # pretrained
    C(lambda: pretrained.load("pendulum-c1000"), ValueError, "pretrained bank",
      "pendulum-c1000",
      id="pre-unknown-name"),
    C(lambda: pretrained.load(42), ValueError, "bank", "42", id="pre-name-int"),
    C(lambda: pretrained.load("x", path="/nonexistent/folder"), ValueError,
      "folder", "/nonexistent/folder", id="pre-missing-path"),
]

# further cases: clustering helpers, blocks, observations, tasks, configs
CASES += [
    C(lambda: fc.ParameterSpace(l=(True, 2.0)), TypeError, "l", id="space-bool-bound"),
    C(lambda: fc.choose_n_clusters(space().grid(3), [1, 2]), ValueError, "candidate", "1",
      id="choose-k-one"),
    C(lambda: fc.choose_n_clusters(space().grid(3), []), ValueError, "candidates",
      id="choose-empty"),
    C(lambda: fc.choose_n_clusters(space().grid(3), [2, 3], index="vibes"), ValueError, "index",
      "vibes", id="choose-index"),
    C(lambda: fc.fcm(space().grid(3), True), TypeError, "n_clusters", id="fcm-k-bool"),
    C(lambda: fc.fcm(space().grid(3), 2, q=INF), ValueError, "q", "inf", id="fcm-q-inf"),
    C(lambda: fc.fcm(space().grid(3), 2, tol=NAN), ValueError, "tol", "nan", id="fcm-tol-nan"),
    C(lambda: fc.fcm(space().grid(3), 2, max_iter=1.5), TypeError, "max_iter", "1.5",
      id="fcm-max-iter-float"),
    C(lambda: fc.fcm(space().grid(3), 2, init=np.full((9, 2), NAN)), ValueError, "init", "nan",
      id="fcm-init-nan"),
    C(lambda: fc.fcm(space().grid(3), 2, init=-np.ones((9, 2))), ValueError, "init",
      id="fcm-init-negative"),
    C(lambda: fc.fcm(space().grid(3), 2, space="box"), TypeError, "space", id="fcm-space-str"),
    C(lambda: fc.FuzzyPartition([[1.0, 2.0], [3.0, 4.0]], space="box"), TypeError, "space",
      id="part-space-str"),
    C(lambda: fc.FuzzyPartition([[1.0, 2.0], [3.0, 4.0]], q=NAN), ValueError, "q", "nan",
      id="part-q-nan"),
    C(lambda: part().sqdist([NAN, 1.0]), ValueError, "psi", "nan", id="part-sqdist-nan"),
    C(lambda: part().memberships({"l": 7.0}), ValueError, "m", id="part-mu-dict-missing"),
    C(lambda: part().memberships({"l": 7.0, "m": 1.0, "z": 1.0}), ValueError, "z",
      id="part-mu-dict-extra"),
    C(lambda: ens(agreement_tol=[0.1, 0.2]), ValueError, "agreement_tol", id="ens-tol-shape"),
    C(lambda: ens(fusion=3), ValueError, "fusion", "3", id="ens-fusion-int"),
    C(lambda: ens().jacobian([NAN, 0.0], [7.0, 1.5]), ValueError, "state", "nan",
      id="ens-jac-nan"),
    C(lambda: ens().explain([0.1, 0.0], [7.0, NAN]), ValueError, "psi", "nan",
      id="ens-explain-nan"),
    C(lambda: fc.create_ensemble_iosystem(ens(), pend(), scheduling="psychic"), ValueError,
      "scheduling", "psychic", id="ensblk-scheduling"),
    C(lambda: fc.create_ensemble_iosystem(ens(), pend(), dt=0.0), ValueError, "dt", "0",
      id="ensblk-dt-zero"),
    C(lambda: fc.create_ensemble_iosystem(ens(), pend(), bogus=1), TypeError, "bogus",
      id="ensblk-unknown-kw"),
    C(lambda: fc.create_ensemble_iosystem(ens(), pend(), params={"l": 7.0}), TypeError,
      "scheduling='fixed'", "{'l': 7.0}", id="ensblk-params-with-input-scheduling"),
    C(lambda: fc.create_ensemble_iosystem("ens", pend()), TypeError, "ensemble",
      id="ensblk-not-ensemble"),
    C(lambda: fc.linearize_closed_loop(pend(), lin(), [NAN, 0.0], P), ValueError, "x_eq",
      "nan", id="lincl-xeq-nan"),
    C(lambda: fc.register_observation("identity", lambda x: x), ValueError, "identity",
      id="obs-register-existing"),
    C(lambda: fc.register_observation("new-obs-x", 42), TypeError, "function", "int",
      id="obs-register-fn"),
    C(lambda: fc.register_observation("", lambda x: x), TypeError, "name",
      id="obs-register-empty"),
    C(lambda: lin().act(np.zeros((2, 2, 2))), ValueError, "states", id="lin-act-3d"),
    C(lambda: fc.LinearPolicy([[1.0, 2.0]], u_max=[1.0, 2.0]), ValueError, "u_max",
      id="lin-umax-shape"),
    C(lambda: fc.LinearPolicy([[True, False]]), TypeError, "K", id="lin-k-bool"),
    C(lambda: fc.CallablePolicy(lambda x: x, True), TypeError, "n_act", id="call-n-act-bool"),
    C(lambda: mlp(u_max=NAN), ValueError, "u_max", "nan", id="mlp-umax-nan"),
    C(lambda: mlp(observation="nope"), ValueError, "observation", "nope",
      id="mlp-observation"),
    C(lambda: mlp(metadata="m"), TypeError, "metadata", id="mlp-metadata"),
    C(lambda: roll(steps=True), TypeError, "steps", id="roll-steps-bool"),
    C(lambda: roll(x0=[]), ValueError, "x0", id="roll-x0-empty"),
    C(lambda: roll(x0=np.zeros((0, 2))), ValueError, "x0", id="roll-x0-zero-rows"),
    C(lambda: roll(params={"l": [7.0, 7.5], "m": 1.5}, x0=np.zeros((3, 2))), ValueError,
      "params", id="roll-params-batch-mismatch"),
    C(lambda: roll(params="heavy"), TypeError, "parameters", "heavy", id="roll-params-str"),
    C(lambda: roll(schedule={"zz": [(1.0, 2.0)]}), ValueError, "zz", id="roll-schedule-unknown"),
    C(lambda: roll(schedule={"l": [(1.0, -2.0)]}), ValueError, "l", "-2",
      id="roll-schedule-neg-value"),
    C(lambda: roll(noise_std=INF), ValueError, "noise_std", "inf", id="roll-noise-inf"),
    C(lambda: pendulum.plant(u_max=True), TypeError, "u_max", id="pend-umax-bool"),
    C(lambda: pendulum.swingup_task(steps=0), ValueError, "steps", "0", id="task-steps-zero"),
    C(lambda: pendulum.swingup_task(u_max=-1.0), ValueError, "u_max", "-1", id="task-umax-neg"),
    C(lambda: pendulum.swingup_task(observation="nope"), ValueError, "observation", "nope",
      id="task-observation"),
    C(lambda: pendulum.swingup_task(success_tol=0.0), ValueError, "success_tol", "0",
      id="task-tol-zero"),
    C(lambda: pendulum.swingup_task(bogus=1), TypeError, "bogus", id="task-unknown-kw"),
    C(lambda: pend().step([0.0, 0.0], [0.0], P, dt=NAN), ValueError, "dt", "nan",
      id="pend-step-dt-nan"),
    C(lambda: pend().to_iosys(dt=NAN), ValueError, "dt", "nan", id="pend-iosys-dt-nan"),
    C(lambda: pend().to_iosys(states=["a"]), ValueError, "states", id="pend-iosys-states"),
    C(lambda: pend().outputs([NAN, 0.0], [0.0], P), ValueError, "x", "nan",
      id="pend-outputs-nan"),
    C(lambda: sl.plant(dt=NAN), ValueError, "dt", "nan", id="slung-dt-nan"),
    C(lambda: sl.plant(f_max=INF), ValueError, "f_max", "inf", id="slung-fmax-inf"),
    C(lambda: sl.angles_from_load(np.zeros(3), np.zeros(3), L=0.0), ValueError, "L", "0",
      id="slung-angles-L-zero"),
    C(lambda: sl.momentum(np.zeros(7)), ValueError, "x", id="slung-momentum-width"),
    C(lambda: slung().rhs(np.zeros(10), np.full(6, NAN), sl.NOMINAL), ValueError, "u", "nan",
      id="slung-rhs-u-nan"),
    C(lambda: slung().to_iosys(dt=-1.0), ValueError, "dt", "-1", id="slung-iosys-dt"),
    C(lambda: fc.RLS(True), TypeError, "n_params", id="rls-bool-params"),
    C(lambda: fc.RLS(2, P0=NAN), ValueError, "P0", "nan", id="rls-p0-nan"),
    C(lambda: fc.RLS(2, theta0="ab"), TypeError, "theta0", id="rls-theta0-str"),
    C(lambda: fc.RLS(2).update([1.0, 2.0], [1.0, 2.0]), ValueError, "y", id="rls-y-shape"),
    C(lambda: fc.RLS(2).update([1.0 + 1j, 2.0], 1.0), TypeError, "phi", id="rls-phi-complex"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL, n_inputs=0), ValueError, "n_inputs", "0",
      id="rlsblk-ninputs-zero"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL, u_max=-1.0), ValueError, "u_max", "-1",
      id="rlsblk-umax-neg"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL,
                                      params0={"l": 7.0, "zz": 1.0}), ValueError,
      "zz", id="rlsblk-params0-unknown"),
    C(lambda: fc.PID(kp=-1.0), ValueError, "kp", "-1", id="pid-kp-neg"),
    C(lambda: fc.PID(kp=True), TypeError, "kp", id="pid-kp-bool"),
    C(lambda: fc.PID(kp=1.0, ki=NAN), ValueError, "ki", "nan", id="pid-ki-nan"),
    C(lambda: fc.PID(kp=1.0, kd=-1.0), ValueError, "kd", "-1", id="pid-kd-neg"),
    C(lambda: fc.LQR(pend(), params=P, x_ref=[NAN, 0.0]), ValueError, "x_ref", "nan",
      id="lqr-xref-nan"),
    C(lambda: fc.LQR(pend(), params=P, u_eq=[1.0, 2.0]), ValueError, "u_eq", id="lqr-ueq-shape"),
    C(lambda: fc.LQR(pend(), Q=[[1.0, 2.0], [0.0, 1.0]], params=P), ValueError, "Q",
      id="lqr-q-asymmetric"),
    C(lambda: fc.create_lqr_iosystem(pend(), params=P, dt=-1.0), ValueError, "dt", "-1",
      id="lqrblk-dt-neg"),
    C(lambda: fc.GainScheduledLQR(pend(), [[7.0, NAN]]), ValueError, "centers", "nan",
      id="gslqr-centres-nan"),
    C(lambda: fc.GainScheduledLQR(pend(), [[7.0, 1.0]], method="spline9"), ValueError,
      "method", "spline9", id="gslqr-method"),
    C(lambda: fc.EnergySwingUp(catch_margin=-1.0), ValueError, "catch_margin", "-1",
      id="swing-margin-neg"),
    C(lambda: fc.EnergySwingUp(blend=-0.1), ValueError, "blend", "-0.1", id="swing-blend-neg"),
    C(lambda: fc.EnergySwingUp(params={"l": 7.0, "zz": 1.0}), ValueError, "zz",
      id="swing-params-unknown"),
    C(lambda: fc.create_swingup_iosystem(scheduling="psychic"), ValueError, "scheduling",
      "psychic", id="swingblk-scheduling"),
    C(lambda: fc.create_swingup_iosystem(u_max=-1.0), ValueError, "u_max", "-1",
      id="swingblk-umax-neg"),
    C(lambda: metrics.swingup_success(SUCCESS_TRAJ, dt=0.05, tol=NAN), ValueError, "tol", "nan",
      id="succ-tol-nan"),
    C(lambda: metrics.swingup_success(np.zeros(5), dt=0.05), ValueError, "trajectories",
      id="succ-1d"),
    C(lambda: metrics.swingup_time(SUCCESS_TRAJ, dt=0.05, tol=-1.0), ValueError, "tol", "-1",
      id="stime-tol-neg"),
    C(lambda: fc.rl.DDPGConfig(critic_lr=0.0), ValueError, "critic_lr", "0", id="ddpg-clr-zero"),
    C(lambda: fc.rl.DDPGConfig(learning_starts=-1), ValueError, "learning_starts", "-1",
      id="ddpg-starts-neg"),
    C(lambda: fc.rl.DDPGConfig(noise_decay=-1.0), ValueError, "noise_decay", "-1",
      id="ddpg-decay-neg"),
    C(lambda: fc.rl.DDPGConfig(eval_every=0), ValueError, "eval_every", "0",
      id="ddpg-eval-every"),
    C(lambda: fc.rl.DDPGConfig(checkpoint_every=0), ValueError, "checkpoint_every", "0",
      id="ddpg-ckpt-every"),
    C(lambda: fc.rl.DDPGConfig(warmup_steps=-1), ValueError, "warmup_steps", "-1",
      id="ddpg-warmup-neg"),
    C(lambda: fc.rl.DDPGConfig(target_noise=-0.1), ValueError, "target_noise", "-0.1",
      id="ddpg-target-noise-neg"),
    C(lambda: fc.rl.DDPGConfig(updates_per_step=0), ValueError, "updates_per_step", "0",
      id="ddpg-ups-zero"),
    C(lambda: fc.rl.DDPGConfig(tau=1.5), ValueError, "tau", "1.5", id="ddpg-tau-big"),
    C(lambda: fc.rl.DDPGConfig(critic_act_hidden=0), ValueError, "critic_act_hidden", "0",
      id="ddpg-cah-zero"),
    C(lambda: fc.rl.QLearningConfig(epsilon_decay_steps=-1), ValueError,
      "epsilon_decay_steps", "-1", id="ql-decay-neg"),
    C(lambda: fc.rl.QLearningConfig(eval_every=0), ValueError, "eval_every", "0",
      id="ql-eval-every"),
    C(lambda: fc.rl.QLearningConfig(bins=(31.5, 31)), TypeError, "bins", id="ql-bins-float"),
    C(lambda: fc.rl.QLearningConfig(alpha=NAN), ValueError, "alpha", "nan", id="ql-alpha-nan"),
    C(lambda: fc.train_policies(task(), part(), validation=1.5), TypeError, "validation", "1.5",
      id="train-validation-float"),
    C(lambda: fc.train_policies(task(), part(), algo="qlearning",
                                config=fc.rl.DDPGConfig()), TypeError, "QLearningConfig",
      id="train-config-mismatch"),
    C(lambda: fc.train_policies(task(), part(), space="box"), ValueError, "space",
      id="train-space-str"),
    C(lambda: fc.train_policies(task(), None), TypeError, "centers", id="train-centres-none"),
    C(lambda: fc.train_policies(task(), [[7.0, 1.0, 2.0]]), ValueError, "centers",
      id="train-centres-width"),
    C(lambda: fc.train_policies(task(), part(), subset=[9]), ValueError, "subset", "9",
      id="train-subset"),
    C(lambda: pretrained.load(None), ValueError, "None", id="pre-name-none"),
    # issue 9: the remaining cases of the probe
    C(lambda: fc.fcm(space().grid(3), 2, names=("l",)), ValueError, "names", id="fcm-names-short"),
    C(lambda: fc.fcm(space().grid(3), 2, seed="x"), TypeError, "seed", "x", id="fcm-seed-str"),
    C(lambda: fc.fcm(space().grid(3), 2, seed=-1), TypeError, "seed", "-1", id="fcm-seed-neg"),
    C(lambda: fc.fcm(space().grid(3), 2, seed=1.5), TypeError, "seed", "1.5",
      id="fcm-seed-float"),
    C(lambda: fc.FuzzyPartition([[1.0, 2.0], [3.0, 4.0]], names=("a",)), ValueError, "names",
      id="part-names-short"),
    C(lambda: part().center_dict(7), ValueError, "7", id="part-center-index"),
    C(lambda: part().center_dict(1.0), TypeError, "i", id="part-center-index-float"),
    C(lambda: roll(seed="x"), TypeError, "seed", "x", id="roll-seed-str"),
    C(lambda: space().sample(3, seed="x"), TypeError, "seed", "x", id="space-sample-seed-str"),
    C(lambda: space().sample(3, seed=True), TypeError, "seed", id="space-sample-seed-bool"),
    C(lambda: pend().linearize([0.0, 0.0, 0.0], [0.0], P), ValueError, "x0",
      id="pend-lin-x0-width"),
    C(lambda: pend().linearize([NAN, 0.0], [0.0], P), ValueError, "x0", "nan",
      id="pend-lin-x0-nan"),
    C(lambda: pend().linearize([0.0, 0.0], [0.0, 0.0], P), ValueError, "u0",
      id="pend-lin-u0-width"),
    C(lambda: pend().linearize([0.0, 0.0], [NAN], P), ValueError, "u0", "nan",
      id="pend-lin-u0-nan"),
    C(lambda: pendulum.plant(dt="0.05"), TypeError, "dt", "0.05", id="pend-dt-str"),
    C(lambda: roll(dt="0.05"), TypeError, "dt", "0.05", id="roll-dt-str"),
    C(lambda: fc.rl.make_env(task="x"), TypeError, "task", id="make-env-task"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL, params0={"l": NAN, "m": 1.0}), ValueError,
      "params0", "nan", id="rlsblk-params0-nan"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL,
                                      params0={"l": -1.0, "m": 1.0}), ValueError,
      "params0", "-1", id="rlsblk-params0-neg"),
    C(lambda: fc.create_rls_estimator(pendulum.RLS_MODEL,
                                      theta0=[1.0, 2.0, 3.0]), ValueError, "theta0",
      id="rlsblk-theta0-shape"),
    C(lambda: fc.LQR(None, params=P), TypeError, "plant", "None", id="lqr-plant-none"),
    C(lambda: fc.GainScheduledLQR("pend", [[7.0, 1.0]]), TypeError, "plant",
      id="gslqr-plant-str"),
    C(lambda: fc.PID(kp=1.0, bogus=1), TypeError, "bogus", id="pid-unknown-kw"),
    C(lambda: metrics.swingup_success(SUCCESS_TRAJ, dt=0.05, hold=100.0), ValueError, "hold",
      "100", id="succ-hold-long"),
    C(lambda: metrics.tracking_rmse(np.full((10, 3), NAN), np.zeros((10, 3))), ValueError,
      "position", "nan", id="rmse-nan"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.full((10, 3), INF)), ValueError,
      "reference", "inf", id="rmse-ref-inf"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.zeros((10, 3)),
                                    time=np.arange(10) * 0.1, start=NAN), ValueError, "start",
      "nan", id="rmse-start-nan"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.zeros((10, 3)),
                                    time=np.arange(10)[::-1] * 0.1), ValueError, "time",
      id="rmse-time-decreasing"),
    C(lambda: metrics.tracking_rmse(np.zeros((10, 3)), np.zeros((10, 3)), window=None,
                                    start=50.0), ValueError, "start", "50",
      id="rmse-start-late"),
    C(lambda: metrics.failure_map(np.ones(4, bool), np.ones((4, 2)), names=("l",)), ValueError,
      "names", id="fmap-names"),
    C(lambda: metrics.failure_map(np.ones(4), np.ones((4, 2))), TypeError, "success",
      id="fmap-success-float"),
    C(lambda: metrics.failure_map(np.ones(4, bool), np.full((4, 2), NAN)), ValueError, "psi",
      "nan", id="fmap-psi-nan"),
    C(lambda: fc.rl.QLearningConfig(alpha=1.5), ValueError, "alpha", "1.5", id="ql-alpha-big"),
    C(lambda: fc.rl.QLearningConfig(gamma=1.5), ValueError, "gamma", "1.5", id="ql-gamma-big"),
    C(lambda: fc.rl.QLearningConfig(gamma=1.0), ValueError, "gamma", "1", id="ql-gamma-one"),
    C(lambda: fc.rl.QLearningConfig(bins=(1, 31)), ValueError, "bins", id="ql-bins-one"),
    C(lambda: fc.rl.QLearningConfig(n_actions=1), ValueError, "n_actions", "1",
      id="ql-actions-one"),
    C(lambda: fc.rl.QLearningConfig(seed="a"), TypeError, "seed", id="ql-seed-str"),
    C(lambda: ens().reset(psi0=[NAN, 1.0]), ValueError, "psi", "nan", id="ens-reset-psi-nan"),
    C(lambda: ens().reset(psi0={"l": 7.0}), ValueError, "m", id="ens-reset-psi-missing"),
    C(lambda: ens().reset(x0=[NAN, 0.0]), ValueError, "x0", "nan", id="ens-reset-x0-nan"),
    C(lambda: fc.PolicyBank(lin()), TypeError, "PolicyBank([policy])",
      id="bank-single-policy"),
    C(lambda: fc.PolicyBank(3), TypeError, "int", id="bank-int"),
    C(lambda: bank().act(np.zeros((3, 3))), ValueError, "states", "(3, 3)",
      id="bank-act-width"),
]


@pytest.mark.parametrize("call, exc, name, value", CASES)
def test_bad_input_raises_typed_error(call, exc, name, value):
    with pytest.raises(fc.FerlError) as info:
        call()
    err = info.value
    assert isinstance(err, exc), f"{type(err).__mro__} is not a {exc.__name__}: {err}"
    message = str(err)
    assert re.search(rf"(?<!\w){re.escape(name)}(?!\w)", message, re.IGNORECASE), \
        f"{name!r} not named in: {message}"
    if value is not None:
        assert value.lower() in message.lower(), f"{value!r} not shown in: {message}"


# --- files on disk -------------------------------------------------------------------

def _bank_folder(tmp_path, corrupt):
    folder = tmp_path / "b"
    pretrained.save(folder, bank(), part(), {"name": "b"})
    corrupt(folder)
    return folder


CASES += [
    # the lead's share of the last probe: configs, training, statistics
    C(lambda: fc.rl.DDPGConfig(total_steps=5), ValueError, "total_steps", "5",
      id="ddpg-steps-short"),
    C(lambda: fc.rl.DDPGConfig(buffer_size=10, batch_size=128), ValueError, "buffer_size",
      "10", id="ddpg-buffer-small"),
    C(lambda: fc.rl.DDPGConfig(threads=0), ValueError, "threads", "0", id="ddpg-threads-zero"),
    C(lambda: fc.rl.DDPGConfig(seed="a"), TypeError, "seed", "a", id="ddpg-seed-str"),
    C(lambda: fc.train_policies(task(), part(), n_workers=0, executor="processes"),
      ValueError, "n_workers", "0", id="train-workers-zero"),
    C(lambda: fc.train_policies(task(), part(), train_on="box"), ValueError, "train_on",
      "box", id="train-on-box"),
    C(lambda: fc.train_policies(task(), part(), validation=-1), ValueError, "validation",
      "-1", id="train-validation-neg"),
    C(lambda: fc.train_policies(task(), part(), subset=[9]), ValueError, "subset", "9",
      id="train-subset-range"),
    C(lambda: fc.refine_ensemble(task(), part(), bank(), target=2.0), ValueError, "target",
      "2.0", id="refine-target"),
    C(lambda: fc.refine_ensemble(task(), part(), bank(), seeds=0), ValueError, "seeds", "0",
      id="refine-seeds-zero"),
    C(lambda: fc.refine_ensemble(task(), part(), bank(), budget=-1), ValueError, "budget",
      "-1", id="refine-budget-neg"),
    C(lambda: fc.stats.summary_statistics("abc"), TypeError, "values", "abc",
      id="stats-string"),
    C(lambda: fc.stats.mann_whitney([1.0, 2.0], "ab"), TypeError, "b", "ab", id="mw-string"),
]


FILE_CASES = [
    pytest.param(lambda f: (f / "manifest.json").write_text("{not json"), "manifest.json",
                 id="corrupt-manifest"),
    pytest.param(lambda f: (f / "partition.json").write_text("[1, 2"), "partition.json",
                 id="corrupt-partition"),
    pytest.param(lambda f: (f / "partition.json").write_text(json.dumps({"q": 2.0})),
                 "centers", id="partition-missing-key"),
    pytest.param(lambda f: (f / "manifest.json").unlink(), "manifest.json",
                 id="missing-manifest"),
]


@pytest.mark.parametrize("corrupt, name", FILE_CASES)
def test_bad_bank_folder(tmp_path, corrupt, name):
    folder = _bank_folder(tmp_path, corrupt)
    with pytest.raises(fc.FerlError) as info:
        pretrained.load("b", path=folder)
    assert isinstance(info.value, ValueError)
    assert name in str(info.value)


# --- the CLI -------------------------------------------------------------------------

CLI_CASES = [
    pytest.param(["train", "--clusters", "10", "--out", "/proc/ferl-test/out"], "--out",
                 id="cli-out-unwritable", marks=pytest.mark.skipif(
                     not os.path.isdir("/proc/self"), reason="needs Linux /proc")),
    pytest.param(["evaluate", "no-such-bank"], "no-such-bank", id="cli-unknown-bank"),
    pytest.param(["evaluate", "pendulum-c10", "--grid", "0"], "--grid", id="cli-grid-zero"),
    pytest.param(["evaluate", "pendulum-c10", "--grid", "-1"], "--grid", id="cli-grid-neg"),
    pytest.param(["evaluate", "pendulum-c10", "--grid", "many"], "--grid", id="cli-grid-word"),
    pytest.param(["evaluate", "pendulum-c10", "--json", "/nonexistent/d/out.json"], "--json",
                 id="cli-json-missing-folder"),
    pytest.param(["evaluate", "pendulum-c10", "--json", "/"], "--json", id="cli-json-is-dir"),
    pytest.param(["evaluate", "pendulum-c10", "--out", "AFILE/x"], "--out",
                 id="cli-out-under-file"),
    pytest.param(["reproduce", "failures-c99"], "failures-c99", id="cli-reproduce-name"),
    pytest.param(["reproduce", "failures-c10", "--trials-dir", "/nonexistent/trials"],
                 "--trials-dir", id="cli-trials-dir"),
    pytest.param(["demo", "--out", "AFILE"], "--out", id="cli-demo-out-file"),
    pytest.param(["frobnicate"], "frobnicate", id="cli-unknown-command"),
    pytest.param(["evaluate"], "BANK", id="cli-evaluate-no-bank"),
    pytest.param(["demo", "--colour"], "--colour", id="cli-unknown-option"),
    pytest.param(["train", "--steps", "1", "--out", "OUT"], "steps", id="cli-train-steps-one"),
    pytest.param(["train", "--steps", "0", "--out", "OUT"], "steps", id="cli-train-steps-zero"),
    pytest.param(["train", "--clusters", "0", "--out", "OUT"], "clusters",
                 id="cli-train-clusters-zero"),
    pytest.param(["train", "--clusters", "1", "--out", "OUT"], "clusters",
                 id="cli-train-clusters-one"),
    pytest.param(["train", "--seeds-per-center", "0", "--out", "OUT"], "seeds_per_center",
                 id="cli-train-seeds-zero"),
    pytest.param(["train", "--u-max", "-1", "--out", "OUT"], "u_max", id="cli-train-umax-neg"),
    pytest.param(["train", "--validation", "-1", "--out", "OUT"], "validation",
                 id="cli-train-validation-neg"),
    pytest.param(["train", "--patience", "-1", "--out", "OUT"], "patience",
                 id="cli-train-patience-neg"),
    pytest.param(["train", "--target-failure", "2", "--out", "OUT"], "target_failure",
                 id="cli-train-target-failure"),
    pytest.param(["train", "--out", "AFILE"], "--out", id="cli-train-out-tmp-file"),
    pytest.param(["train", "--algo", "sarsa", "--out", "OUT"], "sarsa", id="cli-train-algo"),
    pytest.param(["train", "--algo", "qlearning", "--q-option", "bins", "--out", "OUT"],
                 "KEY=VALUE", id="cli-train-q-option-no-value"),
    pytest.param(["train", "--algo", "qlearning", "--q-option", "bins=[41,", "--out", "OUT"],
                 "JSON", id="cli-train-q-option-bad-json"),
    pytest.param(["train", "--algo", "qlearning", "--q-option", "colour=1", "--out", "OUT"],
                 "colour", id="cli-train-q-option-unknown"),
    pytest.param(["train", "--q-option", "n_actions=9", "--out", "OUT"], "qlearning",
                 id="cli-train-q-option-with-ddpg"),
    pytest.param(["train", "--algo", "qlearning", "--target-failure", "0.5%", "--out", "OUT"],
                 "algo='ddpg'", id="cli-train-qlearning-refine"),
    pytest.param(["train", "--checkpoint-dir", "AFILE", "--out", "OUT"], "--checkpoint-dir",
                 id="cli-train-checkpoint-file"),
    pytest.param(["evaluate", "pendulum-c10", "--grid", "1.5"], "--grid", id="cli-grid-float"),
    pytest.param(["evaluate", "EMPTY"], "manifest.json", id="cli-bank-folder-empty"),
    pytest.param(["evaluate", "pendulum-c10", "--json", "EMPTY"], "--json",
                 id="cli-json-tmp-dir"),
    pytest.param(["evaluate", "pendulum-c10", "--out", "AFILE"], "--out", id="cli-out-tmp-file"),
    pytest.param(["reproduce", "time-varying", "--out", "AFILE"], "--out",
                 id="cli-reproduce-out-file"),
    pytest.param(["reproduce", "failures-c10", "--trials-dir", "AFILE", "--out", "OUT"],
                 "--trials-dir", id="cli-trials-dir-file"),
    pytest.param(["demo", "--out", "AFILE/sub"], "--out", id="cli-demo-out-under-file"),
]


@pytest.mark.parametrize("argv, name", CLI_CASES)
def test_cli_bad_input(argv, name, capsys, tmp_path, monkeypatch):
    from ferl_ctrl.experiments import failures

    monkeypatch.setattr(failures, "run_failure_stats",
                        lambda *a, **k: pytest.fail("the work started despite bad input"))
    (tmp_path / "empty").mkdir()
    (tmp_path / "afile").write_text("x")
    places = {"OUT": tmp_path / "out", "EMPTY": tmp_path / "empty", "AFILE": tmp_path / "afile"}
    argv = [str(places[a.split("/")[0]]) + a[len(a.split("/")[0]):]
            if a.split("/")[0] in places else a for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ferl: error: "), err
    assert "Traceback" not in err
    assert name in lines[0], (name, err)


def test_enough_cases():
    assert len(CASES) + len(FILE_CASES) + len(CLI_CASES) >= 150


# --- the bad-input audit of the plant, block and schedule front ends -------------------

def _lag(**kw):
    """A one-state plant x' = -a x + u, with ``kw`` overriding constructor arguments."""
    x, u, a = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("a")
    args = dict(name="lag", x=x, u=u, p=a, xdot=-a * x + u, state_names=["x"],
                input_names=["u"], param_names=["a"], default_params={"a": 0.5},
                default_space=fc.ParameterSpace(a=(0.1, 1.0)))
    args.update(kw)
    return fc.Plant(**args)


def _free_symbol_rhs():
    x, u, a = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("a")
    return _lag(x=x, u=u, p=a, xdot=-a * x + u + ca.SX.sym("b"))


def _pend_step(params):
    sys = pend().to_iosys(params=params)
    return sys.updfcn(0.0, [0.1, 0.0], [0.0], sys.params)


CASES += [
    C(lambda: _lag(input_names=["u", "u"]), ValueError,
      "input_names", id="plant-dup-inputs"),
    C(lambda: _lag(default_params={"a": -1.0}), ValueError, "default_params", "-1",
      id="plant-default-negative"),
    C(lambda: _lag(default_params={"a": NAN}), ValueError, "default_params", "nan",
      id="plant-default-nan"),
    C(lambda: _lag(default_params={}), ValueError, "default_params", id="plant-default-missing"),
    C(lambda: _lag(default_params={"a": "x"}), TypeError, "default_params", "x",
      id="plant-default-str"),
    C(lambda: _lag(default_params=[0.5]), TypeError, "default_params", id="plant-default-list"),
    C(lambda: _lag(input_bounds=(1.0, -1.0)), ValueError, "input_bounds", id="plant-bounds-rev"),
    C(lambda: _lag(input_bounds=(NAN, 1.0)), ValueError, "input_bounds", "nan",
      id="plant-bounds-nan"),
    C(lambda: _lag(input_bounds=5.0), ValueError, "input_bounds", id="plant-bounds-scalar"),
    C(lambda: _lag(outputs=[1]), TypeError, "outputs", id="plant-outputs-list"),
    C(lambda: _lag(constants=[1]), TypeError, "constants", id="plant-constants-list"),
    C(lambda: _lag(xdot=np.zeros(1)), TypeError, "xdot", "ndarray", id="plant-xdot-numpy"),
    C(_free_symbol_rhs, ValueError, "xdot", id="plant-free-symbol"),
    C(lambda: pend().to_iosys(name=5), TypeError, "name", "5", id="iosys-name-int"),
    C(lambda: pend().to_iosys(inputs=5), TypeError, "inputs", "5", id="iosys-inputs-int"),
    C(lambda: _pend_step({"m": -1.0}), ValueError, "parameters", "-1", id="iosys-param-neg"),
    C(lambda: _pend_step({"m": "heavy"}), TypeError, "parameters", "heavy",
      id="iosys-param-str"),
    C(lambda: _pend_step({"l": INF}), ValueError, "parameters", "inf", id="iosys-param-inf"),
    C(lambda: pend().to_iosys().updfcn(0.0, [NAN, 0.0], [0.0], {}), ValueError, "state",
      "nan", id="iosys-state-nan"),
    C(lambda: roll(schedule=lambda t, base: -base), ValueError, "schedule", id="sched-neg"),
    C(lambda: roll(schedule={"m": 3.0}), TypeError, "schedule", "3.0", id="sched-not-list"),
    C(lambda: ens().weights([7.0, 1.5], x=5.0), ValueError, "states", "5",
      id="ens-weights-x-scalar"),
    C(lambda: fc.create_ensemble_iosystem(ens(), pend(), inputs=5), TypeError, "inputs", "5",
      id="ens-iosys-inputs-int"),
    C(lambda: fc.create_pid_iosystem(params={"foo": 1.0}), ValueError, "params", "foo",
      id="pid-unknown-param"),
    C(lambda: fc.create_pid_iosystem(name=5), TypeError, "name", "5", id="pid-name-int"),
]


def test_show_falls_back_to_repr_on_ragged_input():
    assert _show([[1.0], [2.0, 3.0]]) == "[[1.0], [2.0, 3.0]]"


def test_generated_code_spells_nan_and_inf():
    """A NaN or inf constant in a CasADi graph compiles (it once gave a NameError)."""
    x = ca.SX.sym("x")
    f = numpy_function(ca.Function("f", [x], [ca.vertcat(x + np.inf, x * np.nan, x - np.inf)]))
    out = np.ravel(f(np.array([[1.0]]))[0])
    assert out[0] == np.inf and np.isnan(out[1]) and out[2] == -np.inf


CASES += [
    C(lambda: fc.stats.wilson_interval(5, 3), ValueError, "k", "5", id="wilson-k-above-n"),
    C(lambda: fc.stats.wilson_interval(0, 0), ValueError, "n", "0", id="wilson-no-trials"),
    C(lambda: fc.stats.wilson_interval(NAN, 3), TypeError, "k", "nan", id="wilson-k-nan"),
    C(lambda: fc.stats.wilson_interval(1, 3, level=1.5), ValueError, "level", "1.5",
      id="wilson-level"),
    C(lambda: fc.stats.mcnemar_exact([True, False], [True]), ValueError, "paired", "2",
      id="mcnemar-lengths"),
    C(lambda: fc.stats.mcnemar_exact([2, 3], [1, 0]), ValueError, "a", "[2, 3]",
      id="mcnemar-not-outcomes"),
    C(lambda: fc.stats.paired_bootstrap_difference([1, 0, NAN], [1, 0, 1]), ValueError, "a",
      "nan", id="pbd-nan"),
    C(lambda: fc.stats.paired_bootstrap_difference([], []), ValueError, "paired", "0",
      id="pbd-empty"),
    C(lambda: fc.stats.paired_bootstrap_difference([1, 0], [1, 0], n_boot=0), ValueError,
      "n_boot", "0", id="pbd-n-boot"),
]


CASES += [
    C(lambda: roll().trajectory(5), ValueError, "i", "5", id="traj-index-range"),
    C(lambda: roll().trajectory("a"), ValueError, "i", "a", id="traj-index-str"),
    C(lambda: fc.MLPPolicy.from_module(5), TypeError, "from_module", "int",
      id="mlp-from-int"),
    C(lambda: fc.FuzzyPartition([[1.0, 2.0], [3.0, 4.0]], names=["a", "a"]), ValueError,
      "names", "'a'", id="part-dup-names"),
    C(lambda: fc.FuzzyPartition([[1.0, 2.0], [3.0, 4.0]], train_memberships=np.ones((3, 3))),
      ValueError, "train_memberships", "(3, 3)", id="part-train-mu-shape"),
    C(lambda: fc.FuzzyPartition([[1.0, 2.0], [3.0, 4.0]],
                                train_memberships=np.full((3, 2), NAN)),
      ValueError, "train_memberships", "nan", id="part-train-mu-nan"),
    C(lambda: fc.ParameterSpace(l=("6", "8")), TypeError, "l", "'6'", id="space-str-bounds"),
]


CASES += [
    C(lambda: pendulum.wrap("a"), TypeError, "angles", "'a'", id="wrap-str"),
    C(lambda: pendulum.EnergySwingUp(catch_angle=4.0), ValueError, "catch_angle", "4.0",
      id="oracle-catch-angle"),
    C(lambda: pendulum.EnergySwingUp(reverse_angle=3.5), ValueError, "reverse_angle", "3.5",
      id="oracle-reverse-angle"),
]


CASES += [
    C(lambda: sl.gust_wind(start=NAN), ValueError, "start", "nan", id="wind-start-nan"),
    C(lambda: sl.wind_force({"a": 1}, [0.0]), ValueError, "wind", "'a'", id="wind-keys"),
    C(lambda: sl.wind_force(5, [0.0]), TypeError, "wind", "int", id="wind-int"),
    C(lambda: sl.wind_force(sl.gust_wind(), [NAN]), ValueError, "t", "nan", id="wind-t-nan"),
    C(lambda: sl.tracking_plant(wind={**sl.gust_wind(), "ramp": -1.0}), ValueError, "ramp",
      "-1", id="wind-ramp-negative"),
    C(lambda: sl.tracking_x0(t0=NAN), ValueError, "t0", "nan", id="track-x0-nan"),
]


def _failure_config(**kw):
    from ferl_ctrl.experiments.failures import FailureConfig

    return FailureConfig(**kw)


CASES += [
    C(lambda: _failure_config(grid=0), ValueError, "grid", "0", id="failcfg-grid-zero"),
    C(lambda: _failure_config(tol=NAN), ValueError, "tol", "nan", id="failcfg-tol-nan"),
    C(lambda: _failure_config(methods=("ferl", "psychic")), TypeError, "methods",
      "psychic", id="failcfg-unknown-method"),
    C(lambda: _failure_config(methods="ferl"), TypeError, "methods", "'ferl'",
      id="failcfg-methods-string"),
    C(lambda: _failure_config(estimate="guess"), ValueError, "estimate", "guess",
      id="failcfg-estimate"),
    C(lambda: _failure_config(agreement_tol=-0.1), ValueError, "agreement_tol", "-0.1",
      id="failcfg-agreement-negative"),
]

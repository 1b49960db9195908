"""Issue 9: numerics and bad values (NaN, overflow, complex, bool, shapes, empty batches).

Every case either raises the intended typed error whose message names the
argument, or returns a finite result checked against an exact oracle.
"""

from fractions import Fraction

import mpmath
import numpy as np
import pytest
import torch

import ferl_ctrl as fc
from ferl_ctrl.baselines import dlqr_batch, zoh_batch
from ferl_ctrl.fuzzy import memberships
from ferl_ctrl.models import pendulum
from ferl_ctrl.schedule import evaluate_schedule

torch.set_num_threads(1)
NOM = {"l": 7.0, "m": 1.0}


@pytest.fixture(scope="module")
def plant():
    return pendulum.plant(u_max=50.0)


@pytest.fixture(scope="module")
def space():
    return fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


@pytest.fixture(scope="module")
def part(space):
    return fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space)


@pytest.fixture(scope="module")
def ens(part):
    return fc.FuzzyEnsemble([fc.LinearPolicy([[300.0, 150.0]]),
                             fc.LinearPolicy([[100.0, 10.0]])], part)


def _overflow_mlp(**kw):
    """An MLP whose float32 evaluation gives inf - inf = NaN; float64 gives exactly 0."""
    return fc.MLPPolicy([np.full((2, 3), 3e38), np.array([[1.0, -1.0]])],
                        [np.zeros(2), np.zeros(1)], u_max=1.0, **kw)


def _lin():
    return fc.LinearPolicy([[300.0, 150.0]])


# ----------------------------------------------------------------------------- typed errors
# (id, thunk(plant, part, ens, space), error type, substrings the message must contain)
CASES = [
    # defect 6: NaN passes silently
    ("pid-setpoint-nan", lambda p, pa, e, s: fc.PID(kp=1, setpoint=np.nan),
     fc.FerlValueError, ["setpoint", "nan"]),
    ("pid-setpoint-callable-nan",
     lambda p, pa, e, s: fc.PID(kp=1, setpoint=lambda t: np.nan)(np.zeros((1, 2))),
     fc.FerlValueError, ["setpoint(t=0)", "nan"]),
    ("pid-setpoint-attr-nan", lambda p, pa, e, s: setattr(fc.PID(), "setpoint", [0.0, np.nan]),
     fc.FerlValueError, ["setpoint"]),
    ("pid-update-r-nan", lambda p, pa, e, s: fc.PID(kp=1).update([0.0], r=np.nan),
     fc.FerlValueError, ["r (set point)", "nan"]),
    ("pid-block-input-nan",
     lambda p, pa, e, s: fc.create_pid_iosystem(kp=1.0)._rhs(0, np.zeros(3), [np.nan, 0.0]),
     fc.FerlValueError, ["pid block inputs", "nan"]),
    ("pid-block-output-nan",
     lambda p, pa, e, s: fc.create_pid_iosystem(kp=1.0)._out(0, np.zeros(3), [0.0, np.nan]),
     fc.FerlValueError, ["pid block inputs"]),
    ("pid-block-state-nan",
     lambda p, pa, e, s: fc.create_pid_iosystem(kp=1.0)._rhs(0, [np.nan, 0, 0], [0.0, 0.0]),
     fc.FerlValueError, ["pid block states"]),
    ("lqr-block-input-nan",
     lambda p, pa, e, s: fc.create_lqr_iosystem(p)._out(0, np.zeros(0), [np.nan, 0.0]),
     fc.FerlValueError, ["lqr block inputs", "nan"]),
    # defect 7: bad values accepted
    ("lqr-Q-negative", lambda p, pa, e, s: fc.LQR(p, Q=-1), fc.FerlValueError,
     ["Q must be symmetric positive semi-definite", "eigenvalue -1"]),
    ("lqr-R-zero", lambda p, pa, e, s: fc.LQR(p, R=0), fc.FerlValueError,
     ["R must be symmetric positive definite", "eigenvalue 0"]),
    ("lqr-Q-asymmetric", lambda p, pa, e, s: fc.LQR(p, Q=[[1.0, 2.0], [0.0, 1.0]]),
     fc.FerlValueError, ["Q must be symmetric"]),
    ("lqr-Q-diag-length", lambda p, pa, e, s: fc.LQR(p, Q=[1.0, 2.0, 3.0]),
     fc.FerlDimension, ["Q must be (2, 2)"]),
    ("fcm-init-zeros", lambda p, pa, e, s: fc.fcm(s.grid(5), 3, space=s, init=np.zeros((25, 3))),
     fc.FerlValueError, ["init", "positive sum"]),
    ("fcm-init-identical-columns",
     lambda p, pa, e, s: fc.fcm(s.grid(5), 3, space=s, init=np.ones((25, 3))),
     fc.FerlValueError, ["init", "identical"]),
    ("rollout-complex-x0",
     lambda p, pa, e, s: fc.rollout(p, _lin(), NOM, [0.2 + 1j, 0.0], steps=2),
     fc.FerlArgument, ["x0", "complex"]),
    ("rollout-complex-params",
     lambda p, pa, e, s: fc.rollout(p, _lin(), {"l": 7.0 + 1j, "m": 1.0}, [0.2, 0.0], steps=2),
     fc.FerlArgument, ["['l']", "complex"]),
    ("ens-act-complex-state", lambda p, pa, e, s: e.act(np.array([[0.1 + 1j, 0.0]]), NOM),
     fc.FerlArgument, ["states", "complex"]),
    ("ens-act-complex-psi", lambda p, pa, e, s: e.act(np.zeros((1, 2)), [7.0 + 0j, 1.0]),
     fc.FerlArgument, ["psi", "complex"]),
    ("plant-step-complex-state", lambda p, pa, e, s: p.step([0.1 + 1j, 0.0], [0.0]),
     fc.FerlArgument, ["x", "complex"]),
    ("plant-rhs-complex-input", lambda p, pa, e, s: p.rhs([0.1, 0.0], [1j]),
     fc.FerlArgument, ["u", "complex"]),
    ("plant-step-complex-params",
     lambda p, pa, e, s: p.step([0.1, 0.0], [0.0], {"l": 7.0 + 1j, "m": 1.0}),
     fc.FerlArgument, ["parameters['l']", "complex"]),
    ("bank-act-complex", lambda p, pa, e, s: e.bank.act(np.array([[1j, 0.0]])),
     fc.FerlArgument, ["states", "complex"]),
    ("linear-policy-empty-K", lambda p, pa, e, s: fc.LinearPolicy(np.empty((1, 0))),
     fc.FerlDimension, ["K must have shape", "obs_dim >= 1", "(1, 0)"]),
    ("linear-policy-no-rows", lambda p, pa, e, s: fc.LinearPolicy(np.empty((0, 2))),
     fc.FerlDimension, ["K must have shape", "(0, 2)"]),
    ("schedule-nan-time",
     lambda p, pa, e, s: fc.rollout(p, _lin(), NOM, [0.2, 0.0], steps=2,
                                    schedule={"m": [(np.nan, 2.0)]}),
     fc.FerlValueError, ["schedule['m'] event time", "never fire"]),
    ("schedule-inf-time",
     lambda p, pa, e, s: fc.rollout(p, _lin(), NOM, [0.2, 0.0], steps=2,
                                    schedule={"m": [(np.inf, 2.0)]}),
     fc.FerlValueError, ["event time"]),
    ("schedule-str-time",
     lambda p, pa, e, s: fc.rollout(p, _lin(), NOM, [0.2, 0.0], steps=2,
                                    schedule={"m": [("1.0", 2.0)]}),
     fc.FerlArgument, ["event time", "real number"]),
    ("schedule-value-shape",
     lambda p, pa, e, s: fc.rollout(p, _lin(), NOM, [0.2, 0.0], steps=2,
                                    schedule={"m": [(1.0, [2.0, 3.0, 4.0])]}),
     fc.FerlDimension, ["schedule['m'] value", "(3,)"]),
    # defect 8: generic errors from deep inside
    ("from-dict-missing-names",
     lambda p, pa, e, s: fc.FuzzyPartition.from_dict({"centers": [[1.0, 2.0]]}),
     fc.FerlArgument, ["from_dict", "missing ['names']"]),
    ("from-dict-not-dict", lambda p, pa, e, s: fc.FuzzyPartition.from_dict([1, 2]),
     fc.FerlArgument, ["from_dict", "list"]),
    ("from-dict-unknown-key",
     lambda p, pa, e, s: fc.FuzzyPartition.from_dict({"centers": [[1.0]], "names": ["a"],
                                                      "qq": 2}),
     fc.FerlArgument, ["unknown ['qq']"]),
    ("fcm-1d-samples", lambda p, pa, e, s: fc.fcm(np.arange(10.0), 2), fc.FerlDimension,
     ["samples must be 2-D (N, d)", "1-D array of 10 values", "samples.reshape(-1, 1)"]),
    ("partition-1d-centers", lambda p, pa, e, s: fc.FuzzyPartition([7.0, 1.0]),
     fc.FerlDimension, ["centers must be 2-D (N, d)", "centers.reshape(-1, 1)"]),
    ("rollout-noise-shape",
     lambda p, pa, e, s: fc.rollout(p, _lin(), NOM, [0.2, 0.0], steps=2, noise_std=[1, 2, 3]),
     fc.FerlDimension, ["noise_std", "(2,)", "(3,)"]),
    ("lqr-call-width", lambda p, pa, e, s: fc.LQR(p)(np.zeros((1, 3))), fc.FerlDimension,
     ["states must have shape (2,) or (N, 2)", "(1, 3)"]),
    ("lqr-error-width", lambda p, pa, e, s: fc.LQR(p).error(np.zeros((1, 3))), fc.FerlDimension,
     ["states"]),
    ("rollout-plant-none", lambda p, pa, e, s: fc.rollout(None, _lin(), NOM, [0.2, 0.0], steps=2),
     fc.FerlArgument, ["plant must be a ferl_ctrl.Plant", "NoneType"]),
    # sweep: bool where a number is expected
    ("pid-dt-bool", lambda p, pa, e, s: fc.PID(dt=True), fc.FerlArgument, ["dt", "boolean"]),
    ("pid-kp-complex", lambda p, pa, e, s: fc.PID(kp=1j), fc.FerlArgument, ["kp"]),
    ("pid-sign-bool", lambda p, pa, e, s: fc.PID(sign=True), fc.FerlValueError, ["sign"]),
    ("pid-measurement-bool", lambda p, pa, e, s: fc.PID(measurement=True), fc.FerlArgument,
     ["measurement"]),
    ("pid-n-inputs-bool", lambda p, pa, e, s: fc.PID(n_inputs=True), fc.FerlArgument,
     ["n_inputs"]),
    ("pid-u-max-array", lambda p, pa, e, s: fc.PID(u_max=[1.0, 2.0]), fc.FerlDimension,
     ["u_max must be a scalar"]),
    ("pid-b-nan", lambda p, pa, e, s: fc.PID(b=np.nan), fc.FerlValueError, ["b must be finite"]),
    ("pid-update-2d", lambda p, pa, e, s: fc.PID().update([[1.0, 2.0]]), fc.FerlDimension,
     ["y must be"]),
    ("pid-update-r-shape", lambda p, pa, e, s: fc.PID().update([1.0, 2.0], r=[1.0, 2.0, 3.0]),
     fc.FerlDimension, ["r must be", "(3,)"]),
    ("pid-reset-nan", lambda p, pa, e, s: fc.PID().reset(x0=[[np.nan, 0.0]]), fc.FerlValueError,
     ["x0"]),
    ("pid-call-complex", lambda p, pa, e, s: fc.PID()(np.array([[1j, 0.0]])), fc.FerlArgument,
     ["states", "complex"]),
    ("pid-block-params-list", lambda p, pa, e, s: fc.create_pid_iosystem(params=[1.0]),
     fc.FerlArgument, ["params"]),
    ("fcm-n-clusters-bool", lambda p, pa, e, s: fc.fcm(s.grid(3), True, space=s),
     fc.FerlArgument, ["n_clusters"]),
    ("space-bound-bool", lambda p, pa, e, s: fc.ParameterSpace(l=(True, 2.0)), fc.FerlArgument,
     ["bound of 'l'"]),
    ("space-bound-complex", lambda p, pa, e, s: fc.ParameterSpace(l=(1j, 2.0)), fc.FerlArgument,
     ["bound of 'l'"]),
    ("space-contains-atol-nan", lambda p, pa, e, s: s.contains([7.0, 1.0], atol=np.nan),
     fc.FerlValueError, ["atol"]),
    ("space-dict-value-str", lambda p, pa, e, s: s.as_array({"l": "seven", "m": 1.0}),
     fc.FerlArgument, ["parameters['l']", "seven"]),
    ("space-bool-array", lambda p, pa, e, s: s.as_array([True, False]), fc.FerlArgument,
     ["parameters", "boolean"]),
    ("memberships-d2-nan", lambda p, pa, e, s: memberships([[np.nan, 1.0]]), fc.FerlValueError,
     ["d2"]),
    ("memberships-d2-all-inf", lambda p, pa, e, s: memberships([[np.inf, np.inf]]),
     fc.FerlValueError, ["d2 rows [0] are all inf"]),
    ("memberships-d2-negative", lambda p, pa, e, s: memberships([[-1.0, 1.0]]),
     fc.FerlValueError, ["d2"]),
    ("memberships-d2-1d", lambda p, pa, e, s: memberships([1.0, 2.0]), fc.FerlDimension,
     ["d2 must have shape (N, K)"]),
    ("memberships-q-bool", lambda p, pa, e, s: memberships([[1.0, 2.0]], q=True),
     fc.FerlArgument, ["q"]),
    ("normalize-overflow",
     lambda p, pa, e, s: fc.FuzzyPartition([[0.1], [0.3]], space=fc.ParameterSpace(a=(0, 0.5)))
     .memberships([[1.7e308]]),
     fc.FerlValueError, ["parameters psi", "overflow"]),
    ("fcm-normalize-overflow",
     lambda p, pa, e, s: fc.fcm([[0.1], [0.2], [1.7e308]], 2, space=fc.ParameterSpace(a=(0, 0.5))),
     fc.FerlValueError, ["samples overflow"]),
    ("mlp-beyond-float32",
     lambda p, pa, e, s: fc.MLPPolicy([np.full((1, 3), 1e39)], [np.zeros(1)], u_max=1.0),
     fc.FerlValueError, ["weights[0]", "float32"]),
    ("mlp-complex-weights",
     lambda p, pa, e, s: fc.MLPPolicy([np.ones((1, 3)) * 1j], [np.zeros(1)], u_max=1.0),
     fc.FerlArgument, ["weights[0]", "complex"]),
    ("mlp-empty-layer",
     lambda p, pa, e, s: fc.MLPPolicy([np.ones((0, 3))], [np.zeros(0)], u_max=1.0),
     fc.FerlDimension, ["layer 0"]),
    ("mlp-weights-array",
     lambda p, pa, e, s: fc.MLPPolicy(np.ones((1, 3)), [np.zeros(1)], u_max=1.0),
     fc.FerlArgument, ["weights must be a list"]),
    ("callable-policy-complex",
     lambda p, pa, e, s: fc.CallablePolicy(lambda o: o[:, 0] * 1j, n_act=1).act([[1.0, 0.0]]),
     fc.FerlArgument, ["fn(obs)", "complex"]),
    ("callable-policy-nan",
     lambda p, pa, e, s: fc.CallablePolicy(lambda o: o[:, 0] * np.nan, n_act=1).act([[1.0, 0.]]),
     fc.FerlValueError, ["CallablePolicy", "non-finite actions"]),
    ("linear-policy-overflow",
     lambda p, pa, e, s: fc.LinearPolicy([[1e308, 0.0]]).act([[10.0, 0.0]]),
     fc.FerlValueError, ["LinearPolicy", "non-finite actions", "rows [0]"]),
    ("bank-linear-overflow",
     lambda p, pa, e, s: fc.PolicyBank([fc.LinearPolicy([[1e308, 0.0]])] * 2).act([[10.0, 0.0]]),
     fc.FerlValueError, ["PolicyBank: policies [0, 1]", "non-finite"]),
    ("rollout-controller-complex",
     lambda p, pa, e, s: fc.rollout(p, lambda x, psi: x[:, :1] * 1j, NOM, [0.2, 0.0], steps=2),
     fc.FerlArgument, ["controller output", "complex"]),
    ("schedule-callable-complex",
     lambda p, pa, e, s: evaluate_schedule(lambda t, b: b * 1j, 0.0, np.ones((1, 2))),
     fc.FerlArgument, ["schedule(t=0.0)", "complex"]),
    ("zoh-batch-nan",
     lambda p, pa, e, s: zoh_batch([[[np.nan]]], [[[1.0]]], 0.1), fc.FerlValueError, ["A"]),
    ("zoh-batch-shape",
     lambda p, pa, e, s: zoh_batch([[0.0]], [[1.0]], 0.1), fc.FerlDimension,
     ["A must have shape (N, n, n)"]),
    ("dlqr-batch-R-zero",
     lambda p, pa, e, s: dlqr_batch([[[1.0]]], [[[1.0]]], [[1.0]], [[0.0]]), fc.FerlValueError,
     ["R must be symmetric positive definite", "eigenvalue 0"]),
    ("dlqr-batch-Q-shape",
     lambda p, pa, e, s: dlqr_batch([[[1.0]]], [[[1.0]]], np.eye(2), [[1.0]]), fc.FerlDimension,
     ["Q must have shape (1, 1)"]),
    ("oracle-Q-negative", lambda p, pa, e, s: fc.EnergySwingUp(Q=[-1.0, 1.0]), fc.FerlValueError,
     ["Q must be symmetric positive semi-definite"]),
    ("oracle-R-zero", lambda p, pa, e, s: fc.EnergySwingUp(R=0.0), fc.FerlValueError,
     ["R must be symmetric positive definite"]),
    ("oracle-params-list", lambda p, pa, e, s: fc.EnergySwingUp(params=[7.0, 1.0]),
     fc.FerlArgument, ["params must be a dict"]),
    ("oracle-blend", lambda p, pa, e, s: fc.EnergySwingUp(blend=2.0), fc.FerlValueError,
     ["blend"]),
    ("oracle-energy-width", lambda p, pa, e, s: fc.EnergySwingUp().energy(np.zeros((1, 3))),
     fc.FerlDimension, ["states", "(1, 3)"]),
    ("oracle-catching-nan",
     lambda p, pa, e, s: fc.EnergySwingUp().catching(np.array([[np.nan, 0.0]])),
     fc.FerlValueError, ["states"]),
    ("oracle-call-width", lambda p, pa, e, s: fc.EnergySwingUp()(np.zeros((1, 3))),
     fc.FerlDimension, ["states [theta, omega]"]),
    ("lqr-no-control-inputs", lambda p, pa, e, s: fc.LQR(p, control_inputs=[]), fc.FerlDimension,
     ["control_inputs"]),
    ("gainsched-call-width",
     lambda p, pa, e, s: fc.GainScheduledLQR(p, [[6.0, 1.0], [8.0, 1.0], [7.0, 2.0]])(
         np.zeros((1, 3))),
     fc.FerlDimension, ["states", "(1, 3)"]),
    ("tabular-bins-int",
     lambda p, pa, e, s: fc.TabularPolicy(np.zeros((2, 2)), 5, [1.0, 2.0]), fc.FerlArgument,
     ["bins must be a sequence"]),
    ("result-unknown-state",
     lambda p, pa, e, s: fc.rollout(p, _lin(), NOM, [0.1, 0.0], steps=1).state("x"),
     fc.FerlValueError, ["unknown state name 'x'", "theta"]),
    ("result-unknown-param",
     lambda p, pa, e, s: fc.rollout(p, _lin(), NOM, [0.1, 0.0], steps=1).param("g"),
     fc.FerlValueError, ["unknown parameter name 'g'"]),
    ("choose-candidates-int", lambda p, pa, e, s: fc.choose_n_clusters(s.grid(4), 3),
     fc.FerlArgument, ["candidates must be an iterable"]),
    ("ensemble-param-names-str",
     lambda p, pa, e, s: fc.FuzzyEnsemble(e.bank, pa, param_names="lm"), fc.FerlArgument,
     ["param_names must be a sequence"]),
    ("evaluate-schedule-dict",
     lambda p, pa, e, s: evaluate_schedule({"m": [(0.0, 1.0)]}, 0.0, np.ones((1, 2))),
     fc.FerlArgument, ["schedule must be None or a callable", "dict"]),
]


@pytest.mark.parametrize("thunk, err, parts", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_raises_typed_error_naming_the_argument(plant, part, ens, space, thunk, err,
                                                          parts):
    with pytest.raises(err) as info:
        thunk(plant, part, ens, space)
    assert isinstance(info.value, fc.FerlError)
    for text in parts:
        assert text in str(info.value), (text, str(info.value))


# ----------------------------------------------------------------------------- finite results
def _fraction_memberships(z, centers):
    """Exact eq. fc1 with q = 2 in rational arithmetic (each float is a rational)."""
    out = []
    for row in z:
        inv = []
        for c in centers:
            d2 = sum((Fraction(float(a)) - Fraction(float(b))) ** 2 for a, b in zip(row, c))
            inv.append(1 / d2)
        tot = sum(inv)
        out.append([float(v / tot) for v in inv])
    return np.array(out)


def test_memberships_of_far_points_match_exact_rational_oracle():
    centers = [[1e300], [-1e300]]
    part = fc.FuzzyPartition(centers, names=["p"])
    z = np.array([[3e299], [-1.7e308], [1e155], [0.5]])
    got = part.memberships(z)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, _fraction_memberships(z, centers), rtol=1e-13)
    # far from two ordinary centres: the limit 1/K
    two = fc.FuzzyPartition([[0.0, 0.0], [1.0, 3.0]], names=["a", "b"])
    far = np.array([[1e300, 1e300], [1e155, -1e155], [-1.7e308, 1.7e308]])
    np.testing.assert_allclose(two.memberships(far),
                               _fraction_memberships(far, [[0.0, 0.0], [1.0, 3.0]]), rtol=1e-13)
    np.testing.assert_allclose(two.memberships(far), 0.5, rtol=1e-13)


def test_memberships_far_with_q3_match_mpmath():
    mpmath.mp.dps = 50
    centers = np.array([[1e300, 0.0], [-2e300, 1e299], [0.0, -1e300]])
    part = fc.FuzzyPartition(centers, q=3.0, names=["a", "b"])
    z = np.array([[5e299, 5e299], [1e200, 1e200]])
    got = part.memberships(z)
    for row, g in zip(z, got):
        d2 = [sum((mpmath.mpf(float(a)) - mpmath.mpf(float(b))) ** 2 for a, b in zip(row, c))
              for c in centers]
        w = [(1 / v) ** mpmath.mpf(0.5) for v in d2]          # (1/d^2)^(1/(q-1))
        want = np.array([float(v / sum(w)) for v in w])
        np.testing.assert_allclose(g, want, rtol=1e-13)
    assert np.all(np.isfinite(got))


def test_memberships_issue_reproduction_and_nearest(part):
    mu = part.memberships([1e300, 1e300])
    np.testing.assert_allclose(mu, [[0.5, 0.5]], rtol=1e-13)
    # along the axis through the centres the nearer centre wins the argmin
    assert part.nearest([[-1e300, -1e300], [1e300, 1e300 * (1 + 1e-15)]]).tolist()[0] == 0


def test_ensemble_far_parameters_give_finite_exact_action(ens):
    u = ens.act(np.array([[0.1, 0.0]]), {"l": 1e155, "m": 1.0})
    # memberships -> 1/2 each: 0.5 (-30) + 0.5 (-10)
    np.testing.assert_allclose(u, [[-20.0]], rtol=1e-12)
    # outside the hull / nearest: the centre (7.5, 1.0) on the same m line wins: -(200 * 0.1)
    part3 = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0], [7.5, 1.0]],
                              space=ens.partition.space)
    bank3 = [fc.LinearPolicy([[k, 0.0]]) for k in (300.0, 100.0, 200.0)]
    for fusion in ("hull", "nearest"):
        e3 = fc.FuzzyEnsemble(bank3, part3, fusion=fusion)
        np.testing.assert_allclose(e3.act(np.array([[0.1, 0.0]]), {"l": 1e155, "m": 1.0}),
                                   [[-20.0]], rtol=1e-12)


def test_mlp_float32_overflow_recomputed_in_float64():
    mlp = _overflow_mlp()
    x = np.array([[0.5, 1.0], [0.0, 0.0]])
    np.testing.assert_array_equal(mlp.act(x), [[0.0], [0.0]])
    bank = fc.PolicyBank([mlp, mlp])
    np.testing.assert_array_equal(bank.act(x), np.zeros((2, 2, 1)))
    space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    ens = fc.FuzzyEnsemble(bank, fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space))
    np.testing.assert_array_equal(ens.act(x, NOM), [[0.0], [0.0]])


def test_empty_batch_returns_zero_rows(ens):
    mlp = _overflow_mlp()
    bank = fc.PolicyBank([mlp, mlp, _lin()])
    assert bank.act(np.zeros((0, 2))).shape == (3, 0, 1)
    assert mlp.act(np.zeros((0, 2))).shape == (0, 1)
    space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    ens2 = fc.FuzzyEnsemble(fc.PolicyBank([mlp, mlp]),
                            fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space))
    for e in (ens, ens2):
        assert e.act(np.zeros((0, 2)), NOM).shape == (0, 1)


def test_fcm_on_extreme_samples_is_finite_and_scale_invariant():
    rng = np.random.default_rng(3)
    base = np.concatenate([rng.normal(-1.0, 0.05, (10, 1)), rng.normal(1.0, 0.05, (10, 1))])
    ref = fc.fcm(base, 2, seed=0)
    for scale in (2.0 ** 1000, 2.0 ** -1000):
        part = fc.fcm(base * scale, 2, seed=0)
        assert np.all(np.isfinite(part.centers)) and np.all(np.isfinite(part.train_memberships))
        np.testing.assert_allclose(part.centers, ref.centers * scale, rtol=1e-12)
        np.testing.assert_allclose(part.train_memberships, ref.train_memberships, atol=1e-12)
    huge = fc.fcm(np.array([[1e300], [-1e300], [0.0], [1e299]]), 2, seed=0)
    assert np.all(np.isfinite(huge.centers)) and not huge.collapsed
    assert huge.centers.min() < 0 < huge.centers.max()


def test_fcm_init_rows_normalised_still_accepted(space):
    grid = space.grid(5)
    u0 = np.random.default_rng(0).random((25, 3)) * 7.0        # any positive scale
    part = fc.fcm(grid, 3, space=space, init=u0)
    assert np.all(np.isfinite(part.centers)) and not part.collapsed


def test_pid_callable_setpoint_and_valid_r_still_work():
    pid = fc.PID(kp=2.0, setpoint=lambda t: 1.0)
    np.testing.assert_allclose(pid(np.zeros((2, 2))), [[2.0], [2.0]])
    np.testing.assert_allclose(fc.PID(kp=2.0).update([0.0, 1.0], r=[1.0, 1.0]), [2.0, 0.0])
    pid = fc.PID(kp=1.0, setpoint=[1.0, 2.0])
    np.testing.assert_allclose(pid(np.zeros((2, 2)))[:, 0], [1.0, 2.0])


def test_lqr_psd_weights_accepted(plant):
    lqr = fc.LQR(plant, Q=[1.0, 0.0], R=1e-3)      # PSD Q with a zero weight is valid
    assert np.all(np.isfinite(lqr.K)) and np.all(np.abs(lqr.E) < 1)


def test_schedule_finite_event_fires(plant):
    res = fc.rollout(plant, _lin(), NOM, [0.2, 0.0], steps=4, schedule={"m": [(0.1, 2.0)]})
    assert res.param("m")[0].tolist() == [1.0, 1.0, 2.0, 2.0, 2.0]


def test_nearest_of_far_points_matches_exact_rational_argmin():
    rng = np.random.default_rng(7)
    centers = rng.random((5, 2))
    part = fc.FuzzyPartition(centers, names=["a", "b"])
    z = np.concatenate([rng.normal(size=(20, 2)) * 10.0 ** rng.integers(150, 308, (20, 1)),
                        [[1e155, 0.3], [-1e300, 0.7], [0.2, 1.7e308]]])
    want = [int(np.argmin([sum((Fraction(float(a)) - Fraction(float(b))) ** 2
                               for a, b in zip(row, c)) for c in centers])) for row in z]
    assert part.nearest(z).tolist() == want


def test_baselines_on_empty_batch_return_zero_rows(plant):
    zero = np.zeros((0, 2))
    ctrls = [fc.LQR(plant), fc.PID(), fc.EnergySwingUp(),
             fc.GainScheduledLQR(plant, [[6.0, 1.0], [8.0, 1.0], [7.0, 2.0]])]
    for ctrl in ctrls:
        assert ctrl(zero, zero).shape == (0, 1), ctrl


def test_torch_tensors_still_accepted_and_complex_tensors_refused():
    pol = fc.LinearPolicy(torch.tensor([[300.0, 150.0]]))
    np.testing.assert_allclose(pol.act(torch.tensor([[0.1, 0.0]])), [[-30.0]])
    assert fc.PolicyBank([pol]).act(torch.zeros(3, 2)).shape == (1, 3, 1)
    with pytest.raises(fc.FerlArgument, match="K must be real"):
        fc.LinearPolicy(torch.tensor([[1.0 + 1j, 0.0]]))
    with pytest.raises(fc.FerlArgument, match="K must be numbers, not booleans"):
        fc.LinearPolicy(torch.tensor([[True, False]]))

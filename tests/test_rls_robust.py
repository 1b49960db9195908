"""Robustness of the RLS recursion and its change detector (issue 9).

Reproductions of reported defects: a noise-free covariance reset that lost
positive definiteness and switched the detector off for good, overflowing
updates that left the estimate NaN, and unchecked arguments.  Fixed seeds
throughout; oracles are closed forms (the scaled recursion, the truth of a
noise-free plant).
"""

import warnings

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum


# ----------------------------------------------------------------- the poisoned detector
def _rest_then_steps(regression, steps=(("m", 2.5), ("l", 8.0), ("m", 1.5), ("l", 6.0)),
                     **options):
    """Converge, bring the pendulum to rest, step the mass 1.5 -> 2.5, further steps.

    Noise-free.  Excitation is a pseudo-random torque in {+-15, +-30} N m held
    for 5 samples; "rest" is a rate brake then u = 0 hanging down.  Returns the
    error after 20 s of excitation following each step and per-sample checks.
    """
    rng = np.random.default_rng(0)
    plant = pendulum.plant(u_max=50.0)
    est = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5},
                            regression=regression, **options)
    truth = {"l": 7.0, "m": 1.5}
    x = np.array([[np.pi, 0.0]])
    est.reset(x)
    bound = est.rls.trace_max / est.rls.forgetting
    checks = {"min_eig": np.inf, "max_trace": 0.0, "asym": 0.0, "nonfinite": 0}

    def feed(u):
        nonlocal x
        x = plant.step(x, u, truth)
        est.update(x, u)
        st = est.rls.state
        P = st["P"][0]
        checks["nonfinite"] += sum(int(not np.all(np.isfinite(st[k])))
                                   for k in ("theta", "P", "sigma2", "g_pos", "g_neg"))
        checks["min_eig"] = min(checks["min_eig"], np.linalg.eigvalsh(P).min())
        checks["max_trace"] = max(checks["max_trace"], np.trace(P))
        checks["asym"] = max(checks["asym"], np.abs(P - P.T).max())

    def excite(n):
        a = 0.0
        for k in range(n):
            if k % 5 == 0:
                a = 30.0 * rng.choice([-1.0, -0.5, 0.5, 1.0])
            feed(np.array([[a]]))

    def rest():
        for _ in range(400):
            feed(np.clip(-truth["m"] * truth["l"] ** 2 * 2.0 * x[:, 1:], -50.0, 50.0))
        for _ in range(100):
            feed(np.zeros((1, 1)))

    def error():
        return float(np.abs(est.estimates()[0] / [truth["l"], truth["m"]] - 1.0).max())

    errors = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        excite(600)
        rest()
        errors.append(error())
        for name, value in steps:
            truth = {**truth, name: value}
            excite(400)
            errors.append(error())
            rest()
    return np.array(errors), checks, bound, est


@pytest.mark.parametrize("regression", ["difference", "integral", "double"])
def test_noise_free_rest_then_steps_keeps_P_positive_definite(regression):
    errors, checks, bound, est = _rest_then_steps(regression)
    assert checks["nonfinite"] == 0
    assert checks["min_eig"] > 0.0, checks
    assert checks["asym"] == 0.0
    assert checks["max_trace"] <= bound, (checks, bound)
    # every step caught and re-converged (before the fix: 67 % error after the third step)
    assert est.rls.n_alarms[0] >= 4
    assert errors.max() < 1e-4, errors


def test_guard_alone_keeps_P_from_going_indefinite_with_an_unbounded_reset():
    """The old unbounded reset (reset_max huge): the step's guard refuses the
    updates that rounding would make indefinite, so P never has a negative
    eigenvalue beyond an eigensolver's rounding and the detector stays finite;
    the estimates still re-converge.  (With P reset to about 1e16 its smallest
    eigenvalue is below that rounding, eps x trace(P), so "> 0" cannot be
    asked of it: P can be singular to working precision; the bounded default
    reset keeps it well conditioned, see the test above.)"""
    det = fc.ChangeDetection(reset_scale=0.5, reset_max=1e30)
    errors, checks, _bound, est = _rest_then_steps("difference", change_detection=det)
    rounding = 16 * np.finfo(float).eps * checks["max_trace"]
    assert checks["nonfinite"] == 0 and checks["min_eig"] >= -rounding
    assert checks["asym"] == 0.0
    assert est.rls.n_skipped[0] > 0            # the refused updates are counted
    assert errors.max() < 1e-4, errors


# ----------------------------------------------------------------- the reset bound
def _alarm_run(det, P0):
    """Noise-free data of theta = [1, 2], then a jump to [5, -3]: alarm at the jump."""
    rng = np.random.default_rng(3)
    rls = fc.RLS(2, forgetting=1.0, P0=P0, change_detection=det)
    for _ in range(30):
        phi = rng.standard_normal(2)
        rls.update(phi, phi @ [1.0, 2.0])
    for _ in range(5):
        theta = rls.theta
        phi = rng.standard_normal(2)
        y = phi @ [5.0, -3.0]
        rls.update(phi, y)
        if rls.alarm:
            return rls, theta, phi, y
    raise AssertionError("no alarm")


@pytest.mark.parametrize("reset_max, P0, cap", [
    (50.0, 1.0, [50.0, 50.0]),
    (None, np.diag([1.0, 4.0]), [100.0, 400.0]),     # default: 100 * P0_ii
])
def test_relative_reset_is_bounded_by_reset_max(reset_max, P0, cap):
    det = fc.ChangeDetection(reset_scale=0.5, reset_max=reset_max, noise_std=1e-3,
                             warmup=0, holdoff=0)
    rls, theta, phi, y = _alarm_run(det, P0)
    # oracle: reset to min((0.5 theta)^2 / sigma^2, cap) = cap, then the paper's step
    P_reset = np.diag(np.minimum((0.5 * theta) ** 2 / 1e-6, cap))
    np.testing.assert_allclose(np.diag(P_reset), cap)
    L = P_reset @ phi / (1.0 + phi @ P_reset @ phi)
    np.testing.assert_allclose(rls.theta, theta + L * (y - phi @ theta), rtol=1e-10)
    P = P_reset - np.outer(P_reset @ phi, phi @ P_reset) / (1.0 + phi @ P_reset @ phi)
    np.testing.assert_allclose(rls.P, P, rtol=1e-8, atol=1e-10)


def test_reset_max_is_validated():
    with pytest.raises(fc.FerlValueError, match="reset_max must be finite and > 0"):
        fc.ChangeDetection(reset_max=-1.0)
    with pytest.raises(fc.FerlArgument, match="reset_max must be a real number"):
        fc.ChangeDetection(reset_max="big")


# ----------------------------------------------------------------- overflowing updates
@pytest.mark.parametrize("cd", [False, True])
@pytest.mark.parametrize("phi, y", [([1e308, 1e308], 0.0), ([1e150, 1.0], 1e150),
                                    ([1e200, -1e200], 1e300)])
def test_overflowing_update_is_refused_and_counted(cd, phi, y):
    """Before: theta NaN for ever ([1e308, 1e308]) or P / lambda with no update."""
    rls = fc.RLS(2, forgetting=1.0, theta0=[1.0, 1.0], P0=1e10, change_detection=cd)
    before = {k: v.copy() for k, v in rls.state.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        out = rls.update(phi, y)
    np.testing.assert_array_equal(out, [1.0, 1.0])
    for key, value in rls.state.items():
        if key != "n_skipped":
            np.testing.assert_array_equal(value, before[key], err_msg=key)
    assert rls.n_skipped == 1
    # and the estimator goes on: noise-free data give the truth (closed form)
    rng = np.random.default_rng(5)
    for _ in range(40):
        p = rng.standard_normal(2)
        rls.update(p, p @ [2.0, -1.0])
    np.testing.assert_allclose(rls.theta, [2.0, -1.0], atol=1e-8)


def test_large_but_representable_update_is_the_closed_form():
    """y = 1e308 with a unit regressor: the exact step is finite, so it is taken."""
    rls = fc.RLS(2, forgetting=1.0, theta0=[1.0, 1.0], P0=1.0)
    rls.update([1.0, 1.0], 1e308)
    # P0 = I, phi = [1, 1]: gain = phi / 3, theta = 1 + (1e308 - 2) / 3
    np.testing.assert_allclose(rls.theta, [1e308 / 3, 1e308 / 3], rtol=1e-12)
    np.testing.assert_allclose(rls.P, [[2 / 3, -1 / 3], [-1 / 3, 2 / 3]], rtol=1e-12)
    assert rls.n_skipped == 0


def test_overflowing_row_does_not_touch_the_other_plants():
    rng = np.random.default_rng(6)
    batch = fc.BatchRLS(2, n_batch=3, forgetting=0.99, P0=10.0)
    single = [fc.RLS(2, forgetting=0.99, P0=10.0) for _ in range(2)]
    for k in range(20):
        phi = rng.standard_normal((3, 2))
        y = phi @ [1.0, 3.0]
        if k == 7:
            phi[1] = 1e300
        batch.update(phi, y)
        for i, est in zip((0, 2), single):
            est.update(phi[i], y[i])
    np.testing.assert_array_equal(batch.n_skipped, [0, 1, 0])
    for i, est in zip((0, 2), single):
        np.testing.assert_array_equal(batch.theta[i], est.theta)
        np.testing.assert_array_equal(batch.P[i], est.P)


# ----------------------------------------------------------------- bad arguments
def _bad_inputs():
    est = fc.ModelEstimator(pendulum.RLS_MODEL)
    batch_est = fc.ModelEstimator(pendulum.RLS_MODEL, n_batch=2)
    batch_est.update(np.ones((2, 2)), np.zeros((2, 1)))
    ttt = fc.metrics.time_to_tolerance
    t, ones = np.arange(3.0), np.ones((3, 1))
    return [
        # (call, error, words the message must contain)
        (lambda: fc.RLS(2).reset(theta0=[1, 2, 3]), fc.FerlDimension, ["theta0", "(2,)"]),
        (lambda: fc.RLS(2).reset(theta0=[np.nan, np.nan]), fc.FerlValueError,
         ["theta0", "finite", "nan"]),
        (lambda: fc.RLS(2).reset(theta0=["a", "b"]), fc.FerlArgument, ["theta0", "real"]),
        (lambda: fc.RLS(2).update(["a", "b"], 1), fc.FerlArgument, ["phi", "(2,)", "real"]),
        (lambda: fc.RLS(2).update(np.array([1j, 2]), 1), fc.FerlArgument, ["phi", "complex"]),
        (lambda: fc.RLS(2).update([1, 2], "a"), fc.FerlArgument, ["y", "real scalar"]),
        (lambda: fc.BatchRLS(2, 2).update([["a", 1], [1, 1]], [1, 1]), fc.FerlArgument,
         ["phi", "(2, 2)"]),
        (lambda: fc.BatchRLS(2, 2).update(np.ones((2, 2)), ["a", "b"]), fc.FerlArgument,
         ["y", "(2,)"]),
        (lambda: fc.RLS(2, theta0=["a", 2]), fc.FerlArgument, ["theta0", "real"]),
        (lambda: fc.BatchRLS(2, theta0=np.array([1j, 1])), fc.FerlArgument,
         ["theta0", "complex"]),
        (lambda: fc.RLS(2, theta0=[np.inf, 0]), fc.FerlValueError, ["theta0", "finite"]),
        (lambda: fc.BatchRLS(2, P0=np.eye(2) * (1 + 1j)), fc.FerlArgument, ["P0", "complex"]),
        (lambda: fc.RLS(2, P0="a"), fc.FerlArgument, ["P0", "numeric"]),
        (lambda: fc.RLS(2, dead_zone="x"), fc.FerlArgument, ["dead_zone", "(2,)"]),
        (lambda: fc.RLS(2, bounds=("ab", "cd")), fc.FerlArgument, ["bounds[0]", "(2,)"]),
        (lambda: fc.RLS(2, forgetting="x"), fc.FerlArgument, ["forgetting", "(0, 1]"]),
        (lambda: fc.RLS(2, forgetting=1j), fc.FerlArgument, ["forgetting", "real"]),
        (lambda: fc.RLS(2, trace_max=np.array([1.0, 2.0])), fc.FerlArgument,
         ["trace_max", "real number"]),
        (lambda: fc.RLS(2, trace_max=np.nan), fc.FerlValueError, ["trace_max", "> 0"]),
        (lambda: fc.ChangeDetection(noise_memory="a"), fc.FerlArgument,
         ["noise_memory", "(0, 1)"]),
        (lambda: fc.ChangeDetection(noise_std=np.nan), fc.FerlValueError, ["noise_std"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL,
                                   params0={"l": "a", "m": 2.0}), fc.FerlArgument,
         ["params0['l']", "real"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL,
                                   params0={"l": 1j, "m": 2.0}), fc.FerlArgument,
         ["params0['l']", "complex"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": np.nan, "m": 2.0}),
         fc.FerlValueError, ["finite"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL, theta0=["a", 2]), fc.FerlArgument,
         ["theta0", "real"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL, theta0=[np.nan, 2]), fc.FerlValueError,
         ["theta0", "finite"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL, P0=1j), fc.FerlArgument, ["P0", "complex"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL,
                                   P0=np.inf), fc.FerlValueError, ["P0", "finite"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL,
                                   dt="a"), fc.FerlArgument, ["dt", "real number"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL,
                                   dt=np.nan), fc.FerlValueError, ["dt", "> 0"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL, regression=3), fc.FerlArgument,
         ["regression", "'integral', 'difference' or 'double'"]),
        (lambda: fc.ModelEstimator(pendulum.RLS_MODEL, param_bounds={"l": (5, 1), "m": (1, 2)}),
         fc.FerlValueError, ["param_bounds", "lo <= hi"]),
        (lambda: est.reset(theta0=[1, 2, 3]), fc.FerlDimension, ["theta0", "(2,)"]),
        (lambda: est.reset(theta0=[np.nan, 2]), fc.FerlValueError, ["theta0", "finite"]),
        (lambda: est.reset(x0=[np.nan, 0]), fc.FerlValueError, ["x0", "finite"]),
        (lambda: est.reset(x0=["a", 0]), fc.FerlArgument, ["x0", "real"]),
        (lambda: est.update([["a", 0]], [[0]]), fc.FerlArgument, ["x", "real"]),
        (lambda: est.update([[1.0, 0.0]], [["a"]]), fc.FerlArgument, ["u_prev", "real"]),
        (lambda: batch_est.update(np.ones((3, 2)), np.zeros((2, 1))), fc.FerlDimension,
         ["x", "(2, 2)"]),
        (lambda: batch_est.update(np.ones((2, 3)), np.zeros((2, 1))), fc.FerlDimension,
         ["x", "(2, 2)"]),
        (lambda: fc.create_rls_estimator(pendulum.RLS_MODEL, params=3), fc.FerlArgument,
         ["params", "dict"]),
        (lambda: ttt(t, ones, ones, [0.0], tol=-1), fc.FerlValueError, ["tol", "> 0"]),
        (lambda: ttt(t, ones, 0 * ones, [0.0]), fc.FerlValueError, ["truth", "nonzero"]),
        (lambda: ttt(t, ones, ones, ["a"]), fc.FerlArgument, ["events"]),
        (lambda: ttt(t, ones, ones, [np.nan]), fc.FerlValueError, ["events", "finite"]),
        (lambda: ttt(np.ones((3, 3)), ones, ones, [0.0]), fc.FerlDimension, ["time", "1-D"]),
    ]


@pytest.mark.parametrize("case", range(len(_bad_inputs())))
def test_bad_arguments_raise_typed_errors_naming_the_argument(case):
    call, error, words = _bad_inputs()[case]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(error) as info:
            call()
    for word in words:
        assert word in str(info.value), (word, str(info.value))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_positive_definite_check_agrees_with_the_eigenvalues(n):
    from ferl_ctrl.rls import _positive_definite

    rng = np.random.default_rng(n)
    A = rng.standard_normal((200, n, n))
    spd = np.einsum("kij,klj->kil", A, A) + 0.1 * np.eye(n)
    shift = rng.uniform(-3.0, 3.0, 200)               # about half become indefinite
    P = spd - shift[:, None, None] * np.eye(n)
    eig = np.linalg.eigvalsh(P).min(axis=1)
    sel = np.abs(eig) > 1e-6                           # away from the rounding border
    np.testing.assert_array_equal(_positive_definite(P[sel]), eig[sel] > 0)
    assert 0 < np.sum(eig[sel] > 0) < sel.sum()


def test_overflow_refused_with_five_parameters():
    """n > 3: the Cholesky path of the guard."""
    rng = np.random.default_rng(8)
    truth = np.arange(1.0, 6.0)
    batch = fc.BatchRLS(5, n_batch=2, forgetting=1.0, P0=1e8)
    ref = fc.RLS(5, forgetting=1.0, P0=1e8)
    for k in range(30):
        phi = rng.standard_normal((2, 5))
        y = phi @ truth
        if k == 3:
            phi[0] = 1e200
        batch.update(phi, y)
        ref.update(phi[1], y[1])
    np.testing.assert_array_equal(batch.n_skipped, [1, 0])
    np.testing.assert_array_equal(batch.theta[1], ref.theta)
    np.testing.assert_allclose(batch.theta, np.tile(truth, (2, 1)), atol=1e-6)

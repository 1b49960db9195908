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
    est = fc.ModelEstimator(pendulum, params0={"l": 6.0, "m": 2.5}, regression=regression,
                            **options)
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


@pytest.mark.parametrize("regression", ["difference", "integral"])
def test_noise_free_rest_then_steps_keeps_P_positive_definite(regression):
    errors, checks, bound, est = _rest_then_steps(regression)
    assert checks["nonfinite"] == 0
    assert checks["min_eig"] > 0.0, checks
    assert checks["asym"] == 0.0
    assert checks["max_trace"] <= bound, (checks, bound)
    # every step caught and re-converged (before the fix: 67 % error after the third step)
    assert est.rls.n_alarms[0] >= 4
    assert errors.max() < 1e-4, errors

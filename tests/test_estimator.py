"""Tests of ferl_ctrl.estimator (RLS with forgetting) and the pendulum regressors.

Oracles: the batch (weighted, regularised) least-squares closed form, filterpy's
KalmanFilter, the paper's recursion written out in the test, and the pendulum's
own dynamics.  Fixed seeds throughout.
"""

import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

TRUTH = {"l": 7.0, "m": 2.0}
NOISE = [3.3e-5, 1e-3]          # 16-bit class encoder: sigma_theta (rad), sigma_omega (rad/s)


# ----------------------------------------------------------------- helpers
def paper_rls(theta, P, phi, y, lam):
    """The paper's recursion (eq. rls and the two that follow), written out."""
    L = P @ phi / (lam + phi @ P @ phi)
    theta = theta + L * (y - phi @ theta)
    P = (P - np.outer(P @ phi, phi @ P) / (lam + phi @ P @ phi)) / lam
    return theta, P


def regression_data(n=200, seed=0, noise=0.0):
    rng = np.random.default_rng(seed)
    phi = rng.standard_normal((n, 3))
    truth = np.array([1.5, -0.7, 0.2])
    return phi, phi @ truth + noise * rng.standard_normal(n), truth


class Excite:
    """Exciting test controller (labelled: not a paper controller).

    Energy pumping u = +-u_max * a_k * sign(omega) with a pseudo-random
    amplitude a_k in {0.5, 1} (persistent excitation), energy-based stop, PD
    catch near the top.  Uses whatever psi it is given (estimates in the loop).
    """

    def __init__(self, u_max=50.0, seed=1):
        self.u_max, self.seed = u_max, seed

    def reset(self, x0, psi0=None):
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, x, psi):
        a = 1.0 if self.rng.random() < 0.5 else 0.5
        th, om = x[:, 0], x[:, 1]
        l, m = psi[:, 0], psi[:, 1]
        energy = 0.5 * m * l**2 * om**2 + m * 9.81 * l * (np.cos(th) - 1.0)
        u = a * self.u_max * np.where(om >= 0, 1.0, -1.0) * (energy < 0)
        u = np.where(np.abs(th) < 0.6, -m * l**2 * ((9.81 / l + 4) * th + 4 * om), u)
        return np.clip(u, -self.u_max, self.u_max)[:, None]


def scenario(change_detection, n=4, noise=NOISE, seed=0, T=10.0, controller=None, **kw):
    """The paper's Fig. 'parameters': m 2 -> 3 kg at 2 s, l 7 -> 8 m at 4 s."""
    est = fc.ModelEstimator(pendulum.RLS_MODEL, n_batch=n, params0={"l": 6.0, "m": 2.5},
                            change_detection=change_detection, **kw)
    ctrl = controller or fc.EnergySwingUp(u_max=50.0)      # scheduled on the estimates
    loop = fc.EstimatorInTheLoop(ctrl, est, u_max=50.0)
    res = fc.rollout(pendulum.plant(u_max=50.0), loop, TRUTH, np.tile([np.pi, 0.0], (n, 1)),
                     int(round(T / 0.05)), schedule={"m": [(2.0, 3.0)], "l": [(4.0, 8.0)]},
                     noise_std=noise, seed=seed)
    return res, res.extra["estimates"], res.extra["alarm"].sum(axis=1)


def times_to_tol(res, hist, steps_at=(2.0, 4.0), tol=0.02):
    """Per step and plant: time after the step until both errors stay < tol."""
    t, truth = res.time[:-1], res.params[:, :-1]
    err = np.max(np.abs(hist / truth - 1.0), axis=-1)
    edges = list(steps_at) + [t[-1] + 1.0]
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (t >= a - 1e-9) & (t < b)
        row = []
        for e in err[:, sel]:
            bad = np.flatnonzero(e >= tol)
            row.append(0.0 if bad.size == 0 else
                       np.inf if bad[-1] == e.size - 1 else t[sel][bad[-1] + 1] - a)
        out.append(np.array(row))
    return out


# ----------------------------------------------------------------- the recursion
def test_noise_free_converges_with_forgetting():
    phi, y, truth = regression_data()
    rls = fc.RLS(3, forgetting=0.998, P0=1e10)
    for p, v in zip(phi, y):
        rls.update(p, v)
    np.testing.assert_allclose(rls.theta, truth, atol=1e-8)


@pytest.mark.parametrize("lam", [1.0, 0.95])
def test_equals_weighted_batch_least_squares(lam):
    phi, y, _ = regression_data(n=60, seed=3, noise=0.1)
    theta0, P0 = np.array([0.3, 0.1, -0.2]), np.diag([10.0, 5.0, 20.0])
    rls = fc.RLS(3, forgetting=lam, theta0=theta0, P0=P0)
    for p, v in zip(phi, y):
        rls.update(p, v)
    k = len(y)
    w = lam ** (k - 1 - np.arange(k))
    A = lam**k * np.linalg.inv(P0) + (phi * w[:, None]).T @ phi
    b = lam**k * np.linalg.inv(P0) @ theta0 + (phi * w[:, None]).T @ y
    np.testing.assert_allclose(rls.theta, np.linalg.solve(A, b), atol=1e-8)
    np.testing.assert_allclose(rls.P, np.linalg.inv(A), rtol=1e-8, atol=1e-12)


def test_lambda_one_is_ordinary_least_squares():
    phi, y, _ = regression_data(n=80, seed=4, noise=0.3)
    rls = fc.RLS(3, forgetting=1.0, P0=1e10)
    for p, v in zip(phi, y):
        rls.update(p, v)
    np.testing.assert_allclose(rls.theta, np.linalg.lstsq(phi, y, rcond=None)[0], atol=1e-8)


def test_defaults_are_exactly_the_paper_recursion():
    phi, y, _ = regression_data(n=300, seed=5, noise=0.05)
    rls = fc.RLS(3, forgetting=0.998, theta0=np.zeros(3), P0=100.0)
    theta, P = np.zeros(3), 100.0 * np.eye(3)
    for p, v in zip(phi, y):
        rls.update(p, v)
        theta, P = paper_rls(theta, P, p, v, 0.998)
        np.testing.assert_allclose(rls.theta, theta, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rls.P, P, rtol=1e-10, atol=1e-14)
    assert rls.n_dead == rls.n_skipped == rls.n_alarms == 0


def test_matches_filterpy_kalman_filter_step_for_step():
    from filterpy.kalman import KalmanFilter

    lam = 0.998
    phi, y, _ = regression_data(n=400, seed=6, noise=0.2)
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.x = np.zeros((3, 1))
    kf.P = 50.0 * np.eye(3)
    kf.F, kf.Q, kf.R = np.eye(3), np.zeros((3, 3)), np.eye(1)
    kf.alpha = 1.0 / np.sqrt(lam)
    rls = fc.RLS(3, forgetting=lam, P0=50.0)
    for p, v in zip(phi, y):
        kf.H = p.reshape(1, 3)
        kf.predict()
        kf.update(np.array([[v]]))
        rls.update(p, v)
        np.testing.assert_allclose(rls.theta, kf.x[:, 0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(rls.P, kf.P, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("cd", [False, True])
def test_batch_equals_independent_estimators(cd):
    rng = np.random.default_rng(7)
    n_b, n_s = 5, 150
    truth = rng.standard_normal((n_b, 2))
    phi = rng.standard_normal((n_s, n_b, 2))
    y = np.einsum("kni,ni->kn", phi, truth) + 0.05 * rng.standard_normal((n_s, n_b))
    y[40:, 2] += 3.0                           # a change in one plant only
    phi[10, 1] = np.nan                        # a bad sample in another
    batch = fc.BatchRLS(2, n_b, forgetting=0.99, P0=10.0, change_detection=cd)
    single = [fc.RLS(2, forgetting=0.99, P0=10.0, change_detection=cd) for _ in range(n_b)]
    for k in range(n_s):
        batch.update(phi[k], y[k])
        for i, r in enumerate(single):
            r.update(phi[k, i], y[k, i])
    np.testing.assert_allclose(batch.theta, [r.theta for r in single], atol=1e-12)
    np.testing.assert_allclose(batch.P, [r.P for r in single], atol=1e-12)
    assert batch.n_skipped.tolist() == [r.n_skipped for r in single] == [0, 1, 0, 0, 0]
    assert batch.n_alarms.tolist() == [r.n_alarms for r in single]
    if cd:
        assert batch.n_alarms[2] >= 1


def test_batch_has_no_python_loop_over_plants():
    rls = fc.BatchRLS(2, 1600, P0=10.0, change_detection=True)
    rng = np.random.default_rng(8)
    import time

    t0 = time.perf_counter()
    for _ in range(50):
        rls.update(rng.standard_normal((1600, 2)), rng.standard_normal(1600))
    assert (time.perf_counter() - t0) / 50 < 0.05   # ~1 ms per step for 1600 plants


# ----------------------------------------------------------------- safeguards
def test_nan_sample_is_skipped_counted_and_held():
    rls = fc.RLS(2, P0=100.0, change_detection=True)
    rls.update([1.0, 0.5], 2.0)
    before_theta, before_P = rls.theta, rls.P
    for phi, y in [([np.nan, 1.0], 1.0), ([1.0, 1.0], np.inf), ([np.inf, 0.0], np.nan)]:
        out = rls.update(phi, y)
        np.testing.assert_array_equal(out, before_theta)
        np.testing.assert_array_equal(rls.P, before_P)
    assert rls.n_skipped == 3 and np.all(np.isfinite(rls.theta))


def test_nan_measurement_in_the_model_estimator_and_block():
    plant = pendulum.plant()
    est = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    x = np.array([[2.0, 0.0]])
    est.reset(x)
    for k in range(40):
        u = np.array([[40.0 * (-1) ** (k // 7)]])
        x = plant.step(x, u, TRUTH)
        meas = np.array([[np.nan, x[0, 1]]]) if k == 20 else x
        out = est.update(meas, u)
        assert np.all(np.isfinite(out))
    assert est.rls.n_skipped[0] == 2       # the NaN sample and the difference after it
    np.testing.assert_allclose(out[0], [7.0, 2.0], rtol=1e-3)


def test_covariance_bound_without_excitation():
    rls = fc.RLS(2, forgetting=0.998, P0=1.0, trace_max=50.0, dead_zone=0.0)
    for _ in range(20000):                 # tiny, uninformative regressor: P would grow ~e^40
        rls.update([1e-6, 0.0], 0.0)
    assert np.trace(rls.P) <= 50.0 / 0.998 + 1e-9
    plain = fc.RLS(2, forgetting=0.998, P0=1.0, trace_max=np.inf)
    for _ in range(2000):
        plain.update([1e-6, 0.0], 0.0)
    assert np.trace(plain.P) > 50.0       # the safeguard is what keeps it bounded


def test_dead_zone_skips_uninformative_samples():
    rls = fc.RLS(2, forgetting=0.9, P0=1.0, dead_zone=[0.1, 0.1])
    P0 = rls.P
    for _ in range(100):
        rls.update([0.05, -0.02], 1.0)
    np.testing.assert_array_equal(rls.P, P0)
    assert rls.n_dead == 100
    rls.update([0.5, 0.0], 1.0)
    assert rls.n_dead == 100 and rls.theta[0] > 0


def test_bounds_project_the_estimate():
    rls = fc.RLS(1, P0=1e6, bounds=([0.0], [2.0]))
    rls.update([1.0], 5.0)
    assert rls.theta[0] == 2.0


@pytest.mark.parametrize("dead_zone", ["default", 0.0])
def test_long_rest_then_step_recovers(capsys, dead_zone):
    """60 s held at rest (no excitation), then a mass step with excitation."""
    plant = pendulum.plant()
    est = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 7.0, "m": 2.0}, P0=1e4,
                            dead_zone=dead_zone, trace_max=1e5)
    rng = np.random.default_rng(9)
    x = np.array([[np.pi, 0.0]])
    est.reset(x + rng.standard_normal((1, 2)) * NOISE)
    for _ in range(1200):                              # 60 s hanging at rest, u = 0
        meas = x + rng.standard_normal((1, 2)) * NOISE
        est.update(meas, np.zeros((1, 1)))
        assert np.all(np.isfinite(est.rls.state["P"]))
        assert np.trace(est.rls.state["P"][0]) <= est.rls.trace_max / est.rls.forgetting
    drift = np.abs(est.estimates()[0] / [7.0, 2.0] - 1).max()
    truth = {"l": 7.0, "m": 3.0}                       # step, then excite
    ctrl = Excite()
    ctrl.reset(x)
    errs = []
    for _ in range(200):
        u = ctrl(x, est.estimates())
        x = plant.step(x, u, truth)
        est.update(x + rng.standard_normal((1, 2)) * NOISE, u)
        errs.append(np.abs(est.estimates()[0] / [7.0, 3.0] - 1).max())
    errs = np.array(errs)
    bad = np.flatnonzero(errs >= 0.02)
    recovery = 0.05 * (bad[-1] + 1) if bad.size else 0.0
    with capsys.disabled():
        print(f"\n[rest 60 s, dead_zone={dead_zone}] drift at rest {drift:.2%}, dead-zone "
              f"skips {est.rls.n_dead[0]}, trace(P) {np.trace(est.rls.state['P'][0]):.3g}, "
              f"recovery to 2 % after the step: {recovery:.2f} s")
    # without the dead zone the sin(theta) regressor is pure encoder noise at rest and
    # the estimate drifts (errors in variables) to the clip bound; the dead zone holds it
    if dead_zone == "default":
        assert drift < 0.01 and est.rls.n_dead[0] == 1200
    assert recovery < 3.0


# ----------------------------------------------------------------- change detection
def test_no_false_alarms_on_stationary_noisy_data():
    rng = np.random.default_rng(10)
    rls = fc.BatchRLS(2, 20, forgetting=0.998, P0=100.0, change_detection=True)
    for _ in range(2000):
        phi = rng.standard_normal((20, 2))
        rls.update(phi, phi @ [1.0, -2.0] + 0.3 * rng.standard_normal(20))
    assert rls.n_alarms.sum() <= 2                 # 40 000 samples in all
    np.testing.assert_allclose(rls.noise_std, 0.3, rtol=0.15)


def test_change_detection_catches_every_step_of_a_regression():
    rng = np.random.default_rng(11)
    steps = {300: [2.0, -1.0], 600: [2.0, -0.5], 900: [1.5, -0.5]}
    truth = np.array([1.0, -1.0])
    plain = fc.RLS(2, forgetting=0.998, P0=100.0)
    cd = fc.RLS(2, forgetting=0.998, P0=100.0, change_detection=True)
    alarms, err_plain, err_cd = [], [], []
    for k in range(1200):
        truth = np.array(steps.get(k, truth))
        phi = rng.standard_normal(2)
        y = phi @ truth + 0.05 * rng.standard_normal()
        plain.update(phi, y)
        cd.update(phi, y)
        if cd.alarm:
            alarms.append(k)
        if k + 1 in (350, 650, 950):              # 50 samples after each step
            err_plain.append(np.abs(plain.theta - truth).max())
            err_cd.append(np.abs(cd.theta - truth).max())
    for k0 in steps:
        assert any(k0 <= a < k0 + 10 for a in alarms), (k0, alarms)
    assert len(alarms) == 3
    assert max(err_cd) < 0.05 < min(err_plain)


def test_change_detection_options_are_validated():
    with pytest.raises(TypeError, match="unknown option"):
        fc.RLS(2, change_detection={"treshold": 3})
    with pytest.raises(ValueError, match="noise_memory"):
        fc.ChangeDetection(noise_memory=1.0)
    with pytest.raises(TypeError, match="change_detection must be"):
        fc.RLS(2, change_detection="yes")


# ----------------------------------------------------------------- pendulum regressors
def test_pendulum_parametrisation_round_trip():
    p = {"l": np.array([6.0, 8.0]), "m": np.array([0.5, 2.5])}
    th = pendulum.params_to_rls(p)
    np.testing.assert_allclose(th, [[1 / (0.5 * 36), 9.81 / 6], [1 / (2.5 * 64), 9.81 / 8]])
    back = pendulum.rls_to_params(th)
    np.testing.assert_allclose(back["l"], p["l"])
    np.testing.assert_allclose(back["m"], p["m"])
    with pytest.raises(ValueError, match="must be finite and > 0"):
        pendulum.rls_to_params([0.01, -1.0])
    clipped = pendulum.rls_to_params([[0.01, -1.0], [np.nan, 1.0]],
                                     bounds={"l": (3.0, 16.0), "m": (0.25, 5.0)})
    assert clipped["l"].tolist()[0] == 16.0 and np.all(np.isfinite(clipped["m"]))


@pytest.mark.parametrize("scheme, tol", [("average", 1e-6), ("midpoint", 5e-3), ("start", 0.2)])
def test_pendulum_regression_matches_the_dynamics(scheme, tol):
    plant = pendulum.plant()
    theta = pendulum.params_to_rls(TRUTH)
    rng = np.random.default_rng(12)
    x0 = np.c_[rng.uniform(-np.pi, np.pi, 500), rng.uniform(-3, 3, 500)]
    u = rng.uniform(-50, 50, (500, 1))
    x1 = plant.step(x0, u, TRUTH)
    phi, y = pendulum.rls_regression(x0, x1, u, 0.05, scheme=scheme)
    assert phi.shape == (500, 2) and y.shape == (500,)
    np.testing.assert_array_equal(phi[:, 0], u[:, 0])
    assert np.max(np.abs(phi @ theta - y)) < tol * 10.0   # |y| up to ~10 rad/s^2


def test_pendulum_regression_saturates_and_rejects_bad_shapes():
    phi, _ = pendulum.rls_regression([0.1, 0.0], [0.1, 0.0], 80.0, 0.05, u_max=50.0)
    assert phi[0] == 50.0
    with pytest.raises(ValueError, match="shape"):
        pendulum.rls_regression([0.1, 0.0, 1.0], [0.1, 0.0], 0.0, 0.05)
    with pytest.raises(ValueError, match="scheme"):
        pendulum.rls_regression([0.1, 0.0], [0.1, 0.0], 0.0, 0.05, scheme="euler")


# ----------------------------------------------------------------- python-control block
def test_block_signals_and_initial_state():
    est = fc.create_rls_estimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    assert est.input_labels == ["theta", "omega", "u"]
    assert est.output_labels == ["l_hat", "m_hat"]
    assert est.isdtime() and est.dt == 0.05
    assert "P[0,0]" in est.state_labels and "theta[0]" in est.state_labels
    y0 = est.output(0.0, est.x0(), [np.pi, 0.0, 0.0])
    np.testing.assert_allclose(y0, [6.0, 2.5])
    y1 = est.output(0.0, est.x0(params0={"l": 7.5, "m": 1.0}), [np.pi, 0.0, 0.0])
    np.testing.assert_allclose(y1, [7.5, 1.0])
    named = fc.create_rls_estimator(pendulum.RLS_MODEL, name="id", inputs=["th", "w", "tau"],
                                    outputs=["L", "M"],
                                    states=[f"s{i}" for i in range(est.nstates)])
    assert named.name == "id" and named.input_labels == ["th", "w", "tau"]
    assert named.output_labels == ["L", "M"] and named.state_labels[0] == "s0"
    with pytest.raises(ValueError, match="states must name"):
        fc.create_rls_estimator(pendulum.RLS_MODEL, states=["a"])


def test_block_in_interconnect_equals_the_recursion():
    """Plant + RLS block + ensemble block (scheduled on l_hat, m_hat), by name."""
    plant = pendulum.plant()
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=plant.default_space)
    ens = fc.FuzzyEnsemble([fc.LinearPolicy([[300.0, 150.0]]),
                            fc.LinearPolicy([[400.0, 200.0]])], part)
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="input")
    rls = fc.create_rls_estimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    loop = ct.interconnect([plant.to_iosys(varying=("l", "m")), rls, ctrl],
                           inplist=["l", "m"], outlist=["theta", "omega", "u", "l_hat", "m_hat"],
                           dt=0.05)
    T = np.arange(60) * 0.05
    U = np.vstack([np.full_like(T, 7.0), np.where(T < 1.0, 2.0, 3.0)])
    x0 = np.concatenate([[0.6, -0.5], rls.x0(), np.zeros(0)])
    resp = ct.input_output_response(loop, T, U, x0)
    theta, omega, u, l_hat, m_hat = resp.outputs
    ref = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    u_prev = np.zeros((1, 1))
    for k in range(len(T)):
        out = ref.update([[theta[k], omega[k]]], u_prev)
        u_prev = np.array([[u[k]]])
        np.testing.assert_allclose([l_hat[k], m_hat[k]], out[0], rtol=1e-9)


# ----------------------------------------------------------------- the paper's scenario
@pytest.mark.slow
def test_paper_scenario_change_detection_catches_every_step(capsys):
    """Fig. 'parameters' with 16-bit-class encoder noise: plain vs change detection.

    Controller: the energy swing-up oracle scheduled on the estimates (~20 s).
    """
    res_p, hist_p, _ = scenario(False, n=4, regression="difference")     # the paper's RLS
    res_c, hist_c, alarms_c = scenario(True, n=4)
    t_plain, t_cd = times_to_tol(res_p, hist_p), times_to_tol(res_c, hist_c)
    with capsys.disabled():
        for name, tt in (("plain RLS", t_plain), ("change detection", t_cd)):
            print(f"\n[scenario] {name}: time to 2 % after the m step "
                  f"{np.round(tt[0], 2).tolist()} s, after the l step "
                  f"{np.round(tt[1], 2).tolist()} s")
    assert np.all(alarms_c >= 2)                            # every step detected
    assert np.all(t_cd[0] <= 1.5) and np.all(t_cd[1] <= 2.5)   # measured ~1.0 / ~1.5 s
    assert np.all(np.isinf(t_plain[0])) and np.all(np.isinf(t_plain[1]))


def test_paper_scenario_noise_free_within_half_a_second():
    res, hist, alarms = scenario(True, n=1, noise=None, T=6.0)
    t1, t2 = times_to_tol(res, hist)
    assert t1[0] <= 0.5 and t2[0] <= 0.5                      # measured 0.15 / 0.15 s
    assert alarms[0] >= 2


def test_paper_scenario_with_a_persistently_exciting_controller(capsys):
    """Fast version of the scenario (the labelled Excite controller): plain vs CD."""
    res_p, hist_p, _ = scenario(False, n=4, controller=Excite(), regression="difference")
    res_c, hist_c, alarms_c = scenario(True, n=4, controller=Excite())
    t_plain, t_cd = times_to_tol(res_p, hist_p), times_to_tol(res_c, hist_c)
    with capsys.disabled():
        print(f"\n[scenario, Excite] CD: m step {np.round(t_cd[0], 2).tolist()} s, l step "
              f"{np.round(t_cd[1], 2).tolist()} s; plain: {t_plain[0].tolist()}, "
              f"{t_plain[1].tolist()}")
    assert np.all(alarms_c >= 2)
    assert np.all(t_cd[0] <= 1.5) and np.all(t_cd[1] <= 2.0)
    assert np.all(np.isinf(t_plain[0])) and np.all(np.isinf(t_plain[1]))


def test_time_to_tolerance_matches_the_local_oracle():
    from ferl_ctrl.metrics import time_to_tolerance

    res, hist, _ = scenario(True, n=2, controller=Excite())
    mine = np.stack(times_to_tol(res, hist), axis=1)
    np.testing.assert_array_equal(
        time_to_tolerance(res.time[:-1], hist, res.params[:, :-1], (2.0, 4.0)), mine)


def test_difference_form_is_available_and_detects_steps():
    res, hist, est = scenario(True, n=1, noise=None, regression="difference", T=6.0)
    t1, t2 = times_to_tol(res, hist)
    assert t1[0] <= 0.5 and t2[0] <= 0.5


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize("lam", [0.0, -0.5, 1.0001, np.nan, True])
def test_forgetting_out_of_range(lam):
    with pytest.raises(ValueError, match=r"forgetting must be in \(0, 1\]"):
        fc.RLS(2, forgetting=lam)


@pytest.mark.parametrize("P0, match", [
    ([[1.0, 2.0], [0.0, 1.0]], "symmetric"),
    ([[1.0, 2.0], [2.0, 1.0]], "positive definite"),
    (-1.0, "positive definite"),
    (np.eye(3), "shape"),
    ([[np.nan, 0], [0, 1]], "finite"),
])
def test_P0_must_be_symmetric_positive_definite(P0, match):
    with pytest.raises(ValueError, match=match):
        fc.RLS(2, P0=P0)


def test_wrong_shapes_and_keywords():
    rls = fc.RLS(2)
    with pytest.raises(ValueError, match=r"phi must have shape \(2,\)"):
        rls.update([1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match="y must be a scalar"):
        rls.update([1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="theta0"):
        fc.RLS(2, theta0=[1.0, 2.0, 3.0])
    batch = fc.BatchRLS(2, 3)
    with pytest.raises(ValueError, match=r"\(3, 2\)"):
        batch.update(np.ones((2, 2)), np.ones(2))
    with pytest.raises(TypeError, match="unknown keyword"):
        fc.RLS(2, forgeting=0.99)
    with pytest.raises(TypeError, match="params_to_rls"):
        fc.create_rls_estimator(object())
    with pytest.raises(ValueError, match="regression"):
        fc.ModelEstimator(pendulum.RLS_MODEL, regression="euler")


# ---------------------------------------------------------------- double-summed regression
def test_double_sum_regression_is_exact_on_noise_free_data():
    """phi . [psi', c1, c0] = y to 1e-9 when every sample obeys both equations."""
    from ferl_ctrl.summed_regression import double_sum_step

    rng = np.random.default_rng(3)
    N, dt = 4, 0.05
    psi = np.array([0.01, 1.4])
    omega = rng.standard_normal(N)
    rate_a = omega + 0.01 * rng.standard_normal(N)       # anchor rate measured with error
    c1 = (omega - rate_a) / dt
    sums = {"Phi": np.zeros((N, 2)), "Phi2": np.zeros((N, 2)), "Q": np.zeros(N),
            "K": np.zeros(N), "rate_a": rate_a}
    worst = 0.0
    for _ in range(300):
        phi = np.column_stack([50 * rng.uniform(-1, 1, N), rng.uniform(-1, 1, N)])
        phi_w = np.column_stack([0.5 * phi[:, 0], rng.uniform(-0.5, 0.5, N)])
        dq = dt * omega + dt**2 * phi_w @ psi
        omega = omega + dt * phi @ psi
        step = double_sum_step(sums, phi, phi_w, dq, dt)
        sums = step["sums"]
        pred = step["phi"] @ np.r_[psi, 0.0, 0.0] + step["phi"][:, 2] * c1
        worst = max(worst, np.max(np.abs(pred - step["y"]) / np.maximum(1, np.abs(step["y"]))))
    assert worst < 1e-9


def test_angle_regression_matches_the_plant():
    """Both per-sample equations of pendulum.rls_angle_regression hold on a swing."""
    plant = pendulum.plant(u_max=50.0)
    truth = {"l": 7.0, "m": 2.0}
    psi = pendulum.params_to_rls(truth)
    x = np.array([[np.pi - 0.1, 0.0]])
    rate_err, angle_err = 0.0, 0.0
    for k in range(200):
        u = np.array([[50.0 * np.sign(np.sin(0.3 * k) + 1e-9)]])
        x1 = plant.step(x, u, truth)
        phi, y, phi_w, dq, w0 = pendulum.rls_angle_regression(x, x1, u, 0.05)
        rate_err = max(rate_err, abs(float(phi[0] @ psi - y[0])))
        angle_err = max(angle_err, abs(float(dq[0] / 0.05**2 - w0[0] / 0.05 - phi_w[0] @ psi)))
        x = x1
    assert rate_err < 1e-5 and angle_err < 1e-5


def test_double_regression_tracks_steps_noise_free():
    est = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5}, regression="double")
    loop = fc.EstimatorInTheLoop(fc.EnergySwingUp(u_max=50.0), est, u_max=50.0)
    res = fc.rollout(pendulum.plant(u_max=50.0), loop, {"l": 7.0, "m": 2.0}, [np.pi, 0.0], 200,
                     schedule={"m": [(2.0, 3.0)], "l": [(4.0, 8.0)]})
    tt = fc.metrics.time_to_tolerance(res.time[:-1], res.extra["estimates"],
                                        res.params[:, :-1], (2.0, 4.0))
    assert np.all(tt[0] <= 1.0)
    np.testing.assert_allclose(res.extra["estimates"][0, -1], [8.0, 3.0], rtol=1e-4)
    assert est.state["theta"].shape == (1, 4)


def test_double_regression_needs_the_angle_hook():
    no_hook = fc.RLSModel("no-hook", pendulum.params_to_rls, pendulum.rls_regression,
                          pendulum.rls_to_params, default_space=pendulum.default_space)
    with pytest.raises(fc.FerlArgument, match="rls_angle_regression"):
        fc.ModelEstimator(no_hook, regression="double")


def test_rls_model_is_the_explicit_hook_object():
    """Only an RLSModel is a model (a module is refused, naming its RLS_MODEL); a bad hook
    is a typed error."""
    import ferl_ctrl as fc
    from ferl_ctrl.models import pendulum

    for make in (fc.ModelEstimator, fc.create_rls_estimator):
        with pytest.raises(fc.FerlArgument, match=r"RLSModel.*pass .*pendulum\.RLS_MODEL"):
            make(pendulum)
    est = fc.ModelEstimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    assert est.model is pendulum.RLS_MODEL and est.model.dead_zone == pendulum.RLS_DEAD_ZONE
    with pytest.raises(fc.FerlArgument, match="rls_regression must be callable"):
        fc.RLSModel("bad", pendulum.params_to_rls, 3, pendulum.rls_to_params)
    bare = fc.RLSModel("bare", pendulum.params_to_rls, pendulum.rls_regression,
                       pendulum.rls_to_params)
    with pytest.raises(fc.FerlArgument, match="no default_space"):
        fc.ModelEstimator(bare)
    with pytest.raises(fc.FerlArgument, match="rls_angle_regression"):
        fc.ModelEstimator(bare, params0={"l": 7.0, "m": 1.0}, regression="double")


# ---------------------------------------------------------------- change isolation
class _Recording(fc.ModelEstimator):
    """A ModelEstimator that keeps a copy of its state after every update."""

    def reset(self, x0=None, theta0=None):
        super().reset(x0, theta0)
        self.log = []

    def update(self, x, u_prev):
        out = super().update(x, u_prev)
        self.log.append({k: np.array(v, copy=True) for k, v in self.state.items()})
        return out


def _isolation_run(n=2, noise=NOISE, seed=7, T=6.0, cls=_Recording, **kw):
    """The estimation scenario (m 2 -> 3 kg at 2 s, l 7 -> 8 m at 4 s), recorded.

    The loop changes no estimator: a ``_Recording`` estimator replays the measurements
    and controls of the run afterwards (its estimates are checked against the loop's)."""
    kw = {"regression": "double", "change_isolation": True, **kw}
    est = cls(pendulum.RLS_MODEL, n_batch=n, params0={"l": 6.0, "m": 2.5}, **kw)
    loop = fc.EstimatorInTheLoop(fc.EnergySwingUp(u_max=50.0), est, u_max=50.0)
    res = fc.rollout(pendulum.plant(u_max=50.0), loop, TRUTH, np.tile([np.pi, 0.0], (n, 1)),
                     int(round(T / 0.05)), schedule={"m": [(2.0, 3.0)], "l": [(4.0, 8.0)]},
                     noise_std=noise, seed=seed)
    if cls is _Recording:
        meas = res.states if res.measurements is None else res.measurements
        est.reset()
        u_prev = np.zeros((n, 1))
        for k in range(res.actions.shape[1]):
            np.testing.assert_array_equal(est.update(meas[:, k], u_prev),
                                          res.extra["estimates"][:, k])
            u_prev = res.actions[:, k]
    return res, loop, est


def test_isolation_statistic_is_the_minimum_over_a_grid():
    """q_j and the reported psi' against a brute-force minimum on a fine grid of ln p_j."""
    _res, _loop, est = _isolation_run(n=1)
    log = est.log
    alarms = [k for k, st in enumerate(log) if st["alarm"][0] > 0]
    assert len(alarms) >= 2
    lo, hi = np.log([3.0, 0.25]), np.log([16.0, 5.0])        # default param_bounds
    floor = est.rls.detector.noise_floor ** 2
    checked = 0
    for k in [a + i for a in alarms[:2] for i in (0, 1, 3, 6, 10)]:
        st = log[k]
        theta, S = st["theta"][0, :2], st["P"][0, :2, :2]
        W = np.linalg.inv(S)
        sigma2 = max(st["sigma2"][0], floor)
        base = np.exp(st["iso_base"][0])
        q_grid, psi_grid = [], []
        for j, name in enumerate(("l", "m")):
            u = np.linspace(lo[j], hi[j], 400001)
            p = {"l": np.full(u.size, base[0]), "m": np.full(u.size, base[1])}
            p[name] = np.exp(u)
            r = pendulum.params_to_rls(p) - theta
            f = np.einsum("ki,ij,kj->k", r, W, r) / sigma2
            i = int(np.argmin(f))
            q_grid.append(f[i])
            psi_grid.append(r[i] + theta)
        q = st["iso_q"][0]
        for j in range(2):       # Gauss-Newton (3 warm-started steps) reaches the minimum
            assert abs(q[j] - q_grid[j]) <= 1e-5 * max(1.0, q_grid[j])
        j = int(np.argmin(q_grid))
        if q_grid[j] <= est.isolation_threshold:
            assert st["iso_selected"][0] == j + 1
            np.testing.assert_allclose(st["psi_sel"][0], psi_grid[j], rtol=1e-3)
        else:
            assert st["iso_selected"][0] == 0
            np.testing.assert_array_equal(st["psi_sel"][0], theta)
        checked += 1
    assert checked == 10


def test_isolation_starts_from_the_estimate_before_the_change():
    """The fork's base is the reported estimate at the CUSUM's last zero before the alarm."""
    _res, _loop, est = _isolation_run(n=2)
    log = est.log
    for row in range(2):
        alarms = [k for k, st in enumerate(log) if st["alarm"][row] > 0]
        assert len(alarms) >= 2
        for a in alarms:
            # last state (before the alarm sample) whose CUSUM statistics were both zero
            calm = max(k for k in range(a) if log[k]["g_pos"][row] <= 0
                       and log[k]["g_neg"][row] <= 0)
            p = pendulum.rls_to_params(log[calm]["psi_sel"][row], bounds=est.param_bounds)
            np.testing.assert_allclose(np.exp(log[a]["iso_base"][row]), [p["l"], p["m"]],
                                       rtol=1e-12)


def test_isolation_leaves_the_recursion_unchanged():
    """Same RLS state with and without isolation; it only changes what is reported."""
    r1, _loop1, plain = _isolation_run(n=2, change_isolation=False, seed=3, T=3.0)
    r2, _loop2, iso = _isolation_run(n=2, change_isolation=True, seed=3, T=3.0)
    first = min(k for k, st in enumerate(iso.log) if np.any(st["alarm"] > 0))
    # the loops see the same data until the first alarm (the controller uses the estimates)
    np.testing.assert_array_equal(r1.extra["estimates"][:, :first],
                                  r2.extra["estimates"][:, :first])
    for key in ("theta", "P", "g_pos", "g_neg", "sigma2"):
        np.testing.assert_array_equal(plain.log[first][key], iso.log[first][key])


def test_isolation_noise_free_reports_the_truth_of_the_changed_parameter():
    """Noise-free, only m steps: hypothesis "m" is accepted and gives m = 3 kg, l = 7 m."""
    res, _loop, est = _isolation_run(n=1, noise=None, T=3.5)
    k = int(round(2.6 / 0.05))                               # 0.6 s after the m step
    assert est.log[k]["iso_selected"][0] == 2                # hypothesis j = 1: the mass
    np.testing.assert_allclose(res.extra["estimates"][0, k], [7.0, 3.0], rtol=1e-5)


def test_isolation_settles_faster_than_the_plain_double_form():
    """16-bit noise, fixed seed: both steps within 2 % well inside 1 s (goal of issue 11)."""
    from ferl_ctrl.metrics import time_to_tolerance

    out = {}
    for iso in (False, True):
        res, loop, _est = _isolation_run(n=4, seed=11, T=8.0, cls=fc.ModelEstimator,
                                         change_isolation=iso)
        out[iso] = time_to_tolerance(res.time[:-1], res.extra["estimates"],
                                     res.params[:, :-1], (2.0, 4.0))
    assert np.all(out[True] <= 0.9)          # measured 0.4-0.7 s (m), 0.3-0.65 s (l)
    # without isolation 0.95-1.15 s and 0.7-0.95 s
    assert np.median(out[True][:, 0]) < np.median(out[False][:, 0]) - 0.2


@pytest.mark.parametrize("regression", ["integral", "double"])
def test_block_with_isolation_equals_the_recursion(regression):
    """The python-control block carries the isolation state: same estimates as the class."""
    plant = pendulum.plant(u_max=50.0)
    kw = {"params0": {"l": 6.0, "m": 2.5}, "regression": regression, "change_isolation": True}
    rls = fc.create_rls_estimator(pendulum.RLS_MODEL, **kw)
    loop = ct.interconnect([plant.to_iosys(varying=("l", "m")), rls],
                           inplist=["u", "l", "m"], outlist=["theta", "omega", "l_hat", "m_hat"],
                           dt=0.05)
    T = np.arange(80) * 0.05
    u = 50.0 * np.sign(np.sin(1.3 * T) + 1e-9)
    U = np.vstack([u, np.full_like(T, 7.0), np.where(T < 2.0, 2.0, 3.0)])
    resp = ct.input_output_response(loop, T, U, np.concatenate([[np.pi - 0.3, 0.0], rls.x0()]))
    theta, omega, l_hat, m_hat = resp.outputs
    ref = fc.ModelEstimator(pendulum.RLS_MODEL, **kw)
    u_prev = np.zeros((1, 1))
    for k in range(len(T)):
        out = ref.update([[theta[k], omega[k]]], u_prev)
        u_prev = np.array([[u[k]]])
        np.testing.assert_allclose([l_hat[k], m_hat[k]], out[0], rtol=1e-9)
    assert ref.state["iso_on"][0] == 1.0                     # an alarm forked the hypotheses


def test_isolation_options_are_validated():
    with pytest.raises(fc.FerlArgument, match="change_isolation must be True, False or 'auto'"):
        fc.ModelEstimator(pendulum.RLS_MODEL, change_isolation="yes")
    with pytest.raises(fc.FerlArgument, match="needs change_detection"):
        fc.ModelEstimator(pendulum.RLS_MODEL, change_isolation=True, change_detection=False)
    with pytest.raises(fc.FerlArgument, match="needs param_bounds"):
        fc.ModelEstimator(pendulum.RLS_MODEL, change_isolation=True, param_bounds=None)
    with pytest.raises(fc.FerlValueError, match="isolation_threshold"):
        fc.ModelEstimator(pendulum.RLS_MODEL, change_isolation=True, isolation_threshold=-1.0)


def test_default_is_the_form_chosen_on_the_validation_scenarios():
    """regression and change_isolation default to "auto": double + isolation for the
    pendulum (docs/results/rls-default/choice.json), integral without isolation where
    the model lacks the hooks or the bounds."""
    import json
    from pathlib import Path

    est = fc.ModelEstimator(pendulum.RLS_MODEL)
    assert est.regression == "double" and est.change_isolation is True
    assert fc.ModelEstimator(pendulum.RLS_MODEL, param_bounds=None).change_isolation is False
    assert fc.ModelEstimator(pendulum.RLS_MODEL, change_detection=False).change_isolation is False
    choice = json.loads((Path(__file__).resolve().parents[1] / "docs" / "results"
                         / "rls-default" / "choice.json").read_text())
    assert choice["chosen"] == "change detection, double, isolation"
    assert choice["split"] == "validation seeds only"
    opts = dict(choice["config"]["estimators"])[choice["chosen"]]
    assert opts == {"regression": "double", "change_isolation": True}


def test_rls_block_takes_its_sample_time_and_names_from_a_plant():
    """create_rls_estimator(RLS_MODEL, plant=...) reads dt, signal names, controls and u_max
    from the plant; it equals the block built with them spelled out."""
    import control as ct

    plant = pendulum.plant(u_max=40.0, dt=0.025)
    est = fc.create_rls_estimator(pendulum.RLS_MODEL, plant=plant,
                                  params0={"l": 6.0, "m": 2.5})
    assert est.dt == 0.025 and est.input_labels == ["theta", "omega", "u"]
    assert est.controller.estimator.u_max == 40.0
    ref = fc.create_rls_estimator(pendulum.RLS_MODEL, dt=0.025, u_max=40.0,
                                  params0={"l": 6.0, "m": 2.5})
    T = np.arange(41) * 0.025
    U = np.vstack([np.sin(T), np.cos(T), 40.0 * np.sign(np.sin(3 * T))])
    a = ct.input_output_response(est, T, U, est.x0())
    b = ct.input_output_response(ref, T, U, ref.x0())
    np.testing.assert_array_equal(a.outputs, b.outputs)
    with pytest.raises(fc.FerlArgument):
        fc.create_rls_estimator(pendulum.RLS_MODEL, plant="pendulum")

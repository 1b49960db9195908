"""Metrics: swing-up success, failure maps, windowed RMSE, statistics."""

import numpy as np
import pytest
from scipy import stats

import ferl_ctrl as fc
from ferl_ctrl import metrics
from ferl_ctrl.models import pendulum

DT, T = 0.05, 400


def _traj(n=1, value=0.0):
    return np.full((n, T + 1), value)


def test_success_held_fell_and_nan():
    th = _traj(5, 0.02)
    th[1, -1] = 0.2                 # fell at the last step
    th[2, 350] = np.nan             # NaN in the window: failure
    th[3, :300] = np.pi             # hanging until 15 s exactly, then up: success
    th[4, :301] = np.pi             # still down at t = 15 s: failure
    assert metrics.swingup_success(th, dt=DT).tolist() == [True, False, False, True, False]


def test_success_window_edges_and_wrapping():
    th = _traj(2, 2 * np.pi + 0.05)          # wrapped angle near upright
    th[1, :] = -np.pi + 0.01                  # near hanging
    assert metrics.swingup_success(th, dt=DT).tolist() == [True, False]
    # the tolerance is inclusive
    assert metrics.swingup_success(_traj(1, 0.1), dt=DT, tol=0.1)[0]
    # shorter hold window
    th = _traj(1, 0.0)
    th[0, 350] = 1.0                          # t = 17.5 s
    assert not metrics.swingup_success(th, dt=DT, hold=5.0)[0]
    assert metrics.swingup_success(th, dt=DT, hold=2.0)[0]


def test_swingup_time():
    th = _traj(3, 0.0)
    th[0, :200] = np.pi            # up from sample 200 on: t = 10 s
    th[1, -1] = np.nan             # NaN at the end: never captured
    th[2, 123] = 0.2
    t = metrics.swingup_time(th, dt=DT)
    assert t[0] == pytest.approx(10.0) and np.isinf(t[1]) and t[2] == pytest.approx(6.2)
    assert metrics.swingup_time(_traj(1), dt=DT)[0] == 0.0


def test_benchmark_criterion():
    th = _traj(3, np.pi / 4)
    th[1, -50] = 1.1                          # > pi/3 inside the last 100 steps
    th[2, -101] = 1.1                         # just before the window
    assert metrics.swingup_success(th, criterion="benchmark").tolist() == [True, False, True]
    assert not metrics.swingup_success(th, dt=DT).any()


def test_success_from_rollout_result():
    plant = pendulum.plant()
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), [[6.0, 0.5], [7.0, 1.0]],
                     [[np.pi, 0.0], [0.0, 0.0]], steps=T)
    ok = metrics.swingup_success(res)
    assert ok.tolist() == [True, True]
    res_zero = fc.rollout(plant, lambda x, p: np.zeros((len(x), 1)), [[6.0, 0.5]],
                          [[np.pi, 0.0]], steps=T)
    assert not metrics.swingup_success(res_zero)[0]


def test_success_errors():
    with pytest.raises(fc.FerlArgument, match="dt"):
        metrics.swingup_success(_traj())
    with pytest.raises(fc.FerlValueError, match="window"):
        metrics.swingup_success(np.zeros((1, 10)), dt=DT)
    with pytest.raises(fc.FerlValueError, match="criterion"):
        metrics.swingup_success(_traj(), dt=DT, criterion="strict")
    with pytest.raises(fc.FerlArgument):
        metrics.swingup_success(_traj(), dt=DT, window=3)


def test_failure_rate_and_map():
    psi = pendulum.default_space().grid(4)
    success = np.ones(16, dtype=bool)
    success[[0, 5]] = False
    assert metrics.failure_rate(success) == pytest.approx(2 / 16)
    fm = metrics.failure_map(success, psi)
    assert fm["failed"].shape == (4, 4) and fm["failed"].sum() == 2
    for i in (0, 5):
        l, m = psi[i]
        assert fm["failed"][np.searchsorted(fm["m"], m), np.searchsorted(fm["l"], l)]
    with pytest.raises(fc.FerlDimension):
        metrics.failure_map(success, psi[:3])
    with pytest.raises(fc.FerlValueError):
        metrics.failure_rate([])


def test_rmse_windows_known_signal():
    dt = 0.02
    t = np.arange(0, 45.0 + dt / 2, dt)
    ref = np.c_[np.cos(t), np.sin(t), np.ones_like(t)]
    pos = ref.copy()
    pos[:, 0] += 0.1                                   # constant offset in x
    pos[:, 1] += 0.2 * np.sin(2 * np.pi * t / 1.5)     # sine of amplitude 0.2 in y
    pos[t >= 30, 2] += 0.3                              # z offset in the last window
    r = metrics.tracking_rmse(pos, ref, t, window=15.0)
    np.testing.assert_allclose(r["t0"], [0, 15, 30])
    np.testing.assert_allclose(r["x"], 0.1, rtol=1e-12)
    np.testing.assert_allclose(r["y"], 0.2 / np.sqrt(2), rtol=1e-3)   # full periods per window
    np.testing.assert_allclose(r["z"], [0, 0, 0.3], atol=1e-12)
    np.testing.assert_allclose(r["3d"], np.sqrt(r["x"] ** 2 + r["y"] ** 2 + r["z"] ** 2))
    # batched (N, T, 3) and a single window
    r2 = metrics.tracking_rmse(np.stack([pos, ref]), np.stack([ref, ref]), t, window=None)
    assert r2["x"].shape == (2, 1) and r2["x"][1, 0] == 0.0
    with pytest.raises(fc.FerlDimension):
        metrics.tracking_rmse(pos, ref[:-1], t)
    with pytest.raises(fc.FerlValueError, match="shorter than one window"):
        metrics.tracking_rmse(pos, ref, t, window=60.0)


def test_statistics_and_mann_whitney_match_scipy():
    rng = np.random.default_rng(0)
    a, b = rng.normal(0.10, 0.02, 12), rng.normal(0.15, 0.02, 12)
    s = metrics.summary_statistics(a)
    assert s["median"] == pytest.approx(np.median(a))
    assert s["q1"] == pytest.approx(np.percentile(a, 25))
    assert s["iqr"] == pytest.approx(np.percentile(a, 75) - np.percentile(a, 25))
    # NaN (a trial without the method) is left out, also from the count
    s_nan = metrics.summary_statistics(np.r_[a, np.nan])
    assert s_nan["n"] == 12 and s_nan["median"] == pytest.approx(np.median(a))
    both = metrics.summary_statistics(np.array([np.r_[a, np.nan], np.r_[b, 0.2]]), axis=1)
    assert both["n"].tolist() == [12, 13]
    with pytest.raises(fc.FerlValueError, match="not NaN"):
        metrics.summary_statistics([np.nan, np.nan])
    with pytest.raises(fc.FerlValueError, match="not NaN"):
        metrics.summary_statistics([[1.0, 2.0], [np.nan, np.nan]], axis=1)
    r = metrics.mann_whitney(a, b)
    ref = stats.mannwhitneyu(a, b, alternative="two-sided")
    assert r["statistic"] == ref.statistic and r["pvalue"] == pytest.approx(ref.pvalue)
    assert r["pvalue"] < 0.01
    # NaN are dropped
    r_nan = metrics.mann_whitney(np.r_[a, np.nan], b)
    assert r_nan["n_a"] == 12 and r_nan["pvalue"] == pytest.approx(ref.pvalue)
    with pytest.raises(fc.FerlValueError):
        metrics.mann_whitney([np.nan], b)


def test_final_offset_recomputes_success_at_every_tolerance():
    rng = np.random.default_rng(3)
    th = rng.uniform(-0.2, 0.2, (200, T + 1)) + rng.choice([0.0, 2 * np.pi], (200, 1))
    th[:5, 380] = np.nan                       # left the valid region
    th[5:8, 390] = np.inf
    th[8, :] = 0.05                            # exactly at a tolerance: inclusive
    off = metrics.final_offset(th, dt=DT)
    assert np.isinf(off[:8]).all() and off[8] == pytest.approx(0.05)
    for tol in (0.02, 0.05, 0.1, 0.15, 0.19):
        np.testing.assert_array_equal(metrics.success_within(off, tol),
                                      metrics.swingup_success(th, dt=DT, tol=tol))
    # the window is the success test's: round(hold / dt) + 1 samples
    th = _traj(1, 0.0)
    th[0, T - 100] = 0.3                       # t = 15 s, the first sample of the window
    assert metrics.final_offset(th, dt=DT)[0] == pytest.approx(0.3)
    assert metrics.final_offset(th, dt=DT, hold=4.95)[0] == 0.0
    # from a rollout result
    plant = pendulum.plant(u_max=50.0)
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), np.array([[7.0, 1.5]]),
                     np.array([[np.pi, 0.0]]), 400)
    np.testing.assert_array_equal(metrics.success_within(metrics.final_offset(res), 0.1),
                                  metrics.swingup_success(res))
    # JSON null (None) is a failure
    assert metrics.success_within([None, 0.01], 0.1).tolist() == [False, True]
    with pytest.raises(fc.FerlArgument, match="dt"):
        metrics.final_offset(_traj(1))
    with pytest.raises(fc.FerlValueError, match="tol"):
        metrics.success_within([0.1], tol=-1.0)

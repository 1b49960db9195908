"""Mechanisms of the random time-varying profiles and their statistics."""

import numpy as np
import pytest
from scipy.stats import norm

from ferl_ctrl.experiments import time_varying as tv
from ferl_ctrl.models import pendulum


def test_profiles_are_seeded_and_inside_the_space():
    a = tv.draw_profiles(300, seed=5)
    b = tv.draw_profiles(300, seed=5)
    c = tv.draw_profiles(300, seed=6)
    for key in ("start", "end", "t0", "duration"):
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.allclose(a["start"], c["start"])
    space = pendulum.default_space()
    lo, hi = np.asarray(space.low), np.asarray(space.high)
    sched = tv.ProfileSchedule(a)
    for t in np.linspace(0.0, 20.0, 401):
        p = sched(t)
        assert p.shape == (300, 2) and np.all(p >= lo) and np.all(p <= hi)
    assert np.all((a["t0"] >= 0.0) & (a["t0"] <= 8.0))
    ramps = a["duration"] > 0
    assert 0.3 < ramps.mean() < 0.7
    assert np.all((a["duration"][ramps] >= 0.5) & (a["duration"][ramps] <= 4.0))


def test_schedule_changes_at_the_drawn_times():
    pr = tv.draw_profiles(200, seed=1)
    sched = tv.ProfileSchedule(pr)
    i, j = np.nonzero(pr["duration"] == 0)            # steps
    t0 = pr["t0"][i, j]
    for n in range(len(i)):
        before = sched(t0[n] - 1e-9)[i[n], j[n]]
        at = sched(t0[n])[i[n], j[n]]
        assert before == pr["start"][i[n], j[n]] and at == pr["end"][i[n], j[n]]
    i, j = np.nonzero(pr["duration"] > 0)             # ramps: halfway is the midpoint
    for n in range(len(i)):
        mid = pr["t0"][i[n], j[n]] + 0.5 * pr["duration"][i[n], j[n]]
        np.testing.assert_allclose(sched(mid)[i[n], j[n]],
                                   0.5 * (pr["start"][i[n], j[n]] + pr["end"][i[n], j[n]]),
                                   rtol=1e-12)
        assert sched(pr["t0"][i[n], j[n]] - 1e-9)[i[n], j[n]] == pr["start"][i[n], j[n]]


def test_wilson_interval_matches_its_closed_form():
    z = norm.ppf(0.975)
    n = 40
    assert tv.wilson_interval(0, n) == (0.0, pytest.approx(z * z / (n + z * z)))
    assert tv.wilson_interval(n, n) == (pytest.approx(n / (n + z * z)), 1.0)
    lo, hi = tv.wilson_interval(13, n)
    lo2, hi2 = tv.wilson_interval(n - 13, n)
    assert lo == pytest.approx(1 - hi2) and hi == pytest.approx(1 - lo2)
    # the interval is where the score statistic |p_hat - p| / sqrt(p (1-p) / n) equals z
    for p in (lo, hi):
        assert abs(13 / n - p) / np.sqrt(p * (1 - p) / n) == pytest.approx(z)


def test_mcnemar_exact_and_paired_bootstrap():
    a = np.array([1, 1, 1, 0, 1, 0], bool)
    b = np.array([0, 0, 0, 0, 1, 0], bool)
    m = tv.mcnemar_exact(a, b)
    assert (m["a_only"], m["b_only"]) == (3, 0) and m["p"] == pytest.approx(0.25)
    assert tv.mcnemar_exact(a, a)["p"] == 1.0
    d = tv.paired_bootstrap_difference(a, a)
    assert d == {"diff": 0.0, "lo": 0.0, "hi": 0.0}
    d = tv.paired_bootstrap_difference(a, b, n_boot=2000, seed=0)
    assert d["diff"] == pytest.approx(0.5) and d["lo"] <= 0.5 <= d["hi"]

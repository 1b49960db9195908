"""Mechanisms of the random time-varying profiles and their statistics."""

import numpy as np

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

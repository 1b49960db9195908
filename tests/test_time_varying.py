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


def test_adaptation_runs_the_validated_controllers_with_a_map():
    """With a map that always picks policy 1, "ferl-validated (true params)" is policy 1 alone."""
    import ferl_ctrl as fc
    from ferl_ctrl import EnergySwingUp
    from ferl_ctrl.metrics import swingup_success
    from ferl_ctrl.sim import rollout

    space = pendulum.default_space()
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=space)
    swing = EnergySwingUp(u_max=50.0)
    bank = fc.PolicyBank([fc.CallablePolicy(lambda x: 0.0 * x[:, :1], 1, u_max=50.0),
                          fc.CallablePolicy(lambda x: swing(x, np.tile([7.0, 1.5], (len(x), 1))), 1,
                                            u_max=50.0)])
    plants = space.sample(20, seed=0)
    off = np.column_stack([np.full(20, 3.0), np.full(20, 0.01)])
    vmap = fc.ValidityMap(plants, off, space, k=3)
    cfg = tv.AdaptationConfig(n_profiles=8, steps=160, rls_candidates=(("double", {
        "regression": "double"}),), n_boot=200, agreement_tol=None)
    out = tv.run_adaptation(cfg, bank, part, None, validity=vmap)
    rates = out["test"]["rates"]
    assert {"ferl-validated+rls", "ferl-validated (fixed guess)",
            "ferl-validated (true params)"} <= set(rates) and "dr" not in rates
    assert "ferl-validated+rls - ferl+rls" in out["test"]["paired"]
    assert "ferl-validated+rls >= 99 %" in out["goals"]
    prof = tv.draw_profiles(8, cfg.test_seed, change_window=cfg.change_window,
                            ramp_duration=cfg.ramp_duration, p_ramp=cfg.p_ramp)
    res = rollout(pendulum.plant(u_max=50.0), lambda x, p: bank[1](x), prof["start"],
                  np.tile([np.pi, 0.0], (8, 1)), cfg.steps, schedule=tv.ProfileSchedule(prof),
                  noise_std=cfg.noise_std, seed=cfg.test_seed)
    want = np.asarray(swingup_success(res), bool)
    for name in ("ferl-validated (true params)", "ferl-validated (fixed guess)",
                 "ferl-validated+rls"):
        np.testing.assert_array_equal(out["success"][name], want)
    plain = tv.run_adaptation(cfg, bank, part, None)
    assert not any(k.startswith("ferl-validated") for k in plain["test"]["rates"])

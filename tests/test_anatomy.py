"""failure_anatomy: late swing-ups told apart from never-upright ones, against the trajectories."""

import numpy as np

import ferl_ctrl as fc
from ferl_ctrl.experiments.anatomy import failure_anatomy
from ferl_ctrl.experiments.failures import center_oracle_bank
from ferl_ctrl.models import pendulum

PART = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=pendulum.default_space())


def test_a_short_horizon_makes_heavy_swing_ups_late():
    """The centre oracle swings the heavy plant up in about 12 s: with a 12 s horizon and a 5 s
    window it arrives after the 7 s deadline and stays (late); the light one is up in time."""
    plants = np.array([[6.1, 0.6], [7.9, 2.4]])
    rec = failure_anatomy(center_oracle_bank(PART), PART, plants, steps=240, agreement_tol=None)
    s = rec["summary"]
    assert s["deadline_s"] == 7.0 and s["n_failures"] == 1 and s["late"] == 1
    (row,) = rec["failures"]
    assert (row["l"], row["m"]) == (7.9, 2.4) and row["late"] and row["stays_after"]
    assert 7.0 < row["first_upright_s"] < 12.0 and row["final_abs_theta"] <= 0.1
    assert np.isclose(row["torque_ratio"], 50.0 / (9.81 * 7.9 * 2.4))
    # the first upright time read off a separate rollout of the same ensemble agrees
    ens = fc.FuzzyEnsemble(center_oracle_bank(PART), PART, param_names=("l", "m"))
    res = fc.rollout(pendulum.plant(u_max=50.0), ens, plants[1:], [np.pi, 0.0], 240)
    th = np.abs(fc.angles.wrap_angle(res.states[0, :, 0]))
    assert np.isclose(np.flatnonzero(th <= 0.1)[0] * 0.05, row["first_upright_s"])
    assert row["solved_by"] == 0 and s["per_cell"] == [0, 1]


def test_a_controller_that_never_swings_up_is_not_late():
    zero = fc.CallablePolicy(lambda x: np.zeros((len(x), 1)), 1)
    rec = failure_anatomy(fc.PolicyBank([zero, zero]), PART, [[7.0, 1.5]], steps=100,
                          agreement_tol=None)
    (row,) = rec["failures"]
    assert row["first_upright_s"] is None and not row["late"]
    assert rec["summary"]["never_upright"] == 1 and rec["summary"]["lateness_s"] is None


def test_capture_summary_agrees_with_the_failures_and_grows_with_the_head_start():
    plants = np.array([[6.1, 0.6], [7.9, 2.4]])
    rec = failure_anatomy(center_oracle_bank(PART), PART, plants, steps=240, agreement_tol=None)
    s = rec["summary"]
    for who in ("ferl", "oracle"):
        f = s["capture"][who]["failure_with_margin"]
        shares = [f[k] for k in ("0", "0.5", "1", "2", "3")]
        assert shares == sorted(shares)                       # a head start only adds failures
    assert s["capture"]["ferl"]["failure_with_margin"]["0"] == s["failure"] == 0.5
    late = rec["failures"][0]["first_upright_s"]
    assert s["capture"]["ferl"]["max_s"] == late             # it arrives once and stays


def test_a_controller_that_never_swings_up_has_no_capture_time():
    zero = fc.CallablePolicy(lambda x: np.zeros((len(x), 1)), 1)
    rec = failure_anatomy(fc.PolicyBank([zero, zero]), PART, [[7.0, 1.5]], steps=100,
                          agreement_tol=None)
    cap = rec["summary"]["capture"]["ferl"]
    assert cap["median_s"] is None and cap["max_s"] is None
    assert set(cap["failure_with_margin"].values()) == {1.0}

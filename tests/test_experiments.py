"""Pendulum experiments, the demo and the CLI (CI-sized grids)."""

import json

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import pretrained
from ferl_ctrl.cli import main
from ferl_ctrl.experiments import failures, time_varying
from ferl_ctrl.experiments.demo import DemoConfig, run_demo
from ferl_ctrl.models import pendulum


@pytest.fixture(scope="module")
def partition():
    space = pendulum.default_space()
    return fc.fcm(space.grid(12), 4, space=space, seed=0)


@pytest.fixture(scope="module")
def oracle_bank(partition):
    return failures.center_oracle_bank(partition)


def test_identical_policies_make_every_fusion_equal(partition):
    law = fc.EnergySwingUp(u_max=50.0)
    centre = np.array([[7.0, 1.5]])

    def fn(x):
        return law(x, np.repeat(centre, x.shape[0], axis=0))

    bank = fc.PolicyBank([fc.CallablePolicy(fn, 1, u_max=50.0) for _ in range(4)])
    cfg = failures.FailureConfig(grid=5, methods=("ferl", "ferl_hull", "nearest"))
    psi, success = failures.evaluate_methods(bank, partition, config=cfg)
    assert psi.shape == (25, 2)
    assert np.array_equal(success["ferl"], success["nearest"])
    assert np.array_equal(success["ferl"], success["ferl_hull"])


def test_failure_stats_tables_and_tests(partition, oracle_bank, tmp_path):
    cfg = failures.FailureConfig(grid=4, methods=("ferl", "nearest", "oracle"))
    res = failures.run_failure_stats([(oracle_bank, partition)] * 2, config=cfg,
                                     out_dir=tmp_path, label="centre-oracle")
    assert set(res.failure_rates) == {"ferl", "nearest", "oracle"}
    assert res.failure_rates["oracle"] == [0.0, 0.0]     # the oracle swings every plant up
    assert set(res.tests) == {"nearest", "oracle"}
    for f in ("failures.json", "failures.md", "failures_box.png", "failure_map.png"):
        assert (tmp_path / f).stat().st_size > 0
    stored = json.loads((tmp_path / "failures.json").read_text())
    assert stored["config"]["policies"] == "centre-oracle"
    assert "| ferl | 2 |" in res.markdown()


def test_failure_stats_bad_input(partition, oracle_bank):
    with pytest.raises(fc.FerlArgument, match="unknown methods"):
        failures.evaluate_methods(oracle_bank, partition,
                                  config=failures.FailureConfig(methods=("ferl", "magic")))
    with pytest.raises(fc.FerlValueError, match="estimate"):
        failures.evaluate_methods(oracle_bank, partition,
                                  config=failures.FailureConfig(estimate="guess"))
    with pytest.raises(fc.FerlArgument, match="at least one"):
        failures.run_failure_stats([])


def test_time_varying_estimates_follow_the_steps(partition, oracle_bank, tmp_path):
    out = time_varying.run_time_varying(oracle_bank, partition, out_dir=tmp_path)
    est, truth = out["estimates"], out["truth"]
    assert est.shape == truth.shape == (400, 2)
    # after both steps (t >= 8 s) the RLS estimates stay within 2 % of the truth
    rel = np.abs(est[160:] - truth[160:]) / truth[160:]
    assert rel.max() < 0.02
    assert out["success"]["oracle+rls"]
    assert (tmp_path / "time_varying.png").stat().st_size > 0


def test_demo_small_grid(tmp_path):
    summary = run_demo(str(tmp_path), DemoConfig(grid=5))
    assert set(summary["failure_rates"]) >= {"ferl", "ferl_hull", "nearest", "oracle"}
    assert (tmp_path / "demo.png").stat().st_size > 0
    assert "failure rate" in (tmp_path / "table.md").read_text()


def test_cli_evaluate_saved_bank(partition, tmp_path):
    bank = fc.PolicyBank([fc.LinearPolicy([[400.0, 150.0]], u_max=50.0,
                                          observation="pendulum_wrap") for _ in range(4)])
    pretrained.save(tmp_path / "bank4", bank, partition, {"algo": "lqr-like"})
    assert main(["evaluate", str(tmp_path / "bank4"), "--grid", "3",
                 "--json", str(tmp_path / "s.json")]) == 0
    data = json.loads((tmp_path / "s.json").read_text())
    _, success = failures.evaluate_methods(bank, partition,
                                           config=failures.FailureConfig(grid=3))
    for method, ok in success.items():
        assert data["failure_rates"][method] == [fc.failure_rate(ok)]
    with pytest.raises(SystemExit):
        main(["reproduce", "nonsense"])


def test_trial_folders_sorted_by_seed(tmp_path):
    from ferl_ctrl.cli import _trial_folders

    for name in ("pendulum-c10-s10", "pendulum-c10-s2", "pendulum-c10-sx", "pendulum-dr-s1"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "manifest.json").write_text("{}")
    (tmp_path / "pendulum-c10-s3").mkdir()                 # no manifest: not a bank
    found = _trial_folders(str(tmp_path), "pendulum-c10-s")
    assert [p.rsplit("-", 1)[1] for p in found] == ["s2", "s10"]
    assert _trial_folders(None, "pendulum-c10-s") == []


def test_evaluate_offsets_singles_and_plant_sets(partition, oracle_bank):
    cfg = failures.FailureConfig(grid=3, steps=200, hold=2.0,
                                 methods=("ferl", "nearest", "oracle"))
    plants = failures.heldout_plants(5)
    psi, off = failures.evaluate_offsets(oracle_bank, partition, config=cfg, psi=plants,
                                         singles=True)
    np.testing.assert_array_equal(psi, plants)
    assert set(off) == {"ferl", "nearest", "oracle"} | {f"single-{k}" for k in range(4)}
    # a single policy alone is the same rollout as that policy scheduled by nobody
    plant = pendulum.plant(u_max=50.0)
    res = fc.rollout(plant, lambda x, p: oracle_bank[2](x), plants,
                     np.tile([np.pi, 0.0], (5, 1)), 200)
    np.testing.assert_array_equal(off["single-2"], fc.metrics.final_offset(res, hold=2.0))
    # the success of evaluate_methods is the offsets within the tolerance
    _, success = failures.evaluate_methods(oracle_bank, partition, config=cfg)
    _, grid_off = failures.evaluate_offsets(oracle_bank, partition, config=cfg)
    for m, ok in success.items():
        np.testing.assert_array_equal(ok, fc.metrics.success_within(grid_off[m], cfg.tol))
    with pytest.raises(fc.FerlDimension):
        failures.evaluate_offsets(oracle_bank, partition, config=cfg, psi=np.ones((3, 3)))


def test_heldout_plants_use_the_test_seed():
    psi = failures.heldout_plants(1000)
    expect = pendulum.default_space().sample(
        1000, seed=np.random.default_rng(np.random.SeedSequence(20261212)))
    np.testing.assert_array_equal(psi, expect)
    assert failures.HELDOUT_SEED == 20261212
    assert ((psi >= [6.0, 0.5]) & (psi <= [8.0, 2.5])).all()
    # not the training validation draws of seed 0 nor the refinement's
    val = pendulum.default_space().sample(
        1000, seed=np.random.default_rng(np.random.SeedSequence([0, 0xCE11]).spawn(2)[0]))
    ref = pendulum.default_space().sample(1000, seed=np.random.default_rng([7919, 1]))
    assert not np.isin(psi, val).any() and not np.isin(psi, ref).any()
    np.testing.assert_array_equal(failures.heldout_plants(3, seed=5),
                                  failures.heldout_plants(3, seed=5))


def test_offset_summary_closed_form():
    s = failures.offset_summary([0.01, 0.025, 0.06, 0.1, np.inf, np.nan],
                                tolerances=failures.TOLERANCES)
    assert s["n"] == 6 and s["failure"] == pytest.approx(2 / 6)
    assert s["failure_vs_tol"] == pytest.approx(
        {"0.02": 5 / 6, "0.03": 4 / 6, "0.05": 4 / 6, "0.07": 3 / 6, "0.1": 2 / 6})
    assert s["median_offset_success"] == pytest.approx((0.025 + 0.06) / 2)
    assert failures.offset_summary([np.inf])["median_offset_success"] is None
    with pytest.raises(fc.FerlValueError, match="at least one"):
        failures.offset_summary([])


def test_writing_result_figures_leaves_the_callers_matplotlib_alone(tmp_path):
    """The writers draw on pyplot-free figures: the backend a user chose (here svg, as a
    notebook's inline one would be) stays, and pyplot holds no figure afterwards."""
    import matplotlib
    import matplotlib.pyplot as plt

    import ferl_ctrl as fc
    from ferl_ctrl.experiments.failures import FailureConfig, center_oracle_bank, run_failure_stats
    from ferl_ctrl.models import pendulum

    before = matplotlib.get_backend()
    plt.close("all")
    try:
        matplotlib.use("svg")
        space = pendulum.default_space()
        part = fc.fcm(space.grid(8), 3, space=space, seed=0)
        run_failure_stats([(center_oracle_bank(part), part)],
                          config=FailureConfig(grid=3, methods=("ferl", "oracle")),
                          out_dir=str(tmp_path))
        assert matplotlib.get_backend() == "svg" and plt.get_fignums() == []
        assert (tmp_path / "failures_bar.png").stat().st_size > 0     # one bank: bars
        assert (tmp_path / "failure_map.png").read_bytes()[:4] == b"\x89PNG"
    finally:
        matplotlib.use(before)

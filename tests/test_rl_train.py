"""train_policies: bank and report, executors, seeds per centre, DR, checkpoints."""

import json

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, TrainingReport

CENTERS = np.array([[6.0, 0.5], [8.0, 2.5]])


@pytest.fixture(scope="module")
def task():
    return pendulum.swingup_task(steps=20, success_time=0.5)


@pytest.fixture(scope="module")
def cfg():
    return DDPGConfig(total_steps=60, learning_starts=20, batch_size=8)


@pytest.fixture(scope="module")
def serial(task, cfg):
    return fc.train_policies(task, CENTERS, config=cfg, seeds_per_center=2, progress=False,
                             retries=0)


def test_bank_and_report(serial, task):
    bank, report = serial
    assert isinstance(bank, fc.PolicyBank) and len(bank) == 2
    assert isinstance(report, TrainingReport)
    assert report.seeds.shape == report.success.shape == (2, 2)
    assert report.chosen.shape == (2,)
    m = bank[0].metadata
    assert m["center"] == {"l": 6.0, "m": 0.5} and m["param_names"] == ["l", "m"]
    assert m["seed"] in report.seeds[0].tolist()
    assert m["config"]["actor_lr"] == 1e-4
    assert bank[0].observation == task.observation
    assert bank.act(np.array([[np.pi, 0.0]])).shape == (2, 1, 1)
    for k in range(2):   # the kept seed is the best evaluated one
        c = report.chosen[k]
        assert report.best_return[k, c] == report.best_return[k].max() or report.success[k, c]
    assert "agents passed all their evaluation plants" in report.summary()
    assert report.to_dict()["param_names"] == ["l", "m"]


def test_bank_saves_and_loads(serial, tmp_path):
    bank, _ = serial
    bank.save(tmp_path / "bank")
    again = fc.PolicyBank.load(tmp_path / "bank")
    x = np.array([[np.pi, 0.0], [0.3, -0.1]])
    np.testing.assert_allclose(again.act(x), bank.act(x))
    assert again[1].metadata["center"] == bank[1].metadata["center"]


@pytest.mark.parametrize("n_workers", [2, 3])
def test_processes_equal_serial_bit_for_bit(serial, task, cfg, n_workers):
    """Groups of 2 + 2, or 2 + 1 + 1 agents: every weight equal to the serial group of 4."""
    bank, report = fc.train_policies(task, CENTERS, config=cfg, seeds_per_center=2,
                                     executor="processes", n_workers=n_workers, progress=False,
                                     retries=0)
    np.testing.assert_array_equal(report.seeds, serial[1].seeds)
    np.testing.assert_array_equal(report.best_return, serial[1].best_return)
    for a, b in zip(bank, serial[0]):
        for wa, wb in zip(a.weights64 + a.biases64, b.weights64 + b.biases64):
            np.testing.assert_array_equal(wa, wb)


def test_checkpoint_dir_resumes_a_finished_run(task, cfg, tmp_path):
    b1, r1 = fc.train_policies(task, CENTERS, config=cfg, checkpoint_dir=tmp_path,
                               progress=False)
    assert len(list(tmp_path.glob("*.ckpt"))) == 1
    b2, r2 = fc.train_policies(task, CENTERS, config=cfg, checkpoint_dir=tmp_path,
                               progress=False)
    x = np.array([[np.pi, 0.0]])
    np.testing.assert_array_equal(b1.act(x), b2.act(x))
    np.testing.assert_array_equal(r1.env_steps, r2.env_steps)
    # the resumed run reports the training time its checkpoint holds, not just this call's
    from ferl_ctrl.rl import checkpoint

    # (one group per stage here: the first training and its retry round's)
    trained = [json.loads(checkpoint.read_meta(f))["wall_time"]
               for f in sorted(tmp_path.rglob("*.ckpt"))]
    assert len(trained) == 2 and r1.retries.any() and min(trained) > 0
    assert r1.resumed_wall_time == 0.0
    assert r2.resumed_wall_time == pytest.approx(sum(trained), rel=1e-12)
    assert r2.wall_time >= sum(trained)


def test_domain_randomisation(task, cfg):
    space = pendulum.default_space()
    bank, report = fc.train_policies(task, None, algo="dr", config=cfg, space=space,
                                     seeds_per_center=2, progress=False)
    assert len(bank) == 1 and report.centers.shape == (1, 2)
    assert bank[0].metadata["space"] == {"l": [6.0, 8.0], "m": [0.5, 2.5]}


def test_dr_seeds_train_each_seed_as_a_run_alone_would(task, cfg):
    """dr_seeds=(5, 3): policy j is bit for bit the policy of config.seed = dr_seeds[j]."""
    from dataclasses import replace

    space = pendulum.default_space()
    bank, report = fc.train_policies(task, None, algo="dr", config=cfg, space=space,
                                     validation=3, dr_seeds=(5, 3), progress=False)
    assert len(bank) == 2 and report.centers.shape == (2, 2)
    assert report.eval_params.shape == (2, 4, 2)
    for j, seed in enumerate((5, 3)):
        one, rep1 = fc.train_policies(task, None, algo="dr", config=replace(cfg, seed=seed),
                                      space=space, validation=3, progress=False)
        assert bank[j].metadata["seed"] == one[0].metadata["seed"] == fc.rl.agent_seed(
            seed, 0, 0)
        np.testing.assert_array_equal(report.eval_params[j], rep1.eval_params[0])
        np.testing.assert_array_equal(report.env_steps[j], rep1.env_steps[0])
        for wa, wb in zip(bank[j].weights64 + bank[j].biases64,
                          one[0].weights64 + one[0].biases64):
            np.testing.assert_array_equal(wa, wb)
    assert not np.array_equal(report.eval_params[0], report.eval_params[1])
    row = report.rows(1, wall_time=2.5)
    assert row.wall_time == 2.5 and row.seeds.tolist() == [report.seeds[1].tolist()]
    assert row.per_center() == report.per_center()[1:]
    with pytest.raises(fc.FerlValueError, match=r"\[0, 2\), got 2"):
        report.rows(2)
    with pytest.raises(fc.FerlValueError, match="distinct.*\\[1, 1\\]"):
        fc.train_policies(task, None, algo="dr", config=cfg, dr_seeds=[1, 1], progress=False)
    with pytest.raises(fc.FerlValueError, match="at least one seed"):
        fc.train_policies(task, None, algo="dr", config=cfg, dr_seeds=(), progress=False)
    with pytest.raises(fc.FerlArgument, match="dr_seeds is for algo='dr' only"):
        fc.train_policies(task, CENTERS, config=cfg, dr_seeds=(1,), progress=False)


def test_bad_arguments(task, cfg):
    with pytest.raises(fc.FerlValueError, match="algo"):
        fc.train_policies(task, CENTERS, algo="ppo")
    with pytest.raises(fc.FerlValueError, match="executor"):
        fc.train_policies(task, CENTERS, executor="threads")
    with pytest.raises(fc.FerlArgument, match="unknown keyword"):
        fc.train_policies(task, CENTERS, epochs=3)
    with pytest.raises(fc.FerlArgument, match="QLearningConfig"):
        fc.train_policies(task, CENTERS, algo="qlearning", config=cfg)
    with pytest.raises(fc.FerlDimension, match="centers"):
        fc.train_policies(task, np.ones((2, 3)), config=cfg)
    with pytest.raises(fc.FerlArgument, match="needs centers"):
        fc.train_policies(task, None, config=cfg)
    with pytest.raises(fc.FerlValueError, match="seeds_per_center"):
        fc.train_policies(task, CENTERS, config=cfg, seeds_per_center=0)


def test_hard_plants_join_the_evaluation_plants_and_the_pool():
    task = pendulum.swingup_task(steps=20, success_time=0.5)
    cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    hard = np.array([[7.9, 2.4], [7.8, 2.3]])
    _, rep = fc.train_policies(task, CENTERS, config=cfg, validation=3, retries=0,
                               hard_plants=hard, progress=False)
    assert rep.eval_params.shape == (2, 1 + 3 + 2, 2)
    np.testing.assert_array_equal(rep.eval_params[:, -2:], np.broadcast_to(hard, (2, 2, 2)))
    np.testing.assert_array_equal(rep.eval_params[:, 0], CENTERS)
    with pytest.raises(fc.FerlDimension):
        fc.train_policies(task, CENTERS, config=cfg, hard_plants=np.ones((2, 3)),
                          progress=False)

"""Several DR baselines in one lock-step run: each as it would be alone; the trials use it."""

import os
from dataclasses import asdict

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import pretrained
from ferl_ctrl.experiments import trials
from ferl_ctrl.experiments.pretrain import (
    PretrainConfig,
    train_pendulum_dr,
    train_pendulum_dr_seeds,
)


def _cfg(seed):
    return PretrainConfig(n_clusters=2, agent={"total_steps": 1200, "seed": seed}, validation=2)


def test_each_bank_of_the_run_is_the_bank_trained_alone(tmp_path):
    dirs = [tmp_path / "s4", tmp_path / "s1"]
    together = train_pendulum_dr_seeds(dirs, [_cfg(4), _cfg(1)], progress=False)
    alone = train_pendulum_dr(tmp_path / "alone", _cfg(1), progress=False)
    a, b = together[1], alone
    for wa, wb in zip(a.bank[0].weights64 + a.bank[0].biases64,
                      b.bank[0].weights64 + b.bank[0].biases64):
        np.testing.assert_array_equal(wa, wb)
    for key in ("env_steps", "success", "per_center", "pretrain", "centers"):
        assert a.manifest[key] == b.manifest[key], key
    run = together[0].manifest["lockstep"]
    assert run["seeds"] == [4, 1] and together[1].manifest["lockstep"] == run
    shares = [p.manifest["wall_time_s"] for p in together]
    assert sum(shares) == pytest.approx(run["wall_time_s"])
    assert together[0].bank[0].metadata["seed"] == fc.rl.agent_seed(4, 0, 0)
    assert os.path.isfile(dirs[0] / "manifest.json") and together[0].partition is None


def test_configurations_must_differ_in_seed_only(tmp_path):
    with pytest.raises(fc.FerlValueError, match="differ only in seed"):
        train_pendulum_dr_seeds([tmp_path / "a", tmp_path / "b"],
                                [_cfg(0), _cfg(1).with_agent(total_steps=1600)])
    with pytest.raises(fc.FerlValueError, match="1 folders for 2 configurations"):
        train_pendulum_dr_seeds([tmp_path / "a"], [_cfg(0), _cfg(1)])
    assert not (tmp_path / "a").exists()


def test_the_trials_train_every_missing_dr_seed_in_one_run(tmp_path):
    from test_trials import StandIn, _config

    stand, groups = StandIn(), []

    def train_dr(dirs, pcfgs, checkpoint_dir, executor, progress):
        groups.append(([os.path.basename(d) for d in dirs], [p.agent.seed for p in pcfgs],
                       os.path.basename(checkpoint_dir)))
        for d, p in zip(dirs, pcfgs):
            stand.train("dr", d, p, checkpoint_dir, executor, progress)

    cfg = _config(seeds=(0,), dr_seeds=(0, 3, 5), plots=False)
    # seed 3's bank exists already: only 0 and 5 are trained, together
    stand.train("dr", str(tmp_path / "banks" / "pendulum-dr-s3"),
                trials._pretrain_config(cfg, "dr", 3), None, "serial", False)
    res = trials.run_trials(cfg, tmp_path, progress=False, train=stand.train,
                            load=stand.load, train_dr=train_dr)
    assert groups == [(["pendulum-dr-s0", "pendulum-dr-s5"], [0, 5], "pendulum-dr-s0-s5")]
    assert sorted(res["evaluated"]) == ["pendulum-c4-s0", "pendulum-dr-s0", "pendulum-dr-s3",
                                        "pendulum-dr-s5"]
    assert [c[0] for c in stand.calls].count("ferl") == 1
    assert asdict(trials._pretrain_config(cfg, "dr", 5))["validation"] == 4 * 3
    again = trials.run_trials(cfg, tmp_path, progress=False, train=stand.train,
                              load=stand.load, train_dr=train_dr)
    assert len(groups) == 1 and again["trained"] == [] and again["evaluated"] == []
    rec = pretrained.load("x", path=str(tmp_path / "banks" / "pendulum-dr-s5")).manifest
    assert rec["pretrain"]["agent"]["seed"] == 5

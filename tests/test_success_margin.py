"""DDPGConfig.success_margin: evaluations that ask for an earlier arrival."""

import numpy as np
import pytest

from ferl_ctrl.exceptions import FerlValueError
from ferl_ctrl.experiments.pretrain import PretrainConfig
from ferl_ctrl.experiments.trials import TrialsConfig, _pretrain_config
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, LockstepDDPG


def _task():
    return pendulum.swingup_task(steps=40, success_time=0.5)        # dt 0.05: window 10


def test_final_offset_over_a_longer_window_is_the_max_over_those_samples():
    task = _task()
    theta = np.linspace(1.0, 0.0, 41)                 # arrives at the top at the very end
    states = np.stack([theta, np.zeros(41)], -1)[None]
    w = task.success_window
    assert task.final_offset(states)[0] == pytest.approx(theta[-w])
    assert task.final_offset(states, window=w + 6)[0] == pytest.approx(theta[-(w + 6)])
    assert task.final_offset(states, window=w)[0] == task.final_offset(states)[0]
    with pytest.raises(ValueError, match="window"):
        task.final_offset(states, window=0)


def test_a_late_arrival_passes_the_test_but_not_a_test_with_a_margin():
    """theta within 0.1 rad from sample 29 on: inside the 10-sample window, not a 16-sample one."""
    task = _task()
    theta = np.where(np.arange(41) >= 29, 0.05, 1.0)
    states = np.stack([theta, np.zeros(41)], -1)[None]
    assert task.success(states)[0]
    assert task.final_offset(states, window=task.success_window + 6)[0] > task.success_tol


def test_the_trainer_evaluates_over_the_window_lengthened_by_the_margin(monkeypatch):
    task = _task()
    seen = []
    orig = type(task).final_offset

    def spy(self, states, window=None):
        seen.append(window)
        return orig(self, states, window=window)

    monkeypatch.setattr(type(task), "final_offset", spy)
    for margin, window in ((0.0, 10), (0.3, 16), (1.0, 30)):
        cfg = DDPGConfig(total_steps=400, learning_starts=0, success_margin=margin)
        tr = LockstepDDPG(task, [[7.0, 1.5]], [0], cfg)
        assert tr.eval_window == window
        tr.evaluate()
        assert seen[-1] == window


def test_a_margin_longer_than_an_episode_is_refused_with_the_bound():
    cfg = DDPGConfig(total_steps=400, learning_starts=0, success_margin=2.0)
    with pytest.raises(FerlValueError, match=r"success_margin=2.0 .* <= 1.55 s"):
        LockstepDDPG(_task(), [[7.0, 1.5]], [0], cfg)
    with pytest.raises(ValueError, match="success_margin"):
        DDPGConfig(success_margin=-0.5)


def test_the_margin_reaches_the_trainer_from_the_bank_and_trial_settings():
    assert PretrainConfig(agent={"success_margin": 1.5}).agent.success_margin == 1.5
    assert PretrainConfig().agent.success_margin == 0.0 == DDPGConfig().success_margin
    cfg = TrialsConfig(PretrainConfig(agent={"success_margin": 1.0}), seeds=[0])
    assert _pretrain_config(cfg, "ferl", 0).agent.success_margin == 1.0
    assert _pretrain_config(cfg, "dr", 0).agent.success_margin == 1.0
    with pytest.raises(ValueError, match="success_margin"):
        PretrainConfig(agent={"success_margin": float("nan")})

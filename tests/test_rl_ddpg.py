"""Lock-step DDPG: stacking changes speed, not results; it learns; it resumes."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, LockstepDDPG, train_ddpg
from ferl_ctrl.rl.stacked import StackedAdam

pytestmark = pytest.mark.usefixtures("torch_one_thread")


def _short_task(steps=50, x0=(np.pi, 0.0)):
    task = pendulum.swingup_task(steps=steps, success_time=1.0)
    task.x0 = np.array(x0)
    return task


PARAMS = np.array([[6.0, 0.5], [7.0, 1.5], [8.0, 2.5]])


@pytest.mark.parametrize("twin", [False, True])
def test_lockstep_equals_separate_runs(twin):
    task = _short_task()
    cfg = DDPGConfig(total_steps=100, learning_starts=50, batch_size=16, twin_critics=twin,
                     target_noise=0.2 if twin else 0.0, policy_delay=2 if twin else 1)
    seeds = [3, 11, 42]
    together = train_ddpg(task, PARAMS, seeds, cfg, progress=False)
    for k, s in enumerate(seeds):
        alone = train_ddpg(task, PARAMS[k:k + 1], [s], cfg, progress=False)
        for name, w in alone.weights[0].items():
            np.testing.assert_allclose(together.weights[k][name], w, rtol=1e-4, atol=1e-5,
                                       err_msg=f"agent {k} {name}")
        np.testing.assert_allclose(np.array(together.history[k], float),
                                   np.array(alone.history[0], float), rtol=1e-4)


@pytest.mark.parametrize("fused", [True, False])
def test_adam_matches_torch(fused):
    torch.manual_seed(0)
    p1 = torch.randn(3, 4, 5)
    p2 = p1.clone().requires_grad_()
    ours = StackedAdam([p1], lr=1e-2, fused=fused)
    ref = torch.optim.Adam([p2], lr=1e-2)
    for _ in range(5):
        g = torch.randn(3, 4, 5)
        ours.step([p1], [g])
        p2.grad = g.clone()
        ref.step()
    torch.testing.assert_close(p1, p2.detach(), rtol=1e-6, atol=1e-7)


def test_balancing_is_learnt():
    """From 0.3 rad, a short seeded run learns to hold the pendulum upright."""
    task = pendulum.swingup_task(u_max=50.0, steps=100, success_time=1.0)
    task.x0 = np.array([0.3, 0.0])
    cfg = DDPGConfig(total_steps=2000, learning_starts=200, batch_size=64, noise_sigma=0.3)
    bank, report = fc.train_policies(task, [[6.0, 0.5]], config=cfg, progress=False,
                                     validation=0)
    hist = report.history[0][0]
    assert report.success[0, 0], hist
    assert report.best_return[0, 0] > hist[0][1]
    # the kept weights are the ones that succeeded: re-check through rollout + the policy
    out = fc.rollout(task.plant, bank[0], {"l": 6.0, "m": 0.5}, task.x0, task.steps)
    assert task.success(out.states)[0] and bank[0].metadata["success"]


def test_finished_agents_are_dropped_without_changing_the_others():
    task = _short_task(steps=30)
    cfg = DDPGConfig(total_steps=90, learning_starts=30, batch_size=16, patience=1)
    tr = LockstepDDPG(task, PARAMS, [0, 1, 2], cfg)
    tr.train_episode()
    ok = np.array([[True], [False], [True]])
    tr._after_evaluation(np.array([-1.0, -2.0, -3.0]), ok, np.where(ok, 0.01, 1.0))
    assert tr.active.tolist() == [1]
    tr.train_episode()
    tr.train_episode()
    res = tr.result()
    assert res.success.tolist() == [True, False, True]
    assert res.env_steps.tolist() == [30, 90, 30]
    alone = LockstepDDPG(task, PARAMS[1:2], [1], cfg)
    for _ in range(3):
        alone.train_episode()
    for name in tr.actor_names:
        np.testing.assert_allclose(tr.p[name][0].detach(), alone.p[name][0].detach(),
                                   rtol=1e-4, atol=1e-5)


_KILL = textwrap.dedent("""
    import os, sys, numpy as np
    from ferl_ctrl.models import pendulum
    from ferl_ctrl.rl import DDPGConfig, LockstepDDPG
    from ferl_ctrl.rl import checkpoint
    # SIGKILL this process right after its N-th checkpoint write (the test's hook, not the
    # library's): the trainer looks checkpoint.save up at every write
    _save, count = checkpoint.save, [0]
    def save(path, state):
        _save(path, state)
        count[0] += 1
        if count[0] >= int(sys.argv[2]):
            os.kill(os.getpid(), 9)
    checkpoint.save = save
    task = pendulum.swingup_task(steps=30, success_time=0.5)
    cfg = DDPGConfig(total_steps=120, learning_starts=30, batch_size=16, checkpoint_every=1)
    tr = LockstepDDPG(task, [[6.0, 0.5], [8.0, 2.5]], [5, 6], cfg)
    tr.run(checkpoint=sys.argv[1], progress=False)
""")


def test_kill_and_resume_is_bit_identical(tmp_path):
    ck = tmp_path / "run.ckpt"
    proc = subprocess.run([sys.executable, "-c", _KILL, str(ck), "2"], capture_output=True,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == -9, proc.stderr.decode()[-2000:]
    assert ck.exists() and not list(tmp_path.glob(".tmp-*"))
    task = pendulum.swingup_task(steps=30, success_time=0.5)
    cfg = DDPGConfig(total_steps=120, learning_starts=30, batch_size=16, checkpoint_every=1)
    params, seeds = [[6.0, 0.5], [8.0, 2.5]], [5, 6]
    resumed = LockstepDDPG(task, params, seeds, cfg)
    r1 = resumed.run(checkpoint=ck, progress=False)
    assert resumed.episodes == 4
    straight = LockstepDDPG(task, params, seeds, cfg).run(progress=False)
    for a, b in zip(r1.weights, straight.weights):
        for name in a:
            assert np.array_equal(a[name], b[name]), name
    np.testing.assert_array_equal(r1.best_return, straight.best_return)
    assert r1.history == straight.history


def test_checkpoint_from_other_run_is_refused(tmp_path):
    task = _short_task(steps=20)
    cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    ck = tmp_path / "a.ckpt"
    LockstepDDPG(task, PARAMS[:1], [0], cfg).run(checkpoint=ck, progress=False)
    with pytest.raises(fc.FerlValueError, match="other seeds"):
        LockstepDDPG(task, PARAMS[:1], [1], cfg).run(checkpoint=ck, progress=False)


def test_config_validation():
    with pytest.raises(fc.FerlValueError, match="noise"):
        DDPGConfig(noise="pink")
    with pytest.raises(fc.FerlValueError, match="gamma"):
        DDPGConfig(gamma=1.0)
    with pytest.raises(fc.FerlArgument):
        DDPGConfig(batch_size=1.5)
    with pytest.raises(TypeError):
        DDPGConfig(bogus=1)
    with pytest.raises(fc.FerlArgument, match="DDPGConfig"):
        LockstepDDPG(_short_task(), PARAMS, [0, 1, 2], config={"gamma": 0.9})
    with pytest.raises(fc.FerlValueError, match="seeds"):
        LockstepDDPG(_short_task(), PARAMS, [0, 1], DDPGConfig())


def test_paper_defaults():
    cfg = DDPGConfig()
    assert cfg.actor_hidden == (200, 100) and cfg.critic_obs_hidden == (200, 100)
    assert cfg.critic_act_hidden == 100
    assert (cfg.actor_lr, cfg.critic_lr, cfg.gamma, cfg.noise_sigma) == (1e-4, 1e-3, 0.99, 0.6)

"""Tabular Q-learning: converges on a tiny problem with a known optimal policy."""

import casadi as ca
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import QLearningConfig, Task, train_qlearning


def _integrator_task(x0=1.0):
    """x' = k u, |u| <= 1, reward -x^2, start at x0: optimal u = -sign(x)."""
    x, u, p = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    plant = fc.Plant("integrator", x, u, p, p[0] * ca.fmin(ca.fmax(u[0], -1), 1),
                     state_names=("x",), input_names=("u",), param_names=("k",),
                     default_params={"k": 1.0}, default_space=fc.ParameterSpace(k=(0.5, 2.0)),
                     dt=0.1, substeps=1, input_bounds=(-1.0, 1.0))
    return Task("integrator", plant, x0=[x0], steps=40, observation="identity",
                state_cost=[1.0], input_cost=[0.0], success_tol=0.15, success_window=5)


@pytest.mark.parametrize("x0", [1.2, -1.2])
def test_converges_to_the_known_optimal_policy(x0):
    task = _integrator_task(x0)
    cfg = QLearningConfig(total_steps=12_000, observation="identity", bins=(8,),
                          obs_low=(-2.0,), obs_high=(2.0,), n_actions=3, alpha=0.2,
                          gamma=0.95, epsilon_decay_steps=6_000, eval_every=5,
                          stop_on_success=False)
    res = train_qlearning(task, [[1.0], [0.5]], seeds=[0, 1], config=cfg, progress=False)
    assert res.success.all()
    for q, bins, actions in res.weights:
        pol = fc.TabularPolicy(q, bins, actions, observation="identity")
        u = pol(x0 * np.array([[0.75], [1.25]]))[:, 0]      # cells on the way to 0
        np.testing.assert_array_equal(u, [-np.sign(x0)] * 2)


def test_lockstep_equals_separate():
    task = _integrator_task()
    cfg = QLearningConfig(total_steps=2000, observation="identity", bins=(8,),
                          obs_low=(-2.0,), obs_high=(2.0,), n_actions=3,
                          stop_on_success=False)
    both = train_qlearning(task, [[1.0], [2.0]], seeds=[3, 4], config=cfg, progress=False)
    one = train_qlearning(task, [[2.0]], seeds=[4], config=cfg, progress=False)
    np.testing.assert_array_equal(both.weights[1][0], one.weights[0][0])


def test_pendulum_tables_become_tabular_policies():
    task = pendulum.swingup_task(steps=20, success_time=0.5)
    cfg = QLearningConfig(total_steps=400, bins=(9, 7))
    bank, report = fc.train_policies(task, [[6.0, 0.5], [8.0, 2.5]], algo="qlearning",
                                     config=cfg, progress=False)
    assert len(bank) == 2 and all(isinstance(p, fc.TabularPolicy) for p in bank)
    assert bank.act(np.array([[np.pi, 0.0]])).shape == (2, 1, 1)
    assert report.algo == "qlearning" and bank[1].metadata["center"] == {"l": 8.0, "m": 2.5}


def test_config_validation():
    with pytest.raises(fc.FerlValueError, match="one entry per observation axis"):
        QLearningConfig(bins=(3, 3, 3))
    with pytest.raises(fc.FerlValueError, match="epsilon_end"):
        QLearningConfig(epsilon_end=2.0)
    with pytest.raises(fc.FerlValueError, match="observation"):
        QLearningConfig(observation="nope")


def test_both_trainers_return_one_result_type():
    """DDPG and Q-learning return the same dataclass; ``algo`` and ``weights`` tell them apart."""
    from ferl_ctrl.rl import DDPGConfig, TrainResult, train_ddpg

    task = _integrator_task()
    cfg = QLearningConfig(total_steps=200, observation="identity", bins=(8,),
                          obs_low=(-2.0,), obs_high=(2.0,), n_actions=3, stop_on_success=False)
    q = train_qlearning(task, [[1.0]], seeds=[0], config=cfg, progress=False)
    d = train_ddpg(task, [[1.0]], [0], DDPGConfig(total_steps=80, learning_starts=40,
                                                  batch_size=8), progress=False)
    assert type(q) is type(d) is TrainResult
    assert (q.algo, d.algo) == ("qlearning", "ddpg")
    assert isinstance(q.weights[0], tuple) and isinstance(d.weights[0], dict)
    assert q.env_steps.shape == d.env_steps.shape == (1,)


def test_exploring_starts_draw_from_the_box_and_only_when_asked():
    from ferl_ctrl.rl.qlearning import _episode_starts

    task = _integrator_task(1.2)
    cfg = QLearningConfig(observation="identity", bins=(8,), obs_low=(-2.0,), obs_high=(2.0,),
                          exploring_starts=0.5, start_low=(-0.5,), start_high=(0.25,))
    rngs = [np.random.default_rng(s) for s in range(4)]
    starts = np.concatenate([_episode_starts(cfg, task, rngs) for _ in range(500)])
    moved = starts[:, 0] != 1.2
    # each start is x0 with probability 1/2, else uniform in [-0.5, 0.25]
    assert 0.43 < moved.mean() < 0.57                   # 2000 draws: > 4 sigma either side
    assert starts[moved].min() >= -0.5 and starts[moved].max() <= 0.25
    assert abs(np.mean(starts[moved]) - (-0.125)) < 0.02
    again = [np.random.default_rng(s) for s in range(4)]
    np.testing.assert_array_equal(_episode_starts(cfg, task, again), starts[:4])   # seeded
    off = QLearningConfig(observation="identity", bins=(8,), obs_low=(-2.0,), obs_high=(2.0,))
    assert np.all(_episode_starts(off, task, rngs) == 1.2)


def test_exploring_starts_train_the_cells_a_swing_up_never_reaches():
    task = pendulum.swingup_task(u_max=50.0, steps=40, success_time=0.5)  # 2 s: never upright
    base = dict(total_steps=4_000, bins=(15, 15), stop_on_success=False, eval_every=100)
    upright = (7, 7)                                        # the cell holding theta = 0, omega = 0
    plain = train_qlearning(task, [[7.0, 1.5]], seeds=[0], progress=False,
                            config=QLearningConfig(**base))
    explored = train_qlearning(task, [[7.0, 1.5]], seeds=[0], progress=False,
                               config=QLearningConfig(exploring_starts=1.0,
                                                      start_low=(-0.2, -0.3),
                                                      start_high=(0.2, 0.3), **base))
    q_plain, q_explored = plain.weights[0][0], explored.weights[0][0]
    assert np.all(q_plain[upright] == 0.0)                  # never visited
    assert np.any(q_explored[upright] != 0.0)


@pytest.mark.parametrize("kw, match", [
    ({"exploring_starts": 1.5}, "exploring_starts"),
    ({"exploring_starts": True}, "exploring_starts"),
    ({"start_low": (1.0, 0.0), "start_high": (0.0, 1.0)}, "start_low <= start_high"),
    ({"start_low": (float("nan"), 0.0)}, "finite"),
])
def test_exploring_start_settings_are_checked(kw, match):
    with pytest.raises(fc.FerlValueError, match=match):
        QLearningConfig(**kw)

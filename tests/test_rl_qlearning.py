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
                          stop_on_success=False, n_envs=1, n_step=1, exploring_starts=0.0,
                          bin_power=1.0, shaping=0.0)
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
                          stop_on_success=False, n_envs=8, start_low=(-2.0,),
                          start_high=(2.0,), shaping=0.0)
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
                          obs_low=(-2.0,), obs_high=(2.0,), n_actions=3, stop_on_success=False,
                          exploring_starts=0.0, shaping=0.0)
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
                          exploring_starts=0.5, start_low=(-0.5,), start_high=(0.25,),
                          n_envs=1)
    rngs = [np.random.default_rng(s) for s in range(4)]
    starts = np.concatenate([_episode_starts(cfg, task, rngs) for _ in range(500)])
    moved = starts[:, 0] != 1.2
    # each start is x0 with probability 1/2, else uniform in [-0.5, 0.25]
    assert 0.43 < moved.mean() < 0.57                   # 2000 draws: > 4 sigma either side
    assert starts[moved].min() >= -0.5 and starts[moved].max() <= 0.25
    assert abs(np.mean(starts[moved]) - (-0.125)) < 0.02
    again = [np.random.default_rng(s) for s in range(4)]
    np.testing.assert_array_equal(_episode_starts(cfg, task, again), starts[:4])   # seeded
    off = QLearningConfig(observation="identity", bins=(8,), obs_low=(-2.0,), obs_high=(2.0,),
                          exploring_starts=0.0)
    assert np.all(_episode_starts(off, task, rngs) == 1.2)


def test_exploring_starts_train_the_cells_a_swing_up_never_reaches():
    task = pendulum.swingup_task(u_max=50.0, steps=40, success_time=0.5)  # 2 s: never upright
    base = dict(total_steps=4_000, bins=(15, 15), stop_on_success=False, eval_every=100,
                bin_power=1.0)
    upright = (7, 7)                                        # the cell holding theta = 0, omega = 0
    plain = train_qlearning(task, [[7.0, 1.5]], seeds=[0], progress=False,
                            config=QLearningConfig(exploring_starts=0.0, **base))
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


def _still_task(steps=40):
    """x' = 0: the state never moves from x0 = 1, every reward is -x0^2 = -1."""
    x, u, p = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    plant = fc.Plant("still", x, u, p, 0.0 * p[0] * u[0], state_names=("x",),
                     input_names=("u",), param_names=("k",), default_params={"k": 1.0},
                     default_space=fc.ParameterSpace(k=(0.5, 2.0)), dt=0.1, substeps=1,
                     input_bounds=(-1.0, 1.0))
    return Task("still", plant, x0=[1.0], steps=steps, observation="identity",
                state_cost=[1.0], input_cost=[0.0], success_tol=0.15, success_window=1)


@pytest.mark.parametrize("n_step", [1, 3, 7])
def test_n_step_returns_converge_to_the_discounted_value(n_step):
    # One cell, reward -1 forever: Q* = -1 / (1 - gamma) for every action, whatever n.
    # A wrong discount or a missing reward in the n-step return moves the fixed point.
    cfg = QLearningConfig(total_steps=4_000, observation="identity", bins=(2,),
                          obs_low=(-2.0,), obs_high=(2.0,), n_actions=2, alpha=0.5, gamma=0.8,
                          n_step=n_step, n_envs=4, exploring_starts=0.0, shaping=0.0,
                          stop_on_success=False, eval_every=1000)
    res = train_qlearning(_still_task(), [[1.0]], seeds=[0], config=cfg, progress=False)
    q = res.weights[0][0]
    np.testing.assert_allclose(q[1], -1.0 / (1 - 0.8), rtol=1e-6)
    assert np.all(q[0] == 0.0)                                 # the cell never visited


def test_short_episodes_flush_their_n_step_returns():
    # n_step longer than the episode: every pair gets the return of the rest of its episode
    # bootstrapped from the last state, so the value still converges to -1 / (1 - gamma).
    task = _still_task(steps=3)
    cfg = QLearningConfig(total_steps=6_000, observation="identity", bins=(2,),
                          obs_low=(-2.0,), obs_high=(2.0,), n_actions=2, alpha=0.5, gamma=0.8,
                          n_step=10, n_envs=2, exploring_starts=0.0, stop_on_success=False,
                          eval_every=1000, shaping=0.0)
    q = train_qlearning(task, [[1.0]], seeds=[0], config=cfg, progress=False).weights[0][0]
    np.testing.assert_allclose(q[1], -5.0, rtol=1e-6)


def test_duplicate_pairs_move_by_their_mean_error():
    from ferl_ctrl.rl.qlearning import _update

    q = np.zeros(4)
    _update(q, np.array([1, 1, 1, 3]), np.array([1.0, 2.0, 6.0, -4.0]), 0.5)
    np.testing.assert_allclose(q, [0.0, 1.5, 0.0, -2.0])       # (1 + 2 + 6) / 3 * 0.5


def test_reference_check_a_light_pendulum_swings_up():
    """The reference check: a light pendulum with a high torque ratio (u_max / (m g l) = 1.7,
    one swing), where tabular Q-learning is known to work: the learner swings it up
    from hanging and holds it, and its table becomes a TabularPolicy that does the same."""
    task = pendulum.swingup_task(u_max=50.0, observation="pendulum_wrap")
    cfg = QLearningConfig(total_steps=1_024_000, epsilon_decay_steps=500_000, eval_every=4,
                          stop_on_success=True)
    res = train_qlearning(task, [[6.0, 0.5]], seeds=[0], config=cfg, progress=False)
    assert res.success.all() and 0 < res.steps_to_success[0] <= 1_024_000
    pol = fc.TabularPolicy(*res.weights[0], observation="pendulum_wrap")
    x = np.array([[np.pi, 0.0]])
    thetas = []
    for _ in range(task.steps):
        x = task.plant.step(x, pol(x), [6.0, 0.5])
        thetas.append(pendulum.wrap(x[0, 0]))
    assert np.max(np.abs(thetas[-100:])) <= 0.1


def test_energy_potential_is_the_energy_gap_and_needs_a_pendulum():
    from ferl_ctrl.rl.qlearning import energy_potential

    plant = pendulum.plant()
    p = np.array([[7.0, 2.0]] * 3)
    x = np.array([[np.pi, 0.0], [0.0, 0.0], [np.pi / 2, 0.0]])
    np.testing.assert_allclose(energy_potential(plant, x, p), [-1.0, 0.0, -0.5], atol=1e-12)
    with pytest.raises(fc.FerlValueError, match="pendulum"):
        energy_potential(_integrator_task().plant, np.zeros((1, 1)), np.ones((1, 1)))
    cfg = QLearningConfig(total_steps=200, observation="identity", bins=(8,), obs_low=(-2.0,),
                          obs_high=(2.0,), shaping=10.0, start_low=(-1.0,), start_high=(1.0,))
    with pytest.raises(fc.FerlValueError, match="pendulum"):
        train_qlearning(_integrator_task(), [[1.0]], seeds=[0], config=cfg, progress=False)


@pytest.mark.parametrize("kw, match", [
    ({"n_step": 0}, "n_step.*0"),
    ({"n_envs": 0}, "n_envs.*0"),
    ({"shaping": -1.0}, "shaping.*-1"),
    ({"n_step": 2.5}, "n_step"),
])
def test_new_settings_are_checked(kw, match):
    with pytest.raises((fc.FerlValueError, fc.FerlArgument), match=match):
        QLearningConfig(**kw)


@pytest.mark.slow
def test_heavy_centres_of_the_paper_box_swing_up():
    """The three heaviest centres of the paper's K = 10 partition (torque ratio
    u_max / (m g l) 0.39, 0.33 and 0.30: two to three energy pumps) swing up from hanging
    with the default settings and the trials' budget, as the same agents of trial seed 0
    (docs/results/trials-c10-q3) did: training does not depend on the evaluation plants,
    and agents train alike alone or in a group, so these are those agents."""
    from ferl_ctrl.rl import agent_seed

    task = pendulum.swingup_task(u_max=50.0, observation="pendulum_wrap")
    centres = [[7.305458038813573, 1.8054580412878631], [6.904393016586646, 2.226108928666698],
               [7.724497274456892, 2.2244972744943814]]
    cfg = QLearningConfig(total_steps=10_000_000, stop_on_success=True)
    res = train_qlearning(task, centres, seeds=[agent_seed(0, k, 0) for k in (1, 5, 7)],
                          config=cfg, progress=False)
    assert res.success.tolist() == [True, True, True]
    assert np.all(res.plant_offset[:, 0] <= 0.1)

"""Gymnasium environments: check_env, determinism, options, vectorised stepping."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import PlantEnv, VecPlantEnv


@pytest.fixture(scope="module")
def task():
    return pendulum.swingup_task()


@pytest.mark.parametrize("kind", ["default", "wrap", "dr"])
def test_check_env_without_warnings(kind):
    task = pendulum.swingup_task(observation="pendulum_wrap" if kind == "wrap" else
                                 "pendulum_cos_sin")
    env = PlantEnv(task, space=pendulum.default_space() if kind == "dr" else None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert [str(w.message) for w in caught] == []


def _episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
    return np.array(out), np.array(rewards), info


def test_same_seed_same_rollout(task):
    actions = np.random.default_rng(0).uniform(-1, 1, (50, 1)).astype(np.float32)
    env = PlantEnv(task, space=pendulum.default_space())
    o1, r1, i1 = _episode(env, 7, actions)
    o2, r2, i2 = _episode(PlantEnv(task, space=pendulum.default_space()), 7, actions)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert i1 == i2
    _, _, i3 = _episode(env, 8, actions)
    assert i3 != i1


def test_episode_length_reward_and_scaling(task):
    env = PlantEnv(task, params={"l": 7.0, "m": 2.0})
    env.reset()
    for t in range(task.steps):
        obs, r, term, trunc, info = env.step(np.array([2.0], np.float32))  # clipped to 1
        assert not term and trunc == (t == task.steps - 1)
    assert info["u"][0] == pytest.approx(30.0)
    x = env.state
    theta = np.mod(x[0] + np.pi, 2 * np.pi) - np.pi
    assert r == pytest.approx(-(theta**2 + 0.1 * x[1] ** 2 + 1e-4 * 30.0**2))


def test_reset_options(task):
    env = PlantEnv(task)
    obs, info = env.reset(options={"params": {"l": 6.5, "m": 2.0}, "x0": [0.1, 0.2]})
    assert info["params"] == {"l": 6.5, "m": 2.0}
    np.testing.assert_allclose(obs, [np.cos(0.1), np.sin(0.1), 0.2], rtol=1e-6)
    obs, info = env.reset()            # options persist until changed
    assert info["params"] == {"l": 6.5, "m": 2.0}
    with pytest.raises(fc.FerlArgument, match="accepted"):
        env.reset(options={"mass": 1.0})
    with pytest.raises(fc.FerlDimension, match="unknown parameter"):
        env.reset(options={"params": {"mass": 1.0}})
    with pytest.raises(fc.FerlValueError, match="> 0"):
        PlantEnv(task, params={"l": -1.0})
    with pytest.raises(fc.FerlDimension, match="action"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(fc.FerlArgument):
        PlantEnv(task, render_mode="human")


def test_dr_samples_within_space(task):
    space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    env = PlantEnv(task, space=space)
    env.reset(seed=0)
    drawn = np.array([list(env.reset()[1]["params"].values()) for _ in range(200)])
    assert space.contains(drawn).all()
    assert drawn.std(axis=0).min() > 0.3       # really spread over the box
    with pytest.raises(fc.FerlDimension):
        PlantEnv(task, space=fc.ParameterSpace(m=(0.5, 2.5), l=(6.0, 8.0)))


def test_vec_env_matches_single_envs(task):
    params = np.array([[6.0, 0.5], [7.0, 1.0], [8.0, 2.5]])
    vec = VecPlantEnv(task, params)
    singles = [PlantEnv(task, params=p) for p in params]
    obs, info = vec.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (3, task.n_obs)
    np.testing.assert_array_equal(info["params"], params)
    single_obs = [e.reset()[0] for e in singles]
    np.testing.assert_array_equal(obs, single_obs)
    rng = np.random.default_rng(1)
    for _ in range(30):
        a = rng.uniform(-1, 1, (3, 1)).astype(np.float32)
        obs, r, term, trunc, info = vec.step(a)
        assert not term.any() and not trunc.any()
        for k, e in enumerate(singles):
            o, rk, tk, uk, ik = e.step(a[k])
            assert rk == pytest.approx(r[k], rel=1e-12)
            np.testing.assert_array_equal(o, obs[k])
            np.testing.assert_array_equal(ik["u"], info["u"][k])
    with pytest.raises(fc.FerlDimension):
        vec.reset(options={"params": params[:2]})
    with pytest.raises(fc.FerlArgument, match="accepted"):
        vec.reset(options={"mass": 1.0})


def test_vec_env_raw_batch_loop_is_the_gymnasium_one_unclipped(task):
    """The trainers' reset_batch / step_batch give the same trajectory in float64."""
    params = np.array([[6.0, 0.5], [8.0, 2.5]])
    raw, gym_env = VecPlantEnv(task, params), VecPlantEnv(task, params)
    o_raw = raw.reset_batch()
    o_gym, _ = gym_env.reset()
    np.testing.assert_array_equal(o_raw.astype(np.float32), o_gym)
    a = np.full((2, 1), 0.5, np.float32)
    o_raw, r_raw, t_raw = raw.step_batch(a)
    o_gym, r_gym, _, t_gym, _ = gym_env.step(a)
    assert o_raw.dtype == np.float64 and t_raw is False and not t_gym.any()
    np.testing.assert_array_equal(o_raw.astype(np.float32), o_gym)
    np.testing.assert_array_equal(r_raw, r_gym)
    with pytest.raises(fc.FerlDimension):
        raw.reset_batch(params=params[:1])


def test_vec_env_truncates_then_autoresets_next_step():
    from ferl_ctrl.models import pendulum

    task = pendulum.swingup_task(steps=3, success_time=0.05)
    env = VecPlantEnv(task, [[6.0, 0.5], [8.0, 2.5]])
    first, _ = env.reset(seed=1)
    a = np.ones((2, 1), np.float32)
    truncs = [env.step(a)[3].tolist() for _ in range(3)]
    assert truncs == [[False, False], [False, False], [True, True]]
    obs, r, term, trunc, info = env.step(a)         # next-step autoreset: actions ignored
    np.testing.assert_array_equal(obs, first)
    assert r.tolist() == [0.0, 0.0] and not term.any() and not trunc.any() and info == {}
    obs, *_ = env.step(a)                           # a new episode's first step
    assert not np.array_equal(obs, first)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_gymnasium_vector_wrapper_counts_the_episodes():
    """Gymnasium's own RecordEpisodeStatistics sees K episodes of task.steps steps whose
    returns are the sums of the rewards, and a new episode after the autoreset."""
    from ferl_ctrl.models import pendulum

    task = pendulum.swingup_task(steps=3, success_time=0.05)
    env = gym.wrappers.vector.RecordEpisodeStatistics(
        VecPlantEnv(task, [[6.0, 0.5], [8.0, 2.5]]))
    env.reset(seed=0)
    a = np.ones((2, 1), np.float32)
    total = np.zeros(2)
    for _ in range(3):
        _, r, _, _, info = env.step(a)
        total += r
    assert info["episode"]["l"].tolist() == [3, 3]
    np.testing.assert_allclose(info["episode"]["r"], total)
    env.step(a)                                         # the autoreset step
    for _ in range(3):
        *_, info = env.step(a)
    np.testing.assert_allclose(info["episode"]["r"], total)   # same plants, same episode


def test_vec_env_spaces_and_bad_actions(task):
    env = VecPlantEnv(task, [[6.0, 0.5], [7.0, 1.0], [8.0, 2.5]])
    assert isinstance(env, gym.vector.VectorEnv) and env.num_envs == 3
    assert env.single_action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert env.action_space.shape == (3, 1)
    assert env.observation_space.shape == (3, task.n_obs)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert env.action_space.contains(env.action_space.sample())
    with pytest.raises(fc.FerlDimension, match=r"shape \(3, 1\)"):
        env.step(np.zeros((2, 1), np.float32))
    with pytest.raises(fc.FerlDimension, match="finite"):
        env.step(np.full((3, 1), np.nan, np.float32))
    with pytest.raises(fc.FerlValueError, match="reset"):
        VecPlantEnv(task, [[7.0, 1.0]]).step(np.zeros((1, 1), np.float32))


def test_task_pickles_through_its_factory(task):
    import pickle

    again = pickle.loads(pickle.dumps(task))
    assert again.steps == task.steps and np.array_equal(again.x0, task.x0)
    assert float(again.u_max[0]) == 30.0


def test_make_env_builds_the_plant_env_of_the_task():
    import ferl_ctrl as fc
    from ferl_ctrl.models import pendulum

    task = pendulum.swingup_task(u_max=30.0)
    a = fc.rl.make_env(task, params={"l": 7.0, "m": 1.0})
    b = fc.rl.PlantEnv(task, params={"l": 7.0, "m": 1.0})
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    np.testing.assert_array_equal(oa, ob)
    for _ in range(5):
        ra = a.step(np.array([10.0]))
        rb = b.step(np.array([10.0]))
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1] == rb[1]
    vec = fc.rl.make_env(task, params=[[7.0, 1.0], [6.5, 2.0]], vectorized=True)
    assert vec.reset(seed=0)[0].shape == (2, 3)
    with pytest.raises(fc.FerlArgument, match="task"):
        fc.rl.make_env("pendulum")
    with pytest.raises(fc.FerlValueError, match="num_envs"):
        fc.rl.make_env(task, space=pendulum.default_space(), vectorized=True)
    with pytest.raises(fc.FerlArgument, match="not both"):
        fc.rl.make_env(task, params=[[7.0, 1.0]], space=pendulum.default_space(),
                       vectorized=True, num_envs=1)
    with pytest.raises(fc.FerlArgument, match="vectorized=True"):
        fc.rl.make_env(task, num_envs=3)
    dr = fc.rl.make_env(task, space=pendulum.default_space(), vectorized=True, num_envs=3)
    assert dr.reset(seed=0)[1]["params"].shape == (3, 2)


def test_vec_env_domain_randomisation_redraws_at_every_reset():
    """With space=, each reset (and the next-step autoreset) draws K new plants from the box
    with the seeded generator; each environment then steps as a PlantEnv of its plant."""
    from ferl_ctrl.models import pendulum

    task = pendulum.swingup_task(steps=3, success_time=0.05)
    space = pendulum.default_space()
    env = VecPlantEnv(task, space=space, num_envs=4)
    _, info = env.reset(seed=7)
    first = info["params"]
    assert first.shape == (4, 2) and space.contains(first).all()
    assert len(np.unique(first[:, 0])) == 4
    again = VecPlantEnv(task, space=space, num_envs=4)
    np.testing.assert_array_equal(again.reset(seed=7)[1]["params"], first)
    singles = [PlantEnv(task, params=p) for p in first]
    for e in singles:
        e.reset()
    a = np.linspace(-1, 1, 4, dtype=np.float32).reshape(4, 1)
    for _ in range(3):
        obs, r, *_ = env.step(a)
        for k, e in enumerate(singles):
            o, rk, *_ = e.step(a[k])
            np.testing.assert_array_equal(o, obs[k])
            assert rk == pytest.approx(r[k], rel=1e-12)
    env.step(a)                                          # autoreset: new plants
    assert space.contains(env.params).all() and not np.array_equal(env.params, first)
    _, info = env.reset(options={"params": first})       # explicit rows win over the draw
    np.testing.assert_array_equal(info["params"], first)
    with pytest.raises(fc.FerlValueError, match="num_envs"):
        VecPlantEnv(task, space=space, num_envs=0)
    with pytest.raises(fc.FerlArgument, match="ParameterSpace"):
        VecPlantEnv(task, space=[(6, 8), (0.5, 2.5)], num_envs=2)
    with pytest.raises(fc.FerlArgument, match="params"):
        VecPlantEnv(task)
    with pytest.raises(fc.FerlDimension, match="num_envs=3"):
        VecPlantEnv(task, [[7.0, 1.0]], num_envs=3)

"""Tasks stated by names (issue 29, item 4): success states, target, start distribution.

Oracle: the shipped pendulum swing-up task, which the same task stated by names must
reproduce number for number.
"""

import subprocess
import sys

import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl.task import Task


def _swingup_by_names(**kw):
    return Task.from_names(pendulum.plant(u_max=50.0), "theta", x0={"theta": np.pi},
                           window=100, state_cost={"theta": 1.0, "omega": 0.1}, **kw)


def test_the_swingup_by_names_is_the_shipped_task():
    ours, ref = _swingup_by_names(), pendulum.swingup_task(u_max=50.0)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(30, 2)) * 4
    u = rng.normal(size=(30, 1)) * 40
    np.testing.assert_array_equal(ours.observe(x), ref.observe(x))
    np.testing.assert_array_equal(ours.reward(x, u), ref.reward(x, u))
    states = rng.normal(size=(30, 401, 2)) * 3
    np.testing.assert_array_equal(ours.final_offset(states), ref.final_offset(states))
    assert (ours.steps, ours.success_tol, ours.success_window, ours.n_obs) == \
        (ref.steps, ref.success_tol, ref.success_window, ref.n_obs)
    np.testing.assert_array_equal(ours.x0, ref.x0)


def test_target_and_several_success_states_closed_form():
    sys = ct.ss([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 0, states=["p", "v"],
                outputs=["p", "v"], inputs=["F"])
    task = Task.from_names(fc.as_plant(sys, dt=0.1), ["p", "v"], target={"p": 1.0}, tol=0.05,
                           window=2, steps=4)
    assert task.observation == "identity" and task.success_states == (0, 1)
    states = np.array([[[0, 0], [0, 0], [0, 0], [1.02, 0.01], [0.99, -0.03]]], float)
    np.testing.assert_allclose(task.final_offset(states), [0.03])
    assert task.success(states).tolist() == [True]
    np.testing.assert_allclose(task.reward(np.array([[2.0, 1.0]]), np.zeros((1, 1))),
                               [-(1.0 * 1.0 + 1.0 * 1.0)])


def test_start_distribution_draws_are_seeded_and_inside_the_box():
    task = _swingup_by_names(start={"theta": (-np.pi, np.pi), "omega": (-1.0, 1.0)})
    assert task.random_start
    x = task.sample_x0(500, 1)
    assert np.all(np.abs(x[:, 0]) <= np.pi) and np.all(np.abs(x[:, 1]) <= 1.0)
    np.testing.assert_array_equal(x, task.sample_x0(500, 1))
    np.testing.assert_array_equal(task.start_states(4), task.start_states(4))
    env = fc.rl.make_env(task, params={"l": 7.0, "m": 1.0})
    a = env.reset(seed=3)[0]
    b = env.reset()[0]
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(env.reset(seed=3)[0], a)
    fixed = pendulum.swingup_task(u_max=50.0)
    assert not fixed.random_start and np.all(fixed.sample_x0(3) == fixed.x0)


def test_validity_map_and_refinement_rollouts_start_from_the_distribution():
    task = Task.from_names(pendulum.plant(), "theta", start={"theta": (-0.5, 0.5)}, steps=40)
    seen = []

    def spy(x):
        if not seen:
            seen.append(np.array(x))
        return np.zeros((len(x), 1))
    pol = fc.CallablePolicy(spy, 1, u_max=50.0)
    fc.build_validity_map(task, [pol], plants=8, k=1)
    first = seen[0]
    assert first.shape == (8, 2) and np.ptp(first[:, 0]) > 0.1
    assert np.all(np.abs(first[:, 0]) <= 0.5)


def test_training_on_a_task_by_names_records_the_sample_time():
    task = Task.from_names(pendulum.plant(dt=0.05), "theta", start={"theta": (-0.3, 0.3)},
                           steps=10)
    cfg = fc.rl.DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    bank, _ = fc.train_policies(task, [[7.0, 1.0]], config=cfg, progress=False, validation=2)
    assert bank[0].metadata["dt"] == 0.05 and bank[0].observation == "cos_sin[0]"
    part = fc.FuzzyPartition([[7.0, 1.0]], space=pendulum.default_space())
    assert fc.FuzzyEnsemble(bank, part).dt == 0.05


def test_a_cos_sin_observation_loads_in_a_fresh_process(tmp_path):
    pol = fc.LinearPolicy([[1.0, 2.0, 3.0]], observation="cos_sin[0]")
    fc.PolicyBank([pol]).save(tmp_path / "bank")
    code = ("import numpy as np, ferl_ctrl as fc; b = fc.PolicyBank.load({!r}); "
            "print(b.act(np.array([[0.0, 1.0]]))[0, 0, 0])".format(str(tmp_path / "bank")))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert float(out.stdout) == pytest.approx(-(1.0 + 0.0 + 3.0))


@pytest.mark.parametrize("kw, err", [
    (dict(success="nope"), fc.FerlDimension),
    (dict(success="theta", start={"theta": 3.0}), fc.FerlArgument),
    (dict(success="theta", tol=-1.0), fc.FerlValueError),
    (dict(success="theta", state_cost={"x": 1.0}), fc.FerlDimension),
])
def test_bad_names_are_typed_errors(kw, err):
    with pytest.raises(err):
        Task.from_names(pendulum.plant(), **kw)

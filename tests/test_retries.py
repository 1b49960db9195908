"""train_policies(retries=...): centres that fail validation are retrained with new seeds."""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig
from ferl_ctrl.rl.train import _merge_retry

SPACE = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
CFG = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)


@pytest.fixture(scope="module")
def part():
    return fc.fcm(SPACE.grid(12), 3, space=SPACE, seed=0)


@pytest.fixture(scope="module")
def task():
    return pendulum.swingup_task(steps=20, success_time=0.5)


def test_failed_centres_are_retrained_on_the_same_plants(task, part, tmp_path):
    # 40 steps never swing up: every centre fails and is retried twice
    bank, rep = fc.train_policies(task, part, config=CFG, validation=3, retries=2,
                                  progress=False, checkpoint_dir=tmp_path)
    assert rep.retries.tolist() == [2, 2, 2]
    assert rep.seeds.shape == rep.success.shape == (3, 3)
    assert rep.plant_success.shape == (3, 3, 4)
    assert len(set(rep.seeds.ravel().tolist())) == 9                 # fresh seeds every round
    assert rep.env_steps.sum() == 9 * 40                             # the cost of all rounds
    assert {p.metadata["seed"] for p in bank} <= set(rep.seeds.ravel().tolist())
    assert (tmp_path / "retry1").is_dir() and (tmp_path / "retry2").is_dir()
    assert [row["retries"] for row in rep.per_center()] == [2, 2, 2]
    # the retries were validated on the same plants as the first round
    _, one = fc.train_policies(task, part, config=CFG, validation=3, retries=0,
                               progress=False, subset=[1])
    np.testing.assert_array_equal(one.eval_params[0], rep.eval_params[1])
    assert rep.retries.dtype.kind == "i"


def test_no_retry_when_none_asked_or_all_pass(task, part):
    _, none = fc.train_policies(task, part, config=CFG, validation=2, retries=0,
                                progress=False)
    _, low = fc.train_policies(task, part, config=CFG, validation=2, retry_below=0.0,
                               progress=False)
    assert none.retries.tolist() == low.retries.tolist() == [0, 0, 0]
    assert none.seeds.shape == low.seeds.shape == (3, 1)
    np.testing.assert_array_equal(none.seeds, low.seeds)           # round 0 is unchanged


def test_retries_are_refused_when_bad(task, part):
    with pytest.raises(fc.FerlValueError, match="retries.*-1"):
        fc.train_policies(task, part, config=CFG, retries=-1)
    with pytest.raises(fc.FerlValueError, match="retry_below.*1.5"):
        fc.train_policies(task, part, config=CFG, retry_below=1.5)
    with pytest.raises(fc.FerlError, match="retries"):
        fc.train_policies(task, part, config=CFG, retries=1.5)


def _report(success, ret, seeds):
    """A TrainingReport of K centres, one agent each, with given per-plant success."""
    success = np.asarray(success, dtype=bool)
    K, E = success.shape
    return fc.rl.TrainingReport(
        algo="ddpg", centers=np.zeros((K, 2)), param_names=("l", "m"),
        seeds=np.asarray(seeds).reshape(K, 1), success=success.all(1)[:, None],
        steps_to_success=np.full((K, 1), -1), best_return=np.asarray(ret, float)[:, None],
        env_steps=np.full((K, 1), 10), chosen=np.zeros(K, dtype=int), wall_time=0.0,
        config={}, executor="serial", history=[[[]] for _ in range(K)],
        eval_params=np.zeros((K, E, 2)), plant_success=success[:, None, :],
        plant_offset=np.zeros((K, 1, E)),
    )


def _bank(tags):
    return fc.PolicyBank([fc.LinearPolicy([[1.0, 1.0]], u_max=1.0, metadata={"tag": t})
                          for t in tags])


def test_merge_keeps_the_better_agent_by_fraction_then_return():
    old = _report([[1, 1, 1], [1, 0, 0], [1, 1, 0]], [-5.0, -1.0, -2.0], [1, 2, 3])
    # retried centres 1 and 2: centre 1's new agent passes more plants (kept) though its
    # return is worse; centre 2's passes fewer (the old agent stays)
    new = _report([[1, 1, 0], [1, 0, 0]], [-9.0, -0.5], [4, 5])
    bank, rep = _merge_retry(_bank("abc"), old, _bank("de"), new, np.array([1, 2]), CFG)
    assert [p.metadata["tag"] for p in bank] == ["a", "d", "c"]
    assert rep.chosen.tolist() == [0, 1, 0]
    assert rep.seeds.tolist() == [[1, -1], [2, 4], [3, 5]]
    assert rep.env_steps.tolist() == [[10, 0], [10, 10], [10, 10]]
    assert not rep.plant_success[0, 1].any() and np.isnan(rep.best_return[0, 1])
    # a tie on the fraction goes to the better return
    tie = _report([[1, 0, 0]], [-0.1], [6])
    bank2, rep2 = _merge_retry(_bank("abc"), old, _bank("f"), tie, np.array([1]), CFG)
    assert [p.metadata["tag"] for p in bank2] == ["a", "f", "c"] and rep2.chosen[1] == 1


def test_merge_breaks_a_success_tie_by_the_share_held_precisely():
    """Same success share: the agent holding more plants within hold_tol wins over the return."""
    old = _report([[1, 1, 1]], [-1.0], [1])
    old.plant_offset[:] = [[[0.02, 0.08, 0.09]]]            # one plant within 0.05 rad
    new = _report([[1, 1, 1]], [-3.0], [2])
    new.plant_offset[:] = [[[0.02, 0.03, 0.04]]]            # all three, worse return
    bank, rep = _merge_retry(_bank("a"), old, _bank("b"), new, np.array([0]), CFG)
    assert CFG.hold_tol == 0.05 and rep.chosen.tolist() == [1]
    off = DDPGConfig(**{**CFG.to_dict(), "hold_tol": None})
    bank, rep = _merge_retry(_bank("a"), old, _bank("b"), new, np.array([0]), off)
    assert rep.chosen.tolist() == [0]                       # no hold key: the return decides

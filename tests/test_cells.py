"""Cell sampling, cell validation and best-snapshot selection of the trainer."""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.cells import sample_cells
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, LockstepDDPG

SPACE = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


@pytest.fixture(scope="module")
def part():
    return fc.fcm(SPACE.grid(12), 4, space=SPACE, seed=0)


def test_cell_plants_lie_in_their_cell_and_are_seeded(part):
    plants = sample_cells(part, 16, seed=3)
    assert plants.shape == (4, 16, 2)
    for k in range(4):
        mu = part.memberships(plants[k])
        assert np.all(mu.argmax(1) == k)                       # largest membership: centre k
        assert SPACE.contains(plants[k]).all()
    np.testing.assert_array_equal(plants, sample_cells(part, 16, seed=3))
    assert not np.array_equal(plants, sample_cells(part, 16, seed=4))
    # never a point of the paper's test grid
    grid = SPACE.grid(40)
    d = np.abs(plants.reshape(-1, 1, 2) - grid[None]).sum(-1).min(1)
    assert d.min() > 1e-9


def test_cell_sampling_is_uniform_inside_the_cell(part):
    """Cell fractions of many draws match the cell areas estimated on a fine grid."""
    fine = SPACE.grid(200)
    area = np.bincount(part.nearest(fine), minlength=4) / len(fine)
    draws = SPACE.sample(20000, seed=1)
    frac = np.bincount(part.nearest(draws), minlength=4) / len(draws)
    np.testing.assert_allclose(frac, area, atol=0.02)
    one = sample_cells(part, 2000, seed=2, cells=[1])[0]
    inside = fine[part.nearest(fine) == 1]
    tol = 0.03 * (SPACE.high - SPACE.low)
    assert np.all(np.abs(one.mean(0) - inside.mean(0)) <= tol)


def test_cell_without_volume_is_a_typed_error():
    far = fc.FuzzyPartition([[7.0, 1.5], [100.0, 100.0]], space=SPACE)
    with pytest.raises(fc.FerlValueError, match="cells \\[1\\]"):
        sample_cells(far, 2, seed=0, max_draws=5000)
    with pytest.raises(fc.FerlValueError, match="cells must be in"):
        sample_cells(far, 2, cells=[2])


def _trainer(cfg, E=3, **kw):
    task = pendulum.swingup_task(steps=20, success_time=0.5)
    params = np.array([[6.5, 1.0], [7.5, 2.0]])
    ev = np.repeat(params[:, None], E, axis=1)
    return LockstepDDPG(task, params, [0, 1], cfg, eval_params=ev, **kw)


def test_best_snapshot_is_kept_by_fraction_then_return():
    cfg = DDPGConfig(total_steps=200, learning_starts=20, batch_size=8, patience=0)
    tr = _trainer(cfg)
    off = np.zeros((2, 3))
    scores = [  # (returns, per-plant success) of three evaluations
        (np.array([-5.0, -5.0]), np.array([[1, 0, 0], [1, 1, 0]], bool)),
        (np.array([-9.0, -1.0]), np.array([[1, 1, 0], [1, 0, 0]], bool)),   # agent 0 better
        (np.array([-2.0, -3.0]), np.array([[1, 1, 0], [1, 1, 0]], bool)),   # both: same frac
    ]
    kept = []
    for ret, ok in scores:
        tr.train_episode()
        tr._after_evaluation(ret, ok, off)
        kept.append([tr._snapshot(j)["actor.W0"].copy() for j in range(2)])
    res = tr.result()
    # agent 0: evaluation 3 (2/3 at return -2 beats 2/3 at -9); agent 1: evaluation 3 (-3 > -5)
    np.testing.assert_array_equal(res.weights[0]["actor.W0"], kept[2][0])
    np.testing.assert_array_equal(res.weights[1]["actor.W0"], kept[2][1])
    np.testing.assert_allclose(res.success_fraction, [2 / 3, 2 / 3])
    np.testing.assert_allclose(res.best_return, [-2.0, -3.0])
    assert not res.success.any() and tr.active.tolist() == [0, 1]   # patience 0: never stops
    # a worse later evaluation does not replace the kept snapshot
    tr.train_episode()
    tr._after_evaluation(np.array([-0.1, -0.1]), np.zeros((2, 3), bool), off)
    np.testing.assert_array_equal(tr.result().weights[0]["actor.W0"], kept[2][0])


def test_patience_stops_an_agent_after_a_streak_at_full_success():
    cfg = DDPGConfig(total_steps=400, learning_starts=20, batch_size=8, patience=2)
    tr = _trainer(cfg, E=2)
    full, half = np.ones((2, 2), bool), np.array([[1, 1], [1, 0]], bool)
    off = np.zeros((2, 2))
    tr.train_episode()
    tr._after_evaluation(np.array([-1.0, -1.0]), full, off)       # streaks 1, 1
    assert tr.active.tolist() == [0, 1]
    tr.train_episode()
    tr._after_evaluation(np.array([-1.0, -1.0]), half, off)       # streaks 2, 0 -> agent 0 stops
    assert tr.active.tolist() == [1]
    res = tr.result()
    assert res.success.tolist() == [True, True]                   # agent 1 passed once
    assert res.steps_to_success.tolist() == [20, 20]


def test_train_on_cell_draws_each_episode_from_the_pool():
    cfg = DDPGConfig(total_steps=100, learning_starts=20, batch_size=8)
    pool = np.stack([SPACE.sample(5, seed=0), SPACE.sample(5, seed=1)])
    tr = _trainer(cfg, train_pool=pool)
    seen = [[], []]
    for _ in range(4):
        tr.train_episode()
        for k in range(2):
            seen[k].append(tuple(tr.env.params[k]))
    for k in range(2):
        assert all(any(np.allclose(s, p) for p in pool[k]) for s in seen[k])
        assert len(set(seen[k])) > 1                               # not stuck on one plant
    with pytest.raises(fc.FerlDimension, match="train_pool"):
        _trainer(cfg, train_pool=pool[:, :, :1])


def test_too_small_budget_is_refused():
    with pytest.raises(fc.FerlValueError, match="less than one episode"):
        _trainer(DDPGConfig(total_steps=5, learning_starts=0, batch_size=4))


def test_train_policies_validates_on_the_cell(part):
    task = pendulum.swingup_task(steps=20, success_time=0.5)
    cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    bank, rep = fc.train_policies(task, part, config=cfg, seeds_per_center=2, validation=5,
                                  progress=False, retries=0)
    assert rep.eval_params.shape == (4, 6, 2)
    np.testing.assert_array_equal(rep.eval_params[:, 0], part.centers)   # the centre first
    for k in range(4):
        assert np.all(part.nearest(rep.eval_params[k, 1:]) == k)
    assert rep.plant_success.shape == rep.plant_offset.shape == (4, 2, 6)
    frac = rep.plant_success.mean(2)
    for k in range(4):   # kept seed: best fraction, then best return
        c = rep.chosen[k]
        assert frac[k, c] == frac[k].max()
        tied = frac[k] == frac[k].max()
        assert rep.best_return[k, c] == rep.best_return[k][tied].max()
    rows = rep.per_center()
    assert len(rows) == 4 and set(rows[0]) == {"center", "cell_success", "center_success",
                                               "env_steps", "steps_to_success", "final_offset",
                                               "retries", "kept_steps"}
    assert bank[0].metadata["validation_plants"] == 6
    # same validation plants for the same config seed, cells with train_on="cell"
    _, rep2 = fc.train_policies(task, part, config=cfg, validation=5, train_on="cell",
                                progress=False)
    np.testing.assert_array_equal(rep2.eval_params, rep.eval_params)
    assert rep2.train_on == "cell"
    with pytest.raises(fc.FerlValueError, match="train_on"):
        fc.train_policies(task, part, config=cfg, train_on="box")
    with pytest.raises(fc.FerlArgument, match="Task"):
        fc.train_policies(None, part, config=cfg)

"""DDPGConfig(budget="pooled"): the steps an early-stopping agent leaves go to the agents
still training, inside the lock-step group; "agent" (the default) is today's rule."""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig, LockstepDDPG

PARAMS = np.array([[6.0, 0.5], [7.0, 1.5], [8.0, 2.5]])
EP = 30                                   # steps per episode of the test task


pytestmark = pytest.mark.usefixtures("torch_one_thread")


def _task():
    task = pendulum.swingup_task(steps=EP, success_time=0.5)
    task.x0 = np.array([np.pi, 0.0])
    return task


def _trainer(budget, total=150, cap=2.0, params=PARAMS):
    cfg = DDPGConfig(total_steps=total, learning_starts=EP, batch_size=8, patience=0,
                     settle_after=1, budget=budget, pool_cap=cap)
    ev = np.repeat(params[:, None], 2, axis=1)
    return LockstepDDPG(_task(), params, list(range(len(params))), cfg, eval_params=ev)


def _run(tr, settle_first_at=None):
    """Train to the end; agent 0 passes its plants at episode `settle_first_at` and then
    settles (settle_after=1), the others never pass."""
    while not tr.done:
        tr.train_episode()
        n = len(tr.active)
        ok = np.zeros((n, 2), bool)
        if settle_first_at is not None and 0 in tr.active and tr.episodes >= settle_first_at:
            ok[list(tr.active).index(0)] = True
        ret = np.full(n, -100.0)        # a pass beats the snapshot once, then never again
        tr._after_evaluation(ret, ok, np.where(ok, 0.01, 1.0))
    return tr.result()


def test_agent_budget_stops_every_agent_at_total_steps():
    res = _run(_trainer("agent"), settle_first_at=2)
    assert res.env_steps.tolist() == [90, 150, 150]        # agent 0 settles after episode 3


def test_pooled_budget_gives_the_unspent_steps_to_the_agents_still_training():
    tr = _trainer("pooled")
    res = _run(tr, settle_first_at=2)
    # the group's 3 x 150 = 450 steps: agent 0 spends 90, the other two share 360 (180 each)
    assert res.env_steps.tolist() == [90, 180, 180]
    assert res.env_steps.sum() <= 3 * 150 and tr.capacity == 300


def test_pooled_budget_is_capped_per_agent():
    res = _run(_trainer("pooled", cap=1.1, params=PARAMS[:2]), settle_first_at=1)
    # agent 0 spends 60 of 2 x 150; agent 1 may take at most 1.1 x 150 = 165 -> 150 (5 episodes)
    assert res.env_steps.tolist() == [60, 150]


def test_pooled_without_early_stops_equals_the_agent_budget_bit_for_bit():
    a, b = _run(_trainer("agent")), _run(_trainer("pooled"))
    assert a.env_steps.tolist() == b.env_steps.tolist() == [150, 150, 150]
    for wa, wb in zip(a.weights, b.weights):
        for n in wa:
            assert np.array_equal(np.asarray(wa[n]), np.asarray(wb[n])), n


@pytest.mark.parametrize("kw, match", [({"budget": "shared"}, "budget"),
                                        ({"pool_cap": 0.5}, "pool_cap"),
                                        ({"pool_cap": -1.0}, "pool_cap")])
def test_bad_budget_options_are_refused(kw, match):
    with pytest.raises(fc.FerlValueError, match=match):
        DDPGConfig(**kw)


def test_dr_refuses_a_pooled_budget():
    task = _task()
    cfg = DDPGConfig(total_steps=60, learning_starts=EP, batch_size=8, budget="pooled")
    with pytest.raises(fc.FerlValueError, match="budget='agent'"):
        fc.train_policies(task, None, algo="dr", config=cfg, dr_seeds=[0, 1],
                          space=pendulum.default_space(), progress=False)

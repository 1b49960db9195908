"""DDPGConfig.precision: bfloat16 updates under autocast, float32 master weights."""

import numpy as np
import pytest
import torch

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig
from ferl_ctrl.rl.ddpg import LockstepDDPG, train_ddpg


@pytest.fixture(scope="module")
def task():
    return pendulum.swingup_task(steps=20, success_time=0.5)


def _cfg(**kw):
    return DDPGConfig(total_steps=60, learning_starts=20, batch_size=8, **kw)


def test_bfloat16_updates_keep_float32_weights_and_move_them_differently(task):
    params = [[6.0, 0.5], [8.0, 2.5]]
    f32 = train_ddpg(task, params, [0, 1], _cfg(), progress=False)
    b16 = train_ddpg(task, params, [0, 1], _cfg(precision="bfloat16"), progress=False)
    for w32, w16 in zip(f32.weights, b16.weights):
        for name in w32:
            assert w16[name].dtype == np.float32
            assert np.all(np.isfinite(w16[name]))
        # same start, same data for the first updates: close but not equal
        assert not np.array_equal(w32["actor.W0"], w16["actor.W0"])
        np.testing.assert_allclose(w32["actor.W0"], w16["actor.W0"], atol=0.05)


def test_bfloat16_passes_run_in_bfloat16_and_losses_in_float32(task, monkeypatch):
    from ferl_ctrl.rl import stacked

    seen = []
    real = stacked.stacked_linear

    def spy(x, w, b):
        out = real(x, w, b)
        seen.append(out.dtype)
        return out

    monkeypatch.setattr(stacked, "stacked_linear", spy)
    tr = LockstepDDPG(task, [[7.0, 1.5]], [3], _cfg(precision="bfloat16"))
    tr.run(progress=False)
    assert torch.bfloat16 in seen                  # the update's passes
    assert torch.float32 in seen                   # acting and the greedy evaluations
    assert all(t.dtype == torch.float32 for t in tr.p.values())


def test_bfloat16_groups_are_bit_identical_however_agents_are_grouped(task):
    """An agent trained alone equals the same agent trained beside another, bit for bit."""
    cfg = _cfg(precision="bfloat16")
    pair = train_ddpg(task, [[6.0, 0.5], [8.0, 2.5]], [4, 9], cfg, progress=False)
    alone = train_ddpg(task, [[8.0, 2.5]], [9], cfg, progress=False)
    for name, w in alone.weights[0].items():
        np.testing.assert_array_equal(w, pair.weights[1][name])


def test_unknown_precision_is_refused():
    with pytest.raises(fc.FerlValueError,
                       match=r"precision must be one of \['bfloat16', 'float32'\], got 'float16'"):
        DDPGConfig(precision="float16")

"""Slung-load tracking: reference generator, velocity inner loop, task, experiment."""

import json
import pickle
import warnings

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.exceptions import FerlArgument, FerlValueError
from ferl_ctrl.experiments import slung_load as exp
from ferl_ctrl.models import slung_load as sl
from ferl_ctrl.rl.tracking import HarmonicReference, TrackingTask


@pytest.fixture(scope="module")
def plant():
    return sl.tracking_plant()


@pytest.fixture(scope="module")
def task():
    return sl.tracking_task(L=0.75)


def _hover(plant):
    return sl.tracking_x0(plant.constants["reference"])


# ------------------------------------------------------------------ the augmented model
def test_reference_states_follow_closed_form(plant):
    res = fc.rollout(plant, lambda x, psi: np.zeros((len(x), 3)), {"L": 0.5},
                     _hover(plant), steps=300)
    t, ref = res.time, plant.constants["reference"]
    np.testing.assert_allclose(res.states[0, :, 10:13], ref.position(t), atol=1e-6)
    np.testing.assert_allclose(res.states[0, :, 13:16], ref.velocity(t), atol=1e-6)
    np.testing.assert_allclose(res.states[0, :, 16], t, atol=1e-12)


def test_hover_is_an_equilibrium_and_force_is_weight(plant):
    x0 = _hover(plant)
    x1 = plant.step(x0, np.zeros(3), {"L": 1.0})
    np.testing.assert_allclose(x1[:10], x0[:10], atol=1e-12)
    out = dict(zip(plant.output_names, plant.outputs(x0, np.zeros(3))))
    assert out["Fz"] == pytest.approx((sl.M_Q + sl.M_L) * sl.G)
    assert out["tension"] == pytest.approx(sl.M_L * sl.G)


def test_inner_loop_tracks_velocity_command(plant):
    cmd = np.array([0.3, -0.2, 0.1])
    res = fc.rollout(plant, lambda x, psi: np.tile(cmd, (len(x), 1)), {"L": 0.75},
                     _hover(plant), steps=200)
    np.testing.assert_allclose(res.states[0, -1, 5:8], cmd, atol=2e-3)
    # command saturation at v_max
    res = fc.rollout(plant, lambda x, psi: np.tile([5.0, 0, 0], (len(x), 1)), {"L": 0.75},
                     _hover(plant), steps=200)
    assert res.states[0, -1, 5] == pytest.approx(sl.V_MAX, abs=1e-2)


def test_swing_term_damps_the_load():
    x0 = sl.tracking_x0()
    x0[3] = 0.3
    amp = {}
    for ks in (0.0, sl.K_SWING):
        pl = sl.tracking_plant(k_swing=ks)
        res = fc.rollout(pl, lambda x, psi: np.zeros((len(x), 3)), {"L": 1.0}, x0, steps=200)
        amp[ks] = np.abs(res.states[0, -40:, 3]).max()
    assert amp[sl.K_SWING] < 0.5 * amp[0.0]


def test_wind_profile_matches_plant_outputs():
    wind = sl.gust_wind(start=2.0, period=1.0)
    pl = sl.tracking_plant(wind=wind)
    x = sl.tracking_x0()
    ts = np.array([0.0, 1.9, 2.5, 3.0, 4.2])
    xs = np.repeat(x[None], len(ts), axis=0)
    xs[:, 16] = ts
    out = pl.outputs(xs, np.zeros((len(ts), 3)))
    idx = [pl.output_names.index(n) for n in ("wx", "wy", "wz")]
    np.testing.assert_allclose(out[:, idx], sl.wind_force(wind, ts), atol=1e-12)
    assert np.all(out[:2, idx] == 0)


def test_valid_region_ends_episode(plant):
    x = _hover(plant)
    x[3] = 1.5
    assert not plant.is_valid(x)
    with pytest.raises(FerlValueError, match="valid region"):
        fc.rollout(plant, lambda x, psi: np.zeros((len(x), 3)), {}, x, steps=1)


# ------------------------------------------------------------------ the task
def test_observation_numpy_and_torch(task):
    import torch

    rng = np.random.default_rng(0)
    x = task.x0 + 0.5 * rng.standard_normal((5, task.plant.n_states))
    x[0, 0] += 7.0                                     # far: the error is clipped
    obs = task.observe(x)
    assert obs.shape == (5, 13)
    assert obs[0, 0] == sl.OBS_CLIP
    ot = fc.policy.OBSERVATIONS[sl.TRACKING_OBSERVATION](torch.tensor(x))
    np.testing.assert_allclose(ot.numpy(), obs, atol=1e-12)
    np.testing.assert_allclose(obs[1:, 6:9], x[1:, 13:16])


def test_reward_formula_and_bound():
    task = sl.tracking_task(penalty="square")
    x = task.x0.copy()
    x[0] += 0.1
    x[5:8] = x[13:16]                                  # no velocity error
    x[3] = 0.05
    u = np.array([0.2, 0.0, 0.0])
    e2 = 0.01
    want = -(10.0 * e2 / (1 + e2) + 0.5 * 0.05**2 + 0.01 * 0.04)
    assert task.reward(x[None], u[None])[0] == pytest.approx(want)
    far = task.x0.copy()
    far[0] += 1e3
    assert task.reward(far[None], np.zeros((1, 3)))[0] > -10.0 - 0.5 - 1e-9


def test_success_on_hand_built_trajectories(task):
    T = task.steps + 1
    s = np.repeat(task.x0[None, None], T, axis=1).repeat(3, axis=0)
    s[1, :, 0] += 0.04                                 # 4 cm off: within 5 cm
    s[2, :, 0] += 0.06
    assert task.success(s).tolist() == [True, True, False]
    s[0, -1, 0] = np.nan
    assert not task.success(s)[0]


def test_the_trainer_scores_a_tracking_task_by_its_rmse(task, monkeypatch):
    """The greedy evaluation compares final_offset with success_tol: for a tracking task that
    offset is the 3-D RMSE (the swing-up's largest angle would be the x position here)."""
    T = task.steps + 1
    s = np.repeat(task.x0[None, None], T, axis=1).repeat(2, axis=0)
    s[0, :, 1] += 0.03                                 # off in y (x, state 0, is on track)
    s[1, :, 1] += 0.06
    off = task.final_offset(s)
    assert off == pytest.approx([0.03, 0.06])
    assert task.final_offset(s, window=5) == pytest.approx([0.03, 0.06])
    assert (off <= task.success_tol).tolist() == task.success(s).tolist() == [True, False]
    from ferl_ctrl.rl import DDPGConfig, LockstepDDPG

    tr = LockstepDDPG(task, [[sl.M_Q, sl.M_L, 0.75]], [0],
                      DDPGConfig(total_steps=task.steps, learning_starts=0))
    monkeypatch.setattr(type(task.plant), "_step_batch",
                        lambda self, x, u, p, dt, *a: np.broadcast_to(s[0, 0], x.shape).copy())
    _, ok, offset = tr.evaluate()                      # every state 3 cm off in y
    assert ok.tolist() == [[True]] and offset[0, 0] == pytest.approx(0.03)


def test_env_check_determinism_and_pickle(task):
    from gymnasium.utils.env_checker import check_env

    env = fc.rl.PlantEnv(task, params={"L": 0.5})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)

    def run(seed):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        return [env.step(rng.uniform(-1, 1, 3).astype(np.float32))[1] for _ in range(20)]

    assert run(3) == run(3)
    clone = pickle.loads(pickle.dumps(task))
    assert isinstance(clone, TrackingTask)
    x = task.x0[None] + 0.1
    assert clone.reward(x, np.ones((1, 3))) == task.reward(x, np.ones((1, 3)))


def test_trainer_accepts_the_task():
    task = sl.tracking_task(steps=20, success_time=0.5)
    cfg = fc.rl.DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    bank, report = fc.train_policies(task, [[sl.M_Q, sl.M_L, 0.5], [sl.M_Q, sl.M_L, 1.0]],
                                     config=cfg, progress=False)
    assert len(bank) == 2 and bank[0].observation == sl.TRACKING_OBSERVATION
    assert bank.act(task.x0[None]).shape == (2, 1, 3)
    assert np.all(np.abs(bank.act(task.x0[None])) <= sl.V_MAX)


# ------------------------------------------------------------------ policies and experiment
def test_lqr_bank_tracks_at_true_length(plant):
    bank = exp.lqr_bank([0.5, 1.0], plant)
    res = fc.rollout(plant, bank[0], {"L": 0.75}, _hover(plant), steps=600)
    r = fc.metrics.tracking_rmse(res.states[0, :, 0:3], res.states[0, :, 10:13], res.time,
                                 window=15.0, start=15.0)
    assert r["3d"][0] < 0.03


@pytest.mark.filterwarnings("ignore:Unused output")
def test_ensemble_block_matches_rollout(plant):
    import control as ct

    bank = exp.lqr_bank([0.5, 1.0], plant)
    part = fc.FuzzyPartition([[sl.M_Q, sl.M_L, 0.5], [sl.M_Q, sl.M_L, 1.0]],
                             space=plant.default_space)
    ens = fc.FuzzyEnsemble(bank, part, param_names=plant.param_names)
    p = {"m_q": sl.M_Q, "m_l": sl.M_L, "L": 0.75}
    steps = 60
    res = fc.rollout(plant, ens, p, _hover(plant), steps=steps)
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
    loop = ct.interconnect([plant.to_iosys(params=p), ctrl], inputs=[],
                           outputs=list(plant.state_names))
    io = ct.input_output_response(loop, res.time, 0, _hover(plant), params=p)
    np.testing.assert_allclose(io.outputs.T, res.states[0], atol=1e-9)


def test_experiment_quick_writes_outputs(tmp_path):
    cfg = exp.SlungLoadConfig(policies="lqr")
    res = exp.run_slung_load(cfg, out_dir=str(tmp_path))
    assert res.windows == [(20.0, 35.0), (35.0, 50.0), (50.0, 65.0), (65.0, 80.0)]
    assert res.weights.round(6).tolist() == [0.5, 0.5]
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["policies"] == "lqr" and "fallback" in data["policy_kind"]
    assert set(data["table"]) == {"x", "y", "z", "3d"} and len(data["table"]["3d"]) == 4
    md = (tmp_path / "table.md").read_text()
    assert "model-based LQR" in md and "| 3d |" in md
    assert (tmp_path / "slung_load.png").stat().st_size > 10_000
    t3 = np.array(res.table["3d"])
    assert np.all(t3 < 0.2) and t3[3] > t3[2]           # wind raises the error
    # rows flown alone: the ensemble row equals the schedule in no window before 50 s
    assert res.rows["ensemble"]["3d"][3] == pytest.approx(t3[3], rel=0.05)


@pytest.mark.slow
def test_experiment_quick_ddpg(tmp_path):
    cfg = exp.SlungLoadConfig(policies="ddpg", quick=True, figure=False)
    res = exp.run_slung_load(cfg, out_dir=str(tmp_path))
    assert res.policies == "ddpg" and (tmp_path / "bank").exists()


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("kwargs", [{"v_max": -1.0}, {"k_v": 0.0}, {"alpha_max": 2.0},
                                    {"wind": {"start": 1.0}}])
def test_tracking_plant_rejects_bad_values(kwargs):
    with pytest.raises(FerlValueError):
        sl.tracking_plant(**kwargs)


def test_bad_input_messages():
    with pytest.raises(FerlArgument, match="unknown keyword"):
        sl.tracking_plant(vmax=1.0)
    with pytest.raises(FerlArgument, match="unknown keyword"):
        sl.tracking_task(l=0.5)
    with pytest.raises(FerlValueError, match="amplitude"):
        HarmonicReference(amplitude=(-1.0, 0.0, 0.0))
    with pytest.raises(FerlValueError, match="L must be"):
        sl.tracking_task(L=0.0)
    with pytest.raises(FerlValueError, match="policies"):
        exp.SlungLoadConfig(policies="sac")
    with pytest.raises(FerlValueError, match="switch_times"):
        exp.SlungLoadConfig(switch_times=(20.0, 50.0, 35.0, 65.0))


def test_abs_penalty_is_norm_based():
    task = sl.tracking_task(penalty="abs")
    x = task.x0.copy()
    x[0] += 0.1
    x[5:8] = x[13:16]
    assert task.reward(x[None], np.zeros((1, 3)))[0] == pytest.approx(-10.0 * 0.1 / 1.1)
    with pytest.raises(FerlValueError, match="penalty"):
        sl.tracking_task(penalty="huber")


def test_committed_ddpg_bank_reproduces_its_table():
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1] / "docs" / "results" / "slung_load"
    cfg = exp.SlungLoadConfig(bank="pretrained", figure=False)
    res = exp.run_slung_load(cfg, out_dir=None)
    stored = json.loads((root / "results.json").read_text())
    assert res.policies == "ddpg" and stored["policies"] == "ddpg"
    # 20 s of closed-loop integration: a fresh install's numpy/scipy/CasADi move the
    # RMSEs in the 7th digit (1.1e-6 relative seen), far below the 4 digits reported
    for ax in ("x", "y", "z", "3d"):
        np.testing.assert_allclose(res.table[ax], stored["table"][ax], rtol=1e-4, atol=1e-9)
    # the paper's claim, in simulation: the ensemble beats both single policies
    t3 = res.table["3d"]
    assert t3[2] < min(t3[0], t3[1])
    assert res.rows["ensemble"]["3d"][3] < min(res.rows["policy L=0.5"]["3d"][3],
                                               res.rows["policy L=1"]["3d"][3])


def test_the_circle_is_a_harmonic_reference_with_its_closed_form():
    """One reference type: the tracker's circle is a HarmonicReference; derivatives exact."""
    from ferl_ctrl.models.slung_load import circle_reference
    from ferl_ctrl.rl.tracking import HarmonicReference

    r, T, c = 0.7, 12.0, np.array([0.2, -0.1, 1.5])
    ref = circle_reference(radius=r, period=T, center=c)
    assert isinstance(ref, HarmonicReference)
    t, w = np.linspace(0.0, 30.0, 61), 2 * np.pi / T
    s, co, z = np.sin(w * t), np.cos(w * t), np.zeros_like(t)
    np.testing.assert_allclose(ref.position(t), c + r * np.stack([s, 1 - co, z], 1), atol=1e-14)
    np.testing.assert_allclose(ref.velocity(t), r * w * np.stack([co, s, z], 1), atol=1e-14)
    np.testing.assert_allclose(ref.acceleration(t), r * w**2 * np.stack([-s, co, z], 1),
                               atol=1e-14)
    np.testing.assert_allclose(ref.jerk(t), r * w**3 * np.stack([-co, -s, z], 1), atol=1e-14)
    pos, vel, acc = ref(t)
    np.testing.assert_array_equal(acc, ref.acceleration(t))

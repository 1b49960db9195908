"""Interop: SB3 actors -> MLPPolicy; TorchScript and ONNX round trips (same actions)."""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import PlantEnv
from ferl_ctrl.rl.interop import (
    from_onnx,
    from_torchscript,
    policy_from_sb3,
    to_onnx,
    to_torchscript,
)

X = np.array([[np.pi, 0.0], [0.3, -0.2], [-1.0, 2.0], [2.5, -3.0]])


@pytest.fixture(scope="module")
def policy():
    rng = np.random.default_rng(0)
    shapes = [(200, 3), (100, 200), (1, 100)]
    Ws = [rng.normal(0, 1 / np.sqrt(s[1]), s) for s in shapes]
    bs = [rng.normal(0, 0.1, s[0]) for s in shapes]
    return fc.MLPPolicy(Ws, bs, u_max=30.0, metadata={"centre": {"l": 7.0, "m": 1.0}})


def test_torchscript_round_trip(policy, tmp_path):
    to_torchscript(policy, tmp_path / "p.pt")
    again = from_torchscript(tmp_path / "p.pt")
    np.testing.assert_allclose(again(X), policy(X), rtol=1e-6)
    assert again.metadata == policy.metadata and again.observation == policy.observation
    import warnings

    import torch

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        mod = torch.jit.load(tmp_path / "p.pt")
    obs = torch.tensor(fc.rl.observe("pendulum_cos_sin", X), dtype=torch.float32)
    np.testing.assert_allclose(mod(obs).detach().numpy(), policy(X), rtol=1e-5, atol=1e-5)


def test_onnx_round_trip(policy, tmp_path):
    pytest.importorskip("onnx", reason="onnx is not installed (extra 'onnx')")
    ort = pytest.importorskip("onnxruntime", reason="onnxruntime is not installed")
    to_onnx(policy, tmp_path / "p.onnx")
    again = from_onnx(tmp_path / "p.onnx")
    np.testing.assert_allclose(again(X), policy(X), rtol=1e-6)
    sess = ort.InferenceSession(str(tmp_path / "p.onnx"), providers=["CPUExecutionProvider"])
    obs = fc.rl.observe("pendulum_cos_sin", X).astype(np.float32)
    np.testing.assert_allclose(sess.run(None, {"obs": obs})[0], policy(X), rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("algo", ["DDPG", "TD3", "SAC"])
def test_sb3_actor(algo):
    sb3 = pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed")
    env = PlantEnv(pendulum.swingup_task())
    model = getattr(sb3, algo)("MlpPolicy", env, seed=0, device="cpu", learning_starts=10,
                               policy_kwargs={"net_arch": [32, 16]})
    model.learn(20)
    pol = policy_from_sb3(model, u_max=30.0)
    obs = fc.rl.observe("pendulum_cos_sin", X).astype(np.float32)
    a, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(pol(X), 30.0 * a, rtol=1e-4, atol=1e-4)
    assert pol.metadata["source"] == f"stable_baselines3.{algo}"


def test_bad_inputs(tmp_path):
    with pytest.raises(fc.FerlArgument, match="MLPPolicy"):
        to_torchscript(fc.LinearPolicy([[1.0, 0.0]]), tmp_path / "x.pt")

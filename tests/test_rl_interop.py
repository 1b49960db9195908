"""Interop: SB3 actors -> MLPPolicy; TorchScript and ONNX round trips (same actions).

Tests that need an extra carry its marker (``sb3``, ``onnx``) and skip when it
is not installed; under ``FERL_REQUIRE_EXTRAS`` such a skip is a failure (see
``tests/conftest.py``).
"""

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


def _need_onnx():
    pytest.importorskip("onnx", reason="onnx is not installed (extra 'onnx')")
    return pytest.importorskip("onnxruntime", reason="onnxruntime is not installed (extra 'onnx')")


def _need_sb3():
    return pytest.importorskip("stable_baselines3",
                               reason="stable-baselines3 is not installed (extra 'sb3')")


X = np.array([[np.pi, 0.0], [0.3, -0.2], [-1.0, 2.0], [2.5, -3.0]])


@pytest.fixture(scope="module")
def policy():
    rng = np.random.default_rng(0)
    shapes = [(200, 3), (100, 200), (1, 100)]
    Ws = [rng.normal(0, 1 / np.sqrt(s[1]), s) for s in shapes]
    bs = [rng.normal(0, 0.1, s[0]) for s in shapes]
    return fc.MLPPolicy(Ws, bs, u_max=30.0, metadata={"center": {"l": 7.0, "m": 1.0}})


def test_torchscript_round_trip(policy, tmp_path):
    to_torchscript(policy, tmp_path / "p.pt")
    again = from_torchscript(tmp_path / "p.pt", trusted=True)
    np.testing.assert_allclose(again(X), policy(X), rtol=1e-6)
    assert again.metadata == policy.metadata and again.observation == policy.observation
    import warnings

    import torch

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        mod = torch.jit.load(tmp_path / "p.pt")
    obs = torch.tensor(fc.rl.observe("pendulum_cos_sin", X), dtype=torch.float32)
    np.testing.assert_allclose(mod(obs).detach().numpy(), policy(X), rtol=1e-5, atol=1e-5)


@pytest.mark.onnx
def test_onnx_round_trip(policy, tmp_path):
    ort = _need_onnx()
    to_onnx(policy, tmp_path / "p.onnx")
    again = from_onnx(tmp_path / "p.onnx")
    np.testing.assert_allclose(again(X), policy(X), rtol=1e-6)
    sess = ort.InferenceSession(str(tmp_path / "p.onnx"), providers=["CPUExecutionProvider"])
    obs = fc.rl.observe("pendulum_cos_sin", X).astype(np.float32)
    np.testing.assert_allclose(sess.run(None, {"obs": obs})[0], policy(X), rtol=1e-4, atol=1e-4)


@pytest.mark.sb3
@pytest.mark.parametrize("algo", ["DDPG", "TD3", "SAC"])
def test_sb3_actor(algo):
    sb3 = _need_sb3()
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


def _sb3_model(sb3, algo="TD3", **kwargs):
    env = PlantEnv(pendulum.swingup_task())
    model = getattr(sb3, algo)("MlpPolicy", env, seed=0, device="cpu", learning_starts=10,
                               policy_kwargs={"net_arch": [32, 16]}, **kwargs)
    model.learn(20)
    return model


@pytest.mark.sb3
@pytest.mark.onnx
def test_sb3_actor_to_onnx_runtime(tmp_path):
    """SB3 actor -> MLPPolicy -> ONNX file -> onnxruntime: the SB3 actions, any batch size."""
    sb3 = _need_sb3()
    ort = _need_onnx()
    model = _sb3_model(sb3, "TD3")
    pol = policy_from_sb3(model, u_max=30.0, metadata={"center": {"l": 7.0, "m": 1.0}})
    to_onnx(pol, tmp_path / "td3.onnx")
    again = from_onnx(tmp_path / "td3.onnx")
    assert again.metadata == pol.metadata and again.observation == pol.observation
    sess = ort.InferenceSession(str(tmp_path / "td3.onnx"), providers=["CPUExecutionProvider"])
    for x in (X[:1], X):
        obs = fc.rl.observe("pendulum_cos_sin", x).astype(np.float32)
        a, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(sess.run(None, {"obs": obs})[0], 30.0 * a,
                                   rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(again(x), 30.0 * a, rtol=1e-4, atol=1e-4)


@pytest.mark.sb3
def test_sb3_policies_in_a_bank(tmp_path):
    """SB3 actors form a PolicyBank that acts like its members and survives save/load."""
    sb3 = _need_sb3()
    pols = [policy_from_sb3(_sb3_model(sb3, algo), u_max=30.0) for algo in ("DDPG", "SAC")]
    bank = fc.PolicyBank(pols)
    U = bank.act(X)
    np.testing.assert_allclose(np.squeeze(U), np.squeeze(np.stack([p(X) for p in pols])),
                               rtol=1e-6, atol=1e-6)
    bank.save(tmp_path / "bank")
    again = fc.PolicyBank.load(tmp_path / "bank")
    np.testing.assert_allclose(again.act(X), U, rtol=1e-6, atol=1e-6)


@pytest.mark.sb3
def test_sb3_file_needs_trusted_and_gives_the_same_actor(tmp_path):
    """An SB3 .zip is code: refused without trusted=True, the in-memory actor with it."""
    sb3 = _need_sb3()
    model = _sb3_model(sb3, "TD3")
    model.save(tmp_path / "td3.zip")
    with pytest.raises(fc.FerlError, match="trusted=True"):
        policy_from_sb3(tmp_path / "td3.zip", u_max=30.0, algo="TD3")
    pol = policy_from_sb3(tmp_path / "td3.zip", u_max=30.0, trusted=True, algo="TD3")
    np.testing.assert_allclose(pol(X), policy_from_sb3(model, u_max=30.0)(X),
                               rtol=1e-6, atol=1e-6)


@pytest.mark.sb3
def test_sb3_sac_with_gsde_is_refused():
    sb3 = _need_sb3()
    model = _sb3_model(sb3, "SAC", use_sde=True)
    # refused (today with "unsupported activation pattern ['Hardtanh']": the gSDE actor's mu
    # is Linear + Hardtanh, seen before the dedicated gSDE check)
    with pytest.raises(fc.FerlArgument):
        policy_from_sb3(model)


@pytest.mark.onnx
def test_from_onnx_refuses_a_foreign_model(tmp_path):
    _need_onnx()
    import warnings

    import torch

    with warnings.catch_warnings():   # the TorchScript-based exporter is deprecated
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(torch.nn.Linear(3, 1), (torch.zeros(1, 3),),
                          str(tmp_path / "lin.onnx"), input_names=["obs"], output_names=["u"],
                          dynamo=False)
    with pytest.raises(fc.FerlArgument, match="not a ferl_ctrl ONNX policy"):
        from_onnx(tmp_path / "lin.onnx")

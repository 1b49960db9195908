"""Policies and PolicyBank: closed forms, torch oracle, persistence, bad input."""

import json
import os
import pickle

import numpy as np
import pytest
import torch

import ferl_ctrl as fc
from ferl_ctrl.policy import discretize, observe

torch.set_num_threads(1)


def _mlp(seed, sizes=(3, 16, 8, 1), u_max=30.0, **kw):
    rng = np.random.default_rng(seed)
    Ws = [rng.normal(0, 1 / np.sqrt(a), (b, a)) for a, b in zip(sizes[:-1], sizes[1:])]
    bs = [rng.normal(0, 0.1, b) for b in sizes[1:]]
    return fc.MLPPolicy(Ws, bs, u_max=u_max, **kw)


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(0)
    return np.column_stack([rng.uniform(-np.pi, np.pi, 50), rng.uniform(-8, 8, 50)])


def test_observations_closed_form(states):
    th, om = states[:, 0] + 2 * np.pi, states[:, 1]
    x = np.column_stack([th, om])
    assert np.allclose(observe("pendulum_cos_sin", x), np.column_stack([np.cos(th),
                                                                          np.sin(th), om]))
    assert np.allclose(observe("pendulum_wrap", x), states, atol=1e-12)
    assert np.array_equal(observe("identity", x), x)


def test_linear_policy_closed_form_and_saturation():
    K = np.array([[300.0, 150.0]])
    pol = fc.LinearPolicy(K, x_ref=[0.1, 0.0], u_ref=[2.0], u_max=50.0)
    x = np.array([[0.15, 0.1], [1.0, 0.0], [-1.0, 0.0]])
    u = 2.0 - (x - [0.1, 0.0]) @ K.T
    assert np.allclose(pol(x), np.clip(u, -50, 50))
    assert pol.n_act == 1 and pol.obs_dim == 2 and np.array_equal(pol.u_max, [50.0])
    assert np.allclose(pol.jacobian([0.1, 0.0]), -K)
    assert pol.act(np.array([0.1, 0.0])).shape == (1,)


def test_mlp_matches_torch_sequential(states):
    torch.manual_seed(0)
    seq = torch.nn.Sequential(torch.nn.Linear(3, 200), torch.nn.ReLU(),
                              torch.nn.Linear(200, 100), torch.nn.ReLU(),
                              torch.nn.Linear(100, 1), torch.nn.Tanh())
    pol = fc.MLPPolicy.from_module(seq, u_max=30.0)
    assert pol.layer_shapes == ((200, 3), (100, 200), (1, 100)) and pol.obs_dim == 3
    with torch.no_grad():
        obs = np.column_stack([np.cos(states[:, 0]), np.sin(states[:, 0]), states[:, 1]])
        ref = 30.0 * seq(torch.tensor(obs, dtype=torch.float32)).double().numpy()
    assert np.allclose(pol(states), ref, rtol=1e-5, atol=1e-5)
    same = fc.MLPPolicy([m.weight for m in seq if isinstance(m, torch.nn.Linear)],
                        [m.bias for m in seq if isinstance(m, torch.nn.Linear)], u_max=30.0)
    assert np.array_equal(same(states), pol(states))


def test_mlp_identity_output_is_clipped_and_jacobian_matches_fd():
    pol = _mlp(1, output_activation="identity", u_max=0.5)
    x = np.array([[0.3, -1.0]])
    z = pol._torch_act_obs(torch.tensor(observe("pendulum_cos_sin", x)))  # unclipped float64
    assert np.allclose(pol(x), np.clip(z.detach().numpy(), -0.5, 0.5), atol=1e-5)
    pol = _mlp(2)
    x0 = np.array([0.2, 0.5])
    J = pol.jacobian(x0)
    h = 1e-6
    fd = [(pol._torch_act_obs(torch.tensor(observe("pendulum_cos_sin", (x0 + e)[None])))
           - pol._torch_act_obs(torch.tensor(observe("pendulum_cos_sin", (x0 - e)[None]))))
          .detach().numpy()[0] / (2 * h) for e in np.eye(2) * h]
    assert np.allclose(J, np.array(fd).T, rtol=1e-6, atol=1e-8)


def test_tabular_policy_greedy_closed_form(states):
    rng = np.random.default_rng(3)
    bins = [np.linspace(-np.pi, np.pi, 7), np.linspace(-8, 8, 5)]
    q = rng.normal(size=(6, 4, 3))
    actions = np.array([-30.0, 0.0, 30.0])
    pol = fc.TabularPolicy(q, bins, actions)
    u = pol(states)[:, 0]
    for (th, om), ui in zip(states, u):
        i = min(int((th + np.pi) // (2 * np.pi / 6)), 5)
        j = min(int((om + 8) // 4), 3)
        assert ui == actions[np.argmax(q[i, j])]
    # outside the grid: outermost cell
    assert np.array_equal(discretize(np.array([[-9.0, 99.0]]), bins), [[0, 3]])


def test_callable_policy():
    pol = fc.CallablePolicy(lambda o: np.column_stack([o[:, 0], -o[:, 1]]), n_act=2,
                            u_max=[1.0, 2.0])
    out = pol(np.array([[0.5, 5.0], [3.0, -1.0]]))
    assert np.array_equal(out, [[0.5, -2.0], [1.0, 1.0]])
    bad = fc.CallablePolicy(lambda o: o, n_act=1)
    with pytest.raises(fc.FerlDimension):
        bad(np.zeros((3, 2)))


def test_bank_equals_individual_policies(states):
    pols = [_mlp(i) for i in range(5)] + [_mlp(9, sizes=(3, 4, 1))] + \
        [_mlp(i, hidden_activation="tanh") for i in range(2)] + \
        [_mlp(i, sizes=(3, 5, 5, 5, 1), output_activation="identity", u_max=0.3)
         for i in range(2)] + [_mlp(i, sizes=(3, 1)) for i in range(2)] + \
        [fc.LinearPolicy([[300.0, 150.0]]), fc.LinearPolicy([[100.0, 50.0]], u_max=5.0),
         fc.CallablePolicy(lambda o: -o[:, :1], 1)]
    bank = fc.PolicyBank(pols)
    a = bank.act(states)
    assert a.shape == (len(pols), len(states), 1) and len(bank) == 15 and bank[0] is pols[0]
    ref = np.stack([p(states) for p in pols])
    assert np.allclose(a, ref, rtol=1e-5, atol=1e-4)
    assert np.array_equal(a[12:], ref[12:])  # float64 linear / callable policies exactly
    kinds = [g[0] for g in bank._groups]
    assert kinds.count("mlp") == 5 and kinds.count("linear") == 1
    # buffers are reused: a second call with the same N returns the same values
    assert np.array_equal(bank.act(states), a)
    assert bank.act(states[:7]).shape == (15, 7, 1)


def test_bank_stacks_same_architecture_into_one_group(states):
    bank = fc.PolicyBank([_mlp(i) for i in range(10)])
    assert len(bank._groups) == 1 and bank._groups[0][0] == "mlp"


def test_save_load_round_trip_bit_identical(tmp_path, states):
    meta = {"center": {"l": 6.5, "m": 1.2}, "param_names": ["l", "m"], "seed": 3,
            "config": {"lr": 1e-4}}
    pols = [_mlp(i, metadata=meta if i == 0 else None) for i in range(3)] + [
        fc.LinearPolicy([[300.0, 150.0]], x_ref=[0.0, 0.1], u_max=40.0),
        fc.TabularPolicy(np.arange(24.0).reshape(3, 2, 4), [[-4, -1, 1, 4], [-9, 0, 9]],
                         [-1.0, 0.0, 1.0, 2.0])]
    bank = fc.PolicyBank(pols)
    bank.save(tmp_path / "bank", metadata={"task": "pendulum"})
    back = fc.PolicyBank.load(tmp_path / "bank")
    assert np.array_equal(back.act(states), bank.act(states))
    assert back[0].metadata == meta and back.file_metadata == {"task": "pendulum"}
    assert back[0].observation == "pendulum_cos_sin" and back[4].observation == "pendulum_wrap"
    doc = json.loads((tmp_path / "bank" / "bank.json").read_text())
    assert {"torch", "numpy", "safetensors", "ferl_ctrl"} <= set(doc["versions"])
    assert sorted(os.listdir(tmp_path / "bank")) == ["bank.json", "weights.safetensors"]


class _Boom:
    def __reduce__(self):
        return (os.system, ("touch /tmp/ferl_pickle_ran",))


def test_pickle_payload_refused_and_nothing_runs(tmp_path):
    bank = fc.PolicyBank([_mlp(0)])
    d = tmp_path / "bank"
    bank.save(d)
    if os.path.exists("/tmp/ferl_pickle_ran"):
        os.remove("/tmp/ferl_pickle_ran")
    (d / "weights.safetensors").write_bytes(pickle.dumps(_Boom()))
    with pytest.raises(fc.FerlValueError, match="pickle"):
        fc.PolicyBank.load(d)
    torch.save({"w": torch.zeros(2)}, d / "weights.safetensors")
    with pytest.raises(fc.FerlValueError):
        fc.PolicyBank.load(d)
    assert not os.path.exists("/tmp/ferl_pickle_ran")


def test_tampered_and_mismatched_files(tmp_path):
    bank = fc.PolicyBank([_mlp(0), _mlp(1)])
    d = tmp_path / "bank"
    bank.save(d)
    raw = bytearray((d / "weights.safetensors").read_bytes())
    raw[-1] ^= 0xFF
    (d / "weights.safetensors").write_bytes(bytes(raw))
    with pytest.raises(fc.FerlValueError, match="tampered"):
        fc.PolicyBank.load(d)
    bank.save(d)
    doc = json.loads((d / "bank.json").read_text())
    doc["policies"][1]["layers"][1] = [9, 16]
    (d / "bank.json").write_text(json.dumps(doc))
    with pytest.raises(fc.FerlDimension, match="shape"):
        fc.PolicyBank.load(d)
    bank.save(d)
    doc = json.loads((d / "bank.json").read_text())
    del doc["policies"][0]["observation"]
    (d / "bank.json").write_text(json.dumps(doc))
    with pytest.raises(fc.FerlValueError, match="missing key"):
        fc.PolicyBank.load(d)
    (d / "bank.json").write_text("{not json")
    with pytest.raises(fc.FerlValueError, match="JSON"):
        fc.PolicyBank.load(d)
    with pytest.raises(fc.FerlValueError):
        fc.PolicyBank.load(tmp_path / "nowhere")
    with pytest.raises(fc.FerlArgument, match="callable"):
        fc.PolicyBank([fc.CallablePolicy(lambda o: o[:, :1], 1)]).save(tmp_path / "c")


def test_register_observation():
    fc.register_observation("test_neg", lambda x: -x, overwrite=True)
    pol = fc.LinearPolicy([[1.0, 0.0]], observation="test_neg")
    assert np.array_equal(pol(np.array([[2.0, 0.0]])), [[2.0]])
    with pytest.raises(fc.FerlValueError, match="already"):
        fc.register_observation("identity", lambda x: x)


@pytest.mark.parametrize("make, err", [
    (lambda: fc.LinearPolicy([[1.0, 2.0]], observation="nope"), fc.FerlValueError),
    (lambda: fc.LinearPolicy([[1.0, 2.0]], u_max=-1.0), fc.FerlValueError),
    (lambda: fc.LinearPolicy([[np.nan, 2.0]]), fc.FerlValueError),
    (lambda: fc.LinearPolicy([[1.0, 2.0]], x_ref=[0.0]), fc.FerlDimension),
    (lambda: fc.MLPPolicy([np.ones((4, 3))], [np.ones(4)]), fc.FerlValueError),
    (lambda: fc.MLPPolicy([np.ones((4, 3)), np.ones((1, 5))], [np.ones(4), np.ones(1)],
                          u_max=1.0), fc.FerlDimension),
    (lambda: fc.MLPPolicy([np.ones((1, 3))], [np.ones(1)], hidden_activation="gelu",
                          u_max=1.0), fc.FerlValueError),
    (lambda: fc.TabularPolicy(np.ones((2, 2)), [[0, 1, 2]], [0.0]), fc.FerlDimension),
    (lambda: fc.CallablePolicy("f", 1), fc.FerlArgument),
    (lambda: fc.PolicyBank([]), fc.FerlValueError),
    (lambda: fc.PolicyBank([fc.LinearPolicy([[1.0]]), fc.LinearPolicy([[1.0], [2.0]])]),
     fc.FerlDimension),
    (lambda: fc.PolicyBank([lambda x: x]), fc.FerlArgument),
])
def test_bad_construction(make, err):
    with pytest.raises(err):
        make()


def test_bad_states():
    pol = _mlp(0)
    with pytest.raises(fc.FerlDimension, match="2 columns"):
        pol(np.zeros((4, 3)))          # pendulum observation needs (theta, omega)
    with pytest.raises(fc.FerlValueError, match="finite"):
        pol(np.array([[np.nan, 0.0]]))
    lin = fc.LinearPolicy([[1.0, 2.0, 3.0]])
    with pytest.raises(fc.FerlDimension, match="width 3"):
        lin(np.zeros((4, 2)))
    bank = fc.PolicyBank([_mlp(0), _mlp(1)])
    with pytest.raises(fc.FerlDimension):
        bank.act(np.zeros((4, 3)))


def test_one_layer_bank_in_bfloat16_and_pickled(states):
    """bfloat16 runs the inner layers only: a one-layer MLP acts as in float32, pickled too."""
    bank = fc.PolicyBank([_mlp(s, sizes=(3, 1)) for s in range(3)])
    bank.act(states, "bfloat16")                                     # fills the layer cache
    again = pickle.loads(pickle.dumps(bank))
    np.testing.assert_array_equal(again.act(states, "bfloat16"), bank.act(states))

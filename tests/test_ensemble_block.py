"""The ensemble's python-control block: float64, exact linearisation, one evaluation
per distinct input; PolicyBank precisions; the torch thread choice."""

import control as ct
import numpy as np
import pytest
import torch

import ferl_ctrl as fc
from ferl_ctrl import _threads
from ferl_ctrl.models import pendulum

DT = 0.05
P = {"l": 7.1, "m": 1.3}


@pytest.fixture(scope="module")
def plant():
    return pendulum.plant(u_max=50.0)


@pytest.fixture(scope="module")
def part(plant):
    return fc.fcm(plant.default_space.grid(12), 4, space=plant.default_space, seed=0)


def _mlps(k, seed=0, sizes=(3, 32, 16, 1), u_max=50.0):
    rng = np.random.default_rng(seed)
    pols = []
    for _ in range(k):
        Ws = [rng.normal(0, 1.5 / np.sqrt(a), (b, a)) for a, b in zip(sizes[:-1], sizes[1:])]
        bs = [rng.normal(0, 0.1, b) for b in sizes[1:]]
        pols.append(fc.MLPPolicy(Ws, bs, u_max=u_max))
    return fc.PolicyBank(pols)


@pytest.fixture(scope="module")
def bank():
    return _mlps(4)


def _ref64(bank, x):
    """Each policy's float64 torch form, one at a time (an independent oracle)."""
    with torch.no_grad():
        return np.stack([p._torch_act_obs(torch.as_tensor(fc.policy.observe(p.observation, x)))
                         .numpy() for p in bank])


def _central(f, x0, h=1e-5):
    return np.column_stack([(f(x0 + e) - f(x0 - e)) / (2 * h) for e in np.eye(x0.size) * h])


# ----------------------------------------------------------------------------- precisions
def test_bank_float64_is_exact_and_float32_bfloat16_close(bank):
    x = np.random.default_rng(1).uniform(-3, 3, (300, 2))
    ref = _ref64(bank, x)
    np.testing.assert_allclose(bank.act(x, precision="float64"), ref, rtol=1e-12, atol=1e-11)
    assert np.abs(bank.act(x) - ref).max() < 1e-3                    # float32
    err = np.abs(bank.act(x, precision="bfloat16") - ref)
    assert np.median(err) < 0.25 and err.max() < 5.0                # bfloat16: 8-bit mantissa
    np.testing.assert_allclose(bank.act(x[:7], "float64"), bank.act(x, "float64")[:, :7],
                               rtol=1e-13, atol=1e-12)
    with pytest.raises(fc.FerlValueError, match="precision"):
        bank.act(x, precision="float16")
    with pytest.raises(fc.FerlValueError, match="precision"):
        fc.FuzzyEnsemble(bank, fc.FuzzyPartition([[6.5, 1.0]] * 4, names=("l", "m")),
                         precision="half")


def test_one_layer_and_tanh_hidden_float64():
    rng = np.random.default_rng(2)
    one = fc.MLPPolicy([rng.normal(size=(1, 3))], [rng.normal(size=1)], u_max=5.0)
    th = fc.MLPPolicy([rng.normal(size=(6, 3)), rng.normal(size=(1, 6))],
                      [rng.normal(size=6), rng.normal(size=1)], hidden_activation="tanh",
                      output_activation="identity", u_max=2.0)
    bank = fc.PolicyBank([one, th])
    x = rng.uniform(-2, 2, (20, 2))
    np.testing.assert_allclose(bank.act(x, "float64"), _ref64(bank, x), rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------- linearisation
@pytest.mark.parametrize("scheduling", ["fixed", "input"])
def test_block_linearize_is_the_autograd_jacobian(plant, part, bank, scheduling):
    ens = fc.FuzzyEnsemble(bank, part)
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling=scheduling)
    x0 = np.array([0.12, -0.3])
    u0 = x0 if scheduling == "fixed" else np.concatenate([x0, [P["l"], P["m"]]])
    lin = ct.linearize(ctrl, [], u0, params=P if scheduling == "fixed" else None)
    assert isinstance(lin, ct.StateSpace) and lin.dt == DT
    J = ens.jacobian(x0, P)                                    # autograd, float64
    np.testing.assert_allclose(lin.D[:, :2], J, rtol=1e-12)
    # an independent oracle: central differences of the float64 ensemble
    e64 = fc.FuzzyEnsemble(bank, part, precision="float64")
    fd = _central(lambda v: e64.act(v[None], P)[0], x0)
    np.testing.assert_allclose(J, fd, rtol=1e-6)
    if scheduling == "input":                                  # psi columns: differences
        fd_psi = _central(lambda q: e64.act(x0[None], {"l": q[0], "m": q[1]})[0],
                          np.array([P["l"], P["m"]]), h=1e-4)
        np.testing.assert_allclose(lin.D[:, 2:], fd_psi, rtol=1e-4)
    # an operating point, and a scalar input, are accepted like python-control's
    op = ct.OperatingPoint(np.zeros(0), u0)
    np.testing.assert_array_equal(ctrl.linearize(op, params=P).D, lin.D)
    assert ctrl.linearize([], 0.0, params=P).D.shape == lin.D.shape


def test_loop_linearize_float64_to_forward_difference_accuracy(plant, part, bank):
    ens = fc.FuzzyEnsemble(bank, part)
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
    loop = ct.interconnect([plant.to_iosys(), ctrl], inputs=[], outputs=["theta", "omega"])
    x_eq = np.zeros(2)
    u_eq = ens.act(x_eq[None], P)[0]
    A = ct.linearize(loop, x_eq, [], params=P).A
    exact = fc.linearize_closed_loop(plant, ens, x_eq, params=P, u_eq=u_eq)
    assert isinstance(exact, ct.StateSpace)
    lin = plant.linearize(x_eq, u_eq, P, dt=DT)
    np.testing.assert_allclose(exact.A, lin.A + lin.B @ ens.jacobian(x_eq, P), rtol=1e-12)
    # python-control's forward differences (eps = 1e-6) of float64 evaluations:
    # truncation eps |f''| / 2, no float32 noise (which was ~1e-7 / 1e-6 = 10 %)
    scale = np.abs(exact.A).max()
    assert np.abs(A - exact.A).max() < 1e-5 * scale


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_agreement_of_one_plant_is_the_batched_decision(part, seed):
    rng = np.random.default_rng(seed)
    K, N = part.n_clusters, 200
    a = np.round(rng.normal(0, 2, (K, N, 2)), 1)        # ties and exact borders on purpose
    a[:, :20] = a[:1, :20]
    w = rng.random((N, K)) ** 3
    w[rng.random((N, K)) < 0.2] = 0.0
    w[:, 0] += 1e-3
    w /= w.sum(axis=1, keepdims=True)
    ens = fc.FuzzyEnsemble([fc.LinearPolicy(np.zeros((2, 2)))] * K, part,
                           agreement_tol=[1.0, 1.5])
    kept, anchor = ens._agree(a, w)
    for i in range(N):
        k1, a1 = ens._agree(a[:, i:i + 1], w[i:i + 1])
        assert np.array_equal(k1[0], kept[i]) and a1[0] == anchor[i]


# ----------------------------------------------------------------------------- evaluation
def _counting(monkeypatch, ens):
    calls = []
    real = ens._combine

    def counted(xb, w, precision):
        calls.append(precision)
        return real(xb, w, precision)

    monkeypatch.setattr(ens, "_combine", counted)
    return calls


@pytest.mark.parametrize("agreement_tol", [None, 0.3])
def test_block_evaluates_once_per_sample_and_equals_uncached(plant, part, bank, monkeypatch,
                                                              agreement_tol):
    units = "range" if agreement_tol else "action"
    ens = fc.FuzzyEnsemble(bank, part, agreement_tol=agreement_tol, agreement_units=units)
    calls = _counting(monkeypatch, ens)
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
    e64 = fc.FuzzyEnsemble(bank, part, agreement_tol=agreement_tol, agreement_units=units,
                           precision="float64")
    plain = ct.nlsys(None, lambda t, x, u, p: e64.act(np.asarray(u)[None], P)[0],
                     inputs=list(plant.state_names), outputs=["u"], dt=DT, name="plain")
    steps = 60
    T = np.arange(steps + 1) * DT
    outs = []
    for c in (ctrl, plain):
        loop = ct.interconnect([plant.to_iosys(), c], inputs=[], outputs=["theta", "omega", "u"])
        outs.append(ct.input_output_response(loop, T, 0, [2.5, 0.0], params=P).outputs)
    np.testing.assert_array_equal(outs[0], outs[1])          # identical, not just close
    # one evaluation per sample (+ python-control's zero-input probe, once)
    assert len(calls) == steps + 2 and set(calls) == {"exact"}
    # rollout in float64 is the same trajectory
    res = fc.rollout(plant, e64, P, [2.5, 0.0], steps)
    np.testing.assert_allclose(outs[0][:2].T, res.states[0], atol=1e-9, rtol=0)
    np.testing.assert_allclose(outs[0][2, :-1], res.actions[0, :, 0], atol=1e-9, rtol=0)


def test_block_cache_recomputes_on_changed_input_or_params(plant, part, bank, monkeypatch):
    ens = fc.FuzzyEnsemble(bank, part)
    e64 = fc.FuzzyEnsemble(bank, part, precision="float64")
    calls = _counting(monkeypatch, ens)
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
    u1, u2 = np.array([0.3, -0.1]), np.array([0.3, -0.1 + 1e-12])
    q = {"l": 6.2, "m": 2.3}
    seq = [(0.0, u1, P), (0.05, u1, P), (0.0, u2, P), (0.0, u1, q), (0.0, u1, P)]
    for t, u, prm in seq:
        y = ctrl.output(t, [], u, params=prm)
        np.testing.assert_array_equal(y, e64.act(u[None], prm)[0])
        y[0] = 1e9                                     # the caller's copy; cache untouched
    assert len(calls) == 3                             # (u1, P), (u2, P), (u1, q)
    # scheduling on inputs: a changed estimate recomputes too
    ctrl_in = fc.create_ensemble_iosystem(ens, plant, scheduling="input")
    for l_hat in (6.5, 7.5, 6.5):
        y = ctrl_in.output(0.0, [], [0.3, -0.1, l_hat, 1.0])
        np.testing.assert_array_equal(y, e64.act(u1[None], {"l": l_hat, "m": 1.0})[0])
    assert len(calls) == 5
    # bad signals are refused, not cached
    with pytest.raises(fc.FerlValueError, match="finite"):
        ctrl.output(0.0, [], [np.nan, 0.0], params=P)
    with pytest.raises(fc.FerlValueError):
        ctrl_in.output(0.0, [], [0.3, 0.0, np.inf, 1.0])


def test_block_float64_on_the_shipped_bank_linearizes_exactly(plant):
    pre = fc.pretrained.load("pendulum-c10")
    ens = fc.FuzzyEnsemble(pre.bank, pre.partition, check_centers=False,
                           param_names=plant.param_names)
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
    p = {"l": 7.0, "m": 1.5}
    J = ens.jacobian([0.0, 0.0], p)
    # the block's own linearisation is autograd's; the loop's forward differences
    # of float64 evaluations are within python-control's truncation error
    np.testing.assert_allclose(ct.linearize(ctrl, [], [0.0, 0.0], params=p).D, J, rtol=1e-12)
    plain = ct.nlsys(None, ctrl.outfcn, inputs=2, outputs=1, dt=DT, params=ctrl.params)
    D_fd = ct.linearize(plain, [], [0.0, 0.0], params=p).D
    assert np.abs(D_fd - J).max() < 1e-4 * np.abs(J).max()      # was 5 % in float32
    e64 = fc.FuzzyEnsemble(pre.bank, pre.partition, check_centers=False, precision="float64")
    np.testing.assert_allclose(J, _central(lambda v: e64.act(v[None], p)[0], np.zeros(2)),
                               rtol=1e-6)


# ----------------------------------------------------------------------------- threads
def test_torch_threads_small_work_runs_on_one_thread_and_restores():
    old = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        with _threads.torch_threads(1e3):
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
        with pytest.raises(RuntimeError):
            with _threads.torch_threads(1e3):
                raise RuntimeError("inside")
        assert torch.get_num_threads() == 2
        with _threads.torch_threads(1e12):                # no key: the configured count
            assert torch.get_num_threads() == 2
        with _threads.torch_threads(1e12, key="big"):     # first call: the configured count
            assert torch.get_num_threads() == 2
        with _threads.torch_threads(1e12, key="big"):     # then one thread, to compare
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(old)
        _threads._CHOICES.clear()


@pytest.mark.parametrize("fast", [1, 2])
def test_thread_choice_follows_the_faster_count_with_backoff(fast):
    rec, n = _threads._Choice(), 2
    cost = {fast: 1.0, 3 - fast: 4.0}
    picks = []
    for _ in range(400):
        th = _threads._pick(rec, n)
        picks.append(th)
        _threads._record(rec, th, cost[th])
    assert rec.best == fast
    slow = [i for i, t in enumerate(picks) if t != fast]
    gaps = np.diff(slow[1:])                              # probes of the slower count
    assert np.all(np.diff(gaps) >= 0) and gaps[-1] == _threads._MAX_BACKOFF + 1
    assert len(slow) <= 2 + 8                              # 8, 16, 32, 64, 128, 128, ...
    # a change of load is followed at the next probe
    cost = {fast: 4.0, 3 - fast: 1.0}
    for _ in range(_threads._MAX_BACKOFF + 5):
        th = _threads._pick(rec, n)
        _threads._record(rec, th, cost[th])
    assert rec.best == 3 - fast


def test_rollout_threads_do_not_change_results(plant, part, bank):
    ens = fc.FuzzyEnsemble(bank, part)
    psi = plant.default_space.grid(20)
    old = torch.get_num_threads()
    try:
        outs = []
        for n in (1, 2):
            torch.set_num_threads(n)
            outs.append(fc.rollout(plant, ens, psi, [np.pi, 0.0], 4).states)
        np.testing.assert_array_equal(outs[0], outs[1])
    finally:
        torch.set_num_threads(old)

"""FuzzyEnsemble: fusion identities, agreement, python-control front end, bad input."""

import warnings

import control as ct
import numpy as np
import pytest
import torch

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

torch.set_num_threads(1)
DT = 0.05


@pytest.fixture(scope="module")
def plant():
    return pendulum.plant(u_max=50.0)


@pytest.fixture(scope="module")
def part(plant):
    return fc.fcm(plant.default_space.grid(12), 6, space=plant.default_space, seed=0)


def _lqr(plant, center):
    sysd = plant.linearize([0.0, 0.0], [0.0], center, dt=DT)
    K, _, E = ct.dlqr(sysd.A, sysd.B, np.diag([1.0, 0.1]), np.array([[1e-3]]))
    return K, E


@pytest.fixture(scope="module")
def lqr_bank(plant, part):
    pols = []
    for i in range(part.n_clusters):
        K, _ = _lqr(plant, part.center_dict(i))
        pols.append(fc.LinearPolicy(K, u_max=50.0, metadata={"center": part.center_dict(i)}))
    return fc.PolicyBank(pols)


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(0)
    return np.column_stack([rng.uniform(-0.5, 0.5, 40), rng.uniform(-1, 1, 40)])


@pytest.fixture(scope="module")
def psis(plant):
    return plant.default_space.sample(40, seed=1)


@pytest.mark.parametrize("fusion", ["fcm", "hull", "nearest"])
@pytest.mark.parametrize("tol", [None, 1e-9])
def test_identical_policies_equal_the_policy(plant, part, states, psis, fusion, tol):
    K_lqr, _ = _lqr(plant, pendulum.NOMINAL)
    pol = fc.LinearPolicy(K_lqr, u_max=50.0)
    ens = fc.FuzzyEnsemble([pol] * part.n_clusters, part, fusion=fusion, agreement_tol=tol)
    assert np.allclose(ens.act(states, psis), pol(states), rtol=1e-14, atol=1e-12)


def test_fcm_fusion_is_eq_combo(part, lqr_bank, states, psis):
    ens = fc.FuzzyEnsemble(lqr_bank, part, fusion="fcm")
    mu = part.memberships(psis)
    want = np.einsum("nk,kna->na", mu, np.stack([p(states) for p in lqr_bank]))
    assert np.allclose(ens(states, psis), want, rtol=1e-13, atol=1e-12)
    # a single parameter row applies to every state
    one = ens.act(states, psis[3])
    assert np.allclose(one, np.einsum("k,kna->na", mu[3], lqr_bank.act(states)))


def test_nearest_at_center_and_hull_at_vertex(part, lqr_bank, states):
    for fusion in ("nearest", "hull", "fcm"):
        ens = fc.FuzzyEnsemble(lqr_bank, part, fusion=fusion)
        for i in range(part.n_clusters):
            u = ens.act(states, part.centers[i])
            assert np.array_equal(u, lqr_bank[i](states)), (fusion, i)


def test_hull_inside_uses_simplex_vertices_only(part, lqr_bank, states, plant):
    from scipy.spatial import Delaunay

    ens = fc.FuzzyEnsemble(lqr_bank, part, fusion="hull")
    tri = Delaunay(part.normalized_centers)
    psi = plant.default_space.sample(200, seed=4)
    z = part.normalize(psi)
    simplex = tri.find_simplex(z)
    w = ens.weights(psi)
    assert np.allclose(w.sum(axis=1), 1.0)
    inside = simplex >= 0
    assert inside.any() and (~inside).any()
    mu = part.memberships(psi)
    for n in np.flatnonzero(inside):
        verts = tri.simplices[simplex[n]]
        expect = np.zeros(part.n_clusters)
        expect[verts] = mu[n, verts] / mu[n, verts].sum()
        assert np.allclose(w[n], expect, atol=1e-14)
    near = fc.FuzzyEnsemble(lqr_bank, part, fusion="nearest")
    out = psi[~inside]
    assert np.array_equal(ens.act(states[:1].repeat(len(out), 0), out),
                          near.act(states[:1].repeat(len(out), 0), out))


def test_hull_one_dimensional():
    part = fc.FuzzyPartition([[0.0], [1.0], [3.0]], names=("a",))
    bank = [fc.LinearPolicy([[k]]) for k in (1.0, 2.0, 3.0)]
    ens = fc.FuzzyEnsemble(bank, part, fusion="hull")
    w = ens.weights([[0.5], [1.5], [-1.0], [5.0]])
    assert np.allclose(w[0], [0.5, 0.5, 0.0]) and w[1, 0] == 0 and w[1, 1] > w[1, 2] > 0
    assert np.array_equal(w[2:], [[1, 0, 0], [0, 0, 1]])


def test_agreement_drops_the_wrong_policy(part, states, psis):
    K = part.n_clusters
    good = fc.LinearPolicy([[300.0, 150.0]], u_max=50.0)
    wrong = fc.LinearPolicy([[-300.0, -150.0]], u_max=50.0)
    j = 2
    pols = [wrong if i == j else good for i in range(K)]
    ens = fc.FuzzyEnsemble(pols, part, fusion="fcm", agreement_tol=1.0)
    x = np.abs(states) + 0.05            # nonzero actions, so the wrong one disagrees
    # the rule is a weighted majority: a policy carrying more than half the weight wins
    mu_all = part.memberships(psis)
    major = mu_all[:, j] > 0.5
    assert major.any()
    assert np.allclose(ens.act(x[major], psis[major]), wrong(x[major]))
    psis, x = psis[~major], x[~major]
    mu = part.memberships(psis)
    info = ens.explain(x, psis)
    assert all(d == [j] for d in info["dropped"])
    assert not info["kept"][:, j].any() and info["kept"][:, np.arange(K) != j].all()
    assert np.allclose(info["weights_kept"][:, j], 0.0)
    assert np.allclose(info["weights_kept"].sum(axis=1), 1.0)
    assert np.allclose(ens.act(x, psis), good(x), atol=1e-12)
    assert np.argmax(mu, axis=1).tolist().count(j) > 0   # the wrong one was sometimes the top
    # the fusion of the rest, explicitly, with two different good gains
    other = fc.LinearPolicy([[310.0, 150.0]], u_max=50.0)
    pols = [wrong, good, other, good, other, good]
    ens = fc.FuzzyEnsemble(pols, part, agreement_tol=2.0)
    x = np.abs(states[: len(psis)]) * 0.02 + 0.01      # unsaturated: actions differ by gain
    minor = mu[:, 0] < 0.5
    x, psis, mu = x[minor], psis[minor], mu[minor]
    rest = np.ones(K, dtype=bool)
    rest[0] = False
    w = mu[:, rest] / mu[:, rest].sum(axis=1, keepdims=True)
    acts = np.stack([p(x) for p in pols])[rest]
    assert np.allclose(ens.act(x, psis), np.einsum("nk,kna->na", w, acts), atol=1e-12)
    # disabled agreement keeps the wrong one
    plain = fc.FuzzyEnsemble(pols, part)
    assert not np.allclose(plain.act(x, psis), ens.act(x, psis))


def test_agreement_fallback_to_nearest_and_range_units(part, states, psis):
    pols = [fc.LinearPolicy([[100.0 * (i + 1), 0.0]], u_max=50.0) for i in range(6)]
    x = np.full((len(psis), 2), [0.01, 0.0])      # actions -1, -2, ..., -6: all differ by 1
    ens = fc.FuzzyEnsemble(pols, part, agreement_tol=0.5)
    nearest = fc.FuzzyEnsemble(pols, part, fusion="nearest")
    assert np.allclose(ens.act(x, psis), nearest.act(x, psis))
    # 0.011 of the range 100 = 1.1 N m: neighbours agree now
    rng_ens = fc.FuzzyEnsemble(pols, part, agreement_tol=0.011, agreement_units="range")
    assert np.allclose(rng_ens._tol, [1.1])
    info = rng_ens.explain(x, psis)
    assert all(1 <= int(k.sum()) <= 3 for k in info["kept"])
    # renormalize=False keeps the raw memberships of the kept set
    raw = fc.FuzzyEnsemble(pols, part, agreement_tol=0.5, renormalize=False)
    mu = part.memberships(psis)
    top = np.argmax(mu, axis=1)
    want = mu[np.arange(len(mu)), top] * -(top + 1.0)
    assert np.allclose(raw.act(x, psis)[:, 0], want)


def test_weights_cache_is_not_stale(part, lqr_bank, states, psis):
    ens = fc.FuzzyEnsemble(lqr_bank, part)
    a = ens.act(states, psis)
    b = ens.act(states, psis[::-1])
    assert np.allclose(b, np.einsum("nk,kna->na", part.memberships(psis[::-1]),
                                    lqr_bank.act(states)))
    assert np.allclose(ens.act(states, psis), a)


def _loop(plant, ctrl, varying=False):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        if varying:
            return ct.interconnect([plant.to_iosys(), ctrl], inputs=["l_hat", "m_hat"],
                                   outputs=list(plant.state_names) + ["u"])
        return ct.interconnect([plant.to_iosys(), ctrl], inputs=[],
                               outputs=list(plant.state_names) + ["u"])


@pytest.mark.parametrize("scheduling", ["fixed", "input"])
def test_interconnect_equals_rollout(plant, part, lqr_bank, scheduling):
    ens = fc.FuzzyEnsemble(lqr_bank, part, fusion="fcm")
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling=scheduling, dt=DT)
    assert ctrl.nstates == 0 and ctrl.dt == DT
    loop = _loop(plant, ctrl, varying=scheduling == "input")
    p = {"l": 6.7, "m": 1.9}
    x0 = [0.6, -0.3]
    steps = 80
    T = np.arange(steps + 1) * DT
    U = np.tile([[p["l"]], [p["m"]]], (1, steps + 1)) if scheduling == "input" else 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resp = ct.input_output_response(loop, T, U, x0, params=p)
    res = fc.rollout(plant, ens, p, x0, steps)
    assert np.allclose(resp.outputs[:2].T, res.states[0], atol=1e-9, rtol=0)
    assert np.allclose(resp.outputs[2, :-1], res.actions[0, :, 0], atol=1e-9, rtol=0)
    assert abs(res.states[0, -1, 0]) < 0.1 * abs(x0[0])


def test_param_name_order_is_by_name(plant):
    space_ml = fc.ParameterSpace(m=(0.5, 2.5), l=(6.0, 8.0))
    part = fc.fcm(space_ml.grid(8), 4, space=space_ml, seed=0)
    pols = [fc.LinearPolicy([[200.0 + 50 * i, 100.0]], u_max=50.0) for i in range(4)]
    ens = fc.FuzzyEnsemble(pols, part, param_names=plant.param_names)   # psi in (l, m) order
    assert ens.param_names == ("l", "m")
    psi_lm = plant.default_space.sample(5, seed=0)
    x = np.tile([0.02, 0.01], (5, 1))                          # unsaturated, gains differ
    by_dict = ens.act(x, {"l": psi_lm[:, 0], "m": psi_lm[:, 1]})
    assert np.array_equal(ens.act(x, psi_lm), by_dict)
    mu = part.memberships(psi_lm[:, ::-1])
    assert np.allclose(ens.weights(psi_lm), mu) and np.allclose(ens.weights(
        {"l": psi_lm[:, 0], "m": psi_lm[:, 1]}), mu)
    assert np.allclose(ens.explain(x, psi_lm)["weights"], mu)
    acts = np.stack([p(x) for p in pols])
    assert np.ptp(acts) > 1.0
    assert np.allclose(by_dict, np.einsum("nk,kna->na", mu, acts), rtol=1e-13)
    res = fc.rollout(plant, ens, psi_lm, x, 3)
    assert np.allclose(res.actions[:, 0], by_dict)
    ctrl = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed")
    loop = _loop(plant, ctrl)
    resp = ct.input_output_response(loop, np.arange(4) * DT, 0, x[0],
                                    params={"l": psi_lm[0, 0], "m": psi_lm[0, 1]})
    assert np.allclose(resp.outputs[:2].T, res.states[0], atol=1e-9)


def test_each_centre_policy_stabilises_its_plant(plant, part, lqr_bank):
    for i in range(part.n_clusters):
        c = part.center_dict(i)
        sys = fc.linearize_closed_loop(plant, lqr_bank[i], [0.0, 0.0], params=c)
        eig = ct.poles(sys)
        _, E = _lqr(plant, c)
        assert np.all(np.abs(eig) < 1) and sys.dt == DT
        assert np.allclose(np.sort_complex(eig), np.sort_complex(E), atol=1e-9)
    # the ensemble's Jacobian is the weighted sum of the policies' gains
    ens = fc.FuzzyEnsemble(lqr_bank, part)
    c = {"l": 7.1, "m": 1.3}
    eig = ct.poles(fc.linearize_closed_loop(plant, ens, [0.0, 0.0], params=c))
    mu = part.memberships(c)[0]
    K = -np.einsum("k,kan->an", mu, np.stack([p.K for p in lqr_bank]))
    lin = plant.linearize([0.0, 0.0], [0.0], c, dt=DT)
    assert np.allclose(np.sort_complex(eig), np.sort_complex(np.linalg.eigvals(
        lin.A + lin.B @ K)), atol=1e-10)
    # a plain callable is differentiated numerically
    eig_fd = ct.poles(fc.linearize_closed_loop(plant, lambda x, p: ens.act(x, p), [0.0, 0.0],
                                               params=[c["l"], c["m"]]))
    assert np.allclose(np.sort_complex(eig_fd), np.sort_complex(eig), atol=1e-6)


def test_mlp_ensemble_jacobian_autograd_vs_fd(plant, part):
    rng = np.random.default_rng(0)
    pols = [fc.MLPPolicy([rng.normal(0, 0.5, (8, 3)), rng.normal(0, 0.3, (1, 8))],
                         [rng.normal(0, 0.1, 8), np.zeros(1)], u_max=30.0)
            for _ in range(part.n_clusters)]
    ens = fc.FuzzyEnsemble(pols, part)
    x0, c = np.array([0.1, -0.2]), {"l": 7.0, "m": 1.0}
    J = ens.jacobian(x0, c)
    mu = part.memberships(c)[0]
    J64 = sum(m * p.jacobian(x0) for m, p in zip(mu, pols))
    assert np.allclose(J, J64, atol=1e-12)
    h = 1e-3                          # float32 actions: a coarse step
    fd = np.column_stack([(ens.act((x0 + e)[None], c) - ens.act((x0 - e)[None], c))[0] / (2 * h)
                          for e in np.eye(2) * h])
    assert np.allclose(J, fd, atol=2e-3, rtol=1e-2)


def test_explain_reports(part, lqr_bank, states, psis):
    ens = fc.FuzzyEnsemble(lqr_bank, part, fusion="hull", agreement_tol=1e6)
    info = ens.explain(states, psis)
    assert info["u"].shape == (40, 1) and info["actions"].shape == (6, 40, 1)
    assert np.array_equal(info["kept"], info["weights"] > 0)
    assert all(d == [] for d in info["dropped"])


@pytest.mark.parametrize("kwargs, err", [
    ({"fusion": "linear"}, fc.FerlValueError),
    ({"agreement_tol": -0.1}, fc.FerlValueError),
    ({"agreement_tol": np.nan}, fc.FerlValueError),
    ({"agreement_tol": [1.0, 2.0]}, fc.FerlValueError),
    ({"agreement_units": "percent"}, fc.FerlValueError),
    ({"param_names": ("l", "mass")}, fc.FerlDimension),
    ({"typo": 1}, TypeError),
])
def test_bad_ensemble_arguments(part, lqr_bank, kwargs, err):
    with pytest.raises(err):
        fc.FuzzyEnsemble(lqr_bank, part, **kwargs)


def test_bad_ensemble_inputs(plant, part, lqr_bank, states, psis):
    with pytest.raises(fc.FerlDimension, match="6 centres"):
        fc.FuzzyEnsemble(list(lqr_bank)[:5], part)
    with pytest.raises(fc.FerlArgument):
        fc.FuzzyEnsemble(lqr_bank, part.centers)
    with pytest.raises(fc.FerlArgument):
        fc.FuzzyEnsemble("bank", part)
    unbounded = [fc.LinearPolicy([[1.0, 0.0]])] * 6
    with pytest.raises(fc.FerlValueError, match="u_max"):
        fc.FuzzyEnsemble(unbounded, part, agreement_tol=0.1, agreement_units="range")
    swapped = [fc.LinearPolicy([[1.0, 0.0]], metadata={"center": part.center_dict(5 - i)})
               for i in range(6)]
    with pytest.raises(fc.FerlDimension, match="trained at centre"):
        fc.FuzzyEnsemble(swapped, part)
    line = fc.FuzzyPartition([[6.0, 1.0], [7.0, 1.0], [8.0, 1.0]], space=plant.default_space)
    with pytest.raises(fc.FerlValueError, match="Delaunay"):
        fc.FuzzyEnsemble(list(lqr_bank)[:3], line, fusion="hull", check_centers=False)
    ens = fc.FuzzyEnsemble(lqr_bank, part)
    bad = psis.copy()
    bad[0, 0] = np.nan
    with pytest.raises(fc.FerlValueError, match="finite"):
        ens.act(states, bad)
    with pytest.raises(fc.FerlDimension):
        ens.act(np.zeros((40, 3)), psis)            # wrong state / observation width
    with pytest.raises(fc.FerlDimension, match="rows"):
        ens.act(states, psis[:3])
    with pytest.raises(fc.FerlDimension):
        ens.act(states, {"l": 7.0, "mass": 1.0})
    with pytest.raises(fc.FerlArgument):
        ens.act(states, None)
    with pytest.raises(fc.FerlValueError):
        fc.create_ensemble_iosystem(ens, plant, scheduling="estimated")
    with pytest.raises(fc.FerlArgument):
        fc.create_ensemble_iosystem(lqr_bank, plant)
    with pytest.raises(TypeError):
        fc.create_ensemble_iosystem(ens, plant, state=3)
    with pytest.raises(fc.FerlDimension, match="static"):
        fc.create_ensemble_iosystem(ens, plant, states=2)
    assert fc.create_ensemble_iosystem(ens, plant, states=0).nstates == 0
    with pytest.raises(fc.FerlDimension):
        fc.create_ensemble_iosystem(ens, plant, inputs=["theta"])
    with pytest.raises(fc.FerlDimension):
        fc.linearize_closed_loop(plant, ens, [0.0, 0.0, 0.0], {"l": 7.0, "m": 1.0})


def test_agreement_with_two_actions(part):
    good = fc.LinearPolicy([[1.0, 0.0], [0.0, 1.0]])
    off = fc.LinearPolicy([[1.0, 0.0], [0.0, -1.0]])     # disagrees in the 2nd action only
    pols = [good, good, off, good, good, good]
    ens = fc.FuzzyEnsemble(pols, part, agreement_tol=[0.1, 0.5])
    x = np.tile([0.3, 1.0], (5, 1))
    psi = part.centers[[0, 1, 3, 4, 5]] * 0.98 + part.centers[2] * 0.02
    info = ens.explain(x, psi)
    assert all(d == [2] for d in info["dropped"])
    assert np.allclose(ens.act(x, psi), good(x))
    loose = fc.FuzzyEnsemble(pols, part, agreement_tol=[0.1, 5.0])
    assert all(d == [] for d in loose.explain(x, psi)["dropped"])


def test_record_agreement_during_rollout(plant, part):
    good = fc.LinearPolicy([[300.0, 150.0]], u_max=50.0)
    wrong = fc.LinearPolicy([[-300.0, -150.0]], u_max=50.0)
    pols = [good, good, wrong, good, good, good]
    ens = fc.FuzzyEnsemble(pols, part, agreement_tol=1.0, record=True)
    psi = part.centers[[0, 1]] * 0.9 + part.centers[[3, 4]] * 0.1
    res = fc.rollout(plant, ens, psi, [0.2, 0.0], 30)
    log = np.array(ens.agreement_log)                  # (steps, N, K)
    assert log.shape == (30, 2, 6)
    moving = np.abs(res.actions[:, :, 0]).T > 1.0      # wrong disagrees while |u| > tol / 2
    assert np.array_equal(~log[:, :, 2] & moving, moving)
    fc.rollout(plant, ens, psi, [0.2, 0.0], 5)         # reset() clears the log
    assert len(ens.agreement_log) == 5


def _agree_reference(a, w, tol):
    """The agreement rule written literally, one plant at a time (float32 differences)."""
    K, N = a.shape[:2]
    a, tol = a.astype(np.float32), np.asarray(tol, dtype=np.float32)
    kept = np.zeros((N, K), dtype=bool)
    for n in range(N):
        cand = [i for i in range(K) if w[n, i] > 0]
        ok = {(i, j): bool(np.all(np.abs(a[i, n] - a[j, n]) <= tol)) for i in cand for j in cand}
        score = {i: sum(w[n, j] for j in cand if ok[i, j]) for i in cand}
        best = max(score.values())
        ties = [i for i in cand if score[i] >= best * (1 - 1e-6)]
        anchor = max(ties, key=lambda i: w[n, i])
        kept[n, [j for j in cand if ok[anchor, j]]] = True
    return kept


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_agreement_matches_literal_rule(part, seed):
    rng = np.random.default_rng(seed)
    K, N = part.n_clusters, 60
    a = np.round(rng.normal(0, 2, (K, N, 2)), 1)        # ties and exact borders on purpose
    a[:, :20] = a[:1, :20]                              # unanimous plants
    w = rng.random((N, K)) ** 3
    w[rng.random((N, K)) < 0.2] = 0.0
    w[:, 0] += 1e-3
    w /= w.sum(axis=1, keepdims=True)
    ens = fc.FuzzyEnsemble([fc.LinearPolicy(np.zeros((2, 2)))] * K, part,
                           agreement_tol=[1.0, 1.5])
    kept, _ = ens._agree(a, w)
    assert np.array_equal(kept, _agree_reference(a, w, np.array([1.0, 1.5])))


def test_linearize_closed_loop_returns_one_system_as_ct_linearize_does(lqr_bank):
    """One StateSpace (poles via ct.poles), params= by keyword; a missing params is refused."""
    plant = pendulum.plant(u_max=50.0)
    sys = fc.linearize_closed_loop(plant, lqr_bank[0], [0.0, 0.0],
                                   params={"l": 7.0, "m": 1.5})
    assert isinstance(sys, ct.StateSpace) and sys.dt == plant.dt
    lin = plant.linearize([0.0, 0.0], [0.0], params={"l": 7.0, "m": 1.5}, dt=plant.dt)
    np.testing.assert_allclose(sys.B, lin.B)
    with pytest.raises(fc.FerlArgument, match="params="):
        fc.linearize_closed_loop(plant, lqr_bank[0], [0.0, 0.0])

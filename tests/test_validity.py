"""ValidityMap and ValidatedEnsemble: choices against brute force, persistence, bad input."""

import json

import control as ct
import numpy as np
import pytest
import torch

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

torch.set_num_threads(1)
SPACE = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


def _halves(k=1):
    """Policy 0 succeeds on the light half, policy 1 on the heavy half."""
    plants = np.column_stack([np.full(8, 7.0), [0.6, 0.8, 1.0, 1.2, 1.8, 2.0, 2.2, 2.4]])
    heavy = plants[:, 1] > 1.5
    off = np.column_stack([np.where(heavy, 1.0, 0.01), np.where(heavy, 0.02, 2.0)])
    return fc.ValidityMap(plants, off, SPACE, k=k), plants, heavy


def _oracle_choice(plants, offsets, tol, q, k, skip=None):
    """Brute force: k nearest by explicit distances, most successes, then least mean offset."""
    z = (plants - SPACE.low) / (np.array(SPACE.high) - SPACE.low)
    zq = (q - SPACE.low) / (np.array(SPACE.high) - SPACE.low)
    d = np.sqrt(((z - zq) ** 2).sum(1))
    if skip is not None:
        d[skip] = np.inf
    idx = np.argsort(d, kind="stable")[:k]
    votes = (offsets[idx] <= tol).sum(0)
    mean = np.minimum(offsets[idx], np.pi).mean(0)
    best = np.flatnonzero(votes == votes.max())
    return int(best[np.argmin(mean[best])])


def test_halves_choose_the_policy_that_works():
    vmap, plants, heavy = _halves(k=3)
    q = np.array([[7.0, 0.7], [6.1, 2.4], [7.9, 0.55]])
    assert vmap.choose(q).tolist() == [0, 1, 0]
    w = vmap.weights(q)
    np.testing.assert_array_equal(w, np.eye(2)[[0, 1, 0]])
    assert vmap.loo_failure(1) == 0.0
    np.testing.assert_allclose(vmap.failure_of_each(), [heavy.mean(), 1 - heavy.mean()])


def test_choice_and_leave_one_out_match_brute_force():
    rng = np.random.default_rng(3)
    plants = SPACE.sample(60, seed=1)
    off = rng.exponential(0.1, size=(60, 4))
    off[rng.random((60, 4)) < 0.05] = np.inf
    q = SPACE.sample(25, seed=2)
    for k in (1, 3, 7):
        vmap = fc.ValidityMap(plants, off, SPACE, tol=0.1, k=k)
        want = [_oracle_choice(plants, off, 0.1, qi, k) for qi in q]
        assert vmap.choose(q).tolist() == want
        loo = [_oracle_choice(plants, off, 0.1, plants[i], k, skip=i) for i in range(60)]
        fail = 1 - np.mean(off[np.arange(60), loo] <= 0.1)
        assert vmap.loo_failure() == pytest.approx(fail)


def test_ties_go_to_the_smaller_mean_offset():
    plants = np.array([[7.0, 1.0], [7.0, 1.1]])
    off = np.array([[0.05, 0.01], [0.06, 0.02]])          # both succeed twice
    vmap = fc.ValidityMap(plants, off, SPACE, k=2)
    assert vmap.choose([[7.0, 1.05]]).tolist() == [1]


def test_select_k_takes_the_least_loo_failure_largest_on_ties():
    rng = np.random.default_rng(0)
    plants = SPACE.sample(80, seed=4)
    off = rng.exponential(0.1, size=(80, 3))
    vmap = fc.ValidityMap(plants, off, SPACE)
    vmap.select_k((1, 2, 3, 5))
    table = {k: vmap.loo_failure(k) for k in (1, 2, 3, 5)}
    assert vmap.loo == table
    best = min(table.values())
    assert vmap.k == max(k for k, v in table.items() if v == best)


def test_round_trip_keeps_choices_and_inf():
    rng = np.random.default_rng(5)
    plants = SPACE.sample(30, seed=6)
    off = np.round(rng.exponential(0.1, size=(30, 3)), 6)
    off[0, 1] = np.inf
    vmap = fc.ValidityMap(plants, off, SPACE, k=3).select_k((1, 3))
    text = json.dumps(vmap.to_dict(), allow_nan=False)
    back = fc.ValidityMap.from_dict(json.loads(text))
    q = SPACE.sample(50, seed=7)
    assert back.k == vmap.k and back.loo == vmap.loo
    np.testing.assert_array_equal(back.choose(q), vmap.choose(q))
    assert np.isinf(back.offsets[0, 1])


def _lqr_bank(plant, part):
    import control as ct

    pols = []
    for i in range(part.n_clusters):
        sysd = plant.linearize([0.0, 0.0], [0.0], part.center_dict(i), dt=0.05)
        K, _, _ = ct.dlqr(sysd.A, sysd.B, np.diag([1.0, 0.1]), np.array([[1e-3]]))
        pols.append(fc.LinearPolicy(K * (i + 1), u_max=50.0))
    return fc.PolicyBank(pols)


def test_validated_fusion_applies_the_chosen_policy_alone():
    plant = pendulum.plant(u_max=50.0)
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=plant.default_space)
    bank = _lqr_bank(plant, part)
    vmap, _, _ = _halves(k=1)
    ens = fc.ValidatedEnsemble(bank, part, vmap)
    x = np.array([[0.1, 0.0], [0.2, 0.1]])
    psi = np.array([[7.0, 0.7], [7.0, 2.3]])
    a = bank.act(x)
    np.testing.assert_allclose(ens.act(x, psi), np.stack([a[0, 0], a[1, 1]]))
    rev = fc.ValidatedEnsemble(bank, part, vmap, param_names=("m", "l"))
    np.testing.assert_allclose(rev.act(x, psi[:, ::-1]), ens.act(x, psi))
    # python-control block: the same static map, scheduled on fixed parameters
    blk = fc.create_ensemble_iosystem(ens, plant, scheduling="fixed", params={"l": 7.0,
                                                                            "m": 2.3})
    y = blk.output(0.0, [], [0.2, 0.1])
    np.testing.assert_allclose(y, ens.act64(np.array([0.2, 0.1]), [7.0, 2.3]))
    assert isinstance(blk, ct.NonlinearIOSystem)
    # the removed fusion="validated" flag's formula, bit for bit: one-hot weights of the map's
    # choice through the ensemble's agreement rule and blend
    agree = fc.ValidatedEnsemble(bank, part, vmap, agreement_tol=0.5, agreement_units="range")
    plain = fc.FuzzyEnsemble(bank, part, agreement_tol=0.5, agreement_units="range")
    for prec, got in (("float32", agree.act(x, psi)), ("exact", agree.act64(x, psi))):
        assert got.tobytes() == plain._combine(x, vmap.weights(psi), prec)[0].tobytes()
    assert repr(agree).startswith("ValidatedEnsemble(K=2, fusion='validated', agreement_tol")


def test_build_validity_map_matches_single_rollouts():
    plant = pendulum.plant(u_max=50.0)
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=plant.default_space)
    bank = _lqr_bank(plant, part)
    task = pendulum.swingup_task(u_max=50.0, steps=40, success_time=1.0)
    plants = plant.default_space.sample(6, seed=0)
    vmap = fc.build_validity_map(task, bank, plants, k=2)
    for j, pol in enumerate(bank):
        res = fc.rollout(task.plant, lambda x, p, pol=pol: pol(x), plants, task.x0, task.steps)
        want = task.final_offset(res.states)
        np.testing.assert_allclose(vmap.offsets[:, j], np.round(want, 6), atol=1e-12)
    assert vmap.k == 2 and vmap.tol == task.success_tol
    drawn = fc.build_validity_map(task, bank, 5, seed=3, candidates=(1, 2))
    assert drawn.n_plants == 5 and drawn.k in (1, 2) and set(drawn.loo) == {1, 2}


def test_pretrained_round_trip_with_validity(tmp_path):
    plant = pendulum.plant(u_max=50.0)
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=plant.default_space)
    bank = _lqr_bank(plant, part)
    vmap, _, _ = _halves(k=1)
    fc.pretrained.save(tmp_path / "b", bank, part, {"task": "t"}, validity=vmap)
    pre = fc.pretrained.load("b", path=str(tmp_path / "b"))
    assert pre.validity.k == 1 and pre.validity.n_policies == 2
    np.testing.assert_array_equal(pre.validity.offsets, vmap.offsets)
    fc.pretrained.save(tmp_path / "c", bank, part, {"task": "t"})
    assert fc.pretrained.load("c", path=str(tmp_path / "c")).validity is None
    fc.pretrained.save(tmp_path / "b", bank, part, {"task": "t"}, validity=vmap)   # replaces it
    assert fc.pretrained.load("b", path=str(tmp_path / "b")).validity.k == 1
    (tmp_path / "b" / "validity.json").write_text('{"format": "other"}')
    with pytest.raises(fc.FerlValueError, match="validity"):
        fc.pretrained.load("b", path=str(tmp_path / "b"))


@pytest.mark.parametrize("make, err, match", [
    (lambda: fc.ValidityMap([[7.0, 1.0]], [[0.1]], "space"), fc.FerlArgument, "ParameterSpace"),
    (lambda: fc.ValidityMap([[7.0]], [[0.1]], SPACE), fc.FerlDimension, "plants must be"),
    (lambda: fc.ValidityMap([[7.0, 1.0]], [[0.1], [0.2]], SPACE), fc.FerlDimension,
     "offsets must be"),
    (lambda: fc.ValidityMap([[7.0, 1.0]], [[np.nan]], SPACE), fc.FerlValueError, ">= 0"),
    (lambda: fc.ValidityMap([[7.0, 1.0]], [[-0.1]], SPACE), fc.FerlValueError, ">= 0"),
    (lambda: fc.ValidityMap([[7.0, 1.0]], [["a"]], SPACE), fc.FerlArgument, "numeric"),
    (lambda: fc.ValidityMap([[7.0, 1.0]], [[0.1]], SPACE, k=2), fc.FerlValueError,
     "at most the 1"),
    (lambda: fc.ValidityMap([[7.0, 1.0]], [[0.1]], SPACE, tol=0), fc.FerlValueError, "tol"),
    (lambda: fc.ValidityMap.from_dict({"format": "x"}), fc.FerlValueError, "validity map"),
    (lambda: fc.ValidityMap.from_dict({"format": "ferl-validity-1"}), fc.FerlValueError,
     "malformed"),
    (lambda: _halves()[0].choose([[7.0, np.nan]]), fc.FerlValueError, "finite"),
    (lambda: _halves()[0].select_k((8, 9)), fc.FerlValueError, "no candidate"),
    (lambda: _halves()[0].loo_failure(8), fc.FerlValueError, "leave-one-out"),
])
def test_bad_input(make, err, match):
    with pytest.raises(err, match=match):
        make()


def test_ensemble_rejects_a_missing_or_mismatched_map():
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=SPACE)
    bank = fc.PolicyBank([fc.LinearPolicy([[100.0, 0.0]]), fc.LinearPolicy([[300.0, 0.0]])])
    with pytest.raises(fc.FerlValueError, match="'fcm', 'hull', 'nearest'.*'validated'"):
        fc.FuzzyEnsemble(bank, part, fusion="validated")        # the fusion is its own class
    with pytest.raises(fc.FerlArgument, match="ValidityMap"):
        fc.ValidatedEnsemble(bank, part, {"k": 1})
    vmap = fc.ValidityMap([[7.0, 1.0]], [[0.1, 0.1]], SPACE, k=1)
    with pytest.raises(TypeError, match="fusion"):
        fc.ValidatedEnsemble(bank, part, vmap, fusion="hull")
    three = fc.ValidityMap([[7.0, 1.0]], [[0.1, 0.1, 0.1]], SPACE, k=1)
    with pytest.raises(fc.FerlDimension, match="3 policies"):
        fc.ValidatedEnsemble(bank, part, three)
    other = fc.ValidityMap([[7.0, 1.0]], [[0.1, 0.1]], fc.ParameterSpace(l=(6, 8), c=(0, 1)),
                           k=1)
    with pytest.raises(fc.FerlDimension, match="partition's"):
        fc.ValidatedEnsemble(bank, part, other)


def test_failure_statistics_run_the_validated_fusion_only_with_a_map():
    from ferl_ctrl.experiments.failures import FailureConfig, evaluate_offsets

    plant = pendulum.plant(u_max=50.0)
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=plant.default_space)
    bank = _lqr_bank(plant, part)
    vmap, _, _ = _halves(k=1)
    cfg = FailureConfig(grid=3, steps=120, hold=1.0, methods=("ferl", "ferl_validated"))
    psi, off = evaluate_offsets(bank, part, None, cfg, validity=vmap)
    assert set(off) == {"ferl", "ferl_validated"}
    ens = fc.ValidatedEnsemble(bank, part, vmap, agreement_tol=0.5, agreement_units="range",
                               check_centers=False)
    res = fc.rollout(plant, ens, psi, [np.pi, 0.0], 120)
    np.testing.assert_allclose(off["ferl_validated"], fc.metrics.final_offset(res, hold=1.0))
    _, plain = evaluate_offsets(bank, part, None, cfg)
    assert set(plain) == {"ferl"}

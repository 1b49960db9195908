"""SwitchedEnsemble: ``fusion``'s weights inside ``region``, ``fusion_outside``'s elsewhere."""

import pickle

import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

P = {"l": 7.1, "m": 1.3}


@pytest.fixture(scope="module")
def plant():
    return pendulum.plant(u_max=50.0)


@pytest.fixture(scope="module")
def part(plant):
    return fc.fcm(plant.default_space.grid(12), 4, space=plant.default_space, seed=0)


@pytest.fixture(scope="module")
def bank():
    rng = np.random.default_rng(3)
    return fc.PolicyBank([fc.LinearPolicy(rng.uniform(50, 400, (1, 2)), u_max=50.0)
                          for _ in range(4)])


def _states(n=200, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n)])


@pytest.mark.parametrize("outside", ["nearest", "hull", "fcm"])
@pytest.mark.parametrize("kw", [{}, {"agreement_tol": 0.05, "agreement_units": "range"}])
def test_each_row_is_the_ensemble_of_its_region(part, bank, outside, kw):
    """An independent oracle, bit for bit (the removed ``region=``/``fusion_outside=``
    flags' formula): the two plain ensembles, row by row, float32 and float64."""
    x = _states()
    psi = part.space.sample(len(x), seed=1)
    region = pendulum.near_upright(0.6)
    sw = fc.SwitchedEnsemble(bank, part, region, fusion_outside=outside, **kw)
    inside, other = fc.FuzzyEnsemble(bank, part, **kw), fc.FuzzyEnsemble(bank, part,
                                                                          fusion=outside, **kw)
    mask = np.abs(np.angle(np.exp(1j * x[:, 0]))) <= 0.6
    assert 0 < mask.sum() < len(mask)
    for f in ("act", "act64"):
        want = np.where(mask[:, None], getattr(inside, f)(x, psi), getattr(other, f)(x, psi))
        assert getattr(sw, f)(x, psi).tobytes() == want.tobytes()
    w = sw.weights(psi, x)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    np.testing.assert_array_equal(w[mask], part.memberships(psi)[mask])
    np.testing.assert_array_equal(sw.weights(psi), part.memberships(psi))   # no x: fusion's


def test_agreement_filter_and_explain_see_the_switched_weights(part, bank):
    x = _states(50, seed=2)
    sw = fc.SwitchedEnsemble(bank, part, pendulum.near_upright(0.6), agreement_tol=0.05,
                             agreement_units="range")
    inside = fc.FuzzyEnsemble(bank, part, agreement_tol=0.05, agreement_units="range")
    near = fc.FuzzyEnsemble(bank, part, fusion="nearest")
    mask = pendulum.near_upright(0.6)(x)
    got = sw.explain(x, P)
    np.testing.assert_array_equal(got["u"][mask], inside.act(x, P)[mask])
    np.testing.assert_array_equal(got["u"][~mask], near.act(x, P)[~mask])
    assert np.all(np.count_nonzero(got["weights"][~mask], axis=1) == 1)


def test_block_and_linearisation_follow_the_region(plant, part, bank):
    """The python-control block (float64) switches like act; upright it linearises
    as the blend, far from upright as the nearest policy."""
    sw = fc.SwitchedEnsemble(bank, part, pendulum.near_upright(0.6))
    ctrl = fc.create_ensemble_iosystem(sw, plant, scheduling="fixed")
    for x0, ref in ((np.array([0.1, 0.2]), fc.FuzzyEnsemble(bank, part)),
                    (np.array([2.5, 0.0]), fc.FuzzyEnsemble(bank, part, fusion="nearest"))):
        out = ctrl.output(0.0, [], x0, params=P)
        np.testing.assert_allclose(out, ref.act64(x0[None], P)[0], rtol=1e-12)
        np.testing.assert_allclose(sw.jacobian(x0, P), ref.jacobian(x0, P), rtol=1e-12)
    lin = ct.linearize(ctrl, [], np.zeros(2), params=P)
    np.testing.assert_allclose(lin.D, fc.FuzzyEnsemble(bank, part).jacobian(np.zeros(2), P),
                               rtol=1e-12)


def test_rollout_with_a_switched_ensemble_is_deterministic(plant, part, bank):
    sw = fc.SwitchedEnsemble(bank, part, pendulum.near_upright())
    psi = part.space.sample(5, seed=4)
    x0 = np.tile([np.pi, 0.0], (5, 1))
    a = fc.rollout(plant, sw, psi, x0, 40)
    b = fc.rollout(plant, sw, psi, x0, 40)
    np.testing.assert_array_equal(a.states, b.states)


def test_near_upright_wraps_pickles_and_refuses_bad_input():
    r = pendulum.near_upright(0.5)
    x = np.array([[0.5, 0.0], [-0.5001, 0.0], [2 * np.pi + 0.1, 0.0], [np.pi, 0.0]])
    np.testing.assert_array_equal(r(x), [True, False, True, False])
    r2 = pickle.loads(pickle.dumps(r))
    assert repr(r2) == "near_upright(0.5)" and np.array_equal(r2(x), r(x))
    assert pendulum.near_upright().angle == pendulum.UPRIGHT_ANGLE
    for bad in (0.0, -1.0, 4.0, float("nan")):
        with pytest.raises(ValueError, match="angle"):
            pendulum.near_upright(bad)
    with pytest.raises(fc.exceptions.FerlDimension, match="theta first"):
        r(np.zeros(3))


def test_bad_region_and_fusion_outside_get_typed_errors(part, bank):
    with pytest.raises(TypeError, match="region.*'upright'"):
        fc.SwitchedEnsemble(bank, part, "upright")
    with pytest.raises(ValueError, match="fusion_outside.*'closest'"):
        fc.SwitchedEnsemble(bank, part, pendulum.near_upright(), fusion_outside="closest")
    bad = fc.SwitchedEnsemble(bank, part, lambda x: np.ones(len(x) + 1, bool))
    with pytest.raises(fc.exceptions.FerlDimension, match=r"region\(x\).*\(3,\)"):
        bad.act(np.zeros((3, 2)), P)
    floats = fc.SwitchedEnsemble(bank, part, lambda x: np.ones(len(x)))
    with pytest.raises(fc.exceptions.FerlDimension, match="bool"):
        floats.act(np.zeros((3, 2)), P)
    assert repr(fc.SwitchedEnsemble(bank, part, pendulum.near_upright(0.6))).startswith(
        "SwitchedEnsemble(K=4, fusion='fcm', region=near_upright(0.6), fusion_outside='nearest'")
    with pytest.raises(TypeError, match="region"):
        fc.FuzzyEnsemble(bank, part, region=pendulum.near_upright())     # no flag: the class


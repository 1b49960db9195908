"""Fuzzy c-means: skfuzzy oracle, eq. fc1 closed forms, properties, bad input."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import ferl_ctrl as fc
from ferl_ctrl.fuzzy import memberships


@pytest.fixture(scope="module")
def space():
    return fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


@pytest.fixture(scope="module")
def psi(space):
    return space.grid(20)


def _match(c_ref, c):
    """Permutation perm with c_ref[perm[j]] ~ c[j]."""
    perm = [int(np.argmin(((c_ref - cj) ** 2).sum(axis=1))) for cj in c]
    assert sorted(perm) == list(range(len(c)))
    return perm


@pytest.mark.parametrize("k, q, normalised", [(4, 2.0, True), (6, 1.7, True), (5, 2.5, False)])
def test_fcm_matches_skfuzzy_from_same_init(space, psi, k, q, normalised):
    # only this test needs the optional oracle; the others run without scikit-fuzzy
    skfuzzy = pytest.importorskip("skfuzzy")
    rng = np.random.default_rng(k)
    u0 = rng.random((len(psi), k))
    u0 /= u0.sum(axis=1, keepdims=True)
    part = fc.fcm(psi, k, q=q, space=space if normalised else None, init=u0, tol=1e-10,
                  max_iter=5000)
    z = space.normalize(psi) if normalised else psi
    cntr, u, _, _, jm, p, fpc = skfuzzy.cluster.cmeans(z.T, k, q, error=1e-10, maxiter=5000,
                                                      init=u0.T, seed=0)
    perm = _match(cntr, part.normalized_centers)
    assert np.allclose(cntr[perm], part.normalized_centers, atol=1e-6)
    assert np.allclose(u.T[:, perm], part.train_memberships, atol=1e-6)
    assert part.fpc == pytest.approx(fpc, abs=1e-6)
    # J_q of the first iteration is computed from the same memberships
    assert part.history[0] == pytest.approx(jm[0], rel=1e-9)
    # memberships of the training samples by eq. fc1 equal the fit's
    assert np.allclose(part.memberships(psi), part.train_memberships, atol=1e-6)


def test_centres_in_physical_units_and_inside_space(space, psi):
    part = fc.fcm(psi, 10, space=space, seed=0)
    assert part.centers.shape == (10, 2)
    assert part.names == ("l", "m")
    assert np.all(space.contains(part.centers))
    # eq. fc2 holds at convergence (in normalised coordinates)
    z = space.normalize(psi)
    um = part.train_memberships ** 2
    c = um.T @ z / um.sum(axis=0)[:, None]
    assert np.allclose(c, part.normalized_centers, atol=1e-3)
    # J_q decreases monotonically
    assert np.all(np.diff(part.history) <= 1e-12)


def test_normalisation_makes_units_irrelevant(psi, space):
    """Rescaling an axis (kg -> g) leaves the normalised partition unchanged."""
    part = fc.fcm(psi, 5, space=space, seed=3)
    space_g = fc.ParameterSpace(l=(6.0, 8.0), m=(500.0, 2500.0))
    psi_g = psi * [1.0, 1000.0]
    part_g = fc.fcm(psi_g, 5, space=space_g, seed=3)
    assert np.allclose(part_g.centers / [1.0, 1000.0], part.centers, atol=1e-9)


def test_thirty_clusters_robust(space):
    psi = space.grid(40)
    part = fc.fcm(psi, 30, space=space, seed=0, n_init=2, tol=1e-4, max_iter=500)
    c = part.normalized_centers
    d = np.sqrt(((c[:, None] - c[None]) ** 2).sum(axis=2)) + np.eye(30)
    assert d.min() > 0.05 and not part.collapsed
    assert np.unique(part.nearest(psi)).size == 30


def test_memberships_closed_form_two_centres():
    part = fc.FuzzyPartition([[0.0], [1.0]], names=("a",))
    # eq. fc1 with q = 2: mu_1 = d2^2 / (d1^2 + d2^2)
    x = np.array([[0.25], [0.5], [2.0], [-3.0]])
    d1, d2 = np.abs(x[:, 0]), np.abs(x[:, 0] - 1.0)
    mu1 = d2**2 / (d1**2 + d2**2)
    assert np.allclose(part.memberships(x)[:, 0], mu1, atol=1e-15)
    part3 = fc.FuzzyPartition([[0.0], [1.0]], names=("a",), q=3.0)
    mu1 = d2 / (d1 + d2)
    assert np.allclose(part3.memberships(x)[:, 0], mu1, atol=1e-15)


def test_memberships_one_hot_at_centers_and_rows_sum_to_one(space, psi):
    part = fc.fcm(psi, 7, space=space, seed=1)
    mu = part.memberships(part.centers)
    assert np.array_equal(mu, np.eye(7))
    mu = part.memberships(psi)
    assert np.allclose(mu.sum(axis=1), 1.0, atol=1e-12)
    # far outside the space: still valid, nearest centre dominates
    far = part.memberships({"l": [1e6, -1e6], "m": [0.0, 1e8]})
    assert np.all(np.isfinite(far)) and np.allclose(far.sum(axis=1), 1.0)
    tiny = part.memberships(part.centers[:1] + 1e-300)
    assert np.allclose(tiny, np.eye(7)[:1])


def test_memberships_invariant_to_permuting_samples(space, psi):
    part = fc.fcm(psi, 6, space=space, seed=2)
    perm = np.random.default_rng(0).permutation(len(psi))
    assert np.array_equal(part.memberships(psi[perm]), part.memberships(psi)[perm])
    # and the fit itself from permuted samples (same permuted init) gives the same centres
    u0 = part.train_memberships
    a = fc.fcm(psi, 6, space=space, init=u0, tol=1e-10)
    b = fc.fcm(psi[perm], 6, space=space, init=u0[perm], tol=1e-10)
    assert np.allclose(a.centers, b.centers, atol=1e-9)


def test_memberships_accept_dict_in_any_order(space, psi):
    part = fc.fcm(psi, 4, space=space, seed=0)
    by_dict = part.memberships({"m": psi[:, 1], "l": psi[:, 0]})
    assert np.array_equal(by_dict, part.memberships(psi))


@settings(max_examples=60, deadline=None)
@given(c=arrays(np.float64, (5, 2), elements=st.floats(-1e3, 1e3)),
       x=arrays(np.float64, (8, 2), elements=st.floats(-1e6, 1e6)),
       q=st.floats(1.05, 5.0))
def test_memberships_property_finite_in_unit_interval(c, x, q):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mu = memberships(((x[:, None] - c[None]) ** 2).sum(axis=2), q)
    assert np.all(np.isfinite(mu))
    assert np.all((mu >= 0) & (mu <= 1))
    assert np.allclose(mu.sum(axis=1), 1.0, atol=1e-12)


def test_choose_n_clusters_finds_blobs():
    rng = np.random.default_rng(0)
    centres = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    blobs = np.concatenate([rng.normal(c, 0.04, (25, 2)) for c in centres])
    best, scores = fc.choose_n_clusters(blobs, [2, 3, 4, 5, 6])
    assert best == 4 and set(scores) == {2, 3, 4, 5, 6}
    assert fc.choose_n_clusters(blobs, [2, 3, 4, 5], index="fpc")[0] == 4


def test_to_dict_round_trip(space, psi):
    part = fc.fcm(psi, 4, space=space, seed=0)
    back = fc.FuzzyPartition.from_dict(part.to_dict())
    assert np.array_equal(back.memberships(psi), part.memberships(psi))


@pytest.mark.parametrize("kwargs, err", [
    ({"q": 1.0}, fc.FerlValueError),
    ({"q": 0.5}, fc.FerlValueError),
    ({"n_clusters": 1}, fc.FerlValueError),
    ({"n_clusters": 500}, fc.FerlValueError),
    ({"n_clusters": 2.5}, fc.FerlArgument),
    ({"tol": -1.0}, fc.FerlValueError),
    ({"bogus": 1}, TypeError),
    ({"init": np.ones((3, 3))}, fc.FerlDimension),
])
def test_fcm_bad_input(psi, space, kwargs, err):
    args = {"n_clusters": 3, "space": space, **kwargs}
    with pytest.raises(err):
        fc.fcm(psi[:100], **args)


def test_bad_samples_and_names(space, psi):
    bad = psi.copy()
    bad[3, 1] = np.nan
    with pytest.raises(fc.FerlValueError, match="finite"):
        fc.fcm(bad, 3, space=space)
    with pytest.raises(fc.FerlDimension):
        fc.fcm(psi[:, :1], 3, space=space)
    with pytest.raises(fc.FerlDimension, match="names"):
        fc.fcm({"l": psi[:, 0], "mass": psi[:, 1]}, 3, space=space)
    part = fc.fcm(psi, 3, space=space, seed=0)
    with pytest.raises(fc.FerlValueError):
        part.memberships([[7.0, np.nan]])
    with pytest.raises(fc.FerlDimension):
        part.memberships({"l": 7.0, "M": 1.0})
    with pytest.raises(fc.FerlDimension):
        fc.FuzzyPartition([[1.0, 2.0]], space=space, names=("m", "l"))
    with pytest.raises(fc.FerlValueError):
        fc.fcm(np.zeros((10, 2)), 3)  # fewer distinct samples than clusters

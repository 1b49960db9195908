"""ParameterSpace: names, grids, samples, normalisation, bad input."""

import numpy as np
import pytest

import ferl_ctrl as fc


@pytest.fixture
def space():
    return fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


def test_names_bounds_grid(space):
    assert space.names == ("l", "m")
    assert space.bounds == {"l": (6.0, 8.0), "m": (0.5, 2.5)}
    g = space.grid(40)
    assert g.shape == (1600, 2)
    assert np.allclose(g.min(axis=0), [6.0, 0.5]) and np.allclose(g.max(axis=0), [8.0, 2.5])
    assert len(np.unique(g, axis=0)) == 1600
    g2 = space.grid({"l": 3, "m": 5})
    assert g2.shape == (15, 2)
    # first name varies slowest
    assert np.all(g2[:5, 0] == 6.0)


def test_sample_reproducible_and_inside(space):
    a = space.sample(500, seed=3)
    b = space.sample(500, seed=3)
    assert np.array_equal(a, b)
    assert np.all(space.contains(a))


def test_normalize_roundtrip_array_and_dict(space):
    psi = space.sample(20, seed=0)
    z = space.normalize(psi)
    assert np.all((z >= 0) & (z <= 1))
    assert np.allclose(space.denormalize(z), psi, atol=1e-14)
    d = space.as_dict(psi)
    assert np.allclose(space.normalize(d), z)
    one = space.normalize({"m": 2.5, "l": 6.0})
    assert np.allclose(one, [0.0, 1.0])
    assert space.denormalize([0.5, 0.5], as_dict=True) == {"l": 7.0, "m": 1.5}


def test_contains(space):
    assert space.contains({"l": 7.0, "m": 1.0})
    assert not space.contains([9.0, 1.0])
    mask = space.contains(np.array([[7.0, 1.0], [5.0, 1.0]]))
    assert mask.tolist() == [True, False]


@pytest.mark.parametrize(
    "bounds, err",
    [
        ({"l": (8.0, 6.0)}, fc.FerlValueError),
        ({"l": (6.0, 6.0)}, fc.FerlValueError),
        ({"l": (np.nan, 6.0)}, fc.FerlValueError),
        ({"l": 6.0}, fc.FerlArgument),
        ({}, fc.FerlArgument),
    ],
)
def test_bad_bounds(bounds, err):
    with pytest.raises(err):
        fc.ParameterSpace(**bounds)


def test_bad_points(space):
    with pytest.raises(fc.FerlDimension, match="unknown"):
        space.normalize({"l": 7.0, "mass": 1.0})
    with pytest.raises(fc.FerlDimension, match=r"\(N, 2\)"):
        space.normalize(np.zeros((3, 3)))
    with pytest.raises(fc.FerlValueError, match="finite"):
        space.normalize([np.nan, 1.0])
    with pytest.raises(fc.FerlValueError):
        space.sample(0)
    with pytest.raises(fc.FerlArgument):
        space.grid(2.5)


@pytest.mark.parametrize("seed", [None, 0, 7, np.int64(3), np.random.SeedSequence(5)])
def test_sample_accepts_seeds(space, seed):
    pts = space.sample(4, seed=seed)
    assert pts.shape == (4, 2) and space.contains(pts).all()


def test_sample_generator_seed_is_used(space):
    a = space.sample(3, seed=np.random.default_rng(1))
    b = space.sample(3, seed=np.random.default_rng(1))
    assert np.array_equal(a, b)
    assert np.array_equal(space.sample(3, seed=np.int64(2)), space.sample(3, seed=2))

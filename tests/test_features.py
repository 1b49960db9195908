"""Feature maps of the parameter space (physics-aware coordinates)."""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.features import FEATURES, feature_bounds, get_feature_map

SPACE = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))


def test_pendulum_pair_closed_form_and_round_trip():
    f = get_feature_map("pendulum_dimensionless", u_max=50.0)
    psi = SPACE.sample(200, seed=0)
    z = f.forward(psi)
    np.testing.assert_allclose(z[:, 0], np.sqrt(9.81 / psi[:, 0]), rtol=1e-15)
    np.testing.assert_allclose(z[:, 1], 50.0 / (psi[:, 1] * 9.81 * psi[:, 0]), rtol=1e-15)
    np.testing.assert_allclose(f.inverse(z), psi, rtol=1e-13)
    # constant m l is constant torque ratio: the curves failures follow are feature lines
    ml = np.array([[6.0, 2.0], [8.0, 1.5]])
    assert np.isclose(*f.forward(ml)[:, 1])


def test_identity_round_trip_and_registry():
    f = get_feature_map("identity", param_names=["l", "m"])
    psi = SPACE.sample(5, seed=1)
    np.testing.assert_array_equal(f.inverse(f.forward(psi)), psi)
    assert set(FEATURES) >= {"identity", "pendulum_dimensionless"}
    g = get_feature_map(**f.to_dict()["kwargs"], name="identity")
    assert g == f


def test_bounds_cover_the_image_of_the_box():
    f = get_feature_map("pendulum_dimensionless", u_max=50.0)
    lo, hi = feature_bounds(f, SPACE)
    z = f.forward(SPACE.sample(1000, seed=2))
    assert np.all(z >= lo - 1e-12) and np.all(z <= hi + 1e-12)
    np.testing.assert_allclose(lo, [np.sqrt(9.81 / 8), 50 / (2.5 * 9.81 * 8)])
    np.testing.assert_allclose(hi, [np.sqrt(9.81 / 6), 50 / (0.5 * 9.81 * 6)])


def test_bad_inputs():
    f = get_feature_map("pendulum_dimensionless")
    with pytest.raises(fc.FerlValueError, match="unknown feature map 'pendulum_raw'"):
        get_feature_map("pendulum_raw")
    with pytest.raises(fc.FerlArgument, match="bad keywords"):
        get_feature_map("pendulum_dimensionless", umax=3)
    with pytest.raises(fc.FerlValueError, match="finite positive"):
        f.forward([[-1.0, 1.0]])
    with pytest.raises(fc.FerlDimension, match="shape \\(N, 2\\)"):
        f.forward([1.0, 2.0, 3.0])
    with pytest.raises(fc.FerlValueError, match="u_max"):
        get_feature_map("pendulum_dimensionless", u_max=0.0)
    with pytest.raises(fc.FerlDimension, match="takes"):
        feature_bounds(f, fc.ParameterSpace(m=(1, 2), l=(6, 8)))


def test_partition_in_feature_coordinates():
    """fcm in features: centres back in physical units, memberships in feature space, saved."""
    f = get_feature_map("pendulum_dimensionless", u_max=50.0)
    psi = SPACE.grid(20)
    part = fc.fcm(psi, 6, space=SPACE, seed=0, features=f)
    lo, hi = feature_bounds(f, SPACE)
    # the same clustering done by hand on the normalised features
    z = (f.forward(psi) - lo) / (hi - lo)
    ref = fc.fcm(z, 6, seed=0, names=("a", "b"))
    np.testing.assert_allclose((f.forward(part.centers) - lo) / (hi - lo), ref.centers,
                               atol=1e-10)
    np.testing.assert_allclose(part.memberships(psi), ref.memberships(z), atol=1e-10)
    raw = fc.fcm(psi, 6, space=SPACE, seed=0)
    assert not np.allclose(part.centers, raw.centers)
    again = fc.FuzzyPartition.from_dict(part.to_dict())
    assert again.features == f
    np.testing.assert_allclose(again.memberships(psi), part.memberships(psi), rtol=1e-14)
    moved = part.with_centers(part.centers[:3])
    assert moved.features == f and moved.n_clusters == 3
    with pytest.raises(fc.FerlArgument, match="needs a space"):
        fc.FuzzyPartition([[7.0, 1.0]], names=("l", "m"), features=f)
    with pytest.raises(fc.FerlArgument, match="registered feature map"):
        fc.FuzzyPartition.from_dict({**part.to_dict(), "features": "pendulum_dimensionless"})
    with pytest.raises(fc.FerlValueError, match="unknown feature map"):
        fc.FuzzyPartition.from_dict({**part.to_dict(),
                                     "features": {"name": "os.system", "kwargs": {}}})

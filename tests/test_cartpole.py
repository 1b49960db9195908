"""The cart-pole model, its task, the shipped bank and the committed results."""

import json
import os

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import cartpole

RESULTS = os.path.join(os.path.dirname(__file__), "..", "docs", "results", "cartpole")
DOCS = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", "models.rst")


def _lagrange(state, F, M, m, l, g=9.81):
    """Textbook cart-pole (point mass on a massless rod): solve the 2 x 2 mass matrix."""
    pos, vel, th, om = state
    mass = np.array([[M + m, m * l * np.cos(th)], [m * l * np.cos(th), m * l**2]])
    rhs = np.array([F + m * l * om**2 * np.sin(th), m * g * l * np.sin(th)])
    xdd, thdd = np.linalg.solve(mass, rhs)
    return np.array([vel, xdd, om, thdd])


def test_casadi_rhs_matches_the_lagrange_equations():
    plant = cartpole.plant()
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = np.array([rng.uniform(-2.3, 2.3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi),
                      rng.uniform(-6, 6)])
        F = rng.uniform(-15, 15)
        psi = plant.default_space.sample(1, rng)[0]
        got = plant.rhs(x, [F], psi)
        np.testing.assert_allclose(np.ravel(got), _lagrange(x, F, *psi), rtol=1e-12,
                                   atol=1e-12)


def test_force_is_saturated_and_the_end_stops_act_only_off_the_track():
    plant = cartpole.plant(F_max=15.0)
    psi = [1.0, 0.2, 0.6]
    x = np.array([0.5, 0.0, 0.1, 0.0])
    np.testing.assert_allclose(plant.rhs(x, [100.0], psi), plant.rhs(x, [15.0], psi))
    off = np.array([2.6, 1.0, 0.0, 0.0])
    stop = -cartpole.STOP_STIFFNESS * 0.2 - cartpole.STOP_DAMPING * 1.0
    np.testing.assert_allclose(np.ravel(plant.rhs(off, [0.0], psi)),
                               _lagrange(off, stop, *psi), rtol=1e-9)


def test_linearisation_at_upright_is_the_analytic_one():
    plant = cartpole.plant()
    rng = np.random.default_rng(4)
    for psi in plant.default_space.sample(5, rng):
        lin = plant.linearize(np.zeros(4), [0.0], psi)
        A, B = cartpole.upright_linearization(*psi)
        np.testing.assert_allclose(lin.A, A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(lin.B, B, rtol=1e-12, atol=1e-12)


def test_task_starts_tilted_at_rest_and_tests_angle_and_cart():
    task = cartpole.task()
    x0 = task.sample_x0(1000, 0)
    assert np.all(np.abs(x0[:, 2]) <= cartpole.THETA0) and np.ptp(x0[:, 2]) > 0.5
    assert np.all(x0[:, [0, 1, 3]] == 0)
    states = np.zeros((2, task.steps + 1, 4))
    states[1, -1, 0] = 0.6                         # the cart 0.6 m off at the end: failure
    assert task.success(states).tolist() == [True, False]
    assert task.observe(np.array([[0.1, 0.2, np.pi / 2, 0.3]])).round(6).tolist() == \
        [[0.1, 0.2, 0.0, 1.0, 0.3]]
    import pickle

    assert pickle.loads(pickle.dumps(task)).name == "cartpole-balance"


def test_lqr_balances_the_nominal_plant():
    task = cartpole.task()
    lqr = fc.LQR(task.plant, Q=task.state_cost, R=1e-3, params=cartpole.NOMINAL)
    res = fc.rollout(task.plant, lqr, cartpole.NOMINAL, [0.0, 0.0, 0.3, 0.0], steps=task.steps)
    assert task.success(res.states)[0]


# ------------------------------------------------------------------ the shipped bank

@pytest.mark.parametrize("name, k", [("cartpole-c8", 8), ("cartpole-c10", 10)])
def test_shipped_bank_loads_with_its_task_map_and_3d_partition(name, k):
    from ferl_ctrl.experiments.cartpole import MODEL, VALIDATION_SEED

    pre = fc.pretrained.load(name)                           # shipped model: no trusted=True
    assert isinstance(pre.task, cartpole.BalanceTask) and pre.manifest["model"] == MODEL
    assert len(pre.bank) == pre.partition.n_clusters == k
    assert pre.partition.space.names == ("M", "m", "l") and pre.partition.centers.shape == (k, 3)
    assert pre.validity is not None and pre.validity.n_policies == k
    assert pre.manifest["validity"]["seed"] == VALIDATION_SEED
    assert pre.dt == cartpole.DT


def test_shipped_policies_balance_their_own_centres():
    pre = fc.pretrained.load("cartpole-c8")
    task = pre.task
    starts = np.array([[0.0, 0.0, th, 0.0] for th in (-0.25, 0.1, 0.28)])
    ok = {}
    for k, pol in enumerate(pre.bank):
        psi = np.repeat(pre.partition.centers[k][None], len(starts), axis=0)
        res = fc.rollout(task.plant, lambda x, _p, pol=pol: pol(x), psi, starts,
                         steps=task.steps)
        ok[k] = task.success(res.states).all()
    claimed = {k: bool(r["center_success"]) for k, r in enumerate(pre.manifest["per_center"])}
    assert all(ok[k] for k in ok if claimed[k]), (ok, claimed)
    assert sum(ok.values()) >= 6
    ens = fc.FuzzyEnsemble(pre.bank, pre.partition)
    psi = pre.partition.centers
    res = fc.rollout(task.plant, ens, psi, np.tile([0.0, 0.0, 0.2, 0.0], (len(psi), 1)),
                     steps=task.steps)
    assert task.success(res.states).mean() >= 0.75


@pytest.mark.parametrize("sub, bank", [("", "cartpole-c8"), ("refined", "cartpole-c10")])
def test_committed_results_match_the_docs(sub, bank):
    from ferl_ctrl.experiments.cartpole import docs_table

    folder = os.path.join(RESULTS, sub)
    if sub and not os.path.isdir(folder):
        pytest.skip("no refined cart-pole results committed")
    with open(os.path.join(folder, "cartpole.json")) as fh:
        res = json.load(fh)
    with open(DOCS) as fh:
        text = fh.read()
    assert docs_table(res) in text
    m = res["methods"]
    assert res["n_plants"] == 500 and res["bank"] == (bank or res["bank"])
    assert res["bank"] in fc.pretrained.available()
    for r in m.values():
        assert r["n"] == 500 and abs(r["failure"] - r["failures"] / 500) < 1e-12
        assert r["wilson95"][0] <= r["failure"] <= r["wilson95"][1]
    assert res["goals"]["ferl_within_2pp_of_lqr"] == \
        (100 * (m["ferl"]["failure"] - m["lqr"]["failure"]) <= 2.0)
    for name in ("partition.png", "failures.png"):
        assert os.path.isfile(os.path.join(folder, name))

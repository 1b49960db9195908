"""Your own plant (issue 29, items 1-3 and 6): python-control systems everywhere.

Oracles: python-control itself (``ct.linearize``, ``ct.input_output_response``,
``ct.sample_system``), the shipped CasADi pendulum (the same physics written by
hand), closed forms (a first-order lag).
"""

import warnings

import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

BOX = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
P = {"l": 7.2, "m": 1.3}


def pend_rhs(t, x, u, p):
    """The paper's pendulum written for python-control with NumPy (theta = 0 upright)."""
    torque = np.clip(u[0], -p["u_max"], p["u_max"])
    return np.array([x[1], p["g"] / p["l"] * np.sin(x[0]) + torque / (p["m"] * p["l"] ** 2)])


def pend_sys(dt=0):
    params = {"g": 9.81, "l": 7.0, "m": 1.0, "u_max": 50.0}
    if dt:
        def upd(t, x, u, p):      # one explicit Euler step: a discrete map of its own
            return np.asarray(x) + dt * pend_rhs(t, x, u, p)
    else:
        upd = pend_rhs
    return ct.nlsys(upd, None, states=["theta", "omega"], inputs=["u"],
                    outputs=["theta", "omega"], params=params, dt=dt,
                    name="pend_d" if dt else "pend_c")


@pytest.fixture(scope="module")
def ensemble():
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0], [7.0, 2.4]], space=BOX)
    pols = [fc.LinearPolicy([[k, k / 2]], u_max=50.0) for k in (250.0, 300.0, 350.0)]
    return fc.FuzzyEnsemble(pols, part, precision="float64", dt=0.05)


# ------------------------------------------------------------------ item 1: conversion
def test_traced_continuous_nlsys_is_the_shipped_pendulum():
    plant = fc.from_iosys(pend_sys(), space=BOX, dt=0.05, wrap_states=["theta"])
    ref = pendulum.plant(u_max=50.0)
    assert plant.param_names == ("l", "m") and plant.constants["g"] == 9.81
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=(50, 2)) * 3, rng.normal(size=(50, 1)) * 80
    psi = BOX.sample(50, seed=1)
    np.testing.assert_allclose(plant.rhs(x, u, psi), ref.rhs(x, u, psi), rtol=1e-13)
    np.testing.assert_allclose(plant.step(x, u, psi), ref.step(x, u, psi), rtol=1e-12,
                               atol=1e-12)


def test_traced_jacobian_matches_python_control_linearize():
    sys = pend_sys()
    plant = fc.as_plant(sys, space=BOX, dt=0.05)
    x0, u0 = [0.4, -0.3], [2.0]
    ours = plant.linearize(x0, u0, P)
    theirs = ct.linearize(sys, x0, u0, params=P)         # python-control's differences
    np.testing.assert_allclose(ours.A, theirs.A, atol=1e-6)
    np.testing.assert_allclose(ours.B, theirs.B, atol=1e-6)


def test_discrete_nlsys_is_its_map():
    sys = pend_sys(dt=0.05)
    plant = fc.as_plant(sys, space=BOX)
    assert plant.discrete and plant.dt == 0.05 and plant.isdtime()
    x, u = np.array([0.3, -0.2]), np.array([4.0])
    want = sys.updfcn(0, x, u, {**sys.params, **P})
    np.testing.assert_allclose(plant.step(x, u, P, wrap=False), want, rtol=1e-14)
    lin = plant.linearize(x, u, P)
    ref = ct.linearize(sys, x, u, params=P)
    assert lin.dt == 0.05
    np.testing.assert_allclose(lin.A, ref.A, atol=1e-6)
    with pytest.raises(fc.FerlValueError, match="discrete map"):
        plant.rhs(x, u, P)
    with pytest.raises(fc.FerlValueError, match="sampled at dt = 0.05"):
        plant.step(x, u, P, dt=0.1)
    with pytest.raises(fc.FerlValueError, match="no continuous system"):
        plant.to_iosys(dt=0)


def test_from_rhs_numpy_and_casadi_function():
    import casadi as ca

    lag = fc.from_rhs(lambda x, u, p: (u - x) / p["tau"], ["y"], ["u"], {"tau": 2.0},
                            dt=0.1)
    np.testing.assert_allclose(lag.rhs([1.0], [0.0]), [-0.5])
    x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    fun = ca.Function("lag", [x, u, p], [(u - x) / p])
    lag2 = fc.from_rhs(fun, 1, 1, {"tau": 2.0}, dt=0.1)
    np.testing.assert_allclose(lag2.step([1.0], [0.0]), lag.step([1.0], [0.0]), rtol=1e-15)
    # closed form of one sample under ZOH, to RK4's accuracy
    assert abs(lag.step([0.0], [1.0], wrap=False)[0] - (1 - np.exp(-0.05))) < 1e-8


def test_statespace_continuous_and_discrete():
    A, B = [[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]]
    sysc = ct.ss(A, B, np.eye(2), 0, states=["p", "v"], outputs=["p", "v"], inputs=["F"])
    plant = fc.as_plant(sysc, dt=0.1)
    assert plant.n_params == 0 and not plant.discrete and plant.output_names == ()
    res = fc.rollout(plant, lambda x, psi: -x @ np.array([[1.0], [0.5]]), None, [1.0, 0.0], 50)
    # oracle: python-control's exact ZOH sampling and its own simulation
    sysd = ct.sample_system(sysc, 0.1, "zoh")
    K = ct.ss([], [], [], [[-1.0, -0.5]], dt=0.1, inputs=["p", "v"], outputs=["F"])
    loop = ct.interconnect([sysd, K], inputs=[], outputs=["p", "v"])
    ref = ct.input_output_response(loop, res.time, 0, X0=[1.0, 0.0])
    np.testing.assert_allclose(res.states[0], ref.outputs.T, atol=1e-6)       # RK4 vs exact
    # a discrete state space is its own map: the same to rounding
    res_d = fc.rollout(sysd, lambda x, psi: -x @ np.array([[1.0], [0.5]]), None, [1.0, 0.0], 50)
    np.testing.assert_allclose(res_d.states[0], ref.outputs.T, atol=1e-12)


@pytest.mark.parametrize("body, match", [
    (lambda t, x, u, p: np.array([x[1], 1.0 if x[0] > 0 else -1.0]), "np.where"),
    (lambda t, x, u, p: np.array([x[1], -np.sin(float(x[0]))]), "NaN"),
    (lambda t, x, u, p: np.linalg.solve(np.eye(2), np.array([x[1], -x[0]])), "NumPy function"),
    (lambda t, x, u, p: np.array([x[1], -x[0] + np.sin(t)]), "depends on the time"),
    (lambda t, x, u, p: np.array([x[1], -p["k"] * x[0]]), "does not declare"),
])
def test_untraceable_updates_are_refused_with_what_to_change(body, match):
    sys = ct.nlsys(body, None, states=2, inputs=1, outputs=2, name="bad")
    with pytest.raises(fc.FerlValueError, match=match):
        fc.from_iosys(sys, dt=0.1)


def test_the_refusal_names_the_users_line():
    def upd(t, x, u, p):
        if x[0] > 0:                                   # the offending line
            return np.array([x[1], -1.0])
        return np.array([x[1], 1.0])
    sys = ct.nlsys(upd, None, states=2, inputs=1, outputs=2, name="bad")
    with pytest.raises(fc.FerlValueError, match=r"test_own_plant.py:\d+: if x\[0\] > 0"):
        fc.as_plant(sys, dt=0.1)


def test_where_and_clip_trace():
    def upd(t, x, u, p):
        return np.array([x[1], np.where(x[0] > 0, -1.0, 1.0) * np.clip(u[0], -1, 1)])
    plant = fc.as_plant(ct.nlsys(upd, None, states=2, inputs=1, outputs=2), dt=0.1)
    np.testing.assert_allclose(plant.rhs([[0.5, 0.0], [-0.5, 0.0]], [[3.0], [0.2]]),
                               [[0.0, -1.0], [0.0, 0.2]])


# ------------------------------------------------------------------ item 3: sampling
def test_sampled_continuous_plant_equals_rollout_to_1e9(ensemble):
    """Goal: ct.input_output_response of the helper's sampled plant == fc.rollout."""
    sysc = pend_sys()
    sysd = fc.sample_system(sysc, 0.05)
    assert sysd.dt == 0.05 and sysd.state_labels == sysc.state_labels and \
        sysd.params == sysc.params and sysd.continuous is sysc
    blk = fc.create_ensemble_iosystem(ensemble, sysd, scheduling="fixed")
    loop = ct.interconnect([sysd, blk], inputs=[], outputs=["theta", "omega"])
    res = fc.rollout(sysc, ensemble, P, [0.6, -0.4], 200)           # dt from the ensemble
    resp = ct.input_output_response(loop, res.time, 0, X0=[0.6, -0.4], params=P)
    err = float(np.abs(resp.outputs.T - res.states[0]).max())
    assert err <= 1e-9, err
    assert abs(res.states[0, -1, 0]) < 1e-3


def test_sample_system_is_zoh_rk4_closed_form():
    lag = ct.nlsys(lambda t, x, u, p: (u - x) / p["tau"], None, states=["y"], inputs=["u"],
                   outputs=["y"], params={"tau": 2.0})
    lagd = fc.sample_system(lag, 0.1, substeps=4)
    resp = ct.input_output_response(lagd, np.arange(21) * 0.1, 1.0, X0=0.0,
                                    params={"tau": 0.5})
    np.testing.assert_allclose(resp.outputs, 1 - np.exp(-resp.time / 0.5), atol=1e-7)
    with pytest.raises(fc.FerlValueError, match="already discrete"):
        fc.sample_system(lagd, 0.1)
    ssd = fc.sample_system(ct.ss([[-1.0]], [[1.0]], [[1.0]], 0), 0.1)   # python-control's ZOH
    np.testing.assert_allclose(ssd.A, [[np.exp(-0.1)]])


def test_continuous_plant_in_a_discrete_block_says_sample_it(ensemble):
    sysc = pend_sys()
    for make in (lambda: fc.create_ensemble_iosystem(ensemble, sysc),
                 lambda: fc.create_controller_iosystem(fc.LinearPolicy([[1.0, 1.0]]), sysc,
                                                       scheduling=None, dt=0.05),
                 lambda: fc.create_ensemble_iosystem(ensemble, pendulum.plant().to_iosys(dt=0))):
        with pytest.raises(fc.FerlValueError, match=r"fc\.sample_system"):
            make()


def test_ensemble_carries_its_sample_time(ensemble):
    assert ensemble.dt == 0.05
    with pytest.raises(fc.FerlValueError, match="trained at dt = 0.05"):
        fc.create_ensemble_iosystem(ensemble, fc.sample_system(pend_sys(), 0.1))
    with pytest.raises(fc.FerlValueError, match="trained at dt = 0.05"):
        fc.create_ensemble_iosystem(ensemble, pendulum.plant(), dt=0.1)
    pol = fc.LinearPolicy([[1.0, 1.0]], metadata={"dt": 0.02})
    ens = fc.FuzzyEnsemble([pol, pol], fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=BOX))
    assert ens.dt == 0.02
    assert fc.create_ensemble_iosystem(ens, pendulum.plant()).dt == 0.02
    other = fc.LinearPolicy([[1.0, 1.0]], metadata={"dt": 0.05})
    with pytest.raises(fc.FerlValueError, match="different sample times"):
        fc.FuzzyEnsemble([pol, other], fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=BOX))


def test_rollout_of_a_continuous_system_takes_a_policys_trained_sample_time():
    """A policy trained at dt = 0.05 (its metadata) runs a continuous nlsys sampled at 0.05
    without dt=, as the same rollout with dt=0.05 given; a policy with none still needs it."""
    pol = fc.LinearPolicy([[300.0, 150.0]], u_max=50.0, metadata={"dt": 0.05})
    a = fc.rollout(pend_sys(), pol, P, [0.2, 0.0], 40)
    b = fc.rollout(pend_sys(), pol, P, [0.2, 0.0], 40, dt=0.05)
    np.testing.assert_array_equal(a.states, b.states)
    assert a.states.shape == (1, 41, 2)
    with pytest.raises(fc.FerlValueError, match="sample time"):
        fc.rollout(pend_sys(), fc.LinearPolicy([[300.0, 150.0]], u_max=50.0), P, [0.2, 0.0], 40)


# ------------------------------------------------------------------ item 2: every entry point
def _entry_points(ensemble):
    sysd = fc.sample_system(pend_sys(), 0.05)
    Q, R = [10.0, 1.0], 1e-3
    lin = fc.LinearPolicy([[300.0, 150.0]])
    part = ensemble.partition
    return {
        "rollout": lambda plant: fc.rollout(plant, ensemble, P, [0.2, 0.0], 5),
        "LQR": lambda plant: fc.LQR(plant, Q=Q, R=R, params=P),
        "GainScheduledLQR": lambda plant: fc.GainScheduledLQR(plant, part, Q=Q, R=R),
        "create_lqr_iosystem": lambda plant: fc.create_lqr_iosystem(plant, Q=Q, R=R),
        "create_gainsched_lqr_iosystem": lambda plant: fc.create_gainsched_lqr_iosystem(
            plant, part, Q=Q, R=R),
        "linearize_closed_loop": lambda plant: fc.linearize_closed_loop(plant, ensemble,
                                                                         [0.0, 0.0], P),
        "create_ensemble_iosystem": lambda plant: fc.create_ensemble_iosystem(
            ensemble, plant, scheduling="fixed"),
        "create_controller_iosystem": lambda plant: fc.create_controller_iosystem(
            lin, plant, scheduling=None),
        "Task": lambda plant: fc.rl.Task("t", plant, [np.pi, 0.0], 10, "identity", [1.0, 0.1],
                                         [0.0], 0.1, 5),
    }, sysd


@pytest.mark.parametrize("entry", ["rollout", "LQR", "GainScheduledLQR", "create_lqr_iosystem",
                                   "create_gainsched_lqr_iosystem", "linearize_closed_loop",
                                   "create_ensemble_iosystem", "create_controller_iosystem",
                                   "Task"])
def test_every_entry_point_takes_a_python_control_system(ensemble, entry):
    calls, sysd = _entry_points(ensemble)
    calls[entry](sysd)                                     # a sampled continuous system
    calls[entry](pend_sys(dt=0.05))                        # a discrete nlsys of its own
    with pytest.raises(fc.FerlError) as err:               # anything else: typed, says what
        calls[entry]("pendulum")
    assert not isinstance(err.value, AttributeError)
    assert "python-control" in str(err.value) or "must be" in str(err.value)


def test_lqr_of_a_converted_system_is_the_shipped_plants():
    Q, R = [10.0, 1.0], 1e-3
    ours = fc.LQR(fc.sample_system(pend_sys(), 0.05), Q=Q, R=R, params=P)
    ref = fc.LQR(pendulum.plant(), Q=Q, R=R, params=P)
    np.testing.assert_allclose(ours.K, ref.K, rtol=1e-9)


def test_validity_map_and_training_take_a_task_of_a_python_control_system():
    sysd = fc.sample_system(pend_sys(), 0.05)
    task = fc.rl.Task("hold", fc.as_plant(sysd, space=BOX), [0.2, 0.0], 40, "identity",
                      [1.0, 0.1], [0.0], 0.1, 10)
    assert isinstance(task.plant, fc.Plant) and task.dt == 0.05
    assert task.plant.param_names == ("l", "m")
    good = fc.LinearPolicy([[300.0, 150.0]])
    vmap = fc.build_validity_map(task, [good, good], plants=6, candidates=(1, 3))
    assert vmap.failure_of_each().tolist() == [0.0, 0.0]
    boxless = fc.rl.Task("hold", fc.as_plant(sysd, param_names=["l", "m"]), [0.2, 0.0], 40,
                         "identity", [1.0, 0.1], [0.0], 0.1, 10)
    with pytest.raises(fc.FerlValueError, match="no parameter box"):
        fc.build_validity_map(boxless, [good], plants=4)
    assert fc.build_validity_map(boxless, [good], plants=4, space=BOX, k=1).n_plants == 4


# ------------------------------------------------------------------ item 6: where it works
def test_in_domain_and_one_warning_per_rollout(ensemble):
    assert ensemble.in_domain({"l": 7.0, "m": 1.0}).tolist() == [True]
    assert ensemble.in_domain([[9.0, 3.0], [7.0, 1.0]]).tolist() == [False, True]
    plant = pendulum.plant()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        fc.rollout(plant, ensemble, [[9.0, 3.0], [7.0, 1.0]], [0.1, 0.0], 30)
        fc.rollout(plant, ensemble, {"l": 7.0, "m": 1.0}, [0.1, 0.0], 30)
    msgs = [str(w.message) for w in rec if issubclass(w.category, UserWarning)]
    assert len(msgs) == 1 and "outside its partition's box" in msgs[0] and "'l': 9.0" in msgs[0]


def test_one_warning_per_block(ensemble):
    plant = pendulum.plant()
    blk = fc.create_ensemble_iosystem(ensemble, plant, scheduling="fixed")
    loop = ct.interconnect([plant.to_iosys(), blk], inputs=[], outputs=["theta"])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ct.input_output_response(loop, np.arange(40) * 0.05, 0, X0=[0.1, 0.0],
                                 params={"l": 8.5, "m": 1.0})
    assert sum("outside its partition" in str(w.message) for w in rec) == 1


def test_validity_map_random_starts_and_psi_factors():
    task = pendulum.swingup_task(u_max=50.0)
    law = fc.EnergySwingUp(u_max=50.0)
    light, heavy = (fc.CallablePolicy(lambda x, p=p: law(x, np.tile(p, (len(x), 1))), 1,
                                      u_max=50.0) for p in ([7.0, 1.0], [7.0, 2.2]))

    def starts(n, rng):
        return np.column_stack([np.pi + rng.uniform(-0.3, 0.3, n), rng.uniform(-0.2, 0.2, n)])
    kw = dict(plants=20, candidates=(1, 3), x0=starts)
    exact = fc.build_validity_map(task, [light, heavy], **kw)
    robust = fc.build_validity_map(task, [light, heavy], psi_factors=(0.9, 1.1), **kw)
    again = fc.build_validity_map(task, [light, heavy], psi_factors=(0.9, 1.1), **kw)
    # the robust offset is the worst over 9 plants that include the exact one
    assert np.all(robust.offsets >= exact.offsets - 1e-12)
    np.testing.assert_array_equal(robust.offsets, again.offsets)           # seeded
    with pytest.raises(fc.FerlDimension, match=r"x0\(n, rng\)"):
        fc.build_validity_map(task, [light], plants=4, x0=lambda n, rng: np.zeros((1, 2)))
    with pytest.raises(fc.FerlValueError, match="psi_factors"):
        fc.build_validity_map(task, [light], plants=4, psi_factors=(0.0,))


def test_a_users_nlsys_end_to_end_public_api_only():
    """nlsys -> Plant -> Task -> fcm -> train_policies -> ensemble -> rollout == ct loop."""
    sysc = pend_sys()
    unbounded = fc.as_plant(sysc, space=BOX, dt=0.05, wrap_states=["theta"])
    part = fc.fcm(BOX.grid(5), n_clusters=2, space=BOX, seed=0)
    cfg = fc.rl.DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    with pytest.raises(fc.FerlValueError, match="input_bounds"):
        fc.train_policies(fc.rl.Task.from_names(unbounded, "theta", steps=20), part,
                          config=cfg, progress=False)
    plant = fc.as_plant(sysc, space=BOX, dt=0.05, wrap_states=["theta"],
                        input_bounds=(-50.0, 50.0))
    task = fc.rl.Task.from_names(plant, "theta", start={"theta": (-0.3, 0.3)}, steps=20)
    bank, _ = fc.train_policies(task, part, config=cfg, progress=False, validation=2)
    ens = fc.FuzzyEnsemble(bank, part, precision="float64")
    assert ens.dt == 0.05
    res = fc.rollout(sysc, ens, P, [0.2, 0.0], 40)
    sysd = fc.sample_system(sysc, 0.05)
    loop = ct.interconnect([sysd, fc.create_ensemble_iosystem(ens, sysd, scheduling="fixed")],
                           inputs=[], outputs=["theta", "omega"])
    resp = ct.input_output_response(loop, res.time, 0, X0=[0.2, 0.0], params=P)
    np.testing.assert_allclose(resp.outputs.T, res.states[0], atol=1e-9)

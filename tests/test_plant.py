"""Pendulum Plant: closed forms, CVODES, backends, python-control front end, bad input."""

import casadi as ca
import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

G = pendulum.G


@pytest.fixture(scope="module")
def plant():
    return pendulum.plant(u_max=50.0)


@pytest.mark.parametrize("l, m", [(6.0, 0.5), (7.0, 2.0), (8.0, 2.5), (9.81, 1.0)])
def test_linearization_upright_closed_form(plant, l, m):
    sys = plant.linearize([0.0, 0.0], [0.0], {"l": l, "m": m})
    assert np.allclose(sys.A, [[0.0, 1.0], [G / l, 0.0]], atol=1e-14)
    assert np.allclose(sys.B, [[0.0], [1.0 / (m * l**2)]], atol=1e-14)
    assert sys.input_labels == ["u"] and sys.state_labels == ["theta", "omega"]
    sysd = plant.linearize([0.0, 0.0], [0.0], {"l": l, "m": m}, dt=0.05)
    assert sysd.dt == 0.05
    assert np.allclose(sysd.A, ct.c2d(sys, 0.05).A)


def test_small_oscillation_frequency_at_bottom(plant):
    l, m = 7.0, 1.3
    x = np.array([np.pi - 0.01, 0.0])
    n = 2000
    theta = np.empty(n)
    for k in range(n):
        theta[k] = x[0]
        x = plant.step(x, [0.0], {"l": l, "m": m})
    delta = np.unwrap(theta) - np.pi
    # zero crossings from negative to positive -> period
    idx = np.flatnonzero((delta[:-1] < 0) & (delta[1:] >= 0))
    frac = -delta[idx] / (delta[idx + 1] - delta[idx])
    times = (idx + frac) * plant.dt
    period = np.mean(np.diff(times))
    omega = 2 * np.pi / period
    assert abs(omega - np.sqrt(G / l)) / np.sqrt(G / l) < 1e-4


def test_rk4_matches_cvodes_over_an_episode(plant):
    """RK4 (2 substeps at dt = 0.05) vs CVODES (rtol 1e-12): |error| < 1e-6 over 20 s."""
    x_s, u_s, p_s = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 2)
    ode = plant.rhs_function(x_s, u_s, p_s)
    integ = ca.integrator("F", "cvodes", {"x": x_s, "p": ca.vertcat(u_s, p_s), "ode": ode},
                          0.0, plant.dt, {"abstol": 1e-12, "reltol": 1e-12})
    p = np.array([7.0, 1.5])
    x_rk = np.array([np.pi - 0.3, 0.0])
    x_cv = x_rk.copy()
    err = 0.0
    for k in range(400):
        u = np.array([20.0 * np.sin(0.7 * k * plant.dt)])
        x_rk = plant.step(x_rk, u, p)
        x_cv = np.array(integ(x0=x_cv, p=np.concatenate([u, p]))["xf"]).ravel()
        d = x_rk - x_cv
        d[0] = pendulum.wrap(d[0])
        err = max(err, np.max(np.abs(d)))
    assert err < 1e-6


def test_backends_agree(plant):
    rng = np.random.default_rng(0)
    n = 257
    x = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.normal(0, 2, n)])
    u = rng.uniform(-80, 80, (n, 1))
    p = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5)).sample(n, seed=1)
    ref = plant.step(x, u, p, backend="casadi")
    for backend in ("numpy", "casadi-map"):
        out = plant.step(x, u, p, backend=backend)
        d = out - ref
        d[:, 0] = pendulum.wrap(d[:, 0])
        assert np.max(np.abs(d)) < 1e-12
    assert np.allclose(plant.rhs(x, u, p), np.array(plant.rhs_function(x.T, u.T, p.T)).T,
                       atol=1e-12)


def test_saturation_and_wrap(plant):
    p = {"l": 7.0, "m": 1.0}
    a = plant.step([0.1, 0.0], [50.0], p)
    b = plant.step([0.1, 0.0], [500.0], p)
    assert np.array_equal(a, b)
    x = plant.step([3.1, 5.0], [0.0], p)
    assert -np.pi <= x[0] < np.pi


def test_rhs_symbolic(plant):
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    expr = plant.rhs(x, u, [7.0, 1.0])
    assert isinstance(expr, ca.SX) and expr.shape == (2, 1)


def _lqr_gain(plant, p):
    sysd = plant.linearize([0.0, 0.0], [0.0], p, dt=plant.dt)
    K, _, _ = ct.dlqr(sysd, np.diag([10.0, 1.0]), np.array([[1e-4]]))
    return np.asarray(K)


def test_rollout_equals_input_output_response(plant):
    p = {"l": 7.3, "m": 1.7}
    K = _lqr_gain(plant, p)
    ctrl = ct.nlsys(None, lambda t, x, u, params: -K @ np.asarray(u), inputs=["theta", "omega"],
                    outputs=["u"], dt=plant.dt, name="lqr")
    plant_sys = plant.to_iosys(params=p)
    loop = ct.interconnect([plant_sys, ctrl], inputs=[], outputs=["theta", "omega", "u"])
    steps = 200
    t = np.arange(steps + 1) * plant.dt
    x0 = [0.4, -0.2]
    resp = ct.input_output_response(loop, t, 0, X0=x0)
    res = fc.rollout(plant, lambda x, psi: -x @ K.T, p, x0, steps)
    assert np.max(np.abs(resp.outputs[:2].T - res.states[0])) < 1e-9
    assert np.max(np.abs(resp.outputs[2, :-1] - res.actions[0, :, 0])) < 1e-9


def test_to_iosys_varying_params(plant):
    sys = plant.to_iosys(varying=("m",), params={"l": 7.0})
    assert sys.input_labels == ["u", "m"]
    t = np.arange(41) * plant.dt
    m = np.where(t >= 1.0, 3.0, 1.0)
    u = np.vstack([np.full_like(t, 5.0), m])
    resp = ct.input_output_response(sys, t, u, X0=[np.pi - 0.2, 0.0])
    res = fc.rollout(plant, lambda x, psi: np.full((x.shape[0], 1), 5.0),
                     {"l": 7.0, "m": 1.0}, [np.pi - 0.2, 0.0], 40,
                     schedule={"m": [(1.0, 3.0)]})
    # the system's states are the unwrapped update, its outputs the wrapped angle
    assert np.max(np.abs(resp.outputs.T - res.states[0])) < 1e-12
    assert np.max(np.abs(plant.wrap(resp.states.T) - res.states[0])) < 1e-12
    assert resp.states[0, -1] > np.pi and res.states[0, -1, 0] < 0   # it went over the bottom


def test_schedule_changes_trajectory_exactly_from_step(plant):
    x0 = [np.pi - 0.5, 0.0]
    steps = 100

    def ctrl(x, psi):
        return np.full((x.shape[0], 1), 10.0)

    base = fc.rollout(plant, ctrl, {"l": 7.0, "m": 1.0}, x0, steps)
    step = fc.rollout(plant, ctrl, {"l": 7.0, "m": 1.0}, x0, steps,
                      schedule={"m": [(2.0, 3.0)]})
    k = 40  # t = 2 s at dt = 0.05
    assert np.array_equal(base.states[0, : k + 1], step.states[0, : k + 1])
    assert np.all(np.abs(base.states[0, k + 1] - step.states[0, k + 1]) > 1e-6)
    assert np.all(step.param("m")[0, :k] == 1.0) and np.all(step.param("m")[0, k:] == 3.0)
    # a callable schedule gives the same result
    def fn(t, psi0):
        return np.where(t >= 2.0 - 1e-9, [7.0, 3.0], psi0)

    same = fc.rollout(plant, ctrl, {"l": 7.0, "m": 1.0}, x0, steps, schedule=fn)
    assert np.array_equal(same.states, step.states)


def test_rollout_batched_per_plant_params(plant):
    psi = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5)).grid(4)
    res = fc.rollout(plant, lambda x, p: np.zeros((x.shape[0], 1)), psi, [np.pi - 0.1, 0.0], 20)
    assert res.states.shape == (16, 21, 2) and res.params.shape == (16, 21, 2)
    for i in (0, 7, 15):
        one = fc.rollout(plant, lambda x, p: np.zeros((1, 1)), psi[i], [np.pi - 0.1, 0.0], 20)
        assert np.array_equal(one.states[0], res.states[i])
    assert np.all(res.terminated == -1)
    traj = res.trajectory(3)
    assert set(traj) == {"time", "theta", "omega", "u", "l", "m"}


def test_measurement_noise_reproducible(plant):
    def ctrl(x, psi):
        return -x @ np.array([[300.0], [150.0]])

    a = fc.rollout(plant, ctrl, {}, [0.1, 0.0], 50, noise_std=[1e-3, 1e-2], seed=4)
    b = fc.rollout(plant, ctrl, {}, [0.1, 0.0], 50, noise_std=[1e-3, 1e-2], seed=4)
    assert np.array_equal(a.states, b.states)
    assert a.measurements.shape == a.states.shape
    assert not np.array_equal(a.measurements[:, :-1], a.states[:, :-1])


def test_stepper_is_rollouts_step_and_can_run_on(plant):
    """Oracle: rollout's own trajectory; the runaway plant ends there only with terminate."""
    from ferl_ctrl.sim import Stepper

    psi = [[7.0, 1.0], [1.0, 1e-12]]                   # the second runs away at once

    def ctrl(x, p):
        return np.full((x.shape[0], 1), 50.0)

    res = fc.rollout(plant, ctrl, psi, [0.1, 0.0], 20)
    loop = Stepper(plant, [0.1, 0.0], psi)
    states = loop.run(ctrl, 20)
    assert np.array_equal(states, res.states, equal_nan=True)
    assert loop.terminated.tolist() == res.terminated.tolist() == [-1, 1]
    assert np.all(np.isfinite(loop.x))                 # the ended plant's placeholder
    on = Stepper(plant, [0.1, 0.0], psi, terminate=False)
    states, ret = on.run(ctrl, 20, reward=lambda x, u: np.ones(len(x)))
    assert np.array_equal(states[0], res.states[0]) and on.terminated.tolist() == [-1, -1]
    assert np.abs(states[1, -1]).max() > fc.sim.RUNAWAY_LIMIT and ret.tolist() == [20.0, 20.0]


BAD_CASES = [
    (lambda p: fc.sim.Stepper(p.to_iosys(), [0.0, 0.0], {}), fc.FerlArgument, "Plant"),
    (lambda p: fc.sim.Stepper(p, np.zeros((3, 2)), np.ones((2, 2))), fc.FerlDimension, "rows"),
    (lambda p: fc.sim.Stepper(p, [np.nan, 0.0], {}), fc.FerlValueError, "x0"),
    (lambda p: fc.sim.Stepper(p, [0.0, 0.0], {}).run(lambda x, q: x[:, :1], 0),
     fc.FerlValueError, "steps"),
    (lambda p: fc.sim.Stepper(p, [0.0, 0.0], {}).run(None, 5), fc.FerlArgument, "callable"),
    (lambda p: p.step([0.0, 0.0], [0.0], {"l": -7.0, "m": 1.0}), fc.FerlValueError, "> 0"),
    (lambda p: p.step([0.0, 0.0], [0.0], {"l": 7.0, "m": 0.0}), fc.FerlValueError, "> 0"),
    (lambda p: p.step([0.0, 0.0], [0.0], {"l": np.nan, "m": 1.0}), fc.FerlValueError, "finite"),
    (lambda p: p.step([0.0, 0.0], [0.0], {"mass": 1.0}), fc.FerlDimension, "unknown"),
    (lambda p: p.step([0.0, 0.0, 0.0], [0.0]), fc.FerlDimension, "shape"),
    (lambda p: p.step([np.nan, 0.0], [0.0]), fc.FerlValueError, "finite"),
    (lambda p: p.step([0.0, 0.0], [0.0], dt=0.0), fc.FerlValueError, "dt"),
    (lambda p: p.step([0.0, 0.0], [0.0], dt=-0.05), fc.FerlValueError, "dt"),
    (lambda p: p.step([0.0, 0.0], [0.0], backend="jax"), fc.FerlValueError, "backend"),
    (lambda p: p.step(np.zeros((3, 2)), np.zeros((2, 1))), fc.FerlDimension, "rows"),
    (lambda p: p.to_iosys(varying=("g",)), fc.FerlDimension, "varying"),
    (lambda p: p.to_iosys(dt=-0.05), fc.FerlValueError, "dt"),
    (lambda p: p.to_iosys(dt=True), fc.FerlArgument, "dt"),
    (lambda p: pendulum.plant(u_max=-1.0), fc.FerlValueError, "u_max"),
    (lambda p: pendulum.plant(mass=1.0), fc.FerlArgument, "mass"),
    (lambda p: fc.rollout(p, None, {}, [0.0, 0.0], 5), fc.FerlArgument, "callable"),
    (lambda p: fc.rollout(p, lambda x, q: x, {}, [0.0, 0.0], 5), fc.FerlDimension, "controller"),
    (lambda p: fc.rollout(p, lambda x, q: x[:, :1] * np.nan, {}, [0.1, 0.0], 5),
     fc.FerlValueError, "non-finite"),
    (lambda p: fc.rollout(p, lambda x, q: x[:, :1], {}, [0.0, 0.0], 0), fc.FerlValueError,
     "steps"),
    (lambda p: fc.rollout(p, lambda x, q: x[:, :1], {}, [0.0, 0.0], 5, horizon=3),
     fc.FerlArgument, "horizon"),
    (lambda p: fc.rollout(p, lambda x, q: x[:, :1], {}, [0.0, 0.0], 5,
                          schedule={"m": [(1.0, -2.0)]}), fc.FerlValueError, "> 0"),
    (lambda p: fc.rollout(p, lambda x, q: x[:, :1], np.ones((3, 2)), np.zeros((2, 2)), 5),
     fc.FerlDimension, "rows"),
]


@pytest.mark.parametrize("call, err, text", BAD_CASES)
def test_bad_input(plant, call, err, text):
    with pytest.raises(err, match=text):
        call(plant)


def test_make_env_of_the_models_task_and_vectorized(plant):
    from gymnasium.utils.env_checker import check_env

    from ferl_ctrl.models import pendulum

    task = pendulum.swingup_task(u_max=50.0)
    env = fc.rl.make_env(task, params={"l": 7.0, "m": 1.0})
    check_env(env, skip_render_check=True)
    assert float(env.task.u_max[0]) == 50.0 and env.task.dt == plant.dt
    vec = fc.rl.make_env(task, params=[[6.0, 0.5], [8.0, 2.5]], vectorized=True)
    assert vec.reset(seed=0)[0].shape == (2, 3)
    with pytest.raises(fc.FerlValueError, match="num_envs"):
        fc.rl.make_env(task, space=plant.default_space, vectorized=True)
    dr = fc.rl.make_env(task, space=plant.default_space, vectorized=True, num_envs=2)
    assert plant.default_space.contains(dr.reset(seed=0)[1]["params"]).all()

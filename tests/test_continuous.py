"""python-control front end of the plant: continuous system, equilibria, timebases, responses.

Oracles: closed-form Jacobians of the pendulum, central finite differences of the
model, SciPy's ODE solver, python-control's own simulation of the same loop.
"""

import sys

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

G = pendulum.G


@pytest.fixture(scope="module")
def plant():
    return pendulum.plant(u_max=50.0)


POINTS = [  # (theta, omega, u, l, m): upright, hanging, off-equilibrium, saturated input
    (0.0, 0.0, 0.0, 9.81, 1.0),
    (np.pi, 0.0, 0.0, 7.0, 2.0),
    (1.3, -2.0, 12.0, 6.0, 0.5),
    (-2.5, 0.7, -30.0, 8.0, 2.5),
    (0.4, 0.1, 80.0, 7.5, 1.2),
    (7.0, 3.0, 5.0, 6.5, 1.5),
]


def _closed_form(theta, u, l, m, u_max=50.0):
    A = np.array([[0.0, 1.0], [G / l * np.cos(theta), 0.0]])
    B = np.array([[0.0], [0.0 if abs(u) > u_max else 1.0 / (m * l**2)]])
    return A, B


@pytest.mark.parametrize("theta, omega, u, l, m", POINTS)
def test_continuous_linearize_equals_plant_linearize(plant, theta, omega, u, l, m):
    p = {"l": l, "m": m}
    sys = plant.to_iosys(dt=0, params=p)
    assert sys.isctime() and not sys.isdtime()
    lin = ct.linearize(sys, [theta, omega], [u])
    ref = plant.linearize([theta, omega], [u], p)
    for a, b in ((lin.A, ref.A), (lin.B, ref.B), (lin.C, np.eye(2)), (lin.D, np.zeros((2, 1)))):
        np.testing.assert_allclose(a, b, atol=1e-9, rtol=0)
    A, B = _closed_form(theta, u, l, m)
    np.testing.assert_allclose(lin.A, A, atol=1e-12)
    np.testing.assert_allclose(lin.B, B, atol=1e-12)
    # params given to ct.linearize override the system's
    other = ct.linearize(plant.to_iosys(dt=0), [theta, omega], [u], params=p)
    np.testing.assert_allclose(other.A, lin.A, atol=1e-15)
    # python-control's own forward-difference linearisation of the same functions
    fd = ct.nlsys(sys.updfcn, sys.outfcn, inputs=1, outputs=2, states=2, params=sys.params)
    fdl = fd.linearize([theta, omega], [u], eps=1e-7)
    np.testing.assert_allclose(fdl.A, lin.A, atol=1e-5)


def test_linearize_with_varying_parameters_as_inputs(plant):
    x0, u0, p = np.array([0.8, -0.4]), 7.0, np.array([6.5, 1.7])
    sys = plant.to_iosys(dt=0, varying=("l", "m"))
    lin = ct.linearize(sys, x0, np.r_[u0, p])
    assert lin.B.shape == (2, 3)
    # central differences of the rhs in l and m (an independent oracle)
    for j in range(2):
        h = np.zeros(2)
        h[j] = 1e-6
        col = (plant.rhs(x0, [u0], p + h) - plant.rhs(x0, [u0], p - h)) / 2e-6
        np.testing.assert_allclose(lin.B[:, 1 + j], col, atol=1e-7)
    l, m = p
    closed = [0.0, -G / l**2 * np.sin(x0[0]) - 2 * u0 / (m * l**3)], [0.0, -u0 / (m**2 * l**2)]
    np.testing.assert_allclose(lin.B[:, 1:].T, closed, atol=1e-12)


@pytest.mark.parametrize("varying", [(), ("m",)])
def test_discrete_linearize_is_the_jacobian_of_the_step(plant, varying):
    p = {"l": 7.0, "m": 1.4}
    x0, u0 = np.array([2.0, 1.1]), np.array([9.0])
    sys = plant.to_iosys(params=p, varying=varying)
    uu = np.r_[u0, [p[v] for v in varying]]
    lin = ct.linearize(sys, x0, uu)
    assert lin.dt == plant.dt

    def F(z):
        x, u = z[:2], z[2:3]
        q = dict(p, **{v: z[3 + k] for k, v in enumerate(varying)})
        return plant.step(x, u, q, wrap=False)

    z0 = np.r_[x0, uu]
    J = np.column_stack([(F(z0 + e) - F(z0 - e)) / 2e-6 for e in np.eye(z0.size) * 1e-6])
    np.testing.assert_allclose(np.hstack([lin.A, lin.B]), J, atol=1e-7)
    # at an equilibrium: the ZOH discretisation of the continuous linearisation, up to
    # RK4's error
    if not varying:
        for xe in ([0.0, 0.0], [np.pi, 0.0]):
            at = ct.linearize(sys, xe, [0.0])
            ref = plant.linearize(xe, [0.0], p, dt=plant.dt)
            np.testing.assert_allclose(at.A, ref.A, atol=1e-7)
            np.testing.assert_allclose(at.B, ref.B, atol=1e-9)


@pytest.mark.parametrize("dt", [0, None])
@pytest.mark.parametrize("guess, eq", [
    ([np.pi - 0.3, 0.4], [np.pi, 0.0]),        # hanging
    ([np.pi, 0.0], [np.pi, 0.0]),              # exactly hanging (was theta 0.262, omega 125.65)
    ([-np.pi + 0.2, -0.3], [-np.pi, 0.0]),     # hanging, approached from the other side
    ([0.2, -0.3], [0.0, 0.0]),                 # upright
])
def test_find_operating_point_hanging_and_upright(plant, dt, guess, eq):
    sys = plant.to_iosys(dt=dt, params={"l": 7.0, "m": 1.5})
    op = ct.find_operating_point(sys, guess, [0.0])
    np.testing.assert_allclose(op.states, eq, atol=1e-8)
    np.testing.assert_allclose(op.inputs, [0.0])
    # an equilibrium: f(x) = 0 (continuous) or F(x) = x (sampled)
    nxt = sys._rhs(0.0, op.states, op.inputs)
    np.testing.assert_allclose(nxt, np.zeros(2) if dt == 0 else op.states, atol=1e-8)
    # the output reports the angle in [-pi, pi]
    assert -np.pi <= op.outputs[0] <= np.pi


def test_operating_point_with_torque_holds_an_angle(plant):
    """Hold theta = 0.5 rad: u = -m g l sin(theta) (closed form), found by ct."""
    l, m = 7.0, 1.5
    sys = plant.to_iosys(dt=0, params={"l": l, "m": m})
    op = ct.find_operating_point(sys, [0.4, 0.3], [0.0], y0=[0.5, 0.0], iy=[0], iu=[])
    assert op.inputs[0] == pytest.approx(-m * G * l * np.sin(0.5), rel=1e-9)
    np.testing.assert_allclose(op.states, [0.5, 0.0], atol=1e-12)


def test_outputs_wrap_the_angle_states_do_not(plant):
    sys = plant.to_iosys(dt=0)
    for theta, shown in [(np.pi, np.pi), (-np.pi, -np.pi), (1.0, 1.0), (3 * np.pi / 2, -np.pi / 2),
                         (-5.0, -5.0 + 2 * np.pi), (13.0, 13.0 - 4 * np.pi)]:
        y = sys.output(0.0, [theta, 0.3], [0.0])
        assert y[0] == pytest.approx(shown, abs=1e-12) and y[1] == 0.3
    # the sampled plant's update is F itself (no wrap): 2 pi never appears
    sysd = plant.to_iosys()
    x = np.array([np.pi - 1e-3, 4.0])
    nxt = sysd.dynamics(0.0, x, [0.0])
    assert nxt[0] > np.pi
    np.testing.assert_allclose(nxt, plant.step(x, [0.0], wrap=False), atol=1e-15)
    np.testing.assert_allclose(plant.wrap(nxt), plant.step(x, [0.0]), atol=1e-15)
    np.testing.assert_allclose(sysd.output(0.0, nxt, [0.0])[0], nxt[0] - 2 * np.pi, atol=1e-15)


def test_continuous_response_matches_scipy_and_sampled_plant(plant):
    """ZOH input: samples of the continuous system equal the sampled plant to RK4's error."""
    p = {"l": 6.5, "m": 1.1}
    t = np.arange(81) * plant.dt
    u = 8.0 * np.sin(1.3 * t)
    x0 = [np.pi - 0.5, 0.0]
    sysd = plant.to_iosys(params=p)
    disc = ct.input_output_response(sysd, t, u, X0=x0)
    # continuous plant with the held input, by SciPy (independent of python-control)
    x, out = np.array(x0), [np.array(x0)]
    for k in range(t.size - 1):
        sol = solve_ivp(lambda _t, z, k=k: plant.rhs(z, [u[k]], p), (t[k], t[k + 1]), x,
                        rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x)
    np.testing.assert_allclose(disc.states.T, np.array(out), atol=1e-6)
    # python-control's own solver on the continuous system (piecewise-constant input)
    sysc = plant.to_iosys(dt=0, params=p)
    tf = np.linspace(0.0, 1.0, 201)
    cont = ct.input_output_response(sysc, tf, 5.0, X0=x0, solve_ivp_kwargs={"rtol": 1e-10,
                                                                             "atol": 1e-10})
    ref = solve_ivp(lambda _t, z: plant.rhs(z, [5.0], p), (0.0, 1.0), x0, t_eval=tf,
                    rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cont.states, ref.y, atol=1e-7)


# ------------------------------------------------------------------ timebases
def _ensemble(plant):
    part = fc.fcm(plant.default_space.grid(5), 2, space=plant.default_space, seed=0)
    pols = [fc.LinearPolicy(np.array([[300.0, 150.0]]), u_max=50.0)] * 2
    return fc.FuzzyEnsemble(fc.PolicyBank(pols), part)


DISCRETE_BLOCKS = {
    "plant": lambda pl, dt: pl.to_iosys(dt=dt),
    "pid": lambda pl, dt: fc.create_pid_iosystem(kp=1.0, dt=dt),
    "swingup": lambda pl, dt: fc.create_swingup_iosystem(dt=dt),
    "lqr": lambda pl, dt: fc.create_lqr_iosystem(pl, dt=dt),
    "ensemble": lambda pl, dt: fc.create_ensemble_iosystem(_ensemble(pl), pl, dt=dt),
    "rls": lambda pl, dt: fc.create_rls_estimator(pendulum.RLS_MODEL, dt=dt),
}


@pytest.mark.parametrize("block", sorted(DISCRETE_BLOCKS))
@pytest.mark.parametrize("dt, error", [
    (True, fc.FerlArgument), (-1.0, fc.FerlValueError), (np.nan, fc.FerlValueError),
    (0, fc.FerlValueError), (0.0, fc.FerlValueError),
])
def test_discrete_blocks_refuse_unusable_dt(plant, block, dt, error):
    if block == "plant" and dt == 0:
        assert plant.to_iosys(dt=dt).isctime()      # dt = 0 is the continuous plant
        return
    with pytest.raises(error, match="dt") as info:
        DISCRETE_BLOCKS[block](plant, dt)
    if dt is True:
        assert "True" in str(info.value)


@pytest.mark.parametrize("block", sorted(DISCRETE_BLOCKS))
def test_discrete_blocks_share_the_plant_timebase(plant, block):
    sys = DISCRETE_BLOCKS[block](plant, 0.05)
    assert sys.dt == 0.05 and sys.isdtime(strict=True)


def test_mixed_timebases_are_refused_by_python_control(plant):
    """python-control 0.10 cannot interconnect a continuous plant with a discrete block
    (the docstring of Plant.to_iosys says so and shows the discrete loop)."""
    ctrl = fc.create_swingup_iosystem(scheduling="fixed", params=pendulum.NOMINAL)
    with pytest.raises(ValueError, match="timebase"):
        ct.interconnect([plant.to_iosys(dt=0), ctrl], inputs=[], outputs=["theta"])
    loop = ct.interconnect([plant.to_iosys(), ctrl], inputs=[], outputs=["theta"])
    assert loop.dt == plant.dt


# ------------------------------------------------------------------ RolloutResult -> ct
@pytest.fixture(scope="module")
def swing(plant):
    p = {"l": 7.5, "m": 2.0}
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), [[7.0, 1.0], [7.5, 2.0]],
                     [np.pi, 0.0], 200)
    ctrl = fc.create_swingup_iosystem(u_max=50.0, scheduling="fixed", params=p)
    loop = ct.interconnect([plant.to_iosys(params=p), ctrl], inputs=[],
                           outputs=["theta", "omega", "u"])
    io = ct.input_output_response(loop, res.time, 0.0, X0=[np.pi, 0.0])
    return res, io


def test_to_response_round_trip(swing):
    res, io = swing
    resp = res.to_response(1)
    assert isinstance(resp, ct.TimeResponseData)
    assert resp.output_labels == resp.state_labels == ["theta", "omega"]
    assert resp.input_labels == ["u"]
    assert resp.params == {"l": 7.5, "m": 2.0} and resp.sysname == "rollout[1]"
    assert np.array_equal(resp.time, res.time)
    assert np.array_equal(resp.outputs.T, res.states[1])
    assert np.array_equal(resp.states.T, res.states[1])
    assert np.array_equal(resp.inputs[:, :-1].T, res.actions[1])
    assert np.isnan(resp.inputs[0, -1])
    assert np.array_equal(res.to_response(-1).outputs, resp.outputs)
    assert np.array_equal(res.to_response().outputs.T, res.states[0])
    # the same loop simulated by python-control gives the same response
    np.testing.assert_allclose(resp.outputs, io.outputs[:2], atol=1e-9)
    np.testing.assert_allclose(resp.inputs[0, :-1], io.outputs[2, :-1], atol=1e-7)


def test_to_response_plot(swing):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cplt = swing[0].to_response(0).plot()
    assert len(cplt.lines.flat) >= 3          # theta, omega and u axes
    plt.close("all")


def test_to_response_and_rollout_to_pandas(swing):
    pd = pytest.importorskip("pandas")
    res = swing[0]
    df = res.to_response(1).to_pandas()
    assert list(df.columns) == ["time", "u", "theta", "omega"]
    np.testing.assert_array_equal(df["theta"].to_numpy(), res.states[1, :, 0])
    np.testing.assert_array_equal(df["u"].to_numpy()[:-1], res.actions[1, :, 0])
    ours = res.to_pandas(1)
    assert isinstance(ours, pd.DataFrame) and list(ours.columns) == ["theta", "omega", "u",
                                                                     "l", "m"]
    np.testing.assert_array_equal(ours.index.to_numpy(), res.time)
    np.testing.assert_array_equal(ours["m"].to_numpy(), res.params[1, :, 1])


def test_to_pandas_without_pandas_names_the_extra(swing, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(fc.FerlMissingDependency, match=r"ferl_ctrl\[pandas\]"):
        swing[0].to_pandas()


@pytest.mark.parametrize("i", [2, -3, 1.0, True, "0"])
def test_to_response_bad_index(swing, i):
    with pytest.raises(fc.FerlValueError, match="plant index"):
        swing[0].to_response(i)
    with pytest.raises(fc.FerlValueError, match="plant index"):
        swing[0].to_pandas(i)


# ------------------------------------------------------------------ Plant fields
def test_model_constants_are_constructor_fields():
    pl = pendulum.plant(g=9.0)
    assert dict(pl.constants) == {"g": 9.0}
    assert pendulum.plant().constants["g"] == G
    with pytest.raises(TypeError):
        pl.constants["g"] = 1.0


def test_plant_constructor_checks_constants():
    import casadi as ca

    x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    args = ("lag", x, u, p, (u - x) / p, ["y"], ["u"], ["tau"], {"tau": 2.0},
            fc.ParameterSpace(tau=(1.0, 3.0)))
    lag = fc.Plant(*args, constants={"k": 2, "step": 1.0})
    assert dict(lag.constants) == {"k": 2, "step": 1.0}
    # no angle states: outputs are the states, to_iosys(dt=0) is the lag itself
    lin = ct.linearize(lag.to_iosys(dt=0), [1.0], [0.0])
    np.testing.assert_allclose([lin.A[0, 0], lin.B[0, 0]], [-0.5, 0.5], atol=1e-15)

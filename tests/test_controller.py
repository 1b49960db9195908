"""The controller contract and its one python-control adapter (ferl_ctrl.controller)."""

import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum

DT = 0.05
P = {"l": 7.0, "m": 1.0}


@pytest.fixture(scope="module")
def plant():
    return pendulum.plant(u_max=50.0)


class PIAngle:
    """A PI law on theta in the stateful form (state: the integral of theta)."""

    state_names = ["z"]

    def __init__(self, ki=20.0):
        self.ki, self.calls = ki, 0

    def initial_state(self, n, x0=None, psi0=None):
        return np.zeros((n, 1))

    def output(self, s, x, psi):
        self.calls += 1
        return -300.0 * x[:, :1] - 150.0 * x[:, 1:2] - self.ki * s

    def update(self, s, x, psi, u):
        return s + DT * x[:, :1]


class MassScaled:
    """A static map scheduled on (m, l) in that order: u = -m l (k1 theta + k2 omega)."""

    param_names = ("m", "l")

    def __init__(self):
        self.calls = 0

    def __call__(self, x, psi):
        self.calls += 1
        ml = psi[:, 0] * psi[:, 1]
        return -(ml * (40.0 * x[:, 0] + 20.0 * x[:, 1]))[:, None]

    def jacobian(self, x, psi):
        ml = psi[0] * psi[1]
        return -ml * np.array([[40.0, 20.0]])


def _loop(plant, ctrl_sys, x0, steps=120, params=None, **plant_kw):
    loop = ct.interconnect([plant.to_iosys(params=P, **plant_kw), ctrl_sys], inputs=[],
                           outputs=["theta", "omega", "u"])
    t = np.arange(steps + 1) * DT
    n_c = ctrl_sys.nstates
    return ct.input_output_response(loop, t, 0, np.r_[x0, np.zeros(n_c)], params=params or {})


def test_stateful_controller_in_interconnect_equals_rollout(plant):
    ctrl = PIAngle()
    sys = fc.create_controller_iosystem(ctrl, plant, scheduling=None, name="pi")
    assert isinstance(sys, fc.ControllerIOSystem) and sys.controller is ctrl
    assert sys.state_labels == ["z"] and sys.input_labels == ["theta", "omega"]
    assert sys.output_labels == ["u"] and sys.dt == DT and sys.name == "pi"
    resp = _loop(plant, sys, [0.3, 0.0])
    roll = fc.rollout(plant, ctrl, P, [0.3, 0.0], steps=120)
    np.testing.assert_allclose(resp.outputs[:2].T, roll.states[0], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(resp.outputs[2, :-1], roll.actions[0, :, 0], rtol=1e-9,
                               atol=1e-9)
    # the integral state is the running sum of theta (closed form of the update)
    z = resp.states[2]
    np.testing.assert_allclose(z[1:], DT * np.cumsum(roll.states[0, :-1, 0]), rtol=1e-9,
                               atol=1e-12)


def test_static_map_scheduled_fixed_and_input_and_param_order(plant):
    ctrl = MassScaled()
    fixed = fc.create_controller_iosystem(ctrl, plant, scheduling="fixed", params={"m": 1.0})
    assert fixed.input_labels == ["theta", "omega"] and fixed.nstates == 0
    assert fixed.params["m"] == 1.0 and fixed.params["l"] == plant.default_params["l"]
    assert fixed.param_names == ["m", "l"]
    x = np.array([0.1, -0.2])
    u = fixed.output(0, [], x, params={"m": 2.0, "l": 7.0})
    np.testing.assert_allclose(u, -14.0 * (4.0 - 4.0) + 0.0, atol=1e-12)   # 40*.1 - 20*.2 = 0
    u = fixed.output(0, [], [0.1, 0.0], params={"m": 2.0, "l": 7.0})
    np.testing.assert_allclose(u, [-2.0 * 7.0 * 4.0])
    # scheduling inputs named by estimate_labels, in the order asked; ctrl still gets (m, l)
    inp = fc.create_controller_iosystem(ctrl, plant, scheduling="input",
                                        estimate_labels="{name}_est", param_names=["l", "m"])
    assert inp.input_labels == ["theta", "omega", "l_est", "m_est"]
    np.testing.assert_allclose(inp.output(0, [], [0.1, 0.0, 7.0, 2.0]), [-56.0])
    # exact linearisation through the controller's jacobian
    lin = ct.linearize(inp, [], [0.1, 0.0, 7.0, 2.0])
    np.testing.assert_allclose(lin.D[:, :2], [[-560.0, -280.0]], rtol=1e-12)
    np.testing.assert_allclose(lin.D[:, 2:], [[-8.0, -28.0]], rtol=1e-4)  # differences


def test_accepts_the_system_plant_to_iosys_made(plant):
    pol = fc.LinearPolicy([[300.0, 150.0]], u_max=50.0)
    from_sys = fc.create_controller_iosystem(pol, plant.to_iosys(varying=["m"]),
                                             scheduling=None)
    from_plant = fc.create_controller_iosystem(pol, plant, scheduling=None)
    assert from_sys.input_labels == from_plant.input_labels == ["theta", "omega"]
    assert from_sys.output_labels == ["u"] and from_sys.dt == plant.dt
    # the ensemble factory takes it too (it raised AttributeError 'param_names' before)
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=plant.default_space)
    ens = fc.FuzzyEnsemble([pol, pol], part)
    blk = fc.create_ensemble_iosystem(ens, plant.to_iosys())
    assert blk.input_labels == ["theta", "omega", "l_hat", "m_hat"]
    np.testing.assert_allclose(blk.output(0, [], [0.1, 0.0, 7.0, 1.0]),
                               pol.act(np.array([0.1, 0.0])), rtol=1e-12)
    # any python-control system: its outputs are measured, its inputs driven
    lin = ct.ss(np.eye(2), [[0.0], [DT]], np.eye(2), 0, dt=DT, inputs=["u"],
                outputs=["theta", "omega"])
    other = fc.create_controller_iosystem(pol, lin, scheduling=None)
    assert other.input_labels == ["theta", "omega"] and other.dt == DT


def test_evaluates_once_per_distinct_input(plant):
    ctrl = MassScaled()
    sys = fc.create_controller_iosystem(ctrl, plant, scheduling="fixed")
    _loop(plant, sys, [0.2, 0.0], steps=50, params=P)
    # python-control asks several times per sample; distinct inputs are one per sample,
    # plus the zero input python-control probes with
    assert ctrl.calls <= 51 + 2
    # a stateful block also sees python-control's zero-input first guess with a new state
    # every sample: two distinct inputs per sample, not the six calls python-control makes
    pi = PIAngle()
    _loop(plant, fc.create_controller_iosystem(pi, plant, scheduling=None), [0.2, 0.0],
          steps=50)
    assert pi.calls <= 2 * 51 + 2


def test_bad_arguments_are_typed_errors(plant):
    pol = fc.LinearPolicy([[1.0, 1.0]])
    for dt in (True, "0.05"):
        with pytest.raises(fc.FerlArgument, match="dt"):
            fc.create_controller_iosystem(pol, plant, dt=dt, scheduling=None)
    for dt in (0, -0.1, float("nan")):
        with pytest.raises(fc.FerlValueError, match="dt"):
            fc.create_controller_iosystem(pol, plant, dt=dt, scheduling=None)
    with pytest.raises(fc.FerlArgument, match="ctrl"):
        fc.create_controller_iosystem(3.0, plant)
    with pytest.raises(fc.FerlArgument, match="plant"):
        fc.create_controller_iosystem(pol, "pendulum")
    with pytest.raises(fc.FerlValueError, match="inputs"):
        fc.create_controller_iosystem(pol, None, dt=DT, scheduling=None)
    with pytest.raises(fc.FerlValueError, match="estimate_labels"):
        fc.create_controller_iosystem(pol, plant, estimate_labels="hat")
    with pytest.raises(fc.FerlValueError, match="scheduling"):
        fc.create_controller_iosystem(pol, None, dt=DT, inputs=["a", "b"], outputs=["u"])
    with pytest.raises(fc.FerlValueError, match="scheduling"):
        fc.create_controller_iosystem(pol, plant, scheduling="psychic")
    with pytest.raises(fc.FerlDimension, match="param_names"):
        fc.create_controller_iosystem(MassScaled(), plant, param_names=["l", "g"])
    with pytest.raises(fc.FerlArgument, match="bogus"):
        fc.create_controller_iosystem(pol, plant, bogus=1)
    sys = fc.create_controller_iosystem(pol, plant, scheduling=None)
    with pytest.raises(fc.FerlValueError, match="finite"):
        sys.output(0, [], [np.nan, 0.0])
    with pytest.raises(fc.FerlDimension, match="inputs"):
        sys.output(0, [], [0.0, 0.0, 1.0])


def _factories(plant):
    pol = fc.LinearPolicy([[300.0, 150.0]], u_max=50.0)
    part = fc.FuzzyPartition([[6.5, 1.0], [7.5, 2.0]], space=plant.default_space)
    return {
        "controller": lambda **kw: fc.create_controller_iosystem(pol, plant, scheduling="fixed",
                                                                 **kw),
        "ensemble": lambda **kw: fc.create_ensemble_iosystem(fc.FuzzyEnsemble([pol, pol], part),
                                                             plant, scheduling="fixed", **kw),
        "swingup": lambda **kw: fc.create_swingup_iosystem(scheduling="fixed", **kw),
        "lqr": lambda **kw: fc.create_lqr_iosystem(plant, **kw),
        "gainsched": lambda **kw: fc.create_gainsched_lqr_iosystem(
            plant, [[6.5, 1.0], [7.5, 1.0], [7.0, 2.0]],
            **{**kw, "inputs": ["a", "b", "c", "d", "e"] + kw["inputs"]} if "inputs" in kw
            else kw),
    }


@pytest.mark.parametrize("factory", ["controller", "ensemble", "swingup", "lqr", "gainsched"])
def test_standard_keywords(plant, factory):
    """python-control's keywords name, inputs, outputs, states, dt, params are accepted."""
    kw = dict(name="c", inputs=["th", "om"], outputs=["tau"], dt=0.1, params={"l": 7.0},
              states=None)
    if factory == "lqr":
        kw["params"] = {"l": 7.0, "m": 1.0}          # the design point
    sys = _factories(plant)[factory](**kw)
    assert sys.name == "c" and sys.input_labels[-2:] == ["th", "om"] and sys.nstates == 0
    assert sys.output_labels == ["tau"] and sys.dt == 0.1
    if factory not in ("lqr", "gainsched"):
        assert sys.params["l"] == 7.0
    with pytest.raises(fc.FerlError, match="bogus"):
        _factories(plant)[factory](bogus=1)


def test_standard_keywords_pid():
    sys = fc.create_pid_iosystem(kp=1.0, name="c", inputs=["r1", "y1"], outputs=["v"],
                                 states=["a", "b", "c"], dt=0.1, params={"kp": 3.0})
    assert (sys.name, sys.input_labels, sys.output_labels, sys.state_labels, sys.dt) == \
        ("c", ["r1", "y1"], ["v"], ["a", "b", "c"], 0.1)
    assert sys.params["kp"] == 3.0


def test_factories_are_wrappers_of_the_adapter(plant):
    """PID, LQR and the swing-up oracle are ControllerIOSystems holding their laws."""
    pid_sys = fc.create_pid_iosystem(kp=2.0, ki=1.0, kd=0.1, dt=DT, u_max=5.0)
    swing = fc.create_swingup_iosystem(u_max=50.0)
    lqr_sys = fc.create_lqr_iosystem(plant, Q=[10.0, 1.0], R=1e-3, params=P)
    for sys in (pid_sys, swing, lqr_sys):
        assert isinstance(sys, fc.ControllerIOSystem)
    assert isinstance(swing.controller, fc.EnergySwingUp)
    assert pid_sys.controller.pid.kp == 2.0 and isinstance(lqr_sys.controller.lqr, fc.LQR)
    # the PID block equals the PID class sample by sample (independent implementation)
    pid = fc.PID(kp=2.0, ki=1.0, kd=0.1, dt=DT, u_max=5.0)
    ys = np.sin(np.arange(40) * 0.3)
    pid.reset(y0=ys[:1])
    s = np.array([0.0, 0.0, ys[0]])
    for y in ys:
        u_blk = pid_sys.output(0, s, [1.0, y])
        s = pid_sys.updfcn(0, s, [1.0, y], pid_sys.params)
        np.testing.assert_allclose(u_blk, pid.update([y], r=1.0), rtol=1e-12, atol=1e-12)
    # run-time gains: params={"kp": ...} at simulation time changes the law
    u1 = pid_sys.output(0, np.zeros(3), [1.0, 0.0])
    u2 = pid_sys.output(0, np.zeros(3), [1.0, 0.0], params={"kp": 4.0})
    np.testing.assert_allclose([u1[0], u2[0]], [2.0, 4.0])


def test_lqr_from_the_plant_system_equals_lqr_from_the_plant(plant):
    sys_p = plant.to_iosys(params=P)
    a = fc.create_lqr_iosystem(sys_p, Q=[10.0, 1.0], R=1e-3)   # AttributeError before
    b = fc.create_lqr_iosystem(plant, Q=[10.0, 1.0], R=1e-3, params=P, states=None)
    np.testing.assert_allclose(a.controller.lqr.K, b.controller.lqr.K, rtol=1e-12)
    x = [0.1, -0.3]
    np.testing.assert_allclose(a.output(0, [], x), b.output(0, [], x), rtol=1e-12)
    with pytest.raises(fc.FerlDimension, match="static"):
        fc.create_lqr_iosystem(plant, params=P, states=["z"])


def test_gainsched_on_collinear_centres_is_a_typed_error(plant):
    with pytest.raises(fc.FerlValueError, match="collinear"):
        fc.create_gainsched_lqr_iosystem(plant, [[6.5, 1.0], [7.5, 2.0], [7.0, 1.5]])
    blk = fc.create_gainsched_lqr_iosystem(plant, [[6.5, 1.0], [7.5, 2.0], [7.0, 1.5]],
                                           method="nearest")
    assert blk.nstates == 0


def test_rls_block_is_a_stateful_law_of_the_adapter():
    rls = fc.create_rls_estimator(pendulum.RLS_MODEL, params0={"l": 6.0, "m": 2.5})
    assert isinstance(rls, fc.ControllerIOSystem)
    assert isinstance(rls.controller.estimator, fc.ModelEstimator)
    law = rls.controller
    s0 = rls.x0()
    assert s0.shape == (rls.nstates,) and rls.state_labels == list(law.state_names)
    np.testing.assert_array_equal(law.pack(law.unpack(s0[None])), s0[None])   # round trip
    s1 = rls.x0(params0={"l": 7.5, "m": 1.0})
    assert not np.array_equal(s0, s1)
    with pytest.raises(fc.FerlArgument, match="keyword"):
        rls.x0({"l": 7.5, "m": 1.0})
    # a static block has no state
    assert fc.create_controller_iosystem(fc.LinearPolicy([[1.0, 1.0]]), pendulum.plant(),
                                         scheduling=None).x0().shape == (0,)


class Feedforward:
    """A time-varying static map: state feedback plus a known torque profile of t."""

    time_varying = True

    def __call__(self, x, psi, t=0.0):
        return (-300.0 * x[:, 0] - 150.0 * x[:, 1] + 5.0 * np.sin(t))[:, None]


def test_time_varying_laws_get_the_simulation_time(plant):
    ctrl = Feedforward()
    sys = fc.create_controller_iosystem(ctrl, plant, scheduling=None)
    resp = _loop(plant, sys, [0.1, 0.0], steps=80)
    roll = fc.rollout(plant, ctrl, P, [0.1, 0.0], steps=80)
    np.testing.assert_allclose(resp.outputs[:2].T, roll.states[0], rtol=1e-9, atol=1e-11)
    t = np.arange(80) * DT      # the torque carries sin(t) on top of the feedback
    fb = -300.0 * roll.states[0, :-1, 0] - 150.0 * roll.states[0, :-1, 1]
    np.testing.assert_allclose(roll.actions[0, :, 0] - fb, 5.0 * np.sin(t), atol=1e-9)


def test_lqr_from_any_statespace_equals_ct_dlqr(plant):
    lin_c = plant.to_iosys(dt=0, params=P).linearize([0.0, 0.0], [0.0], copy_names=True)
    blk = fc.create_lqr_iosystem(lin_c, Q=[10.0, 1.0], R=1e-3, dt=DT, u_max=50.0)
    K, _, _ = ct.dlqr(ct.c2d(lin_c, DT, "zoh"), np.diag([10.0, 1.0]), 1e-3)
    x = np.array([0.01, -0.02])
    np.testing.assert_allclose(blk.output(0, [], x), -K @ x, rtol=1e-10)
    assert blk.input_labels == lin_c.state_labels and blk.dt == DT
    # a discrete system is used as it is; the loop with the sampled plant balances it
    blk_d = fc.create_lqr_iosystem(ct.c2d(lin_c, DT, "zoh"), Q=[10.0, 1.0], R=1e-3)
    np.testing.assert_allclose(blk_d.output(0, [], x), -K @ x, rtol=1e-10)
    resp = _loop(plant, blk_d, [0.2, 0.0], steps=100)
    assert abs(resp.outputs[0, -1]) < 1e-3
    with pytest.raises(fc.FerlValueError, match="dt"):
        fc.create_lqr_iosystem(lin_c, Q=[10.0, 1.0], R=1e-3)
    with pytest.raises(fc.FerlValueError, match="params"):
        fc.create_lqr_iosystem(lin_c, dt=DT, params=P)


def test_linearize_closed_loop_of_gain_scheduled_lqr_uses_the_scheduled_gain(plant):
    """linearize_closed_loop schedules the gain at psi (it used the default parameters)."""
    centres = [[6.3, 0.8], [7.7, 0.8], [6.3, 2.2], [7.7, 2.2]]
    gs = fc.GainScheduledLQR(plant, centres, Q=[10.0, 1.0], R=1e-3)
    psi = np.array([7.7, 2.2])
    np.testing.assert_allclose(gs.jacobian([0.0, 0.0], psi), -gs.lqrs[3].K, rtol=1e-6)
    eig = ct.poles(fc.linearize_closed_loop(plant, gs, [0.0, 0.0], params={"l": 7.7, "m": 2.2}))
    lin = plant.linearize([0.0, 0.0], [0.0], {"l": 7.7, "m": 2.2}, dt=plant.dt)
    ref = np.linalg.eigvals(lin.A - lin.B @ gs.lqrs[3].K)     # the design at that centre
    np.testing.assert_allclose(np.sort(np.abs(eig)), np.sort(np.abs(ref)), rtol=1e-6)

"""Baselines: PID, LQR, gain-scheduled LQR, the swing-up oracle."""

import functools
import warnings

import casadi as ca
import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl import baselines, metrics
from ferl_ctrl.models import pendulum

Q, R = [10.0, 1.0], 1e-3
# python-control warns about the unconnected xd/ud inputs of its trajgen controller
pytestmark = [pytest.mark.filterwarnings("ignore:Unused input"),
              pytest.mark.filterwarnings("ignore:Unused output")]


@functools.lru_cache(maxsize=1)
def _centres():
    """Ten FCM centres of the default space (as the paper clusters it)."""
    from ferl_ctrl.fuzzy import fcm

    space = pendulum.default_space()
    return fcm(space.grid(20), n_clusters=10, q=2.0, space=space, seed=0).centers


# ----------------------------------------------------------------------------- batched design
def test_dlqr_batch_matches_ct():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 3, 3))
    B = rng.normal(size=(6, 3, 2))
    Qm, Rm = np.diag([1.0, 2.0, 3.0]), np.diag([0.5, 2.0])
    K, P = baselines.dlqr_batch(A, B, Qm, Rm)
    for i in range(6):
        Ki, Pi, _ = ct.dlqr(A[i], B[i], Qm, Rm)
        np.testing.assert_allclose(K[i], Ki, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(P[i], Pi, rtol=1e-8, atol=1e-10)


def test_linearize_and_zoh_batch_match_plant():
    plant = pendulum.plant()
    psi = np.array([[6.0, 0.5], [8.0, 2.5]])
    A, B = baselines.linearize_batch(plant, [0.0, 0.0], [0.0], psi)
    Ad, Bd = baselines.zoh_batch(A, B, 0.05)
    for i, p in enumerate(psi):
        sysd = plant.linearize([0.0, 0.0], [0.0], p, dt=0.05)
        np.testing.assert_allclose(Ad[i], sysd.A, rtol=1e-12)
        np.testing.assert_allclose(Bd[i], sysd.B, rtol=1e-12)


# ----------------------------------------------------------------------------- LQR
@pytest.mark.parametrize("u_max", [50.0, 100.0])
def test_lqr_eigs_equal_dlqr_and_stabilise_every_centre(u_max):
    # At 50 N m the heaviest centres cannot even hold 0.3 rad (m g l sin 0.3 > 50 N m for
    # m l > 17.4 kg m): no controller can; those are checked at 100 N m.
    plant = pendulum.plant(u_max=u_max)
    centres = _centres()
    feasible = centres[:, 0] * centres[:, 1] * 9.81 * np.sin(0.3) < 0.9 * u_max
    assert feasible.sum() >= (8 if u_max == 50.0 else 10)
    for c in centres[feasible]:
        lqr = fc.LQR(plant, Q=Q, R=R, params=c)
        sysd = plant.linearize([0.0, 0.0], [0.0], c, dt=plant.dt)
        K, _, E = ct.dlqr(sysd, np.diag(Q), np.atleast_2d(R))
        np.testing.assert_allclose(lqr.K, K, rtol=1e-12)
        np.testing.assert_allclose(np.sort_complex(lqr.E), np.sort_complex(E), rtol=1e-10)
        cl_eig = np.linalg.eigvals(sysd.A - sysd.B @ lqr.K)
        np.testing.assert_allclose(np.sort_complex(cl_eig), np.sort_complex(E), atol=1e-10)
        res = fc.rollout(plant, lqr, c, [0.3, 0.0], steps=400)
        th = res.state("theta")[0]
        assert abs(th[-1]) < 1e-3 and np.max(np.abs(th)) <= 0.3 + 1e-6, c


def test_lqr_reference_holds_set_point():
    plant = pendulum.plant(u_max=50.0)
    lqr = fc.LQR(plant, Q=Q, R=R, params={"l": 7.0, "m": 1.0}, x_ref=[0.05, 0.0])
    # steady-state torque of the linear model: u = -m l^2 (g/l) theta_ref
    assert lqr.u_ref[0] == pytest.approx(-1.0 * 7.0 * 9.81 * 0.05, rel=1e-9)
    res = fc.rollout(plant, lqr, {"l": 7.0, "m": 1.0}, [0.0, 0.0], steps=300)
    # the plant has sin(theta): offset of the linear feed-forward is O(theta^3)
    assert abs(res.state("theta")[0, -1] - 0.05) < 1e-4


def test_lqr_block_matches_rollout():
    plant = pendulum.plant(u_max=50.0)
    p = {"l": 6.5, "m": 1.7}
    ctrl = fc.create_lqr_iosystem(plant, Q=Q, R=R, params=p)
    lqr = ctrl.controller.lqr
    res = fc.rollout(plant, lqr, p, [0.3, -0.2], steps=80)
    sys = plant.to_iosys(plant.dt, params=p)
    cl = ct.interconnect([sys, ctrl], inplist=[], outlist=["theta", "omega"])
    t = np.arange(81) * plant.dt
    resp = ct.input_output_response(cl, t, 0.0, X0=[0.3, -0.2])
    np.testing.assert_allclose(resp.outputs.T, res.states[0], atol=1e-10)


def test_lqr_as_linear_policy_and_in_a_bank():
    plant = pendulum.plant(u_max=50.0)
    lqr = fc.LQR(plant, Q=Q, R=R, params={"l": 7.0, "m": 1.0})
    pol = lqr.to_linear_policy()
    x = np.array([[0.2, 0.1], [2 * np.pi - 0.1, 0.0], [-0.05, -0.3]])
    np.testing.assert_allclose(pol(x), lqr(x), rtol=1e-12)
    bank = fc.PolicyBank([lqr, pol])            # a Policy: fits a bank as is
    np.testing.assert_allclose(bank.act(x)[0], bank.act(x)[1], rtol=1e-12)


def test_lqr_errors():
    plant = pendulum.plant()
    with pytest.raises(fc.FerlDimension, match="Q must be"):
        fc.LQR(plant, Q=np.eye(3))
    with pytest.raises(fc.FerlDimension, match="control_inputs"):
        fc.LQR(plant, control_inputs=["torque"])
    with pytest.raises(fc.FerlArgument):
        fc.create_lqr_iosystem(plant, bogus=1)


# ----------------------------------------------------------------------------- gain scheduling
def test_gainsched_equals_fixed_lqr_when_gains_equal():
    plant = pendulum.plant(u_max=50.0)
    centres = _centres()
    p = {"l": 7.1, "m": 1.3}
    fixed = fc.LQR(plant, Q=Q, R=R, params=p)
    gains = np.repeat(fixed.K[None], len(centres), axis=0)
    ctrl = fc.create_gainsched_lqr_iosystem(plant, centres, Q=Q, R=R, gains=gains)
    sys = plant.to_iosys(plant.dt, params=p)
    cl = ct.interconnect([sys, ctrl], inplist=["l_hat", "m_hat"], inputs=["l", "m"],
                         outlist=["theta", "omega"])
    t = np.arange(101) * plant.dt
    resp = ct.input_output_response(cl, t, np.array([[p["l"]], [p["m"]]]) * np.ones((1, t.size)),
                                    X0=[0.25, 0.1])
    res = fc.rollout(plant, fixed, p, [0.25, 0.1], steps=100)
    np.testing.assert_allclose(resp.outputs.T, res.states[0], atol=1e-10)


def test_gainsched_batched_matches_python_control_block():
    plant = pendulum.plant()
    centres = _centres()
    ctrl = fc.create_gainsched_lqr_iosystem(plant, centres, Q=Q, R=R)
    gs = ctrl.controller.gainsched
    # the oracle: python-control's own scheduled state feedback with the same gains
    old_dt = ct.config.defaults["control.default_dt"]
    try:   # python-control makes scheduled controllers in the default (continuous) time base
        ct.config.defaults["control.default_dt"] = plant.dt
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="cannot verify system output")
            ref, _ = ct.create_statefbk_iosystem(
                plant.to_iosys(plant.dt), (list(gs.gains), list(gs.points)),
                gainsched_indices=["l_hat", "m_hat"], gainsched_method="linear",
                inputs=ctrl.input_labels, outputs=["u"])
    finally:
        ct.config.defaults["control.default_dt"] = old_dt
    rng = np.random.default_rng(1)
    x = rng.normal(scale=0.2, size=(20, 2))
    psi = np.c_[rng.uniform(5.5, 8.5, 20), rng.uniform(0.3, 2.7, 20)]  # some outside the hull
    u = gs(x, psi)[:, 0]
    for i in range(20):
        v = np.r_[0.0, 0.0, 0.0, psi[i], x[i]]
        ui = ctrl.output(0.0, [], v)
        assert ui[0] == pytest.approx(u[i], rel=1e-10, abs=1e-10)
        assert ref.output(0.0, [], v)[0] == pytest.approx(ui[0], rel=1e-10, abs=1e-10)
    # the closed loop on request, as python-control returns it
    ctrl2, clsys = fc.create_gainsched_lqr_iosystem(plant, centres, Q=Q, R=R, closed_loop=True)
    assert clsys.input_labels == ctrl2.input_labels[:5]
    assert clsys.output_labels == ["theta", "omega", "u"]
    # at a centre the scheduled gain is that centre's design
    np.testing.assert_allclose(gs.gain(centres[3:4])[0], gs.lqrs[3].K, rtol=1e-10)


# ----------------------------------------------------------------------------- swing-up oracle
def test_oracle_swings_up_nominal_at_30():
    plant = pendulum.plant(u_max=30.0)
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=30.0), pendulum.NOMINAL, [np.pi, 0.0], 400)
    assert metrics.swingup_success(res)[0]
    assert np.nanmax(np.abs(res.actions)) <= 30.0


def test_oracle_default_grid_at_50():
    plant = pendulum.plant(u_max=50.0)
    psi = pendulum.default_space().grid(40)
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), psi, [np.pi, 0.0], 400)
    rate = metrics.swingup_success(res).mean()
    assert rate >= 0.95
    assert rate >= 0.999  # measured 100 % (crude energy pumping: 98.9 %)


def test_oracle_default_grid_at_30():
    plant = pendulum.plant(u_max=30.0)
    psi = pendulum.default_space().grid(40)
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=30.0), psi, [np.pi, 0.0], 400)
    assert metrics.swingup_success(res).mean() >= 0.79   # measured 79.4 % (crude: 71.8 %)


@pytest.mark.slow
def test_oracle_planning_grid_at_30():
    plant = pendulum.plant(u_max=30.0)
    psi = pendulum.default_space().grid(40)
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=30.0, plan=True), psi, [np.pi, 0.0], 400)
    assert metrics.swingup_success(res).mean() >= 0.85   # measured 85.5 %


def test_oracle_planning_beats_the_fixed_rule_at_30():
    grid = pendulum.default_space().grid(40)
    wanted = [[6.4615, 2.5], [6.6154, 2.4487], [6.8718, 1.8846], [7.0256, 1.8333]]
    rows = [int(np.flatnonzero(np.all(np.isclose(grid, w, atol=1e-4), axis=1))[0])
            for w in wanted]
    psi = grid[rows]
    plant = pendulum.plant(u_max=30.0)
    fixed = fc.rollout(plant, fc.EnergySwingUp(u_max=30.0), psi, [np.pi, 0.0], 400)
    planned = fc.rollout(plant, fc.EnergySwingUp(u_max=30.0, plan=True), psi, [np.pi, 0.0], 400)
    assert not metrics.swingup_success(fixed).any()
    assert metrics.swingup_success(planned).all()
    # greedy pumping (no early reversal) is the plain energy-pumping law
    greedy = fc.EnergySwingUp(u_max=30.0, reverse_rate=0.0)
    x = np.array([[-0.6, 0.05]])                       # slow, short of the top
    assert greedy(x, psi[:1])[0, 0] == pytest.approx(30.0)
    assert fc.EnergySwingUp(u_max=30.0)(x, psi[:1])[0, 0] == pytest.approx(-30.0)


def test_oracle_block_matches_batched():
    plant = pendulum.plant(u_max=50.0)
    p = {"l": 7.5, "m": 2.0}
    res = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), p, [np.pi, 0.0], 400)
    ctrl = fc.create_swingup_iosystem(u_max=50.0, scheduling="fixed", params=p)
    sys = plant.to_iosys(plant.dt, params=p)
    cl = ct.interconnect([sys, ctrl], inplist=[], outlist=["theta", "omega", "u"])
    t = np.arange(401) * plant.dt
    resp = ct.input_output_response(cl, t, 0.0, X0=[np.pi, 0.0])
    np.testing.assert_allclose(resp.outputs[:2].T, res.states[0], atol=1e-9)
    np.testing.assert_allclose(resp.outputs[2, :-1], res.actions[0, :, 0], atol=1e-7)
    # scheduled by input: l and m as signals
    ctrl_in = fc.create_swingup_iosystem(u_max=50.0)
    assert ctrl_in.input_labels == ["theta", "omega", "l_hat", "m_hat"]
    assert ctrl_in.output(0.0, [], [3.0, 0.1, 7.5, 2.0])[0] == pytest.approx(
        ctrl.output(0.0, [], [3.0, 0.1])[0])


def test_oracle_uses_psi_and_estimates():
    oracle = fc.EnergySwingUp(u_max=50.0)
    x = np.array([[0.05, 0.0], [0.05, 0.0]])
    u = oracle(x, [[6.0, 0.5], [8.0, 2.5]])
    assert u.shape == (2, 1) and u[0, 0] != u[1, 0]
    # an early RLS estimate may be non-positive: clipped, still finite
    assert np.all(np.isfinite(oracle(x, [[-1.0, 0.0], [8.0, 2.5]])))
    with pytest.raises(fc.FerlDimension):
        oracle(x, [[6.0, 0.5, 1.0]])
    with pytest.raises(fc.FerlValueError):
        fc.EnergySwingUp(u_max=-3.0)


def test_oracle_energy_pumping_is_maximal_far_from_top():
    oracle = fc.EnergySwingUp(u_max=30.0)
    x = np.array([[3.0, 0.4], [-2.9, -0.3]])  # near the bottom, low energy
    np.testing.assert_allclose(oracle(x, [[7.0, 1.0]] * 2)[:, 0], [30.0, -30.0])


# ----------------------------------------------------------------------------- PID
def _lag_plant():
    x, u, p = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    return fc.Plant("lag", x, u, p, (-x + u) / p, ("y",), ("u",), ("tau",), {"tau": 1.0},
                    fc.ParameterSpace(tau=(0.5, 2.0)), dt=0.05)


@pytest.mark.parametrize("aw", ["back-calculation", "clamping"])
def test_pid_anti_windup_bounds_overshoot(aw):
    plant = _lag_plant()
    kw = dict(kp=1.0, ki=3.0, u_max=1.1, setpoint=1.0)
    y_aw = fc.rollout(plant, fc.PID(anti_windup=aw, **kw), {"tau": 1.0}, [0.0], 400).state("y")[0]
    y_no = fc.rollout(plant, fc.PID(anti_windup=None, **kw), {"tau": 1.0}, [0.0], 400).state("y")[0]
    t = np.arange(401) * 0.05
    # stated bound: overshoot <= 5 % and settled (2 %) within 5 s with anti-windup;
    # the wound-up integrator overshoots ~10 % and settles after ~8.5 s
    assert y_aw.max() - 1.0 <= 0.05
    assert np.all(np.abs(y_aw[t >= 5.0] - 1.0) <= 0.02)
    assert y_no.max() - 1.0 > 2 * (y_aw.max() - 1.0)
    assert np.any(np.abs(y_no[t >= 5.0] - 1.0) > 0.02)


def test_pid_derivative_filter_and_no_setpoint_kick():
    dt, kd, tf = 0.05, 2.0, 0.25
    y = np.zeros(10)
    y[5] = 1.0  # a one-sample measurement spike
    raw = fc.PID(kp=0.0, kd=kd, dt=dt, tf=0.0)
    filt = fc.PID(kp=0.0, kd=kd, dt=dt, tf=tf)
    u_raw = np.array([raw.update([v])[0] for v in y])
    u_filt = np.array([filt.update([v])[0] for v in y])
    assert np.max(np.abs(u_raw)) == pytest.approx(kd / dt)            # 40
    assert np.max(np.abs(u_filt)) == pytest.approx(kd / (tf + dt))    # 6.67: kick /6
    # derivative on measurement: a set-point step moves u by kp * b * dr only
    pid = fc.PID(kp=2.0, kd=1.0, dt=dt)
    pid.reset(y0=[0.0])
    u0 = pid.update([0.0], r=0.0)[0]
    u1 = pid.update([0.0], r=1.0)[0]
    assert u1 - u0 == pytest.approx(2.0)


def test_pid_block_matches_batched():
    plant = _lag_plant()
    pid = fc.PID(kp=1.0, ki=3.0, kd=0.2, u_max=1.1, setpoint=1.0)
    res = fc.rollout(plant, pid, {"tau": 1.0}, [0.0], 100)
    blk = fc.create_pid_iosystem(kp=1.0, ki=3.0, kd=0.2, u_max=1.1)
    sys = plant.to_iosys(0.05)
    cl = ct.interconnect([sys, blk], connections=[["lag.u", "pid.u"], ["pid.y", "lag.y"]],
                         inplist=["pid.r"], inputs=["r"], outlist=["lag.y", "pid.u"])
    t = np.arange(101) * 0.05
    resp = ct.input_output_response(cl, t, np.ones(t.size), X0=[0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(resp.outputs[0], res.states[0, :, 0], atol=1e-10)
    np.testing.assert_allclose(resp.outputs[1, :-1], res.actions[0, :, 0], atol=1e-10)


def test_pid_batched_rows_independent_and_errors():
    plant = _lag_plant()
    pid = fc.PID(kp=1.0, ki=1.0, setpoint=np.array([0.5, 1.0]))
    res = fc.rollout(plant, pid, {"tau": 1.0}, [[0.0], [0.0]], 300)
    np.testing.assert_allclose(res.states[:, -1, 0], [0.5, 1.0], atol=1e-3)
    with pytest.raises(fc.FerlValueError, match="kp"):
        fc.PID(kp=-1.0)
    with pytest.raises(fc.FerlValueError, match="anti_windup must be one of"):
        fc.PID(anti_windup="magic")
    with pytest.raises(fc.FerlArgument):
        fc.create_pid_iosystem(kp=1.0, gain=2.0)
    with pytest.raises(fc.FerlDimension, match="measurement column 3"):
        fc.PID(measurement=3)(np.zeros((2, 2)))


# ----------------------------------------------------------------------------- slung load
def _slung():
    from ferl_ctrl.models import slung_load

    return slung_load


def test_slung_load_tracker_tracks_slow_circle_at_L075():
    sl = _slung()
    plant = sl.plant()
    p = {**sl.NOMINAL, "L": 0.75}
    trk = fc.SlungLoadTracker(plant, params=p)           # circle r 0.5 m, 20 s lap
    assert np.all(np.abs(trk.E) < 1)
    res = fc.rollout(plant, trk, p, np.r_[0.0, 0.0, 1.0, np.zeros(7)], steps=1500)
    ref = trk.reference.position(res.time)
    r = metrics.tracking_rmse(res.states[0, :, :3], ref, res.time, window=15.0)
    # stated bound: 3-D RMSE <= 5 mm in the first 15 s window (start at rest on a moving
    # reference), <= 0.5 mm once settled (measured 3.4 mm and 0.02 mm)
    assert r["3d"][0] <= 5e-3 and r["3d"][1] <= 5e-4
    # the force stays within the thrust-to-weight box
    F = res.actions[0, :, :3]
    assert np.all(F[:, 2] >= 0) and np.all(np.abs(F) <= sl.F_MAX + 1e-12)


def test_slung_load_tracker_rejects_wind_and_saturates():
    sl = _slung()
    plant = sl.plant()
    p = dict(sl.NOMINAL)
    wind = lambda t: np.array([0.5, 0.5, 0.0]) * (t >= 5.0)  # noqa: E731
    trk = fc.SlungLoadTracker(plant, params=p, wind=wind)
    res = fc.rollout(plant, trk, p, np.r_[0.0, 0.0, 1.0, np.zeros(7)], steps=1500)
    assert np.allclose(res.actions[0, 300:, 3:5], 0.5)
    r = metrics.tracking_rmse(res.states[0, :, :3], trk.reference.position(res.time),
                              res.time, window=15.0)
    assert r["3d"][1] <= 1e-3          # integral action removes the steady wind offset
    # a far set point saturates the force at the box, and the integrator is frozen
    far = fc.SlungLoadTracker(plant, reference=lambda t: (np.array([20.0, 0, 1]),
                                                                    np.zeros(3), np.zeros(3)))
    u = far(np.r_[0.0, 0.0, 1.0, np.zeros(7)][None])
    assert u[0, 0] == pytest.approx(sl.F_MAX) and np.all(far._z == 0)


def test_slung_load_tracker_block_matches_batched():
    sl = _slung()
    plant = sl.plant()
    blk = fc.create_slung_load_tracker_iosystem(plant)
    sys = plant.to_iosys(plant.dt)
    cl = ct.interconnect([sys, blk], inplist=["wx", "wy", "wz"], inputs=["wx", "wy", "wz"],
                         outlist=list(plant.state_names))
    x0 = np.r_[0.05, -0.02, 1.0, 0.1, 0.0, np.zeros(5)]
    t = np.arange(101) * plant.dt
    resp = ct.input_output_response(cl, t, np.zeros((3, t.size)), X0=np.r_[x0, np.zeros(3)])
    res = fc.rollout(plant, blk.controller.tracker, sl.NOMINAL, x0, steps=100)
    np.testing.assert_allclose(resp.outputs.T, res.states[0], atol=1e-10)

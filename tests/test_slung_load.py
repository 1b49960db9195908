"""Tests of the quadrotor-slung-load model (ferl_ctrl.models.slung_load).

The closed forms of ``shared/reference/slung_load.md`` are checked against an
Euler-Lagrange derivation done here symbolically with CasADi, against an
independent Cartesian model (tension from the rigid-cable constraint), against
the conserved quantities, and against the paper's printed equations (which
agree with the exact model only to first order about hover).
"""

import casadi as ca
import control as ct
import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import slung_load as sl

G = sl.G
RIG = dict(sl.NOMINAL)


@pytest.fixture(scope="module")
def plant():
    return sl.plant()


@pytest.fixture(scope="module")
def free():
    """The plant without force saturation (for conservation checks)."""
    return sl.plant(saturate=False)


def _random_states(rng, n, alpha=1.2):
    x = rng.uniform(-1.0, 1.0, (n, 10))
    x[:, 3] *= alpha
    x[:, 4] *= 2.5
    x[:, 5:] *= 2.0
    return x


def _random_params(rng, n):
    return rng.uniform([0.5, 0.02, 0.3], [2.0, 0.5, 1.5], (n, 3))


def _hold(u):
    """Constant controller (x, psi) -> u for every plant."""
    u = np.asarray(u, float)
    return lambda x, psi: np.broadcast_to(u, (x.shape[0], u.shape[-1])).copy()


def _simulate(plant, x0, u, p, steps, dt=None):
    res = fc.rollout(plant, _hold(u), p, x0, steps, dt=dt)
    assert np.all(res.terminated == -1)
    return res


# --------------------------------------------------------------------- symbolic derivations
def _lagrange_accelerations(g=G):
    """Euler-Lagrange accelerations of the chart (x, y, z, alpha, beta), derived here."""
    q, qd = ca.SX.sym("q", 5), ca.SX.sym("qd", 5)
    prm, f = ca.SX.sym("p", 3), ca.SX.sym("f", 3)
    m_q, m_l, L = prm[0], prm[1], prm[2]
    a, b = q[3], q[4]
    r = L * ca.vertcat(ca.sin(a), ca.cos(a) * ca.sin(b), -ca.cos(a) * ca.cos(b))
    rd = ca.jtimes(r, q, qd)
    pd = qd[0:3]
    kinetic = 0.5 * m_q * ca.dot(pd, pd) + 0.5 * m_l * ca.dot(pd + rd, pd + rd)
    potential = (m_q + m_l) * g * q[2] + m_l * g * r[2]
    lag = kinetic - potential
    mass = ca.jacobian(ca.gradient(lag, qd), qd)
    # d/dt dL/dqd = mass qdd + (d^2 L / dqd dq) qd ;  EL: d/dt dL/dqd - dL/dq = Q
    forces = ca.vertcat(f, 0.0, 0.0)          # f acts at the quadrotor: Q = J_p^T f
    rhs = forces + ca.gradient(lag, q) - ca.jacobian(ca.gradient(lag, qd), q) @ qd
    return ca.Function("euler_lagrange", [q, qd, f, prm], [ca.solve(mass, rhs)])


def test_closed_forms_match_euler_lagrange(free):
    el = _lagrange_accelerations()
    rng = np.random.default_rng(0)
    xs, ps = _random_states(rng, 300), _random_params(rng, 300)
    us = rng.uniform(-20.0, 20.0, (300, 6))
    acc = free.rhs(xs, us, ps)[:, 5:]
    for x, u, p, a in zip(xs, us, ps, acc):
        ref = np.array(el(x[:5], x[5:], u[:3] + u[3:], p)).ravel()
        np.testing.assert_allclose(a, ref, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(free.rhs(xs, us, ps)[:, :5], xs[:, 5:])


def test_tension_form_of_translation(free):
    """p'' = (f + T r / L) / m_q - g e_z with the tension output T."""
    rng = np.random.default_rng(1)
    xs, ps = _random_states(rng, 200), _random_params(rng, 200)
    us = rng.uniform(-20.0, 20.0, (200, 6))
    pdd = free.rhs(xs, us, ps)[:, 5:8]
    tension = free.outputs(xs, us, ps)[:, 0]
    r = sl.load_position(xs, ps) - xs[:, :3]
    f = us[:, :3] + us[:, 3:]
    ref = (f + tension[:, None] * r / ps[:, 2:3]) / ps[:, :1] - [0.0, 0.0, G]
    np.testing.assert_allclose(pdd, ref, rtol=0, atol=1e-11)


def _invariant_rates(free):
    """Symbolic d/dt of momentum and of E - f.p along the model's own xdot."""
    x, u, p = ca.SX.sym("x", 10), ca.SX.sym("u", 6), ca.SX.sym("p", 3)
    m_q, m_l, L = p[0], p[1], p[2]
    a, b = x[3], x[4]
    r = L * ca.vertcat(ca.sin(a), ca.cos(a) * ca.sin(b), -ca.cos(a) * ca.cos(b))
    rd = ca.jtimes(r, x, free.rhs_function(x, u, p))
    v = x[5:8]
    mom = (m_q + m_l) * v + m_l * rd
    f = u[0:3] + u[3:6]
    en = 0.5 * m_q * ca.dot(v, v) + 0.5 * m_l * ca.dot(v + rd, v + rd) \
        + (m_q + m_l) * G * x[2] + m_l * G * r[2] - ca.dot(f, x[0:3])
    xdot = free.rhs_function(x, u, p)
    return ca.Function("rates", [x, u, p], [ca.jtimes(mom, x, xdot), ca.jtimes(en, x, xdot)])


def test_invariant_rates_are_exact(free):
    """At random states: dP/dt = f - M g e_z and d/dt (E - f.p) = 0 (constant f)."""
    rates = _invariant_rates(free)
    rng = np.random.default_rng(2)
    for x, p in zip(_random_states(rng, 100), _random_params(rng, 100)):
        u = rng.uniform(-20.0, 20.0, 6)
        dmom, den = (np.array(v).ravel() for v in rates(x, u, p))
        f = u[:3] + u[3:]
        np.testing.assert_allclose(dmom, f - [0.0, 0.0, (p[0] + p[1]) * G], rtol=0, atol=1e-11)
        assert abs(den[0]) < 1e-10


# --------------------------------------------------------------------- simulated invariants
F_CONST = np.array([0.8, -0.5, (RIG["m_q"] + RIG["m_l"]) * G + 0.6, 0.3, 0.2, -0.1])
X_SWING = np.array([0.1, -0.2, 1.0, 0.5, 0.3, 0.2, -0.1, 0.05, 0.5, 1.0])


@pytest.fixture(scope="module")
def swing_run(free):
    """5 s of large swing under a constant force (default dt = 0.02, 2 substeps)."""
    return _simulate(free, X_SWING, F_CONST, RIG, steps=250)


def test_energy_minus_work_conserved(swing_run):
    f = F_CONST[:3] + F_CONST[3:]
    xs = swing_run.states[0]
    h = sl.energy(xs, RIG) - xs[:, :3] @ f
    # measured drift 9.1e-9 J over 5 s (f does 82 J of work meanwhile)
    assert np.abs(h - h[0]).max() < 1e-7


def test_momentum_rate(swing_run):
    f = F_CONST[:3] + F_CONST[3:]
    xs, t = swing_run.states[0], swing_run.time
    mom = sl.momentum(xs, RIG)
    M = RIG["m_q"] + RIG["m_l"]
    expected = mom[0] + np.outer(t, f - [0.0, 0.0, M * G])
    assert np.abs(mom - expected).max() < 5e-8          # measured 4.3e-9 kg m/s


def test_cable_length_constant_and_cartesian_model(free, swing_run):
    """The chart keeps |r| = L; an independent Cartesian model agrees."""
    from scipy.integrate import solve_ivp

    xs = swing_run.states[0]
    L = RIG["L"]
    r = sl.load_position(xs, RIG) - xs[:, :3]
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), L, rtol=0, atol=1e-14)

    m_q, m_l = RIG["m_q"], RIG["m_l"]
    M = m_q + m_l
    f = F_CONST[:3] + F_CONST[3:]
    ez = np.array([0.0, 0.0, 1.0])

    def cartesian(t, s):               # s = [p, p_load, v, v_load]
        rr, rv = s[3:6] - s[0:3], s[9:12] - s[6:9]
        n = rr / L
        tension = m_l / M * (m_q * rv @ rv / L - f @ rr / L)
        return np.concatenate([s[6:12], (f + tension * n) / m_q - G * ez,
                               -tension * n / m_l - G * ez])

    x0 = X_SWING
    rdot0 = sl.momentum(x0, RIG) / m_l - M / m_l * x0[5:8]
    s0 = np.concatenate([x0[:3], sl.load_position(x0, RIG), x0[5:8], x0[5:8] + rdot0])
    sol = solve_ivp(cartesian, (0.0, swing_run.time[-1]), s0, method="DOP853",
                    t_eval=swing_run.time, rtol=1e-12, atol=1e-12)
    cable = np.linalg.norm(sol.y[3:6] - sol.y[0:3], axis=0)
    # measured: cable 3.4e-12 m; quadrotor 8.8e-9 m and load 1.2e-7 m apart after 5 s
    assert np.abs(cable - L).max() < 1e-9
    assert np.abs(sol.y[0:3].T - xs[:, :3]).max() < 1e-7
    assert np.abs(sol.y[3:6].T - sl.load_position(xs, RIG)).max() < 1e-6


def test_rk4_step_vs_cvodes(free):
    """Default step (dt 0.02, 2 RK4 substeps) vs CVODES over 5 s at L = 0.5 m."""
    p = {**RIG, "L": 0.5}
    x, u, pp = ca.SX.sym("x", 10), ca.SX.sym("u", 6), ca.SX.sym("p", 3)
    ode = {"x": x, "p": ca.vertcat(u, pp), "ode": free.rhs_function(x, u, pp)}
    cv = ca.integrator("cv", "cvodes", ode, 0.0, 5.0, {"abstol": 1e-12, "reltol": 1e-12})
    ref = np.array(cv(x0=X_SWING, p=np.r_[F_CONST, free.param_array(p)[0]])["xf"]).ravel()
    got = _simulate(free, X_SWING, F_CONST, p, steps=250).states[0, -1]
    assert np.abs(got - ref).max() < 1e-5               # measured 2.1e-6


# --------------------------------------------------------------------- hover, linearisation
def test_hover_equilibrium(plant):
    for L in sl.CABLE_LENGTHS:
        p = {**RIG, "L": L}
        x0 = np.zeros(10)
        x0[:3] = [0.3, -1.0, 2.0]
        np.testing.assert_array_equal(plant.rhs(x0, sl.hover_input(p), p), np.zeros(10))
        np.testing.assert_allclose(plant.step(x0, sl.hover_input(p), p), x0, atol=1e-15)
    np.testing.assert_allclose(sl.hover_force(RIG), [0, 0, (1.264 + 0.062) * G])


def _closed_form_linearisation(m_q, m_l, L, g=G):
    M = m_q + m_l
    A = np.zeros((10, 10))
    A[:5, 5:] = np.eye(5)
    A[5, 3] = m_l * g / m_q
    A[6, 4] = m_l * g / m_q
    A[8, 3] = -M * g / (m_q * L)
    A[9, 4] = -M * g / (m_q * L)
    B3 = np.zeros((10, 3))
    B3[5, 0] = B3[6, 1] = 1.0 / m_q
    B3[7, 2] = 1.0 / M
    B3[8, 0] = B3[9, 1] = -1.0 / (m_q * L)
    return A, np.hstack([B3, B3])


@pytest.mark.parametrize("params", [RIG, {"m_q": 1.0, "m_l": 0.3, "L": 0.8},
                                    {**RIG, "L": 0.5}])
def test_linearisation_at_hover(plant, params):
    lin = plant.linearize(np.zeros(10), sl.hover_input(params), params)
    A, B = _closed_form_linearisation(params["m_q"], params["m_l"], params["L"])
    np.testing.assert_allclose(lin.A, A, rtol=0, atol=1e-13)
    np.testing.assert_allclose(lin.B, B, rtol=0, atol=1e-13)
    M = params["m_q"] + params["m_l"]
    w = np.sqrt(G * M / (params["m_q"] * params["L"]))
    eig = np.linalg.eigvals(lin.A)
    assert np.isclose(np.abs(eig.imag).max(), w, rtol=1e-12)


def test_swing_frequency_reference_value(plant):
    p = {"m_q": 1.0, "m_l": 0.3, "L": 0.8}
    lin = plant.linearize(np.zeros(10), sl.hover_input(p), p)
    assert round(float(np.abs(np.linalg.eigvals(lin.A).imag).max()), 4) == 3.9926


def _measured_frequency(plant, p, index, a0=0.01, duration=12.0):
    x0 = np.zeros(10)
    x0[index] = a0
    res = _simulate(plant, x0, sl.hover_input(p), p, steps=int(round(duration / plant.dt)))
    a, t = res.states[0, :, index], res.time
    i = np.flatnonzero((a[:-1] > 0) & (a[1:] <= 0))
    crossings = t[i] + (t[i + 1] - t[i]) * a[i] / (a[i] - a[i + 1])
    return 2 * np.pi / np.mean(np.diff(crossings))


@pytest.mark.parametrize("L", sl.CABLE_LENGTHS)
@pytest.mark.parametrize("index", [3, 4])
def test_swing_frequency_in_simulation(plant, L, index):
    p = {**RIG, "L": L}
    w0 = np.sqrt(G * (p["m_q"] + p["m_l"]) / (p["m_q"] * L))
    w = _measured_frequency(plant, p, index)
    # measured ~6e-6 low: the amplitude correction of a 0.01 rad swing is a0^2/16
    assert abs(w / w0 - 1) < 2e-5
    assert abs(w / np.sqrt(G / L) - 1) > 0.02       # not the simple pendulum's sqrt(g/L)


# --------------------------------------------------------------------- paper vs exact
def _paper_plant():
    """The paper's printed equations (as printed, F_{x,y,x} read as F_{x,y,z})."""
    x, u, p = ca.SX.sym("x", 10), ca.SX.sym("u", 6), ca.SX.sym("p", 3)
    m_q, m_l, L = p[0], p[1], p[2]
    M, J = m_q + m_l, m_l * L
    a, b, ad, bd = x[3], x[4], x[8], x[9]
    fx, fy, fz = (u[i] + u[3 + i] for i in range(3))
    sa, cs, sb, cb = ca.sin(a), ca.cos(a), ca.sin(b), ca.cos(b)
    add = -(fx * cs + fy * sa * sb) / (m_q * L) \
        - (fz * sa * cb + m_q * L * bd**2 * sa * cs) / (m_q * L)
    bdd = (2 * m_q * L * ad * bd * sa - fy * cb - fz * sb) / (m_q * L * cs)
    xdd = (fx - J * add * cs * cb + J * ad**2 * sa * cb) / M
    ydd = (fy - J * bdd * cs * cb + J * bd**2 * sb * cs) / M
    zdd = (fz - M * G) / M + (J * add * sa * cb + J * bdd * cs * sb) / M \
        + (J * ad**2 * cs * cb + J * bd**2 * cs * cb) / M
    xdot = ca.vertcat(x[5:10], xdd, ydd, zdd, add, bdd)
    return fc.Plant("paper", x, u, p, xdot, sl.STATE_NAMES, sl.INPUT_NAMES, sl.PARAM_NAMES,
                    sl.NOMINAL, sl.default_space(), dt=sl.DT)


def test_angular_equations_independent_of_load_mass_and_g():
    rng = np.random.default_rng(3)
    xs, us = _random_states(rng, 50), rng.uniform(-20, 20, (50, 6))
    base = sl.plant(saturate=False)
    other_g = sl.plant(saturate=False, g=3.7)
    ref = base.rhs(xs, us, RIG)[:, 8:]
    for m_l in (1e-3, 0.3, 5.0):
        np.testing.assert_array_equal(base.rhs(xs, us, {**RIG, "m_l": m_l})[:, 8:], ref)
    np.testing.assert_array_equal(other_g.rhs(xs, us, RIG)[:, 8:], ref)
    # ... while the translation does depend on both
    assert np.abs(other_g.rhs(xs, us, RIG)[:, 7] - base.rhs(xs, us, RIG)[:, 7]).min() > 1


def test_paper_equations_differ_but_linearise_the_same(free):
    paper = _paper_plant()
    u0 = sl.hover_input(RIG)
    lin_p = paper.linearize(np.zeros(10), u0, RIG)
    lin_e = free.linearize(np.zeros(10), u0, RIG)
    np.testing.assert_allclose(lin_p.A, lin_e.A, atol=1e-13)
    np.testing.assert_allclose(lin_p.B, lin_e.B, atol=1e-13)
    # the printed alpha'' has the wrong sign on Fy sin(a) sin(b)
    x = np.zeros(10)
    x[3:5] = 0.4, 0.3
    u = np.r_[0.0, 2.0, 0.0, 0, 0, 0]
    exact = free.rhs(x, u, RIG)[8]
    assert abs(exact) > 0.1 and np.isclose(paper.rhs(x, u, RIG)[8], -exact, rtol=1e-12)
    # free swing from (a, b) = (0.5, 0.3) rad at hover force, 5 s: the printed model drifts
    # (measured: 18.0 cm for m_q = 1, m_l = 0.3, L = 0.8; 2.7 cm for the rig), mostly in z
    p = {"m_q": 1.0, "m_l": 0.3, "L": 0.8}
    x0 = np.zeros(10)
    x0[3:5] = 0.5, 0.3
    ex = _simulate(free, x0, sl.hover_input(p), p, 250).states[0]
    pp = _simulate(paper, x0, sl.hover_input(p), p, 250).states[0]
    drift = np.linalg.norm(pp[:, :3] - ex[:, :3], axis=1).max()
    assert 0.15 < drift < 0.21
    # exact: momentum rate f - M g e_z = 0 at hover force; the printed model breaks it
    assert np.abs(sl.momentum(ex, p) - sl.momentum(ex[0], p)).max() < 1e-7
    assert np.abs(sl.momentum(pp, p) - sl.momentum(pp[0], p)).max() > 1e-2


# --------------------------------------------------------------------- tension, guard, input
def test_tension_at_hover_and_in_small_swing(plant):
    for L in sl.CABLE_LENGTHS:
        p = {**RIG, "L": L}
        t0 = plant.outputs(np.zeros(10), sl.hover_input(p), p)
        np.testing.assert_allclose(t0, [p["m_l"] * G], rtol=1e-14)
    x0 = np.zeros(10)
    x0[3:5] = 0.2, -0.1
    res = _simulate(plant, x0, sl.hover_input(RIG), RIG, 200)
    u = np.repeat(sl.hover_input(RIG)[None], 201, axis=0)
    tension = plant.outputs(res.states[0], u, RIG)[:, 0]
    assert tension.min() > 0.5 * RIG["m_l"] * G
    assert plant.output_names == ("tension",)


def test_singularity_guard(plant):
    x = np.zeros(10)
    x[3], x[8] = np.deg2rad(78.0), 3.0
    assert plant.is_valid(x)
    with pytest.raises(fc.FerlValueError, match="valid region"):
        plant.step(x, sl.hover_input(), RIG)
    x_bad = x.copy()
    x_bad[3] = np.deg2rad(85.0)
    assert not plant.is_valid(x_bad)
    assert not plant.is_valid(-x_bad)
    with pytest.raises(fc.FerlValueError):
        fc.rollout(plant, _hold(sl.hover_input()), RIG, x_bad, 5)
    # one of two plants swings past 80 degrees: only that episode ends
    x0 = np.stack([np.zeros(10), x])
    res = fc.rollout(plant, _hold(sl.hover_input()), RIG, x0, 50)
    assert res.terminated[0] == -1 and 0 < res.terminated[1] <= 5
    assert np.all(np.isnan(res.states[1, res.terminated[1]:]))
    assert np.all(np.isfinite(res.states[0]))
    with pytest.raises(fc.FerlValueError):
        sl.plant(alpha_max=np.pi / 2)


def test_force_saturation(plant, free):
    x = np.zeros(10)
    x[3] = 0.2
    fm = sl.F_MAX
    assert np.isclose(fm, 1.9 * 1.264 * 9.81)
    lo, hi = plant.input_bounds
    np.testing.assert_allclose(lo[:3], [-fm, -fm, 0.0])
    np.testing.assert_allclose(hi[:3], [fm, fm, fm])
    assert np.all(np.isinf(lo[3:])) and np.all(np.isinf(hi[3:]))
    big = np.array([100.0, -100.0, 100.0, 0, 0, 0])
    np.testing.assert_array_equal(plant.rhs(x, big, RIG),
                                  free.rhs(x, [fm, -fm, fm, 0, 0, 0], RIG))
    np.testing.assert_array_equal(plant.rhs(x, [0, 0, -5.0, 0, 0, 0], RIG),
                                  free.rhs(x, np.zeros(6), RIG))
    wind = np.array([0.0, 0.0, fm, 10.0, 0.0, 0.0])      # the wind is not saturated
    np.testing.assert_array_equal(plant.rhs(x, wind, RIG),
                                  free.rhs(x, [10.0, 0, fm, 0, 0, 0], RIG))


# --------------------------------------------------------------------- helpers
def test_load_position_and_angles_roundtrip():
    rng = np.random.default_rng(4)
    xs = _random_states(rng, 100)
    xs[:, 4] = rng.uniform(-3.0, 3.0, 100)
    ps = _random_params(rng, 100)
    pl = sl.load_position(xs, ps)
    a, b = sl.angles_from_load(pl, xs[:, :3])
    np.testing.assert_allclose(a, xs[:, 3], atol=1e-12)
    np.testing.assert_allclose(b, xs[:, 4], atol=1e-12)
    a2, b2 = sl.angles_from_load(pl, xs[:, :3], L=ps[:, 2])
    np.testing.assert_allclose(a2, xs[:, 3], atol=1e-12)
    # noisy measurement with |r| > L: the default (L = |r|) still works
    a3, _ = sl.angles_from_load([0.5 + 1e-3, 0.0, -1e-3], [0.0, 0.0, 0.0])
    assert 0 < a3 < np.pi / 2


def test_default_space_and_constants():
    space = sl.default_space()
    assert space.names == sl.PARAM_NAMES == sl.plant().param_names
    assert space.bounds["L"] == (0.5, 1.0)
    assert space.contains(sl.NOMINAL)
    for L in sl.CABLE_LENGTHS:
        assert space.contains({**sl.NOMINAL, "L": L})
    assert sl.NOMINAL == {"m_q": 1.264, "m_l": 0.062, "L": 0.75}
    assert sl.THRUST_TO_WEIGHT == 1.9
    p = sl.plant()
    assert p.dt == sl.DT == 0.02 and p.substeps == 2


# --------------------------------------------------------------------- front ends
def _pd_gains():
    return np.array([3.0, 3.0, 4.0]), np.array([2.5, 2.5, 3.0])


def _pd(x, p_ref, f0):
    kp, kd = _pd_gains()
    return f0 - kp * (x[..., 0:3] - p_ref) - kd * x[..., 5:8]


def test_rollout_and_input_output_response_agree(plant):
    p = {**RIG, "L": 0.75}
    f0 = sl.hover_force(p)
    p_ref = np.array([0.5, -0.3, 1.2])
    x0 = np.array([0.0, 0.0, 1.0, 0.15, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    steps = 150
    res = fc.rollout(plant, lambda x, psi: np.hstack([_pd(x, p_ref, f0), np.zeros((len(x), 3))]),
                     p, x0, steps)

    sys = plant.to_iosys(params=p)
    ctrl = ct.nlsys(None, lambda t, x, u, prm: _pd(np.asarray(u), p_ref, f0),
                    inputs=list(sl.STATE_NAMES), outputs=["Fx", "Fy", "Fz"],
                    dt=plant.dt, name="pd")
    loop = ct.interconnect([sys, ctrl], inplist=["wx", "wy", "wz"],
                           outlist=list(sl.STATE_NAMES) + ["tension"],
                           inputs=["wx", "wy", "wz"], name="loop")
    t = np.arange(steps + 1) * plant.dt
    resp = ct.input_output_response(loop, t, np.zeros((3, t.size)), X0=x0)
    np.testing.assert_allclose(resp.states.T, res.states[0], rtol=0, atol=1e-9)
    assert np.abs(res.states[0, -1, :3] - p_ref).max() < 0.05       # it does hover there
    assert resp.outputs[-1].min() > 0                                 # cable stays taut


@pytest.mark.parametrize("backend", ["casadi", "casadi-map"])
def test_backends_agree(plant, backend):
    rng = np.random.default_rng(5)
    xs, ps = _random_states(rng, 64, alpha=1.0), _random_params(rng, 64)
    us = rng.uniform(-5.0, 20.0, (64, 6))
    ref = plant.step(xs, us, ps, backend="numpy")
    np.testing.assert_allclose(plant.step(xs, us, ps, backend=backend), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plant.rhs(xs, us, ps),
                               np.array(plant.rhs_function(xs.T, us.T, ps.T)).T,
                               rtol=0, atol=1e-12)


# --------------------------------------------------------------------- bad input
@pytest.mark.parametrize("call, error", [
    (lambda p: p.step(np.zeros(10), sl.hover_input(), {"L": -0.5}), fc.FerlValueError),
    (lambda p: p.step(np.zeros(10), sl.hover_input(), {"m_l": 0.0}), fc.FerlValueError),
    (lambda p: p.step(np.zeros(10), sl.hover_input(), {"L": np.nan}), fc.FerlValueError),
    (lambda p: p.step(np.full(10, np.nan), sl.hover_input()), fc.FerlValueError),
    (lambda p: p.step(np.zeros(9), sl.hover_input()), fc.FerlDimension),
    (lambda p: p.step(np.zeros(10), np.zeros(3)), fc.FerlDimension),
    (lambda p: p.step(np.zeros((4, 10)), np.zeros((3, 6))), fc.FerlDimension),
    (lambda p: p.step(np.zeros(10), sl.hover_input(), {"l": 0.5}), fc.FerlDimension),
    (lambda p: p.step(np.zeros(10), sl.hover_input(), dt=0.0), fc.FerlValueError),
    (lambda p: sl.plant(foo=1), fc.FerlArgument),
    (lambda p: sl.plant(dt=-0.02), fc.FerlValueError),
    (lambda p: sl.plant(substeps=1.5), fc.FerlArgument),
    (lambda p: sl.plant(f_max=0.0), fc.FerlValueError),
    (lambda p: sl.plant(g=np.nan), fc.FerlValueError),
    (lambda p: sl.plant(alpha_max=-1.0), fc.FerlValueError),
    (lambda p: sl.hover_force({"L": -1.0}), fc.FerlValueError),
    (lambda p: sl.hover_force({"mass": 1.0}), fc.FerlDimension),
    (lambda p: sl.load_position(np.zeros(7)), fc.FerlDimension),
    (lambda p: sl.energy(np.full(10, np.inf)), fc.FerlValueError),
    (lambda p: sl.angles_from_load([1.0, 0, 0], [0, 0, 0], L=0.5), fc.FerlValueError),
    (lambda p: sl.angles_from_load([0, 0, 0], [0, 0, 0]), fc.FerlValueError),
    (lambda p: sl.angles_from_load([0, 0, -1.0], [0, 0, 0], L=-1.0), fc.FerlValueError),
    (lambda p: fc.rollout(p, _hold(sl.hover_input()), RIG, np.zeros(10), 5, bad=1),
     fc.FerlArgument),
])
def test_bad_input(plant, call, error):
    with pytest.raises(error):
        call(plant)

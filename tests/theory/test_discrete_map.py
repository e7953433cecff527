"""The exact discrete map (rig.theory.discrete_map): hand-derived cases and the engine at round-off."""

import math

import mujoco
import numpy as np
import pytest

from rig.theory import closed_form as cf
from rig.theory import discrete_map as dm
from rig.model import builder as rm
from rig.theory.discrete_stability import min_stable_node_mass
from rig.errors import DivergenceError, ParameterError
from rig.model.params import Load, Muscle, preset
from rig.engines import Condition, simulate
from rig.model.stimulus import poisson_train, single_stimulus

PLANTARIS = preset("plantaris")
STIFF_FAST = Muscle.from_paper_units(ki=500.0, kp=200.0, B=9.0, C=1000.0, beta=40.0)
SLOW_SOFT = Muscle.from_paper_units(ki=100.0, kp=30.0, B=8.0, C=200.0, beta=5.0)
L = Load.from_paper_units
#: Engine vs map: the map is the engine's update in exact form, so only round-off
#: remains (measured <= 6e-13 of the peak over rig regress's full matrix).
ROUND_OFF = 1e-10


def _one_dof(integrator, dt, m):
    """The isometric network is one node: m x1'' + B x1' + (ki + kp) x1 = -C a."""
    return dm.step_matrices(PLANTARIS, Load.isometric(), dt, integrator, masses=(m, 0.0))


@pytest.mark.parametrize("integrator,implicit", [("implicitfast", True), ("implicit", True),
                                                 ("euler", False)])
def test_one_dof_step_matrix_by_hand(integrator, implicit):
    # (m + h c) dv = h (-k q - c v - C a), q+ = q + h v+, a+ = e a: worked out by hand,
    # with mh = m + h c for implicit tendon damping, mh = m for Euler's explicit one.
    h, m = 1e-4, 2e-3
    k, c, C = PLANTARIS.ki + PLANTARIS.kp, PLANTARIS.B, PLANTARIS.C
    mh = m + h * c if implicit else m
    e = math.exp(-PLANTARIS.beta * h)
    A = np.array([[1 - h * h * k / mh, h * (1 - h * c / mh), -h * h * C / mh],
                  [-h * k / mh, 1 - h * c / mh, -h * C / mh],
                  [0.0, 0.0, e]])
    dmap = _one_dof(integrator, h, m)
    np.testing.assert_allclose(dmap.A, A, rtol=1e-13, atol=1e-13)   # round-off of a 1x1 solve
    np.testing.assert_allclose(dmap.b, [0.0, 0.0, 1 - e], rtol=1e-13, atol=0.0)
    # determinant of the mechanical block, by hand: m/mh (Euler: 1 - h c/m)
    assert np.linalg.det(dmap.A[:2, :2]) == pytest.approx(1 - h * c / mh, rel=1e-12)


def test_euler_with_heavier_nodes_is_implicitfast():
    # Euler's v+ = v + h f/(m + h c) is implicitfast's update with mass m: same map
    # exactly (node c = B for x1, D for x), whatever the load.
    load, h = L(ke=66.0, M=300.0, D=1.0), 5e-5
    m1, m2 = 1e-3, load.M
    a = dm.step_matrices(PLANTARIS, load, h, "implicitfast", masses=(m1, m2))
    b = dm.step_matrices(PLANTARIS, load, h, "euler",
                         masses=(m1 + h * PLANTARIS.B, m2 + h * load.D))
    np.testing.assert_allclose(b.A, a.A, rtol=1e-12, atol=1e-14)   # round-off of the solves


def _hand_rk4(dmap, z, u):
    """MuJoCo's RK4 written out stage by stage (tableau of mj_RungeKutta)."""
    net, n, h = dmap.network, dmap.network.n_dof, dmap.dt

    def slope(s):
        q, v, a = s[:n], s[n:2 * n], s[-1]
        acc = np.linalg.solve(net.mass, -net.stiffness @ q - net.damping @ v + net.actuator * a)
        return np.concatenate([v, acc, [net.beta * (u - a)]])

    k1 = slope(z)
    k2 = slope(z + h / 2 * k1)
    k3 = slope(z + h / 2 * k2)
    k4 = slope(z + h * k3)
    K = (k1 + 2 * k2 + 2 * k3 + k4) / 6
    out = z + h * K
    # mj_nextActivation: filterexact scales the combined act_dot by tau (1 - e^{-h/tau})
    out[-1] = z[-1] - math.expm1(-net.beta * h) / net.beta * K[-1]
    return out


def test_rk4_map_is_the_four_stages():
    load = L(ke=66.0, M=40.0, D=1.0)
    dmap = dm.step_matrices(PLANTARIS, load, 1e-4, "rk4")
    z = np.random.default_rng(1).standard_normal(5) * [1e-3, 1e-3, 1e-2, 1e-2, 1.0]
    for u in (0.0, 3.7):
        ref = _hand_rk4(dmap, z, u)
        np.testing.assert_allclose(dmap.A @ z + dmap.b * u, ref, rtol=1e-11,
                                   atol=1e-13 * np.max(np.abs(ref)))   # round-off


def test_rk4_filterexact_activation_step_by_hand():
    # RK4 stages on a' = -beta a, then a += tau (1 - e^{-z}) K_a: a twitch decays per
    # step by 1 - (1 - e^{-z})(1 - z/2 + z^2/6 - z^3/24), z = beta h (not e^{-z}).
    h = 1e-3
    z = PLANTARIS.beta * h
    per_step = 1 - (-math.expm1(-z)) * (1 - z / 2 + z * z / 6 - z ** 3 / 24)
    dmap = _one_dof("rk4", h, 0.05)
    assert dmap.A[-1, -1] == pytest.approx(per_step, rel=1e-14)     # round-off
    r = rm.build(PLANTARIS, Load.isometric(), h, "rk4")
    d = mujoco.MjData(r.model)
    d.act[0] = 1.0
    mujoco.mj_step(r.model, d)
    assert d.act[0] == pytest.approx(per_step, rel=1e-14)           # round-off
    assert abs(d.act[0] - math.exp(-z)) > 1e-5                        # the inexact step


@pytest.mark.parametrize("integrator,dyntype,factor", [
    ("implicitfast", "filterexact", lambda z: math.exp(-z)),
    ("euler", "filter", lambda z: 1 - z),
    ("rk4", "filter", lambda z: 1 - z + z * z / 2 - z ** 3 / 6 + z ** 4 / 24),
])
def test_activation_of_a_twitch_is_exact(integrator, dyntype, factor):
    h, n = 2e-4, 500
    rec = dm.run_map(dm.step_matrices(PLANTARIS, L(ke=66.0), h, integrator, dyntype=dyntype),
                     np.eye(1, n)[0])
    k = np.arange(n)
    expected = PLANTARIS.C * factor(PLANTARIS.beta * h) ** k
    np.testing.assert_allclose(rec.active_N, expected, rtol=1e-12)   # round-off of k products


def test_stimulus_convention_adds_exactly_one_per_stimulus():
    h = 1e-4
    train = poisson_train(40.0, 0.5, seed=2)
    counts = train.counts(h)
    rec = dm.run_map(dm.step_matrices(PLANTARIS, L(ke=66.0), h, "implicitfast"), counts)
    t, ts = rec.time_s, train.quantized_times(h)
    expected = PLANTARIS.C * np.array([np.sum(np.exp(-PLANTARIS.beta * (tk - ts[ts <= tk + 1e-12])))
                                       for tk in t])
    # each stimulus on step k is in the activation at t_k (= 1 C) and decays exactly
    np.testing.assert_allclose(rec.active_N, expected, rtol=1e-11)   # round-off


ENGINE_CASES = [
    (PLANTARIS, L(ke=66.0), "implicitfast", 1e-4),
    (PLANTARIS, L(ke=66.0), "implicitfast", 2e-5),
    (PLANTARIS, Load.isometric(), "implicit", 1e-5),
    (STIFF_FAST, L(ke=3000.0, M=20.0), "implicitfast", 5e-5),
    (STIFF_FAST, L(ke=3000.0, M=20.0), "euler", 1e-4),
    (preset("table1"), L(ke=66.0, M=1500.0, D=1.0), "rk4", 5e-5),
    (SLOW_SOFT, L(ke=20.0, M=100.0, D=0.5), "euler", 2e-4),
    (SLOW_SOFT, Load.isometric(), "rk4", 1e-3),
]


def test_engine_equals_the_map_on_trains():
    """Poisson trains exercise the control convention (RK4's b moves q and v too)."""
    conds = [Condition(mu, ld, poisson_train(30.0, 0.25, seed=i), dt=dt, integrator=integ,
                       name=f"{i}") for i, (mu, ld, integ, dt) in enumerate(ENGINE_CASES)]
    recs = simulate(conds, nthread=2)
    for cond, rec in zip(conds, recs):
        ref = dm.run_map(dm.step_matrices(cond.muscle, cond.load, cond.dt, cond.integrator),
                         cond.stimulus.counts(cond.dt))
        for key in ("g_N", "f_N", "x_m", "x1_m", "active_N"):
            got, want = getattr(rec, key), getattr(ref, key)
            scale = max(np.max(np.abs(want)), 1e-300)
            assert np.max(np.abs(got - want)) <= ROUND_OFF * scale, (cond.integrator, key)


@pytest.mark.parametrize("integrator", ["implicitfast", "rk4"])
def test_filter_dyntype_against_the_engine(integrator):
    """dyntype filter (Euler-integrated activation): the engine with the actuator changed."""
    h, n, load = 1e-4, 2000, L(ke=66.0, M=40.0)
    masses = rm.node_masses(PLANTARIS, load, h, integrator)
    spec = rm.build_spec(PLANTARIS, load, h, integrator)
    spec.actuator("active_state").dyntype = mujoco.mjtDyn.mjDYN_FILTER
    m = spec.compile()
    d = mujoco.MjData(m)
    counts = poisson_train(30.0, n * h, seed=4).counts(h)
    dmap = dm.step_matrices(PLANTARIS, load, h, integrator, (masses.m1, masses.m2), "filter")
    d.act[0] = counts[0]
    g = np.empty(n)
    for k in range(n):
        g[k] = -load.ke * d.qpos[1]
        d.ctrl[0] = (counts[k + 1] if k + 1 < n else 0) * dmap.impulse_control
        mujoco.mj_step(m, d)
    ref = dm.run_map(dmap, counts).g_N
    assert np.max(np.abs(g - ref)) <= ROUND_OFF * np.max(np.abs(ref))


def test_fast_twitch_equals_the_step_by_step_map():
    for mu, ld, integ, dt in ENGINE_CASES:
        n = int(round(0.5 / dt))
        dmap = dm.step_matrices(mu, ld, dt, integ)
        slow = dm.run_map(dmap, np.eye(1, n)[0]).g_N
        fast = dm.map_twitch_fast(dmap, n)
        # block doubling accumulates ~log2(n) products of round-off (measured ~1e-13)
        assert np.max(np.abs(fast - slow)) <= 1e-11 * np.max(np.abs(slow))
    assert np.array_equal(dm.discrete_twitch(PLANTARIS, L(ke=66.0), 1e-4, "euler", 100),
                          dm.run_map(dm.step_matrices(PLANTARIS, L(ke=66.0), 1e-4, "euler"),
                                     np.eye(1, 100)[0]).g_N)


def test_network_twitch_against_partial_fractions():
    # One node, distinct poles: x1(t) = -C sum_i e^{p_i t} / P'(p_i),
    # P(s) = (s + beta)(m s^2 + B s + k); g = -ki x1.
    m, dt, n = 1e-3, 1e-4, 5000
    k, B, C, beta = PLANTARIS.ki + PLANTARIS.kp, PLANTARIS.B, PLANTARIS.C, PLANTARIS.beta
    poly = np.polymul([1.0, beta], [m, B, k])
    poles = np.roots(poly)
    t = np.arange(n) * dt
    x1 = -C * sum(np.exp(p * t) / np.polyval(np.polyder(poly), p) for p in poles).real
    g = dm.network_twitch(dm.network(PLANTARIS, Load.isometric(), (m, 0.0)), dt, n)
    # well-separated poles: partial fractions are accurate to ~1e-13 of the peak
    assert np.max(np.abs(g - (-PLANTARIS.ki * x1))) <= 1e-11 * np.max(np.abs(g))


@pytest.mark.parametrize("load", [L(ke=66.0), L(ke=66.0, M=40.0, D=1.0), Load.isometric()])
def test_network_twitch_is_the_closed_form_network(load):
    dt = 2e-5
    nm = rm.node_masses(PLANTARIS, load, dt)
    masses = (nm.m1, 0.0 if load.is_isometric else nm.m2)
    n = 20000
    g = dm.network_twitch(dm.network(PLANTARIS, load, masses), dt, n)
    ref = cf.twitch(PLANTARIS, load, np.arange(n) * dt, node_masses=masses)
    # closed_form's companion-form realisation carries ~1e-8 of the peak at this dt
    # (measured 7e-8 at dt = 1e-5 against a 50-digit reference; this one 3e-10)
    assert np.max(np.abs(g - ref)) <= 1e-6 * np.max(np.abs(ref))


def test_euler_stability_bound_is_exact():
    # isometric = one node: Jury's bound m > k h^2/4 + B h/2 is exact for Euler
    h = 1e-4
    k, c = PLANTARIS.ki + PLANTARIS.kp, PLANTARIS.B
    bound = min_stable_node_mass(k, c, h, "euler")
    assert bound == pytest.approx(k * h * h / 4 + c * h / 2, rel=1e-15)
    assert _one_dof("euler", h, bound * (1 + 1e-6)).spectral_radius < 1.0
    assert _one_dof("euler", h, bound * (1 - 1e-6)).spectral_radius > 1.0
    rk = min_stable_node_mass(k, c, h, "rk4")
    assert _one_dof("rk4", h, rk * (1 + 1e-6)).spectral_radius < 1.0
    assert _one_dof("rk4", h, rk * (1 - 1e-6)).spectral_radius > 1.0
    assert min_stable_node_mass(k, c, h, "implicitfast") == 0.0   # k h^2/4 < B h/2 here


def test_engine_diverges_where_the_map_is_unstable(monkeypatch):
    # rule m1 = k h^2 + f B h; the bound is k h^2/4 + B h/2, so f = 0.4 is unstable
    h, load = 1e-4, Load.isometric()
    monkeypatch.setattr(rm, "NODE_DAMPING_FACTOR", 0.4)
    assert dm.step_matrices(PLANTARIS, load, h, "euler").spectral_radius > 1.0
    with pytest.raises(DivergenceError):
        simulate([Condition(PLANTARIS, load, single_stimulus(0.5), dt=h, integrator="euler")])
    monkeypatch.setattr(rm, "NODE_DAMPING_FACTOR", 0.6)
    assert dm.step_matrices(PLANTARIS, load, h, "euler").spectral_radius < 1.0
    rec = simulate([Condition(PLANTARIS, load, single_stimulus(0.5), dt=h, integrator="euler")])
    assert np.all(np.isfinite(rec[0].g_N))


@pytest.mark.parametrize("mu,ld", [(PLANTARIS, L(ke=66.0)), (PLANTARIS, L(ke=1000.0)),
                                   (STIFF_FAST, L(ke=3000.0, M=20.0)), (PLANTARIS, Load.isometric()),
                                   (SLOW_SOFT, L(ke=20.0, M=100.0, D=0.5))])
def test_node_mass_rule_is_stable_with_margin(mu, ld):
    for dt in (1e-3, 1e-4, 1e-5):
        for integ in dm.MAPPED_INTEGRATORS:
            assert dm.step_matrices(mu, ld, dt, integ).spectral_radius < 1.0
        for integ in ("euler", "rk4"):
            nm = rm.node_masses(mu, ld, dt, integ)
            # node 1: at least twice the exact single-node bound (docstring of node_masses)
            bound = min_stable_node_mass(mu.ki + mu.kp, mu.B, dt, integ)
            assert nm.m1 >= 2.0 * bound * (1 - 1e-9)


def test_bad_inputs():
    with pytest.raises(ParameterError, match="integrator = 'discrete'"):
        dm.step_matrices(PLANTARIS, L(ke=66.0), 1e-4, "discrete")
    with pytest.raises(ParameterError, match="dyntype = 'muscle'"):
        dm.step_matrices(PLANTARIS, L(ke=66.0), 1e-4, "euler", dyntype="muscle")
    with pytest.raises(ParameterError, match="n_steps = 0"):
        dm.discrete_twitch(PLANTARIS, L(ke=66.0), 1e-4, "euler", 0)
    with pytest.raises(ParameterError, match="m1 = -1 kg"):
        dm.network(PLANTARIS, L(ke=66.0), (-1.0, 1.0))
    with pytest.raises(ParameterError, match="integrator = 'RK4'"):
        rm.build(PLANTARIS, L(ke=66.0), 1e-4, "RK4")

"""Tests of rig.theory.lever and rig.theory.lever_network (the muscle under an imposed length).

Golden values come from a direct numerical integration of the paper's Eq. (1)
with x imposed (scipy's solve_ivp, written here from the equation, not from the
modules), from hand algebra on Eq. (1) and Eq. (16), and from
rig.theory.closed_form's isometric twitch (an independent implementation).
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rig.errors import ParameterError
from rig.model.params import Load, Muscle, preset
from rig.theory import closed_form as cf
from rig.theory import lever as L
from rig.theory import lever_network as LN

PLANTARIS = preset("plantaris")
STIFF = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
SLOW = Muscle.from_paper_units(ki=300, kp=2, B=40, C=500, beta=5)     # kp small, B large
EQUAL = Muscle.from_paper_units(ki=100, kp=20, B=4, C=200, beta=30)    # alpha = beta = 30 1/s
MUSCLES = {"plantaris": PLANTARIS, "stiff": STIFF, "slow": SLOW, "equal": EQUAL}

# solve_ivp settings of the reference: DOP853 at rtol 1e-12 keeps ~1e-11 of the peak force
RTOL = 1e-12
# closed form vs the reference: the reference's own error (~1e-11 of peak) with a margin of 100
REF_TOL = 1e-9


def reference_force(m: Muscle, x_of_t, breaks, stimuli, t_eval, m1: float = 0.0):
    """F = ki (x - x1) from Eq. (1) with x imposed, integrated piece by piece by solve_ivp.

    m1 = 0: B x1' = ki (x - x1) - kp x1 - C a (Eq. 1 solved for x1'); m1 > 0 adds
    m1 x1'' on the left (the lever's node mass). a' = -beta a, a += 1 at each
    stimulus. ``breaks``: times where x' may jump (pieces start there).
    """
    ki, kp, B, C, beta = m.ki, m.kp, m.B, m.C, m.beta
    stimuli = np.sort(np.asarray(stimuli, dtype=float))
    t_eval = np.asarray(t_eval, dtype=float)
    start = min(t_eval[0], stimuli[0]) if stimuli.size else t_eval[0]
    edges = np.unique(np.concatenate([[start, t_eval[-1]], breaks, stimuli]))
    edges = edges[(edges >= start) & (edges <= t_eval[-1])]

    def rhs(t, y):
        x = x_of_t(t)
        if m1 == 0.0:
            return [(ki * (x - y[0]) - kp * y[0] - C * y[1]) / B, -beta * y[1]]
        return [y[2], -beta * y[1], (ki * (x - y[0]) - kp * y[0] - C * y[1] - B * y[2]) / m1]

    y = np.zeros(2 if m1 == 0.0 else 3)
    x1 = np.full(t_eval.shape, np.nan)
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        y[1] += np.count_nonzero(stimuli == a)
        last = i == edges.size - 2
        sel = (t_eval >= a) & ((t_eval <= b) if last else (t_eval < b))
        te = t_eval[sel]
        te = te if te.size and te[-1] == b else np.append(te, b)
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=RTOL, atol=1e-18, t_eval=te)
        assert sol.success
        x1[sel] = sol.y[0, :np.count_nonzero(sel)]
        y = sol.y[:, -1].copy()
    return ki * (np.array([x_of_t(tt) for tt in t_eval]) - x1)


def poisson(rate_hz, duration_s, seed):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.exponential(1.0 / rate_hz, size=int(3 * rate_hz * duration_s) + 10))
    return times[times < duration_s]


def max_rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ----------------------------------------------------------------- transfer functions

@pytest.mark.parametrize("name", MUSCLES)
def test_Hx_static_and_high_frequency_limits(name):
    m = MUSCLES[name]
    k16 = m.kp * m.ki / (m.kp + m.ki)                # Eq. (16)
    assert L.Hx(m, 0.0).real == pytest.approx(k16, rel=1e-13)   # round-off of a ratio
    # Hx(s) - ki = -ki^2/(B s + kp + ki): at |s| = 1e13 1/s that is < 1e-9 of ki
    assert abs(L.Hx(m, 1e13j) - m.ki) < 1e-9 * m.ki


@pytest.mark.parametrize("name", MUSCLES)
def test_Hx_is_the_series_spring_in_series_with_the_parallel_group(name):
    m = MUSCLES[name]
    s = 2j * math.pi * np.array([0.1, 3.0, 30.0, 300.0])
    zp = m.kp + m.B * s                                # parallel spring and dashpot, N/m
    series = 1.0 / (1.0 / m.ki + 1.0 / zp)              # two impedances in series, by hand
    np.testing.assert_allclose(L.Hx(m, s), series, rtol=1e-13)   # round-off


@pytest.mark.parametrize("name", MUSCLES)
def test_Hu_twitch_is_the_isometric_twitch_of_closed_form(name):
    m = MUSCLES[name]
    t = np.arange(3000) * 2e-4
    golden = cf.twitch(m, Load.isometric(), t, "g")    # Eq. (8) as ke -> inf
    assert max_rel(L.force_impulses(m, [0.0], t), golden) < 1e-10  # companion-form round-off
    assert np.allclose(L.tf_Hu(m)[1], cf.tf_G(m, Load.isometric())[1], rtol=1e-14)
    assert L.alpha_isometric(m) == pytest.approx((m.kp + m.ki) / m.B, rel=1e-15)   # Eq. (11)


def test_twitch_at_a_repeated_pole():
    m = EQUAL
    a = L.alpha_isometric(m)
    assert a == pytest.approx(m.beta, rel=1e-12)      # the case is alpha = beta
    t = np.linspace(0.0, 0.3, 301)
    # (ki C/B) t e^(-alpha t): the alpha = beta limit of Hu's impulse response, by hand
    golden = m.ki * m.C / m.B * t * np.exp(-a * t)
    assert max_rel(L.force_impulses(m, [0.0], t), golden) < 1e-10   # alpha - beta ~ 1e-14 1/s


# ----------------------------------------------------------------- time domain against Eq. (1)

@pytest.mark.parametrize("name", MUSCLES)
def test_force_sine_from_rest_with_a_train(name):
    m = MUSCLES[name]
    A, f, t0 = 1e-3, 7.0, 0.05
    t = np.linspace(0.0, 0.4, 801)
    stim = [0.0123, 0.101, 0.2]

    def x(tt):
        return A * math.sin(2 * math.pi * f * (tt - t0)) if tt >= t0 else 0.0

    golden = reference_force(m, x, [t0], stim, t)
    assert max_rel(L.force_sine(m, A, f, t, t0, stimulus_times_s=stim), golden) < REF_TOL


@pytest.mark.parametrize("name", MUSCLES)
def test_force_ramp_from_rest(name):
    m = MUSCLES[name]
    v, t0 = -0.02, 0.03
    t = np.linspace(0.0, 0.5, 501)
    golden = reference_force(m, lambda tt: v * (tt - t0) if tt >= t0 else 0.0, [t0], [], t)
    assert max_rel(L.force_ramp(m, v, t, t0), golden) < REF_TOL


@pytest.mark.parametrize("name", MUSCLES)
def test_force_imposed_random_piecewise_linear_length_and_poisson_train(name):
    m = MUSCLES[name]
    rng = np.random.default_rng(22)
    t = np.arange(4001) * 1e-4                        # 0.4 s
    knots_t = t[::40]
    knots_x = np.concatenate([[0.0], rng.normal(0.0, 1e-3, knots_t.size - 1)])
    xs = np.interp(t, knots_t, knots_x)
    stim = poisson(40.0, 0.4, seed=5)
    golden = reference_force(m, lambda tt: np.interp(tt, knots_t, knots_x), knots_t, stim, t)
    assert max_rel(L.force_imposed(m, t, xs, stim), golden) < REF_TOL


def test_force_imposed_on_a_non_uniform_grid():
    m = STIFF
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(2e-5, 5e-3, 150))
    xs = rng.normal(0.0, 1e-3, t.size)
    golden = reference_force(m, lambda tt: np.interp(tt, t, xs) if tt >= t[0] else 0.0,
                             t, [], t)
    assert max_rel(L.force_imposed(m, t, xs), golden) < REF_TOL


def test_force_imposed_holding_zero_length_is_the_isometric_train():
    m = PLANTARIS
    n, dt = 5000, 1e-4
    t = np.arange(n) * dt
    steps = np.unique(np.round(poisson(30.0, 0.5, seed=1) / dt).astype(int))
    twitch = cf.twitch(m, Load.isometric(), t, "g")   # Eq. (8) as ke -> inf, one stimulus
    golden = np.zeros(n)
    for k in steps:                                   # superposed, shifted by whole steps
        golden[k:] += twitch[:n - k]
    got = L.force_imposed(m, t, np.zeros(n), steps * dt)
    assert max_rel(got, golden) < 1e-9            # closed_form's companion-form round-off


@pytest.mark.parametrize("name", ["plantaris", "stiff", "slow"])
def test_steady_sine_force_is_Hx(name):
    m = MUSCLES[name]
    A, f = 1e-3, 11.0
    w = 2 * math.pi * f
    settle_s = 30.0 / L.alpha_isometric(m)            # start transient e^(-alpha t) < 1e-13
    t = np.linspace(0.0, settle_s + 0.5, int((settle_s + 0.5) * 2000) + 1)
    settle = t >= settle_s
    F = reference_force(m, lambda tt: A * math.sin(w * tt), [], [], t)
    basis = np.column_stack([np.sin(w * t[settle]), np.cos(w * t[settle])])
    (c_sin, c_cos), *_ = np.linalg.lstsq(basis, F[settle], rcond=None)
    # F = A (Re H sin + Im H cos) in steady state
    H = L.Hx(m, 1j * w)
    assert c_sin == pytest.approx(A * H.real, rel=1e-8)    # reference error and leftover transient
    assert c_cos == pytest.approx(A * H.imag, rel=1e-8)    # same


# ----------------------------------------------------------------- work per cycle

@pytest.mark.parametrize("name", ["plantaris", "stiff", "slow"])
def test_passive_cycle_work(name):
    m = MUSCLES[name]
    A, f = 1.5e-3, 5.0
    w = 2 * math.pi * f
    hand = -math.pi * A**2 * m.ki**2 * m.B * w / ((m.kp + m.ki)**2 + (m.B * w)**2)
    assert L.passive_cycle_work(m, A, f) == pytest.approx(hand, rel=1e-13)   # round-off
    assert hand < 0                                   # a passive element absorbs work
    n = 4000                                          # samples per cycle
    cycles = 12 if m is not SLOW else 25              # ~30 alpha-time-constants to settle
    t = np.arange(cycles * n + 1) / (n * f)
    xs = A * np.sin(w * t)
    F = reference_force(m, lambda tt: A * math.sin(w * tt), [], [], t)
    works = L.trace_cycle_works(t, xs, F, f)
    assert works.size == cycles
    # trapezoids on F dx: O((2 pi/n)^2) ~ 2e-7 relative
    assert works[-1] == pytest.approx(hand, rel=1e-5)


@pytest.mark.parametrize("name", ["plantaris", "stiff"])
def test_cycle_work_with_a_phased_train(name):
    m = MUSCLES[name]
    A, f = 1e-3, 8.0
    T = 1.0 / f
    offsets = np.array([0.2, 0.25, 0.3]) * T          # stimulated as the muscle shortens
    cycles = 24                                      # beta t >= 40 at the last cycle
    stim = (np.arange(cycles)[:, None] * T + offsets[None, :]).ravel()
    n = 4000
    t = np.arange(cycles * n + 1) / (n * f)
    F = reference_force(m, lambda tt: A * math.sin(2 * math.pi * f * tt), [], stim, t)
    works = L.trace_cycle_works(t, A * np.sin(2 * math.pi * f * t), F, f)
    closed = L.cycle_work(m, A, f, offsets)
    # trapezoids across the twitches' kinks: O(h^2) ~ 1e-6 of the cycle's work
    assert works[-1] == pytest.approx(closed, rel=1e-5)
    active = closed - L.passive_cycle_work(m, A, f)
    assert active == pytest.approx(L.active_cycle_work(m, A, f, offsets), rel=1e-12)
    assert L.active_cycle_work(m, A, f, offsets + T) == pytest.approx(active, rel=1e-9)


def test_trace_work_by_hand():
    # F = k x on a closed path encloses no area; a rectangle -(F dx) by hand
    x = np.array([0.0, 1.0, 1.0, 0.0, 0.0])
    F = np.array([0.0, 0.0, 2.0, 2.0, 0.0])
    assert L.trace_work(x, F) == pytest.approx(2.0, abs=1e-15)   # exact in binary
    xs = np.sin(np.linspace(0, 2 * math.pi, 101))
    assert abs(L.trace_work(xs, 3.0 * xs)) < 1e-14               # round-off


# ----------------------------------------------------------------- the lever's network

@pytest.mark.parametrize("name", MUSCLES)
def test_network_tf_limits_and_isometric_agreement(name):
    m = MUSCLES[name]
    s = 2j * math.pi * np.array([0.0, 1.0, 20.0, 500.0])
    for inp, H in (("x", L.Hx), ("u", L.Hu)):       # m1 = 0 is the massless closed form
        np.testing.assert_allclose(cf.evaluate(LN.lever_network_tf(m, 0.0, inp), s), H(m, s),
                                   rtol=1e-13)      # round-off
    m1 = LN.lever_node_mass(m, 1e-5)
    assert m1 == pytest.approx((m.ki + m.kp) * 1e-10, rel=1e-12)   # the (ki+kp) dt^2
    q1 = m1 * s**2 + m.B * s + m.kp + m.ki
    np.testing.assert_allclose(cf.evaluate(LN.lever_network_tf(m, m1, "x"), s),
                               m.ki - m.ki**2 / q1, rtol=1e-12)    # by hand, round-off
    iso = cf.network_tf(m, Load.isometric(), m1, 0.0, "g")
    np.testing.assert_allclose(cf.evaluate(LN.lever_network_tf(m, m1, "u"), s),
                               cf.evaluate(iso, s), rtol=1e-12)    # round-off
    # masses -> 0: the gap to Hx falls in proportion to m1 (Hx_m - Hx = O(m1 s^2))
    gaps = [abs(cf.evaluate(LN.lever_network_tf(m, mm, "x"), s[-1]) - L.Hx(m, s[-1]))
            for mm in (m1, m1 / 10)]
    assert gaps[0] / gaps[1] == pytest.approx(10.0, rel=1e-3)      # first order, O(m1^2) left


# "slow" takes 2 s: its B/m1 ~ 2e5 1/s is stiff for DOP853
@pytest.mark.parametrize("name", ["plantaris", pytest.param("slow", marks=pytest.mark.slow)])
def test_network_force_against_eq1_with_a_node_mass(name):
    m = MUSCLES[name]
    m1 = (m.ki + m.kp) / (2 * math.pi * 200.0) ** 2   # node mode at 200 Hz: not stiff for DOP853
    rng = np.random.default_rng(8)
    t = np.arange(2001) * 1e-4
    knots_t = t[::50]
    knots_x = np.concatenate([[0.0], rng.normal(0.0, 1e-3, knots_t.size - 1)])
    stim = poisson(40.0, 0.2, seed=9)
    golden = reference_force(m, lambda tt: np.interp(tt, knots_t, knots_x), knots_t, stim, t,
                             m1=m1)
    got = LN.network_force(m, m1, t, np.interp(t, knots_t, knots_x), stim)
    assert max_rel(got, golden) < REF_TOL


def test_network_force_tends_to_the_closed_form_as_the_mass_vanishes():
    m = PLANTARIS
    t = np.arange(5001) * 1e-4
    x = np.where(t >= 0.1, 1e-3 * np.sin(2 * math.pi * 5 * (t - 0.1)), 0.0)
    stim = [0.05, 0.2123, 0.3]
    F0 = L.force_imposed(m, t, x, stim)
    m1 = LN.lever_node_mass(m, 1e-5)
    gaps = [max_rel(LN.network_force(m, mm, t, x, stim), F0) for mm in (m1, m1 / 4)]
    assert gaps[0] < 1e-5                             # C m1/B^2 scale of the node's lag
    assert gaps[0] / gaps[1] == pytest.approx(4.0, rel=0.05)   # first order in m1
    assert np.array_equal(LN.network_force(m, 0.0, t, x, stim), F0)


# ----------------------------------------------------------------- bad input

@pytest.mark.parametrize("call, match", [
    (lambda: L.force_sine(PLANTARIS, 1e-3, 0.0, [0.0]), "frequency_hz = 0 Hz"),
    (lambda: L.force_sine(PLANTARIS, math.nan, 1.0, [0.0]), "amplitude_m = nan m"),
    (lambda: L.force_ramp(PLANTARIS, math.inf, [0.0]), "velocity_m_per_s = inf m/s"),
    (lambda: L.force_imposed(PLANTARIS, [0.0, 0.0], [0.0, 1.0]), "t must be strictly"),
    (lambda: L.force_imposed(PLANTARIS, [0.0, 1.0], [0.0]), "x must be finite lengths"),
    (lambda: L.force_impulses(PLANTARIS, [math.nan], [0.0]), "stimulus_times_s must be"),
    (lambda: L.passive_cycle_work(PLANTARIS, 1e-3, -2.0), "frequency_hz = -2 Hz"),
    (lambda: L.trace_cycle_works([0.0, 1.0], [0, 0], [0, 0], 1.0, t0=-1.0), "t0 = -1 s"),
    (lambda: LN.lever_network_tf(PLANTARIS, -1.0, "x"), "m1 = -1 kg"),
    (lambda: LN.lever_network_tf(PLANTARIS, 0.0, "g"), "input = 'g'"),
])
def test_bad_input_is_refused(call, match):
    with pytest.raises(ParameterError, match=match):
        call()

"""Tests of rig.theory.closed_form against hand algebra on the paper's equations.

Golden values come from limits and hand-derived solutions of Eqs. (1)-(22)
(see shared/paper/EQUATIONS.md), never from the module's own output.
"""

import math

import numpy as np
import pytest

from rig.theory import closed_form as cf
from rig.model import units
from rig.errors import ParameterError
from rig.model.params import Load, Muscle, preset

PLANTARIS = preset("plantaris")
KE66 = units.stiffness_to_si(66.0)           # Fig. 4-5 external spring, N/m


def hand_G(m: Muscle, ld: Load, s):
    """Eq. (7) written out term by term (independent of the module's polynomials)."""
    P = (ld.M * m.B * s**3 + (ld.M * (m.ki + m.kp) + ld.D * m.B) * s**2
         + (ld.D * (m.ki + m.kp) + m.B * (m.ki + ld.ke)) * s
         + m.kp * m.ki + m.kp * ld.ke + m.ki * ld.ke)
    return ld.ke * m.ki * m.C / ((s + m.beta) * P)


# ----------------------------------------------------------------- rate constants, Eqs. (9)-(12)

def test_alpha_weak_spring_limit():
    ke = 1e-3 * PLANTARIS.ki
    # Eq. (9) - Eq. (10) = [ki ke/(ki+ke) - ke]/B = -ke^2/(B (ki+ke)) by hand.
    diff = cf.alpha(PLANTARIS, Load(ke=ke)) - cf.alpha_weak_spring(PLANTARIS, Load(ke=ke))
    expected = -ke**2 / (PLANTARIS.B * (PLANTARIS.ki + ke))
    assert diff == pytest.approx(expected, rel=1e-6)  # round-off in a difference of ~1e-6 relative
    rel = abs(diff) / cf.alpha_weak_spring(PLANTARIS, Load(ke=ke))
    assert rel < ke / PLANTARIS.ki                   # the neglected term is O(ke/ki)


def test_alpha_isometric_limit():
    assert cf.alpha(PLANTARIS, Load.isometric()) == cf.alpha_isometric(PLANTARIS)
    ke = 1e9 * PLANTARIS.ki
    # ki ke/(ki+ke) = ki (1 - ki/ke + ...): relative gap ~ ki^2/(ke (kp+ki)) ~ 1e-9
    assert cf.alpha(PLANTARIS, Load(ke=ke)) == pytest.approx(cf.alpha_isometric(PLANTARIS),
                                                      rel=1e-8)


def test_alpha_half_way_point():
    # Eq. (12) is Eq. (9) at ke = ki exactly; only round-off separates them.
    assert cf.alpha(PLANTARIS, Load(ke=PLANTARIS.ki)) == pytest.approx(
        cf.alpha_half_way(PLANTARIS), rel=1e-14)


def test_plantaris_numbers_in_paper_units():
    m = Muscle.from_paper_units(ki=220.0, kp=90.0, B=4.1, C=300.0, beta=13.0)
    # the g/mm -> N/m factor cancels in the ratios; 1e-12 allows for round-off only
    assert cf.alpha_isometric(m) == pytest.approx(310.0 / 4.1, rel=1e-12)   # 75.61 1/s
    assert cf.alpha_isometric(m) == pytest.approx(75.61, abs=5e-3)          # printed to 2 d.p.
    assert cf.alpha_weak_spring(m, Load(ke=0.0)) == pytest.approx(90.0 / 4.1,
                                                           rel=1e-12)  # 21.95 1/s
    k = units.stiffness_from_si(cf.k_effective(m))
    assert k == pytest.approx(90.0 * 220.0 / 310.0, rel=1e-12)               # 63.87 g/mm
    assert round(k) == 64  # paper prints 63 (truncated, or from its fitted alpha = 74.4)


# ----------------------------------------------------------------- elastic load, Eqs. (7)-(8)

def test_eq8_is_eq7_with_no_mass_or_damping():
    m, ke = PLANTARIS, KE66
    num, den = cf.tf_G(m, Load(ke=ke))
    ki, kp, B, C, beta = m.ki, m.kp, m.B, m.C, m.beta
    eq8_den = np.polymul([1.0, beta], [B * (ki + ke), kp * (ki + ke) + ki * ke])
    np.testing.assert_allclose(num, [ki * ke * C], rtol=1e-14)   # round-off
    np.testing.assert_allclose(den, eq8_den, rtol=1e-14)         # round-off
    s = 2j * np.pi * np.array([0.1, 3.0, 40.0])
    np.testing.assert_allclose(cf.G(m, Load(ke=ke), s), hand_G(m, Load(ke=ke), s),
                               rtol=1e-12)                       # round-off


def test_elastic_poles_are_alpha_and_beta():
    m, ke = PLANTARIS, KE66
    a = (m.kp + m.ki * ke / (m.ki + ke)) / m.B                   # Eq. (9) by hand
    den = cf.tf_G(m, Load(ke=ke))[1]
    factored = m.B * (m.ki + ke) * np.polymul([1.0, m.beta], [1.0, a])
    np.testing.assert_allclose(den, factored, rtol=1e-13)        # round-off
    p = np.sort(cf.poles(m, Load(ke=ke)).real)
    np.testing.assert_allclose(p, np.sort([-a, -m.beta]), rtol=1e-12)  # root-finding round-off
    assert cf.oscillation_period_s(m, Load(ke=ke)) is None


# ----------------------------------------------------------------- gains, Eqs. (13)-(16)

@pytest.mark.parametrize("ke_g_mm", [5.0, 66.0, 500.0])
def test_G0_is_the_zero_frequency_limit(ke_g_mm):
    ke = units.stiffness_to_si(ke_g_mm)
    for load in (Load(ke=ke), Load(ke=ke, M=0.3, D=5.0)):    # Eq. (13) does not depend on M, D
        assert abs(cf.G(PLANTARIS, load, 0.0)) == pytest.approx(cf.G0(PLANTARIS, load),
                                                                rel=1e-13)  # round-off


def test_eq15_is_linear_in_inverse_ke_with_slope_over_intercept_k():
    kes = units.stiffness_to_si(np.array([5.0, 10.0, 20.0, 66.0, 200.0]))
    y = np.array([1.0 / (cf.G0(PLANTARIS, Load(ke=k)) * PLANTARIS.beta) for k in kes])
    np.testing.assert_allclose(y, [cf.inverse_G0_beta(PLANTARIS, Load(ke=k)) for k in kes],
                               rtol=1e-13)                   # round-off
    slope, intercept = np.polyfit(1.0 / kes, y, 1)
    assert np.max(np.abs(np.polyval([slope, intercept], 1.0 / kes) - y)) < 1e-12 * y.max()
    assert slope / intercept == pytest.approx(cf.k_effective(PLANTARIS), rel=1e-10)  # lstsq round-off


def test_eq14_is_the_isometric_limit():
    m = PLANTARIS
    iso = m.ki * m.C / ((m.kp + m.ki) * m.beta)              # Eq. (14) by hand
    assert cf.G0(m, Load.isometric()) == pytest.approx(iso, rel=1e-14)          # round-off
    assert cf.G0(m, Load(ke=1e9 * m.ki)) == pytest.approx(iso, rel=1e-8)         # O(ki/ke) = 1e-9
    assert abs(cf.G(m, Load.isometric(), 0.0)) == pytest.approx(iso, rel=1e-14)  # round-off
    assert cf.inverse_G0_beta(m, Load.isometric()) == pytest.approx(1.0 / (iso * m.beta),
                                                                    rel=1e-14)


# ----------------------------------------------------------------- high frequency, Eqs. (17)-(22)

S_HIGH = 2j * np.pi * 1e5                 # 100 kHz: |s| = 6.3e5 1/s


def test_eq17_elastic_high_frequency():
    load = Load(ke=KE66)
    r = cf.G(PLANTARIS, load, S_HIGH) / cf.G_high_frequency_asymptote(PLANTARIS, load, S_HIGH)
    # next term of the expansion is (alpha + beta)/|s| ~ 1.4e-4
    assert abs(r - 1.0) < 1e-3


def test_eq19_and_eq22_inertial_high_frequency():
    load = Load(ke=KE66, M=0.3, D=2.0)
    r19 = cf.G(PLANTARIS, load, S_HIGH) / cf.G_inertial_asymptote(PLANTARIS, load, S_HIGH)
    r22 = cf.F(PLANTARIS, load, S_HIGH) / cf.F_high_frequency_asymptote(PLANTARIS, load, S_HIGH)
    # next terms are O((beta + (ki+kp)/B + D/M)/|s|) ~ 1.5e-4
    assert abs(r19 - 1.0) < 1e-3
    assert abs(r22 - 1.0) < 1e-3
    # the fourth power: a decade in frequency costs 1e4 in gain (same 1e-3 reason)
    g10 = cf.G(PLANTARIS, load, 10 * S_HIGH)
    assert abs(abs(cf.G(PLANTARIS, load, S_HIGH) / g10) / 1e4 - 1.0) < 1e-3


@pytest.mark.parametrize("M", [0.04, 1.5])
def test_eq18_low_frequency_length_independent_of_mass(M):
    ke = 1e-7 * PLANTARIS.kp
    x0 = cf.X(PLANTARIS, Load(ke=ke, M=M), 0.0).real
    # X(0) = -C/(beta (kp + ke (kp+ki)/ki)): relative gap ke (kp+ki)/(kp ki) ~ 1.4e-7
    assert x0 == pytest.approx(cf.X0_weak_spring(PLANTARIS), rel=1e-6)
    assert cf.X0_weak_spring(PLANTARIS) == -PLANTARIS.C / (PLANTARIS.beta * PLANTARIS.kp)


def test_isometric_transfer_functions():
    m, iso = PLANTARIS, Load.isometric()
    with pytest.raises(ParameterError, match="isometric"):
        cf.P_coefficients(m, iso)
    s = 2j * np.pi * np.array([0.5, 5.0, 50.0])
    expected = m.ki * m.C / ((s + m.beta) * (m.B * s + m.kp + m.ki))
    np.testing.assert_allclose(cf.G(m, iso, s), expected, rtol=1e-13)   # round-off
    np.testing.assert_allclose(cf.F(m, iso, s), expected, rtol=1e-13)   # round-off
    assert np.all(cf.X(m, iso, s) == 0)


def test_P_coefficients_trims_leading_zeros():
    ki, kp, B = PLANTARIS.ki, PLANTARIS.kp, PLANTARIS.B
    p = cf.P_coefficients(PLANTARIS, Load(ke=KE66, D=3.0))
    np.testing.assert_allclose(p, [3.0 * B, 3.0 * (ki + kp) + B * (ki + KE66),
                                   kp * ki + kp * KE66 + ki * KE66], rtol=1e-14)  # round-off


# ----------------------------------------------------------------- twitches

def _t(duration=0.5, dt=1e-4):
    return np.arange(int(round(duration / dt)) + 1) * dt


def test_elastic_twitch_is_the_double_exponential():
    m, ke, t = PLANTARIS, KE66, _t()
    a = (m.kp + m.ki * ke / (m.ki + ke)) / m.B
    K = m.ki * ke * m.C / (m.B * (m.ki + ke))
    g = K * (np.exp(-m.beta * t) - np.exp(-a * t)) / (a - m.beta)
    y = cf.twitch(m, Load(ke=ke), t)
    # expm stepping: round-off grows ~ linearly with 5000 steps; 1e-10 of the peak
    np.testing.assert_allclose(y, g, rtol=0, atol=1e-10 * g.max())
    assert y[0] == 0.0                    # relative degree 2: g(0+) = 0


def test_elastic_twitch_with_repeated_pole():
    ke = KE66
    a = cf.alpha(PLANTARIS, Load(ke=ke))
    m = PLANTARIS.replace(beta=a)         # alpha == beta: a double pole
    t = _t()
    K = m.ki * ke * m.C / (m.B * (m.ki + ke))
    g = K * t * np.exp(-a * t)            # limit of the double exponential as beta -> alpha
    # a defective (Jordan) pole is handled by expm exactly; tolerance is round-off as above
    np.testing.assert_allclose(cf.twitch(m, Load(ke=ke), t), g, rtol=0, atol=1e-10 * g.max())


def test_isometric_twitch():
    m, t = PLANTARIS, _t()
    a = (m.kp + m.ki) / m.B
    g = m.ki * m.C / m.B * (np.exp(-m.beta * t) - np.exp(-a * t)) / (a - m.beta)
    for signal in ("g", "f"):
        # round-off of 5000 expm steps
        np.testing.assert_allclose(cf.twitch(m, Load.isometric(), t, signal=signal), g,
                                   rtol=0, atol=1e-10 * g.max())
    assert np.all(cf.twitch(m, Load.isometric(), t, signal="x") == 0)


def test_impulse_response_starts_at_the_right_limit():
    # relative degree 1: y(0+) = num[0]/den[0] = 2/4, exact in binary
    y = cf.impulse_response((np.array([2.0, 1.0]), np.array([4.0, 3.0, 1.0])), _t(0.01))
    assert y[0] == 0.5
    # the paper's F has relative degree 2 (M s^2 over M B s^4): f(0+) = 0
    f = cf.twitch(PLANTARIS, Load(ke=KE66, M=0.3), _t(0.01), signal="f")
    assert f[0] == 0.0


def test_impulse_response_rejects_improper_and_bad_times():
    with pytest.raises(ParameterError, match="strictly proper"):
        cf.impulse_response((np.array([1.0, 0.0]), np.array([1.0, 2.0])), _t(0.01))
    with pytest.raises(ParameterError, match="t\\[0\\] = 0"):
        cf.impulse_response((np.array([1.0]), np.array([1.0, 2.0])), np.array([0.1, 0.2]))
    with pytest.raises(ParameterError, match="signal"):
        cf.network_tf(PLANTARIS, Load(ke=KE66), 0.0, 0.0, "y")


# ----------------------------------------------------------------- the engine's network

def _normalised(tf):
    num, den = tf
    return np.asarray(num) / den[0], np.asarray(den) / den[0]


@pytest.mark.parametrize("signal,paper", [("g", cf.tf_G), ("f", cf.tf_F), ("x", cf.tf_X)])
def test_network_without_node_masses_is_the_paper(signal, paper):
    for load in (Load(ke=KE66, M=0.3, D=2.0), Load(ke=KE66), Load.isometric()):
        net = _normalised(cf.network_tf(PLANTARIS, load, 0.0, load.M, signal))
        ref = _normalised(paper(PLANTARIS, load))
        for a, b in zip(net, ref):
            # (kp+ki)(ke+ki) - ki^2 cancels ~1e7 to ~1e6: round-off ~1e-15 * 10
            np.testing.assert_allclose(a, b, rtol=1e-12)


def test_network_node_masses_perturb_at_first_order():
    m, load = PLANTARIS, Load(ke=KE66, M=0.3)
    s = 2j * np.pi * 50.0
    g = cf.G(m, load, s)

    def rel_change(m1, dm2):
        gn = cf.evaluate(cf.network_tf(m, load, m1, load.M + dm2, "g"), s)
        return (gn - g) / g

    # first order by hand: G ~ 1/Den with Den = Q1 Q2 - ki^2, so
    # dG/G = -(m1 s^2 Q2 + dm2 s^2 Q1)/Den
    q1 = m.B * s + m.kp + m.ki
    q2 = load.M * s**2 + load.D * s + load.ke + m.ki
    den = q1 * q2 - m.ki**2
    for m1, dm2 in ((1e-4, 0.0), (0.0, 1e-4), (1e-4, 1e-4)):
        first = -(m1 * s**2 * q2 + dm2 * s**2 * q1) / den
        # the second-order term is O(first**2); 2e-2 relative covers |first| ~ 1e-2
        assert abs(rel_change(m1, dm2) - first) < 2e-2 * abs(first)
    assert abs(rel_change(1e-4, 1e-4)) < 0.05      # small: the node masses are 1e-4 kg


# ----------------------------------------------------------------- Figs. 4-5 against the paper

def _load(M_g):
    return Load.from_paper_units(ke=66.0, M=M_g)


def test_fig5_oscillation_period_300g():
    T = cf.oscillation_period_s(PLANTARIS, _load(300.0))
    # experimental figure read off the paper: 70 ms
    assert T is not None and 0.060 < T < 0.090, f"300 g period = {T} s (paper: 0.070 s)"


def test_fig5_oscillation_period_1500g():
    T = cf.oscillation_period_s(PLANTARIS, _load(1500.0))
    # experimental figure read off the paper: 180 ms
    assert T is not None and 0.150 < T < 0.220, f"1500 g period = {T} s (paper: 0.180 s)"


def test_fig4_300g_has_a_shoulder_not_a_peak_with_the_preset_beta():
    """The paper reports a 300 g peak at 10-15 Hz; the preset's beta gives only a shoulder.

    With beta = 13.05 1/s (derived from the 5 Hz isometric natural frequency) the
    complex pole pair of the 300 g load is at |Im p|/2 pi = 13.9 Hz, inside the
    paper's band, but the low-pass factor 1/(s + beta) flattens the resonance
    into a shoulder. A true maximum needs a faster active state: the paper says
    beta changes with the series stiffness, so its beta here was probably larger.
    """
    assert cf.resonance_peak_hz(PLANTARIS, _load(300.0)) is None
    p = cf.poles(PLANTARIS, _load(300.0))
    f_pole = np.max(np.abs(p.imag)) / (2 * np.pi)
    assert 10.0 < f_pole < 15.0, f"300 g damped natural frequency {f_pole} Hz"
    fast = PLANTARIS.replace(beta=40.0)
    f = cf.resonance_peak_hz(fast, _load(300.0))
    # with beta = 40 1/s the maximum appears, inside the paper's 10-15 Hz
    assert f is not None and 10.0 < f < 15.0, f"300 g peak with beta = 40: {f} Hz"


def test_fig4_resonance_peaks_40g_and_1500g():
    f40 = cf.resonance_peak_hz(PLANTARIS, _load(40.0))
    f1500 = cf.resonance_peak_hz(PLANTARIS, _load(1500.0))
    # paper: the 40 g peak is above 30 Hz and small; 1500 g peaks at about 5 Hz
    assert f40 is not None and f40 > 30.0, f"40 g peak = {f40} Hz (paper: > 30 Hz)"
    # "very small in amplitude compared to the low frequency gain": under a tenth of G0
    g0 = cf.G0(PLANTARIS, Load(ke=KE66))
    assert abs(cf.G(PLANTARIS, _load(40.0), 2j * np.pi * f40)) < 0.1 * g0
    assert f1500 is not None and 3.5 < f1500 < 6.5, f"1500 g peak = {f1500} Hz (paper: ~5 Hz)"


def test_resonance_peak_matches_a_brute_force_grid():
    load = _load(1500.0)
    f = np.arange(3.5, 6.5, 1e-4)        # the peak is local: |G| is larger still at f -> 0
    i = np.argmax(np.abs(hand_G(PLANTARIS, load, 2j * np.pi * f)))
    assert 0 < i < f.size - 1             # an interior maximum, not the window's edge
    f_ref = f[i]
    # grid step 1e-4 Hz bounds the reference's error
    assert cf.resonance_peak_hz(PLANTARIS, load) == pytest.approx(f_ref, abs=1e-4)


def test_no_peak_for_isometric_and_elastic_loads():
    # (s+beta)(B s + kp + ki) and (s+beta)(s+alpha) have real poles: |G| falls monotonically
    assert cf.resonance_peak_hz(PLANTARIS, Load.isometric()) is None
    assert cf.resonance_peak_hz(PLANTARIS, Load(ke=KE66)) is None


# ----------------------------------------------------------------- twitch_features

def test_features_of_a_damped_sine():
    dt, T, sigma = 1e-4, 0.07, 15.0       # T is 700 samples, so every cycle is sampled alike
    t = np.arange(0, 0.6, dt)
    w = 2 * np.pi / T
    y = np.exp(-sigma * t) * np.sin(w * t)
    t_star = math.atan(w / sigma) / w     # y' = 0 by hand: tan(w t) = w/sigma
    feats = cf.twitch_features(t, y)
    # parabolic vertex error is O(dt^2 |y'''/y''|) ~ 1e-7 s, well under dt/100
    assert feats["time_to_peak_s"] == pytest.approx(t_star, abs=dt / 100)
    # vertex value error is O((w dt)^3) ~ 1e-6 relative
    assert feats["peak"] == pytest.approx(math.exp(-sigma * t_star) * math.sin(w * t_star),
                                          rel=1e-5)
    # extrema of a damped sinusoid are exactly T apart and the sampling repeats each cycle,
    # so the interpolation bias cancels; 1e-6 allows for round-off in the refinement
    assert feats["oscillation_period_s"] == pytest.approx(T, rel=1e-6)


def test_features_of_a_negative_damped_sine_and_coarse_grid():
    dt, T = 1e-3, 0.18                    # 180 samples per period
    t = np.arange(0, 1.5, dt)
    y = -np.exp(-5.0 * t) * np.sin(2 * np.pi * t / T)
    feats = cf.twitch_features(t, y)
    assert feats["peak"] < 0              # the sign of the main extremum is kept
    assert feats["oscillation_period_s"] == pytest.approx(T, rel=1e-6)  # as above


def test_features_of_a_double_exponential():
    a, b, dt = 80.0, 13.0, 1e-4
    t = np.arange(0, 0.5, dt)
    y = (np.exp(-b * t) - np.exp(-a * t)) / (a - b)
    t_star = math.log(a / b) / (a - b)    # y' = 0 by hand
    feats = cf.twitch_features(t, y)
    # parabolic vertex error O(dt^2 |y'''/y''|) ~ 1e-7 s
    assert feats["time_to_peak_s"] == pytest.approx(t_star, abs=dt / 100)
    peak = (math.exp(-b * t_star) - math.exp(-a * t_star)) / (a - b)
    assert feats["peak"] == pytest.approx(peak, rel=1e-6)   # O((a dt)^3) vertex error
    assert feats["oscillation_period_s"] is None


def test_features_reject_round_off_ripple():
    rng = np.random.default_rng(0)
    t = np.arange(0, 0.5, 1e-4)
    y = (np.exp(-13 * t) - np.exp(-80 * t)) + 1e-9 * rng.standard_normal(t.size)
    # ripple of 1e-9 makes dy/dt noise ~1e-5, far under 1 % of max |dy/dt| ~ 60
    assert cf.twitch_features(t, y)["oscillation_period_s"] is None


@pytest.mark.parametrize("M_g", [300.0, 1500.0])
def test_trace_period_agrees_with_the_poles(M_g):
    t = _t(1.0)
    feats = cf.twitch_features(t, cf.twitch(PLANTARIS, _load(M_g), t))
    T = cf.oscillation_period_s(PLANTARIS, _load(M_g))
    # the beta-decay trend shifts the extrema of dy/dt a little; 3 % bounds it here
    assert feats["oscillation_period_s"] == pytest.approx(T, rel=0.03), (
        f"{M_g} g: trace {feats['oscillation_period_s']} s, poles {T} s")


# ----------------------------------------------------------------- (muscle, load, ...)

@pytest.mark.parametrize("func", [cf.alpha, cf.alpha_weak_spring, cf.G0, cf.inverse_G0_beta])
def test_a_bare_ke_is_refused_by_name(func):
    # the old (muscle, ke) form: a number where the Load goes
    with pytest.raises(TypeError, match=r"not a Load.*\(muscle, load, \.\.\.\)"):
        func(PLANTARIS, KE66)


@pytest.mark.parametrize("load", [Load(ke=KE66), Load.isometric()])
def test_eq22_refuses_a_load_without_mass_or_damping(load):
    with pytest.raises(ParameterError, match="Eq. \\(22\\) needs a load with mass or damping"):
        cf.F_high_frequency_asymptote(PLANTARIS, load, S_HIGH)


def test_the_load_functions_read_ke_only_where_their_equation_does():
    # Eqs. (9), (13), (15) are of ke alone: a mass and damper on the same spring change nothing
    bare, heavy = Load(ke=KE66), Load(ke=KE66, M=0.3, D=2.0)
    for func in (cf.alpha, cf.alpha_weak_spring, cf.G0, cf.inverse_G0_beta):
        assert func(PLANTARIS, heavy) == func(PLANTARIS, bare)

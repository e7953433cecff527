"""Tests of rig.analysis.fitting: the Eq. (8) fit, the alpha/beta assignment and line fits.

Golden values: the analytic Eq. (8) form on a frequency grid (exact data),
the Eq. (9) rates of the paper's plantaris across a spring sweep, the
impulse-invariant synthetic system of test_spectra (exact discrete response),
and scipy.stats.linregress as an independent implementation of the line fit.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal, stats

from rig.errors import ParameterError
from rig.analysis.fitting import (
    SecondOrderFit,
    assign_rates_by_constancy,
    coherence_weights,
    fit_line,
    fit_second_order,
    second_order_response,
)
from rig.analysis.spectra import estimate_frequency_response, stimulus_rate_signal

from conftest import impulse_invariant

F_GRID = np.arange(1, 401) / 8.0          # 0.125 .. 50 Hz, the 8 s-segment grid


# --------------------------------------------------------------------------- the model
def test_second_order_response_limits():
    # Eq. (13): G(0) = G0; Eq. (17): G -> G0 alpha beta / s**2 for s -> inf.
    assert second_order_response(0.0, 0.05, 13.0, 35.0) == pytest.approx(0.05, rel=1e-15)
    f = 1e6
    s = 2j * np.pi * f
    g = second_order_response(f, 0.05, 13.0, 35.0)
    assert g == pytest.approx(0.05 * 13 * 35 / s ** 2, rel=1e-4)  # O((r1+r2)/|s|) = 8e-6


# --------------------------------------------------------------------------- exact recovery
@pytest.mark.parametrize("G0, alpha, beta, alpha_is", [
    (0.05, 35.0, 13.0, "larger"),       # the paper's case, alpha > beta
    (0.05, 8.0, 13.0, "smaller"),       # alpha < beta, told by alpha_is
    (0.02, 20.5, 20.0, "larger"),       # near-repeated rates (2.5 % apart)
    (1.0, 300.0, 3.0, "larger"),        # rates two decades apart, one above the band
])
def test_fit_recovers_exact_parameters(G0, alpha, beta, alpha_is):
    H = second_order_response(F_GRID, G0, alpha, beta)
    fit = fit_second_order(F_GRID, H, alpha_is=alpha_is)
    # noise-free data: limited by round-off and the conditioning of near-equal rates
    assert fit.alpha_per_s == pytest.approx(alpha, rel=1e-6)
    assert fit.beta_per_s == pytest.approx(beta, rel=1e-6)
    assert fit.G0 == pytest.approx(G0, rel=1e-6)
    assert fit.rates_per_s == pytest.approx(tuple(sorted((alpha, beta))), rel=1e-6)
    assert fit.rms_log_residual < 1e-9                       # exact model
    assert fit.n_points == np.count_nonzero((F_GRID >= 0.5) & (F_GRID <= 50.0))
    assert (fit.f_lo_hz, fit.f_hi_hz) == (0.5, 50.0)
    assert fit.alpha_is == alpha_is
    np.testing.assert_allclose(fit.response(F_GRID), H, rtol=1e-8)  # round-off


def test_fit_is_robust_to_a_poor_band_and_masked_garbage():
    H = second_order_response(F_GRID, 0.05, 35.0, 13.0)
    w = np.ones_like(F_GRID)
    bad = (F_GRID > 20.0) & (F_GRID < 30.0)
    H_bad = H.copy()
    H_bad[bad] *= 10.0 * np.exp(1j)                         # garbage, masked out below
    w[bad] = 0.0
    fit = fit_second_order(F_GRID, H_bad, weights=w, f_lo_hz=1.0, f_hi_hz=45.0)
    assert fit.rates_per_s == pytest.approx((13.0, 35.0), rel=1e-6)  # exact data elsewhere
    assert fit.n_points == np.count_nonzero((F_GRID >= 1.0) & (F_GRID <= 45.0) & ~bad)


def test_fit_standard_errors_match_monte_carlo():
    # i.i.d. complex log-noise of 1 % rms per component; the Jacobian standard
    # errors should equal the scatter of repeated fits.
    G0, alpha, beta, sd = 0.05, 35.0, 13.0, 0.01
    H = second_order_response(F_GRID, G0, alpha, beta)
    rng = np.random.default_rng(11)
    fits = []
    for _ in range(100):
        noise = sd * (rng.standard_normal(F_GRID.size) + 1j * rng.standard_normal(F_GRID.size))
        fits.append(fit_second_order(F_GRID, H * np.exp(noise)))
    a = np.array([f.alpha_per_s for f in fits])
    b = np.array([f.beta_per_s for f in fits])
    g = np.array([f.G0 for f in fits])
    # 100 repeats: the sample std is known to ~7 % (1/sqrt(2*99)); allow 25 %
    assert np.std(a, ddof=1) == pytest.approx(np.mean([f.alpha_se_per_s for f in fits]), rel=0.25)
    assert np.std(b, ddof=1) == pytest.approx(np.mean([f.beta_se_per_s for f in fits]), rel=0.25)
    assert np.std(g, ddof=1) == pytest.approx(np.mean([f.G0_se for f in fits]), rel=0.25)
    # and the estimates are unbiased to within their scatter / sqrt(100), x4
    assert abs(a.mean() - alpha) < 4 * a.std() / 10
    assert abs(b.mean() - beta) < 4 * b.std() / 10


# --------------------------------------------------------------------------- from H1
@pytest.mark.parametrize("noise_n, use_coherence", [(0.0, False), (0.03, True)])
def test_fit_from_h1_estimate(noise_n, use_coherence):
    # The synthetic system of test_spectra: 120 s of a 20/s Poisson train at 1 kHz.
    fs, G0, alpha, beta = 1000.0, 0.05, 35.0, 13.0
    rng = np.random.default_rng(12)
    counts = rng.poisson(20.0 / fs, 120_000)
    b, a = impulse_invariant(alpha, beta, G0, fs)
    y = signal.lfilter(b, a, counts.astype(float)) + noise_n * rng.standard_normal(counts.size)
    fr = estimate_frequency_response(stimulus_rate_signal(counts, 1 / fs), y, fs)
    w = coherence_weights(fr.coherence) if use_coherence else None
    fit = fit_second_order(fr.frequency_hz, fr.H, weights=w)
    # 2 %: H1 random error (~0.5 %/bin noise-free, ~10 % near 50 Hz with noise)
    # averaged by the fit, plus the impulse-invariant discretisation's
    # aliasing (0.5 % at 50 Hz; fitting freqz*dt itself gives rates 0.35 % off).
    assert fit.alpha_per_s == pytest.approx(alpha, rel=0.02)
    assert fit.beta_per_s == pytest.approx(beta, rel=0.02)
    assert fit.G0 == pytest.approx(G0, rel=0.02)


# --------------------------------------------------------------------------- alpha vs beta
def _plantaris_alpha(ke):
    """Eq. (9) with the paper's plantaris, g/mm and g*s/mm (rates in 1/s)."""
    ki, kp, B = 220.0, 90.0, 4.1
    return (kp + ki * ke / (ki + ke)) / B


def test_assign_rates_by_constancy_plantaris_sweep():
    ke = np.array([5.0, 20.0, 66.0, 200.0, 1000.0])
    alpha = _plantaris_alpha(ke)                              # 22.7 .. 70.9 1/s
    beta = 13.05 * np.array([1.0, 1.02, 0.98, 1.03, 0.97])   # roughly constant
    swapped = [True, False, True, False, False]
    pairs = [(b, a) if s else (a, b) for a, b, s in zip(alpha, beta, swapped)]
    out = assign_rates_by_constancy(pairs)
    np.testing.assert_array_equal(out.alpha_per_s, alpha)
    np.testing.assert_array_equal(out.beta_per_s, beta)
    assert out.beta_reference_per_s == pytest.approx(np.exp(np.log(beta).mean()), rel=1e-12)
    assert out.beta_log_spread < out.alpha_log_spread


def test_assign_rates_when_alpha_crosses_beta():
    # A slow muscle (kp/B = 6 1/s) whose alpha crosses a beta of 13 1/s: the
    # "larger is alpha" rule fails for the weak springs, constancy does not.
    alpha = np.array([7.0, 9.0, 18.0, 30.0, 45.0])
    beta = np.array([13.0, 12.5, 13.4, 13.1, 12.8])
    fits = [SecondOrderFit(alpha_per_s=max(a, b), beta_per_s=min(a, b), G0=1.0,
                           rates_per_s=(min(a, b), max(a, b)), f_lo_hz=0.5, f_hi_hz=50.0,
                           rms_log_residual=0.0, n_points=10)
            for a, b in zip(alpha, beta)]
    out = assign_rates_by_constancy(fits)
    np.testing.assert_array_equal(out.alpha_per_s, alpha)
    np.testing.assert_array_equal(out.beta_per_s, beta)


@pytest.mark.parametrize("pairs", [[(13.0, 35.0)], [(13.0, -1.0), (13.0, 40.0)],
                                   [(13.0, 35.0, 1.0), (13.0, 40.0, 1.0)]])
def test_assign_rates_rejects_bad_input(pairs):
    with pytest.raises(ParameterError, match="rate_pairs"):
        assign_rates_by_constancy(pairs)


# --------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("kwargs, name", [
    (dict(alpha_is="middle"), "alpha_is"),
    (dict(f_lo_hz=10.0, f_hi_hz=5.0), "f_lo_hz"),
    (dict(f_lo_hz=0.0), "f_lo_hz"),
    (dict(weights=-np.ones(400)), "weights"),
    (dict(weights=np.ones(3)), "weights"),
    (dict(weights=np.full(400, np.inf)), "weights"),
    (dict(f_lo_hz=60.0, f_hi_hz=70.0), "f_lo_hz"),          # no points in the band
])
def test_fit_second_order_rejects(kwargs, name):
    H = second_order_response(F_GRID, 0.05, 35.0, 13.0)
    with pytest.raises(ParameterError, match=name):
        fit_second_order(F_GRID, H, **kwargs)


def test_fit_second_order_rejects_shape_and_zero():
    H = second_order_response(F_GRID, 0.05, 35.0, 13.0)
    with pytest.raises(ParameterError, match="frequency_hz"):
        fit_second_order(F_GRID, H[:-1])
    H0 = H.copy()
    H0[10] = 0.0
    with pytest.raises(ParameterError, match="H has zero"):
        fit_second_order(F_GRID, H0)


def test_coherence_weights():
    np.testing.assert_allclose(coherence_weights([0.0, 0.5, 0.9, 1.0], max_coherence=0.99),
                               [0.0, 1.0, 9.0, 99.0])           # coh/(1-coh), clipped at 0.99
    with pytest.raises(ParameterError, match="max_coherence"):
        coherence_weights([0.5], max_coherence=1.0)


# --------------------------------------------------------------------------- lines
def test_fit_line_hand_example():
    fit = fit_line([0.0, 1.0, 2.0, 3.0], [1.0, 3.0, 5.0, 7.0])
    assert (fit.slope, fit.intercept, fit.r, fit.n) == (2.0, 1.0, 1.0, 4)
    assert fit.slope_se == pytest.approx(0.0, abs=1e-15)         # exact line, round-off
    # three points (0,0), (1,1), (2,0): slope 0, intercept 1/3; residuals -1/3, 2/3,
    # -1/3 -> s2 = (6/9)/1; Sxx = 2 -> slope_se = sqrt(1/3); r = 0.
    fit = fit_line([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    assert fit.slope == pytest.approx(0.0, abs=1e-15)
    assert fit.intercept == pytest.approx(1 / 3, rel=1e-14)
    assert fit.slope_se == pytest.approx(np.sqrt(1 / 3), rel=1e-14)
    assert fit.intercept_se == pytest.approx(np.sqrt(2 / 3 * (1 / 3 + 1 / 2)), rel=1e-14)
    assert fit.r == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(fit.predict([3.0]), [1 / 3], rtol=1e-14)


@pytest.mark.parametrize("seed, n", [(0, 5), (1, 12), (2, 40)])
def test_fit_line_matches_linregress(seed, n):
    rng = np.random.default_rng(seed)
    # Fig. 2-like data: alpha = 21.5 + ke/4.1 (1/s, ke in g/mm) with scatter
    x = rng.uniform(0.0, 60.0, n)
    y = 21.5 + x / 4.1 + rng.normal(0.0, 3.0, n)
    ref = stats.linregress(x, y)
    fit = fit_line(x, y)
    # two implementations of the same closed form: round-off only
    assert fit.slope == pytest.approx(ref.slope, rel=1e-10)
    assert fit.intercept == pytest.approx(ref.intercept, rel=1e-10)
    assert fit.slope_se == pytest.approx(ref.stderr, rel=1e-10)
    assert fit.intercept_se == pytest.approx(ref.intercept_stderr, rel=1e-10)
    assert fit.r == pytest.approx(ref.rvalue, rel=1e-10)
    assert fit.n == n


@pytest.mark.parametrize("x, y, match", [
    ([1.0, 2.0], [1.0, 2.0], "at least 3"),
    ([1.0, 1.0, 1.0], [1.0, 2.0, 3.0], "x is constant"),
    ([1.0, 2.0, 3.0], [1.0, 2.0], "x .* and y"),
    ([1.0, np.nan, 3.0], [1.0, 2.0, 3.0], "non-finite"),
])
def test_fit_line_rejects(x, y, match):
    with pytest.raises(ParameterError, match=match):
        fit_line(x, y)

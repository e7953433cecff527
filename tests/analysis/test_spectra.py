"""Tests of rig.analysis.spectra: decimation, the H1 estimator and its confidence intervals.

The reference system is a second-order low-pass with the rates of the
paper's plantaris (beta ~ 13 1/s, alpha ~ 35 1/s for a moderate spring),
discretised by impulse invariance: its impulse response is sampled exactly,

    g(t) = G0 r1 r2 (exp(-r1 t) - exp(-r2 t)) / (r2 - r1),
    h[n] = g(n dt)  <=>  b = [0, K (p1 - p2)], a = [1, -(p1 + p2), p1 p2],

with p_i = exp(-r_i dt) and K = G0 r1 r2 / (r2 - r1). Driving it with the
counts per sample, y = lfilter(b, a, counts), and taking u = counts/dt as the
input in impulses/s, the exact frequency response is freqz(b, a) * dt
(N*s per impulse).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy import signal

from rig.errors import ParameterError
from rig.analysis.spectra import (
    FrequencyResponse,
    antialias_decimate,
    block_average,
    block_average_bias,
    effective_number_of_averages,
    estimate_frequency_response,
    stimulus_rate_signal,
)

from conftest import impulse_invariant  # b, a of the system in the module doc

R1, R2, G0 = 13.0, 35.0, 0.05      # 1/s, 1/s, N*s/impulse
RATE = 20.0                         # stimulus rate, impulses/s


def poisson_run(fs, duration_s, seed, noise_n=0.0):
    """Counts, u (impulses/s), y (N) and the exact (b, a) at rate fs."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / fs
    counts = rng.poisson(RATE * dt, int(round(duration_s * fs)))
    b, a = impulse_invariant(R1, R2, G0, fs)
    y = signal.lfilter(b, a, counts.astype(float))
    if noise_n:
        y = y + noise_n * rng.standard_normal(y.size)
    return counts, stimulus_rate_signal(counts, dt), y, (b, a)


def exact_H(ba, f, fs):
    return signal.freqz(ba[0], ba[1], worN=f, fs=fs)[1] / fs


# --------------------------------------------------------------------------- block_average
def test_block_average_hand_example():
    x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    # (1+2+3)/3 = 2, (4+5+6)/3 = 5; the incomplete tail [7] is dropped.
    np.testing.assert_array_equal(block_average(x, 3), [2.0, 5.0])
    np.testing.assert_array_equal(block_average(x, 1), x)
    x2 = np.array([[0.0, 2.0, 4.0, 8.0], [1.0, 1.0, 3.0, 5.0]])
    np.testing.assert_array_equal(block_average(x2, 2), [[1.0, 6.0], [1.0, 4.0]])


@pytest.mark.parametrize("factor", [0, -2, 2.5, True])
def test_block_average_rejects_bad_factor(factor):
    with pytest.raises(ParameterError, match="factor"):
        block_average(np.ones(10), factor)


def test_block_average_rejects_short_signal():
    with pytest.raises(ParameterError, match="factor = 5"):
        block_average(np.ones(3), 5)


def test_block_average_bias_values():
    # Dirichlet kernel of a 50-sample boxcar at 50 kHz: 1 at DC; 0 at the new
    # sampling rate 1 kHz (a full period per block); sinc**2 in between.
    f = np.array([0.0, 50.0, 1000.0])
    b = block_average_bias(f, 50_000.0, 50)
    x = np.pi * 50.0 / 1000.0
    expected_50 = (np.sin(x) / (50 * np.sin(x / 50))) ** 2
    np.testing.assert_allclose(b, [1.0, expected_50, 0.0], atol=1e-15)  # round-off
    # Large-factor limit is sinc**2(f/fs_new): -0.82 % at 50 Hz.
    assert abs(b[1] - (np.sin(x) / x) ** 2) < 1e-5  # Dirichlet vs sinc, O((pi f/fs)**2)


def test_stimulus_rate_signal():
    np.testing.assert_array_equal(stimulus_rate_signal([0, 1, 2], 0.5e-3), [0.0, 2000.0, 4000.0])
    # whole-number floats are accepted
    np.testing.assert_array_equal(stimulus_rate_signal(np.array([1.0, 0.0]), 0.1), [10.0, 0.0])


@pytest.mark.parametrize("counts, dt, name", [
    ([0, 1], 0.0, "dt"),
    ([0, 1], -1e-3, "dt"),
    ([0, -1], 1e-3, "counts"),
    ([0.5, 1], 1e-3, "counts"),
])
def test_stimulus_rate_signal_rejects(counts, dt, name):
    with pytest.raises(ParameterError, match=name):
        stimulus_rate_signal(counts, dt)


# --------------------------------------------------------------------------- n_d
def test_effective_averages_hann_half_overlap():
    # Hann at 50 % overlap: c_1 = sum(sin^2 cos^2 over half a period)/sum(sin^4)
    # = (N/16)/(3N/8) = 1/6, so n_d = K/(1 + 2 (1 - 1/K) / 36).
    n, k = 1000, 29
    w = signal.get_window("hann", n)
    got = effective_number_of_averages(k, w, n // 2)
    assert got == pytest.approx(k / (1 + 2 * (1 - 1 / k) / 36), rel=1e-12)  # round-off
    # No overlap: segments are independent.
    assert effective_number_of_averages(k, w, n) == k


# --------------------------------------------------------------------------- H1
def test_h1_pure_gain_is_exact():
    rng = np.random.default_rng(1)
    fs = 1000.0
    u = stimulus_rate_signal(rng.poisson(RATE / fs, 60_000), 1 / fs)
    fr = estimate_frequency_response(u, 0.5 * u, fs)
    np.testing.assert_allclose(fr.H, 0.5, rtol=1e-12)      # y = 0.5 u: ratio exact up to round-off
    np.testing.assert_allclose(fr.coherence, 1.0, atol=1e-12)
    # CI width ~ sqrt(1 - coh) with 1 - coh ~ 1e-16 from round-off
    np.testing.assert_allclose(fr.gain_ci_high - fr.gain_ci_low, 0.0, atol=1e-6)


def test_h1_delay_gives_negative_phase():
    # y(t) = u(t - d): H = exp(-2j pi f d), a lag. Checks the csd direction (u -> y).
    rng = np.random.default_rng(2)
    fs, d = 1000.0, 5
    u = stimulus_rate_signal(rng.poisson(RATE / fs, 120_000), 1 / fs)
    y = np.concatenate([np.zeros(d), u[:-d]])
    fr = estimate_frequency_response(u, y, fs).band(0.5, 50.0)
    expected = -360.0 * fr.frequency_hz * d / fs
    # a 5 ms lag in an 8 s segment: window-overlap loss (tau/T)**2 ~ 4e-7, plus
    # random error from the 5 samples that cross each segment edge, < 0.2 %.
    np.testing.assert_allclose(fr.unwrapped_phase_deg, expected, atol=0.2)
    np.testing.assert_allclose(fr.gain, 1.0, atol=2e-3)


def test_h1_noise_free_second_order():
    fs = 1000.0
    # 600 s: in a noise-free run the only error is leakage "noise" (force from
    # stimuli before each segment start), coherence ~0.998 at 0.5 Hz; the 1 %
    # bound over ~400 bins needs ~3.5 sigma, i.e. n_d >~ 130 (here 141).
    _, u, y, ba = poisson_run(fs, 600.0, seed=3)
    fr = estimate_frequency_response(u, y, fs, segment_s=8.0)
    assert fr.n_segments == 1 + (600_000 - 8000) // 4000
    assert fr.frequency_hz[0] == pytest.approx(1 / 8.0)          # DC bin left out
    band = fr.band(0.5, 50.0)
    Ht = exact_H(ba, band.frequency_hz, fs)
    assert band.coherence.min() > 0.99                   # noise-free: only leakage decorrelates
    good = band.coherence > 0.99
    gain_err = np.abs(band.gain[good] / np.abs(Ht[good]) - 1)
    phase_err = np.abs(np.degrees(np.angle(band.H[good] / Ht[good])))
    assert gain_err.max() < 0.01                              # leakage bias 0.16 % + random
    assert phase_err.max() < 1.0                              # same, in degrees
    assert np.median(gain_err) < 0.002                        # typical bin far better


def test_h1_output_noise_coherence_and_ci_coverage():
    fs, sigma = 1000.0, 0.03                       # output noise, N rms
    _, u, y, ba = poisson_run(fs, 120.0, seed=4, noise_n=sigma)
    fr = estimate_frequency_response(u, y, fs).band(0.5, 50.0)
    Ht = exact_H(ba, fr.frequency_hz, fs)
    # Analytic coherence: input PSD (two-sided) RATE impulses**2/s, noise PSD sigma**2/fs.
    s_sig = np.abs(Ht) ** 2 * RATE
    coh_true = s_sig / (s_sig + sigma ** 2 / fs)
    assert coh_true[-1] < 0.6                                 # the noise really bites at 50 Hz
    # estimate scatters by ~sqrt(2/n_d)(1-coh) per bin; averaged over 400 bins
    assert abs(np.mean(fr.coherence - coh_true)) < 0.01
    hi = fr.frequency_hz >= 40.0
    assert abs(np.mean(fr.coherence[hi]) - np.mean(coh_true[hi])) < 0.05  # 80 bins, coh ~0.6
    g = np.abs(Ht)
    inside_gain = (g >= fr.gain_ci_low) & (g <= fr.gain_ci_high)
    inside_phase = np.abs(np.degrees(np.angle(fr.H / Ht))) <= fr.phase_ci_deg
    # nominal 95 %; small-error approximations and estimated coherence: >= 90 %
    assert inside_gain.mean() >= 0.90
    assert inside_phase.mean() >= 0.90


# --------------------------------------------------------------------------- decimation
@pytest.fixture(scope="module")
def fine_run():
    fs = 50_000.0
    counts, u, y, ba = poisson_run(fs, 60.0, seed=5)
    return fs, u, y, ba


@pytest.mark.slow
def test_block_average_both_signals_keeps_H(fine_run):
    fs, u, y, ba = fine_run
    m = 50                                                     # 50 kHz -> 1 kHz
    fr_b = estimate_frequency_response(block_average(u, m), block_average(y, m), fs / m,
                                       segment_s=4.0)
    fr_f = estimate_frequency_response(u, y, fs, segment_s=4.0)
    f = fr_b.frequency_hz
    np.testing.assert_allclose(fr_f.frequency_hz[: f.size], f)  # same segments, same bins
    ratio = fr_b.H / fr_f.H[: f.size]                           # leakage is common, cancels
    bias = block_average_bias(f, fs, m)
    # White-input aliasing scales H by |b(f)|**2 (block_average Notes). Band
    # means; random error of the folded input ~3 %/bin at 100 Hz over 400 bins.
    sel = (f >= 50.0) & (f < 150.0)
    assert np.mean(ratio[sel].real) == pytest.approx(np.mean(bias[sel]), abs=0.006)
    assert np.mean(bias[sel]) < 0.97                            # the effect is real, -3.5 %
    sel = (f >= 0.5) & (f <= 50.0)
    assert np.mean(ratio[sel].real) == pytest.approx(np.mean(bias[sel]), abs=0.002)  # 400 bins
    # no phase bias: the boxcar's delay cancels (mean over 30-50 Hz, noise ~0.1 deg)
    hi = (f >= 30.0) & (f <= 50.0)
    assert abs(np.mean(np.degrees(np.angle(ratio[hi])))) < 0.4
    # In the analysis band the bias-corrected estimate lies inside its CI.
    Ht = exact_H(ba, f[sel], fs)
    g = np.abs(Ht) * bias[sel]
    inside = (g >= fr_b.gain_ci_low[sel]) & (g <= fr_b.gain_ci_high[sel])
    assert inside.mean() >= 0.90                               # nominal 95 %
    # And without correction it is within 1 % on average, 5 % per bin (14 averages).
    err = np.abs(np.abs(fr_b.H[sel] / Ht) - 1)
    assert err.mean() < 0.01 and err.max() < 0.06


@pytest.mark.slow
def test_antialias_decimate_matches_fine_rate(fine_run):
    fs, u, y, _ = fine_run
    m = 50
    fr_a = estimate_frequency_response(antialias_decimate(u, m), antialias_decimate(y, m),
                                       fs / m, segment_s=4.0)
    fr_f = estimate_frequency_response(u, y, fs, segment_s=4.0)
    sel = (fr_a.frequency_hz >= 0.5) & (fr_a.frequency_hz <= 200.0)
    ratio = fr_a.H[sel] / fr_f.H[: fr_a.frequency_hz.size][sel]
    # FIR stop band removes the folded input; left: pass-band ripple and stop-band
    # leakage of the 1001-tap filter, ~0.04 % measured
    np.testing.assert_allclose(np.abs(ratio), 1.0, atol=2e-3)
    np.testing.assert_allclose(np.degrees(np.angle(ratio)), 0.0, atol=0.1)


# --------------------------------------------------------------------------- result type
def test_frequency_response_phase_band_and_dict():
    H = np.array([1.0 + 0j, 1j, complex(-1.0, -0.0), -1j])
    fr = FrequencyResponse(frequency_hz=np.array([1.0, 2.0, 3.0, 4.0]), H=H,
                           coherence=np.ones(4), n_averages=10.0,
                           gain_ci_low=np.ones(4), gain_ci_high=np.ones(4),
                           phase_ci_deg=np.zeros(4))
    np.testing.assert_allclose(fr.phase_deg, [0.0, 90.0, 180.0, -90.0])  # (-180, 180]
    np.testing.assert_allclose(fr.unwrapped_phase_deg, [0.0, 90.0, 180.0, 270.0])
    np.testing.assert_array_equal(fr.band_mask(2.0, 3.0), [False, True, True, False])
    sub = fr.band(2.0, 3.0)
    np.testing.assert_array_equal(sub.frequency_hz, [2.0, 3.0])
    assert sub.n_averages == 10.0
    d = json.loads(json.dumps(fr.to_dict()))
    assert d["H_imag"] == [0.0, 1.0, -0.0, -1.0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        fr.n_averages = 3.0


# --------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("kwargs, name", [
    (dict(fs=0.0), "fs"),
    (dict(fs=-5.0), "fs"),
    (dict(segment_s=0.0), "segment_s"),
    (dict(segment_s=15.0), "segment_s"),         # 20 s of data: fewer than 2 segments
    (dict(overlap=1.0), "overlap"),
    (dict(window="no-such-window"), "window"),
])
def test_estimate_rejects_bad_parameters(kwargs, name):
    rng = np.random.default_rng(6)
    u = rng.poisson(0.02, 20_000) * 1000.0
    args = dict(fs=1000.0)
    args.update(kwargs)
    fs = args.pop("fs")
    with pytest.raises(ParameterError, match=name):
        estimate_frequency_response(u, u, fs, **args)


def test_estimate_rejects_bad_signals():
    u = np.random.default_rng(7).poisson(0.02, 20_000) * 1000.0
    with pytest.raises(ParameterError, match="u and y"):
        estimate_frequency_response(u, u[:-1], 1000.0)
    with pytest.raises(ParameterError, match="y has non-finite"):
        estimate_frequency_response(u, np.full_like(u, np.nan), 1000.0)
    with pytest.raises(ParameterError, match="u is constant"):
        estimate_frequency_response(np.ones_like(u), u, 1000.0)
    with pytest.raises(ParameterError, match="u must be a 1-D"):
        estimate_frequency_response(u.reshape(2, -1), u.reshape(2, -1), 1000.0)

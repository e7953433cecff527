"""The local polynomial method with two inputs (rig.analysis.lpm2) on lever records.

Golden responses are not the code's: the sampled record's Hx and Hu are the
DFT ratios of the closed form's own responses to one length impulse and to
one stimulus (rig.theory.lever.force_imposed, exact for a first-order hold
and for stimuli at any time), over a record as long as the test's, which
both decay within; and the continuous tf_Hx, tf_Hu of rig.theory.lever
within the sampling's error.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from rig.analysis.lpm import local_polynomial_response
from rig.analysis.lpm2 import lever_response, multi_input_lpm
from rig.errors import ParameterError
from rig.model.params import Muscle, preset
from rig.theory.closed_form import evaluate
from rig.theory.lever import force_imposed, tf_Hu, tf_Hx

FS = 2000.0
T = 8.0
N = int(FS * T)
H = 1.0 / FS
MUSCLES = {"plantaris": preset("plantaris"),
           "stiff": Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)}


def _record(muscle, seed, noise=0.0, noise_seed=0, kind="multisine"):
    """(x, counts, force): x a multisine (0.5-50 Hz) or band-limited noise, a 10 Hz Poisson train."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * H
    if kind == "multisine":
        f = np.arange(4, 401) / T                      # 0.5-50 Hz
        x = np.sum(np.sin(2 * np.pi * f[:, None] * t[None]
                          + rng.uniform(0, 2 * np.pi, f.size)[:, None]), axis=0)
    else:                                              # white noise, low-passed at 50 Hz
        X = np.fft.rfft(rng.standard_normal(N))
        X[np.arange(X.size) / T > 50.0] = 0.0
        x = np.fft.irfft(X, N)
    x *= 2e-4 / np.std(x)
    k = rng.integers(0, N, rng.poisson(10.0 * T))
    counts = np.bincount(k, minlength=N).astype(float)
    clean = force_imposed(muscle, t, x, np.sort(k) * H)
    nrng = np.random.default_rng(noise_seed)
    return x, counts, clean + noise * np.std(clean) * nrng.standard_normal(N) + 0.05


def _golden(muscle, frequency_hz):
    """Hx, Hu of the sampled record: DFTs of the closed form's impulse responses (module doc)."""
    t = np.arange(N) * H
    bins = np.round(frequency_hz * T).astype(int)
    x = np.zeros(N)
    x[3] = 1.0
    fx = np.fft.rfft(force_imposed(muscle, t, x))[bins] / np.fft.rfft(x)[bins]
    u = np.zeros(N)
    u[3] = 1.0 / H
    fu = np.fft.rfft(force_imposed(muscle, t, np.zeros(N), [3 * H]))[bins] / np.fft.rfft(u)[bins]
    return fx, fu


@pytest.mark.parametrize("name", sorted(MUSCLES))
@pytest.mark.parametrize("kind", ["multisine", "noise"])
def test_noise_free_within_stated_error(name, kind):
    m = MUSCLES[name]
    x, c, F = _record(m, 1, kind=kind)
    fr = lever_response(F, H, length_m=x, stimulus_counts=c, band_hz=(0.5, 50.0))
    gx, gu = _golden(m, fr.frequency_hz)
    e = fr.H - np.stack([gx, gu], axis=1)
    stat = np.array([(2 * e[i].conj() @ np.linalg.solve(fr.H_cov[i], e[i])).real
                     for i in range(fr.n_lines)])
    # noise-free, the error is the transient's and the responses' quadratic
    # approximation over 17 bins, which the residual also measures: its normalised
    # size is that of noise (mean 4 for 2 inputs); 40 is a chi-square(4) p of 2e-8
    assert stat.max() < 40.0
    # and in absolute terms, above 10 Hz: the transient is a cubic's error over the
    # window's 17 bins; its slowest pole (beta = 13/s) sits beta T/(2 pi) = 17 bins off
    # the axis, so near DC the quadratic is poor (5 % at 1.9 Hz, with a stated sd of
    # 4.7 %: the check above) and from 10 Hz (80 bins out) the error is at most 2.6e-4
    # measured; 1e-3 leaves that a factor of 4
    hi = fr.frequency_hz > 10.0
    assert np.max(np.abs(e[hi, 0] / gx[hi])) < 1e-3
    assert np.max(np.abs(e[hi, 1] / gu[hi])) < 1e-3
    # the continuous closed form within the sampling's error: first-order hold and
    # aliasing, of order w h times the larger of w h and alpha h (the hold's half-sample
    # lag on the dynamic part, the aliases of a 1/s^2 fall-off): 6e-3 at 50 Hz, 2 kHz
    # (the golden itself within it everywhere, the estimate above 10 Hz with its 1e-3)
    s = 2j * np.pi * fr.frequency_hz
    wh = 2 * np.pi * fr.frequency_hz * H
    bound = wh * np.maximum(wh, max((m.ki + m.kp) / m.B, m.beta) * H)
    assert np.all(np.abs(gx / evaluate(tf_Hx(m), s) - 1) < bound)
    assert np.all(np.abs(gu / evaluate(tf_Hu(m), s) - 1) < bound)
    assert np.all(np.abs(fr.H[hi, 0] / evaluate(tf_Hx(m), s[hi]) - 1) < bound[hi] + 1e-3)
    assert np.all(np.abs(fr.H[hi, 1] / evaluate(tf_Hu(m), s[hi]) - 1) < bound[hi] + 1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MUSCLES))
def test_spread_matches_stated_covariance(name):
    """40 noise draws: 2 e^H C^-1 e per line has the F(4, nu) mean 4 nu/(nu - 2)."""
    m = MUSCLES[name]
    x, c, _ = _record(m, 2)
    per_seed = []
    for seed in range(40):
        _, _, F = _record(m, 2, noise=0.05, noise_seed=100 + seed)
        # the estimator's own calibration: no guards (module doc of rig.analysis.lpm2)
        fr = lever_response(F, H, length_m=x, stimulus_counts=c, band_hz=(6.0, 50.0),
                            trim=False, conservative=False)
        gx, gu = _golden(m, fr.frequency_hz)
        e = fr.H - np.stack([gx, gu], axis=1)
        stat = [(2 * e[i].conj() @ np.linalg.solve(fr.H_cov[i], e[i])).real
                for i in range(fr.n_lines)]
        nu = fr.dof
        per_seed.append(np.mean(np.asarray(stat) / (4 * nu / (nu - 2))))
    per_seed = np.asarray(per_seed)
    mean, se = per_seed.mean(), per_seed.std(ddof=1) / np.sqrt(per_seed.size)
    # the seeds are independent; 4 standard errors (about 2 %) of the Monte Carlo
    assert abs(mean - 1.0) < 4 * se
    # and a chi-square of the whole: the sum over lines and seeds of the statistic
    # / 2 is within its 99.9 % range had the covariances been known (a looser
    # check: the estimated ones widen it by nu/(nu - 2), 2 %)
    total = per_seed.sum() * fr.n_lines * 4
    df = 4 * fr.n_lines * per_seed.size
    assert stats.chi2.ppf(5e-4, df) < total < stats.chi2.ppf(1 - 5e-4, df) * 1.03


def test_one_input_is_lpm():
    """One input: the centre bins' estimate is rig.analysis.lpm's (another implementation)."""
    rng = np.random.default_rng(4)
    K = 17 * 12
    bins = np.arange(1, K + 1)
    U = rng.standard_normal(K) + 1j * rng.standard_normal(K)
    Y = (2.0 + 0.5j) * U / (1 + 1j * bins / 60) + 3.0 / (1 + 1j * bins / 30) \
        + 0.1 * (rng.standard_normal(K) + 1j * rng.standard_normal(K))
    mine = multi_input_lpm(Y, U, bins, n_samples=10_000, half_width=6)
    ref = local_polynomial_response(Y, U, bins, interval_s=1.0, record_s=10_000.0,
                                    half_width=6)
    at = mine.bins - 1
    interior = (at >= 6) & (at < K - 6)                # lpm.py's windows are centred there
    # the same least squares, solved two ways: round-off
    np.testing.assert_allclose(mine.H[interior, 0], ref.H[at[interior]], rtol=1e-9)


def test_refusals():
    rng = np.random.default_rng(0)
    with pytest.raises(ParameterError, match="no input"):
        lever_response(rng.standard_normal(1000), 1e-3)
    with pytest.raises(ParameterError, match="length_m must be finite"):
        lever_response(np.zeros(100), 1e-3, length_m=np.zeros(99))
    with pytest.raises(ParameterError, match="needs at least 17"):
        multi_input_lpm(np.ones(10), np.ones((10, 2)), np.arange(1, 11), n_samples=100)
    with pytest.raises(ParameterError, match="degrees of freedom"):
        multi_input_lpm(np.ones(40), np.ones((40, 2)), np.arange(1, 41), n_samples=100,
                        half_width=4)
    U = rng.standard_normal(60) + 1j * rng.standard_normal(60)
    with pytest.raises(ParameterError, match="separates the inputs"):
        multi_input_lpm(U, np.stack([U, 2 * U], axis=1), np.arange(1, 61), n_samples=200)
    with pytest.raises(ParameterError, match="band_hz"):
        lever_response(np.zeros(1000), 1e-3, length_m=np.zeros(1000), band_hz=(600, 700))


def test_trim_leaves_out_the_transient_and_not_noise():
    m = MUSCLES["plantaris"]
    x, c, F = _record(m, 3, noise=0.02, noise_seed=11)
    kw = dict(length_m=x, stimulus_counts=c, band_hz=(0.1, 50.0))
    raw = lever_response(F, H, trim=False, conservative=False, **kw)
    cut = lever_response(F, H, trim=True, **kw)
    # a record from rest ending in a stimulated force: its lowest window's residual is
    # many times the noise (module doc of rig.analysis.lpm2), so it is left out
    assert cut.bins[0] > raw.bins[0]
    # noise alone (no transient): the lowest window exceeds twice the median with
    # p = 0.02 per draw (chi-square(14)/14 above 1.9); of 40 draws, 4 or more: p = 0.01
    rng = np.random.default_rng(9)
    K = 17 * 20
    dropped = 0
    for _ in range(40):
        U = rng.standard_normal((K, 2)) + 1j * rng.standard_normal((K, 2))
        V = rng.standard_normal(K) + 1j * rng.standard_normal(K)
        fr = multi_input_lpm(U @ np.array([2.0, 1.0]) + V, U, np.arange(1, K + 1),
                             n_samples=4 * K, trim=True)
        dropped += fr.n_lines < 20
    assert dropped <= 3

"""The lack-of-fit test's null mean and its level on data identify did not generate.

Issue 21, section 3: on an independent generator's good records the statistic
read 0.7 % above its null mean (p-values skewed low). Two causes, both in the
null mean of :func:`rig.analysis.lpm.null_noise_ratio`: noise drawn with the
estimate's own bin-to-bin wiggles (a mean 0.3 % low), and 32 plain draws from one
fixed seed shared by every recording (a Monte Carlo error of 0.2 %, the same for
all). The golden values here come from the estimator itself run on pure noise
(:func:`rig.analysis.lpm.local_polynomial_response`), not from the null's code,
and the end-to-end check from the Eq. (8) closed form summed over stimuli
(``scripts/bench_lof_independent.py``), not from identify's state-space model.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from rig.analysis.lpm import local_polynomial_response, null_noise_ratio

ROOT = Path(__file__).resolve().parents[2]
K = 3000          # bins: 30 s up to 100 Hz
N = 60_000        # samples of that record at 2 kHz


def _design(seed=0):
    rng = np.random.default_rng([1000, seed])    # never a null draw's seed: V = U spans
    bins = np.arange(1, K + 1)
    # a Poisson train's DFT is close to complex Gaussian away from DC
    U = rng.standard_normal(K) + 1j * rng.standard_normal(K)
    return bins, U


def _reference_mean(U, bins, draws, seed):
    """Mean of |V|**2 / noise_var_hat for white noise, through the estimator itself."""
    rng = np.random.default_rng(seed)
    acc = 0.0
    for _ in range(draws):
        V = rng.standard_normal(K) + 1j * rng.standard_normal(K)
        fr = local_polynomial_response(V, U, bins, interval_s=1.0 / 2000, record_s=N / 2000)
        acc += float(np.mean(np.abs(V) ** 2 / fr.noise_var))
    return acc / draws


def test_null_mean_does_not_follow_the_estimates_wiggles():
    bins, U = _design()
    flat = null_noise_ratio(U, bins, np.ones(K), n_samples=N, seed=1).mean()
    # white noise's spectrum as the local polynomial estimates it: flat, with the
    # estimate's own wiggles (~60 real degrees of freedom per bin)
    rng = np.random.default_rng(2)
    V = rng.standard_normal(K) + 1j * rng.standard_normal(K)
    wiggly = local_polynomial_response(V, U, bins, interval_s=1.0 / 2000,
                                       record_s=N / 2000).noise_var
    est = null_noise_ratio(U, bins, wiggly, n_samples=N, seed=1).mean()
    # drawn with the wiggles the mean falls by 2e-3 here (3e-3 on 6400 bins, lpm doc);
    # the two share their draws, so their difference is far below the control-variate
    # Monte Carlo error of one mean (6e-4 over 3000 bins): 1.5e-3 parts the two
    assert abs(est - flat) < 1.5e-3
    # the ratio does not depend on the spectrum's scale
    scaled = null_noise_ratio(U, bins, 1e6 * np.ones(K), n_samples=N, seed=1).mean()
    assert scaled == pytest.approx(flat, rel=1e-12)   # the same draws, scaled: round-off


@pytest.mark.slow
def test_null_mean_seed_spread_is_small():
    bins, U = _design(3)
    means = [null_noise_ratio(U, bins, np.ones(K), n_samples=N, seed=s).mean()
             for s in range(6)]
    # over seeds, 3000 bins, 32 draws: plain draws spread 1.9e-3 (the old null, whose one
    # fixed seed made that error common to every recording), the control variates 6e-4;
    # 1.3e-3 is twice the new spread, and 6 seeds estimate a spread to ~30 %
    assert float(np.std(means, ddof=1)) < 1.3e-3


@pytest.mark.slow
def test_null_mean_matches_the_estimator_on_pure_noise():
    bins, U = _design(4)
    ref = _reference_mean(U, bins, draws=200, seed=5)
    m = null_noise_ratio(U, bins, np.ones(K), n_samples=N, n_draws=32, seed=6).mean()
    # the reference's plain draws: per-draw sd ~0.0145 over 3000 bins -> 1.0e-3 over
    # 200, the null's 6e-4: 3.6e-3 is 3 sd of their difference (a slip in a control
    # variate's sign or mean would move the null by ~1); the wiggles' bias is tested above
    assert m == pytest.approx(ref, abs=3.6e-3)
    assert 1.0 < ref < 1.02      # Jensen's rise above 1 less the bin's own share (lpm doc)


def _bench():
    path = ROOT / "scripts" / "bench_lof_independent.py"
    spec = importlib.util.spec_from_file_location("bench_lof_independent", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_level_on_an_independent_generator():
    # 12 records from the Eq. (8) closed form, stimuli on the samples given as counts
    row = _bench().run_point(1000.0, 16.0, 0.05, "grid-counts", seeds=12)
    assert row["no_statistic"] == 0
    # good records: any p below 1e-3 has a chance of 1.2 % in 12 (12 x 1e-3);
    # a KS p below 1e-3 has a chance of 1e-3 if the p-values are uniform
    assert row["min_p"] > 1e-3
    assert row["ks_p"] > 1e-3


def _csv(path, column, cells, n=200, fs=1000.0):
    rng = np.random.default_rng(7)
    rows = [f"{k / fs:.6f},{f:.6g},{cells[k] if k < len(cells) else ''}"
            for k, f in enumerate(rng.standard_normal(n))]
    path.write_text(f"time_s,force_N,{column}\n" + "\n".join(rows) + "\n")
    return path


def test_a_count_is_a_stimulus_at_its_samples_time(tmp_path):
    from rig import Load
    from rig.io.input_recording import InputRecording
    from rig.io.labcsv import read_lab_table
    counts = [0] * 200
    for k in (3, 50, 50, 120, 199):
        counts[k] += 1
    by_count = read_lab_table(_csv(tmp_path / "c.csv", "stimulus", counts))
    times = ["0.003", "0.050", "0.050", "0.120", "0.199"]
    by_time = read_lab_table(_csv(tmp_path / "t.csv", "stimulus_time_s", times))
    # the counted path puts each stimulus at exactly k / fs, as the exact times do
    np.testing.assert_array_equal(by_count.stimulus_times_s, by_time.stimulus_times_s)
    lay = [InputRecording.from_arrays(t.force_N, 1000.0, t.stimulus_times_s,
                                      Load(ke=1000.0)).layout() for t in (by_count, by_time)]
    assert [(ly.sub, err) for ly, err in lay] == [(1, 0.0), (1, 0.0)]
    np.testing.assert_array_equal(lay[0][0].positions, [3, 50, 50, 120, 199])
    # and the warning says both sides: exact on the sample clock, off between samples
    (w,) = by_count.warnings
    assert "exact for stimuli delivered on the sample clock" in w
    assert "up to 0.5 ms off" in w and not by_time.warnings


@pytest.mark.slow
def test_null_spread_is_the_band_sums_own_variance():
    # rig.analysis.lpm_null's factor v (covariances over lags) against the plain variance
    # of the band sum sum_k |V_k|**2 / noise_var_hat_k over 2000 draws through the estimator
    # itself (local_polynomial_response) on a 150-bin band, each bin's ratio chi2_2-like
    # (variance 1 were they independent); another design and other seeds
    from rig.analysis.lpm_null import null_spread
    k = 150
    rng = np.random.default_rng(77)
    bins = np.arange(1, k + 1)
    U = rng.standard_normal(k) + 1j * rng.standard_normal(k)
    sums, means = [], []
    for _ in range(2000):
        V = rng.standard_normal(k) + 1j * rng.standard_normal(k)
        fr = local_polynomial_response(V, U, bins, interval_s=1.0 / 2000, record_s=10 * k / 2000)
        r = np.abs(V) ** 2 / fr.noise_var
        sums.append(float(r.sum()))
        means.append(float(r.mean()))
    direct = np.var(sums, ddof=1) / k / np.mean(means) ** 2
    # the direct estimate's own error: sqrt(2 / 1999) = 3.2 % of it, so 3 of those (10 %)
    assert abs(direct / null_spread(k) - 1.0) < 0.10, (direct, null_spread(k))
    # well below 1 (nearby bins' ratios are negatively correlated), and a long band's lower
    # still: the edges, where the windows shrink, weigh less there (0.03: 3 seed spreads)
    assert null_spread(k) < 0.85 and null_spread(4096) < null_spread(k) - 0.03

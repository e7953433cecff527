"""The spread of a lack-of-fit statistic measured against the local polynomial noise.

A lack-of-fit statistic ``X = sum_k |e_k|**2 / noise_hat_k`` compares each
bin's residual power with the local polynomial estimate of the noise
(:func:`rig.analysis.lpm.local_polynomial_response`), and the estimate is made
from the same bins' residuals (a window of ``2 R + 1`` bins, averaged over
``2 S + 1``). Its mean for noise alone is :func:`rig.analysis.lpm.null_noise_ratio`'s;
its spread is not chi-squared's: a bin whose power is high raises the noise
estimate of its neighbours, so the ratios of nearby bins are negatively
correlated and their sum varies less than independent terms would (issue 21,
section 3: on records of an independent generator the p-values' normal
scores had a standard deviation of 0.87, both tails conservative).

:func:`null_spread` measures that factor for the estimator's own windows
and a band of ``K`` bins: for complex Gaussian noise put through the
estimator (seeded draws, about :data:`NULL_SPREAD_SIZE` bins in all), the
variance per bin of the band sum of the ratios ``r_k = |V_k|**2 /
noise_hat_k``, from their covariances over the lags the windows couple
(``l <= 2 (R + S) + 2``; a ratio depends on bins ``k +- (R + S)`` only),

    v = (c_0 + 2 sum_{l >= 1} c_l (K - l) / K) / mean(r)**2,

``c_l`` the mean product of ratios ``l`` bins apart, relative to the value 1
of independent exponential ratios (chi-squared with two real degrees of
freedom a bin). A statistic on ``dof`` real residuals is then
chi-squared-like with ``dof / v`` effective degrees of freedom
(Satterthwaite 1946: the same mean, the measured variance). The band's
edges, where the windows and the average shrink, weigh more in a short
band: for the default windows (R = 6, S = 32, a ramp in the local model)
``v`` is about 0.73 over 4096 bins, 0.75 over 861 and 0.78 over 152. Bands are taken on a
grid of four sizes an octave (:func:`spread_bins`; above
:data:`NULL_SPREAD_MAX_BINS` the edges are negligible and that size is used).

Examples
--------
>>> v = null_spread(4096)
>>> 0.70 < v < 0.80
True
"""

from __future__ import annotations

import functools

import numpy as np

from rig.analysis.lpm import LPM_HALF_WIDTH, NOISE_HALF_WIDTH, local_design, moving_mean
from rig.analysis.lpm_null_table import NULL_SPREAD

__all__ = ["NULL_SPREAD_MAX_BINS", "NULL_SPREAD_SIZE", "draw_null_spread", "null_spread",
           "spread_bins"]

#: Bins drawn in all by one :func:`null_spread` (draws x band size); its value then varies
#: by about 0.01 (1-2 %) from seed to seed.
NULL_SPREAD_SIZE = 1048576
#: Largest band :func:`null_spread` draws; a longer band takes this one's value.
NULL_SPREAD_MAX_BINS = 4096


def spread_bins(n_bins: int) -> int:
    """The band size :func:`null_spread` is drawn at for a band of ``n_bins``.

    Four sizes an octave (``round(2 ** (j / 4))``), at most
    :data:`NULL_SPREAD_MAX_BINS`: a few cached draws serve every record.

    Examples
    --------
    >>> spread_bins(800), spread_bins(100000)
    (861, 4096)
    """
    n = max(int(n_bins), 16)
    if n >= NULL_SPREAD_MAX_BINS:
        return NULL_SPREAD_MAX_BINS
    return int(round(2.0 ** (round(4.0 * np.log2(n)) / 4.0)))


@functools.lru_cache(maxsize=32)
def null_spread(n_bins: int = NULL_SPREAD_MAX_BINS, half_width: int = LPM_HALF_WIDTH,
                noise_half_width: int = NOISE_HALF_WIDTH, drift: bool = True,
                seed: int = 0) -> float:
    """The variance factor ``v`` of the module doc (dimensionless; seeded, so fixed).

    For the estimator's default windows, seed 0 and a band on the grid of
    :func:`spread_bins` (every caller's), the value is read from
    :data:`rig.analysis.lpm_null_table.NULL_SPREAD`, the draws of
    :func:`draw_null_spread` made once (``python scripts/null_spread_table.py``)
    and tested equal to them: each costs ~0.5-0.9 s, paid otherwise by every
    process that fits a band of a new size. Other arguments are drawn.

    Parameters
    ----------
    n_bins : int
        The band's size ``K``, bins (at least 16; drawn at :func:`spread_bins` of it by
        callers that want the cache to serve them).
    half_width, noise_half_width : int
        ``R`` and ``S`` of the estimate (:mod:`rig.analysis.lpm`), bins.
    drift : bool
        The ramp's DFT in the local model, as the estimate has it.
    seed : int
        Seed of the draws (the input's DFT and the noise).
    """
    if ((int(half_width), int(noise_half_width), bool(drift), int(seed))
            == (LPM_HALF_WIDTH, NOISE_HALF_WIDTH, True, 0) and int(n_bins) in NULL_SPREAD):
        return NULL_SPREAD[int(n_bins)]
    return draw_null_spread(n_bins, half_width, noise_half_width, drift, seed)


def draw_null_spread(n_bins: int = NULL_SPREAD_MAX_BINS, half_width: int = LPM_HALF_WIDTH,
                     noise_half_width: int = NOISE_HALF_WIDTH, drift: bool = True,
                     seed: int = 0) -> float:
    """:func:`null_spread` drawn, never read from the table (same arguments)."""
    rng = np.random.default_rng(seed)
    K = max(int(n_bins), 16)
    draws = max(8, -(-NULL_SPREAD_SIZE // K))
    bins = np.arange(1, K + 1)
    U = rng.standard_normal(K) + 1j * rng.standard_normal(K)
    idx, design, q = local_design(U, bins, 20 * K, int(half_width), bool(drift))
    Q, _ = np.linalg.qr(design)
    ratios = np.empty((draws, K))
    for d in range(draws):
        V = np.sqrt(0.5) * (rng.standard_normal(K) + 1j * rng.standard_normal(K))
        Vw = V[idx]
        res = Vw - np.einsum("kwp,kp->kw", Q, np.einsum("kwp,kw->kp", Q.conj(), Vw))
        noise = moving_mean(np.sum(np.abs(res) ** 2, axis=1) / q, int(noise_half_width))
        ratios[d] = np.abs(V) ** 2 / noise
    mu = float(ratios.mean())
    x = ratios - mu
    lags = min(2 * (int(half_width) + int(noise_half_width)) + 2, K - 1)
    total = float(np.mean(x * x))
    for lag in range(1, lags + 1):
        total += 2.0 * float(np.mean(x[:, :K - lag] * x[:, lag:])) * (K - lag) / K
    return total / mu ** 2

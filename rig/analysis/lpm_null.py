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

:func:`null_spread` measures that factor for the estimator's own windows:
for complex Gaussian noise put through the estimator (``NULL_SPREAD_DRAWS``
seeded draws of ``NULL_SPREAD_BINS`` bins), the variance per bin of the band
sum of the ratios ``r_k = |V_k|**2 / noise_hat_k``, from their covariances
over the lags the windows couple (``|l| <= 2 (R + S) + 2``),

    v = (c_0 + 2 sum_{l >= 1} c_l) / mean(r)**2,

relative to the value 1 of independent exponential ratios (chi-squared with
two real degrees of freedom a bin). A statistic on ``dof`` real residuals
is then chi-squared-like with ``dof / v`` effective degrees of freedom
(Satterthwaite 1946: the same mean, the measured variance). For the
default windows (R = 6, S = 32, a ramp in the local model) ``v`` is 0.744,
whose square root, 0.863, is the spread found on the independent records.

Examples
--------
>>> v = null_spread()
>>> 0.70 < v < 0.80
True
"""

from __future__ import annotations

import functools

import numpy as np

from rig.analysis.lpm import LPM_HALF_WIDTH, NOISE_HALF_WIDTH, local_design, moving_mean

__all__ = ["NULL_SPREAD_BINS", "NULL_SPREAD_DRAWS", "null_spread"]

#: Bins of each draw of :func:`null_spread` (many windows: the covariances are averages).
NULL_SPREAD_BINS = 4096
#: Draws of :func:`null_spread`; its value then varies by about 0.008 (1 %) from seed to seed.
NULL_SPREAD_DRAWS = 64


@functools.lru_cache(maxsize=8)
def null_spread(half_width: int = LPM_HALF_WIDTH, noise_half_width: int = NOISE_HALF_WIDTH,
                drift: bool = True, seed: int = 0) -> float:
    """The variance factor ``v`` of the module doc (dimensionless; seeded, so fixed).

    Parameters
    ----------
    half_width, noise_half_width : int
        ``R`` and ``S`` of the estimate (:mod:`rig.analysis.lpm`), bins.
    drift : bool
        The ramp's DFT in the local model, as the estimate has it.
    seed : int
        Seed of the draws (the input's DFT and the noise).
    """
    rng = np.random.default_rng(seed)
    K = NULL_SPREAD_BINS
    bins = np.arange(1, K + 1)
    U = rng.standard_normal(K) + 1j * rng.standard_normal(K)
    idx, design, q = local_design(U, bins, 20 * K, int(half_width), bool(drift))
    Q, _ = np.linalg.qr(design)
    ratios = np.empty((NULL_SPREAD_DRAWS, K))
    for d in range(NULL_SPREAD_DRAWS):
        V = np.sqrt(0.5) * (rng.standard_normal(K) + 1j * rng.standard_normal(K))
        Vw = V[idx]
        res = Vw - np.einsum("kwp,kp->kw", Q, np.einsum("kwp,kw->kp", Q.conj(), Vw))
        noise = moving_mean(np.sum(np.abs(res) ** 2, axis=1) / q, int(noise_half_width))
        ratios[d] = np.abs(V) ** 2 / noise
    mu = float(ratios.mean())
    x = ratios - mu
    lags = 2 * (int(half_width) + int(noise_half_width)) + 2
    c = [float(np.mean(x[:, :K - lag] * x[:, lag:])) for lag in range(lags + 1)]
    return (c[0] + 2.0 * sum(c[1:])) / mu ** 2

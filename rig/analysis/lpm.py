"""Frequency response, coherence and noise level by the local polynomial method.

A lab's stimulus train runs on past the end of its record and may have
started before it, so the record neither starts nor ends at rest. A DFT of
such a record is ``Y(k) = G(k) U(k) + T(k) + V(k)``: the transient ``T`` (the
responses cut at the record's edges) is a smooth function of frequency that
Welch's segments and a plain full-record ratio both mistake for the
response (leakage). The local polynomial method (LPM; Pintelon, Schoukens,
Vandersteen & Barbé 2010, *Mech. Syst. Signal Process.* 24:573-595) removes
it: around every bin k, over the ``2R + 1`` bins ``k + r``,

    Y(k + r) = (g0 + g1 r + g2 r**2) U(k + r) + (t0 + t1 r + t2 r**2) + d D(k + r) + V(k + r)

is fitted by complex least squares. ``g0`` is the response at bin k (H1-like:
unbiased by output noise), the residual gives the output noise variance with
``q = 2R + 1 - 7`` complex degrees of freedom, and the standard error of
``g0`` follows from the local design. Nothing assumes a silent tail, a
window or a periodic input.

``D(k) = z_k / (z_k - 1)``, ``z_k = exp(2j pi k / N)``, is the DFT of a
baseline ramp (a drift linear in time), exactly at every bin k != 0: the
free response of a pole at z = 1. It falls as 1/k, which a quadratic cannot
follow within a window near DC, so without it a drift lands in the noise
estimate there (several hundred times the noise at 0-1 Hz for a ramp of 3
force standard deviations over 64 s). Where ``D`` is a quadratic to
round-off within the window (far from DC) it adds nothing; the cubic ``r**3``
takes its place there, so that ``q`` is the same at every bin.
(``drift=False``: the design without it, ``q = 2R + 1 - 6``.)

:func:`local_polynomial_response` works on the DFTs (``rig identify`` builds
``U`` from its stimulus layout, :func:`rig.theory.sampled.stimulus_dft`);
:func:`estimate_frequency_response_lpm` on a force record and its stimulus
times. Both return :class:`rig.analysis.response.FrequencyResponse` with
``method = "local-polynomial"``.

Intervals
---------
The noise variance is averaged over ``2S + 1`` neighbouring bins (a smooth
noise spectrum), which gives it ``nu = 2 q (2S + 1) / (2R + 1)`` real degrees
of freedom (neighbouring windows share bins). For a circular complex error of
variance ``v`` on ``g0``, the relative gain error and the phase error (rad)
each have variance ``v / (2 |g0|**2)``; the 95 % intervals are
``|G| (1 +- t sd)`` and ``phase +- t sd`` with ``t`` Student's 97.5 % point
for ``nu`` degrees of freedom. (The Welch intervals of :mod:`rig.analysis.spectra`
use the normal point with 14 segment averages and the estimated coherence,
and ignore leakage: they cover 92-94 %.)
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from rig.analysis.dft import impulse_dft, undo_block_average
from rig.analysis.response import FrequencyResponse
from rig.errors import ParameterError, check_range

__all__ = ["LPM_DEGREE", "LPM_HALF_WIDTH", "NOISE_HALF_WIDTH", "NULL_PROFILE_HALF_WIDTH",
           "drift_dft",
           "estimate_frequency_response_lpm", "local_polynomial_response", "min_bins",
           "local_design", "moving_mean", "null_noise_ratio"]

#: Half-width of the local window, bins (13 bins: 0.2 Hz in a 64 s record).
LPM_HALF_WIDTH = 6
#: Polynomial degree of the local models of G and of the transient.
LPM_DEGREE = 2
#: Half-width of the noise-variance average, bins.
NOISE_HALF_WIDTH = 32
#: Half-width over which :func:`null_noise_ratio` smooths the noise spectrum it
#: draws from, bins (257 bins: 4 Hz in a 64 s record; its docstring says why).
NULL_PROFILE_HALF_WIDTH = 4 * NOISE_HALF_WIDTH
#: Below this relative part of D(k + r) outside the window's quadratics, D is
#: a quadratic to round-off there and the cubic takes its place (module doc).
DRIFT_MIN_PART = 1e-7


def min_bins(half_width: int = LPM_HALF_WIDTH) -> int:
    """Fewest bins a band needs for the local windows and their noise average.

    One window (``2R + 1`` bins) and two more window widths on either side
    (``2 * 2R``), so that the noise average is not all edge.

    Examples
    --------
    >>> min_bins()
    37
    """
    R = int(half_width)
    return 2 * R + 1 + 2 * 2 * R


def moving_mean(x: np.ndarray, half: int) -> np.ndarray:
    """Mean over the ``2 half + 1`` neighbours of each element (fewer at the ends).

    Examples
    --------
    >>> moving_mean(np.array([1.0, 2.0, 3.0, 4.0]), 1)
    array([1.5, 2. , 3. , 3.5])
    """
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(x.size)
    lo = np.clip(i - half, 0, x.size)
    hi = np.clip(i + half + 1, 0, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def drift_dft(bins: np.ndarray, n_samples: int) -> np.ndarray:
    """``z_k / (z_k - 1)``, ``z_k = exp(2j pi k / N)``, at DFT ``bins`` (k != 0).

    A ramp ``x[n] = n`` (n = 0 .. N-1) has the DFT ``sum_n n z_k**-n =
    -N z_k / (z_k - 1)`` exactly at every bin k != 0, so a baseline drift
    linear in time adds ``-N * slope * drift_dft`` (slope per sample) to a
    DFT. Real part 1/2 at every bin, imaginary part ``-cot(pi k / N) / 2``.

    Examples
    --------
    >>> N = 1000
    >>> k = np.arange(1, 6)
    >>> ramp = np.fft.fft(np.arange(N, dtype=float))[k]
    >>> bool(np.allclose(ramp, -N * drift_dft(k, N), rtol=1e-12))
    True
    """
    w = np.expm1(2j * np.pi * np.asarray(bins, dtype=float) / int(n_samples))
    return (1.0 + w) / w


def local_design(U: np.ndarray, bins: np.ndarray, n_samples: int | None, half_width: int,
                  drift: bool):
    """The windows' indices, their designs and the complex dof ``q`` (module doc)."""
    R = int(half_width)
    nwin = 2 * R + 1
    K = bins.size
    start = np.clip(np.arange(K) - R, 0, K - nwin)
    idx = start[:, None] + np.arange(nwin)[None, :]            # (K, nwin)
    r = (idx - np.arange(K)[:, None]) / R                      # local offset, scaled
    Uw = U[idx]
    poly = [np.ones_like(Uw) * r ** p for p in range(LPM_DEGREE + 1)]
    cols = [Uw * r ** p for p in range(LPM_DEGREE + 1)] + poly
    if drift:
        # D over each window, orthogonal to the window's quadratics; where
        # nothing is left (D a quadratic to round-off) the cubic instead
        Pq, _ = np.linalg.qr(np.stack(poly, axis=2))           # (K, nwin, 3)
        D = drift_dft(bins, n_samples)[idx]
        cub = np.ones_like(Uw) * r ** (LPM_DEGREE + 1)

        def outside(v):
            v = v - np.einsum("kwp,kp->kw", Pq, np.einsum("kwp,kw->kp", Pq.conj(), v))
            return v, np.linalg.norm(v, axis=1)

        Dp, nD = outside(D)
        Cp, nC = outside(cub)
        part = nD / np.maximum(np.linalg.norm(D, axis=1), 1e-300)
        use = (part > DRIFT_MIN_PART)[:, None]
        cols.append(np.where(use, Dp / np.maximum(nD, 1e-300)[:, None],
                             Cp / np.maximum(nC, 1e-300)[:, None]))
    Kmat = np.stack(cols, axis=2)                              # (K, nwin, npar)
    q = nwin - Kmat.shape[2]
    return idx, Kmat, q


def null_noise_ratio(U: np.ndarray, bins: np.ndarray, noise_var: np.ndarray, *,
                     n_samples: int, n_draws: int = 32, seed=0,
                     half_width: int = LPM_HALF_WIDTH, noise_half_width: int = NOISE_HALF_WIDTH,
                     drift: bool = True,
                     profile_half_width: int = NULL_PROFILE_HALF_WIDTH) -> np.ndarray:
    """Per bin, the mean of ``|V(k)|**2 / noise_var_hat(k)`` for noise alone (Monte Carlo).

    ``V(k)`` complex Gaussian with variance ``noise_var`` smoothed over
    ``2 * profile_half_width + 1`` bins (the noise spectrum's shape, N**2 for
    a force) is put through the local polynomial estimate of
    :func:`local_polynomial_response` (the same ``U`` and windows), and the
    ratio of each bin's power to its estimated noise averaged over
    ``n_draws`` seeded draws. Its mean over a band is the null mean of a
    lack-of-fit statistic measured against the estimate: not exactly 1, since
    the estimate is itself random (which raises the ratio, Jensen) and
    contains bin k's own power (which lowers it); for 13-bin windows and a
    65-bin average white noise gives 1.0095 (512 draws, 6400 bins).

    The spectrum is smoothed first because ``noise_var`` is in practice an
    estimate (the local polynomial's own, with ~60 real degrees of freedom
    per bin): drawn with that estimate's bin-to-bin wiggles, which sit at the
    estimator's own scale, the mean falls to 1.0063 for white noise whose true
    mean is 1.0095, and a lack-of-fit statistic of noise alone then reads 0.3 %
    high, a third of its spread (issue 21, section 3:
    ``scripts/bench_lof_independent.py``). Over 257 bins the estimate's
    wiggles are gone (1.0094) while a smooth noise spectrum keeps its shape;
    the ratio does not depend on the spectrum's scale.

    Each draw's ratio is corrected by two control variates whose means are
    known exactly, ``|V(k)|**2 / profile(k)`` (mean 1) and ``noise_var_hat(k) /
    E noise_var_hat(k)`` (mean 1; the expectation from the windows' residual
    projectors), ``ratio - first + second``: unbiased, and the band mean's
    spread per draw falls from 0.0099 to 0.0019 (white noise, 6400 bins), so
    32 draws fix the null mean to 3e-4 (plain draws: 1.7e-3, and the one fixed
    seed shared that error by every recording: 32 plain draws gave 1.0064
    where 512 give 1.0095).

    Returns
    -------
    numpy.ndarray
        Shape ``(K,)``, dimensionless.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> bins = np.arange(1, 2001)
    >>> U = rng.standard_normal(2000) + 1j * rng.standard_normal(2000)
    >>> m = null_noise_ratio(U, bins, np.ones(2000), n_samples=20000, seed=1)
    >>> 0.95 < float(m.mean()) < 1.05
    True
    """
    idx, Kmat, q = local_design(U, bins, n_samples, half_width, drift)
    Q, _ = np.linalg.qr(Kmat)
    rng = np.random.default_rng(seed)
    profile = np.asarray(noise_var, dtype=float)
    if int(profile_half_width) > 0:
        profile = moving_mean(profile, int(profile_half_width))
    profile = np.maximum(profile, 1e-300)
    sd = np.sqrt(profile / 2.0)
    # control variates (module doc of the function): E|V|**2 / profile = 1 and
    # E nv / nv_mean = 1 exactly, nv_mean = the moving mean of (1/q) sum_w (1 - |Q_w|**2) profile_w
    leverage = 1.0 - np.sum(np.abs(Q) ** 2, axis=2)
    nv_mean = np.maximum(moving_mean(np.sum(leverage * profile[idx], axis=1) / q,
                                     int(noise_half_width)), 1e-300)
    acc = np.zeros(bins.size)
    for _ in range(int(n_draws)):
        V = sd * (rng.standard_normal(bins.size) + 1j * rng.standard_normal(bins.size))
        Vw = V[idx]
        res = Vw - np.einsum("kwp,kp->kw", Q, np.einsum("kwp,kw->kp", Q.conj(), Vw))
        nv = moving_mean(np.sum(np.abs(res) ** 2, axis=1) / q, int(noise_half_width))
        power = np.abs(V) ** 2
        acc += power / np.maximum(nv, 1e-300) - power / profile + nv / nv_mean
    return acc / int(n_draws)


def local_polynomial_response(Y: np.ndarray, U: np.ndarray, bins: np.ndarray, *,
                              interval_s: float, record_s: float,
                              half_width: int = LPM_HALF_WIDTH,
                              noise_half_width: int = NOISE_HALF_WIDTH,
                              drift: bool = True) -> FrequencyResponse:
    """LPM estimate of the response at every bin of a contiguous band (see module doc).

    Parameters
    ----------
    Y : numpy.ndarray
        DFT (sum) of the output at ``bins`` (N for a force).
    U : numpy.ndarray
        DFT of the stimuli at ``bins``, ``sum_i exp(-2j pi f_k tau_i)``, impulses.
    bins : numpy.ndarray of int
        Contiguous DFT bins, at least ``2 * half_width + 1`` of them.
    interval_s : float
        Sample interval, s (scales the DFT ratio to N*s per impulse).
    record_s : float
        Record length, s.
    half_width, noise_half_width : int
        ``R`` and ``S`` of the module doc, bins.
    drift : bool
        Include the ramp's DFT in the local model of the transient (module
        doc); the record's ``N`` is ``round(record_s / interval_s)``.

    Returns
    -------
    FrequencyResponse
        ``method = "local-polynomial"``, with ``bins``, ``H_var``,
        ``noise_var`` and ``dof``.

    Raises
    ------
    ParameterError
        For a band too narrow for the local window.

    Examples
    --------
    A pure gain of 0.5 N*s per impulse on a random train (no noise, no
    transient) comes back exactly:

    >>> rng = np.random.default_rng(0)
    >>> bins = np.arange(1, 101)
    >>> U = rng.standard_normal(100) + 1j * rng.standard_normal(100)
    >>> fr = local_polynomial_response(500.0 * U, U, bins, interval_s=1e-3, record_s=10.0)
    >>> bool(np.allclose(fr.H, 0.5)), fr.method
    (True, 'local-polynomial')
    """
    R = int(half_width)
    nwin = 2 * R + 1
    npar = 2 * (LPM_DEGREE + 1) + bool(drift)
    K = bins.size
    if K < nwin or nwin <= npar:
        raise ParameterError(f"the frequency band has {K} bins; the local polynomial method "
                             f"needs at least {nwin} (a longer record or a wider band)")
    n_samples = int(round(float(record_s) / float(interval_s)))
    idx, Kmat, q = local_design(U, bins, n_samples, R, drift)
    Uw, Yw = U[idx], Y[idx]
    Q, Rr = np.linalg.qr(Kmat)
    proj = np.einsum("kwp,kw->kp", Q.conj(), Yw)
    theta = np.linalg.solve(Rr, proj[..., None])[..., 0]
    res = Yw - np.einsum("kwp,kp->kw", Q, proj)               # stable: from Q, not theta
    local_var = np.sum(np.abs(res) ** 2, axis=1) / q
    noise_var = moving_mean(local_var, int(noise_half_width))
    Rinv = np.linalg.inv(Rr)
    var_factor = np.sum(np.abs(Rinv[:, 0, :]) ** 2, axis=1)    # [(K^H K)^-1]_00
    g0 = theta[:, 0]
    H = interval_s * g0
    H_var = interval_s ** 2 * noise_var * var_factor
    s_uu = np.mean(np.abs(Uw) ** 2, axis=1)
    sig = np.abs(g0) ** 2 * s_uu
    coherence = np.where(sig + noise_var > 0, sig / (sig + noise_var), 0.0)
    dof = 2.0 * q * (2 * noise_half_width + 1) / nwin
    t = float(stats.t.ppf(0.975, dof))
    with np.errstate(divide="ignore", invalid="ignore"):
        sd = np.sqrt(H_var / 2.0) / np.abs(H)
    sd = np.nan_to_num(sd, nan=np.inf, posinf=np.inf)
    gain = np.abs(H)
    return FrequencyResponse(
        frequency_hz=bins / record_s, H=H, coherence=coherence, n_averages=float(dof) / 2.0,
        gain_ci_low=np.clip(gain * (1.0 - t * sd), 0.0, None),
        gain_ci_high=gain * (1.0 + t * sd), phase_ci_deg=np.degrees(np.minimum(t * sd, math.pi)),
        n_segments=1, segment_s=float(record_s), fs_hz=1.0 / float(interval_s),
        method="local-polynomial", bins=bins, H_var=H_var, noise_var=noise_var,
        dof=float(dof))


def estimate_frequency_response_lpm(stimulus_times_s, y, fs: float, *, average_steps: int = 1,
                                    step_s: float | None = None,
                                    f_max_hz: float = 100.0) -> FrequencyResponse:
    """The local polynomial estimate from a record and its stimulus times.

    ``U`` is the Fourier transform of the stimulus train itself,
    ``sum_i exp(-2j pi f t_i)`` (stimuli before the record's start or after
    its end may be left out: what they leave in the record is transient),
    and ``Y`` the DFT of ``y`` less its mean; for block-averaged samples
    (``average_steps`` > 1) ``Y`` is divided by the boxcar's response, gain
    and delay, as in :func:`rig.analysis.spectra.estimate_frequency_response_full_record`.

    Parameters
    ----------
    stimulus_times_s : array_like
        Stimulus times from the first sample, s (repeats count twice).
    y : array_like
        Output sampled at ``fs`` (N), 1-D.
    fs : float
        Sampling rate, Hz (> 0).
    average_steps : int
        Steps averaged into each sample (1: point samples).
    step_s : float, optional
        The step, s (needed when ``average_steps`` > 1).
    f_max_hz : float
        Highest frequency estimated, Hz (below ``fs / 2``).

    Returns
    -------
    FrequencyResponse
        ``method = "local-polynomial"``, at the DFT bins ``k / T`` up to
        ``f_max_hz``.

    Raises
    ------
    ParameterError
        For no stimuli, a non-finite record, or a record too short for the
        band (fewer than :func:`min_bins` bins up to ``f_max_hz``).

    Examples
    --------
    A pure gain of 0.5 N*s per impulse: each stimulus adds 0.5/dt to its sample.

    >>> rng = np.random.default_rng(1)
    >>> fs = 1000.0
    >>> n = rng.poisson(20 / fs, 20_000)
    >>> t = np.repeat(np.arange(n.size), n) / fs
    >>> fr = estimate_frequency_response_lpm(t, 0.5 * fs * n, fs, f_max_hz=50.0)
    >>> bool(np.allclose(fr.H, 0.5, rtol=1e-9))
    True
    """
    fs = check_range("fs", fs, "Hz")
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or not np.all(np.isfinite(y)):
        raise ParameterError("y must be a 1-D record of finite samples")
    t = np.asarray(stimulus_times_s, dtype=float).ravel()
    if t.size == 0:
        raise ParameterError("stimulus_times_s is empty (no stimulus); allowed: a train with "
                             "at least one stimulus")
    N = y.size
    T = N / fs
    k_hi = min(int(min(f_max_hz, fs / 2.0) * T), (N - 1) // 2)
    need = min_bins()
    if k_hi < need:
        raise ParameterError(f"the record is too short ({T:g} s at {fs:g} Hz) for a local "
                             f"polynomial estimate up to f_max_hz = {f_max_hz:g} Hz; allowed: "
                             f"at least {need / min(f_max_hz, fs / 2.0):g} s")
    bins = np.arange(1, k_hi + 1)
    f = bins / T
    Y = np.fft.rfft(y - y.mean())[bins]
    Y = undo_block_average(Y, f, average_steps, step_s)
    U = impulse_dft(t, f)
    return local_polynomial_response(Y, U, bins, interval_s=1.0 / fs, record_s=T)

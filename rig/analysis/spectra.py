"""Frequency responses from a stimulus train and a force record.

The paper (Bawa, Mannard & Stein 1976) drives the muscle with a random,
Poisson-like stimulus train and estimates the frequency response from the
train and the transducer force; its Eq. (8) is the elastic-load transfer
function that :mod:`rig.analysis.fitting` fits to the estimate made here.
Welch's H1 and the full-record H1 live here; the local polynomial method in
:mod:`rig.analysis.lpm`; all three return
:class:`rig.analysis.response.FrequencyResponse`.

Conventions
-----------
* The input ``u`` is the stimulus rate, impulses/s: counts per sample
  divided by the sample interval (:func:`stimulus_rate_signal`). A unit
  impulse in one sample of length ``dt`` is ``1/dt`` impulses/s, so its
  time integral is one impulse.
* With ``u`` in impulses/s and the output ``y`` in N, ``H`` is in
  N*s per impulse: the Fourier transform of the force response to one
  impulse (the paper's "g-sec/impulse", Eq. 7).
* Spectra are one-sided densities from :func:`scipy.signal.csd` and
  :func:`scipy.signal.welch` with identical segmentation, so every scale
  factor cancels in ``H`` and in the coherence.

Decimation (:mod:`rig.analysis.decimation`, importable from here too):
both signals are reduced from the simulation's 50 kHz to about 1 kHz by the
same block means, which leave ``H`` unbiased below the new Nyquist frequency
but for one effect of a white input (:func:`block_average_bias`).
"""

from __future__ import annotations

import math
from typing import Union

import numpy as np
from scipy import signal

from rig.analysis.decimation import antialias_decimate, block_average, block_average_bias
from rig.analysis.dft import impulse_dft, undo_block_average
from rig.analysis.response import FrequencyResponse
from rig.errors import ParameterError, check_range

__all__ = [
    "FrequencyResponse",
    "antialias_decimate",
    "block_average",
    "block_average_bias",
    "effective_number_of_averages",
    "estimate_frequency_response",
    "estimate_frequency_response_full_record",
    "stimulus_rate_signal",
]

#: Two-sided 95 % point of the standard normal distribution.
Z95 = 1.959963984540054


def stimulus_rate_signal(counts: np.ndarray, dt: float) -> np.ndarray:
    """Stimulus counts per simulation step -> stimulus rate, impulses/s.

    Parameters
    ----------
    counts : array_like of int
        Number of impulses delivered in each step (>= 0).
    dt : float
        Step length, s (> 0).

    Returns
    -------
    numpy.ndarray
        ``counts / dt``, impulses/s; its time integral counts the impulses.

    Raises
    ------
    ParameterError
        If ``dt`` is not positive or ``counts`` is negative or not integral.

    Examples
    --------
    >>> stimulus_rate_signal([0, 1, 0, 2], 1e-3)
    array([   0., 1000.,    0., 2000.])
    """
    dt = check_range("dt", dt, "s")
    c = np.asarray(counts)
    if c.dtype.kind not in "iub":
        cf = np.asarray(c, dtype=float)
        if not np.all(np.isfinite(cf)) or np.any(cf != np.round(cf)):
            raise ParameterError(
                "counts must be whole numbers of impulses per step; allowed: integers >= 0 "
                "impulses")
        c = cf
    if np.any(c < 0):
        raise ParameterError(
            f"counts has a negative entry ({c.min()} impulses); allowed: integers >= 0 impulses")
    return np.asarray(c, dtype=float) / dt


def effective_number_of_averages(n_segments: int, window: np.ndarray, step: int) -> float:
    """Number of independent averages equivalent to overlapped segments.

    Welch (1967), Eq. (21)-(22): for a white Gaussian signal the variance of
    the averaged periodogram is ``var/(K * (1 + 2 sum_j (1 - j/K) c_j**2))``
    of a single periodogram, ``K`` the number of segments and

    ``c_j = sum_n w[n] w[n + j*step] / sum_n w[n]**2``

    the overlap correlation of the window at a shift of ``j`` steps. For a
    Hann window at 50 % overlap only ``c_1 = 1/6 = 0.167`` is non-zero (the
    number tabulated by Harris 1978, Table 1), so
    ``n_d = K / (1 + (K - 1)/(18 K)) ~= 0.947 K``.

    Parameters
    ----------
    n_segments : int
        Number of segments averaged, K (>= 1).
    window : numpy.ndarray
        The window samples, one segment long.
    step : int
        Samples between segment starts (``nperseg - noverlap``).

    Returns
    -------
    float
        The equivalent number of independent averages ``n_d``.
    """
    w = np.asarray(window, dtype=float)
    k = int(n_segments)
    w2 = float(np.dot(w, w))
    total = 1.0
    j = 1
    while j < k and j * step < w.size:
        c = float(np.dot(w[: w.size - j * step], w[j * step:])) / w2
        total += 2.0 * (1.0 - j / k) * c * c
        j += 1
    return k / total


def _as_signal(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ParameterError(
            f"{name} must be a 1-D signal; got shape {a.shape}; allowed: 1-D array")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} has non-finite samples; allowed: finite values")
    return a


def estimate_frequency_response(
    u: np.ndarray,
    y: np.ndarray,
    fs: float,
    *,
    segment_s: float = 8.0,
    overlap: float = 0.5,
    window: Union[str, tuple] = "hann",
    detrend: Union[str, bool] = "constant",
) -> FrequencyResponse:
    """H1 estimate of the frequency response from input ``u`` to output ``y``.

    ``H1(f) = S_uy(f) / S_uu(f)``: the averaged cross-spectrum over the
    averaged input auto-spectrum (Welch's method, the same segments for
    both), and the coherence ``|S_uy|**2 / (S_uu * S_yy)``. H1 is unbiased
    by noise on the output; noise on the input biases it low.

    Parameters
    ----------
    u : array_like
        Stimulus rate, impulses/s (:func:`stimulus_rate_signal`), 1-D.
    y : array_like
        Output (e.g. transducer force, N), 1-D, same length as ``u``.
    fs : float
        Sampling rate of both signals, Hz (> 0).
    segment_s : float, optional
        Segment length, s (> 0); frequency resolution ``1/segment_s`` Hz.
        The signals must hold at least two segments.
    overlap : float, optional
        Fraction of a segment shared by consecutive segments, [0, 1).
    window : str or tuple, optional
        Window, as for :func:`scipy.signal.get_window`.
    detrend : str or False, optional
        Per-segment detrend, as for :func:`scipy.signal.welch`.

    Returns
    -------
    FrequencyResponse
        ``H`` in units of ``y`` * s per impulse, at positive frequencies
        ``k/segment_s`` Hz up to ``fs/2``.

    Raises
    ------
    ParameterError
        For signals of different lengths, shorter than two segments,
        non-finite or constant; ``fs``, ``segment_s`` or ``overlap`` out of
        range.

    Notes
    -----
    Confidence intervals follow the random-error formulas for H1 of
    Bendat & Piersol, *Random Data*, 4th ed. (2010), Sec. 9.2 (Table 9.6),
    which assume Gaussian data, ``n_d`` independent averages and a small
    error (below about 0.2):

    ``eps = sqrt(1 - coh) / (sqrt(coh) * sqrt(2 n_d))``

    is the normalized random error of ``|H1|`` and, approximately, the
    standard deviation of its phase in radians. The 95 % intervals are
    ``|H1| * (1 +- 1.96 eps)`` (lower end clipped at 0) and
    ``phase +- 1.96 eps`` rad. The estimated coherence is used in place of
    the true one. ``n_d`` corrects the number of overlapped segments with
    Welch's (1967) formula (:func:`effective_number_of_averages`; 0.947 per
    segment for Hann at 50 % overlap).

    The finite segment adds a bias (leakage). For a white input the
    expected estimate is the Fourier transform of ``h(tau) * rho(tau)``,
    ``h`` the impulse response and ``rho`` the normalized autocorrelation of
    the window; for Hann ``rho ~= 1 - (2 pi**2/3) (tau/T)**2``, so
    ``E[H1] ~= H + (2 pi**2 / (3 T**2)) d2H/domega2`` (omega in rad/s).
    For rates of 13 and 35 1/s and T = 8 s this is -0.18 % at low
    frequency, falling as ``1/T**2``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> fs = 1000.0
    >>> u = stimulus_rate_signal(rng.poisson(20 / fs, 60_000), 1 / fs)
    >>> y = 0.5 * u                     # a pure gain of 0.5 unit*s/impulse
    >>> fr = estimate_frequency_response(u, y, fs)
    >>> bool(np.allclose(fr.gain, 0.5))
    True
    """
    fs = check_range("fs", fs, "Hz")
    u = _as_signal("u", u)
    y = _as_signal("y", y)
    if u.size != y.size:
        raise ParameterError(
            f"u and y have different lengths ({u.size} and {y.size} samples); "
            "allowed: equal lengths")
    segment_s = check_range("segment_s", segment_s, "s")
    ov = float(overlap)
    if not (0.0 <= ov < 1.0):
        raise ParameterError(
            f"overlap = {overlap!r} (fraction of a segment) is out of range; allowed: 0 <= "
            "overlap < 1")
    nperseg = int(round(segment_s * fs))
    if nperseg < 8:
        raise ParameterError(
            f"segment_s = {segment_s:g} s is only {nperseg} samples at fs = {fs:g} Hz; "
            f"allowed: segment_s >= {8 / fs:g} s (8 samples)")
    noverlap = int(round(ov * nperseg))
    noverlap = min(noverlap, nperseg - 1)
    step = nperseg - noverlap
    if u.size < nperseg + step:
        raise ParameterError(
            f"segment_s = {segment_s:g} s leaves fewer than 2 segments in {u.size} samples "
            f"({u.size / fs:g} s at fs = {fs:g} Hz, overlap {ov:g}); allowed: segment_s <= "
            f"{u.size / fs / (2 - ov):g} s, or a longer record")
    if np.ptp(u) == 0.0:
        raise ParameterError("u is constant (no stimulus); allowed: a varying stimulus train")
    try:
        win = signal.get_window(window, nperseg)
    except (ValueError, TypeError) as exc:
        raise ParameterError(
            f"window = {window!r} is not a window scipy.signal.get_window knows: {exc}") from None

    kw = dict(fs=fs, window=win, nperseg=nperseg, noverlap=noverlap, detrend=detrend,
              scaling="density")
    f, s_uy = signal.csd(u, y, **kw)        # conj(U) * Y: the u -> y direction
    _, s_uu = signal.welch(u, **kw)
    _, s_yy = signal.welch(y, **kw)
    keep = f > 0.0
    f, s_uy, s_uu, s_yy = f[keep], s_uy[keep], s_uu[keep], s_yy[keep]

    n_seg = 1 + (u.size - nperseg) // step
    n_d = effective_number_of_averages(n_seg, win, step)
    return _response(f, s_uy, s_uu, s_yy, n_d, n_segments=int(n_seg), segment_s=nperseg / fs,
                     fs=fs, method="welch")


def _response(f, s_uy, s_uu, s_yy, n_d, *, n_segments, segment_s, fs,
              method) -> FrequencyResponse:
    """H1, coherence and 95 % intervals from averaged spectra (see the estimators)."""
    H = s_uy / s_uu
    with np.errstate(invalid="ignore", divide="ignore"):
        coh = np.abs(s_uy) ** 2 / (s_uu * s_yy)
    coh = np.clip(np.nan_to_num(coh, nan=0.0), 0.0, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        eps = np.sqrt(1.0 - coh) / (np.sqrt(coh) * math.sqrt(2.0 * n_d))
    gain = np.abs(H)
    gain_lo = np.clip(gain * (1.0 - Z95 * eps), 0.0, None)
    gain_hi = gain * (1.0 + Z95 * eps)
    phase_ci = np.degrees(np.minimum(Z95 * eps, np.pi))
    return FrequencyResponse(
        frequency_hz=f, H=H, coherence=coh, n_averages=float(n_d),
        gain_ci_low=gain_lo, gain_ci_high=gain_hi, phase_ci_deg=phase_ci,
        n_segments=n_segments, segment_s=segment_s, fs_hz=fs, method=method)


def estimate_frequency_response_full_record(stimulus_times_s, y, fs: float, *,
                                            average_steps: int = 1, step_s: float | None = None,
                                            bins_per_band: int = 8,
                                            f_max_hz: float = 200.0) -> FrequencyResponse:
    """H1 from one full-record Fourier transform, averaged over bands of bins.

    The record is one rectangular "segment"; the averaging that Welch's
    method does over segments is done over ``bins_per_band`` adjacent DFT
    bins instead (Daniell smoothing; Bendat & Piersol, Random Data, Sec.
    11.5.4): ``S_uy = mean(conj(U) Y)``, ``S_uu = mean(|U|**2)``,
    ``S_yy = mean(|Y|**2)`` over each band and ``H1 = S_uy/S_uu``. Bands do
    not overlap; for a white input they are independent estimates with
    ``n_d = bins_per_band`` averages (same interval formulas as
    :func:`estimate_frequency_response`).

    Why. A Welch segment sees only part of the responses that straddle its
    edges; for a noise-free simulation that leakage is the only error left
    (~1 % per bin in a 64 s record). When the record starts at rest and ends
    after every response has died out (a silent tail after the train), ``y``
    is the complete convolution of the train with the impulse response, so
    ``Y = H U`` holds exactly at every DFT bin: no leakage at all.

    Three details keep it exact:

    * ``U`` is the Fourier transform of the stimulus train itself,
      ``U(f) = sum_i exp(-2j pi f t_i)`` (impulses), evaluated at the bins,
      not the DFT of a decimated rate signal: a Poisson train is white, and
      decimating it folds its content above the new Nyquist frequency onto
      the band as input noise.
    * ``y`` may be block-averaged (``average_steps`` > 1, as
      :func:`block_average`): its transform is divided by the boxcar's
      response ``b(f) = mean_j exp(2j pi f j step_s)``, gain and delay; the
      aliases of a low-pass force are negligible.
    * Each band's estimate is placed at the input-power-weighted mean
      frequency of its bins, ``sum |U|**2 f / sum |U|**2``, where the
      first-order bias of a band average (H varying across the band) is
      zero; what is left is second order in the band width.

    Parameters
    ----------
    stimulus_times_s : array_like
        Stimulus times, s (repeats allowed: two stimuli at one time count twice).
    y : array_like
        Output sampled at ``fs`` from t = 0 (N), 1-D.
    fs : float
        Sampling rate of ``y``, Hz (> 0).
    average_steps : int
        Steps averaged into each sample of ``y`` (1: point samples).
    step_s : float, optional
        Simulation step, s (needed when ``average_steps`` > 1).
    bins_per_band : int
        Adjacent DFT bins averaged per estimate (>= 1).
    f_max_hz : float
        Highest frequency estimated, Hz.

    Returns
    -------
    FrequencyResponse
        ``H`` in units of ``y`` * s per impulse (N*s/impulse), at the
        weighted band centres; ``segment_s`` is the record length.
    """
    fs = check_range("fs", fs, "Hz")
    y = _as_signal("y", y)
    t = np.asarray(stimulus_times_s, dtype=float).ravel()
    if t.size == 0:
        raise ParameterError("stimulus_times_s is empty (no stimulus); allowed: a train with "
                             "at least one stimulus")
    if isinstance(bins_per_band, bool) or int(bins_per_band) != bins_per_band \
            or bins_per_band < 1:
        raise ParameterError(f"bins_per_band = {bins_per_band!r} is out of range; allowed: "
                             "an integer >= 1")
    nb = int(bins_per_band)
    T = y.size / fs
    k_max = int(min(f_max_hz, fs / 2.0) * T)
    m = k_max // nb
    if m < 1:
        raise ParameterError(f"bins_per_band = {nb} exceeds the {k_max} frequency bins of the "
                             "record; allowed: a smaller band or a longer record")
    k = np.arange(1, m * nb + 1)
    f = k / T
    Y = np.fft.rfft(y)[1:m * nb + 1] / fs            # continuous transform, N*s
    Y = undo_block_average(Y, f, average_steps, step_s)
    U = impulse_dft(t, f)

    def band_mean(x):
        return x.reshape(m, nb).mean(axis=1)

    s_uu = band_mean(np.abs(U) ** 2)
    f_band = band_mean(np.abs(U) ** 2 * f) / s_uu
    return _response(f_band, band_mean(np.conj(U) * Y), s_uu, band_mean(np.abs(Y) ** 2),
                     float(nb), n_segments=1, segment_s=T, fs=fs, method="full-record")

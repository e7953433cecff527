"""Line spectra of a periodic experiment, for the best linear approximation (rig.analysis.bla).

A periodic Poisson design (rig.model.periodic) in its steady state has no
leakage: over one period T the DFT lines k/T of the output are exactly the
system's response to the train's lines, up to the aliasing of the block mean
(:func:`aliasing_floor`). Here: the train's spectrum ``U_m(k) = sum_i exp(-2j
pi f_k t_i)`` (impulses, one period of realisation m), the output's ``Y_mp(k)``
over each measured period (N*s: DFT/fs, the block mean's boxcar divided out,
as rig.analysis.spectra.estimate_frequency_response_full_record does), from
one record with its layout (:func:`periodic_spectra`) or from one record per
realisation (:func:`spectra_from_records`, a lab's files).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.analysis.dft import boxcar_response, impulse_dft
from rig.errors import ParameterError

__all__ = ["PeriodicSpectra", "aliasing_floor", "period_times_from_record",
           "periodic_spectra", "roundoff_floor", "spectra_from_records"]

#: Two stimulus trains are the same period's if their times agree to this
#: fraction of the sample interval.
PERIOD_TOLERANCE = 1e-6
#: Roundings per force sample behind the output's round-off floor: the
#: engine's state and force (a few ulps each step; :func:`roundoff_floor`).
SAMPLE_ROUNDINGS = 4
#: Roundings per stimulus behind the input's phase error: 2 pi, f_k = k/T,
#: their product with t_i, and t_i itself as a difference of record times.
PHASE_ROUNDINGS = 4


@dataclass(frozen=True, eq=False)
class PeriodicSpectra:
    """Line spectra of a periodic experiment.

    Attributes
    ----------
    frequency_hz : numpy.ndarray
        Lines k/T, Hz, k = 1 .. K, shape (K,).
    U : numpy.ndarray
        Input spectrum per realisation, impulses, shape (M, K).
    Y : numpy.ndarray
        Output spectrum per realisation and measured period, N*s, shape (M, P, K).
    period_s : float
        T, s.
    roundoff_out_var, roundoff_in_var : numpy.ndarray, optional
        The float64 round-off floor (:func:`roundoff_floor`): the output
        spectrum's, N^2 s^2 per line, shape (K,), and the input spectrum's
        phase error per realisation, impulses^2 per line, shape (M, K). None
        (no floor) for spectra built by hand.
    """

    frequency_hz: np.ndarray
    U: np.ndarray
    Y: np.ndarray
    period_s: float
    roundoff_out_var: np.ndarray | None = None
    roundoff_in_var: np.ndarray | None = None


def period_times_from_record(stimulus_times_s, layout, fs: float) -> list[np.ndarray]:
    """Per realisation, the stimulus times within a period, checked to repeat.

    Parameters
    ----------
    stimulus_times_s : array_like
        Every stimulus of the record, s from its first sample.
    layout : rig.model.periodic.PeriodicLayout
        Where the realisations and periods are.
    fs : float
        Sampling rate, Hz.

    Raises
    ------
    ParameterError
        If a measured period's stimuli differ from the realisation's first
        measured period (the record is not periodic).
    """
    t = np.sort(np.asarray(stimulus_times_s, dtype=float).ravel())
    out = []
    tol = PERIOD_TOLERANCE / fs
    for m in range(layout.realisations):
        ref = None
        for p in range(layout.transient_periods, layout.periods_per_realisation):
            s = layout.segment(m, p)
            t0, t1 = s.start / fs, s.stop / fs
            rel = t[(t >= t0 - tol) & (t < t1 - tol)] - t0
            if ref is None:
                ref = rel
            elif rel.size != ref.size or (rel.size and np.max(np.abs(rel - ref)) > 1e3 * tol):
                raise ParameterError(
                    f"realisation {m + 1}, period {p - layout.transient_periods + 1}: its "
                    f"stimuli differ from the realisation's first period ({rel.size} vs "
                    f"{ref.size} stimuli); allowed: the same train repeated in every period")
        out.append(np.clip(ref, 0.0, None))
    return out


def periodic_spectra(y, layout, period_times_s, fs: float, *, average_steps: int = 1,
                     step_s: float | None = None, f_max_hz: float = 200.0) -> PeriodicSpectra:
    """Input and output line spectra of every measured period.

    Parameters
    ----------
    y : array_like
        Output over the whole record (N), sampled at ``fs`` from t = 0.
    layout : rig.model.periodic.PeriodicLayout
        The design's layout (``y`` has ``layout.n_samples`` samples).
    period_times_s : sequence of array_like
        Per realisation, its stimulus times within one period, s
        (:func:`period_times_from_record`, or the design's own).
    fs : float
        Sampling rate, Hz.
    average_steps, step_s : int, float
        Block mean of the samples (rig recordings): steps per sample and the
        step, s; the boxcar is divided out.
    f_max_hz : float
        Highest line kept, Hz.

    Returns
    -------
    PeriodicSpectra
    """
    if layout.periods < 2 or layout.realisations < 2:
        raise ParameterError(
            f"periods = {layout.periods}, realisations = {layout.realisations}; allowed: "
            "periods >= 2 (noise from their spread) and realisations >= 2 (distortion)")
    seg = layout.split(y)                             # (M, P, N)
    n = layout.samples_per_period
    T = n / fs
    K = int(min(f_max_hz, fs / 2.0 * (1 - 1e-12)) * T)
    if K < 1:
        raise ParameterError(f"the period {T:g} s holds no line below {f_max_hz:g} Hz")
    f = np.arange(1, K + 1) / T
    Y = np.fft.rfft(seg, axis=-1)[..., 1:K + 1] / fs
    Y = Y / boxcar_response(f, average_steps, step_s)
    if len(period_times_s) != layout.realisations:
        raise ParameterError(f"{len(period_times_s)} period trains for "
                             f"{layout.realisations} realisations")
    U = np.stack([impulse_dft(tm, f) for tm in period_times_s])
    if np.any(np.all(np.abs(U) == 0.0, axis=1)):
        raise ParameterError("a realisation has no stimulus; allowed: trains with stimuli")
    out_var, in_var = roundoff_floor(y, n, f, period_times_s, fs,
                                     record_s=layout.n_samples / fs,
                                     boxcar=boxcar_response(f, average_steps, step_s))
    return PeriodicSpectra(frequency_hz=f, U=U, Y=Y, period_s=T, roundoff_out_var=out_var,
                           roundoff_in_var=in_var)


def roundoff_floor(y, samples_per_period: int, frequency_hz, period_times_s, fs: float, *,
                   record_s: float, boxcar=1.0) -> tuple[np.ndarray, np.ndarray]:
    """The float64 round-off of the line spectra: a floor below which nothing is distortion.

    A noise-free linear run still scatters between realisations at round-off
    level, and without noise or aliasing nothing else is there to compare it
    with. Two sources, bounded with ``eps`` = float64's machine epsilon:

    * the output: each force sample carries ``SAMPLE_ROUNDINGS`` ulps of the
      signal's scale ``S = max|y|`` (the engine's state and force), and the
      FFT of n samples adds about ``log2(n)`` more (relative to ``S sqrt(n)``);
      taken as independent per sample, a line ``sum_j e_j exp(..)/fs`` has
      variance ``n (c eps S)^2 / fs^2``, ``c = SAMPLE_ROUNDINGS + log2(n)``,
      divided by the block mean's ``|boxcar|^2`` as the spectrum is;
    * the input: ``exp(-2j pi f_k t_i)`` is evaluated at a phase whose
      rounding error is ``PHASE_ROUNDINGS eps 2 pi f_k (t_i + record_s)`` (the
      product's roundings, and t_i carried as a difference of times up to
      the record's length); independent per stimulus, ``U_m(k)`` is off by
      the root of their sum of squares. At 200 Hz in a 48 s record that is
      ~1e-11 of a line: the output's error is ``|G|^2`` times it.

    Parameters
    ----------
    y : array_like
        The output, N.
    samples_per_period : int
        n, samples per period.
    frequency_hz : numpy.ndarray
        Lines, Hz, shape (K,).
    period_times_s : sequence of array_like
        Per realisation, its stimulus times within one period, s.
    fs : float
        Sampling rate, Hz.
    record_s : float
        Length of the record the times were taken from, s.
    boxcar : array_like
        The block mean's response at each line (divided out of Y).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Output floor, N^2 s^2 per line, shape (K,); input floor per
        realisation, impulses^2 per line, shape (M, K).

    Examples
    --------
    Unit samples, 1000 per period at 1 kHz: ``c = 4 + log2(1000)``:

    >>> o, i = roundoff_floor(np.ones(4000), 1000, np.array([1.0]), [np.array([0.5])], 1e3,
    ...                       record_s=4.0)
    >>> c = 4 + np.log2(1000)
    >>> bool(np.isclose(o[0], 1000 * (c * np.finfo(float).eps) ** 2 / 1e6))
    True
    """
    eps = float(np.finfo(float).eps)
    f = np.asarray(frequency_hz, dtype=float)
    n = int(samples_per_period)
    yv = np.asarray(y, dtype=float)
    scale = float(np.max(np.abs(yv))) if yv.size else 0.0
    c = SAMPLE_ROUNDINGS + math.log2(max(n, 2))
    out_var = n * (c * eps * scale) ** 2 / fs ** 2 / np.abs(np.asarray(boxcar)) ** 2
    out_var = np.broadcast_to(out_var, f.shape).astype(float)
    in_var = np.stack([
        ((PHASE_ROUNDINGS * eps * 2.0 * np.pi * f[:, None]
          * (np.abs(np.asarray(tm, dtype=float))[None, :] + record_s)) ** 2).sum(axis=1)
        for tm in period_times_s])
    return out_var, in_var


def spectra_from_records(records, fs: float, period_s: float, periods: int, *,
                         average_steps: int = 1, step_s: float | None = None,
                         f_max_hz: float = 200.0) -> PeriodicSpectra:
    """Line spectra of realisations stored one per record (a lab's files).

    Parameters
    ----------
    records : sequence of (array_like, array_like)
        Per realisation, its output (N, sampled at ``fs`` from its first
        sample) and its stimulus times (s from that sample): one leading
        transient period, then ``periods`` periods of one train. Samples after
        the last period are left out.
    fs : float
        Sampling rate, Hz.
    period_s : float
        T, s (a whole number of samples).
    periods : int
        P, measured periods per record (>= 2).
    average_steps, step_s, f_max_hz
        As for :func:`periodic_spectra`.

    Raises
    ------
    ParameterError
        For fewer than two records, a record too short for its periods, a
        period off the sample grid, or a train that does not repeat.
    """
    from rig.model.periodic import GRID_TOLERANCE, PeriodicLayout
    records = list(records)
    if len(records) < 2:
        raise ParameterError(f"{len(records)} realisation(s); allowed: >= 2 (the distortion "
                             "is their spread)")
    n = int(round(period_s * fs))
    if n < 1 or abs(n / fs - period_s) > GRID_TOLERANCE * period_s:
        raise ParameterError(f"period_s = {period_s:g} s is not a whole number of samples at "
                             f"{fs:g} Hz; allowed: a multiple of {1 / fs:g} s")
    one = PeriodicLayout(n / fs, periods=periods, realisations=1, samples_per_period=n)
    ys, times = [], []
    for j, (y, t) in enumerate(records):
        y = np.asarray(y, dtype=float)
        if y.size < one.n_samples:
            raise ParameterError(
                f"realisation {j + 1} has {y.size} samples; one transient period and "
                f"{periods} periods of {period_s:g} s need {one.n_samples}")
        ys.append(y[:one.n_samples])
        times.append(period_times_from_record(np.asarray(t, dtype=float), one, fs)[0])
    lay = PeriodicLayout(n / fs, periods=periods, realisations=len(records),
                         samples_per_period=n)
    return periodic_spectra(np.concatenate(ys), lay, times, fs, average_steps=average_steps,
                            step_s=step_s, f_max_hz=f_max_hz)


def aliasing_floor(frequency_hz, gain_at, *, sample_interval_s: float, step_s: float,
                   average_steps: int) -> np.ndarray:
    """Spread that block averaging's aliasing puts on one realisation's response, N*s/impulse.

    The logged force is the mean of ``average_steps`` steps, a boxcar ``b``
    then sampling at ``fa = 1/sample_interval_s``: the line at f receives
    ``sum_l b(f + l fa) G(f + l fa) U(f + l fa)``; after division by
    ``b(f)`` the terms ``l != 0`` remain. A Poisson train's lines are
    uncorrelated with mean power ``rate*T`` each, so those terms scatter a
    realisation's response like noise that repeats every period, with
    standard deviation ``sqrt(sum_{l != 0} |b(f_l)/b(f)|^2 |G(f_l)|^2)``,
    ``f_l = f + l fa`` over the step grid's band ``|f_l| < 1/(2 step_s)``.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies, Hz.
    gain_at : callable
        ``gain_at(f_hz) -> complex`` frequency response, N*s/impulse (e.g.
        the closed form, Eq. 7).
    sample_interval_s, step_s : float
        Logged sample interval and simulation step, s.
    average_steps : int
        Steps per logged sample.
    """
    f = np.asarray(frequency_hz, dtype=float)
    fa, fs = 1.0 / sample_interval_s, 1.0 / step_s
    n_alias = int(math.floor(fs / (2.0 * fa))) + 1
    b0 = np.abs(boxcar_response(f, average_steps, step_s))
    total = np.zeros_like(f)
    for sign in (1, -1):
        for j in range(1, n_alias + 1):
            fl = f + sign * j * fa
            ok = np.abs(fl) < fs / 2.0
            if not ok.any():
                continue
            bl = np.abs(boxcar_response(np.abs(fl), average_steps, step_s))
            g = np.abs(np.asarray(gain_at(np.abs(fl)), dtype=complex))
            total += np.where(ok, (bl / b0) ** 2 * g ** 2, 0.0)
    return np.sqrt(total)

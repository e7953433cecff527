"""Decimation: block means and an anti-alias filter, applied alike to stimulus and output.

The simulation runs at ``dt`` = 2e-5 s (50 kHz); the analysis band ends near
50 Hz, so both signals are reduced to about 1 kHz with :func:`block_average`
before the spectra of :mod:`rig.analysis.spectra` are taken. See
:func:`block_average` for why the *same* boxcar on both signals leaves ``H``
unbiased below the new Nyquist frequency except for one effect of a white
input, quantified by :func:`block_average_bias`; :func:`antialias_decimate`
avoids that effect.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from rig.errors import ParameterError, check_range

__all__ = ["antialias_decimate", "block_average", "block_average_bias"]


def block_average(x: np.ndarray, factor: int) -> np.ndarray:
    """Average consecutive, non-overlapping blocks of ``factor`` samples.

    Works along the last axis; an incomplete block at the end is dropped.
    The output sample ``k`` is the mean of input samples
    ``k*factor ... k*factor + factor - 1``, so its rate is ``fs/factor``.

    Parameters
    ----------
    x : array_like
        Signal sampled at ``fs`` (any unit; the output has the same unit).
    factor : int
        Samples per block (>= 1). ``factor = 50`` takes a simulation at
        ``dt`` = 2e-5 s to an analysis rate of 1 kHz.

    Returns
    -------
    numpy.ndarray
        ``x[..., :n*factor]`` averaged in blocks, shape ``x.shape[:-1] + (n,)``
        with ``n = x.shape[-1] // factor``.

    Raises
    ------
    ParameterError
        If ``factor`` is not an integer >= 1 or ``x`` is shorter than one
        block.

    Notes
    -----
    Why the frequency response survives: the block mean is a boxcar filter
    ``b(f)`` (length ``factor`` samples) followed by keeping every
    ``factor``-th sample. Applied to both the stimulus ``u`` and the output
    ``y = h * u`` it gives, at a frequency ``f`` below the new Nyquist
    frequency and with ``f_k = f + k*fs/factor`` its aliases,

    ``S_uy(f) = sum_k |b(f_k)|**2 h(f_k) S_uu(f_k)``,
    ``S_uu'(f) = sum_k |b(f_k)|**2 S_uu(f_k)``.

    The boxcar enters both as ``|b|**2``: its gain and its half-block delay
    cancel in the ratio ``S_uy/S_uu`` for the ``k = 0`` term, which is why
    both signals must be block-averaged *identically* (same factor, same
    block boundaries). Decimating only ``y`` would leave the boxcar's
    ``sinc`` gain and delay in ``H``.

    What does not cancel is aliasing. The output's aliases ``h(f_k)``,
    ``k != 0``, are small for a low-pass muscle (the force falls as
    ``f**-2``, Eq. 17). The input's are not: a Poisson train is white, so
    the content of ``u`` above the new Nyquist frequency folds into the
    decimated stimulus, is uncorrelated with the decimated force at ``f``,
    and acts as input noise. With a white input the ``|b(f_k)|**2`` sum to
    one and ``H`` comes out scaled by ``|b(f)|**2`` (``sinc**2``, a real
    factor: no phase error), -0.82 % at 50 Hz for a 1 kHz analysis rate;
    the coherence drops by the same factor. :func:`block_average_bias`
    gives the factor; divide by it where that matters. Being noise, the
    folded input also adds random error, ``sqrt((1 - |b|**2)/(2 n_d))``
    per bin (about 1.7 % at 50 Hz with 14 averages), on top of leakage.
    :func:`antialias_decimate` avoids both: its FIR stop band removes the
    input's content above the new Nyquist frequency before down-sampling.

    Examples
    --------
    >>> block_average([1.0, 3.0, 5.0, 7.0, 9.0], 2)
    array([2., 6.])
    """
    if isinstance(factor, bool) or not isinstance(factor, (int, np.integer)) or factor < 1:
        raise ParameterError(
            f"factor = {factor!r} samples is out of range; allowed: an integer >= 1 samples")
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] < factor:
        n = 0 if x.ndim == 0 else x.shape[-1]
        raise ParameterError(
            f"x has {n} samples along its last axis, fewer than one block; "
            f"allowed: at least factor = {factor} samples")
    n = x.shape[-1] // factor
    return x[..., : n * factor].reshape(x.shape[:-1] + (n, factor)).mean(axis=-1)


def block_average_bias(frequency_hz: np.ndarray, fs_hz: float, factor: int) -> np.ndarray:
    """Gain factor that block averaging a white input leaves in ``H``.

    For a white stimulus (a Poisson train) and a low-pass system, block
    averaging both ``u`` and ``y`` by ``factor`` (see :func:`block_average`)
    gives ``E[H1] = |b(f)|**2 * H(f)``, with ``b`` the boxcar's frequency
    response (a Dirichlet kernel; ``sinc(f*factor/fs)`` when ``factor`` is
    large). The factor is real: no phase error.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies, Hz (below ``fs_hz/(2*factor)``, the new Nyquist).
    fs_hz : float
        Sampling rate *before* block averaging, Hz (> 0).
    factor : int
        Block length, samples (>= 1).

    Returns
    -------
    numpy.ndarray
        ``|b(f)|**2 = [sin(pi*f*factor/fs) / (factor*sin(pi*f/fs))]**2``,
        dimensionless, 1 at f = 0.

    Notes
    -----
    The aliases of the output are neglected: their weight is
    ``|b(f_k)|**2 |h(f_k)/h(f)|``, e.g. 0.0028 * 0.0028 for the 950 Hz alias
    of 50 Hz with a 1 kHz analysis rate and an ``f**-2`` roll-off.

    Examples
    --------
    >>> float(np.round(block_average_bias(50.0, 50_000.0, 50), 4))
    0.9918
    """
    fs = check_range("fs_hz", fs_hz, "Hz")
    if isinstance(factor, bool) or not isinstance(factor, (int, np.integer)) or factor < 1:
        raise ParameterError(
            f"factor = {factor!r} samples is out of range; allowed: an integer >= 1 samples")
    f = np.asarray(frequency_hz, dtype=float)
    num = np.sin(np.pi * f * factor / fs)
    den = factor * np.sin(np.pi * f / fs)
    with np.errstate(invalid="ignore", divide="ignore"):
        b = np.where(den == 0.0, 1.0, num / np.where(den == 0.0, 1.0, den))
    return b * b


def antialias_decimate(x: np.ndarray, factor: int) -> np.ndarray:
    """Low-pass filter and keep every ``factor``-th sample (the alternative
    to :func:`block_average` that removes input aliasing).

    A linear-phase FIR low-pass (:func:`scipy.signal.decimate`,
    ``ftype="fir"``, ``zero_phase=True``: a Hamming-windowed filter of
    ``20*factor + 1`` taps, cut-off at the new Nyquist frequency) is applied
    before down-sampling. Applied identically to the stimulus and the
    output, the filter cancels in ``H`` like the boxcar does, and because
    its stop band removes the white input's content above the new Nyquist
    frequency, the ``|b(f)|**2`` bias and the extra random error of
    :func:`block_average` (see its Notes) are gone from the band well below
    the new Nyquist (up to about 0.4 * the new rate).

    Parameters
    ----------
    x : array_like
        Signal along the last axis, any unit (kept).
    factor : int
        Down-sampling factor (>= 2).

    Returns
    -------
    numpy.ndarray
        ``ceil(n/factor)`` samples; output ``k`` is aligned with input
        ``k*factor``.

    Raises
    ------
    ParameterError
        If ``factor`` is not an integer >= 2 or ``x`` is too short for the
        filter.
    """
    if isinstance(factor, bool) or not isinstance(factor, (int, np.integer)) or factor < 2:
        raise ParameterError(
            f"factor = {factor!r} samples is out of range; allowed: an integer >= 2 samples")
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] < 20 * factor + 1:
        n = 0 if x.ndim == 0 else x.shape[-1]
        raise ParameterError(
            f"x has {n} samples, too few for the anti-alias filter; allowed: at least "
            f"{20 * factor + 1} samples (20*factor + 1)")
    return signal.decimate(x, int(factor), ftype="fir", zero_phase=True, axis=-1)

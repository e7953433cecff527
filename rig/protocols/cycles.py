"""Work-loop cycles found in a recorded length, as workloopR's ``select_cycles`` defines them.

The steps (workloopR, ``R/data_transformation_functions.R``; our own code):

1. The length is low-passed by a 2nd-order Butterworth filter at 0.05 of the
   Nyquist frequency, run forward and backward the way R's
   ``signal::filtfilt`` runs it (:func:`lowpass_length`: zero initial
   state, the record padded with 6 zeros at its end, no padding at its
   start; scipy's ``filtfilt`` pads differently and moves the edges).
2. Peaks of the low-passed length, as ``pracma::findpeaks(x, nups = q)``
   finds them with q = floor(fs / (4 f)) - 1 (:func:`find_peaks`): a run of
   at least q rising steps then at least q falling steps (a step of exactly
   0 is neither); each peak has its first (``start``: the trough before, or
   the sine's onset) and last (``end``: the trough after) sample, and its
   highest sample (the first of equal ones).
3. The cycle boundaries, samples of the record:

   * ``lo`` (L0 to L0): the first peak's start, then for each later peak but
     the last the sample half-way between its start and its peak,
     round((start + peak + 2) / 2) - 1 (halves to even: workloopR's rounding
     of its 1-based indices; where the length rises through L0), and last
     the last peak itself (workloopR: "the last L0 is the last peak", so its
     last cycle runs 1.25 periods);
   * ``p2p`` (peak to peak): every peak;
   * ``t2t`` (trough to trough): every peak's start, then the last peak's end.

   Cycle n (from 1) runs from boundary n to boundary n + 1, both samples
   included (the loop is closed on the shared sample). workloopR numbers
   rows from 1, so each of its boundaries is one sample later than ours, and
   a cycle's rows stop one sample before the next cycle's first: its work
   leaves out that one trapezoid (docs/analyze.md gives its size).
4. ``keep``: the cycles kept by number (None: all).

Gear ratio (workloopR's ``fix_GR``): length / GR and force * GR
(:func:`gear_ratio_correct`), for a lever arm recorded with the wrong ratio;
the work, -closed integral F dx, does not change (GR^0).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError

__all__ = ["DEFINITIONS", "BUTTER_ORDER", "BUTTER_CUTOFF", "Cycles", "lowpass", "lowpass_length",
           "find_peaks", "boundaries", "select_cycles", "gear_ratio_correct", "check_keep"]

#: The cycle definitions: L0 to L0, peak to peak, trough to trough.
DEFINITIONS = ("lo", "p2p", "t2t")
#: workloopR's filter: 2nd-order Butterworth at 0.05 of the Nyquist frequency.
BUTTER_ORDER, BUTTER_CUTOFF = 2, 0.05


@dataclass(frozen=True)
class Cycles:
    """The cycles of a record.

    Attributes
    ----------
    definition : str
        ``lo``, ``p2p`` or ``t2t``.
    bounds : ndarray of int, shape (n, 2)
        First and last sample of each kept cycle (both in the cycle).
    numbers : ndarray of int
        Each kept cycle's number (from 1, counted over all cycles found).
    total : int
        Cycles found before ``keep``.
    peaks, starts, ends : ndarray of int
        The low-passed length's peaks and their first and last samples.
    """

    definition: str
    bounds: np.ndarray
    numbers: np.ndarray
    total: int
    peaks: np.ndarray
    starts: np.ndarray
    ends: np.ndarray


def lowpass(x, order: int = BUTTER_ORDER, cutoff: float = BUTTER_CUTOFF) -> np.ndarray:
    """Butterworth forward-backward filter as R's ``signal::filtfilt`` runs it.

    Forward from a zero state over ``x`` followed by 2 * max(len(a), len(b))
    zeros, then backward from a zero state, the first len(x) samples kept.
    ``cutoff`` is a fraction of the Nyquist frequency.
    """
    from scipy.signal import butter, lfilter
    b, a = butter(order, cutoff)
    v = np.asarray(x, dtype=float)
    y = lfilter(b, a, np.concatenate([v, np.zeros(2 * max(len(a), len(b)))]))
    return lfilter(b, a, y[::-1])[::-1][:v.size]


def lowpass_length(length_m) -> np.ndarray:
    """The length as workloopR low-passes it to find cycles (:func:`lowpass` at its defaults), m."""
    return lowpass(length_m)


def find_peaks(x, nups: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Peaks as ``pracma::findpeaks(x, nups = nups)`` finds them: (peak, start, end) samples.

    A peak is a run of >= ``nups`` rising steps then >= ``nups`` falling ones
    (greedy, left to right, not overlapping; a step of exactly 0 breaks a run);
    ``start`` is the run's first sample, ``end`` its last, ``peak`` the first
    highest sample between them.
    """
    v = np.asarray(x, dtype=float)
    n = max(int(nups), 1)
    signs = np.sign(np.diff(v))
    text = "".join("+" if s > 0 else "-" if s < 0 else "0" for s in signs)
    peaks, starts, ends = [], [], []
    for m in re.finditer(rf"\+{{{n},}}-{{{n},}}", text):
        a, b = m.start(), m.end()
        starts.append(a)
        ends.append(b)
        peaks.append(a + int(np.argmax(v[a:b + 1])))
    return (np.asarray(peaks, dtype=np.int64), np.asarray(starts, dtype=np.int64),
            np.asarray(ends, dtype=np.int64))


def check_keep(keep) -> tuple[int, ...] | None:
    """``keep`` as cycle numbers (>= 1), or None for all."""
    if keep is None:
        return None
    try:
        nums = tuple(int(k) for k in np.atleast_1d(np.asarray(keep)))
        ok = all(float(k) == float(j) for k, j in zip(np.atleast_1d(np.asarray(keep)), nums))
    except (TypeError, ValueError):
        ok, nums = False, ()
    if not ok or not nums or min(nums) < 1:
        raise ParameterError(f"keep = {keep!r} is not a list of cycle numbers; allowed: whole "
                             "numbers >= 1 (e.g. 2, 3, 4), or None for all", arguments=("keep",))
    return nums


def boundaries(peaks, starts, ends, definition: str) -> list[int]:
    """The cycle boundaries (samples) of a definition, from the peaks (module docstring, step 3).

    Examples
    --------
    >>> boundaries([5, 16, 26], [0, 11, 21], [11, 21, 30], "lo")   # (11 + 16 + 2) / 2 = 14.5 -> 14
    [0, 13, 26]
    >>> boundaries([5, 16, 26], [0, 11, 21], [11, 21, 30], "t2t")
    [0, 11, 21, 30]
    """
    peaks, starts, ends = (np.asarray(v, dtype=np.int64) for v in (peaks, starts, ends))
    if definition == "lo":
        # workloopR rounds its 1-based indices, (s + 1 + p + 1) / 2, halves to even (R's round)
        splits = [int(round((s + p + 2) / 2)) - 1 for s, p in zip(starts, peaks)]
        if splits:
            splits[0] = int(starts[0])
            splits[-1] = int(peaks[-1])
        return splits
    if definition == "p2p":
        return [int(p) for p in peaks]
    return [int(s) for s in starts] + ([int(ends[-1])] if ends.size else [])


def select_cycles(time_s, length_m, *, cycle_frequency_hz: float, definition: str = "lo",
                  keep=None) -> Cycles:
    """The cycles of a work-loop record (see the module docstring).

    Parameters
    ----------
    time_s : 1-D array, s
        Sample times, uniformly spaced (fs = 1 / their spacing).
    length_m : 1-D array, m
        The length (lengthening positive).
    cycle_frequency_hz : float
        f, Hz: sets the peaks' least run, q = floor(fs / (4 f)) - 1 samples.
    definition : {"lo", "p2p", "t2t"}
        L0 to L0, peak to peak, trough to trough.
    keep : sequence of int, optional
        Cycle numbers to keep (from 1); None keeps all. A number past the last
        cycle is refused (workloopR only warns and drops it).

    Returns
    -------
    Cycles

    Raises
    ------
    ParameterError
        Bad arrays or frequency, an unknown definition, fewer than two
        boundaries (no whole cycle: too few peaks), a kept cycle that does not exist.
    """
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(length_m, dtype=float)
    if t.ndim != 1 or x.shape != t.shape or t.size < 3:
        raise ParameterError(f"time_s and length_m must be 1-D of one length (>= 3); got "
                             f"{t.shape} and {x.shape}", arguments=("time_s", "length_m"))
    if definition not in DEFINITIONS:
        raise ParameterError(f"definition = {definition!r} is not a cycle definition; allowed: "
                             "'lo' (L0 to L0), 'p2p' (peak to peak), 't2t' (trough to trough)",
                             arguments=("definition",))
    f = float(cycle_frequency_hz)
    fs = (t.size - 1) / (t[-1] - t[0]) if t[-1] > t[0] else math.nan
    if not (math.isfinite(f) and f > 0 and math.isfinite(fs) and fs >= 8 * f):
        raise ParameterError(f"cycle_frequency_hz = {cycle_frequency_hz!r} Hz is out of range "
                             f"for {fs:g} samples/s; allowed: > 0 and <= fs / 8 (a cycle needs "
                             "8 samples)", arguments=("cycle_frequency_hz",))
    nums = check_keep(keep)
    peaks, starts, ends = find_peaks(lowpass_length(x), math.floor(0.25 / f * fs) - 1)
    splits = boundaries(peaks, starts, ends, definition)
    if len(splits) < 2:
        raise ParameterError(f"length_m has {peaks.size} peak(s) of a {f:g} Hz cycle: no whole "
                             f"{definition} cycle (a record without the sine, or the wrong "
                             "cycle_frequency_hz?)", arguments=("length_m", "cycle_frequency_hz"))
    bounds = np.column_stack([splits[:-1], splits[1:]]).astype(np.int64)
    total = bounds.shape[0]
    numbers = np.arange(1, total + 1)
    if nums is not None:
        missing = [k for k in nums if k > total]
        if missing:
            raise ParameterError(f"keep='{list(nums)}' asks for cycle {missing[0]}, but the "
                                 f"record has {total} {definition} cycle(s); allowed: 1 to "
                                 f"{total}", arguments=("keep",))
        sel = np.asarray(sorted(set(nums))) - 1
        bounds, numbers = bounds[sel], numbers[sel]
    return Cycles(definition, bounds, numbers, total, peaks, starts, ends)


def gear_ratio_correct(length_m, force_N, gear_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """workloopR's ``fix_GR``: (length / GR, force * GR), m and N."""
    gr = float(gear_ratio)
    if not (math.isfinite(gr) and gr > 0):
        raise ParameterError(f"gear_ratio = {gear_ratio!r} is out of range; allowed: > 0 "
                             "(finite)", arguments=("gear_ratio",))
    return np.asarray(length_m, dtype=float) / gr, np.asarray(force_N, dtype=float) * gr

"""A lab's CSV recording and stimulus-events file, read as text: the rules of the format.

The table (``#`` comment lines and blank lines are skipped; UTF-8, with or
without a byte-order mark, or UTF-16 with one; rig.io.checks.decode_text)::

    time_s,force_N,stimulus            # or force_g (grams weight); any column order
    1712345678.000,0.0123,0            # one row per sample, uniformly sampled
    1712345678.001,0.0125,1            # stimulus: how many stimuli at this sample

The stimuli are given in one of three ways:

* ``stimulus``: the number of stimuli delivered at each sample's time (whole
  numbers >= 0). A count in row k is a stimulus at exactly ``t_k``, the time
  of that point sample: exact for a train delivered on the sample clock. A
  stimulus between two samples can only be put on one of them; on a clock of
  :data:`rig.io.checks.COARSE_CLOCK_S` (1 ms) or coarser that biases the fit,
  the lack-of-fit test hardly sees it, and the reader warns (it cannot tell
  the two trains apart).
* ``stimulus_time_s``: exact stimulus times, s, on the clock of ``time_s``:
  every non-empty cell of the column is one stimulus (in any rows; a repeated
  time is several stimuli), and the column's other cells are left empty.
* neither column, and a separate events file named in the manifest
  (``stimulus_events_file = "x_events.csv"``): a header ``stimulus_time_s``
  and one time per row, on the clock of ``time_s``.

A lever's recording in length mode adds the imposed length, one column of
``length_m`` (m) or ``length_mm`` (mm), lengthening positive. Its first sample's
length is the muscle's rest (the reader subtracts it and keeps it as
``length_origin_m``), and its stimuli may be none: the stimulus column all 0,
or no stimulus column at all (a passive length perturbation).

Every value is a plain decimal number (``1.5``, ``-2e-3``; ``nan`` and ``inf``
are read so that they can be refused by name); ``1_0`` or ``0x10`` are not
numbers. Times are read as decimals and the first sample's time is subtracted
exactly, so an epoch clock (1.7e9 s) keeps the time-uniformity rule
(rig.io.checks.TIME_UNIFORMITY) at full precision: float64 alone would be
2.4e-7 s coarse there.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from decimal import Decimal
from pathlib import Path

import numpy as np

from rig.io.checks import (
    COARSE_CLOCK_S,
    MIN_SAMPLES,
    TIME_UNIFORMITY,
    check_interval,
    check_overlap,
    checked_samples,
    decode_text,
    first_off_grid,
    grid_break,
    input_error,
    regular_file,
)
from rig.io.identifiable import STIMULUS_RATE_HZ, check_rate
from rig.model import units

__all__ = ["EVENTS_COLUMN", "LabTable", "read_lab_table"]

#: The column (and the events file's header) of exact stimulus times, s.
EVENTS_COLUMN = "stimulus_time_s"
_FORCE_COLUMNS = ("force_N", "force_g")
#: A lever's length column -> its unit's factor to m.
LENGTH_COLUMNS = {"length_m": 1.0, "length_mm": 1e-3}
_KNOWN = ("time_s", *_FORCE_COLUMNS, "stimulus", EVENTS_COLUMN, *LENGTH_COLUMNS)
#: A plain decimal number, or nan/inf (refused later by name).
_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)",
                     re.IGNORECASE)


@dataclass(frozen=True, eq=False)
class LabTable:
    """What a lab CSV holds, in SI units, checked.

    Attributes
    ----------
    force_N : numpy.ndarray
        Force per sample, N.
    interval_s : float
        Sample interval, s.
    stimulus_times_s : numpy.ndarray
        Stimulus times from the first sample, s.
    exact_times : bool
        True when the stimuli were given as times (``stimulus_time_s`` or an
        events file); False when counted on samples.
    time_origin_s : float
        The first sample's time on the file's clock, s.
    force_column : str
        ``"force_N"`` or ``"force_g"``.
    warnings : tuple of str
        What the reader noticed but accepted (stimuli on a coarse clock).
    length_m : numpy.ndarray or None
        A lever's imposed length change per sample from the first sample's, m
        (None: no length column).
    length_origin_m : float or None
        The first sample's length, m, subtracted from ``length_m``.
    """

    force_N: np.ndarray
    interval_s: float
    stimulus_times_s: np.ndarray
    exact_times: bool
    time_origin_s: float
    force_column: str
    warnings: tuple = field(default_factory=tuple)
    length_m: np.ndarray | None = None
    length_origin_m: float | None = None


def _lines(p: Path) -> list[str]:
    regular_file(p, p)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise input_error(p, f"cannot be read ({exc.strerror})") from None
    return decode_text(p, data).splitlines()


def _data_lines(lines, start: int):
    """(line number from 1, text) of the rows after ``start``, comments and blanks out."""
    return [(i + 1, ln) for i, ln in enumerate(lines[start:], start)
            if ln.strip() and not ln.lstrip().startswith("#")]


def _header(lines) -> int:
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
        i += 1
    return i


def _decimal_times(p, texts, label: str, origin: Decimal | None, item: str = "row"):
    """Float seconds of decimal strings from ``origin`` (default: the first), exactly."""
    ds = [Decimal(s) for s in texts]
    for k, d in enumerate(ds):
        if not d.is_finite():
            raise input_error(p, f"{label} has a NaN or infinite value ({item} {k + 1})")
    if origin is None:
        origin = ds[0] if ds else Decimal(0)
    return np.array([float(d - origin) for d in ds], dtype=float), origin


def read_lab_table(path, *, events_file=None) -> LabTable:
    """Read a lab CSV (module doc) and, where given, its stimulus-events file.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV.
    events_file : str or os.PathLike, optional
        A file of exact stimulus times (header ``stimulus_time_s``); the CSV
        then has no stimulus column.

    Returns
    -------
    LabTable

    Raises
    ------
    ParameterError
        Naming the file (and the row and line): not a regular file, not text,
        empty, wrong or repeated columns, a row with a missing or extra field,
        a value that is not a plain number, NaN samples, time that does not
        increase uniformly, a sample interval above 10 ms, stimulus counts that
        are not whole numbers >= 0, no stimuli, stimuli outside the record.
    """
    p = Path(path)
    lines = _lines(p)
    i = _header(lines)
    if i == len(lines):
        raise input_error(p, "is empty (no header 'time_s,force_N,stimulus')")
    header = [h.strip() for h in lines[i].split(",")]
    stim_cols = [h for h in header if h in ("stimulus", EVENTS_COLUMN)]
    force_col = [h for h in header if h in _FORCE_COLUMNS]
    length_col = [h for h in header if h in LENGTH_COLUMNS]
    want = "no stimulus column" if events_file is not None else "stimulus or stimulus_time_s"
    stim_ok = (len(stim_cols) == 0 if events_file is not None
               else len(stim_cols) == 1 or (len(stim_cols) == 0 and len(length_col) == 1))
    if (len(set(header)) != len(header) or any(h not in _KNOWN for h in header)
            or header.count("time_s") != 1 or len(force_col) != 1 or len(length_col) > 1
            or not stim_ok):
        raise input_error(p, f"has the columns {','.join(header)!r}; expected time_s, force_N "
                             f"(or force_g) and {want}"
                             + ("" if events_file is not None else
                                " (or neither, with stimulus_events_file in a manifest, or "
                                "with a lever's length column)")
                             + ", and at most one length column (length_m or length_mm)")
    rows = _data_lines(lines, i + 1)
    if not rows:
        raise input_error(p, "has a header but no samples")
    if len(rows) < MIN_SAMPLES:
        raise input_error(p, f"has {len(rows)} samples; at least {MIN_SAMPLES} are needed")
    ev = header.index(EVENTS_COLUMN) if EVENTS_COLUMN in header else -1
    cells = [[] for _ in header]
    for r, (lineno, ln) in enumerate(rows, 1):
        parts = [v.strip() for v in ln.split(",")]
        if len(parts) != len(header):
            raise input_error(p, f"row {r} (line {lineno}) has {len(parts)} field"
                                 f"{'s' if len(parts) != 1 else ''}; every row needs "
                                 f"{len(header)} ({','.join(header)})")
        for j, v in enumerate(parts):
            if not _NUMBER.fullmatch(v):
                if j == ev and v == "":
                    continue
                what = "is empty (a missing field)" if v == "" else "is not a number"
                raise input_error(p, f"row {r} (line {lineno}): {header[j]} = {v!r} {what}")
            cells[j].append(v)
    col = dict(zip(header, cells))
    t, origin = _decimal_times(p, col["time_s"], "column time_s", None)
    force = np.array([float(v) for v in col[force_col[0]]])
    bad = ~np.isfinite(force)
    if bad.any():
        raise input_error(p, f"column {force_col[0]} has a NaN or infinite sample "
                             f"(row {int(np.argmax(bad)) + 1})")
    interval = float(t[-1] / (t.size - 1))
    if not interval > 0:
        raise input_error(p, "time_s does not increase")
    k = first_off_grid(t, 0.0, interval)
    if k is not None:
        # the grid through the first and last rows tilts at a repeated or dropped row, and
        # its first row off is then near the start: the steps say where time breaks
        b = grid_break(t)
        if b is not None:
            step = float(np.median(np.diff(t)))
            raise input_error(p, f"time_s is not uniformly sampled: row {b + 1} is at "
                                 f"{col['time_s'][b]} s, {t[b] - t[b - 1]:.9g} s after row {b} "
                                 f"where the other rows are {step:.9g} s apart (a repeated or "
                                 "dropped row, a gap or jitter; allowed: within "
                                 f"{TIME_UNIFORMITY:g} of a step)")
        raise input_error(p, f"time_s is not uniformly sampled: row {k + 1} is at "
                             f"{col['time_s'][k]} s, {abs(t[k] - k * interval):.3g} s off the "
                             f"grid of {interval:.9g} s steps from {col['time_s'][0]} s "
                             f"(allowed: within {TIME_UNIFORMITY:g} of a step; a gap or "
                             "jitter is an error)")
    check_interval(p, interval, "time_s")
    warnings: tuple = ()
    if "stimulus" in col:
        stim = np.array([float(v) for v in col["stimulus"]])
        if np.any(~np.isfinite(stim)) or np.any(stim < 0) or np.any(stim != np.round(stim)):
            raise input_error(p, "column stimulus must hold whole numbers of stimuli >= 0")
        if stim.sum() == 0 and not length_col:
            raise input_error(p, "has no stimuli (the stimulus column is all 0)")
        if stim.sum() > STIMULUS_RATE_HZ[1] * t.size * interval:     # before np.repeat
            check_rate(p, int(min(stim.sum(), 2 ** 62)), t.size * interval)
        times = np.repeat(np.arange(t.size) * interval, stim.astype(np.int64))
        label, exact = "column stimulus", False
        if interval >= COARSE_CLOCK_S * (1 - 1e-9):
            warnings = (f"{p}: stimuli are counted on samples {interval * 1e3:.6g} ms apart "
                        "and placed at their samples' times: exact for stimuli delivered on "
                        "the sample clock, but one delivered between samples sits up to "
                        f"{interval * 500:.6g} ms off its true time, which biases the fit and "
                        "narrows its intervals too much (on 64 s at 2 % noise: at 2 ms ki "
                        "-1.2 % and 1 of 60 95 % intervals covering, at 1 ms 11 of 30), and "
                        "the lack-of-fit test hardly sees it (the timing error passes for "
                        "noise); give exact times (a stimulus_time_s column, or "
                        "stimulus_events_file in a manifest)",)
    elif not stim_cols and events_file is None:          # a lever's, without stimuli
        times, label, exact = np.zeros(0), "no stimulus column", True
    else:
        if ev >= 0:
            where, texts, label = p, col[EVENTS_COLUMN], f"column {EVENTS_COLUMN}"
        else:
            where, texts, label = _events_file(events_file)
        times, _ = _decimal_times(where, texts, label, origin, item="stimulus")
        if times.size == 0:
            raise input_error(where, f"has no stimuli ({label} is empty)")
        check_overlap(where, times, t.size * interval, "the stimulus times",
                      f"force of {p.name} (time_s from {col['time_s'][0]} s)")
        exact = True
    force_N = units.force_to_si(force) if force_col[0] == "force_g" else force
    length, origin_m = None, None
    if length_col:
        raw = np.array([float(v) for v in col[length_col[0]]]) * LENGTH_COLUMNS[length_col[0]]
        bad = ~np.isfinite(raw)
        if bad.any():
            raise input_error(p, f"column {length_col[0]} has a NaN or infinite sample "
                                 f"(row {int(np.argmax(bad)) + 1})")
        origin_m = float(raw[0])
        length = raw - origin_m
    if length is not None and times.size == 0:             # a passive lever: no stimuli
        force_N, _ = checked_samples(p, force_N, [0.0], force_label=f"column {force_col[0]}",
                                     stimuli_label=label)
    else:
        force_N, times = checked_samples(p, force_N, times,
                                         force_label=f"column {force_col[0]}",
                                         stimuli_label=label)
    return LabTable(force_N=force_N, interval_s=interval, stimulus_times_s=times,
                    exact_times=exact, time_origin_s=float(origin),
                    force_column=force_col[0], warnings=warnings, length_m=length,
                    length_origin_m=origin_m)


def _events_file(path):
    """(where, time strings, label) of a stimulus-events file (module doc)."""
    p = Path(path)
    lines = _lines(p)
    i = _header(lines)
    if i == len(lines) or lines[i].strip() != EVENTS_COLUMN:
        raise input_error(p, f"is a stimulus-events file without the header {EVENTS_COLUMN!r} "
                             "(one column: one stimulus time in s per row, on the clock of "
                             "the recording's time_s)")
    texts = []
    for r, (lineno, ln) in enumerate(_data_lines(lines, i + 1), 1):
        v = ln.strip()
        if not _NUMBER.fullmatch(v):
            raise input_error(p, f"row {r} (line {lineno}): {EVENTS_COLUMN} = {v!r} is not a "
                                 "number (one time in s per row)")
        texts.append(v)
    return p, texts, f"{p.name}"

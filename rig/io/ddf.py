"""Aurora Scientific DMC ``.ddf`` trial files, read and written (issue 23).

The layout, as DMC v5.x writes it (and workloopR's ``read_ddf`` reads it)::

    DMCv5.3 Data File
    Sample Frequency (Hz): 10000
    Reference Area: NaN sq. mm
    Reference Force: NaN mN
    Reference Length: NaN mm
    Calibration Data:
    Channel<TAB>AI0 ... AI7<TAB>AO0<TAB>AO1          # then Units, Scale (units/V),
    ...                                                # Offset (volts), TADs rows
    Test Comments:
    (free text, any number of lines)
    Protocol Array:
    <blank>
    0.000000<TAB>Stimulus-Train<TAB>Stimulator<TAB>.012, 300, 0.2, 4, 28<TAB>
    ...                                                # one action a line
    <blank>
    Test Data in Volts:
    <blank>
    Sample<TAB>AI0 ... AO1<TAB>Stim
    0<TAB>0.250000<TAB>...<TAB>0                      # one row per sample, volts

Channels are found by their units: length (``mm``) and force (``mN``) among the
AI channels (measured), the same among the AO channels (commanded); ``TTL`` and
blank units are monitors or unused. Each is converted to SI as
``(V + offset) * scale`` (then mm -> m, mN -> N), the formula of workloopR. The
offset row is labelled "Offset (volts)", so it is added to the volts before
scaling; ``V * scale + offset`` would add volts to mm. Every offset in the
public example files is 0, so they cannot tell the two apart.

Sample ``k`` is at ``time_s = k / fs``. workloopR's reader puts it at
``(k + 1) / fs``. The program's event times are in
:mod:`rig.protocols.ddf_program`. They need the rig's pulse-count rule, and
this layer (``rig.io``) may not import from ``rig.protocols``. Only the list's
own timing is here (:func:`action_starts`), which the reader uses to check that
no samples are missing.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rig.io.checks import decode_text, input_error, regular_file
from rig.io.ddf_format import (
    CHANNELS,
    UNIT_TO_SI,
    Calibration,
    Stop,
    action_starts,
    event_sample,
    parse_action,
)
from rig.io.ddf_write import write_ddf

__all__ = ["DdfFile", "read_ddf", "write_ddf"]

_ROWS = ("Channel", "Units", "Scale (units/V)", "Offset (volts)", "TADs")
_REFERENCES = (("Reference Area", "sq. mm", 1e-6), ("Reference Force", "mN", 1e-3),
               ("Reference Length", "mm", 1e-3))


@dataclass(frozen=True, eq=False)
class DdfFile:
    """A ``.ddf`` trial, in SI.

    Attributes
    ----------
    path : pathlib.Path
        The file read.
    version : str
        The first line's format word (``DMCv5.3``).
    sample_frequency_hz : float
        fs, Hz.
    reference_area_m2, reference_force_N, reference_length_m : float
        The reference lines (NaN where the file says NaN), m^2, N, m.
    calibration : tuple of Calibration
        One per channel, in file order.
    comments : str
        The test comments (leading and trailing blank lines left out).
    protocol : tuple
        The protocol array as actions (:mod:`rig.io.ddf_format`).
    time_s : ndarray
        ``k / fs``, s (workloopR: ``(k + 1) / fs``).
    length_m, force_N : ndarray
        The measured length and force, m and N.
    stimulus : ndarray of int
        The ``Stim`` column (0 or 1).
    commanded_length_m, commanded_force_N : ndarray or None
        The AO channels in mm and mN, m and N (None where there is none).
    volts : ndarray
        The raw table, (samples, 10) V, in :data:`CHANNELS` order.
    """

    path: Path
    version: str
    sample_frequency_hz: float
    reference_area_m2: float
    reference_force_N: float
    reference_length_m: float
    calibration: tuple
    comments: str
    protocol: tuple
    time_s: np.ndarray
    length_m: np.ndarray
    force_N: np.ndarray
    stimulus: np.ndarray
    commanded_length_m: np.ndarray | None
    commanded_force_N: np.ndarray | None
    volts: np.ndarray

    @property
    def n_samples(self) -> int:
        """Samples in the file."""
        return int(self.time_s.size)

    @property
    def stop_row(self) -> bool:
        """Whether the last row is DMC's Stop sample: every channel exactly 0 V, Stim 0.

        DMC ends a trial with such a row (workloopR's example files all do): a
        length and force of 0 V in mid-trial, not a measurement. It counts
        among the samples the program's Stop gives (the reader's length check);
        :func:`rig.io.inputs.read_ddf_input` leaves it out of what identify fits.
        """
        return (self.n_samples > 1 and not np.any(self.volts[-1])
                and int(self.stimulus[-1]) == 0)


def _number(p, line_no: int, text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise input_error(p, f"line {line_no}: {what} must be a number, got {text!r}") from None


def _expect(p, lines, i: int, prefix: str) -> str:
    """The rest of line ``i`` after ``prefix``, or an error naming the line."""
    if i >= len(lines):
        raise input_error(p, f"ends at line {len(lines)}: expected a line {prefix!r} (a truncated "
                             "file?)")
    if not lines[i].startswith(prefix):
        raise input_error(p, f"line {i + 1}: expected {prefix!r}, got {lines[i][:40]!r}")
    return lines[i][len(prefix):]


def _header(p, lines):
    if not lines or not lines[0].startswith("DMC") or "Data File" not in lines[0]:
        raise input_error(p, "line 1: expected 'DMCv5.x Data File' (not a DMC .ddf file)")
    version = lines[0].split()[0]
    fs = _number(p, 2, _expect(p, lines, 1, "Sample Frequency (Hz):").strip(), "the sample frequency")
    if not (math.isfinite(fs) and fs > 0):
        raise input_error(p, f"line 2: the sample frequency must be > 0 Hz, got {fs}")
    refs = []
    for j, (name, unit, factor) in enumerate(_REFERENCES):
        rest = _expect(p, lines, 2 + j, f"{name}:").strip()
        value, _, u = rest.partition(" ")
        if u.strip() != unit:
            raise input_error(p, f"line {3 + j}: {name} must be in {unit!r}, got {u.strip()!r}")
        refs.append(_number(p, 3 + j, value, name) * factor)
    return version, fs, refs


def _calibration(p, lines, i: int):
    _expect(p, lines, i, "Calibration Data:")
    rows = []
    for j, name in enumerate(_ROWS):
        n = i + 1 + j
        cells = _expect(p, lines, n, name + "\t").split("\t")
        if len(cells) != len(CHANNELS):
            raise input_error(p, f"line {n + 1}: the {name!r} row must have {len(CHANNELS)} "
                                 f"entries ({', '.join(CHANNELS)}), got {len(cells)}")
        rows.append(cells)
    if tuple(rows[0]) != CHANNELS:
        raise input_error(p, f"line {i + 2}: the channels must be {', '.join(CHANNELS)}, got "
                             f"{', '.join(rows[0])}")
    cal = []
    for k, ch in enumerate(CHANNELS):
        u = rows[1][k].strip()
        if u not in UNIT_TO_SI:
            raise input_error(p, f"line {i + 3}: {ch} has units {u!r}, which the rig does not "
                                 f"know; allowed: {', '.join(repr(x) for x in UNIT_TO_SI)}")
        vals = [_number(p, i + 4 + r, rows[2 + r][k], f"{ch}'s {_ROWS[2 + r]}") for r in range(3)]
        cal.append(Calibration(ch, u, *vals))
    return tuple(cal), i + 1 + len(_ROWS)


def _find(p, lines, start: int, title: str) -> int:
    for n in range(start, len(lines)):
        if lines[n].strip() == title:
            return n
    raise input_error(p, f"has no {title!r} line after line {start} (a missing section or a "
                         "truncated file)")


def _protocol(p, lines, i: int):
    """The actions after ``Protocol Array:`` at line index ``i``, up to a blank line."""
    n = i + 1
    if n < len(lines) and not lines[n].strip():
        n += 1
    actions = []
    while n < len(lines) and lines[n].strip():
        actions.append(parse_action(p, n + 1, lines[n]))
        n += 1
    if not actions:
        raise input_error(p, f"line {i + 1}: the protocol array is empty (expected one action a "
                             "line, ending with Stop)")
    return tuple(actions), n


def _channel(cal, volts, kind: str, unit: str):
    idx = [k for k, c in enumerate(cal) if c.units == unit and c.channel.startswith(kind)]
    if not idx:
        return None
    c = cal[idx[0]]
    return (volts[:, idx[0]] + c.offset_V) * c.scale * UNIT_TO_SI[unit]


def _bad_row(rows_text: str, first_line: int, width: int) -> str:
    """The first malformed row's message (the slow path, after the fast one failed)."""
    for j, row in enumerate(rows_text.split("\n")):
        cells = row.split("\t")
        if len(cells) != width:
            return (f"line {first_line + j}: expected {width} tab-separated values (Sample, "
                    f"{', '.join(CHANNELS)}, Stim), got {len(cells)}")
        for c in cells:
            try:
                float(c)
            except ValueError:
                return f"line {first_line + j}: {c!r} is not a number (expected volts)"
    return f"line {first_line}: the sample table cannot be read as numbers"


def _table(p, raw: bytes, start: int, first_line: int) -> np.ndarray:
    """The sample rows of ``raw`` from byte ``start`` (line ``first_line``), checked.

    The fast path is numpy.loadtxt on the bytes themselves (C, chunked: no
    copy of a 600 MB file); only a file it cannot read is decoded and split by
    line, to name the first bad row.
    """
    width = len(CHANNELS) + 2
    end = len(raw)
    while end > start and raw[end - 1] in b" \t\r\n":
        end -= 1
    if end <= start:
        raise input_error(p, f"line {first_line}: the sample table has no rows (a truncated file?)")
    for gap in (b"\n\n", b"\n\r\n"):
        blank = raw.find(gap, start, end)
        if blank >= 0:
            line = first_line + raw.count(b"\n", start, blank) + 1
            raise input_error(p, f"line {line}: a blank line inside the sample table")
    f = io.BytesIO(raw)
    f.seek(start)
    try:
        data = np.loadtxt(f, delimiter="\t", dtype=float, comments=None, ndmin=2,
                          encoding="utf-8")
        ok = data.shape[1] == width
    except ValueError:                          # a bad number or width (or not UTF-8)
        ok = False
    if not ok:
        lines = decode_text(p, raw[:end]).replace("\r\n", "\n").split("\n")   # names a non-UTF-8 line
        raise input_error(p, _bad_row("\n".join(lines[first_line - 1:]), first_line, width))
    bad = ~np.isfinite(data)
    if bad.any():
        j = int(np.argmax(bad.any(axis=1)))
        raise input_error(p, f"line {first_line + j}: a NaN or infinite value (expected volts)")
    skip = data[:, 0] != np.arange(data.shape[0])
    if skip.any():
        j = int(np.argmax(skip))
        raise input_error(p, f"line {first_line + j}: sample {data[j, 0]:g} where sample {j} was "
                             "expected (the Sample column must count 0, 1, 2, ...)")
    stim = data[:, -1]
    off = (stim != 0) & (stim != 1)
    if off.any():
        j = int(np.argmax(off))
        raise input_error(p, f"line {first_line + j}: Stim is {stim[j]:g}; it must be 0 or 1")
    return data


def _line_end(raw: bytes, i: int) -> int:
    """The index just past the line that starts at byte ``i`` (len(raw) at the end)."""
    j = raw.find(b"\n", i)
    return len(raw) if j < 0 else j + 1


def read_ddf(path) -> DdfFile:
    """Read a DMC ``.ddf`` trial into SI units.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.ddf`` file (UTF-8, or UTF-16 with a byte-order mark).

    Returns
    -------
    DdfFile
        The channels in SI, the calibration, the comments and the protocol array.

    Raises
    ------
    ParameterError
        Naming the file, the line and what was expected: units the rig does
        not know, a missing section, a non-numeric value, a row of the wrong
        width, a Sample column that skips, a Stim that is not 0 or 1, no AI
        channel in mm or mN, or fewer (or more) samples than the program's
        Stop gives (``round(t_stop * fs) + 1``: a truncated file).
    """
    p = Path(path)
    regular_file(p, p)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise input_error(p, f"cannot be read ({exc.strerror})") from None
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):    # UTF-16: decoded whole (rare, slow)
        raw = decode_text(p, raw).encode("utf-8")
    elif raw[:3] == b"\xef\xbb\xbf":
        raw = raw[3:]
    mark = raw.find(b"\nTest Data in Volts:")
    head = decode_text(p, raw if mark < 0 else raw[:mark + 1]).replace("\r\n", "\n").split("\n")
    version, fs, refs = _header(p, head)
    cal, n = _calibration(p, head, 5)
    c = _find(p, head, n, "Test Comments:")
    pa = _find(p, head, c + 1, "Protocol Array:")
    comments = "\n".join(head[c + 1:pa]).strip("\n")
    actions, _ = _protocol(p, head, pa)
    if mark < 0:
        raise input_error(p, f"has no 'Test Data in Volts:' line after line {pa + 1} (a missing "
                             "section or a truncated file)")
    title_line = len(head)                       # line number of "Test Data in Volts:"
    i1 = _line_end(raw, mark + 1)
    i2 = _line_end(raw, i1)
    i3 = _line_end(raw, i2)
    if raw[i1:i2].strip() or i2 == i1:
        raise input_error(p, f"line {title_line + 1}: expected a blank line after 'Test Data in "
                             "Volts:'")
    want = "\t".join(("Sample", *CHANNELS, "Stim"))
    got = decode_text(p, raw[i2:i3]).rstrip()
    if got != want:
        raise input_error(p, f"line {title_line + 2}: expected the header {want!r}, got "
                             f"{got[:80]!r}")
    data = _table(p, raw, i3, title_line + 3)
    _check_length(p, actions, fs, data.shape[0], title_line + 2 + data.shape[0])
    volts = np.ascontiguousarray(data[:, 1:-1])
    length, force = _channel(cal, volts, "AI", "mm"), _channel(cal, volts, "AI", "mN")
    if length is None or force is None:
        raise input_error(p, f"line 8: needs an AI channel in 'mm' (length) and one in 'mN' "
                             f"(force), got units {', '.join(repr(x.units) for x in cal[:8])}")
    return DdfFile(p, version, fs, *refs, cal, comments, actions,
                   np.arange(data.shape[0]) / fs, length, force, data[:, -1].astype(np.int8),
                   _channel(cal, volts, "AO", "mm"), _channel(cal, volts, "AO", "mN"), volts)


def _check_length(p, actions, fs: float, n: int, last_line: int) -> None:
    stops = [k for k, a in enumerate(actions) if isinstance(a, Stop)]
    if not stops:
        return                                   # no Stop: nothing to check the length against
    t_stop = action_starts(actions)[stops[0]]
    want = event_sample(t_stop, fs)
    if n != want:
        raise input_error(p, f"line {last_line}: {n} samples, but the program's Stop (line "
                             f"{actions[stops[0]].line}) at {t_stop:.6f} s gives {want} "
                             "(round(t_stop * fs) + 1; a truncated file?)")

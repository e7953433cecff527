"""What every reader of recordings checks, and how it says so.

Each reader (rig NPZ/CSV/NWB files in :mod:`rig.io.recording`, a lab's CSV
and NWB files and arrays in :mod:`rig.io.inputs`) refuses a malformed input
with one :class:`~rig.errors.ParameterError` line that names the input first
(:func:`input_error`), and holds sample times to one rule
(:data:`TIME_UNIFORMITY`, :func:`first_off_grid`).

Examples
--------
>>> import numpy as np
>>> t = 12.5 + np.arange(1000) * 1e-3          # a lab clock need not start at 0
>>> start, interval = sample_grid(t)
>>> round(interval, 12), first_off_grid(t, start, interval) is None
(0.001, True)
>>> t[400] += 1e-6                               # a 1 us jitter at 1 kHz
>>> int(first_off_grid(t, start, interval))
400
"""

from __future__ import annotations

import os
import stat

import numpy as np

from rig.errors import ParameterError
from rig.model.params import Load

__all__ = ["COARSE_CLOCK_S", "MAX_INTERVAL_S", "MIN_SAMPLES", "TIME_UNIFORMITY", "check_interval",
           "check_overlap", "checked_samples", "decode_text", "first_off_grid", "grid_break",
           "input_error", "load_for", "regular_file", "sample_grid", "usable_load"]

#: Fewest samples a recording to identify from may have.
MIN_SAMPLES = 64
#: Longest sample interval of a lab recording, s (100 Hz): a muscle's twitch
#: rises in ~10-50 ms, and a clock in milliseconds read as seconds gives 1 s.
MAX_INTERVAL_S = 10e-3
#: Stimuli counted on samples this far apart (s) or further are placed up to half
#: an interval off, and the reader warns: at 2 ms (500 Hz; Table 1 muscle, three
#: loads, 64 s, 2 % noise, 12 seeds) ki was -1.17 % off and 1 of 60 95 %
#: intervals covered; with exact times +0.03 % and 57 of 60; at 1 ms (1 kHz, a
#: common lab clock) still -0.27 % and 11 of 30, against 30 of 30 with exact
#: times, so 1 ms itself warns.
COARSE_CLOCK_S = 1e-3
#: Sample times must lie on a uniform grid ``start + k * interval`` to this
#: fraction of the interval (1 ns at 1 kHz): a gap, a repeated sample or jitter
#: is an error, the round-off of a written time is not.
TIME_UNIFORMITY = 1e-6
#: Round-off allowed on top, as a fraction of the largest time (a time written
#: with 17 digits, or ``k * interval`` summed in float64, is off by ~1e-16 of it).
TIME_ROUND_OFF = 1e-12


def input_error(where, what: str, *, arguments=()) -> ParameterError:
    """The error of a malformed input: ``"{where}: {what}"``, one line.

    Parameters
    ----------
    where : str or os.PathLike
        The input as the user named it (a path, ``recording file 'r.npz'``,
        or an argument of :meth:`rig.io.input_recording.InputRecording.from_arrays`).
    what : str
        What is wrong, and what is allowed.
    arguments : sequence of str, optional
        The Python arguments ``what`` names (:class:`rig.errors.ParameterError`).

    Returns
    -------
    ParameterError
        To be raised by the caller.

    Examples
    --------
    >>> str(input_error("x.csv", "has no stimuli"))
    'x.csv: has no stimuli'
    """
    return ParameterError(f"{where}: {what}", arguments=arguments)


def regular_file(where, path) -> None:
    """Refuse anything but an existing regular file, without opening it.

    A FIFO, a device or a socket would block a reader (or never end), so
    :func:`os.stat` decides before any ``open``.

    Raises
    ------
    ParameterError
        ``{where}: does not exist`` / ``is a folder, not a file`` / ``is not a
        regular file ...``.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise input_error(where, "does not exist") from None
    except OSError as exc:
        raise input_error(where, f"cannot be read ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise input_error(where, "is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else
                "a socket" if stat.S_ISSOCK(st.st_mode) else "a device")
        raise input_error(where, f"is {kind}, not a regular file; save the recording to a file "
                                 "first")


def check_interval(where, interval_s: float, label: str) -> float:
    """``interval_s`` if it is a plausible sample interval (<= :data:`MAX_INTERVAL_S`).

    Parameters
    ----------
    where : str or os.PathLike
        The input, first in the message.
    interval_s : float
        Sample interval, s.
    label : str
        Where the interval came from (``"time_s"``, ``"fs_hz"``), for the message.

    Raises
    ------
    ParameterError
        A sample interval above 10 ms, with the likely cause (times in ms).
    """
    if interval_s > MAX_INTERVAL_S:
        raise input_error(where, f"{label} gives a sample interval of {interval_s:.6g} s "
                                 f"({1.0 / interval_s:.6g} Hz); allowed: <= "
                                 f"{MAX_INTERVAL_S * 1e3:g} ms (>= {1.0 / MAX_INTERVAL_S:g} Hz). "
                                 "Are the times in milliseconds? Give them in seconds")
    return interval_s


def check_overlap(where, stimulus_times_s, duration_s: float, stimuli_label: str,
                  force_label: str) -> None:
    """Refuse stimuli that mostly fall outside the force's record.

    Parameters
    ----------
    stimulus_times_s : array_like
        Stimulus times from the first sample, s.
    duration_s : float
        Record length, s: the force spans ``[0, duration_s)``.
    stimuli_label, force_label : str
        How the message names them.

    Raises
    ------
    ParameterError
        When fewer than half the stimuli lie within the record: the two
        clocks do not match (event times in ms, another clock's origin).
    """
    t = np.asarray(stimulus_times_s, dtype=float)
    if t.size == 0:
        return
    inside = int(np.count_nonzero((t >= 0.0) & (t < duration_s)))
    if 2 * inside < t.size:
        raise input_error(where, f"{stimuli_label} do not overlap the {force_label}: "
                                 f"{t.size - inside} of {t.size} lie outside its "
                                 f"{duration_s:.6g} s (they span {t.min():.6g} to "
                                 f"{t.max():.6g} s from its first sample); are the event "
                                 "times in ms, or on another clock?")


def sample_grid(t) -> tuple[float, float]:
    """The uniform grid through the first and the last sample time.

    Parameters
    ----------
    t : array_like
        Sample times, s (at least 2).

    Returns
    -------
    start_s, interval_s : float
        ``t[0]`` and ``(t[-1] - t[0]) / (len(t) - 1)``, s: the interval that
        does not depend on any one sample. ``interval_s <= 0`` when time does
        not increase.
    """
    t = np.asarray(t, dtype=float)
    return float(t[0]), float((t[-1] - t[0]) / (t.size - 1))


def first_off_grid(t, start_s: float, interval_s: float) -> int | None:
    """Index of the first sample time off the grid ``start + k * interval``.

    The one time-uniformity rule of the rig's readers: sample k must lie
    within ``TIME_UNIFORMITY * interval`` (plus ``TIME_ROUND_OFF`` of the
    largest time, for round-off) of ``start_s + k * interval_s``.

    Parameters
    ----------
    t : array_like
        Sample times, s.
    start_s, interval_s : float
        The grid, s: the one a file states (a rig recording: from 0, its
        ``sample_interval_s``), or :func:`sample_grid`'s.

    Returns
    -------
    int or None
        The first index off the grid, or None when every sample is on it.
    """
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return None
    dev = np.abs(t - (start_s + np.arange(t.size) * interval_s))
    tol = TIME_UNIFORMITY * abs(interval_s) + TIME_ROUND_OFF * max(abs(start_s),
                                                                   float(np.max(np.abs(t))))
    bad = ~(dev <= tol)                                # NaN is off the grid too
    return int(np.argmax(bad)) if bad.any() else None


def grid_break(t) -> int | None:
    """Index of the first sample whose step from the one before is not the others' step.

    :func:`first_off_grid` measured against :func:`sample_grid` names the
    first sample off a grid fitted through the first and last samples: one
    row repeated or dropped at 3000 tilts that grid, and the first sample off
    it is then row 2. The steps themselves say where the time grid breaks:
    the first whose length departs from the median step by more than
    :data:`TIME_UNIFORMITY` of it (plus :data:`TIME_ROUND_OFF` of the largest
    time, twice: a step is a difference of two times).

    Parameters
    ----------
    t : array_like
        Sample times, s (at least 2).

    Returns
    -------
    int or None
        ``k``: sample ``k`` is where the steps break (a repeat, a gap, a
        jitter of sample ``k``); None when every step is the median's.

    Examples
    --------
    >>> t = np.arange(5000) * 1e-3
    >>> int(grid_break(np.delete(t, 3000)))           # row 3001 (sample 3000) dropped
    3000
    >>> int(grid_break(np.insert(t, 3000, t[3000])))  # sample 3000 repeated
    3001
    """
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return None
    d = np.diff(t)
    step = float(np.median(d))
    tol = TIME_UNIFORMITY * abs(step) + 2 * TIME_ROUND_OFF * float(np.max(np.abs(t)))
    bad = ~(np.abs(d - step) <= tol)
    return int(np.argmax(bad)) + 1 if bad.any() else None


def decode_text(where, data: bytes) -> str:
    r"""A text file's bytes as text: UTF-8 (a byte-order mark allowed), or UTF-16 by its mark.

    Parameters
    ----------
    where : str or os.PathLike
        The file, first in the message.
    data : bytes
        Its contents.

    Raises
    ------
    ParameterError
        Naming what was found instead: the line and byte that are not UTF-8
        and the character they are in Latin-1 (``b"\xb5"`` is "µ": a file
        saved as Latin-1 or Windows-1252), or NUL bytes without a UTF-16 mark.

    Examples
    --------
    >>> decode_text("a.csv", "time_s\n".encode("utf-16"))
    'time_s\n'
    >>> decode_text("a.csv", "# µV\ntime_s\n".encode("latin-1"))
    Traceback (most recent call last):
    ...
    rig.errors.ParameterError: a.csv: is not UTF-8 at line 1 (byte 0xb5, 'µ' in Latin-1: ...
    """
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError as exc:
            raise input_error(where, f"starts with a UTF-16 byte-order mark but is not UTF-16 "
                                     f"(byte {exc.start}); save it as UTF-8") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        byte = data[exc.start]
        raise input_error(where, f"is not UTF-8 at line {line} (byte 0x{byte:02x}, "
                                 f"{bytes([byte]).decode('latin-1')!r} in Latin-1: a file "
                                 "saved as Latin-1 or Windows-1252?); save it as UTF-8") from None
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise input_error(where, f"holds NUL bytes (line {line}): UTF-16 without a byte-order "
                                 "mark, or not a text file; save it as UTF-8")
    return text


def checked_samples(where, force_N, stimulus_times_s, *, force_label: str,
                    stimuli_label: str, at: str = "row", base: int = 1):
    """The force and stimulus times of one input, after the checks every input passes.

    Parameters
    ----------
    where : str or os.PathLike
        The input, first in every message (a file, or a name for arrays).
    force_N, stimulus_times_s : array_like
        Force per sample (N) and stimulus times (s).
    force_label, stimuli_label : str
        How messages name them (``"force series"``, ``"force_N"``).
    at, base : str, int
        How messages count samples: ``"row"`` from 1 (files), ``"index"``
        from 0 (arrays).

    Returns
    -------
    force_N, stimulus_times_s : numpy.ndarray
        Contiguous float64 copies.

    Raises
    ------
    ParameterError
        ``{where}: ...``: not 1-D numbers, fewer than :data:`MIN_SAMPLES`
        samples, a NaN or infinite sample, no stimuli, a non-finite stimulus
        time.
    """
    force = _numbers(where, force_N, force_label, "forces in N")
    if force.size < MIN_SAMPLES:
        raise input_error(where, f"{force_label} has {force.size} samples; at least "
                                 f"{MIN_SAMPLES} are needed")
    bad = ~np.isfinite(force)
    if bad.any():
        raise input_error(where, f"{force_label} has a NaN or infinite sample "
                                 f"({at} {int(np.argmax(bad)) + base})")
    times = _numbers(where, stimulus_times_s, stimuli_label, "times in s")
    if times.size == 0:
        raise input_error(where, f"has no stimuli ({stimuli_label} is empty)")
    bad = ~np.isfinite(times)
    if bad.any():
        raise input_error(where, f"{stimuli_label} has a NaN or infinite time "
                                 f"({at} {int(np.argmax(bad)) + base})")
    return force, times


def _numbers(where, values, label: str, what: str) -> np.ndarray:
    try:
        raw = np.asarray(values)
        complex_ = np.iscomplexobj(raw)
        a = None if complex_ else np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise input_error(where, f"{label} must be a 1-D array of {what}; got "
                                 f"{type(values).__name__}") from None
    if a is None:
        raise input_error(where, f"{label} must be real {what}; got complex values (dtype "
                                 f"{raw.dtype})")
    if a.ndim == 0:
        raise input_error(where, f"{label} must be a 1-D array of {what}; got one "
                                 f"{type(values).__name__} ({values!r:.40})")
    if a.ndim != 1:
        raise input_error(where, f"{label} must be a 1-D array of {what}; got shape {a.shape}")
    return np.ascontiguousarray(a)


def usable_load(where, load: Load) -> Load:
    """``load`` if a transducer in series reads a force under it (ke > 0 or inf).

    Raises
    ------
    ParameterError
        ``{where}: bad load: ke = 0 N/m ...``: no transducer force (g = -ke x, Eq. 6).
    """
    if load.ke == 0.0:
        raise input_error(where, "bad load: ke = 0 N/m gives no transducer force (g = -ke x, "
                                 "Eq. 6); allowed: ke > 0 N/m or inf")
    return load


def load_for(where, ke: float | None, M: float | None = None, D: float | None = None) -> Load:
    """The load given for an input that carries none (a lab CSV, a foreign NWB file).

    Parameters
    ----------
    where : str or os.PathLike
        The input, first in every message.
    ke, M, D : float or None
        SI (N/m, kg, N*s/m; ke ``math.inf``: isometric); M and D default to 0.

    Returns
    -------
    Load

    Raises
    ------
    ParameterError
        ``{where}: ...``: no ke, a value out of range, or ke = 0.
    """
    if ke is None:
        raise input_error(where, "a lab recording carries no load; give ke (or 'ke' in the "
                                 "manifest table; 'inf' for isometric)", arguments=("ke",))
    M = 0.0 if M is None else M
    D = 0.0 if D is None else D
    try:
        load = Load(ke=ke, M=M, D=D)
    except ParameterError as exc:
        raise input_error(where, f"bad load: {exc}") from None
    return usable_load(where, load)

"""Write a trial as a DMC ``.ddf`` file, in DMC's layout line for line (issue 23).

The volts of each channel are ``SI / (scale * unit factor) - offset``, the
inverse of the reader's ``(V + offset) * scale`` (:mod:`rig.io.ddf`), printed
with 6 decimals as DMC prints them. With the default calibration a force
reads back within 0.5e-6 V * 500 mN/V = 0.25 uN and a length within 0.5 nm.

The file is written all or nothing: to a temporary file in the target's
folder, renamed when complete (:func:`rig.io.recording_files.atomic_file`);
a write that fails (a refused argument, a full disk) leaves no file, and an
old file of the same name as it was.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rig.errors import ParameterError
from rig.io.ddf_format import (
    CHANNELS,
    DEFAULT_CALIBRATION,
    TTL_HIGH_V,
    UNIT_TO_SI,
    SineWave,
    Stop,
    action_line,
    action_starts,
    event_sample,
)
from rig.io.recording_files import atomic_file

__all__ = ["write_ddf"]

#: Rows formatted at a time (bounds the memory of one formatting step).
_CHUNK = 100_000
#: The largest |volts| the format's fixed 6-decimal columns are written with here.
_MAX_V = 1e6


def _column(name: str, values, n: int) -> np.ndarray:
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.size != n:
        raise ParameterError(f"{name} has {a.size} samples, length_m has {n}; they must match",
                             arguments=(name, "length_m"))
    if not np.isfinite(a).all():
        raise ParameterError(f"{name} has a NaN or infinite value (sample "
                             f"{int(np.argmax(~np.isfinite(a)))}); allowed: finite values",
                             arguments=(name,))
    return a


def _volts(name: str, si: np.ndarray, cal) -> np.ndarray:
    factor = UNIT_TO_SI.get(cal.units)
    if factor is None or cal.scale == 0:
        raise ParameterError(f"calibration of {cal.channel} ({cal.units!r}, scale {cal.scale}) "
                             f"cannot carry {name}; it needs units mm or mN and a scale != 0",
                             arguments=("calibration", name))
    v = si / (cal.scale * factor) - cal.offset_V
    if np.abs(v).max(initial=0.0) > _MAX_V:
        raise ParameterError(f"{name} gives {np.abs(v).max():.3g} V on {cal.channel}; allowed: "
                             f"|V| <= {_MAX_V:g} (a value in the wrong unit?)", arguments=(name,))
    return v


def _channel_of(cal, kind: str, unit: str) -> int | None:
    for k, c in enumerate(cal):
        if c.channel.startswith(kind) and c.units == unit:
            return k
    return None


def _with_stop(protocol, fs: float, n: int):
    """The protocol ending in a Stop that gives ``n`` samples (added where there is none)."""
    stops = [k for k, a in enumerate(protocol) if isinstance(a, Stop)]
    if stops:
        t = action_starts(protocol)[stops[0]]
        if event_sample(t, fs) != n:
            raise ParameterError(f"protocol's Stop at {t:.6f} s gives {event_sample(t, fs)} "
                                 f"samples (round(t * fs) + 1), length_m has {n}",
                                 arguments=("protocol", "length_m"))
        return protocol
    starts = action_starts(protocol)
    last = 0.0
    if protocol:
        a = protocol[-1]
        last = starts[-1] + (a.duration_s if isinstance(a, SineWave) else 0.0)
    wait = round((n - 1) / fs - last, 6)
    if wait < 0 or event_sample(last + wait, fs) != n:
        raise ParameterError(f"protocol runs to {last:.6f} s, past the {n} samples of length_m at "
                             f"{fs:g} Hz", arguments=("protocol", "length_m"))
    return (*protocol, Stop(wait))


def write_ddf(path, *, sample_frequency_hz: float, length_m, force_N, stimulus,
              commanded_length_m=None, commanded_force_N=None, protocol=(),
              comments: str = "", calibration=DEFAULT_CALIBRATION, channels=None) -> Path:
    """Write a trial as a DMC ``.ddf`` file that :func:`rig.io.ddf.read_ddf` reads back.

    Parameters
    ----------
    path : str or os.PathLike
        Where to write.
    sample_frequency_hz : float
        fs, Hz; sample ``k`` is at ``k / fs``.
    length_m, force_N : array_like
        Measured length (m) and force (N), one value per sample: the first AI
        channel in mm and the first in mN.
    stimulus : array_like of int
        0 or 1 per sample: the ``Stim`` column, and the ``TTL`` monitor's
        volts (:data:`~rig.io.ddf_format.TTL_HIGH_V` while high).
    commanded_length_m, commanded_force_N : array_like, optional
        The AO channels in mm and mN, m and N (zeros where not given).
    protocol : sequence of actions
        The protocol array (:mod:`rig.io.ddf_format`). A final ``Stop`` is
        added where it has none, timed to give the samples written.
    comments : str
        Test comments (several lines allowed; none may be ``Protocol Array:``).
    calibration : sequence of Calibration
        One per channel of :data:`~rig.io.ddf_format.CHANNELS`.
    channels : dict, optional
        More channels to carry, name (``AI3`` ... ``AI7``) -> values in SI (m
        or N, by that channel's units ``mm`` or ``mN``). The reader takes the
        first AI channel in mm and the first in mN as the length and force, so
        these do not replace ``length_m`` and ``force_N``.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ParameterError
        Arrays of different lengths, a stimulus not 0 or 1, non-finite values,
        a calibration without the channels needed, a Stop that does not give
        the samples written, a comment line that is a section title.
    """
    fs = float(sample_frequency_hz)
    if not (math.isfinite(fs) and fs > 0):
        raise ParameterError(f"sample_frequency_hz = {sample_frequency_hz} Hz; allowed: > 0",
                             arguments=("sample_frequency_hz",))
    cal = tuple(calibration)
    if tuple(c.channel for c in cal) != CHANNELS:
        raise ParameterError(f"calibration must have one entry per channel {', '.join(CHANNELS)}",
                             arguments=("calibration",))
    length = np.asarray(length_m, dtype=float).reshape(-1)
    n = length.size
    if n < 1:
        raise ParameterError("length_m has no samples; allowed: >= 1", arguments=("length_m",))
    stim = _column("stimulus", stimulus, n)
    if not np.isin(stim, (0, 1)).all():
        raise ParameterError("stimulus must be 0 or 1 at each sample", arguments=("stimulus",))
    volts = np.zeros((n, len(CHANNELS)))
    arrays = (("length_m", length, "AI", "mm"), ("force_N", force_N, "AI", "mN"),
              ("commanded_length_m", commanded_length_m, "AO", "mm"),
              ("commanded_force_N", commanded_force_N, "AO", "mN"))
    for name, values, kind, unit in arrays:
        if values is None:
            continue
        k = _channel_of(cal, kind, unit)
        if k is None:
            raise ParameterError(f"calibration has no {kind} channel in {unit!r} for {name}",
                                 arguments=("calibration", name))
        volts[:, k] = _volts(name, _column(name, values, n), cal[k])
    taken = {cal[k].channel for k in (_channel_of(cal, "AI", "mm"), _channel_of(cal, "AI", "mN"),
                                      _channel_of(cal, "AI", "TTL")) if k is not None}
    for ch, values in (channels or {}).items():
        if ch not in CHANNELS or ch in taken or not ch.startswith("AI"):
            raise ParameterError(f"channels has {ch!r}; allowed: an AI channel other than the "
                                 "length, force and TTL ones (AI3 ... AI7)",
                                 arguments=("channels",))
        k = CHANNELS.index(ch)
        volts[:, k] = _volts(f"channels[{ch!r}]", _column(f"channels[{ch!r}]", values, n), cal[k])
    ttl = _channel_of(cal, "AI", "TTL")
    if ttl is not None:
        volts[:, ttl] = stim * TTL_HIGH_V
    for line in comments.splitlines():
        if line.strip() in ("Protocol Array:", "Test Comments:", "Test Data in Volts:"):
            raise ParameterError(f"comments has a line {line.strip()!r}, a section title of the "
                                 "format", arguments=("comments",))
    program = _with_stop(tuple(protocol), fs, n)
    head = ["DMCv5.3 Data File", f"Sample Frequency (Hz): {fs:.10g}",
            "Reference Area: NaN sq. mm", "Reference Force: NaN mN", "Reference Length: NaN mm",
            "Calibration Data:", "\t".join(("Channel", *CHANNELS)),
            "\t".join(("Units", *(c.units for c in cal))),
            "\t".join(("Scale (units/V)", *(f"{c.scale:.6f}" for c in cal))),
            "\t".join(("Offset (volts)", *(f"{c.offset_V:.6f}" for c in cal))),
            "\t".join(("TADs", *(f"{c.tads:.6f}" for c in cal))),
            "Test Comments:", comments.strip("\n"), "", "Protocol Array:", "",
            *(action_line(a) for a in program), "", "", "Test Data in Volts:", "",
            "\t".join(("Sample", *CHANNELS, "Stim"))]
    row = "%d" + "\t%.6f" * len(CHANNELS) + "\t%d\n"
    p = Path(path)
    with atomic_file(p, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(head) + "\n")
        for s in range(0, n, _CHUNK):
            e = min(n, s + _CHUNK)
            table = np.column_stack((np.arange(s, e), volts[s:e], stim[s:e]))
            fh.write((row * (e - s)) % tuple(table.ravel()))
    return p

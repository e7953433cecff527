"""A rig recording as a DMC ``.ddf`` trial file, and back (``Recording.save("x.ddf")``, ``load``).

The file (:func:`rig.io.ddf_write.write_ddf`, read by :func:`rig.io.ddf.read_ddf`
and by the lab's tools) holds, per sample:

* ``AI0`` the length change ``x_m`` (mm) and ``AI1`` the force the transducer
  reads, ``g_N`` (mN; on the lever the muscle's force at the lever), the
  channels a lab's tool reads as length and force (workloopR: Position, Force);
* ``AI2`` the stimulus monitor (``TTL``, 5 V while Stim is 1); ``Stim`` 1 on
  every sample with one or more stimuli (the count is lost there: the exact
  times are in rig-meta, from which :func:`read_recording_ddf` restores the
  counts);
* ``AI3`` the muscle's own force ``f_N`` (mN), ``AI4`` ``x1_m`` (mm), ``AI5``
  ``active_N`` (mN): channels the public files leave unused and the lab's
  tools skip, here so that every column of the recording comes back;
* ``AO0`` the commanded length (mm) for a lever recording in length mode (then
  ``x_m`` itself); otherwise AO0 and AO1 are unused channels (no units).

The rig's sample k is the file's sample k + 1
(:data:`~rig.io.recording_ddf_program.LEAD_SAMPLES`): sample 0 repeats the rig's
sample 0 (the state the run starts from) with Stim 0, so that every event of
the protocol array lands where DMC puts it, on round(t fs) + 1.
:mod:`rig.io.recording_ddf_program` writes the protocol array.

Calibration: each channel's scale (units/V) is the smallest of 1, 2, 5 x 10^k,
and at least :data:`MIN_SCALE`, that keeps its largest |value| within
+-:data:`FULL_SCALE_V`; offsets 0. The peak then reads 4 to 10 V (above
0.001 units), and the 6 printed decimals give each value within
0.5e-6 V x scale of the rig's: at most 1.25e-7 of the channel's peak (5e-8 of
the +-10 V range). Time is k / fs.

The Test Comments say in words what was run and end with one line
``rig-meta: {json}``: the recording's full meta (provenance, the muscle's and
the load's parameters in SI, the stimulus times, the lever's program), so
that :func:`read_recording_ddf` gives back the meta and parameters exactly. No
comment line holds the word "Protocol" (workloopR takes the first line that
does as the protocol array's title; in the JSON it is written ``\\u0050rotocol``,
the same string). A ``.ddf`` without a rig-meta line is a lab's file: refused
here, with where to go.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from rig.errors import ParameterError
from rig.io.checks import input_error
from rig.io.ddf import read_ddf
from rig.io.ddf_format import CHANNELS, Calibration
from rig.io.ddf_write import write_ddf
from rig.io.recording_ddf_program import LEAD_SAMPLES, recording_program
from rig.io.recording_files import parse_meta

__all__ = ["FULL_SCALE_V", "LAYOUT", "META_PREFIX", "MIN_SCALE", "channel_scale",
           "read_recording_ddf", "write_recording_ddf"]

#: The Test Comments line that holds the recording's meta.
META_PREFIX = "rig-meta: "
#: (channel, column, units) of each column written.
LAYOUT = (("AI0", "x_m", "mm"), ("AI1", "g_N", "mN"), ("AI3", "f_N", "mN"),
          ("AI4", "x1_m", "mm"), ("AI5", "active_N", "mN"))
#: The largest |volts| a channel is scaled to, V (the +-10 V of the DMC's inputs).
FULL_SCALE_V = 10.0
#: The smallest scale chosen, units/V: 6 decimals print it exactly (1 um/V, 1 uN/V).
MIN_SCALE = 1e-3
#: The TTL monitor's scale, as in the public files (units/V).
_TTL_SCALE = 0.2
_WORDS = {"x_m": "length x", "g_N": "force at the transducer g", "f_N": "muscle force f = ki*x2",
          "x1_m": "x1, the parallel group's length", "active_N": "active state"}


def channel_scale(values_si, factor: float = 1e-3) -> float:
    """The scale, units/V, that puts ``values_si`` (m or N) within +-FULL_SCALE_V (module docstring).

    Examples
    --------
    >>> channel_scale([0.0, 0.3]), channel_scale([-1e-3]), channel_scale([0.0])
    (50.0, 0.1, 1.0)
    """
    peak = float(np.max(np.abs(np.asarray(values_si, dtype=float)), initial=0.0)) / factor
    if not (math.isfinite(peak) and peak > 0):
        return 1.0
    need = peak / FULL_SCALE_V
    e = math.floor(math.log10(need))
    for k in (e - 1, e, e + 1):
        for m in (1, 2, 5):
            s = float(f"{m}e{k}")               # the decimal itself: prints and reads back exactly
            if s >= need * (1 - 1e-12):
                return max(s, MIN_SCALE)
    return max(float(f"1e{e + 2}"), MIN_SCALE)


def _calibration(columns: dict, commanded: bool) -> tuple:
    cal = {ch: Calibration(ch, "", 0.0, 0.0) for ch in CHANNELS}
    cal["AI2"] = Calibration("AI2", "TTL", _TTL_SCALE, 0.0)
    for ch, col, unit in LAYOUT:
        cal[ch] = Calibration(ch, unit, channel_scale(columns[col]), 0.0)
    if commanded:
        cal["AO0"] = Calibration("AO0", "mm", cal["AI0"].scale, 0.0)
    return tuple(cal[ch] for ch in CHANNELS)


def _lead(a) -> np.ndarray:
    a = np.asarray(a)
    return np.concatenate([a[:LEAD_SAMPLES], a])


def write_recording_ddf(path, *, meta: dict, columns: dict, protocol=None) -> Path:
    """Write a recording's columns and meta as a ``.ddf`` trial (module docstring), all or nothing.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    meta : dict
        The full meta (:meth:`rig.io.recording.Recording.full_meta`).
    columns : dict of numpy.ndarray
        The columns of :data:`rig.io.recording.COLUMNS`.
    protocol : sequence of actions, optional
        The protocol array to write instead of the one read from the meta
        (a replayed lab program), without its ``Stop``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ParameterError
        A recording with no samples, a program the format's printed
        precision would move (:func:`rig.io.recording_ddf_program.recording_program`),
        a protocol whose Stop would not give the samples.
    """
    counts = np.asarray(columns["stimulus_counts"])
    if counts.size < 1:
        raise ParameterError("the recording has no samples; a .ddf file needs >= 1",
                             arguments=("columns",))
    prog = recording_program(meta, columns)
    actions = prog.actions if protocol is None else tuple(protocol)
    cal = _calibration(columns, prog.commanded_length)
    used = [f"{ch} {_WORDS[col]} ({unit})" for ch, col, unit in LAYOUT]
    used.insert(2, "AI2 stimulus monitor (TTL)")
    if prog.commanded_length:
        used.append("AO0 the lever's commanded length (mm)")
    name = meta.get("name") or "recording"
    comments = [f"rig: a rig recording ({name}; engine {meta.get('engine', 'mujoco')}, "
                f"rig {meta.get('rig_version', '?')}), not a lab's trial",
                "rig: channels " + ", ".join(used),
                f"rig: sample k is the rig's sample k - {LEAD_SAMPLES}; sample 0 repeats the "
                "rig's sample 0 with Stim 0 (DMC's timing: an event programmed at t lands on "
                "sample round(t*fs) + 1)",
                *prog.comments]
    # workloopR finds the protocol array as the first line after the comments that holds
    # "Protocol": no comment line may (in the JSON, as the string escape \u0050)
    comments = [c.replace("Protocol", "protocol") for c in comments]
    comments.append(META_PREFIX + json.dumps(meta).replace("Protocol", "\\u0050rotocol"))
    x = _lead(columns["x_m"])
    return write_ddf(path, sample_frequency_hz=1.0 / float(meta["sample_interval_s"]),
                     length_m=x, force_N=_lead(columns["g_N"]),
                     stimulus=np.concatenate([np.zeros(LEAD_SAMPLES, np.int8),
                                              (counts > 0).astype(np.int8)]),
                     commanded_length_m=x if prog.commanded_length else None,
                     protocol=actions, comments="\n".join(comments), calibration=cal,
                     channels={ch: _lead(columns[col]) for ch, col, _ in LAYOUT[2:]})


def _meta_of(name: str, comments: str) -> dict:
    lines = [ln for ln in comments.splitlines() if ln.startswith(META_PREFIX)]
    if not lines:
        raise input_error(name, "is a .ddf file without a 'rig-meta:' line in its Test Comments: "
                                "a lab's trial, not a rig recording; read it with "
                                "rig.io.ddf.read_ddf, or analyse it with rig analyze")
    if len(lines) > 1:
        raise input_error(name, f"has {len(lines)} 'rig-meta:' lines in its Test Comments; a rig "
                                ".ddf file has one")
    return parse_meta(name, lines[0][len(META_PREFIX):])


def _counts(name: str, meta: dict, n: int) -> np.ndarray:
    """Stimuli per sample from rig-meta's times (the rig's rule: nearest step, steps // average)."""
    try:
        dt, avg = float(meta["dt_s"]), int(meta["average_steps"])
        times = np.asarray(meta["stimulus_times_s"], dtype=float).reshape(-1)
    except (KeyError, TypeError, ValueError) as exc:
        raise input_error(name, f"its rig-meta lacks or has a bad dt_s, average_steps or "
                                f"stimulus_times_s ({exc})") from None
    if not (dt > 0 and avg >= 1 and np.all(np.isfinite(times))):
        raise input_error(name, "its rig-meta has dt_s <= 0, average_steps < 1 or a non-finite "
                                "stimulus time")
    sample = np.floor(times / dt + 0.5).astype(np.int64) // avg
    inside = sample[(sample >= 0) & (sample < n)]   # one outside: validated() names it
    return np.bincount(inside, minlength=n).astype(np.int64)


def read_recording_ddf(path, name: str) -> tuple[dict, dict]:
    """(meta, columns) of a ``.ddf`` file the rig wrote, for :func:`rig.io.recording.validated`.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    name : str
        The file as messages name it.

    Returns
    -------
    meta : dict
        rig-meta, as written.
    columns : dict of numpy.ndarray
        The columns; each within 0.5e-6 V x its channel's scale of the values
        written (time ``k / fs`` from the meta's interval; the counts from
        the meta's stimulus times, checked against the Stim column).

    Raises
    ------
    ParameterError
        Whatever :func:`rig.io.ddf.read_ddf` refuses; no or several rig-meta
        lines (a lab's file: use :func:`rig.io.ddf.read_ddf` or ``rig
        analyze``); a calibration, sample frequency or Stim column that
        disagrees with what the rig writes.
    """
    dd = read_ddf(path)
    meta = _meta_of(name, dd.comments)
    try:
        interval = float(meta["sample_interval_s"])
    except (KeyError, TypeError, ValueError):
        raise input_error(name, "its rig-meta lacks a numeric sample_interval_s") from None
    if not (interval > 0 and abs(dd.sample_frequency_hz * interval - 1.0) <= 1e-9):
        # 1e-9: the frequency is printed to 10 digits (relative error <= 5e-11)
        raise input_error(name, f"its sample frequency {dd.sample_frequency_hz:.10g} Hz is not "
                                f"1 / rig-meta's sample_interval_s = {interval!r} s")
    n = dd.n_samples - LEAD_SAMPLES
    if n < 1:
        raise input_error(name, f"has {dd.n_samples} samples; a rig .ddf file has its lead "
                                f"sample and >= 1 more")
    cols = {"time_s": np.arange(n) * interval}
    for ch, col, unit in LAYOUT:
        c = dd.calibration[CHANNELS.index(ch)]
        if c.units != unit:
            raise input_error(name, f"line 8: {ch} has units {c.units!r}; a rig .ddf file has "
                                    f"{col} there in {unit!r}")
        cols[col] = (dd.volts[LEAD_SAMPLES:, CHANNELS.index(ch)] + c.offset_V) * c.scale * 1e-3
    counts = _counts(name, meta, n)
    off = np.flatnonzero((counts > 0) != (dd.stimulus[LEAD_SAMPLES:] != 0))
    if off.size:
        k = int(off[0])
        raise input_error(name, f"its Stim column at sample {k + LEAD_SAMPLES} is "
                                f"{int(dd.stimulus[k + LEAD_SAMPLES])}, but rig-meta's stimulus "
                                f"times put {int(counts[k])} stimuli there (an edited file?)")
    cols["stimulus_counts"] = counts
    return meta, {c: cols[c] for c in ("time_s", "g_N", "f_N", "x_m", "x1_m", "active_N",
                                       "stimulus_counts")}

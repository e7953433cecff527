"""What a rig recording ran, as a DMC protocol array (the lab's action names) and comment lines.

Read from the recording's meta (its ``lever`` program, its stimulus kind and
times), for :mod:`rig.io.recording_ddf`:

* a lever work loop (``meta["lever"]["program"]["protocol"] == "workloop"``):
  ``Stimulus-Train`` at 0 (offset t0 + o, the pulse rate, ``pulses`` per
  train, one train per cycle: train rate = f), ``Sine Wave`` at t0 (f, A in mm,
  the cycles), the all-zero ``Stimulus-Train`` that ends the stimulation at
  the sine's end, then ``Stop``: the layout of workloopR's ``workloop.ddf``;
  a passive work loop (no pulses) has the sine alone;
* one stimulus: ``Stimulus-Twitch`` with its delay;
* a regular train (``t_k = t_0 + k/rate`` within half a step, the rate from
  the meta): ``Stimulus-Tetanus`` (delay t_0, the rate, duration T with
  floor(rate T) = the pulses);
* anything else (a Poisson or irregular train): no stimulus action; the
  ``Stim`` column carries it, and a comment says so.

Every pulse is one sample wide (the rig's stimuli are impulses): width 1/fs.
The rig's sample k is the file's sample k + 1 (:data:`LEAD_SAMPLES`): DMC puts
an event programmed at t on sample round(t fs) + 1
(:func:`rig.io.ddf_format.event_sample`), one after the rig's nearest sample.
The actions are checked against the recording's own stimulated samples
(:func:`expected_pulse_samples`); where they would not give those samples (a
train on an averaged record, a tie in the rounding) the stimulus actions are
left out and the comment says the Stim column carries the stimulus.
rig.protocols.ddf_program (not importable from rig.io) is the program's full
reading; the tests hold these actions to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError
from rig.io.ddf_format import (
    SineWave,
    Tetanus,
    Train,
    Twitch,
    action_line,
    action_starts,
    event_sample,
    parse_action,
)

__all__ = ["DdfProgram", "LEAD_SAMPLES", "expected_pulse_samples", "recording_program"]

#: Rows the file has before the rig's sample 0 (a copy of it, Stim 0): DMC's one-sample delay.
LEAD_SAMPLES = 1
#: Added to rate * T before the floor (as rig.protocols.trains.COUNT_SLACK), pulses.
_COUNT_SLACK = 1e-9


@dataclass(frozen=True)
class DdfProgram:
    """A recording's protocol array and what the comments say about it.

    Attributes
    ----------
    actions : tuple
        The protocol array without its final ``Stop`` (the writer adds it).
    comments : tuple of str
        One line each, ``rig: ...``.
    commanded_length : bool
        Whether ``x_m`` is the lever's command (length mode on the ideal lever:
        AO0 carries it). With a lever bandwidth (``lever_bandwidth_hz`` in the
        lever meta) ``x_m`` is the length the muscle saw, not the command: AO0
        is left unused and a comment says the command is the program in rig-meta.
    """

    actions: tuple
    comments: tuple
    commanded_length: bool


def _train_pulses(a: Train, t0: float, end: float) -> list[float]:
    """A train action's nominal pulse times, s (trains repeat until ``end``)."""
    out, m = [], 0
    while a.pulses and m < 1_000_000:
        first = t0 + a.offset_s + m / a.train_rate_hz
        if first >= end:
            break
        out += [first + j / a.pulse_rate_hz for j in range(a.pulses)
                if first + j / a.pulse_rate_hz < end]
        m += 1
    return out


def expected_pulse_samples(actions, fs: float) -> np.ndarray:
    """The file samples on which the stimulus actions this module writes put a pulse, sorted, unique.

    Only the forms :func:`recording_program` writes: a twitch, a tetanus of
    ``duration`` with floor(rate * duration) pulses, and trains that end at
    the next action (the all-zero train).
    """
    starts = action_starts(actions)
    times = []
    for k, (a, t) in enumerate(zip(actions, starts)):
        if isinstance(a, Twitch):
            times.append(t + a.delay_s)
        elif isinstance(a, Tetanus):
            n = int(math.floor(a.rate_hz * a.duration_s + _COUNT_SLACK))
            times += [t + a.delay_s + i / a.rate_hz for i in range(n)]
        elif isinstance(a, Train) and a.pulses:
            end = next(s for b, s in zip(actions[k + 1:], starts[k + 1:])
                       if isinstance(b, Train))
            times += _train_pulses(a, t, end)
    return np.unique(np.array([event_sample(t, fs) for t in times], dtype=np.int64))


def _regular_rate(times: np.ndarray, rate, dt: float):
    """``rate`` if the times are t_0 + k/rate within half a step (+ float slack), else None."""
    if rate is None or times.size < 2:
        return None
    try:
        r = float(rate)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(r) and r > 0):
        return None
    nominal = times[0] + np.arange(times.size) / r
    return r if np.all(np.abs(times - nominal) <= 0.5 * dt * (1 + 1e-9) + 1e-12) else None


def _workloop(p: dict, width: float) -> list:
    f, amplitude, t0 = float(p["cycle_frequency_hz"]), float(p["amplitude_m"]), float(p["t0_s"])
    offsets = [float(o) for o in p.get("stim_offsets_s") or []]
    sine = SineWave(t0, f, amplitude, int(p["cycles"]))
    if not offsets:
        return [sine]
    rate = float(p["stim_rate_hz"])
    train = Train(0.0, t0 + offsets[0], rate, width, len(offsets), f)
    return [train, sine, Train(0.0, 0.0, 0.0, 0.0, 0, 0.0)]


def _stimulus_action(meta: dict, program: dict, times: np.ndarray, counts, interval: float,
                     dt: float, width: float):
    """(action or None, what the stimulus is in words)."""
    if times.size == 0:
        return None, "no stimulus"
    if times.size == 1 and np.count_nonzero(counts) == 1:
        k = int(np.flatnonzero(counts)[0])
        return Twitch(0.0, k * interval, width), f"one stimulus at {times[0]:.9g} s"
    rate = meta.get("rate_hz") if meta.get("stimulus_kind") == "regular" else None
    rate = rate if rate is not None else program.get("rate_hz")
    r = _regular_rate(times, rate, dt)
    if r is None:
        return None, str(meta.get("stimulus") or f"{times.size} stimuli")
    n = times.size
    T = program.get("train_duration_s")
    T = float(T) if T is not None and math.floor(r * float(T) + _COUNT_SLACK) == n else n / r
    return Tetanus(0.0, float(times[0]), r, width, T), f"a tetanus of {n} pulses at {r:g} Hz"


def _mode_comment(meta: dict, lever, program: dict, fs: float) -> str | None:
    if lever is None:
        return ("rig: isometric (the length held at L0, x = 0)"
                if (meta.get("load_si") or {}).get("ke", 0.0) is None else None)
    mode = str(lever.get("mode", ""))
    name = program.get("protocol", meta.get("name", ""))
    if "force" in mode:
        r = int(lever.get("release_step", 0))
        clamp = program.get("clamp_force_N")
        at = "" if clamp is None else f" at {1e3 * float(clamp):.6g} mN"
        return (f"rig: {name}: length mode (x held) to file sample {r + LEAD_SAMPLES - 1}, "
                f"then a force clamp{at} from file sample {r + LEAD_SAMPLES} on; the force "
                "command is not in the file (AO0 and AO1 are 0)")
    if name != "workloop":
        return (f"rig: {name}: the lever's length program is on AO0 (the commanded length); "
                "the protocol array has no action for it")
    return None


def recording_program(meta: dict, columns: dict) -> DdfProgram:
    """The protocol array and comment lines of a rig recording (module docstring).

    Parameters
    ----------
    meta : dict
        The recording's full meta (:meth:`rig.io.recording.Recording.full_meta`).
    columns : dict of numpy.ndarray
        Its columns (``stimulus_counts`` is used).

    Returns
    -------
    DdfProgram

    Raises
    ------
    ParameterError
        A program whose times the format's printed precision (waits to 1 us,
        parameters to 10 digits) would move to other samples.
    """
    interval, dt = float(meta["sample_interval_s"]), float(meta["dt_s"])
    fs = 1.0 / interval
    width = interval                                  # one sample: the rig's impulse
    counts = np.asarray(columns["stimulus_counts"])
    times = np.sort(np.asarray(meta.get("stimulus_times_s", []), dtype=float))
    lever = meta.get("lever") if isinstance(meta.get("lever"), dict) else None
    program = (lever or {}).get("program") or meta.get("program") or {}
    program = program if isinstance(program, dict) else {}
    comments = []
    try:
        actions = (_workloop(program, width)
                   if program.get("protocol") == "workloop" and lever is not None else None)
    except (KeyError, TypeError, ValueError):      # a program without the work loop's keys
        actions = None
    if actions is not None:
        what = f"a work loop's train, {times.size} pulses" if times.size else "no stimulus"
    else:
        a, what = _stimulus_action(meta, program, times, counts, interval, dt, width)
        actions = [] if a is None else [a]
    stim_actions = [a for a in actions if not isinstance(a, SineWave)]
    want = np.flatnonzero(counts) + LEAD_SAMPLES
    if stim_actions and not np.array_equal(expected_pulse_samples(actions, fs), want):
        actions = [a for a in actions if isinstance(a, SineWave)]
        comments.append(f"rig: the stimulus ({what}) does not fall on the samples a DMC program "
                        "would put it on; it is in the Stim column only")
    elif times.size and not stim_actions:
        comments.append(f"rig: the stimulus ({what}) is in the Stim column only; the protocol "
                        "array has no train action for it")
    if np.any(counts > 1):
        comments.append(f"rig: {int(np.sum(counts > 1))} samples hold more than one stimulus "
                        "(Stim is 1 there; the counts and times are in rig-meta)")
    mode = _mode_comment(meta, lever, program, fs)
    if mode:
        comments.append(mode)
    if lever is not None and lever.get("lever_bandwidth_hz") is not None:
        comments.append(f"rig: the lever follows its command through a "
                        f"{float(lever['lever_bandwidth_hz']):g} Hz servo; AI0 is the length "
                        "the muscle saw, the command is the program in rig-meta (AO0 unused)")
    _check_printed(actions, fs)
    return DdfProgram(tuple(actions), tuple(comments),
                      commanded_length=(lever is not None and lever.get("mode") == "length"
                                        and lever.get("lever_bandwidth_hz") is None))


def _check_printed(actions, fs: float) -> None:
    """Refuse a program whose printed lines would land its events on other samples."""
    printed = [parse_action("protocol", 0, action_line(a)) for a in actions]
    for a, s, t in zip(actions, action_starts(actions), action_starts(printed)):
        if event_sample(s, fs) != event_sample(t, fs):
            raise ParameterError(f"the {type(a).__name__} action at {s!r} s prints as "
                                 f"{action_line(a)!r}, which starts on another sample at "
                                 f"{fs:g} Hz; allowed: start times on the microsecond",
                                 arguments=("meta",))
    if expected_pulse_samples(actions, fs).tolist() != \
            expected_pulse_samples(printed, fs).tolist():
        raise ParameterError("the stimulus actions as printed (10 digits) put pulses on other "
                             f"samples at {fs:g} Hz than the recording's", arguments=("meta",))

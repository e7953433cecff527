"""When a ``.ddf`` file's protocol array puts its events, in samples (issue 23).

The rules, as the public DMC files show them (:mod:`rig.io.ddf_format` has the
list's own timing):

* an action's wait counts from the start of the action before it, and a
  ``Sine Wave`` holds the list for its cycles;
* every programmed event lands one sample after its nominal time: an event at
  t lands on sample round(t * fs) + 1 (the tetanus programmed at 0.1 s at 10 kHz
  has its first pulse on sample 1001; a sine at 0.010 s starts on sample 101);
* pulses follow at the nearest sample of each k/rate: pulse k of a tetanus at
  delay + k/rate, pulse j of train m at offset + m/train_rate + j/pulse_rate,
  each landing one sample after, as above;
* a tetanus has floor(rate x duration) pulses (:func:`rig.protocols.trains.pulse_count`:
  275 Hz for 0.081 s gives 22);
* a train's offset counts from its own action (not from a sine started after
  it), and its trains repeat until the next action on the same port (an
  all-zero train ends them) or the Stop;
* a pulse is round(width * fs) samples wide (0.2 ms at 10 kHz: 2);
* the sine runs from its start sample s0 to s0 + round(cycles / f * fs), the
  command A sin(2 pi f (k - s0) / fs), lengthening first;
* the file holds the samples before the Stop's: round(t_stop * fs) + 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rig.errors import ParameterError
from rig.io.ddf_format import SineWave, Stop, Tetanus, Train, Twitch, action_starts, event_sample
from rig.protocols.trains import pulse_count

__all__ = ["DdfEvents", "program_events", "sine_at", "sine_command", "stimulus_channel"]


@dataclass(frozen=True, eq=False)
class DdfEvents:
    """The programmed events of a protocol array.

    Attributes
    ----------
    action_start_s : tuple of float
        Each action's nominal start, s.
    action_sample : tuple of int
        The sample each action's start lands on.
    pulse_s : ndarray
        Nominal pulse times, s, in order.
    pulse_sample : ndarray of int
        The sample each pulse starts on.
    pulse_width_samples : ndarray of int
        Each pulse's width, samples.
    sines : tuple of (SineWave, int, int)
        Each sine with its first and last sample.
    stop_sample : int or None
        The Stop's sample: the number of samples the file holds (None: no Stop).
    pulse_action : ndarray of int
        The index in the protocol array of the action each pulse comes from.
    """

    action_start_s: tuple
    action_sample: tuple
    pulse_s: np.ndarray
    pulse_sample: np.ndarray
    pulse_width_samples: np.ndarray
    sines: tuple
    stop_sample: int | None
    pulse_action: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _end_of(actions, starts, k: int) -> float:
    """When the train of action ``k`` stops: the next action on its port, or the Stop."""
    port = actions[k].port
    for a, t in zip(actions[k + 1:], starts[k + 1:]):
        if isinstance(a, Stop) or getattr(a, "port", None) == port:
            return t
    line = actions[k].line
    raise ParameterError(f"the Stimulus-Train{'' if line is None else f' of line {line}'} never "
                         "ends: no later action on its port and no Stop", arguments=("actions",))


def _train(a: Train, t0: float, end: float) -> list[float]:
    if a.pulses == 0 or (a.pulses > 1 and a.pulse_rate_hz == 0):
        return []
    out, m = [], 0
    while True:
        first = t0 + a.offset_s + (m / a.train_rate_hz if a.train_rate_hz > 0 else 0.0)
        if first >= end or (m > 0 and a.train_rate_hz == 0):
            return out
        out += [t for t in (first + j / a.pulse_rate_hz if j else first
                            for j in range(a.pulses)) if t < end]
        m += 1


def program_events(actions, sample_frequency_hz: float) -> DdfEvents:
    """The samples a protocol array's events land on.

    Parameters
    ----------
    actions : sequence
        The protocol array (:attr:`rig.io.ddf.DdfFile.protocol`).
    sample_frequency_hz : float
        fs, Hz.

    Returns
    -------
    DdfEvents

    Raises
    ------
    ParameterError
        A train with no later action on its port and no Stop (it never ends).
    """
    fs = float(sample_frequency_hz)
    actions = tuple(actions)
    starts = action_starts(actions)
    times, widths, owner, sines, stop = [], [], [], [], None
    for k, (a, t) in enumerate(zip(actions, starts)):
        if isinstance(a, Twitch):
            ts = [t + a.delay_s]
        elif isinstance(a, Tetanus):
            n = pulse_count(a.rate_hz, a.duration_s) if a.rate_hz > 0 and a.duration_s > 0 else 0
            ts = [t + a.delay_s + i / a.rate_hz for i in range(n)]
        elif isinstance(a, Train):
            ts = _train(a, t, _end_of(actions, starts, k))
        else:
            ts = []
            if isinstance(a, SineWave):
                s0 = event_sample(t, fs)
                sines.append((a, s0, s0 + round(a.duration_s * fs)))
            elif isinstance(a, Stop) and stop is None:
                stop = event_sample(t, fs)
        times += ts
        widths += [round(getattr(a, "width_s", 0.0) * fs)] * len(ts)
        owner += [k] * len(ts)
    order = np.argsort(np.asarray(times, dtype=float), kind="stable")
    pulse_s = np.asarray(times, dtype=float)[order]
    return DdfEvents(tuple(starts), tuple(event_sample(t, fs) for t in starts), pulse_s,
                     np.array([event_sample(t, fs) for t in pulse_s], dtype=np.int64),
                     np.asarray(widths, dtype=np.int64)[order], tuple(sines), stop,
                     np.asarray(owner, dtype=np.int64)[order])


def stimulus_channel(events: DdfEvents, n_samples: int) -> np.ndarray:
    """The ``Stim`` column (0/1 per sample) the events give over ``n_samples`` samples."""
    out = np.zeros(int(n_samples), dtype=np.int8)
    for s, w in zip(events.pulse_sample, events.pulse_width_samples):
        out[s:s + max(int(w), 1)] = 1
    return out


def sine_command(events: DdfEvents, n_samples: int, sample_frequency_hz: float) -> np.ndarray:
    """The sines' command per sample, SI (m on Length Out), 0 outside them."""
    return sine_at(events, np.arange(int(n_samples)), sample_frequency_hz)


def sine_at(events: DdfEvents, samples, sample_frequency_hz: float) -> np.ndarray:
    """The sines' command at (fractional) sample positions ``samples``, SI, 0 outside them.

    Position u is the time u / fs: ``samples = arange(n) / m`` gives the
    command on a grid m times finer than the file's (the lever's steps, for
    :mod:`rig.protocols.replay`); on whole samples it is :func:`sine_command`.
    Each sine is A sin(2 pi f (u - s0) / fs) for s0 <= u <= s1.
    """
    u = np.asarray(samples, dtype=float)
    out = np.zeros(u.shape)
    for a, s0, s1 in events.sines:
        on = (u >= s0) & (u <= s1)
        out[on] = a.amplitude * np.sin(2 * np.pi * a.frequency_hz * (u[on] - s0)
                                       / sample_frequency_hz)
    return out

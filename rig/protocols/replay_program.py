"""A ``.ddf`` file's protocol array as a lever program: checked, on the lever's steps.

What :func:`replay_program` turns a file's program into (issue 23):

* the length: each ``Sine Wave`` on ``Length Out``, A sin(2 pi f (t - t0)) from
  its start sample s0 (t0 = s0 / fs) to s0 + cycles / f, lengthening first;
  the length held at L0 (x = 0) everywhere else (no sine: isometric);
* the stimuli: each pulse of a ``Stimulus-Twitch``, ``-Train`` or ``-Tetanus``
  at the sample its rising edge lands on (:mod:`rig.protocols.ddf_program`),
  as one impulse of the model's active state at t = k / fs (the paper's
  stimuli are impulses: the pulse width is written to the ``Stim`` column,
  not felt by the model);
* the steps: dt divides the sample interval, dt = 1 / (m fs) with m a whole
  number, so that every sample k / fs is a step and every pulse falls on one;
  by default the largest such dt not above the rig's default
  (:data:`rig.model.builder.DEFAULT_DT`, 2e-5 s: m = 5 at 10 kHz), whose
  force error is below alpha_iso dt / 2 of the peak (docs/lever.md).

Refused before any work (ParameterError naming the file, the line and the
action): an action the rig does not know (``OtherAction``), a sine on
``Force Out`` (force control is not replayed), a sine of a fractional number
of cycles (what DMC's lever does after a partial cycle is not in the public
files), a sine past the lever's +-20 mm, a train that never ends, a train or
tetanus whose pulse rate is 0 while it has pulses, two pulses on one sample or
pulses whose widths overlap (the ``Stim`` column could not show them apart),
and any event or sine past the file's last sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError
from rig.io.checks import input_error
from rig.io.ddf_format import OtherAction, SineWave, Stop, Tetanus, Train, Twitch
from rig.model.builder import DEFAULT_DT, check_dt
from rig.model.lever import LEVER_RANGE_M
from rig.protocols.ddf_program import DdfEvents, program_events, sine_at

__all__ = ["ReplayProgram", "RUNNABLE", "replay_program", "steps_per_sample"]

#: The actions the replay runs, as the file names them.
RUNNABLE = ("Stimulus-Twitch", "Stimulus-Train", "Stimulus-Tetanus", "Sine Wave (Length Out)",
            "Stop")
#: How far 1/(fs dt) may be from a whole number and still count as one (round-off of dt).
_WHOLE = 1e-9
_NAMES = {Twitch: "Stimulus-Twitch", Train: "Stimulus-Train", Tetanus: "Stimulus-Tetanus",
          SineWave: "Sine Wave", Stop: "Stop"}


@dataclass(frozen=True, eq=False)
class ReplayProgram:
    """A file's program on the lever's steps (SI).

    Attributes
    ----------
    events : DdfEvents
        The programmed events, in samples.
    sample_frequency_hz : float
        fs, Hz.
    n_samples : int
        Samples of the file (the replay's samples: k / fs, k = 0 ... n - 1).
    steps_per_sample : int
        m: dt = 1 / (m fs).
    dt : float
        The lever's timestep, s.
    x_m : numpy.ndarray
        The commanded length change at each step t_j = j dt, m ((n - 1) m + 1 steps).
    stimulus_times_s : numpy.ndarray
        Each pulse's impulse, s: its sample k at k / fs.
    """

    events: DdfEvents
    sample_frequency_hz: float
    n_samples: int
    steps_per_sample: int
    dt: float
    x_m: np.ndarray
    stimulus_times_s: np.ndarray

    @property
    def pulse_sample(self) -> np.ndarray:
        """The sample each pulse's rising edge lands on."""
        return self.events.pulse_sample


def steps_per_sample(sample_frequency_hz: float, dt: float | None) -> int:
    """m with dt = 1 / (m fs): the default's (largest dt <= DEFAULT_DT) or ``dt``'s own.

    Raises
    ------
    ParameterError
        A ``dt`` (s) that does not divide the sample interval 1 / fs.
    """
    fs = float(sample_frequency_hz)
    if dt is None:
        return max(1, math.ceil(1.0 / (fs * DEFAULT_DT) - _WHOLE))
    dt = check_dt(dt)
    r = 1.0 / (fs * dt)
    m = round(r)
    if m < 1 or abs(r - m) > _WHOLE * max(1.0, r):
        raise ParameterError(f"dt = {dt:g} s does not divide the file's sample interval "
                             f"1/fs = {1.0 / fs:g} s ({r:.6g} steps a sample); allowed: "
                             f"1/(m fs) for a whole m >= 1, e.g. {1.0 / (fs * max(1, math.ceil(r))):g} s",
                             arguments=("dt",))
    return m


def _action(p, a) -> str:
    name = a.name if isinstance(a, OtherAction) else _NAMES[type(a)]
    port = getattr(a, "port", "")
    return f"line {a.line}: {name}{f' on {port!r}' if port else ''}"


def _check_actions(p, actions) -> None:
    for a in actions:
        if isinstance(a, OtherAction):
            raise input_error(p, f"{_action(p, a)}: the rig cannot run this action; allowed: "
                                 + ", ".join(RUNNABLE), arguments=("source",))
        if isinstance(a, SineWave):
            if a.port != "Length Out":
                raise input_error(p, f"{_action(p, a)}: the replay runs the lever in length "
                                     "mode only; allowed: a Sine Wave on 'Length Out'",
                                  arguments=("source",))
            if abs(a.cycles - round(a.cycles)) > _WHOLE:
                raise input_error(p, f"{_action(p, a)}: {a.cycles:g} cycles; allowed: a whole "
                                     "number (what the lab's lever does after a partial cycle "
                                     "is not known to the rig)", arguments=("source",))
            if a.amplitude > LEVER_RANGE_M:
                raise input_error(p, f"{_action(p, a)}: amplitude {1e3 * a.amplitude:g} mm; "
                                     f"allowed: <= {1e3 * LEVER_RANGE_M:g} mm (the lever's range)",
                                  arguments=("source",))
        if isinstance(a, (Train, Tetanus)):
            rate = a.pulse_rate_hz if isinstance(a, Train) else a.rate_hz
            has = a.pulses > 1 if isinstance(a, Train) else a.duration_s > 0
            if has and rate == 0:
                raise input_error(p, f"{_action(p, a)}: pulse rate 0 Hz with pulses to give; "
                                     "allowed: a rate > 0 Hz (or an all-zero train to end the "
                                     "stimulation)", arguments=("source",))


def _check_pulses(p, actions, ev: DdfEvents, n: int, fs: float) -> None:
    s, w, own = ev.pulse_sample, np.maximum(ev.pulse_width_samples, 1), ev.pulse_action
    if s.size and s[-1] >= n:
        k = int(np.argmax(s >= n))
        raise input_error(p, f"{_action(p, actions[own[k]])}: a pulse at sample {int(s[k])} "
                             f"({ev.pulse_s[k]:.6f} s), past the file's {n} samples",
                          arguments=("source",))
    if s.size > 1:
        clash = s[1:] < s[:-1] + w[:-1]
        if clash.any():
            k = int(np.argmax(clash)) + 1
            raise input_error(p, f"{_action(p, actions[own[k]])}: the pulse at sample "
                                 f"{int(s[k])} starts before the one at sample {int(s[k - 1])} "
                                 f"ends ({int(w[k - 1])} samples wide at {fs:g} Hz); allowed: "
                                 "pulses apart on the Stim column (a lower rate or narrower "
                                 "pulses)", arguments=("source",))
    for a, _, s1 in ev.sines:
        if s1 >= n:
            raise input_error(p, f"{_action(p, a)}: the sine runs to sample {s1}, past the "
                                 f"file's {n} samples", arguments=("source",))


def replay_program(ddf, dt: float | None = None) -> ReplayProgram:
    """Check a file's protocol array and lay it on the lever's steps.

    Parameters
    ----------
    ddf : DdfFile
        The file read (:func:`rig.io.ddf.read_ddf`).
    dt : float, optional
        The lever's timestep, s; it must divide 1 / fs (default: the largest
        1 / (m fs) <= 2e-5 s).

    Returns
    -------
    ReplayProgram

    Raises
    ------
    ParameterError
        What the module docstring lists, naming the file and the line.
    """
    p, fs, n = ddf.path, float(ddf.sample_frequency_hz), int(ddf.n_samples)
    actions = tuple(ddf.protocol)
    _check_actions(p, actions)
    try:
        ev = program_events(actions, fs)
    except ParameterError as exc:
        raise input_error(p, str(exc), arguments=("source",)) from None
    _check_pulses(p, actions, ev, n, fs)
    m = steps_per_sample(fs, dt)
    steps = (n - 1) * m + 1
    x = sine_at(ev, np.arange(steps) / m, fs)
    return ReplayProgram(events=ev, sample_frequency_hz=fs, n_samples=n, steps_per_sample=m,
                         dt=1.0 / (m * fs), x_m=x,
                         stimulus_times_s=ev.pulse_sample.astype(float) / fs)

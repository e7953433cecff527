"""The pieces of a DMC ``.ddf`` file: its channels, its calibration and its protocol actions.

Shared by the reader (:mod:`rig.io.ddf`) and the writer (:mod:`rig.io.ddf_write`).
An action line of the protocol array is ``wait<TAB>action<TAB>port<TAB>parameters<TAB>``,
the parameters comma-separated, in DMC's units (s, Hz, ms, mm)::

    Stimulus-Twitch   delay s, pulse width ms
    Stimulus-Train    offset s, pulse rate Hz, pulse width ms, pulses per train, train rate Hz
    Stimulus-Tetanus  delay s, pulse rate Hz, pulse width ms, duration s
    Sine Wave         frequency Hz, amplitude (mm on Length Out, mN on Force Out), cycles
    Stop              (none)

The list's timing (:func:`action_starts`), as the public files show it: an
action's wait counts from the start of the action before it, and a
``Sine Wave`` holds the list for its cycles. The next wait counts from the
sine's end. The public files only have a wait of 0 after a sine, where this
rule and "from the sine's start, but not before its end" agree. Every
programmed event lands one sample after its nominal time (:func:`event_sample`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rig.io.checks import input_error

__all__ = ["CHANNELS", "Calibration", "DEFAULT_CALIBRATION", "OtherAction", "SineWave", "Stop",
           "TTL_HIGH_V", "Tetanus", "Train", "Twitch", "UNIT_TO_SI", "action_line",
           "action_starts", "event_sample", "parse_action"]

#: The channels of a DMC file, in column order (the ``Stim`` column follows).
CHANNELS = ("AI0", "AI1", "AI2", "AI3", "AI4", "AI5", "AI6", "AI7", "AO0", "AO1")
#: Units the rig knows: the factor to SI (None: a monitor or an unused channel).
UNIT_TO_SI = {"mm": 1e-3, "mN": 1e-3, "TTL": None, "": None}
#: Volts of the TTL monitor (AI2) while the stimulus is high, in files the rig writes.
TTL_HIGH_V = 5.0
#: Round-off allowed when a time falls half-way between samples, in samples.
_HALF_SLACK = 1e-9
#: The SI factor of a Sine Wave's amplitude on each port it may drive.
_SINE_PORTS = {"Length Out": 1e-3, "Force Out": 1e-3}


@dataclass(frozen=True)
class Calibration:
    """One channel's column of the calibration table.

    Attributes
    ----------
    channel : str
        ``AI0`` ... ``AO1``.
    units : str
        ``mm``, ``mN``, ``TTL`` or empty (unused).
    scale : float
        Units per volt (mm/V, mN/V).
    offset_V : float
        Offset, V, added to the volts before scaling: SI = (V + offset) * scale * factor.
    tads : float
        The TADs entry, as written (DMC's own field; not used by the rig).
    """

    channel: str
    units: str
    scale: float
    offset_V: float
    tads: float = 0.0


#: The calibration of the public DMC example files (length 1 mm/V, force 500 mN/V).
DEFAULT_CALIBRATION = tuple(
    Calibration(ch, u, s, 0.0) for ch, u, s in zip(
        CHANNELS, ("mm", "mN", "TTL", "", "", "", "", "", "mm", "mN"),
        (1.0, 500.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 500.0)))


@dataclass(frozen=True)
class Twitch:
    """``Stimulus-Twitch``: one pulse ``delay_s`` (s) after the action's start, ``width_s`` (s) wide."""

    wait_s: float
    delay_s: float
    width_s: float
    port: str = "Stimulator"
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Train:
    """``Stimulus-Train``: trains of ``pulses`` at ``pulse_rate_hz`` (Hz), repeated at ``train_rate_hz``.

    The first train starts ``offset_s`` (s) after this action's start (not after a
    sine's); trains repeat until the next action on the same port. An all-zero
    train ends the stimulation.
    """

    wait_s: float
    offset_s: float
    pulse_rate_hz: float
    width_s: float
    pulses: int
    train_rate_hz: float
    port: str = "Stimulator"
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Tetanus:
    """``Stimulus-Tetanus``: floor(rate x duration) pulses at ``rate_hz`` from ``delay_s`` (s)."""

    wait_s: float
    delay_s: float
    rate_hz: float
    width_s: float
    duration_s: float
    port: str = "Stimulator"
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class SineWave:
    """``Sine Wave``: ``cycles`` of ``frequency_hz`` (Hz), lengthening first.

    ``amplitude`` is half the peak-to-peak, in SI: m on ``Length Out``, N on
    ``Force Out`` (the file's mm or mN).
    """

    wait_s: float
    frequency_hz: float
    amplitude: float
    cycles: float
    port: str = "Length Out"
    line: int | None = field(default=None, compare=False)

    @property
    def duration_s(self) -> float:
        """cycles / frequency, s: how long the sine holds the list."""
        return self.cycles / self.frequency_hz


@dataclass(frozen=True)
class Stop:
    """``Stop``: the trial ends ``wait_s`` (s) after the action before it."""

    wait_s: float
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class OtherAction:
    """An action the rig does not know, kept as written (its parameters as text)."""

    wait_s: float
    name: str
    port: str
    parameters: tuple
    line: int | None = field(default=None, compare=False)


#: action name -> (class, number of parameters)
_KINDS = {"Stimulus-Twitch": (Twitch, 2), "Stimulus-Train": (Train, 5),
          "Stimulus-Tetanus": (Tetanus, 4), "Sine Wave": (SineWave, 3), "Stop": (Stop, 0)}
_NAMES = {cls: name for name, (cls, _) in _KINDS.items()}


def _value(p, n: int, text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise input_error(p, f"line {n}: {what} must be a number, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise input_error(p, f"line {n}: {what} must be finite and >= 0, got {text!r}")
    return v


def _count(p, n: int, text: str, what: str) -> int:
    v = _value(p, n, text, what)
    if v != int(v):
        raise input_error(p, f"line {n}: {what} must be a whole number, got {text!r}")
    return int(v)


def parse_action(p, n: int, text: str):
    """One protocol-array line (line number ``n``) as an action; errors name the file and line."""
    cells = text.split("\t")
    if len(cells) < 2 or len(cells) > 5 or (len(cells) == 5 and cells[4].strip()):
        raise input_error(p, f"line {n}: expected an action 'wait<TAB>action<TAB>port<TAB>"
                             f"parameters<TAB>', got {text[:60]!r}")
    cells += [""] * (4 - len(cells))
    wait = _value(p, n, cells[0].strip(), "the wait (s)")
    name, port = cells[1].strip(), cells[2].strip()
    params = [x.strip() for x in cells[3].split(",")] if cells[3].strip() else []
    if name not in _KINDS:
        return OtherAction(wait, name, port, tuple(params), line=n)
    cls, k = _KINDS[name]
    if len(params) != k:
        raise input_error(p, f"line {n}: {name} takes {k} comma-separated parameters, got "
                             f"{len(params)} ({cells[3].strip()!r})")
    if cls is Stop:
        return Stop(wait, line=n)
    if cls is Twitch:
        return Twitch(wait, _value(p, n, params[0], "the delay (s)"),
                      _value(p, n, params[1], "the pulse width (ms)") * 1e-3, port, line=n)
    if cls is Train:
        return Train(wait, _value(p, n, params[0], "the offset (s)"),
                     _value(p, n, params[1], "the pulse rate (Hz)"),
                     _value(p, n, params[2], "the pulse width (ms)") * 1e-3,
                     _count(p, n, params[3], "the pulses per train"),
                     _value(p, n, params[4], "the train rate (Hz)"), port, line=n)
    if cls is Tetanus:
        return Tetanus(wait, _value(p, n, params[0], "the delay (s)"),
                       _value(p, n, params[1], "the pulse rate (Hz)"),
                       _value(p, n, params[2], "the pulse width (ms)") * 1e-3,
                       _value(p, n, params[3], "the duration (s)"), port, line=n)
    if port not in _SINE_PORTS:
        raise input_error(p, f"line {n}: a Sine Wave drives {', '.join(_SINE_PORTS)}, got "
                             f"port {port!r}")
    f = _value(p, n, params[0], "the frequency (Hz)")
    cycles = _value(p, n, params[2], "the cycles")
    if f <= 0 or cycles <= 0:
        raise input_error(p, f"line {n}: a Sine Wave needs a frequency > 0 Hz and cycles > 0, got "
                             f"{params[0]!r} and {params[2]!r}")
    return SineWave(wait, f, _value(p, n, params[1], "the amplitude") * _SINE_PORTS[port], cycles,
                    port, line=n)


def _g(x: float) -> str:
    return f"{x:.10g}"


def action_line(a) -> str:
    """The protocol-array line of an action, as DMC writes it (trailing tab included)."""
    if isinstance(a, Stop):
        return f"{a.wait_s:.6f}\tStop\t\t\t"
    if isinstance(a, OtherAction):
        return f"{a.wait_s:.6f}\t{a.name}\t{a.port}\t{','.join(a.parameters)}\t"
    if isinstance(a, Twitch):
        ps = (a.delay_s, a.width_s * 1e3)
    elif isinstance(a, Train):
        ps = (a.offset_s, a.pulse_rate_hz, a.width_s * 1e3, a.pulses, a.train_rate_hz)
    elif isinstance(a, Tetanus):
        ps = (a.delay_s, a.rate_hz, a.width_s * 1e3, a.duration_s)
    else:
        ps = (a.frequency_hz, a.amplitude / _SINE_PORTS[a.port], a.cycles)
    return f"{a.wait_s:.6f}\t{_NAMES[type(a)]}\t{a.port}\t{','.join(_g(x) for x in ps)}\t"


def action_starts(actions) -> list[float]:
    """Each action's start, s from the trial's start, by the list's timing rules."""
    starts, base = [], 0.0
    for a in actions:
        t = base + a.wait_s
        starts.append(t)
        base = t + (a.duration_s if isinstance(a, SineWave) else 0.0)
    return starts


def event_sample(t_s: float, fs_hz: float) -> int:
    """The sample an event programmed at ``t_s`` (s) lands on: round(t * fs) + 1 (halves up)."""
    return int(math.floor(t_s * fs_hz + 0.5 + _HALF_SLACK)) + 1

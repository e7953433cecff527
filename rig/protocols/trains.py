"""The lab's stimulus trains: the pulse-count rule and the work loop's train per cycle.

A train of duration T at rate f has floor(f*T) pulses, at k/f for
k = 0 ... floor(f*T) - 1, as the lab's DMC software gives them: 275 Hz for
0.081 s is 22 pulses (f*T = 22.275), not the 23 that "every k/f < T" gives.

Float: f*T is a product of two decimals that binary floating point does not
hold exactly (0.29 s * 100 Hz = 28.999999999999996), so the count is
floor(f*T + :data:`COUNT_SLACK`). The slack, 1e-9 pulses, is far above the
product's rounding error (~1e-16 * f*T, under 1e-10 for the up to 1e6 pulses
a record holds) and far below any real fraction of a pulse a lab would set
(it moves the train's end by 1e-9/f s: a nanosecond at 1 Hz).

Work loop: x = A sin(2 pi f_c (t - t0)); cycle n (from 1) starts at
t0 + (n - 1)/f_c, where x rises through 0 (lengthening first). The same train
(``pulses`` at ``rate_hz``) starts at an offset o from each cycle's start, given
either in s (``stim_offset_s``) or as a phase in % of the cycle
(``phase_pct``: o = phase/100 / f_c); 0 <= o < 1/f_c, and the train's last
pulse must fall inside its own cycle, o + (pulses - 1)/rate < 1/f_c.

Examples
--------
>>> pulse_count(275.0, 0.081), pulse_count(100.0, 0.1), pulse_count(100.0, 0.29)
(22, 10, 29)
>>> train_times(100.0, 0.03)
array([0.  , 0.01, 0.02])
"""

from __future__ import annotations

import math

import numpy as np

from rig.errors import ParameterError, check_range
from rig.model.builder import DEFAULT_DT

__all__ = ["COUNT_SLACK", "check_rate", "pulse_count", "train_times", "cycle_offsets",
           "cycle_train"]

#: Added to f*T before the floor, pulses: absorbs the product's rounding (see above).
COUNT_SLACK = 1e-9


def check_rate(name: str, rate_hz, dt: float = DEFAULT_DT) -> float:
    """A stimulus rate, Hz: > 0 and at most the step rate 1/dt (one pulse per step)."""
    r = check_range(name, rate_hz, "Hz")
    if r > 1.0 / dt * (1.0 + 1e-12):                  # 1e-12: 1/dt's own rounding
        raise ParameterError(f"{name} = {r:g} Hz is out of range; allowed: > 0 Hz and <= the "
                             f"step rate 1/dt = {1.0 / dt:g} Hz (dt = {dt:g} s)",
                             arguments=(name,))
    return r


def pulse_count(rate_hz: float, duration_s: float) -> int:
    """floor(f*T) pulses of a train of ``duration_s`` (s) at ``rate_hz`` (Hz), float-safe."""
    f = check_range("rate_hz", rate_hz, "Hz")
    T = check_range("duration_s", duration_s, "s")
    return int(math.floor(f * T + COUNT_SLACK))


def train_times(rate_hz: float, duration_s: float, start_s: float = 0.0) -> np.ndarray:
    """Pulse times of a train, s: start + k/f for k = 0 ... floor(f*T) - 1."""
    start = check_range("start_s", start_s, "s", low_inclusive=True)
    return start + np.arange(pulse_count(rate_hz, duration_s)) / float(rate_hz)


def cycle_offsets(cycle_frequency_hz: float, *, stim_offset_s=None, phase_pct=None,
                  stim_rate_hz: float, pulses: int, dt: float = DEFAULT_DT) -> np.ndarray:
    """Each pulse's time from its cycle's start, s (the same in every cycle).

    Parameters
    ----------
    cycle_frequency_hz : float
        Cycle frequency f_c, Hz.
    stim_offset_s, phase_pct : float
        Where the train starts in each cycle: in s from the cycle's start, or in
        % of the cycle (exactly one of the two).
    stim_rate_hz : float
        Pulse rate within the train, Hz (> 0, <= 1/dt).
    pulses : int
        Pulses per cycle (>= 1).
    dt : float
        Timestep, s (bounds the rate).

    Raises
    ------
    ParameterError
        Both or neither of the offset and the phase; an offset outside
        [0, 1/f_c); a rate <= 0 or above 1/dt; pulses < 1; a train that runs
        past its cycle's end.
    """
    fc = check_range("cycle_frequency_hz", cycle_frequency_hz, "Hz")
    period = 1.0 / fc
    if (stim_offset_s is None) == (phase_pct is None):
        raise ParameterError("give exactly one of stim_offset_s (s) and phase_pct (% of the "
                             f"cycle); got stim_offset_s = {stim_offset_s!r}, phase_pct = "
                             f"{phase_pct!r}", arguments=("stim_offset_s", "phase_pct"))
    if phase_pct is not None:
        p = check_range("phase_pct", phase_pct, "%", low_inclusive=True)
        if p >= 100.0:
            raise ParameterError(f"phase_pct = {p:g} % is out of range; allowed: 0 <= phase_pct "
                                 "< 100 % of the cycle", arguments=("phase_pct",))
        offset, name = p / 100.0 * period, "phase_pct"
    else:
        offset, name = check_range("stim_offset_s", stim_offset_s, "s", low_inclusive=True), \
            "stim_offset_s"
        if offset >= period:
            raise ParameterError(f"stim_offset_s = {offset:g} s is beyond the cycle; allowed: "
                                 f"0 <= stim_offset_s < 1/cycle_frequency_hz = {period:g} s",
                                 arguments=("stim_offset_s",))
    rate = check_rate("stim_rate_hz", stim_rate_hz, dt)
    if isinstance(pulses, bool) or not isinstance(pulses, (int, np.integer)) or pulses < 1:
        raise ParameterError(f"pulses = {pulses!r} is out of range; allowed: an integer >= 1",
                             arguments=("pulses",))
    offsets = offset + np.arange(int(pulses)) / rate
    if offsets[-1] >= period:
        raise ParameterError(
            f"{name} = {phase_pct if phase_pct is not None else offset:g} "
            f"{'%' if phase_pct is not None else 's'} with pulses = {pulses} at stim_rate_hz = "
            f"{rate:g} Hz: the last pulse at {offsets[-1]:.6g} s from the cycle's start is beyond "
            f"the cycle ({period:.6g} s); allowed: offset + (pulses - 1)/stim_rate_hz < "
            f"{period:.6g} s", arguments=(name, "pulses", "stim_rate_hz"))
    return offsets


def cycle_train(cycle_frequency_hz: float, cycles: int, offsets_s, t0: float = 0.0) -> np.ndarray:
    """All pulse times of a work loop, s: t0 + (n - 1)/f_c + o_j for cycles n = 1 ... cycles."""
    fc = check_range("cycle_frequency_hz", cycle_frequency_hz, "Hz")
    starts = float(t0) + np.arange(int(cycles)) / fc
    return (starts[:, None] + np.asarray(offsets_s, dtype=float)[None, :]).ravel()

"""The lab's isometric timing table, as workloopR's ``isometric_timing`` defines it.

A plain function on arrays (time, force, stimulus channel), so that a rig
run and a lab's own file go through the same arithmetic:

* the stimulus: the first sample where the stimulus channel is largest (for a
  train, its first pulse); its time and the force there, F_stim;
* the peak: the first sample of the largest force; F_peak;
* a rising set point p (%): the first sample whose force is above
  F_stim + p/100 (F_peak - F_stim) (the whole record searched, as workloopR does);
* a relaxing set point p (%): the last sample whose force is above the same
  level. workloopR drops these for a tetanus; the rig keeps them. A
  relaxing level the force has not fallen below by the record's end is
  reported as not reached (time and force None), not as the last sample.

Set points are percentages strictly between 0 and 100 (at 100 no sample is
above the peak); rising ones increasing, relaxing ones decreasing (defaults
10, 90 and 90, 50, workloopR's).

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0.0, 1.0, 1001)
>>> F = np.where(t >= 0.1, np.sin(np.pi * np.clip(t - 0.1, 0, 0.8) / 0.8), 0.0)
>>> tab = isometric_timing(t, F, (np.abs(t - 0.1) < 1e-9).astype(int))
>>> round(tab.time_peak_s, 3), [round(p.time_s, 3) for p in tab.rising]
(0.5, [0.126, 0.386])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError
from rig.protocols.lab_units import mN

__all__ = ["RISING_DEFAULT", "RELAXING_DEFAULT", "SetPoint", "IsometricTiming",
           "check_set_points", "isometric_timing"]

#: workloopR's default set points, % of the rise from F_stim to F_peak.
RISING_DEFAULT = (10.0, 90.0)
RELAXING_DEFAULT = (90.0, 50.0)


@dataclass(frozen=True)
class SetPoint:
    """One set point: its percent, and the time (s) and force (N) there (None: not reached)."""

    percent: float
    time_s: float | None
    force_N: float | None

    def to_dict(self) -> dict:
        return {"percent": self.percent, "time_s": self.time_s,
                "force_mN": None if self.force_N is None else mN(self.force_N)}


@dataclass(frozen=True)
class IsometricTiming:
    """The timing table (s, N; :meth:`to_dict` in mN). See the module docstring."""

    time_stim_s: float
    force_stim_N: float
    time_peak_s: float
    force_peak_N: float
    rising: tuple[SetPoint, ...]
    relaxing: tuple[SetPoint, ...]

    def to_dict(self) -> dict:
        """``{time_stim_s, force_stim_mN, time_peak_s, force_peak_mN, rising, relaxing}``."""
        return {"time_stim_s": self.time_stim_s, "force_stim_mN": mN(self.force_stim_N),
                "time_peak_s": self.time_peak_s, "force_peak_mN": mN(self.force_peak_N),
                "rising": [p.to_dict() for p in self.rising],
                "relaxing": [p.to_dict() for p in self.relaxing]}


def check_set_points(name: str, values, *, increasing: bool) -> tuple[float, ...]:
    """Percentages in (0, 100), strictly increasing (rising) or decreasing (relaxing)."""
    try:
        v = tuple(float(p) for p in np.atleast_1d(np.asarray(values, dtype=float)))
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {values!r} is not a list of numbers; allowed: "
                             "percentages in (0, 100)", arguments=(name,)) from None
    for p in v:
        if not math.isfinite(p) or not 0.0 < p < 100.0:
            raise ParameterError(f"{name} holds {p:g} %, out of range; allowed: percentages "
                                 "strictly between 0 and 100", arguments=(name,))
    d = np.diff(v)
    if np.any(d <= 0) if increasing else np.any(d >= 0):
        raise ParameterError(f"{name} = {list(v)} % is not strictly "
                             f"{'increasing' if increasing else 'decreasing'}; allowed: "
                             f"{'increasing (e.g. 10, 90)' if increasing else 'decreasing (e.g. 90, 50)'}",
                             arguments=(name,))
    return v


def isometric_timing(time_s, force_N, stimulus, *, rising=RISING_DEFAULT,
                     relaxing=RELAXING_DEFAULT) -> IsometricTiming:
    """The timing table of an isometric record (twitch or tetanus).

    Parameters
    ----------
    time_s : 1-D array, s
        Sample times.
    force_N : 1-D array, N
        Force at each sample.
    stimulus : 1-D array
        The stimulus channel, one value per sample (counts or a voltage):
        the stimulus is the first sample of its largest value.
    rising, relaxing : sequence of float, %
        Set points (see the module docstring).

    Returns
    -------
    IsometricTiming

    Raises
    ------
    ParameterError
        Arrays of different lengths or non-finite, no stimulus (the channel
        never above 0), a peak not above the force at the stimulus, bad set points.
    """
    t = np.asarray(time_s, dtype=float)
    F = np.asarray(force_N, dtype=float)
    s = np.asarray(stimulus, dtype=float)
    if t.ndim != 1 or F.shape != t.shape or s.shape != t.shape or t.size < 2:
        raise ParameterError(f"time_s, force_N and stimulus must be 1-D of one length (>= 2); "
                             f"got {t.shape}, {F.shape}, {s.shape}",
                             arguments=("time_s", "force_N", "stimulus"))
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(F)) and np.all(np.isfinite(s))):
        raise ParameterError("time_s, force_N and stimulus must be finite",
                             arguments=("time_s", "force_N", "stimulus"))
    up = check_set_points("rising", rising, increasing=True)
    down = check_set_points("relaxing", relaxing, increasing=False)
    if not np.max(s) > 0:
        raise ParameterError("stimulus is never above 0: the record has no stimulus",
                             arguments=("stimulus",))
    k_stim, k_peak = int(np.argmax(s)), int(np.argmax(F))
    f_stim, f_peak = float(F[k_stim]), float(F[k_peak])
    if not f_peak > f_stim:
        raise ParameterError(f"force_N peaks at {f_peak:g} N, not above the force at the "
                             f"stimulus ({f_stim:g} N): no rise to time", arguments=("force_N",))
    rise = f_peak - f_stim
    rows_up = []
    for p in up:
        k = int(np.flatnonzero(F > f_stim + p / 100.0 * rise)[0])   # the peak is always above
        rows_up.append(SetPoint(p, float(t[k]), float(F[k])))
    rows_down = []
    for p in down:
        k = int(np.flatnonzero(F > f_stim + p / 100.0 * rise)[-1])
        if k == t.size - 1:                       # still above at the record's end
            rows_down.append(SetPoint(p, None, None))
        else:
            rows_down.append(SetPoint(p, float(t[k]), float(F[k])))
    return IsometricTiming(float(t[k_stim]), f_stim, float(t[k_peak]), f_peak,
                           tuple(rows_up), tuple(rows_down))

"""Work and net power per work-loop cycle of a recorded trial.

Definitions (the same as :mod:`rig.protocols.workloop`'s, so that ``rig
analyze`` on a rig run and ``rig protocol workloop`` agree):

* work of a cycle: W = -closed integral of F dx from its first sample to its
  last (:func:`rig.theory.lever.trace_work`: trapezoids on the samples, m
  and N, J), positive when the muscle works on the lever;
* net power: W * f, W, f the cycle frequency.

workloopR's own net power (``analyze_workloop``), given as
``net_power_workloopR_W``: the mean over the cycle's rows of F times the
shortening velocity, the velocity -diff(x) * fs low-passed by the same
Butterworth filter as the cycles (:func:`rig.protocols.cycles.lowpass`, R's
``filtfilt``), on workloopR's rows of the cycle (all but its first sample,
:mod:`rig.protocols.cycles`). The filter restarts from zero at each cycle's
edges, which pulls the velocity toward 0 over its first and last ~20
samples: on a steady-state 25 Hz sine at 10 kHz (400 samples a cycle) on the
passive linear muscle (plantaris) it is 1.05 % smaller in magnitude than
W * f (tests/protocols/test_analyze_library.py); on workloopR's own workloop.ddf,
whose loops do not close, the two differ by 1 to 10 % a cycle (docs/analyze.md).
"""

from __future__ import annotations

import numpy as np

from rig.protocols.cycles import lowpass
from rig.theory.lever import trace_work

__all__ = ["cycle_works", "workloopR_net_power"]


def cycle_works(length_m, force_N, bounds) -> np.ndarray:
    """Work of each cycle, J: -trapezoidal integral of F dx over samples ``a..b`` of each row."""
    x = np.asarray(length_m, dtype=float)
    F = np.asarray(force_N, dtype=float)
    return np.array([trace_work(x[a:b + 1], F[a:b + 1]) for a, b in np.asarray(bounds)])


def workloopR_net_power(length_m, force_N, bounds, sample_frequency_hz: float) -> np.ndarray:
    """workloopR's net power of each cycle, W (module docstring), on samples ``a+1..b``."""
    x = np.asarray(length_m, dtype=float)
    F = np.asarray(force_N, dtype=float)
    out = []
    for a, b in np.asarray(bounds):
        xs, Fs = x[a + 1:b + 1], F[a + 1:b + 1]
        if xs.size < 3:
            out.append(float("nan"))
            continue
        v = -np.diff(xs) * float(sample_frequency_hz)     # shortening velocity, m/s
        out.append(float(np.mean(Fs[1:] * lowpass(v))))
    return np.asarray(out)

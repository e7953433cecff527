"""The linear model's reach under the recordings: the units of the variants' strengths.

For each recording, :func:`rig.theory.reference.linear_ranges` (Eqs. 5 and
21 superposed over its train) gives the range of the parallel and series
springs' extensions and of the contractile node's velocity; the active
state's peak is the largest ``a(t_i) = sum_{t_j <= t_i} exp(-beta (t_i -
t_j))`` at a stimulus (impulses; the paper's a' = -beta a between stimuli).
:func:`reach` takes the largest of each over the recordings.
"""

from __future__ import annotations

import math

import numpy as np

from rig.identify.variants.strengths import Scales
from rig.theory.reference import linear_ranges

__all__ = ["peak_active_state", "reach"]


def peak_active_state(stimulus_times_s, beta: float) -> float:
    """Largest active state of a train just after a stimulus, impulses.

    Examples
    --------
    >>> round(peak_active_state([0.0, 0.0, 1.0], 10.0), 6)    # two at once, one decayed
    2.0
    """
    t = np.sort(np.asarray(stimulus_times_s, dtype=float))
    a, last, peak = 0.0, -math.inf, 0.0
    for ti in t:
        a = a * math.exp(-beta * (ti - last)) + 1.0 if math.isfinite(last) else 1.0
        last = ti
        peak = max(peak, a)
    return float(peak)


def reach(muscle, recordings) -> Scales:
    """The largest extensions, speed and active state of the linear model, every recording."""
    x1 = x2 = v1 = a = 0.0
    for rec in recordings:
        T = rec.n_samples * rec.sample_interval_s
        r = linear_ranges(muscle, rec.load, rec.stimulus_times_s, T)
        x1 = max(x1, *map(abs, r["x1"]))
        x2 = max(x2, *map(abs, r["x2"]))
        v1 = max(v1, *map(abs, r["v1"]))
        a = max(a, peak_active_state(rec.stimulus_times_s, muscle.beta))
    return Scales(x1=x1, x2=x2, v1=v1, a=a)

"""A twitch's result with the lab's timing table (``rig twitch``'s JSON ``isometric_timing``).

The table is workloopR's ``isometric_timing`` (:func:`rig.protocols.timing.isometric_timing`):
time and force at the stimulus, at the peak, at the rising 10 and 90 % set points and
the relaxing 90 and 50 % ones, of the simulated force. It is given for the isometric
load only: under another load the transducer reads the load spring's force, which an
inertial load makes ring through the set points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.protocols.timing import IsometricTiming, isometric_timing
from rig.workflows.experiments import TwitchResult

__all__ = ["TimedTwitchResult", "twitch_timing"]


@dataclass(frozen=True, eq=False, repr=False)
class TimedTwitchResult(TwitchResult):
    """A :class:`TwitchResult` with the lab's timing table (``rig twitch``'s result).

    Attributes
    ----------
    isometric_timing : rig.protocols.timing.IsometricTiming or None
        Time (s) and force at the stimulus, the peak, the rising 10/90 % and
        relaxing 90/50 % set points of the simulated force (workloopR's
        ``isometric_timing``); None unless the load is isometric (see the
        module docstring). ``to_dict()`` gives it in mN as ``isometric_timing``.
    """

    isometric_timing: IsometricTiming | None = None

    def to_dict(self, every: int = 1) -> dict:
        d = super().to_dict(every)
        tail = {} if self.prediction is None else self.prediction.to_dict()
        for k in tail:                   # the prediction's keys stay at the end
            d.pop(k)
        timing = None if self.isometric_timing is None else self.isometric_timing.to_dict()
        return {**d, "isometric_timing": timing, **tail}


def twitch_timing(result: TwitchResult) -> IsometricTiming | None:
    """The timing table of an isometric twitch's simulated force; None for another load."""
    rec = result.recording
    if not rec.load.is_isometric:
        return None
    return isometric_timing(rec.time_s, rec.g_N, np.asarray(rec.stimulus_counts))

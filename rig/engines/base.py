"""What every engine takes and gives: the Condition, and the Recording built from its logs.

The engines (:mod:`rig.engines.mujoco`, :mod:`rig.engines.lti`, :mod:`rig.engines.mjx`)
share these, so that a condition means the same thing to each and their
recordings agree field for field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from rig.io.recording import RECORDING_FORMAT_VERSION, Recording
from rig.model.builder import DEFAULT_DT
from rig.model.params import Load, Muscle
from rig.model.stimulus import StimulusTrain
from rig.version import __version__

#: A muscle length change beyond this is taken as divergence, m (real ones are mm).
DIVERGENCE_LIMIT_M = 1.0

#: ``progress(steps_done, steps_total)``, called after each chunk.
ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class Condition:
    """One simulated experiment: a muscle, a load and a stimulus train.

    Attributes
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    stimulus : StimulusTrain
        The stimuli.
    dt : float
        Timestep, s.
    integrator : str
        ``"implicitfast"`` or ``"implicit"``.
    name : str
        Label used in messages and files.
    average_steps : int
        Log the mean of each block of this many steps (1: every step). The
        stimulus counts are summed over the same blocks, so a frequency
        response of the averaged signals is unbiased (rig.analysis.spectra).
    """

    muscle: Muscle
    load: Load
    stimulus: StimulusTrain
    dt: float = DEFAULT_DT
    integrator: str = "implicitfast"
    name: str = ""
    average_steps: int = 1


def recording_from_logs(cond: Condition, masses, binned: np.ndarray, x1, x, act, *,
                        engine: str = "mujoco") -> Recording:
    """The Recording of one condition from its logged x1, x and active force.

    One builder for every engine (mujoco, lti, mjx), so that fields and meta
    keys agree; ``masses`` is the rig.model.builder.NodeMasses simulated;
    ``binned`` the stimuli per sample, rig.model.stimulus.stimulus_counts.
    """
    muscle, load = cond.muscle, cond.load
    f = muscle.ki * (x - x1)                      # Eq. (20): f = ki*x2
    g = f.copy() if load.is_isometric else -load.ke * x   # Eq. (6)
    avg = cond.average_steps
    m = binned.size
    meta = {
        "format_version": RECORDING_FORMAT_VERSION, "engine": engine,
        "name": cond.name, "dt_s": cond.dt, "integrator": cond.integrator,
        "mujoco_version": mujoco.__version__, "rig_version": __version__,
        "seed": cond.stimulus.seed, "stimulus": cond.stimulus.describe(),
        "stimulus_kind": cond.stimulus.kind, "rate_hz": cond.stimulus.rate_hz,
        "node_mass_m1_kg": masses.m1,
        "node_mass_m2_kg": None if load.is_isometric else masses.m2,
        "average_steps": avg, "sample_interval_s": cond.dt * avg,
    }
    return Recording(time_s=np.arange(m) * cond.dt * avg, g_N=g, f_N=f, x_m=x, x1_m=x1,
                     active_N=act, stimulus_counts=binned,
                     stimulus_times_s=cond.stimulus.quantized_times(cond.dt),
                     muscle=muscle, load=load, meta=meta)

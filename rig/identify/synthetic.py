"""Lab-like recordings from the exact model (the fast path of the benchmark).

A data acquisition that samples the transducer force at ``fs_hz`` and
delivers a Poisson train on its sample clock, running on from before the
record starts to after it ends (a lab's train does not stop for the
record), with a pure delay, a DC offset, white Gaussian noise and optionally
an inverted transducer. The force is computed by :func:`rig.theory.sampled.simulate`
(exact at the sample times). Tests check it against an independent path.
"""

from __future__ import annotations

import numpy as np

from rig.model.params import Load, Muscle
from rig.theory.sampled import StimulusLayout, muscle_state_space, simulate
from rig.io.input_recording import InputRecording

__all__ = ["synthetic_recording"]


def synthetic_recording(muscle: Muscle, load: Load, *, duration_s: float = 64.0,
                        fs_hz: float = 1000.0, rate_hz: float = 20.0, seed: int = 0,
                        noise_fraction: float = 0.0, delay_s: float = 0.0,
                        offset_N: float = 0.0, pre_s: float = 5.0, sign: int = 1,
                        name: str = "synthetic") -> InputRecording:
    """A lab-like recording of ``duration_s`` (see module doc), SI units.

    ``noise_fraction`` is the noise's standard deviation as a fraction of the
    standard deviation of the noise-free force over the record. The train
    starts ``pre_s`` before the first sample, so the record does not start
    at rest either. Returns an :class:`InputRecording` with the load set and
    ``truth`` = ``muscle`` (never read by a fit).
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / fs_hz
    n = int(round(duration_s * fs_hz))
    n_pre = int(round(pre_s * fs_hz))
    counts = rng.poisson(rate_hz * dt, n_pre + n)
    pos = np.repeat(np.arange(n_pre + n), counts)
    ss = muscle_state_space(muscle, load)
    y = simulate(ss, StimulusLayout(n_pre + n, dt, 1, pos), delay_s)[n_pre:]
    noise = noise_fraction * float(np.std(y)) * rng.standard_normal(n)
    force = sign * (y + noise) + offset_N
    inside = pos[pos >= n_pre] - n_pre
    return InputRecording(file=name, g_N=force, sample_interval_s=dt,
                          stimulus_times_s=inside * dt, load=load, source="synthetic",
                          truth=muscle, meta={"noise_fraction": noise_fraction,
                                              "delay_s": delay_s, "seed": seed})

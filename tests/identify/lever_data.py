"""An independent generator of lever recordings for the lever tests: force_imposed plus noise.

A random-phase multisine length (the impedance protocol's idea, drawn here on
its own: equal amplitudes on every bin k/T in the band) and a Poisson train,
through rig.theory.lever.force_imposed (the closed form, exact for the
first-order hold), the stimuli acting ``delay_s`` after their recorded times
(an electromechanical delay), plus white Gaussian noise of ``noise`` times
the force's sd and an offset; ``yield_m``: a held length's channel records the
lever yielding to the force (x = -yield_m F/max F), which the force does not see.
"""

from __future__ import annotations

import numpy as np

from rig.io.input_recording import InputRecording
from rig.model.params import Load
from rig.theory.lever import force_imposed


def lever_arrays(muscle, *, fs=2000.0, duration_s=4.0, rms_m=2e-4, band_hz=(0.5, 50.0),
                 rate_hz=10.0, noise=0.0, seed=0, offset_N=0.05, move=True, delay_s=0.0,
                yield_m=0.0):
    """(t, x, force, stimuli) of one lever recording (module doc)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * fs))
    t = np.arange(n) / fs
    x = np.zeros(n)
    if move:
        f = np.arange(1, int(band_hz[1] * duration_s) + 1) / duration_s
        f = f[f >= band_hz[0]]
        ph = rng.uniform(0, 2 * np.pi, f.size)
        for fk, pk in zip(f, ph):
            x += np.sin(2 * np.pi * fk * t + pk)
        x *= rms_m / np.std(x)
    stim = (np.sort(rng.uniform(0, duration_s, rng.poisson(rate_hz * duration_s)))
            if rate_hz else np.zeros(0))
    clean = force_imposed(muscle, t, x, stim + delay_s)
    force = clean + noise * np.std(clean) * rng.standard_normal(n) + offset_N
    if yield_m:
        x = x - yield_m * clean / np.max(np.abs(clean))
    return t, x, force, stim


def lever_input(muscle, name="generated", **kw) -> InputRecording:
    """The same, as an InputRecording from arrays (a lab's lever recording)."""
    t, x, force, stim = lever_arrays(muscle, **kw)
    fs = kw.get("fs", 2000.0)
    return InputRecording.from_arrays(force, fs, stim, Load.isometric(), name=name,
                                      length_m=x)

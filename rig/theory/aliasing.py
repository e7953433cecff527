"""The aliasing floor of the rig's block-averaged force, from the stepped model itself.

The rig logs the force as means of ``average_steps`` steps (1 ms blocks). A
periodic experiment's line at f then also receives the force's content at f +
l/1 ms up to the step grid's Nyquist frequency (rig.analysis.line_spectra.aliasing_floor
sums it). Those alias frequencies (1 kHz and up, 25 kHz at dt = 2e-5 s) are where
the integrator and the node masses (rig.theory.discrete_map) shape the response,
not Eq. (7): the closed form predicts the floor at dt = 2e-5 s to a few per
cent (tests/analysis/test_bla.py), but underestimates it about 3.5x in power at
dt = 1e-4 s. So the floor is taken from the exact step map: its twitch over
one period (it has died out by then: the periodic design asks T to be at least
the default tail), whose DFT times dt is the stepped model's response at every
line k/T up to the step grid's Nyquist frequency.

It describes the rig's measurement chain (the block mean of a stepped linear
model), for the detection rule of rig.analysis.bla; no fit reads it.
"""

from __future__ import annotations

import numpy as np

from rig.model.params import Load, Muscle
from rig.theory.discrete_map import map_twitch_fast, step_matrices

__all__ = ["stepped_gain"]


def stepped_gain(muscle: Muscle, load: Load, *, dt: float, integrator: str, period_s: float):
    """The stepped linear model's frequency response at a period's lines, N*s/impulse.

    Parameters
    ----------
    muscle, load : Muscle, Load
        The linear model (SI).
    dt : float
        Simulation step, s.
    integrator : str
        MuJoCo's integrator (rig.theory.discrete_map.step_matrices).
    period_s : float
        T, s; a whole number of steps.

    Returns
    -------
    callable
        ``gain_at(f_hz)`` for f on the lines k/T (any k; periodic in 1/dt),
        complex N*s/impulse.

    Examples
    --------
    >>> from rig.model.params import Load, preset
    >>> from rig.theory import closed_form as cf
    >>> m, ld = preset("plantaris"), Load.from_paper_units(ke=66.0)
    >>> g = stepped_gain(m, ld, dt=2e-5, integrator="implicitfast", period_s=2.0)
    >>> f = np.array([1.0, 10.0])
    >>> bool(np.allclose(g(f), cf.G(m, ld, 2j * np.pi * f), rtol=1e-2))
    True
    """
    n = int(round(period_s / dt))
    G = np.fft.fft(map_twitch_fast(step_matrices(muscle, load, dt, integrator), n)) * dt

    def gain_at(f):
        return G[np.rint(np.asarray(f, dtype=float) * period_s).astype(np.int64) % n]

    return gain_at

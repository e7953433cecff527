"""The lever's responses as its samples see them: Hx and Hu of the sampled record.

The frequency method (rig.identify.lever.freq) fits these to the local
polynomial estimates (rig.analysis.lpm2), so that a noise-free record is
fitted to the estimator's own error, not to the sampling's (the continuous
rig.theory.lever.Hx and Hu differ from them by order w h max(w h, alpha h):
6e-3 at 50 Hz sampled at 2 kHz). Derived from rig.theory.lever's closed form
(Eq. 1 with the length imposed; Eq. 8 as ke -> inf for the twitch):

* the length, taken linear between the samples (the closed form's first-order
  hold, rig.theory.lever.force_imposed): from its exact update
  y+ = e^-z y + h phi1 x + h phi2 (x+ - x), z = alpha h, F = ki (x - (ki/B) y),
  Hx_s(Z) = ki - (ki^2/B) h ((phi1 - phi2) + phi2 Z)/(Z - e^-z), Z = e^(i w h);
* the stimuli counted on the sample clock, acting d later: the force's samples
  of the twitch hu(t) = G (e^-alpha t - e^-beta t)/(beta - alpha), G = ki C/B
  (Eq. 8 as ke -> inf), summed as geometric series; with d = (m + eps) h,
  c = (1 - eps) h, q = 1/Z,
  Hu_s = h G q^(m+1) [e^(-alpha c) phi(delta, c) + q e^(-alpha c - beta h) psi(delta, eps h)]
  / ((1 - e^(-alpha h) q)(1 - e^(-beta h) q)), delta = beta - alpha,
  phi(delta, c) = (1 - e^(-delta c))/delta, psi(delta, s) = (e^(delta s) - 1)/delta (no
  special case at alpha = beta); exact for any delay, on the rate signal
  (counts / h) of rig.io.recording. A stimulus off the sample clock is
  counted at its nearest sample (a shift of under h/2 that the delay takes up
  on average; the rest, jitter, reads as noise);
* a rig recording sampled every step (rig.identify.lever.design.as_lever_data's
  ``"stepped"``): MuJoCo's lever map (rig.theory.lever_map.length_map),
  z+ = A z + b_x x + b_u c+, F = ki (x - x1), so Hx_s = ki (1 - e1 (Z - A)^-1 b_x)
  and Hu_s = -h ki e1 (Z - A)^-1 b_u Z; no delay (as the time method).

Both checked against the DFT of the closed form's own impulse responses and
of MuJoCo's lever map (tests/identify/test_lever_freq.py).
"""

from __future__ import annotations

import math

import numpy as np

from rig.model.params import Muscle
from rig.theory.lever_map import length_map

__all__ = ["hx_sampled", "hu_sampled"]


def _phi12(z: float) -> tuple[float, float]:
    """(1 - e^-z)/z and (z - 1 + e^-z)/z^2 (series below 1e-2)."""
    if abs(z) < 1e-2:
        return (1 - z / 2 + z**2 / 6 - z**3 / 24,
                0.5 - z / 6 + z**2 / 24 - z**3 / 120 + z**4 / 720)
    return -math.expm1(-z) / z, (z + math.expm1(-z)) / z**2


def _quot(f, delta: float, s: float) -> float:
    """f(delta s)/delta, with the limit s at delta = 0 (f an expm1-like map)."""
    return s if delta == 0.0 else f(delta * s) / delta


def hx_sampled(muscle: Muscle, interval_s: float, frequency_hz, *, stepped=None) -> np.ndarray:
    """Hx of the sampled record at ``frequency_hz`` (Hz), N/m (module doc).

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    interval_s : float
        Sample interval h, s (the rig's step where ``stepped``).
    frequency_hz : array_like
        Frequencies, Hz (below the Nyquist frequency 1/(2h)).
    stepped : str, optional
        None: the first-order hold (the closed form's record); an integrator's
        name: MuJoCo's lever map at step ``interval_s``.

    Examples
    --------
    At low frequency the sampled Hx is the continuous one, ki kp/(ki + kp) at 0 (Eq. 16):

    >>> from rig.model.params import preset
    >>> m = preset("plantaris")
    >>> k = m.ki * m.kp / (m.ki + m.kp)
    >>> bool(abs(hx_sampled(m, 1e-3, [1e-6])[0] / k - 1) < 1e-6)
    True
    """
    h = float(interval_s)
    Z = np.exp(2j * np.pi * np.asarray(frequency_hz, dtype=float) * h)
    ki, kp, B = muscle.ki, muscle.kp, muscle.B
    if stepped is not None:
        lmap = length_map(muscle, h, stepped)
        return ki * (1.0 - _resolvent(lmap.A, lmap.b_in, Z))
    z = (ki + kp) / B * h
    p1, p2 = _phi12(z)
    return ki - (ki**2 / B) * h * ((p1 - p2) + p2 * Z) / (Z - math.exp(-z))


def hu_sampled(muscle: Muscle, interval_s: float, frequency_hz, delay_s: float = 0.0, *,
               stepped=None) -> np.ndarray:
    """Hu of the sampled record per stimulus rate (counts / interval), N*s (module doc).

    ``delay_s`` (s, any real: whole samples and the fraction between) shifts
    the stimuli; the other arguments as :func:`hx_sampled`. At low frequency
    it is the twitch's area, h sum_n hu(n h) -> ki C/(B alpha beta) = Hu(0).

    Examples
    --------
    >>> from rig.model.params import preset
    >>> m = preset("plantaris")
    >>> area = m.ki * m.C / ((m.ki + m.kp) * m.beta)
    >>> bool(abs(hu_sampled(m, 1e-4, [1e-6], 0.003)[0] / area - 1) < 1e-3)
    True
    """
    h = float(interval_s)
    Z = np.exp(2j * np.pi * np.asarray(frequency_hz, dtype=float) * h)
    if stepped is not None:
        lmap = length_map(muscle, h, stepped)
        bu = lmap.dmap.b * lmap.dmap.impulse_control
        return -h * muscle.ki * _resolvent(lmap.A, bu, Z) * Z
    a, b = (muscle.kp + muscle.ki) / muscle.B, muscle.beta
    G = muscle.ki * muscle.C / muscle.B
    m = math.floor(delay_s / h)
    eps = delay_s / h - m
    c = (1.0 - eps) * h
    delta = b - a
    q = 1.0 / Z
    num = (math.exp(-a * c) * _quot(lambda u: -math.expm1(-u), delta, c)
           + q * math.exp(-a * c - b * h) * _quot(math.expm1, delta, eps * h))
    return h * G * q ** (m + 1) * num / ((1 - math.exp(-a * h) * q) * (1 - math.exp(-b * h) * q))


def _resolvent(A: np.ndarray, b: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """e1^T (Z I - A)^-1 b at each Z."""
    n = A.shape[0]
    M = Z[:, None, None] * np.eye(n)[None] - A[None]
    return np.linalg.solve(M, np.broadcast_to(b.astype(complex), (Z.size, n))[..., None])[:, 0, 0]



"""Frequency response, coherence and noise level of one recording (local polynomial method).

A lab's stimulus train runs on past the end of its record and may have
started before it, so the record neither starts nor ends at rest. A DFT of
such a record is ``Y(k) = G(k) U(k) + T(k) + V(k)``: the transient ``T`` (the
responses cut at the record's edges) is a smooth function of frequency that
Welch's segments and a plain full-record ratio both mistake for the
response (leakage). The local polynomial method (LPM; Pintelon, Schoukens,
Vandersteen & Barbé 2010, *Mech. Syst. Signal Process.* 24:573-595) removes
it: around every bin k, over the ``2R + 1`` bins ``k + r``,

    Y(k + r) = (g0 + g1 r + g2 r**2) U(k + r) + (t0 + t1 r + t2 r**2) + V(k + r)

is fitted by complex least squares. ``g0`` is the response at bin k (H1-like:
unbiased by output noise), the residual gives the output noise variance with
``q = 2R + 1 - 6`` complex degrees of freedom, and the standard error of
``g0`` follows from the local design. Nothing assumes a silent tail, a
window or a periodic input.

Intervals
---------
The noise variance is averaged over ``2S + 1`` neighbouring bins (a smooth
noise spectrum), which gives it ``nu = 2 q (2S + 1) / (2R + 1)`` real degrees
of freedom (neighbouring windows share bins). For a circular complex error of
variance ``v`` on ``g0``, the relative gain error and the phase error (rad)
each have variance ``v / (2 |g0|**2)``; the 95 % intervals are
``|G| (1 +- t sd)`` and ``phase +- t sd`` with ``t`` Student's 97.5 % point
for ``nu`` degrees of freedom. (The Welch intervals of :mod:`rig.analysis.spectra`
use the normal point with 14 segment averages and the estimated coherence,
and ignore leakage: they cover 92-94 %.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from rig.errors import ParameterError
from rig.theory.sampled import StimulusLayout

__all__ = ["Spectrum", "estimate_spectrum", "stimulus_dft"]

#: Half-width of the local window, bins (13 bins: 0.2 Hz in a 64 s record).
LPM_HALF_WIDTH = 6
#: Polynomial degree of the local models of G and of the transient.
LPM_DEGREE = 2
#: Half-width of the noise-variance average, bins.
NOISE_HALF_WIDTH = 32


@dataclass(frozen=True, eq=False)
class Spectrum:
    """Nonparametric frequency response of one recording.

    Attributes
    ----------
    bins : numpy.ndarray of int
        DFT bins k (frequency ``k / T``).
    frequency_hz : numpy.ndarray
        Frequencies, Hz.
    H : numpy.ndarray
        Response at each bin, N*s per impulse (the sampled, delayed model:
        ``interval * sum_n h(n interval) exp(-2j pi f n interval)``).
    H_var : numpy.ndarray
        Variance of ``H`` (complex, ``E|H - G|**2``), (N*s/impulse)**2.
    coherence : numpy.ndarray
        ``|G|**2 S_uu / (|G|**2 S_uu + noise)``, dimensionless, [0, 1].
    noise_var : numpy.ndarray
        Output noise variance at each bin, ``E|V(k)|**2`` of the DFT sum, N**2.
    gain_ci_low, gain_ci_high : numpy.ndarray
        95 % interval of ``|H|``, N*s per impulse.
    phase_ci_deg : numpy.ndarray
        95 % half-width of the phase interval, degrees.
    dof : float
        Real degrees of freedom of the noise variance (see module notes).
    record_s : float
        Record length, s.
    """

    bins: np.ndarray
    frequency_hz: np.ndarray
    H: np.ndarray
    H_var: np.ndarray
    coherence: np.ndarray
    noise_var: np.ndarray
    gain_ci_low: np.ndarray
    gain_ci_high: np.ndarray
    phase_ci_deg: np.ndarray
    dof: float
    record_s: float

    def band_mask(self, f_lo_hz: float, f_hi_hz: float) -> np.ndarray:
        """Boolean mask of ``f_lo_hz <= frequency_hz <= f_hi_hz``."""
        return (self.frequency_hz >= f_lo_hz) & (self.frequency_hz <= f_hi_hz)

    def flipped(self) -> "Spectrum":
        """The spectrum of the sign-inverted force (H -> -H)."""
        return Spectrum(self.bins, self.frequency_hz, -self.H, self.H_var, self.coherence,
                        self.noise_var, self.gain_ci_low, self.gain_ci_high, self.phase_ci_deg,
                        self.dof, self.record_s)


def stimulus_dft(layout: StimulusLayout, bins: np.ndarray) -> np.ndarray:
    """``U(k) = sum_i exp(-2j pi f_k tau_i)`` of the stimuli, impulses.

    ``tau_i`` is the stimulus time on the sample clock (zero delay, the
    layout's sample offset removed); built from the cached per-position
    DFTs of :class:`StimulusLayout`.
    """
    D, rho = layout.split(0.0)
    F = layout.group_dft(D, bins)
    f = bins / (layout.n_samples * layout.interval_s)
    j = np.arange(layout.sub)
    return (F * np.exp(-2j * np.pi * np.outer(f, (j + rho) * layout.step_s))).sum(axis=1)


def moving_mean(x: np.ndarray, half: int) -> np.ndarray:
    """Mean over the ``2 half + 1`` neighbours of each element (fewer at the ends)."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(x.size)
    lo = np.clip(i - half, 0, x.size)
    hi = np.clip(i + half + 1, 0, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def estimate_spectrum(Y: np.ndarray, U: np.ndarray, bins: np.ndarray, *, interval_s: float,
                      record_s: float, half_width: int = LPM_HALF_WIDTH,
                      noise_half_width: int = NOISE_HALF_WIDTH) -> Spectrum:
    """LPM estimate of the response at every bin of a contiguous band.

    Parameters
    ----------
    Y : numpy.ndarray
        DFT (sum) of the force at ``bins``, N.
    U : numpy.ndarray
        DFT of the stimuli at ``bins`` (:func:`stimulus_dft`), impulses.
    bins : numpy.ndarray of int
        Contiguous DFT bins, at least ``2 * half_width + 1`` of them.
    interval_s : float
        Sample interval, s (scales the DFT ratio to N*s per impulse).
    record_s : float
        Record length, s.

    Raises
    ------
    ParameterError
        For a band too narrow for the local window.
    """
    R = int(half_width)
    nwin = 2 * R + 1
    npar = 2 * (LPM_DEGREE + 1)
    K = bins.size
    if K < nwin or nwin <= npar:
        raise ParameterError(f"the frequency band has {K} bins; the local polynomial method "
                             f"needs at least {nwin} (a longer record or a wider band)")
    start = np.clip(np.arange(K) - R, 0, K - nwin)
    idx = start[:, None] + np.arange(nwin)[None, :]            # (K, nwin)
    r = (idx - np.arange(K)[:, None]) / R                      # local offset, scaled
    Uw, Yw = U[idx], Y[idx]
    cols = [Uw * r ** p for p in range(LPM_DEGREE + 1)] + \
           [np.ones_like(Uw) * r ** p for p in range(LPM_DEGREE + 1)]
    Kmat = np.stack(cols, axis=2)                              # (K, nwin, npar)
    Q, Rr = np.linalg.qr(Kmat)
    theta = np.linalg.solve(Rr, np.einsum("kwp,kw->kp", Q.conj(), Yw)[..., None])[..., 0]
    res = Yw - np.einsum("kwp,kp->kw", Kmat, theta)
    q = nwin - npar
    local_var = np.sum(np.abs(res) ** 2, axis=1) / q
    noise_var = moving_mean(local_var, int(noise_half_width))
    Rinv = np.linalg.inv(Rr)
    var_factor = np.sum(np.abs(Rinv[:, 0, :]) ** 2, axis=1)    # [(K^H K)^-1]_00
    g0 = theta[:, 0]
    H = interval_s * g0
    H_var = interval_s ** 2 * noise_var * var_factor
    s_uu = np.mean(np.abs(Uw) ** 2, axis=1)
    sig = np.abs(g0) ** 2 * s_uu
    coherence = np.where(sig + noise_var > 0, sig / (sig + noise_var), 0.0)
    dof = 2.0 * q * (2 * noise_half_width + 1) / nwin
    t = float(stats.t.ppf(0.975, dof))
    with np.errstate(divide="ignore", invalid="ignore"):
        sd = np.sqrt(H_var / 2.0) / np.abs(H)
    sd = np.nan_to_num(sd, nan=np.inf, posinf=np.inf)
    gain = np.abs(H)
    return Spectrum(
        bins=bins, frequency_hz=bins / record_s, H=H, H_var=H_var, coherence=coherence,
        noise_var=noise_var, gain_ci_low=np.clip(gain * (1.0 - t * sd), 0.0, None),
        gain_ci_high=gain * (1.0 + t * sd), phase_ci_deg=np.degrees(np.minimum(t * sd, math.pi)),
        dof=float(dof), record_s=float(record_s))

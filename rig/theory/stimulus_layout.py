"""Where a recording's stimuli fall on its samples, and their DFT per sub-grid position.

A recording's stimuli sit on a sub-grid of ``interval / sub`` (``sub = 1``
for a lab's stimuli at sample times; the simulation step for a rig
recording). With a delay ``d``, the impulse times ``tau = t + d - offset``
fall, within each sample interval, on at most ``sub`` distinct positions,
so the model's input DFT is ``sub`` sums ``F[k, j] = sum z_k^-n_i`` over the
stimuli at position j (:meth:`StimulusLayout.group_dft`), which
:func:`rig.theory.sampled.model_dft` mixes with the model's injection
vectors.

A whole number ``D = q * sub + r`` of sub-steps of delay moves every
stimulus ``r`` positions along and ``q`` samples later (one more where it
crosses a sample boundary), so

    F_D[k, j] = z_k^-q F_0[k, j - r]              (j >= r)
    F_D[k, j] = z_k^-(q + 1) F_0[k, j - r + sub]  (j < r)

exactly, less the stimuli the shift moves out of the record and plus those
it moves in (a few near the ends, summed directly). One FFT at D = 0 then
serves every delay a fit tries (one FFT of the ``N x sub`` counts costs
tens of ms; the shift, ``K x sub`` products).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["StimulusLayout", "boxcar_gain", "stimulus_dft"]


def _phases(bins: np.ndarray, n: np.ndarray, N: int) -> np.ndarray:
    """``z_k^-n = exp(-2j pi k n / N)`` for bins k (rows) and integers n (columns).

    ``k n`` is reduced modulo N in integers first, so the angle keeps its
    digits at any k and n.
    """
    kn = np.mod(np.outer(np.asarray(bins, dtype=np.int64), np.asarray(n, dtype=np.int64)), N)
    return np.exp(-2j * np.pi * kn / N)


def boxcar_gain(frequency_hz, steps: int, step_s: float) -> np.ndarray:
    """Gain of the mean of ``steps`` samples ``step_s`` apart, about its centre (real).

    ``sin(pi f W dt) / (W sin(pi f dt))``: the discrete boxcar's amplitude; its
    phase, a delay of ``(W - 1) dt / 2``, is the centre offset of the layout.
    """
    x = np.pi * np.asarray(frequency_hz, dtype=float) * step_s
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.sin(steps * x) / (steps * np.sin(x))
    return np.where(np.abs(x) < 1e-12, 1.0, g)



@dataclass(eq=False)
class StimulusLayout:
    """Where a recording's stimuli fall relative to its samples.

    Parameters
    ----------
    n_samples : int
        Samples in the record, N.
    interval_s : float
        Sample interval, s.
    sub : int
        Stimulus sub-grid per sample interval (1: stimuli at sample times).
    positions : numpy.ndarray of int
        Stimulus times in sub-grid steps from sample 0 (repeats for several
        stimuli at one time; may be negative or beyond the record).
    offset_s : float
        Time of sample n minus ``n * interval`` on the stimulus clock, s (a
        rig sample is a block mean, represented by the block's centre).
    block_steps : int
        Steps averaged into one sample (a rig recording's ``average_steps``;
        1: point samples). The block mean's DFT is the centre sample's times
        the discrete boxcar's gain :func:`boxcar_gain` (0.4 % at 50 Hz for a
        1 ms block), which the model applies.
    """

    n_samples: int
    interval_s: float
    sub: int
    positions: np.ndarray
    offset_s: float = 0.0
    block_steps: int = 1
    _cache: dict = field(default_factory=dict, repr=False)

    def block_gain(self, bins: np.ndarray, n_total: int | None = None) -> np.ndarray | None:
        """The boxcar gain at DFT ``bins`` of an ``n_total``-sample record (None: no block)."""
        if self.block_steps <= 1:
            return None
        n_total = self.n_samples if n_total is None else n_total
        f = np.asarray(bins, dtype=float) / (n_total * self.interval_s)
        return boxcar_gain(f, self.block_steps, self.interval_s / self.block_steps)

    @property
    def step_s(self) -> float:
        """Sub-grid step, s."""
        return self.interval_s / self.sub

    def split(self, delay_s: float) -> tuple[int, float]:
        """Whole sub-steps D and fraction rho of ``(delay - offset)/step``."""
        e = (delay_s - self.offset_s) / self.step_s
        D = math.floor(e)
        return D, e - D

    def counts(self, D: int, n_total: int | None = None) -> np.ndarray:
        """Stimulus counts per (sample, position), shape (n_total, sub)."""
        n_total = self.n_samples if n_total is None else n_total
        m = self.positions + D
        n_i = np.floor_divide(m, self.sub)
        j = m - n_i * self.sub
        keep = (n_i >= 0) & (n_i < self.n_samples)
        idx = n_i[keep] * self.sub + j[keep]
        return np.bincount(idx, minlength=n_total * self.sub)[: n_total * self.sub].reshape(
            n_total, self.sub).astype(float)

    def group_dft(self, D: int, bins: np.ndarray) -> np.ndarray:
        """``F[k, j] = sum over stimuli at position j of z_k^-n_i`` at ``bins``.

        With the stimuli moved by ``D`` sub-steps (a delay); one FFT at
        ``D = 0`` (cached per set of bins), shifted to ``D`` as the module
        doc says (the last few shifts cached too). The result is shared:
        callers do not write to it.
        """
        key = (bins.size, int(bins[0]) if bins.size else 0, int(bins[-1]) if bins.size else 0)
        base = self._cache.get(key)
        if base is None:
            base = np.fft.rfft(self.counts(0), axis=0)[bins]
            self._cache[key] = base
        if D == 0:
            return base
        shifted = self._cache.get((D, *key))
        if shifted is not None:
            return shifted
        N, sub = self.n_samples, self.sub
        q, r = divmod(int(D), sub)
        zq = _phases(bins, [q], N)[:, 0]
        out = np.empty_like(base)
        out[:, r:] = base[:, :sub - r] * zq[:, None]
        if r:
            out[:, :r] = base[:, sub - r:] * (zq * _phases(bins, [1], N)[:, 0])[:, None]
        n0 = np.floor_divide(self.positions, sub)
        m = self.positions + int(D)
        nD = np.floor_divide(m, sub)
        inside0 = (n0 >= 0) & (n0 < N)
        insideD = (nD >= 0) & (nD < N)
        moved = np.flatnonzero(inside0 != insideD)
        if moved.size:
            P = _phases(bins, nD[moved], N) * np.where(insideD[moved], 1.0, -1.0)
            jD = m[moved] - nD[moved] * sub
            for col in np.unique(jD):
                out[:, col] += P[:, jD == col].sum(axis=1)
        shifts = [k for k in self._cache if len(k) == 4]
        if len(shifts) >= 6:                    # a delay step rarely crosses a sub-step
            self._cache.pop(shifts[0])
        self._cache[(D, *key)] = out
        return out


def stimulus_dft(layout: StimulusLayout, bins: np.ndarray) -> np.ndarray:
    """``U(k) = sum_i exp(-2j pi f_k tau_i)`` of the stimuli, impulses.

    ``tau_i`` is the stimulus time on the sample clock (zero delay, the
    layout's sample offset removed); built from the cached per-position
    DFTs of :class:`StimulusLayout`. The input of the local polynomial
    estimate (:func:`rig.analysis.lpm.local_polynomial_response`).
    """
    D, rho = layout.split(0.0)
    F = layout.group_dft(D, bins)
    f = bins / (layout.n_samples * layout.interval_s)
    j = np.arange(layout.sub)
    return (F * np.exp(-2j * np.pi * np.outer(f, (j + rho) * layout.step_s))).sum(axis=1)

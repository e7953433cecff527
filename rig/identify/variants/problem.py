"""The recordings as one weighted residual of a trial model (linear, or with one variant).

A trial model is simulated by the rig's own MuJoCo model (:func:`rig.simulate`
with the variant's :class:`~rig.model.nonlinearity.Nonlinearity`) under each
recording's load with its stimuli (shifted by identify's fitted delay), from
rest at the record's first sample, and sampled as the recording was (block
means of ``average_steps`` steps, or point samples). Its force is compared
with the recording's bin by bin exactly as identify's lack-of-fit test
compares the linear model (:mod:`rig.identify.prepare`: the same samples, the
first ``skipped_samples`` left out, DC removed, the bins of the analysis
band, each weighted by ``sqrt(2 / noise(k))`` with the local polynomial
noise, a ramp of drift projected out): under a right model each real
residual has mean square ``mu0`` (the recording's null ratio), so the
weighted squared residual ``X`` is the model's -2 log-likelihood up to a
constant shared by every model of the same recordings.

No transient is projected out: the simulation starts at rest, as a
recording of a train does, and carries its own state into the band.

The delay. Each recording's stimuli are moved by identify's fitted delay
before they are simulated; where identify fitted it (``delay_free``), a fit
may add an offset to it, applied to the simulated force as a phase
(:func:`shifted_dft`) so that no simulation is repeated for it.

The step. A fit evaluates the model many times, at a coarse step
(:data:`COARSE_DT_S` at most); the fine model is the recording's own step
(a rig recording carries it: its engine's step error is then the model's)
or :data:`FINE_DT_S`. The difference ``fine(theta_ref) - coarse(theta_ref)``
(a defect correction) is added to every coarse evaluation and refreshed at
the fitted point until the estimate stops moving (:mod:`.fit`), so the
answer is the fine model's fit at the cost of the coarse one's. The last
:data:`CACHE_TRIALS` coarse and :data:`CACHE_FINE` fine trials' simulated
forces (before the correction) are kept: a pass's or a refit's start, its
Jacobian's columns and the defect's points are not simulated again. The engine is
called directly (:func:`rig.engines.mujoco.simulate_mujoco`): the strengths'
bounds (:mod:`.strengths`) are the fit's pre-run sign check, and the run's
own range is checked after each run by the engine (a run outside it is a
failed evaluation, not an answer). A linear trial (every strength zero) runs
on the exact discrete map of the same MuJoCo update (:mod:`rig.engines.lti`,
equal to MuJoCo's run to round-off, ~1e-14 of the force, and 70 times faster
at a rig recording's own step): the linear model's fit and each variant's
zero point cost almost nothing.

The noise. identify's local polynomial noise is measured around the
*linear* model: a nonlinear muscle's distortion, which no linear model
follows, is counted in it (on fv-vmax 150 mm/s recordings the best variant's
residual was 0.42 of it). :meth:`Problem.remeasure_noise` measures it again
the same way (:func:`rig.analysis.lpm.local_polynomial_response`, the same
bins, floor and null ratio, :func:`rig.analysis.lpm.null_noise_ratio`) on the
residual of a fitted model; every model is then judged against that one
noise.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from rig.analysis.lpm import NOISE_HALF_WIDTH, local_polynomial_response, moving_mean, \
    null_noise_ratio
from rig.engines.base import Condition
from rig.engines.lti import simulate_lti
from rig.engines.mujoco import simulate_mujoco
from rig.errors import ParameterError
from rig.model.nonlinearity import LINEAR
from rig.model.stimulus import StimulusTrain
from rig.theory.sampled import stimulus_dft

__all__ = ["CACHE_FINE", "CACHE_TRIALS", "COARSE_DT_S", "FINE_DT_S", "NULL_DRAWS", "Part",
           "Parts", "Problem", "shifted", "shifted_dft"]

#: Largest step of the fit's coarse evaluations, s.
COARSE_DT_S = 5e-4
#: Noise-only draws behind each recording's null ratio when the noise is measured again
#: (rig.identify.prepare's number).
NULL_DRAWS = 32
#: The lack-of-fit noise floor relative to the response (rig.identify.prepare's).
REL_FLOOR = 1e-6
#: Trials whose simulated forces are kept (each ~8 bytes a sample of every recording): a
#: pass's or a refit's start, its Jacobian's columns and the defect's points come back.
CACHE_TRIALS = 32
#: Fine trials kept (the defect's points: a refit starts where its first fit ended).
CACHE_FINE = 8
#: Step of the fine model of a recording that does not carry its own (the rig's default), s.
FINE_DT_S = 2e-5


@dataclass(eq=False)
class Part:
    """One recording made ready (module doc): its samples, bins, weights and stimuli."""

    rec: object                 # InputRecording
    skip: int
    bins: np.ndarray
    Y: np.ndarray               # the recording's DFT at bins, sign-corrected, N
    scale: np.ndarray           # sqrt(2 / noise(k)), 1/N
    drift: np.ndarray           # drift columns at bins, scaled, (K, d)
    n_real: int
    mu0: float                  # mean null ratio of the weighted residual
    stimuli_s: np.ndarray       # stimulus times, delay included, s
    delay_s: float
    sign: int
    y: np.ndarray               # the recording's force from sample skip, sign-corrected, N
    delta: np.ndarray | None = None    # fine - coarse, at the samples, N

    @property
    def n_lin(self) -> int:
        """Linear nuisance coefficients projected out (the drift's)."""
        return int(self.drift.shape[1])

    @property
    def n_residual(self) -> int:
        """Its length in the residual vector (real and imaginary parts of each bin)."""
        return 2 * int(self.bins.size)


def _phase(bins, n: int, interval_s: float, shift_s: float) -> np.ndarray:
    """``exp(-2j pi f_k s)`` at DFT ``bins`` of an ``n``-sample record: a delay of ``s``."""
    return np.exp(-2j * np.pi * np.asarray(bins, dtype=float) / (n * interval_s) * shift_s)


def _chord(y: np.ndarray) -> np.ndarray:
    """The line through the record's first and last samples."""
    return y[0] + (y[-1] - y[0]) * np.arange(y.size) / max(1, y.size - 1)


def _delayed_rest(y: np.ndarray, interval_s: float, shift_s: float):
    """The DFT (every bin) of ``y`` less its chord, delayed by ``shift_s``; and the chord."""
    line = _chord(y)
    rest = np.fft.rfft(y - line)
    return rest * _phase(np.arange(rest.size), y.size, interval_s, shift_s), line


def shifted_dft(y: np.ndarray, bins, interval_s: float, shift_s: float) -> np.ndarray:
    """The DFT at ``bins`` (>= 1) of ``y`` (samples ``interval_s`` apart) delayed by ``shift_s``.

    The chord through the record's ends is taken off, the rest delayed as the
    phase ``exp(-2j pi f_k s)`` of its DFT (a periodic shift, whose extension
    is now continuous, so the ends do not jump), and the chord put back
    delayed, which is itself less a constant (no bin >= 1). It is the
    band-limited shift of the samples, not of the continuous force: against a
    simulation with the stimuli moved by 40 us, the residual's move differs by
    0.7 % on three 4 s recordings with the band to 150 Hz and by 9.6 % where
    it runs to 497 Hz, next to the Nyquist frequency of 1 kHz samples (each stimulus's
    onset is a kink the samples do not resolve;
    tests/identify/test_variants_compare.py). An offset of one standard error
    of identify's delay thus carries about a tenth of a noise unit of model
    error or less.
    """
    rest, line = _delayed_rest(y, interval_s, shift_s)
    return rest[bins] + np.fft.rfft(line)[bins]


def shifted(g: np.ndarray, interval_s: float, shift_s: float) -> np.ndarray:
    """``g`` (samples ``interval_s`` apart) delayed by ``shift_s`` (:func:`shifted_dft`'s way)."""
    if shift_s == 0.0:
        return g
    rest, line = _delayed_rest(g, interval_s, shift_s)
    slope = (g[-1] - g[0]) / max(1, g.size - 1) / interval_s
    return np.fft.irfft(rest, n=g.size) + line - slope * shift_s


def _steps(interval: float, dt_max: float) -> tuple[int, float]:
    k = max(1, int(math.ceil(interval / dt_max - 1e-9)))
    return k, interval / k


class Parts:
    """What every problem of :func:`rig.identify.variants.fit.fit_model` counts over its ``parts``."""

    parts: list
    #: Delay offsets the fit takes with the model's parameters (one per recording, or none).
    n_shifts: int = 0

    @property
    def n_real(self) -> int:
        """Real residuals of every recording."""
        return sum(p.n_real for p in self.parts)

    @property
    def n_lin(self) -> int:
        """Linear nuisances projected out, every recording."""
        return sum(p.n_lin for p in self.parts)

    def per_recording(self, r: np.ndarray) -> list:
        """Split a residual vector into its recordings' pieces."""
        edges = np.cumsum([0] + [p.n_residual for p in self.parts])
        return [r[a:b] for a, b in zip(edges[:-1], edges[1:])]


class Problem(Parts):
    """The recordings of one identify call as the residual of a trial model (module doc).

    Parameters
    ----------
    analyses : sequence of rig.identify.prepare.Analysis
        identify's per-recording stage (``IdentifyResult.analyses``).
    delays_s : sequence of float
        Per recording, the pure delay to apply to its stimuli, s.
    nthread : int, optional
        Threads of the simulations.
    delay_free : bool
        The delays were fitted by identify (``delay="auto"``): each model then
        fits each recording's offset from ``delays_s`` too (:meth:`residual`'s
        ``shifts``), so that the delay's own error is in the intervals.
    """

    def __init__(self, analyses, delays_s, nthread: int | None = None,
                 delay_free: bool = False):
        self.parts = []
        self.nthread = nthread
        for a, d in zip(analyses, delays_s):
            pr = a.lof_prep
            drift = pr.drift * pr.scale[:, None]
            self.parts.append(Part(
                rec=a.rec, skip=int(a.skipped_samples), bins=np.asarray(pr.bins), Y=pr.Y,
                scale=pr.scale, drift=drift, n_real=int(pr.n_real),
                mu0=float(np.mean(a.null_ratio)), delay_s=float(d), sign=int(a.sign),
                stimuli_s=np.asarray(a.rec.stimulus_times_s, dtype=float) + float(d),
                y=a.sign * np.asarray(a.rec.g_N, dtype=float)[int(a.skipped_samples):]))
        self.n_shifts = len(self.parts) if delay_free else 0
        self.evaluations = 0
        self._cache = OrderedDict()     # (muscle, nl, fine) -> forces, most recent last

    # ------------------------------------------------------------------ simulation

    def _condition(self, p: Part, muscle, nl, fine: bool) -> tuple[Condition, int | None]:
        rec = p.rec
        T = rec.n_samples * rec.sample_interval_s
        times = p.stimuli_s[(p.stimuli_s >= 0.0) & (p.stimuli_s < T)]
        stim = StimulusTrain(times, T)
        blocks = rec.average_steps > 1 and rec.step_s
        if fine:
            dt = float(rec.step_s) if rec.step_s else FINE_DT_S
            k = int(round(rec.sample_interval_s / dt))
            if not blocks:
                k, dt = _steps(rec.sample_interval_s, FINE_DT_S)
        else:
            k, dt = _steps(rec.sample_interval_s, COARSE_DT_S)
        meta = rec.meta if isinstance(rec.meta, dict) else {}
        integrator = str(meta.get("integrator") or "implicitfast")
        cond = Condition(muscle, rec.load, stim, dt=dt, integrator=integrator,
                         average_steps=k if blocks else 1, nonlinearity=nl.for_load(rec.load))
        return cond, (None if blocks else k)

    def forces(self, trials, fine: bool = False) -> list:
        """Sampled transducer force (N) of each trial on each recording.

        ``trials`` is a sequence of (Muscle, Nonlinearity); returns, per trial,
        a list of one array per recording (its samples, the recording's grid;
        read-only: the last trials' forces are kept and given again, not
        simulated again; module doc).
        """
        return self._run([(m, LINEAR if nl is None else nl, bool(fine)) for m, nl in trials])

    def _run(self, keys) -> list:
        """Forces of each (muscle, nl, fine), the ones not kept simulated in one batch."""
        cache = self._cache
        need = list(dict.fromkeys(k for k in keys if k not in cache))
        if need:
            conds, point = [], []
            for muscle, nl, fine in need:
                for p in self.parts:
                    c, k = self._condition(p, muscle, nl, fine)
                    conds.append(c)
                    point.append(k)
            recs = self._simulate(conds, [nl for _m, nl, _f in need for _p in self.parts])
            self.evaluations += len(need)
            i = 0
            for key in need:
                row = []
                for p in self.parts:
                    r, k = recs[i], point[i]
                    g = np.asarray(r.g_N, dtype=float)
                    if k is not None:                      # point samples: every k-th step
                        t = np.arange(p.rec.n_samples) * p.rec.sample_interval_s
                        g = np.interp(t, np.asarray(r.time_s, dtype=float), g)
                    if g.size != p.rec.n_samples:
                        raise ParameterError(f"{p.rec.file}: the simulation gave {g.size} "
                                             f"samples for {p.rec.n_samples}")
                    g = np.array(g, dtype=float)
                    g.flags.writeable = False
                    row.append(g)
                    i += 1
                cache[key] = row
        out = []
        for key in keys:
            cache.move_to_end(key)
            out.append(cache[key])
        for fine, most in ((False, CACHE_TRIALS), (True, CACHE_FINE)):
            kept = [k for k in cache if k[2] is fine]
            for k in kept[:max(0, len(kept) - max(most, len(keys)))]:
                del cache[k]
        return out

    def _simulate(self, conds: list, nls: list) -> list:
        """Run ``conds``: the linear ones on the exact map (module doc), the rest on MuJoCo."""
        lin = [i for i, nl in enumerate(nls) if nl.is_linear]
        rest = [i for i, nl in enumerate(nls) if not nl.is_linear]
        out = [None] * len(conds)
        for idx, run in ((lin, simulate_lti),
                         (rest, lambda cs: simulate_mujoco(cs, nthread=self.nthread))):
            if idx:
                for i, r in zip(idx, run([conds[i] for i in idx])):
                    out[i] = r
        return out

    # ------------------------------------------------------------------ residual

    def residual(self, forces, shifts=None) -> np.ndarray:
        """The weighted residual of one trial's forces (defect correction added), drift out.

        ``shifts``: per recording, a delay (s) added to the simulated one as
        the phase ``exp(-2j pi f_k s)`` of the force's DFT (:func:`shifted_dft`).
        """
        out = []
        for i, (p, g) in enumerate(zip(self.parts, forces)):
            if p.delta is not None:
                g = g + p.delta
            y = g[p.skip:]
            if shifts is not None and shifts[i] != 0.0:
                Yhat = shifted_dft(y, p.bins, p.rec.sample_interval_s, shifts[i])
            else:
                Yhat = np.fft.rfft(y - y.mean())[p.bins]
            e = (p.Y - Yhat) * p.scale
            r = np.concatenate([e.real, e.imag])
            if p.n_lin:
                A = np.concatenate([p.drift.real, p.drift.imag])
                coef, *_ = np.linalg.lstsq(A, r, rcond=None)
                r = r - A @ coef
            out.append(r)
        return np.concatenate(out)

    def remeasure_noise(self, forces) -> None:
        """Each recording's noise measured again on the residual of ``forces`` (module doc).

        ``forces``: a fitted model's sampled forces, one per recording (its
        defect correction included). Sets each part's ``scale`` and ``mu0``.
        """
        for i, (p, g) in enumerate(zip(self.parts, forces)):
            rec = p.rec
            e = p.y - g[p.skip:]
            N = e.size
            E = np.fft.rfft(e - e.mean())[p.bins]
            layout, _ = rec.layout(p.skip)
            U = stimulus_dft(layout, p.bins)
            sp = local_polynomial_response(E, U, p.bins, interval_s=rec.sample_interval_s,
                                           record_s=N * rec.sample_interval_s)
            Yd = np.fft.rfft(p.y - p.y.mean())[p.bins]
            floor = max(1e-24 * float(np.median(np.abs(Yd) ** 2) + 1e-300), 1e-300)
            rel = REL_FLOOR ** 2 * moving_mean(np.abs(Yd) ** 2, NOISE_HALF_WIDTH)
            nv = np.maximum(sp.noise_var, np.maximum(rel, floor))
            old = p.scale
            p.scale = np.sqrt(2.0 / nv)
            p.drift = p.drift / old[:, None] * p.scale[:, None]
            p.mu0 = float(np.mean(null_noise_ratio(U, p.bins, nv, n_samples=N,
                                                   n_draws=NULL_DRAWS, seed=[29, i])))

    def set_defect(self, muscle, nl) -> None:
        """``delta = fine - coarse`` at (muscle, nl), for every recording (module doc)."""
        for p in self.parts:
            p.delta = None
        nl = LINEAR if nl is None else nl
        fine, coarse = self._run([(muscle, nl, True), (muscle, nl, False)])
        for p, f, c in zip(self.parts, fine, coarse):
            p.delta = f - c

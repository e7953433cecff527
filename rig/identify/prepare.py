"""The per-recording stage of :func:`rig.identify.identify`: spectrum, start, Eq. (8) fits.

:func:`analyse` takes one recording through steps 1-3 of :mod:`rig.identify.api`:
the local polynomial spectrum (:mod:`rig.analysis.lpm`), the start and the
transducer's sign (:func:`.methods.eq8_fit.initial_guess`), the preparations of each
method (:class:`.methods.residual.Prepared`, a ramp of drift projected out with the
transient) and, for elastic and isometric loads, the Eq. (8) fits. Beside them
it keeps what the lack-of-fit test needs (:mod:`.adequacy.checks`): the recording
weighted by the local polynomial noise, never by a fit's own residual, and the
null mean of the test's statistic for noise alone. The frequency method's
refit with weights from its own residual (:func:`.methods.residual.reweight`) is made only
where the first fit passes that test: a misfit would become the "noise".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.analysis.lpm import (NOISE_HALF_WIDTH, local_polynomial_response, min_bins, moving_mean,
                              null_noise_ratio)
from rig.analysis.response import FrequencyResponse
from rig.errors import ParameterError
from rig.identify.adequacy.checks import LACK_OF_FIT_ALPHA
from rig.identify.methods.residual import DRIFT_DEGREE, LackOfFit, Prepared, lack_of_fit, reweight
from rig.identify.adequacy.linearity import band_prepared
from rig.identify.methods.eq8_fit import DELAY_GRID_MAX_S, fit_second_order_exact, initial_guess
from rig.io.input_recording import InputRecording
from rig.theory.sampled import second_order_state_space, stimulus_dft

__all__ = ["Analysis", "COHERENCE_BAND_HZ", "LACK_OF_FIT_REL_FLOOR", "NULL_DRAWS", "analyse"]

#: Band over which ``coherence_mean`` is taken, Hz (the paper's 0.5-50 Hz).
COHERENCE_BAND_HZ = (0.5, 50.0)
#: The lack-of-fit test's noise is at least this fraction of the response per bin
#: (amplitude): the fit's own numerical precision, so that an exact, noise-free
#: record is not a misfit (at 5 % noise the estimate is ~1e-2 of the response).
LACK_OF_FIT_REL_FLOOR = 1e-6
#: Noise-only draws behind each recording's null mean of the lack-of-fit statistic.
NULL_DRAWS = 32
#: Seed of those draws (fixed: the test does not depend on the bootstrap's seed).
NULL_SEED = 13


@dataclass(frozen=True, eq=False)
class Analysis:
    """One recording's spectrum, preparations and per-method fits (for figures)."""

    index: int
    rec: InputRecording
    spectrum: FrequencyResponse
    sign: int
    guess: dict
    coherence_mean: float
    snr_mean: float
    preps: dict
    fits: dict            # method -> RecordingFit or None
    placement_error_s: float
    n_states: int
    skipped_samples: int = 0
    lof_prep: Prepared | None = None     # weighted by the local polynomial noise
    null_ratio: np.ndarray | None = None  # per bin of lof_prep (rig.analysis.lpm.null_noise_ratio)
    lof: dict | None = None               # method -> LackOfFit of its Eq. (8) fit, or None

    def lack_of_fit(self, ss, delay_s: float, n_params: int) -> LackOfFit:
        """A model's lack of fit to this recording (:func:`rig.identify.methods.residual.lack_of_fit`)."""
        return lack_of_fit([(self.lof_prep, ss, delay_s, self.null_ratio)], n_params)


def analyse(i: int, rec: InputRecording, methods, delay, f_max_hz: float, seed: int,
            band_hz=None) -> Analysis:
    """One recording's :class:`Analysis` (see module doc).

    Parameters
    ----------
    i : int
        Its index (names the bootstrap's and the null draws' seeds).
    rec : InputRecording
        The recording.
    methods : sequence of {"freq", "time"}
        The methods to prepare and fit.
    delay : "auto" or float
        Fit the delay, or hold it (s).
    f_max_hz : float
        Upper edge of the spectrum, Hz.
    seed : int
        The bootstrap's seed.
    band_hz : (float, float), optional
        The meter's linear band (``linear_band="auto"``), Hz.

    Raises
    ------
    ParameterError
        A record too short for the band.
    """
    auto = delay == "auto"
    dt = rec.sample_interval_s
    # A response to a stimulus given within one delay before the first sample
    # (not in the record's list) would arrive inside the record: the samples
    # up to the largest delay are left out, so that every response the fit
    # sees comes from a listed stimulus or from the state at its first sample.
    longest = DELAY_GRID_MAX_S if auto else float(delay)
    skip = min(int(math.ceil(longest / dt - 1e-9)), rec.n_samples // 10)
    y = np.asarray(rec.g_N, dtype=float)[skip:]
    N = y.size
    T = N * dt
    layout, place_err = rec.layout(skip)
    k_hi = min(int(f_max_hz * T), (N - 1) // 2)
    need = min_bins()
    if k_hi < need:
        raise ParameterError(f"{rec.file}: the record is too short ({T:g} s at "
                             f"{1 / dt:g} Hz) for a frequency response up to {f_max_hz:g} Hz; "
                             f"allowed: at least {need / f_max_hz:g} s")
    Yfull = np.fft.rfft(y - y.mean())
    bins = np.arange(1, k_hi + 1)
    U = stimulus_dft(layout, bins)
    sp = local_polynomial_response(Yfull[bins], U, bins, interval_s=dt, record_s=T)
    guess = initial_guess(sp, dt, delay_s=None if auto else float(delay))
    sign = -1 if guess["G0"] < 0 else 1
    if sign < 0:
        Yfull = -Yfull
        sp = sp.flipped()
        guess = dict(guess, G0=-guess["G0"])
    band = sp.band_mask(*COHERENCE_BAND_HZ)
    coh = float(np.mean(sp.coherence[band])) if band.any() else float(np.mean(sp.coherence))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.abs(sp.H) ** 2 / sp.H_var
    snr = float(np.nanmean(z[band] if band.any() else z))
    floor = 1e-24 * float(np.median(np.abs(Yfull[bins]) ** 2) + 1e-300)
    floor = max(floor, 1e-300)
    preps = {}
    for m in methods:
        if m == "freq":
            nv = np.maximum(sp.noise_var, floor)
            preps[m] = Prepared(layout, bins, Yfull[bins], np.sqrt(2.0 / nv), 2 * bins.size,
                                DRIFT_DEGREE)
        else:
            bt = np.arange(1, N // 2 + 1)
            sc = np.full(bt.size, math.sqrt(2.0 / N))
            n_real = 2 * bt.size
            if N % 2 == 0:
                sc[-1] = math.sqrt(1.0 / N)
                n_real -= 1
            preps[m] = Prepared(layout, bt, Yfull[bt], sc, n_real, DRIFT_DEGREE)
    # The lack-of-fit test's weights: the local polynomial noise, never a fit's own
    # residual (which takes a misfit for noise), floored at the fit's precision.
    rel = LACK_OF_FIT_REL_FLOOR ** 2 * moving_mean(np.abs(Yfull[bins]) ** 2, NOISE_HALF_WIDTH)
    nv_lof = np.maximum(sp.noise_var, np.maximum(rel, floor))
    lof_prep = Prepared(layout, bins, Yfull[bins], np.sqrt(2.0 / nv_lof), 2 * bins.size,
                        DRIFT_DEGREE)
    null = null_noise_ratio(U, bins, nv_lof, n_samples=N, n_draws=NULL_DRAWS,
                            seed=[NULL_SEED, i])
    if band_hz is not None:           # linear_band="auto": the meter's band (.linearity)
        preps = {m: band_prepared(pr, T, band_hz) for m, pr in preps.items()}
        keep = np.isin(bins, band_prepared(lof_prep, T, band_hz).bins)
        lof_prep, null = lof_prep.subset(keep), null[keep]
    fits, lofs = {}, {}
    el = rec.load.is_elastic or rec.load.is_isometric
    start = guess

    def misfit(f):
        n_par = 4 if auto else 3
        return lack_of_fit([(lof_prep, second_order_state_space(f.G0.value, f.q, f.p),
                             f.delay.value, null)], n_par)

    for k, m in enumerate(methods):
        fits[m] = fit_second_order_exact(preps[m], start, delay_free=auto,
                                         seed=[int(seed), i, k]) if el else None
        lofs[m] = None
        if fits[m] is not None and fits[m].success:      # a better start for the next method
            f = fits[m]
            start = {"G0": f.G0.value, "q": f.q, "p": f.p, "delay_s": f.delay.value}
            lofs[m] = misfit(f)
            if m == "freq" and not lofs[m].rejects(LACK_OF_FIT_ALPHA):
                # Weights from the exact fit's own residual, then refit (see reweight):
                # only where the model fits, else the misfit would become the "noise".
                preps[m] = reweight(preps[m], second_order_state_space(f.G0.value, f.q, f.p),
                                    f.delay.value, floor)
                fits[m] = fit_second_order_exact(preps[m], start, delay_free=auto,
                                                 seed=[int(seed), i, k])
                lofs[m] = misfit(fits[m]) if fits[m].success else None
    if "time" in preps:
        # Each recording's own noise level (the time method's weights are equal
        # within a recording, not across recordings): the trace's residual
        # variance of its fit, else the local polynomial's (median over bins).
        f = fits.get("time")
        s2 = f.s2 if f is not None and f.success else float(np.median(sp.noise_var)) / N
        pt = preps["time"]
        preps["time"] = pt.with_scale(pt.scale / math.sqrt(max(s2, 1e-300)))
    n_states = 2 if el else (3 if rec.load.M == 0.0 else 4)
    return Analysis(index=i, rec=rec, spectrum=sp, sign=sign, guess=guess,
                    coherence_mean=coh, snr_mean=snr, preps=preps, fits=fits,
                    placement_error_s=place_err, skipped_samples=skip,
                    n_states=n_states, lof_prep=lof_prep, null_ratio=null, lof=lofs)

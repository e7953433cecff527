"""``identify``: a muscle's parameters from recordings, with 95 % intervals.

The door (:mod:`rig.identify.door`: :func:`check_options`, :func:`as_input`):
every argument and input is checked before any work. Then the pipeline, per recording then across
recordings (steps 1-3 are :func:`rig.identify.prepare.analyse`, one recording
at a time; 4 is :func:`rig.identify.answer.method_result`):

1. **Spectrum** (:mod:`rig.analysis.lpm`): the local polynomial estimate of
   the frequency response, its coherence and the output noise level per bin,
   valid for records that neither start nor end at rest.
2. **Start and nuisances** (:func:`.methods.eq8_fit.initial_guess`): a linear fit of
   the Eq. (8) form over a grid of delays gives starting values, the delay
   (``delay="auto"``) and the transducer's sign (a negative G0 is reported
   as ``sign = -1`` and the force inverted). The DC offset is never fitted:
   the DC bin is left out; a ramp of baseline drift is projected out with
   the transient (:mod:`.methods.residual`).
3. **Per recording** (:mod:`.methods.eq8_fit`): elastic and isometric loads, Eq. (8)
   exactly, fitted in ``(G0, alpha + beta, alpha beta, delay)``; both rates
   fastest first with seeded bootstrap intervals.
4. **Joint** (:mod:`.methods.joint`): the exact model (Eq. 7 at each load) fitted to
   all recordings at once: ki, kp, B, C, beta and k (Eq. 16) with intervals,
   or nulls with the reason where the loads do not determine them.
5. **Paper's way** (:mod:`.paper`): Figs. 2-3's straight lines, beside it.
6. **Checks** (:mod:`.adequacy.checks`): the lack-of-fit test of every fit against the
   local polynomial noise (no answer below p = 0.001 unless ``allow_misfit``),
   clipping, implausible delays, and noise shared between recordings (the
   joint covariance then allows for it).

``method="freq"`` weights each DFT bin by its measured noise over the band up
to ``f_max_hz``; ``method="time"`` fits the force trace itself (all bins,
equal weights: the least-squares fit of the trace, by Parseval's identity).
``method="sysid"`` runs freq, then the rig's MuJoCo model in the loop from its
answer (:mod:`rig.identify.sysid`), whose answer is the result's.

Recordings with a length channel (a lever in length mode,
:attr:`rig.io.input_recording.InputRecording.is_lever`) go to the lever's
time method instead (:mod:`rig.identify.lever`: F = Hx X + Hu U + F0 fitted in
the time domain, whatever ``method`` of "freq", "time", "both" is asked; a mix
with a load's recordings, ``fix`` and ``"sysid"`` are refused there).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from rig.model.params import Muscle
from rig.identify.door import (DEFAULT_F_MAX_HZ, SYSID_NEEDS_DELAY, as_input, as_inputs,
                               check_options)
from rig.identify.fixed import NAMES
from rig.identify.adequacy.linearity import meter
from rig.identify.answer import method_result
from rig.identify.paper import paper_way
from rig.identify.result import IdentifyResult
from rig.identify.stepped import correct as correct_step_error
from rig.identify.prepare import Analysis, analyse

__all__ = ["DEFAULT_F_MAX_HZ", "SYSID_NEEDS_DELAY", "Analysis", "as_input", "check_options",
           "identify"]

METHODS = ("freq", "time")


def identify(inputs, *, method: str = "freq", delay="auto", fix: dict | None = None,
             seed: int = 0, nthread: int | None = None, progress=None,
             f_max_hz: float = DEFAULT_F_MAX_HZ, linear_band: str = "full",
             allow_misfit: bool = False) -> IdentifyResult:
    """Identify the muscle's parameters from recordings (see module doc).

    Parameters
    ----------
    inputs : list of InputRecording or Recording
        From :func:`rig.identify.load_inputs`, :meth:`InputRecording.from_arrays`,
        or simulations (:func:`rig.simulate`; see :func:`as_input`). One
        recording may be given alone.
    method : {"freq", "time", "both", "sysid"}
        ``both`` runs the two; ``parameters`` then holds the frequency answer.
        ``sysid`` runs freq, then the rig's MuJoCo model in the loop from its
        answer (:func:`rig.identify.sysid.identify_sysid`, extra ``[sysid]``;
        slow on long records), whose answer fills ``parameters``; it needs a
        given ``delay``.
    delay : "auto" or float
        ``"auto"`` fits one pure delay per recording; a number (s) holds it.
    fix : dict, optional
        Parameters held (ki, kp, B, C, beta; not all five): ``{"beta": 13.05}``
        in SI, or strings as ``--fix`` takes them, ``{"ki": "380"}`` in g/mm
        (:func:`rig.identify.fixed.check_fix`); or ``--fix``'s own form,
        ``"beta=13.05"`` (several: ``"beta=13.05, ki=380"``).
    seed : int
        Seeds the bootstrap of the rates' intervals: same inputs and seed,
        same result dictionary.
    nthread : int, optional
        Threads for the per-recording stage (default: one per recording, at
        most the number of cores).
    progress : callable, optional
        ``progress(done, total)`` after each stage.
    f_max_hz : float
        Upper edge of the spectrum and of the frequency method's band, Hz.
    linear_band : {"full", "auto"}
        ``"auto"``: where a recording of the periodic design shows nonlinear
        distortion (rig.identify.adequacy.linearity), fit it only on the longest run of
        bands where the distortion is below the noise; ``"full"``: the whole
        band. Either way each periodic recording reports its
        ``nonlinear_distortion`` in ``diagnostics.recordings``.
    allow_misfit : bool
        A model that does not fit the recordings within their noise (the
        lack-of-fit test, :mod:`rig.identify.adequacy.checks`) gives no answer
        (``ok`` False) unless this is True: then the answer comes with every
        interval widened by the residual's scale, and a message saying so.

    Returns
    -------
    IdentifyResult
        ``ok`` False (the CLI's exit 1) when a fit did not converge, the
        coherence is too low everywhere or the model does not fit; ``muscle`` the answer as a Muscle
        (None when a parameter is not identified, the reason in
        ``parameters``); ``to_dict()`` is the JSON.

    Raises
    ------
    ParameterError
        For bad arguments (:func:`check_options`) or a record too short for
        the band; with ``method="sysid"``, mujoco.sysid missing.

    Examples
    --------
    >>> from rig import Load, Muscle
    >>> from rig.identify import identify, synthetic_recording
    >>> m = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
    >>> recs = [synthetic_recording(m, ld, duration_s=16, seed=i, noise_fraction=0.05)
    ...         for i, ld in enumerate([Load.from_paper_units(ke=30), Load.isometric()])]
    >>> res = identify(recs)
    >>> res.ok, round(res.to_dict()["parameters"]["beta_per_s"]["value"])
    (True, 40)
    """
    fixed = check_options(method=method, delay=delay, fix=fix, seed=seed, nthread=nthread,
                          progress=progress, f_max_hz=f_max_hz, linear_band=linear_band,
                          allow_misfit=allow_misfit)
    inputs = as_inputs(inputs)
    if any(r.is_lever for r in inputs):     # a length channel: the lever's time method
        from rig.identify.lever import check_lever_options, identify_lever
        check_lever_options(inputs, method=method, fix=fixed)
        return identify_lever(inputs, delay=delay, allow_misfit=allow_misfit, progress=progress,
                              seed=seed, method=method)
    if method == "sysid":
        return _sysid(inputs, fixed, float(delay), seed, nthread, progress, f_max_hz,
                      linear_band, allow_misfit)
    return _freq_time(inputs, method, delay, fixed, seed, nthread, progress, f_max_hz,
                      linear_band, allow_misfit)


def _sysid(inputs, fixed, delay, seed, nthread, progress, f_max_hz, linear_band,
           allow_misfit) -> IdentifyResult:
    """``method="sysid"``: the freq answer as the start, then mujoco.sysid's answer.

    The result keeps the freq run (its per-recording fits, loads and paper's
    way fill those entries of the JSON) beside ``methods["sysid"]``, whose
    parameters are the answer: ``ok`` is sysid's, and the messages are the
    freq run's followed by sysid's. ``progress`` runs once over both stages.
    """
    from rig.identify.sysid.fit import DEFAULT_MAX_ITER, identify_sysid
    n_freq = len(inputs) + 2                   # _freq_time's stages with one method
    n_sysid = 3 * DEFAULT_MAX_ITER             # identify_sysid's (at most three stages)

    def stage(offset, rest):
        if progress is None:
            return None
        return lambda done, total: progress(offset + done, offset + total + rest)

    freq = _freq_time(inputs, "freq", delay, fixed, seed, nthread, stage(0, n_sysid),
                      f_max_hz, linear_band, allow_misfit)
    try:
        start = freq.muscle if freq.ok else None
    except ValueError:                         # an answer the Muscle refuses: the preset
        start = None
    t0 = time.perf_counter()
    sres = identify_sysid(inputs, fix=fixed, seed=seed, threads=nthread, delay_s=delay,
                          start=start, progress=stage(n_freq, 0))
    diag = {**freq.diagnostics,
            "messages": list(freq.diagnostics.get("messages") or [])
            + list(sres.diagnostics.get("messages") or [])}
    return IdentifyResult(ok=bool(sres.ok), method="sysid",
                          methods={**freq.methods, "sysid": sres}, paper_way=freq.paper_way,
                          diagnostics=diag, analyses=freq.analyses,
                          timing_s={**freq.timing_s, "sysid_s": time.perf_counter() - t0})


def _freq_time(inputs, method, delay, fixed, seed, nthread, progress, f_max_hz, linear_band,
               allow_misfit) -> IdentifyResult:
    """``method`` "freq", "time" or "both" on checked inputs (the module doc's steps)."""
    distortion = meter(inputs)
    bands = [(d or {}).get("linear_band_hz") if linear_band == "auto" else None
             for d in distortion]
    # the meter's verdict joins the adequacy rule, except where linear_band="auto" fits a
    # recording only on the band the meter found linear
    judged = [None if b is not None else d for d, b in zip(distortion, bands)]
    methods = METHODS if method == "both" else (method,)
    t0 = time.perf_counter()
    total = len(inputs) + len(methods) + 1
    done = [0]

    def tick():
        done[0] += 1
        if progress is not None:
            progress(done[0], total)

    workers = nthread or max(1, min(len(inputs), os.cpu_count() or 1))

    def job(item):
        # a wild trial overflows: every fit checks its own values, so numpy's warnings
        # (per thread: errstate does not reach the pool's threads from here) stay quiet
        with np.errstate(all="ignore"):
            return analyse(item[0], item[1], methods, delay, f_max_hz, seed,
                           bands[item[0]])

    if workers > 1 and len(inputs) > 1:
        with ThreadPoolExecutor(max_workers=workers) as ex:
            analyses = []
            for a in ex.map(job, list(enumerate(inputs))):
                analyses.append(a)
                tick()
    else:
        analyses = []
        for item in enumerate(inputs):
            analyses.append(job(item))
            tick()
    t1 = time.perf_counter()
    results = {}
    timing = {"per_recording_s": t1 - t0}
    for m in methods:
        tm = time.perf_counter()
        prev = results.get("freq")
        start = None
        if prev is not None and prev.ok and all(prev.parameters[n].value is not None
                                                for n in NAMES):
            start = Muscle(**{n: prev.parameters[n].value for n in NAMES})
        with np.errstate(all="ignore"):
            results[m] = method_result(m, analyses, fixed, delay == "auto", seed, start,
                                       allow_misfit=allow_misfit, distortion=judged)
            # a rig recording's own step error out of the answer (rig.identify.stepped)
            results[m] = correct_step_error(m, analyses, results[m], fixed, delay == "auto")
        timing[f"{m}_joint_s"] = time.perf_counter() - tm
        tick()
    src = methods[0]
    el = [a for a in analyses if a.fits[src] is not None]
    if el and not all(a.fits[src].success for a in el):
        pw = {"available": False, "reason": "an Eq. (8) fit did not converge"}
    elif el:
        pw = paper_way([(a.fits[src].rates[0].value, a.fits[src].rates[1].value) for a in el],
                       [a.fits[src].G0.value for a in el], [a.rec.load for a in el])
        pw["from_method"] = src
    else:
        pw = {"available": False, "reason": "no elastic or isometric recording"}
    tick()
    ok = all(r.ok for r in results.values())
    diag = {"seed": int(seed), "delay": delay if isinstance(delay, str) else float(delay),
            "fixed_si": {k: float(v) for k, v in sorted(fixed.items())},
            "f_max_hz": float(f_max_hz),
            "recordings": [{"file": a.rec.file, "source": a.rec.source,
                            "samples": a.rec.n_samples, "interval_s": a.rec.sample_interval_s,
                            "stimuli": int(a.rec.stimulus_times_s.size),
                            "average_steps": int(a.rec.average_steps)} for a in analyses],
            "messages": list(dict.fromkeys(                          # once each, in order
                [w for r in inputs for w in r.warnings]                # the readers' notes
                + [m for r in results.values() for m in r.diagnostics["messages"]]))}
    for entry, d, b in zip(diag["recordings"], distortion, bands):
        if d is not None:
            entry["nonlinear_distortion"] = d
            entry["fit_band_hz"] = b
    diag["messages"] += sorted({d["message"] for d in distortion if d and d.get("message")})
    diag["linear_band"] = linear_band
    first = results[methods[0]]
    diag["lack_of_fit"] = first.diagnostics.get("lack_of_fit")     # the answer's method's
    diag["misfit_rejected"] = first.diagnostics.get("misfit_rejected")
    diag["step_error"] = first.diagnostics.get("step_error")
    diag["allow_misfit"] = bool(allow_misfit)
    # the adequacy rule's verdict and its nested tests, the answer's method's
    diag["adequacy"] = first.diagnostics.get("adequacy")
    diag["joint_vs_free"] = first.diagnostics.get("joint_vs_free")
    diag["shared_beta"] = first.diagnostics.get("shared_beta")
    diag["variant_score"] = first.diagnostics.get("variant_score")
    timing["total_s"] = time.perf_counter() - t0
    return IdentifyResult(ok=ok, method=method, methods=results, paper_way=pw,
                          diagnostics=diag, analyses=tuple(analyses), timing_s=timing)

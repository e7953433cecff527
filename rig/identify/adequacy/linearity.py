"""How linear is each recording? The meter of rig.analysis.bla on identify's inputs.

A recording made with the periodic design (rig.model.periodic) is measured
with the best linear approximation, its noise and its nonlinear distortion
(rig.analysis.bla), before any fit:

* a **rig recording** carries its design in its metadata (``periodic``: P, M,
  T and the sample range of every realisation and period): one file is one
  experiment. Its aliasing floor (the block mean of the stepped linear model,
  rig.theory.aliasing) is the measurement chain's, taken from the file's own
  muscle, load and step as ``rig response`` takes it; no fit reads it.
* a **lab's files**, one realisation each (``period_s``, ``periods`` and
  optionally ``realisation`` and ``experiment`` from the manifest or
  :meth:`rig.io.input_recording.InputRecording.from_arrays`), each one leading
  transient period then ``periods`` periods of one train: files with the same
  load and ``period_s`` form one experiment unless an ``experiment`` key says
  otherwise. No floor (a lab's noise is far above it).

Each recording of an experiment reports the experiment's
``nonlinear_distortion`` (rig.analysis.bla.detect_nonlinear_distortion) and
``linear_band_hz``: the longest run of tested bands where distortion is not
detected and its estimate is at most the noise; ``identify(...,
linear_band="auto")`` fits each recording there.
"""

from __future__ import annotations

import math

import numpy as np

from rig.analysis import bla
from rig.errors import ParameterError
from rig.identify.methods.residual import Prepared
from rig.model.periodic import PeriodicLayout

__all__ = ["LINEAR_BANDS", "band_prepared", "check_realisations", "experiments", "linear_band",
           "meter", "periodic_fields"]

#: Values of identify's ``linear_band``: the whole band, or the meter's choice.
LINEAR_BANDS = ("full", "auto")


def periodic_fields(rec) -> dict | None:
    """The periodic design of one input: period_s, periods, realisation, experiment, layout.

    None for an input without one. ``layout`` is the rig file's own (all its
    realisations), else None (one realisation per file).
    """
    meta = getattr(rec, "meta", None) or {}
    if isinstance(meta.get("periodic"), dict):
        lay = PeriodicLayout.from_meta(meta["periodic"])
        return {"period_s": lay.period_s, "periods": lay.periods, "realisation": None,
                "experiment": getattr(rec, "experiment", None), "layout": lay}
    T, P = getattr(rec, "period_s", None), getattr(rec, "periods", None)
    if T is None or P is None:
        return None
    return {"period_s": float(T), "periods": int(P),
            "realisation": getattr(rec, "realisation", None),
            "experiment": getattr(rec, "experiment", None), "layout": None}


def experiments(inputs) -> list[tuple[str, list[int]]]:
    """The experiments among the inputs: ``(label, input indices)``, in input order.

    A rig file with its own layout is an experiment by itself; a lab's files
    group by ``experiment`` if given, else by load and ``period_s``.
    """
    groups: dict = {}
    for i, rec in enumerate(inputs):
        pf = periodic_fields(rec)
        if pf is None:
            continue
        if pf["layout"] is not None:
            key = ("file", i)
            label = pf["experiment"] or str(rec.file)
        elif pf["experiment"] is not None:
            key = ("named", pf["experiment"])
            label = str(pf["experiment"])
        else:
            ld = rec.load
            key = ("load", ld.ke, ld.M, ld.D, pf["period_s"], pf["periods"])
            label = (f"period {pf['period_s']:g} s under ke "
                     + ("inf" if math.isinf(ld.ke) else f"{ld.ke:g} N/m")
                     + (f", M {ld.M:g} kg" if ld.M else "") + (f", D {ld.D:g} N*s/m"
                                                               if ld.D else ""))
        groups.setdefault(key, (label, []))[1].append(i)
    return list(groups.values())


def check_realisations(inputs) -> None:
    """Refuse an experiment of a lab's files whose realisations are not distinct.

    The meter's distortion is the spread between realisations, each a train of
    its own (rig.analysis.bla): two files labelled with one ``realisation``, or
    one train played twice (the same stimulus samples under two labels), would
    count one realisation twice and hide the distortion. A rig file's own
    layout holds its realisations and is not checked here.

    Parameters
    ----------
    inputs : sequence of InputRecording

    Raises
    ------
    ParameterError
        ``{file}: ...`` naming both files: the same ``realisation`` label, or
        the same stimulus samples.
    """
    for _label, idx in experiments(inputs):
        if periodic_fields(inputs[idx[0]])["layout"] is not None:
            continue
        seen: list = []
        for i in idx:
            rec = inputs[i]
            pos = np.round(np.asarray(rec.stimulus_times_s, dtype=float)
                           / rec.sample_interval_s).astype(np.int64)
            for other, opos in seen:
                if (rec.realisation is not None and rec.realisation == other.realisation):
                    raise ParameterError(
                        f"{rec.file}: realisation = {rec.realisation} is also "
                        f"{other.file}'s: each realisation of an experiment is one file with "
                        "a label of its own (1, 2, ...)", arguments=("realisation",))
                if np.array_equal(pos, opos):
                    raise ParameterError(
                        f"{rec.file}: has the same stimulus samples as {other.file}: one "
                        "train played twice is one realisation (the distortion is the spread "
                        "between different trains); give each realisation its own train")
            seen.append((rec, pos))


def linear_band(est, detection: dict, band_hz=bla.TEST_BAND_HZ) -> list[float] | None:
    """The longest run of tested bands without distortion (detected or above the noise), Hz.

    None when nothing was detected (the whole band is linear as far as the
    meter can tell) or when no band qualifies.
    """
    if not detection.get("detected"):
        return None
    test = np.flatnonzero((est.frequency_hz >= band_hz[0]) & (est.frequency_hz <= band_hz[1]))
    rejected = bla.holm_reject(est.p_value[test], detection["alpha"])
    ok = ~rejected & (est.distortion_var[test] <= est.noise_var[test] + est.floor_var[test])
    best, run = None, []
    for j, good in zip(test, ok):
        if good:
            run.append(j)
            if best is None or len(run) > len(best):
                best = list(run)
        else:
            run = []
    if not best:
        return None
    return [float(est.band_lo_hz[best[0]]), float(est.band_hi_hz[best[-1]])]


def band_prepared(pr: Prepared, record_s: float, band_hz) -> Prepared:
    """A prepared recording restricted to the bins in ``band_hz`` = [lo, hi] Hz.

    The fit then sees only those bins (their weights unchanged); ``n_real``
    counts their real and imaginary parts.

    Raises
    ------
    ParameterError
        If the band holds no bin of the record.
    """
    f = pr.bins / record_s
    keep = (f >= band_hz[0]) & (f <= band_hz[1])
    if not keep.any():
        raise ParameterError(f"the linear band {band_hz[0]:g}-{band_hz[1]:g} Hz holds no bin "
                             f"of a {record_s:g} s record")
    return pr.subset(keep)


def _floor(rec, period_s: float):
    if getattr(rec, "source", None) != "rig" or rec.truth is None or not rec.step_s:
        return None
    from rig.theory.aliasing import stepped_gain
    return stepped_gain(rec.truth, rec.load, dt=float(rec.step_s),
                        integrator=str(rec.meta.get("integrator", "implicitfast")),
                        period_s=period_s)


def meter(inputs, *, bins_per_band: int = 8) -> list[dict | None]:
    """Per input, its experiment's ``nonlinear_distortion`` (None: no periodic design).

    Returns
    -------
    list of dict or None
        One per input: the detection summary with ``experiment``,
        ``realisations``, ``periods``, ``period_s``, ``linear_band_hz`` and
        ``message`` (the bias diagnostic when detected), or, for an experiment
        that cannot be measured (one realisation), ``detected`` None and the
        ``reason``.
    """
    out: list = [None] * len(inputs)
    for label, idx in experiments(inputs):
        first = inputs[idx[0]]
        pf = periodic_fields(first)
        T, P = pf["period_s"], pf["periods"]
        fs = 1.0 / first.sample_interval_s
        try:
            if pf["layout"] is not None:
                lay = pf["layout"]
                times = bla.period_times_from_record(first.stimulus_times_s, lay, fs)
                sp = bla.periodic_spectra(first.g_N, lay, times, fs,
                                          average_steps=first.average_steps,
                                          step_s=first.step_s)
                M = lay.realisations
            else:
                if len(idx) < 2:
                    raise ParameterError("one realisation: the distortion is the spread "
                                         "between realisations; give at least two files "
                                         "(manifest key realisation)")
                recs = [inputs[i] for i in idx]
                if any(r.sample_interval_s != first.sample_interval_s for r in recs):
                    raise ParameterError("its files are sampled at different rates")
                sp = bla.spectra_from_records([(r.g_N, r.stimulus_times_s) for r in recs],
                                              fs, T, P, average_steps=first.average_steps,
                                              step_s=first.step_s)
                M = len(idx)
        except ParameterError as exc:
            for i in idx:
                out[i] = {"detected": None, "experiment": label, "reason": str(exc)}
            continue
        gain = _floor(first, T) if pf["layout"] is not None else None
        fl = None if gain is None else bla.aliasing_floor(
            sp.frequency_hz, gain, sample_interval_s=first.sample_interval_s, step_s=first.step_s,
            average_steps=first.average_steps)
        est = bla.best_linear_approximation(sp, bins_per_band=bins_per_band, floor_gain=fl)
        nd = bla.detect_nonlinear_distortion(est)
        band = linear_band(est, nd)
        msg = None
        if nd["detected"]:
            lo, hi = nd["band_hz"]
            msg = (f"{label}: nonlinear distortion detected in {lo:g}-{hi:g} Hz (up to "
                   f"{nd['max_ratio_db']:.1f} dB over the noise): the linear parameters are "
                   "biased by it in that band"
                   + (f"; linear_band='auto' fits on {band[0]:g}-{band[1]:g} Hz, where it is "
                      "below the noise" if band else "; no band is free of it"))
        for i in idx:
            out[i] = {**nd, "experiment": label, "realisations": int(M), "periods": int(P),
                      "period_s": float(T), "linear_band_hz": band, "message": msg}
    return out

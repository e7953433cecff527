"""The lever method's answer: estimates per parameter (or why not), diagnostics, the result.

:func:`identify_lever` is what :func:`rig.identify.identify` runs on lever
recordings (rig.identify.lever.design says which parameters they identify):
the grid start (:mod:`.start`, over delays too where one is fitted), the
least-squares fit (:mod:`.fit`, with one delay per stimulated recording: a
nuisance parameter with its interval, ``diagnostics.lever.delays``; where the
lack-of-fit test refuses it, from the start's alternatives too, keeping the
lowest sum of squares, whose verdict is the answer's), then each
of ki, kp, B, C, beta and k (Eq. 16) as an Estimate with its 95 % interval,
or null with its reason; the lack-of-fit verdict per recording (no answer
below p = 0.001 unless ``allow_misfit``, as the adequacy rule); the
isometric regime's combinations (the unordered rates, ki C/B) in
``diagnostics["lever"]["combinations"]``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from rig.identify.lever.design import as_lever_data, check_delay, delays_of, regime_of
from rig.identify.lever.fit import LACK_OF_FIT_P, PRECISION, REGIMES, Z95, fit_lever
from rig.identify.lever.result import LeverIdentifyResult
from rig.identify.lever.start import grid_start, mixed_start
from rig.identify.result import Estimate, MethodResult
from rig.model import units

__all__ = ["METHOD", "identify_lever"]

#: The method's name in the result's ``method``; its ``methods`` entry is ``"time"`` (it is
#: the time method, on two inputs), where the report (rig.output.identify_report) looks.
METHOD = "lever-time"

#: ``loads_used`` of the result: the lever needs none.
_LOADS = {"reason": "lever recordings: the length is imposed by the lever (no load); Hx and "
                    "Hu of rig.theory.lever are fitted to the force; a load's recording "
                    "fitted beside them keeps its own load (diagnostics.recordings)"}
_PASSIVE_WHY = ("no stimuli in any recording: the force answers the length alone, Hx = ki "
                "(B s + kp)/(B s + kp + ki), in which C and beta do not appear")
_ISO_WHY = ("the length is held in every recording: the force is the isometric twitch "
            "Hu = (ki C/B)/((s + alpha)(s + beta)) alone, which gives the unordered rates "
            "{(kp + ki)/B, beta} and ki C/B only (diagnostics.lever.combinations, with the "
            "delay); a length that varies tells them apart")


#: The reason of a value given without its interval.
_NO_INTERVAL = ("no interval: the recordings do not determine it at the optimum (its "
                "Jacobian column is nil: a parameter run to its bound, or one the fit cannot "
                "tell from another)")


def _estimate(fit, name: str) -> Estimate:
    ci = fit.interval(name)
    return Estimate(fit.values[name], ci, None if ci is not None else _NO_INTERVAL)


def _ci(fit, name: str):
    ci = fit.interval(name)
    return None if ci is None else list(ci)


def _k_estimate(fit) -> Estimate:
    """k = ki kp/(ki + kp) (Eq. 16), its interval by the delta method on the logs."""
    ki, kp = fit.values["ki"], fit.values["kp"]
    g = np.array([kp / (ki + kp), ki / (ki + kp), 0.0][:3])
    cov = fit.log_cov[:3, :3]
    k = ki * kp / (ki + kp)
    if not np.all(np.isfinite(cov)):
        return Estimate(k, None, _NO_INTERVAL)
    sd = max(math.sqrt(max(float(g @ cov @ g), 0.0)), PRECISION / Z95)
    return Estimate(k, (k * math.exp(-Z95 * sd), k * math.exp(Z95 * sd)))


def _parameters(fit, regime: str, refused: str | None) -> dict:
    names = ("ki", "kp", "B", "C", "beta", "k")
    if refused is not None:
        return {n: Estimate.null(refused) for n in names}
    if regime == "isometric":
        return {n: Estimate.null(_ISO_WHY) for n in names}
    out = {n: (_estimate(fit, n) if n in REGIMES[regime] else Estimate.null(_PASSIVE_WHY))
           for n in names[:5]}
    out["k"] = _k_estimate(fit)
    return out


def _delay_entries(fit, datas, delays, given) -> list:
    """Per recording: the delay (s), its 95 % interval (None where held), and how it was set."""
    out = []
    for d, dv, ci, free in zip(datas, fit.delays_s, fit.delay_ci95_s, delays):
        if free is None:
            how = "fitted" if ci is not None else f"fitted; {_NO_INTERVAL}"
        elif d.sampling == "load":
            how = "none: a load's recording is taken from rest with no delay"
        elif not d.stimulus_times_s.size:
            how = "none: no stimuli"
        elif d.sampling == "stepped":
            how = "0: a rig recording sampled every step (stimuli on the engine's clock)"
        else:
            how = f"given ({given:g} s)"
        out.append({"file": d.name, "value_s": dv,
                    "ci95_s": None if ci is None else [ci[0], ci[1]], "how": how})
    return out


def _delay_line(entries) -> str:
    """``diagnostics.delay``: one line over the recordings (the report prints it)."""
    parts = []
    for e in entries:
        if e["how"].startswith("fitted") and e["ci95_s"] is not None:
            parts.append(f"{e['file']} {e['value_s'] * 1e3:.3g} ms (95 % "
                         f"{e['ci95_s'][0] * 1e3:.3g} to {e['ci95_s'][1] * 1e3:.3g} ms, fitted)")
        else:
            parts.append(f"{e['file']} {e['value_s'] * 1e3:.3g} ms ({e['how']})")
    return "; ".join(parts)


def _combinations(fit, delays) -> dict:
    if fit.regime != "isometric":
        return {}
    g = fit.values["G"]
    gi = fit.interval("G")
    return {"rates_per_s_unordered": [{"value": fit.values[r], "ci95": _ci(fit, r)}
                                      for r in ("r1", "r2")],
            "ki_C_over_B_g_per_s": {"value": units.force_from_si(g),
                                    "ci95": None if gi is None else
                                    [units.force_from_si(gi[0]), units.force_from_si(gi[1])]},
            "delays": delays,
            "note": "the rates are unordered: either may be beta"}


def identify_lever(inputs, *, delay="auto", allow_misfit: bool = False, progress=None,
                   seed: int = 0, method: str = "time") -> LeverIdentifyResult:
    """Fit the lever recordings (checked InputRecordings, all ``is_lever``) jointly.

    ``method``: ``"both"`` adds the frequency method
    (:func:`rig.identify.lever.freq.fit_lever_freq`) as a check beside the
    time method's answer, which stays the answer (the frequency method is 2 to
    35 times less precise here: docs/identify.md); ``methods["freq"]`` and
    ``diagnostics["lever_freq"]`` hold it, with whether each of the time
    method's values lies in its interval. ``"time"`` and ``"freq"`` run the
    time method alone.

    ``delay``: ``"auto"`` fits one electromechanical delay per recording with
    stimuli (the stimuli shifted by it; rig.identify.lever.design.delays_of
    says where none is fitted), a number (s) holds it. ``seed`` is recorded
    (the fit draws nothing at random: same inputs, same result).

    Returns
    -------
    LeverIdentifyResult
        ``ok`` False when the fit did not converge or a recording's lack-of-fit
        test rejects the model (and ``allow_misfit`` is False): then every
        parameter is null with the reason.
    """
    t0 = time.perf_counter()
    delay = check_delay(delay)
    regime = regime_of(inputs)
    datas = [as_lever_data(r, delay) for r in inputs]
    delays = delays_of(datas, delay)
    mixed = any(d.sampling == "load" for d in datas)
    start = mixed_start(datas, delays) if mixed else grid_start(datas, regime, delays)
    if progress is not None:
        progress(1, 3)
    messages = []
    if not start:
        refused = ("no start: no grid cell of the two rates gives a physical muscle"
                   if regime != "isometric" else
                   "no start: no grid cell of the two rates gives a positive gain ki C/B")
        params = _parameters(None, regime, refused)
        mres = MethodResult(name=METHOD, ok=False, parameters=params, per_recording=(),
                            loads_used=_LOADS, diagnostics={"messages": [refused]})
        return LeverIdentifyResult(ok=False, method=METHOD, methods={"time": mres},
                                   paper_way=_no_paper(),
                                   diagnostics={"messages": [refused], "seed": int(seed),
                                                "delay": "not fitted (no start)"},
                                   lever_fit=None, lever_data=tuple(datas),
                                   timing_s={"total_s": time.perf_counter() - t0})
    fit = fit_lever(datas, regime, start, delays)
    tried = 1
    for other in start.get("alternatives", []):     # a refused first fit: the next starts
        if fit.success and not any(lf["rejected"] for lf in fit.lack_of_fit):
            break
        again = fit_lever(datas, regime, other, delays)
        tried += 1
        if again.success and (not fit.success or again.cost < fit.cost):
            fit = again
    if progress is not None:
        progress(2, 3)
    rejected = [(d.name, lf) for d, lf in zip(datas, fit.lack_of_fit) if lf["rejected"]]
    refused = None
    if not fit.success:
        refused = f"the lever fit did not converge ({fit.message})"
    elif rejected and not allow_misfit:
        name, lf = rejected[0]
        refused = (f"{name}: the model does not fit within the noise (lack of fit p = "
                   f"{lf['p']:.3g} < {LACK_OF_FIT_P:g}; residual variance "
                   f"{lf['variance_ratio']:.3g} times the second-difference noise estimate; "
                   "coloured noise reads so too); allow_misfit=True gives the answer anyway")
    elif rejected:
        messages.append(f"{len(rejected)} recording(s) fail the lack-of-fit test; the answer "
                        "is given because allow_misfit=True (its intervals carry the "
                        "residual's scale)")
    if refused:
        messages.append(refused)
    ok = refused is None
    params = _parameters(fit, regime, refused)
    dly = _delay_entries(fit, datas, delays, delay)
    bare = [n for n, e in params.items() if e.value is not None and e.ci95 is None]
    if bare:
        messages.append(f"{', '.join(bare)}: given without an interval ("
                        f"{_NO_INTERVAL.removeprefix('no interval: ')})")
    if ok and any(e["ci95_s"] is not None and e["ci95_s"][1] < 0 for e in dly):
        messages.append("a fitted delay is below 0 with its whole interval (the force before "
                        "its stimulus): not physical; the stimulus times or the model are off")
    worst = min(fit.lack_of_fit, key=lambda lf: lf["p"])
    lof = {"test": "residual variance against the second-difference noise estimate "
                   "(one-sided z, white noise)", "p": worst["p"], "threshold": LACK_OF_FIT_P,
           "rejected": bool(rejected)}
    recs = [{"file": d.name, "source": r.source, "samples": d.n,
             "load": None if r.is_lever else r.load.to_dict("paper_named"),
             "interval_s": r.sample_interval_s, "stimuli": int(np.size(d.stimulus_times_s)),
             "length_peak_to_peak_mm": float(np.ptp(d.x_m)) * 1e3, "sampling": d.sampling,
             "length_held": bool(d.held), "delay": de,
             "offset_N": off, "residual_sd_N": rsd, "noise_sd_N": nsd, "lack_of_fit": lf}
            for d, r, off, rsd, nsd, lf, de in zip(datas, inputs, fit.offsets_N,
                                                   fit.residual_sd_N, fit.noise_sd_N,
                                                   fit.lack_of_fit, dly)]
    lever = {"regime": regime, "identified": list(REGIMES[regime]) if regime != "isometric"
             else [], "combinations": _combinations(fit, dly) if ok else {},
             "delays": dly if ok else [],
             "model": "F = Hx X + Hu U(t - d) + F0 (rig.theory.lever; d the delay, the "
                      "length 0 where held); stepped: MuJoCo's lever map "
                      "(rig.theory.lever_map) for rig recordings sampled every step; a "
                      "load's recording: Eq. (7)'s g + F0 from rest, no delay, sign +1",
             "start": {k: v for k, v in start.items() if k not in ("offsets",
                                                                     "alternatives")},
             "starts_tried": tried,
             "converged": fit.success}
    diag = {"seed": int(seed), "delay": _delay_line(dly), "messages": messages,
            "lack_of_fit": lof,
            "misfit_rejected": bool(rejected),
            "allow_misfit": bool(allow_misfit), "recordings": recs, "lever": lever,
            "adequacy": {"rejected": not ok, "reasons": [refused] if refused else []}}
    mres = MethodResult(name=METHOD, ok=ok, parameters=params, per_recording=(),
                        loads_used=_LOADS, diagnostics=diag)
    methods = {"time": mres}
    if method == "both":
        methods["freq"], diag["lever_freq"] = _freq_check(inputs, delay, allow_misfit, params)
    if progress is not None:
        progress(3, 3)
    return LeverIdentifyResult(ok=ok, method=METHOD, methods=methods,
                               paper_way=_no_paper(), diagnostics=diag,
                               lever_fit=fit, lever_data=tuple(datas),
                               timing_s={"total_s": time.perf_counter() - t0})


def _freq_check(inputs, delay, allow_misfit: bool, time_params: dict):
    """The frequency method beside the time method's answer: its MethodResult and a summary."""
    from rig.errors import ParameterError
    from rig.identify.lever.freq import fit_lever_freq
    names = ("ki", "kp", "B", "C", "beta", "k")
    try:
        ff = fit_lever_freq(inputs, delay=delay, allow_misfit=allow_misfit)
    except ParameterError as exc:
        why = f"the frequency method does not apply: {exc}"
        params = {n: Estimate.null(why) for n in names}
        return (MethodResult(name="lever-freq", ok=False, parameters=params, per_recording=(),
                             loads_used=_LOADS, diagnostics={"messages": [why]}),
                {"ok": False, "reason": why})
    params = {n: (Estimate.null(ff.reasons.get(n) or "not given") if ff.values.get(n) is None
                  else Estimate(ff.values[n], ff.ci95.get(n),
                                None if ff.ci95.get(n) is not None else ff.reasons.get(n)))
              for n in names}
    inside = {}
    for n in names:
        t, ci = time_params[n].value, params[n].ci95
        inside[n] = None if t is None or ci is None else bool(ci[0] <= t <= ci[1])
    summary = {"ok": bool(ff.ok), "lack_of_fit": dict(ff.lack_of_fit), "lines": int(ff.n_lines),
               "time_value_in_freq_interval": inside,
               "what": "rig.identify.lever.freq: Hx and Hu by the local polynomial method "
                       "with two inputs (rig.analysis.lpm2), the five parameters fitted to "
                       "them; a check beside the time method's answer"}
    return (MethodResult(name="lever-freq", ok=bool(ff.ok), parameters=params,
                         per_recording=(), loads_used=_LOADS, diagnostics=summary), summary)


def _no_paper() -> dict:
    return {"available": False, "reason": "lever recordings: the paper's lines need loads"}

"""One method's answer: the joint fit, the parameters and the per-recording estimates.

:func:`method_result` takes the per-recording analyses of :mod:`rig.identify.api` and,
for one method (``"freq"`` or ``"time"``), puts together what these
functions give, each doing one job:

* :func:`rig.identify.joint_answer.joint_answer` decides what the loads can
  determine (one elastic load: only its rates and G0, unless ``fix`` supplies
  beta, or ki, kp and B), starts and runs the joint fit of
  :mod:`rig.identify.methods.joint`;
* :func:`parameters` turns it into the five parameters and k (Eq. 16);
* :func:`per_recording` gives each recording's rates, alpha, beta and G0;
* :func:`loads_used` and :func:`diagnostics` describe the fit;
* :func:`rig.identify.adequacy.checks.check_fit` tests it (lack of fit, delays,
  shared noise);
* :func:`verdict` says whether there is an answer, and why not;
* :mod:`rig.identify.stepped` takes a rig recording's own step error out of the
  answer, and its tests are then run on the stepped model's residual
  (:func:`rig.identify.stepped.judge`), not the continuous model's.

An interval beyond a factor e**50 either way (``[0, inf)``) is no interval:
the parameter is reported null with that reason, like one the loads do not
determine, and where the loads determine every parameter there is no answer.

Every value that cannot be given is replaced by its reason. Nothing here
changes its inputs: the reweighted preparations of a refit are new objects.
"""

from __future__ import annotations

import math
from dataclasses import replace

from rig.theory import closed_form as cf
from rig.model import units
from rig.model.params import Muscle
from rig.identify.adequacy.checks import LACK_OF_FIT_ALPHA, check_fit
from rig.identify.stepped import apply as apply_step, correction, judged_on_steps, rejudge
from rig.identify.fixed import NAMES
from rig.identify.result import Estimate, MethodResult, RecordingEstimate
from rig.identify.methods.eq8_fit import RecordingFit
from rig.identify.joint_answer import UNBOUNDED, JointAnswer, joint_answer

__all__ = ["MIN_SNR", "diagnostics", "loads_used", "method_result", "parameters",
           "per_recording", "verdict"]

#: A recording whose response is not told from noise: the mean over the
#: coherence band of ``|H|**2 / var(H)`` is below this. For a force that
#: does not follow the stimuli that ratio is F-distributed with mean
#: ``dof / (dof - 2)`` = 1.03 and its mean over the band's >= 400 bins is
#: below 1.3 (many standard errors from 2); any usable record is far above
#: (a coherence estimate is biased up by noise and cannot serve).
MIN_SNR = 2.0


def _iv(v, ci, reason=None) -> Estimate:
    if ci is not None and not (math.isfinite(ci[0]) and math.isfinite(ci[1]) and ci[0] > 0.0):
        return Estimate.null(UNBOUNDED)
    if not math.isfinite(v):
        return Estimate.null("the fit gave a value that is not finite")
    return Estimate(float(v), None if ci is None else (float(ci[0]), float(ci[1])), reason)


def parameters(answer: JointAnswer, fixed) -> dict:
    """ki, kp, B, C, beta and k (Eq. 16) as Estimates (SI), each with its reason if null."""
    joint, reason = answer.joint, answer.reason
    params = {}
    for name in NAMES:
        if name in fixed:
            params[name] = Estimate(fixed[name], None, "held fixed", fixed=True)
        elif joint is None:
            params[name] = Estimate.null(reason)
        elif name in joint.unidentified:
            params[name] = Estimate.null(joint.unidentified[name])
        elif not joint.success:
            params[name] = Estimate.null("the joint fit did not converge: " + joint.message)
        else:
            params[name] = _iv(getattr(joint.muscle, name), joint.ci[name])
    if params["ki"].value is not None and params["kp"].value is not None:
        if "ki" in fixed and "kp" in fixed:
            params["k"] = Estimate(cf.k_effective(Muscle(ki=fixed["ki"], kp=fixed["kp"], B=1.0,
                                                         C=1.0, beta=1.0)), None,
                                   "from the fixed ki and kp (Eq. 16)")
        elif params["kp"].value == 0.0:
            params["k"] = Estimate(0.0, None, "kp = 0")
        else:
            v, ci = joint.derived(cf.k_effective)
            params["k"] = _iv(v, ci)
    else:
        params["k"] = Estimate.null("k (Eq. 16) needs ki and kp: "
                                    + (params["ki"].reason or params["kp"].reason or ""))
    return params


def _recording_estimate(a, fit: RecordingFit | None, beta_ref, joint, joint_ok):
    ld = a.rec.load
    if fit is not None:
        rates = tuple(_iv(r.value, r.ci95) for r in fit.rates)
        G0 = _iv(fit.G0.value, fit.G0.ci95)
        if any(r.value is None for r in rates):
            why = next(r.reason for r in rates if r.value is None)
            alpha_e = beta_e = Estimate.null(why)
        elif beta_ref is not None:
            ib = min((0, 1), key=lambda j: abs(math.log(rates[j].value / beta_ref)))
            beta_e, alpha_e = rates[ib], rates[1 - ib]
        else:
            why = ("one elastic recording cannot tell alpha from beta (Eq. 8 is symmetric "
                   "in its rates); give a second load or fix beta")
            alpha_e = beta_e = Estimate.null(why)
    else:
        why = "Eq. (8)'s two rates describe an elastic load; this load has mass or damping"
        rates = (Estimate.null(why), Estimate.null(why))
        alpha_e = Estimate.null(why + " (Eq. 9 does not apply)")
        if joint_ok:
            beta_e = _iv(joint.muscle.beta, joint.ci["beta"], None)
            v, ci = joint.derived(lambda m, ld=ld: float(abs(cf.G(m, ld, 0.0))))
            G0 = Estimate(v, ci, "from the joint fit at this load (Eq. 13)")
        else:
            beta_e = Estimate.null("needs the joint fit")
            G0 = Estimate.null("a load with mass or damping: G0 comes from the joint fit, "
                               "which gave no answer")
    return RecordingEstimate(file=a.rec.file, ke=ld.ke, M=ld.M, D=ld.D, rates=rates,
                             alpha=alpha_e, beta=beta_e, G0=G0,
                             coherence_mean=a.coherence_mean, sign=a.sign)


def per_recording(method, analyses, params: dict, answer: JointAnswer, factors=None) -> tuple:
    """Each recording's rates, alpha and beta (told apart by the joint or fixed beta), G0.

    ``factors``: per recording, the widening of its Eq. (8) intervals (a misfit allowed).
    """
    joint = answer.joint
    joint_ok = joint is not None and joint.success and not joint.unidentified
    beta_ref = params["beta"].value
    factors = factors or [1.0] * len(analyses)
    return tuple(_recording_estimate(a, None if a.fits[method] is None else
                                     a.fits[method].inflated(f), beta_ref, joint, joint_ok)
                 for a, f in zip(analyses, factors))


def loads_used(analyses, answer: JointAnswer, fixed) -> dict:
    """The ``loads_used`` entry of the JSON: which recordings, how many loads, why it works."""
    loads = [a.rec.load for a in analyses]
    n_loads = len({(ld.ke, ld.M, ld.D) for ld in loads})
    kes_g = sorted({a.rec.load.ke for a in analyses})
    return {
        "recordings": [a.rec.file for a in analyses],
        "distinct_loads": n_loads,
        "reason": (answer.reason if answer.joint is None else
                   f"beta is the rate the loads share: the exact model (Eq. 7 at each load) "
                   f"was fitted to all {len(analyses)} recordings at once, under "
                   f"{n_loads} distinct loads"
                   + ("" if not fixed else f", with {', '.join(sorted(fixed))} held fixed")
                   + "; two distinct loads determine all five parameters"),
        "ke_g_per_mm": [None if math.isinf(k) else units.stiffness_from_si(k) for k in kes_g],
    }


def _silent(analyses) -> list:
    """The recordings whose response is not told from noise (:data:`MIN_SNR`)."""
    return [a for a in analyses if a.snr_mean < MIN_SNR]


def diagnostics(method, analyses, answer: JointAnswer, checks=None) -> dict:
    """The method's ``diagnostics``: per recording, messages (why no answer) and the joint fit.

    ``checks`` (:func:`rig.identify.adequacy.checks.check_fit`) adds ``lack_of_fit`` (the joint
    model's, else the Eq. (8) fits' together), each recording's own, the residual
    correlation between recordings and their messages.
    """
    joint = answer.joint
    msgs = list(answer.messages)
    per = []
    lofs = checks.per_recording if checks is not None else [None] * len(analyses)
    for a, dl, lof in zip(analyses, (joint.delays if joint is not None else
                                     [None] * len(analyses)), lofs):
        f = a.fits[method]
        d = {"file": a.rec.file, "sign": a.sign, "guess_delay_s": a.guess["delay_s"],
             "stimulus_placement_error_s": a.placement_error_s,
             "samples_not_fitted": a.skipped_samples,
             "n_bins": int(a.preps[method].bins.size), "spectrum_dof": a.spectrum.dof}
        if f is not None:
            d["snr_mean"] = a.snr_mean
            d.update({"delay_s": f.delay.value,
                      "delay_ci95_s": None if f.delay.ci95 is None else list(f.delay.ci95),
                      "alpha_plus_beta_per_s": f.q, "alpha_times_beta_per_s2": f.p,
                      "complex_roots": f.complex_roots, "residual_variance": f.s2,
                      "dof": f.dof, "converged": f.success, "nfev": f.nfev})
            if not f.success:
                msgs.append(f"{a.rec.file}: the Eq. (8) fit did not converge: {f.message}")
        if dl is not None:
            d["joint_delay_s"] = dl[0]
            d["joint_delay_ci95_s"] = None if dl[1] is None else list(dl[1])
        if checks is not None:
            d["lack_of_fit"] = None if lof is None else lof.to_dict()
        per.append(d)
    for a in _silent(analyses):
        msgs.append(f"{a.rec.file}: the response is not told from noise (coherence "
                    f"{a.coherence_mean:.2f}; mean |H|^2/var(H) {a.snr_mean:.2f} < "
                    f"{MIN_SNR:g}): the force does not follow the stimuli")
    if checks is not None:
        msgs += list(checks.messages)
    diag = {"per_recording": per, "messages": msgs}
    if checks is not None:
        diag["lack_of_fit"] = None if checks.overall is None else checks.overall.to_dict()
        diag["lack_of_fit_alpha"] = LACK_OF_FIT_ALPHA
        diag["misfit_interval_factor"] = checks.joint_factor
        # the misfit rule's verdict (any fit's p below the level, or clipping): no answer
        # without allow_misfit, widened intervals with it
        diag["misfit_rejected"] = bool(checks.rejected)
        diag["adequacy"] = None if checks.adequacy is None else checks.adequacy.to_dict()
        diag["joint_vs_free"] = checks.joint_vs_free
        diag["shared_beta"] = checks.shared_beta
        diag["variant_score"] = checks.variant_score
        if joint is not None:
            diag["residual_correlation"] = joint.correlation
    if joint is not None:
        diag["joint"] = {"converged": joint.success, "message": joint.message,
                         "nfev": joint.nfev, "residual_variance": joint.s2, "dof": joint.dof,
                         "cond_JtJ": joint.cond, "singular_values": list(joint.singular_values),
                         "free": list(joint.free), "fixed": list(joint.fixed),
                         "unidentified": dict(joint.unidentified)}
    return diag


def verdict(method, analyses, answer: JointAnswer, params: dict, messages,
            misfit: bool = False) -> tuple:
    """``(ok, parameters)``: every fit converged, every recording responds and the model
    fits (``misfit`` False); else no answer.

    Without an answer every parameter not held is null, the reason naming ``messages``.
    """
    joint = answer.joint
    ok = (all(a.fits[method] is None or a.fits[method].success for a in analyses)
          and (joint is None or joint.success) and not _silent(analyses) and not misfit)
    if ok:
        return True, params
    why = "no answer: " + ("; ".join(messages) or "a fit failed")
    return False, {name: (e if e.fixed else Estimate.null(why)) for name, e in params.items()}


def method_result(method, analyses, fixed, auto, seed, start=None,
                  allow_misfit: bool = False, distortion=None) -> MethodResult:
    """The answer of ``method`` from the per-recording analyses (see module doc).

    ``fixed``: name -> SI value held; ``auto``: fit the delays; ``seed``: not
    used here (the per-recording bootstrap took it); ``start``: a starting
    muscle (the other method's answer), else one from the per-recording fits;
    ``allow_misfit``: a model that does not fit (:mod:`rig.identify.adequacy.checks`)
    gives its answer with widened intervals instead of none; ``distortion``:
    per recording the periodic meter's verdict (or None), one of the
    adequacy rule's tests.
    """
    answer = joint_answer(method, analyses, fixed, auto, start)
    # noisy rig recordings are judged on the stepped model's residual: the score test is run
    # there, and here only if these continuous checks turn out to decide after all
    stepped = judged_on_steps(analyses)
    checks = check_fit(method, analyses, answer.joint, auto, allow_misfit, fixed=fixed,
                       distortion=distortion, score=not stepped)
    j = answer.joint
    ok_j = j is not None and j.success and not j.unidentified
    corr = correction(method, analyses, j.muscle if ok_j else None,
                      [d for d, _ in j.delays] if ok_j else [],
                      None if checks.joint is None else checks.joint.p_value, fixed, auto)
    # a rig recording: judged on the stepped model's residual (rig.identify.stepped)
    judged, corr, j_judged = rejudge(method, analyses, j, checks, corr, fixed, auto,
                                     allow_misfit, distortion)
    if stepped and judged is checks:            # the continuous checks decide: with the score
        full = check_fit(method, analyses, answer.joint, auto, allow_misfit, fixed=fixed,
                         distortion=distortion)
        judged, corr, j_judged = rejudge(method, analyses, j, full, corr, fixed, auto,
                                         allow_misfit, distortion)
    checks = judged
    answer = replace(answer, joint=j_judged)
    if answer.joint is not None and checks.joint_factor > 1.0:
        answer = replace(answer, joint=answer.joint.inflated(checks.joint_factor))
    params = parameters(answer, fixed)
    per = per_recording(method, analyses, params, answer, checks.factors)
    diag = diagnostics(method, analyses, answer, checks)
    refused = checks.rejected and not allow_misfit
    # a refusal's reason is the rule's first (the rest are in diagnostics.messages)
    why = ([checks.adequacy.reasons[0] + " (diagnostics.adequacy)"]
           if refused and checks.adequacy is not None and checks.adequacy.reasons
           else diag["messages"])
    ok, params = verdict(method, analyses, answer, params, why, misfit=refused)
    result = MethodResult(name=method, ok=ok, parameters=params, per_recording=per,
                          loads_used=loads_used(analyses, answer, fixed), diagnostics=diag,
                          fit_muscle=j.muscle if ok_j else None)
    if corr.muscle is None:     # nothing corrected: identify says why (stepped.correct)
        return result
    return apply_step(result, corr, analyses)      # the rig's step error out of the answer


"""One method's answer: the joint fit, the parameters and the per-recording estimates.

:func:`method_result` takes the per-recording analyses of :mod:`.api` and,
for one method (``"freq"`` or ``"time"``), decides what the loads can
determine (one elastic load: only its rates and G0, unless ``fix`` supplies
beta, or ki, kp and B), starts and runs the joint fit of :mod:`.joint`, and
assembles the :class:`~rig.identify.result.MethodResult` with every value
that cannot be given replaced by its reason.
"""

from __future__ import annotations

import math
from dataclasses import replace

from rig.theory import closed_form as cf
from rig.model import units
from rig.model.params import Muscle, preset
from rig.identify.core import reweight
from rig.theory.sampled import muscle_state_space
from rig.identify.fixed import NAMES
from rig.identify.joint import fit_joint, initial_muscle
from rig.identify.result import Estimate, MethodResult, RecordingEstimate
from rig.identify.single import RecordingFit

__all__ = ["MIN_SNR", "method_result"]

#: A recording whose response is not told from noise: the mean over the
#: coherence band of ``|H|**2 / var(H)`` is below this. For a force that
#: does not follow the stimuli that ratio is F-distributed with mean
#: ``dof / (dof - 2)`` = 1.03 and its mean over the band's >= 400 bins is
#: below 1.3 (many standard errors from 2); any usable record is far above
#: (a coherence estimate is biased up by noise and cannot serve).
MIN_SNR = 2.0


def _iv(v, ci, reason=None) -> Estimate:
    return Estimate(float(v), None if ci is None else (float(ci[0]), float(ci[1])), reason)


def _start_for_masses(analyses, method, fixed, delays0, auto):
    """Starting muscle where the loads have mass or damping: preset shapes scaled to G0."""
    best = None
    a0 = analyses[0]
    for name in ("plantaris", "table1"):
        m = preset(name).replace(**{k: v for k, v in fixed.items()})
        g = cf.G0(m, a0.rec.load.ke)
        if "C" not in fixed:
            m = m.replace(C=m.C * abs(a0.guess["G0"]) / g)
        jf = fit_joint([a.preps[method] for a in analyses], [a.rec.load for a in analyses], m,
                       fixed, delays0, delay_free=auto, n_states=[a.n_states for a in analyses],
                       max_nfev=30)
        if best is None or jf.s2 < best.s2:
            best = jf
    return best.muscle


def method_result(method, analyses, fixed, auto, seed, start=None) -> MethodResult:
    """The answer of ``method`` from the per-recording analyses (see module doc).

    ``fixed``: name -> SI value held; ``auto``: fit the delays; ``start``: a
    starting muscle (the other method's answer), else one from the
    per-recording fits.
    """
    loads = [a.rec.load for a in analyses]
    el = [a for a in analyses if a.fits[method] is not None]
    el_kes = {a.rec.load.ke for a in el}
    masses = [a for a in analyses if a.fits[method] is None]
    msgs = []
    joint = None
    reason = None
    can_alpha = {"ki", "kp", "B"} <= set(fixed)
    if not masses and len(el_kes) == 1 and "beta" not in fixed and not can_alpha:
        reason = ("one load: Eq. (8) gives G0 and two rates, not which rate is beta (it is "
                  "symmetric in them) nor ki, kp, B, C; give a recording under a second load "
                  "or fix beta")
    else:
        delays0 = [(a.fits[method].delay.value if a.fits[method] is not None
                    else a.guess["delay_s"]) for a in analyses]
        m0 = start
        if m0 is None and el and (len(el_kes) >= 2 or "beta" in fixed or can_alpha):
            fx = dict(fixed)
            if len(el_kes) < 2 and "beta" not in fixed:        # beta from alpha(ki, kp, B)
                probe = Muscle(C=1.0, beta=1.0, **{k: fixed[k] for k in ("ki", "kp", "B")})
                r = el[0].fits[method].rates
                al = cf.alpha(probe, el[0].rec.load.ke)
                fx["beta"] = max((r[0].value, r[1].value), key=lambda v: abs(math.log(v / al)))
            m0 = initial_muscle([(a.fits[method].rates[0].value, a.fits[method].rates[1].value)
                                 for a in el], [a.fits[method].G0.value for a in el],
                                [a.rec.load for a in el], fx)
        if m0 is None:
            m0 = _start_for_masses(analyses, method, fixed, delays0, auto)
        joint = fit_joint([a.preps[method] for a in analyses], loads, m0, fixed, delays0,
                          delay_free=auto, n_states=[a.n_states for a in analyses])
        if method == "freq" and masses and joint.success and not joint.unidentified:
            # loads with mass or damping had no per-recording fit to weight them
            for a, (d, _) in zip(analyses, joint.delays):
                if a.fits[method] is None:
                    a.preps[method] = reweight(a.preps[method],
                                               muscle_state_space(joint.muscle, a.rec.load), d,
                                               1e-300)
            joint = fit_joint([a.preps[method] for a in analyses], loads, joint.muscle, fixed,
                              [d for d, _ in joint.delays], delay_free=auto,
                              n_states=[a.n_states for a in analyses])
        if not joint.success:
            msgs.append(f"joint fit did not converge: {joint.message}")
        elif joint.unidentified and (masses or len(el_kes) >= 2):
            # these loads determine every parameter: a degenerate end point is a failed fit
            msgs.append("joint fit ended where the model is degenerate (cond(J^T J) = "
                        f"{joint.cond:.3g}) although these loads determine every parameter: "
                        "no answer (a start far from the muscle?)")
            joint = replace(joint, success=False)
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
    beta_ref = params["beta"].value
    joint_ok = joint is not None and joint.success and not joint.unidentified
    per = []
    for a in analyses:
        ld = a.rec.load
        fit: RecordingFit | None = a.fits[method]
        if fit is not None:
            rates = tuple(_iv(r.value, r.ci95) for r in fit.rates)
            G0 = _iv(fit.G0.value, fit.G0.ci95)
            if beta_ref is not None:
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
        per.append(RecordingEstimate(file=a.rec.file, ke=ld.ke, M=ld.M, D=ld.D, rates=rates,
                                     alpha=alpha_e, beta=beta_e, G0=G0,
                                     coherence_mean=a.coherence_mean, sign=a.sign))
    kes_g = sorted({a.rec.load.ke for a in analyses})
    loads_used = {
        "recordings": [a.rec.file for a in analyses],
        "distinct_loads": len({(ld.ke, ld.M, ld.D) for ld in loads}),
        "reason": (reason if joint is None else
                   f"beta is the rate the loads share: the exact model (Eq. 7 at each load) "
                   f"was fitted to all {len(analyses)} recordings at once, under "
                   f"{len({(ld.ke, ld.M, ld.D) for ld in loads})} distinct loads"
                   + ("" if not fixed else f", with {', '.join(sorted(fixed))} held fixed")
                   + "; two distinct loads determine all five parameters"),
        "ke_g_per_mm": [None if math.isinf(k) else units.stiffness_from_si(k) for k in kes_g],
    }
    diag = {"per_recording": [], "messages": msgs}
    for a, dl in zip(analyses, (joint.delays if joint is not None else [None] * len(analyses))):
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
        diag["per_recording"].append(d)
    if joint is not None:
        diag["joint"] = {"converged": joint.success, "message": joint.message,
                         "nfev": joint.nfev, "residual_variance": joint.s2, "dof": joint.dof,
                         "cond_JtJ": joint.cond, "singular_values": list(joint.singular_values),
                         "free": list(joint.free), "fixed": list(joint.fixed),
                         "unidentified": dict(joint.unidentified)}
    silent = [a for a in analyses if a.snr_mean < MIN_SNR]
    for a in silent:
        msgs.append(f"{a.rec.file}: the response is not told from noise (coherence "
                    f"{a.coherence_mean:.2f}; mean |H|^2/var(H) {a.snr_mean:.2f} < "
                    f"{MIN_SNR:g}): the force does not follow the stimuli")
    ok = (all(a.fits[method] is None or a.fits[method].success for a in analyses)
          and (joint is None or joint.success) and not silent)
    if not ok:
        why = "no answer: " + ("; ".join(msgs) or "a fit failed")
        for name in list(params):
            if not params[name].fixed:
                params[name] = Estimate.null(why)
    return MethodResult(name=method, ok=ok, parameters=params, per_recording=tuple(per),
                        loads_used=loads_used, diagnostics=diag)

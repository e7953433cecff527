"""The rig's own step error, corrected: identify's answer for the stepped model a recording came from.

A recording made by the rig (``InputRecording.source == "rig"``, engine
``mujoco`` or ``lti``) is not Eq. (7) sampled: it is MuJoCo's implicit update
at a finite step (``dt`` 2e-5 s by default), block-averaged, whose exact
discrete map is the lti engine (:mod:`rig.engines.lti`,
:mod:`rig.theory.discrete_map`). Fitted with the continuous model (Eq. 7 at
each load, :mod:`rig.identify.methods.joint`), its parameters carry that
step error: for plantaris at dt 2e-5 s ki +0.044 %, B -0.043 %, which at
1 % noise is several standard errors (docs/identify.md, "The rig's own step
error").

Correction (indirect inference; Gourieroux, Monfort & Renault 1993, the
parametric bias correction of a misspecified auxiliary fit). ``theta_hat``
is the joint fit's answer (log parameters). For a trial ``theta_k`` the
noise-free stepped response of each recording's own design (its stimulus
times, load, dt, integrator, ``average_steps``; the node masses by the rig's
rule, :func:`rig.model.builder.node_masses`, as the engines set them) is
simulated with the lti engine, put in place of the recording's DFT in its
prepared residual (same bins, same weights) and fitted by the same joint
fit from ``theta_k``. Then

    theta_{k+1} = theta_k - (fit(stepped(theta_k)) - theta_hat),

from ``theta_0 = theta_hat`` (:data:`ITERATIONS` times): its fixed point is
the muscle whose stepped response the continuous fit maps onto
``theta_hat``. One step removes the bias ``b(theta_hat)``; the second leaves
an error of second order in the bias (``remaining_relative_change`` is the
last step's size). The shift is the engine's step error and the block means'
(the continuous model takes a block mean as its centre sample times the
boxcar's gain; ``relative_bias_block_means`` is the same fit of the
continuous model's exact block means,
:func:`rig.identify.adequacy.stepped_residual.block_mean_force`, and does not
shrink with dt; ``relative_bias_step`` the rest).

Judged on the stepped model's residual (:func:`judge`): with noise, the
adequacy rule's tests run on the recordings less the stepped-vs-continuous
difference at the corrected parameters
(:mod:`rig.identify.adequacy.stepped_residual`), the joint fit refitted there,
so that a clean rig recording is judged on its noise, not on the step; the
continuous verdict is kept (``continuous_adequacy``). The intervals are that
refit's (the noise's alone), moved with the value: the step error is a shift,
not a spread.

A noise-free rig recording (no ``noise_fraction`` in its meta, or 0) fails
the lack-of-fit test: its residual is the step error alone, many times a
noise estimate that is round-off. :data:`rig.identify.adequacy.checks.NOISE_FREE_TEXT` says so. Where
the stepped model at the corrected parameters reproduces every recording
within :data:`ROUND_OFF_REL` of its force (relative rms), the corrected
values are the answer (``ok`` True), without intervals: there is no noise
to give one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from rig.identify.adequacy.checks import LACK_OF_FIT_ALPHA, NOISE_FREE_TEXT, noise_free
from rig.identify.adequacy.stepped_residual import (STEPPED_NOTE, block_mean_force, judge,
                                                    rejudge, stepped_force,
                                                    uncorrected_note)
from rig.identify.fixed import NAMES
from rig.identify.methods.joint import fit_joint
from rig.identify.methods.residual import reweight
from rig.identify.result import Estimate, MethodResult
from rig.model.params import Muscle
from rig.theory import closed_form as cf
from rig.theory.sampled import muscle_state_space

__all__ = ["Correction", "ITERATIONS", "NOISE_FREE_TEXT", "ROUND_OFF_REL", "STEP_ENGINES",
           "STEPPED_NOTE", "apply", "correct", "correction", "eligible", "judge", "judged_on_steps",
           "noise_free",
           "rejudge", "stepped_force", "uncorrected_note"]

#: Engines whose recordings are the lti map's (the mujoco engine is held to it at
#: ~5e-14 of the peak, tests/test_lti.py); mjx runs float32 and is not corrected.
STEP_ENGINES = ("mujoco", "lti")
#: Integrators the lti engine maps exactly (rig.engines.lti.rollout).
STEP_INTEGRATORS = ("implicitfast", "implicit", "euler", "rk4")
#: Correction steps (module doc): the second leaves an error of second order in the bias.
ITERATIONS = 2
#: A noise-free recording is answered where the stepped model at the corrected
#: parameters reproduces it within this relative rms (the uncorrected continuous
#: model misses by ~4e-4 of the parameters, the correction's own precision is ~1e-7).
ROUND_OFF_REL = 1e-5
def eligible(rec) -> str | None:
    """Why the step error of recording ``rec`` cannot be corrected, or None when it can."""
    meta = rec.meta or {}
    if rec.source != "rig":
        return f"not a rig recording (source {rec.source!r})"
    engine = meta.get("engine")
    if engine not in STEP_ENGINES:
        return (f"engine {engine!r}: only the {' and '.join(STEP_ENGINES)} engines' recordings "
                "are the lti map's")
    if meta.get("integrator") not in STEP_INTEGRATORS or not meta.get("dt_s"):
        return "the recording's meta does not name its integrator and dt"
    if ((meta.get("nonlinearity") or {}).get("active")):
        return "nonlinear variants are on: the lti map is of the linear model"
    return None


def judged_on_steps(analyses) -> bool:
    """True where a corrected answer is judged on the stepped model's residual (:func:`rejudge`).

    Every recording is one whose step error can be corrected (:func:`eligible`)
    and not all of them are noise-free.
    """
    return (not any(eligible(a.rec) for a in analyses)
            and not all(noise_free(a.rec) for a in analyses))


def _stepped_prep(a, prep, muscle, force=stepped_force):
    y = a.sign * force(a.rec, muscle)[a.skipped_samples:]
    Y = np.fft.rfft(y - y.mean())
    return replace(prep, Y=Y[prep.bins])


def _preps(method, analyses, hat, delays, lof_p):
    """The preparations the joint fit used: mass loads reweighted as joint_answer does.

    :func:`rig.identify.joint_answer.joint_answer` refits the frequency method with loads
    with mass reweighted by the joint model's residual only where that model passes
    the lack-of-fit test (``lof_p``, the joint model's); the bias depends on the
    weights (the wrong ones left 1e-4 of the parameters).
    """
    fits = lof_p is not None and not lof_p < LACK_OF_FIT_ALPHA
    out = []
    for a, d in zip(analyses, delays):
        pr = a.preps[method]
        if method == "freq" and a.fits[method] is None and fits:
            pr = reweight(pr, muscle_state_space(hat, a.rec.load), d, 1e-300)
        out.append(pr)
    return out


def _muscle(base: Muscle, logs: dict) -> Muscle:
    return Muscle(**{**base.to_si(), **{n: math.exp(v) for n, v in logs.items()}})


@dataclass(frozen=True, eq=False)
class Correction:
    """Result of :func:`correction`.

    Attributes
    ----------
    entry : dict
        ``diagnostics.step_error`` (``corrected``; ``reason`` when not).
    hat : Muscle or None
        The continuous joint fit's answer.
    muscle : Muscle or None
        The corrected parameters (None: not corrected).
    preps : list of Prepared or None
        The joint fit's preparations (mass loads reweighted as it did).
    delays : list of float or None
        The joint fit's delays, s.
    """

    entry: dict
    hat: Muscle | None = None
    muscle: Muscle | None = None
    preps: list | None = None
    delays: list | None = None


def _none(reason, rec=None) -> Correction:
    entry = {"corrected": False, "reason": reason}
    if rec is not None:
        entry.update(engine=rec.meta.get("engine"), integrator=rec.meta.get("integrator"),
                     dt_s=rec.meta.get("dt_s"), average_steps=int(rec.average_steps))
    return Correction(entry)


def correction(method, analyses, hat, delays, lof_p, fixed: dict, auto: bool) -> Correction:
    """The corrected parameters of a joint answer (module doc), or why there are none.

    Parameters
    ----------
    method : {"freq", "time"}
        The method whose joint fit gave ``hat``.
    analyses : sequence of rig.identify.prepare.Analysis
        The per-recording analyses it was fitted to.
    hat : Muscle or None
        The joint fit's muscle (None: no converged fit with every parameter identified).
    delays : sequence of float
        Its delays per recording, s.
    lof_p : float or None
        Its lack-of-fit p-value (decides the mass loads' reweighting, as the fit did).
    fixed : dict
        Parameters held, name -> SI value.
    auto : bool
        The delays were fitted.
    """
    why = next((w for w in map(lambda a: eligible(a.rec), analyses) if w), None)
    rec = analyses[0].rec
    if why is not None:
        return _none(why)
    keys = [(a.rec.meta["engine"], a.rec.meta["integrator"], float(a.rec.meta["dt_s"]),
             int(a.rec.average_steps)) for a in analyses]
    if len(set(keys)) > 1:
        return _none("the recordings differ in engine, integrator, dt or average_steps", rec)
    if hat is None:
        return _none("no converged joint fit with every parameter identified", rec)
    free = [n for n in NAMES if n not in fixed]
    log_hat = {n: math.log(getattr(hat, n)) for n in free}
    delays = [0.0 if d is None else float(d) for d in delays]
    preps = _preps(method, analyses, hat, delays, lof_p)
    loads = [a.rec.load for a in analyses]
    n_states = [a.n_states for a in analyses]
    theta, change, bias = dict(log_hat), math.inf, {}
    for _ in range(ITERATIONS):
        m_k = _muscle(hat, theta)
        nf = fit_joint([_stepped_prep(a, p, m_k) for a, p in zip(analyses, preps)], loads, m_k,
                       fixed, delays, delay_free=auto, n_states=n_states)
        if not nf.success:
            return _none("the fit of the noise-free stepped response did not converge: "
                         f"{nf.message}", rec)
        new = {n: theta[n] - (math.log(getattr(nf.muscle, n)) - log_hat[n]) for n in free}
        bias = {n: math.log(getattr(nf.muscle, n)) - theta[n] for n in free}
        change = max(abs(new[n] - theta[n]) for n in free)
        theta = new
    eng, integ, dt, avg = keys[0]
    m_c = _muscle(hat, theta)
    # the block means' part: the same fit of the continuous model's own block means (no step)
    bm = fit_joint([_stepped_prep(a, p, m_c, block_mean_force) for a, p in zip(analyses, preps)],
                   loads, m_c, fixed, delays, delay_free=auto, n_states=n_states)
    rb = {n: (math.expm1(bias[n]) if n in bias else 0.0) for n in NAMES}
    rbb = {n: (math.expm1(math.log(getattr(bm.muscle, n) / getattr(m_c, n)))
               if n in bias and bm.success else (0.0 if n not in bias else None)) for n in NAMES}
    entry = {"corrected": True, "engine": eng, "integrator": integ, "dt_s": dt,
             "average_steps": avg, "relative_bias": rb,
             "relative_bias_is": BIAS_IS.format(avg=avg),
             "relative_bias_block_means": rbb,
             "relative_bias_step": {n: (None if rbb[n] is None else
                                        (1.0 + rb[n]) / (1.0 + rbb[n]) - 1.0) for n in NAMES},
             "iterations": ITERATIONS, "remaining_relative_change": math.expm1(change)}
    return Correction(entry, hat, m_c, preps, delays)


#: What ``relative_bias`` holds (docs/identify.md, "The rig's own step error").
BIAS_IS = ("the continuous fit's shift on the noise-free stepped response of this design, "
           "weighted as the recording's fit is: the engine's step error and the {avg}-step "
           "block means, which the continuous model takes as a boxcar gain on the centre "
           "sample (an alias is not averaged with its own gain); relative_bias_block_means is "
           "the same fit of the continuous model's exact block means (no step: it does not "
           "shrink with dt), relative_bias_step the rest")


def apply(result: MethodResult, corr: Correction, analyses) -> MethodResult:
    """``result`` with the correction applied: parameters moved, the entry, messages."""
    if corr.muscle is None:
        return replace(result, diagnostics={**result.diagnostics, "step_error": corr.entry})
    hat, corr_m, entry = corr.hat, corr.muscle, dict(corr.entry)
    free = [n for n in NAMES if not result.parameters[n].fixed]
    dt, integ = entry["dt_s"], entry["integrator"]
    def shown(key):
        return ", ".join(f"{n} {-100 * entry[key][n]:+.3g} %" for n in free
                         if entry[key].get(n) is not None)
    msgs = [f"the rig's step error (dt {dt:g} s, {integ}) corrected: {shown('relative_bias')} "
            f"(the whole shift of the continuous fit on the noise-free stepped response, "
            f"{ITERATIONS} steps; of it the step's part {shown('relative_bias_step')}, and the "
            f"{entry['average_steps']}-step block means' {shown('relative_bias_block_means')}, "
            "which the continuous model takes as a boxcar gain and a smaller dt does not "
            "shrink; docs/identify.md)"]
    params = _moved(result.parameters, hat, corr_m)
    ok = result.ok
    if all(noise_free(a.rec) for a in analyses):
        entry, ok, params, more = _noise_free(analyses, result, hat, corr_m, entry, params)
        msgs += more
    before = list(result.diagnostics["messages"])
    if ok and not result.ok:                 # answered after all: its "no answer" line goes
        before = [t for t in before if not t.startswith("no answer: ")]
    diag = {**result.diagnostics, "step_error": entry, "messages": before + msgs}
    return replace(result, ok=ok, parameters=params, diagnostics=diag, fit_muscle=corr_m)


def correct(method, analyses, result: MethodResult, fixed: dict, auto: bool) -> MethodResult:
    """``result`` with the rig's step error taken out of its parameters (module doc).

    :func:`rig.identify.answer.method_result` corrects its own answer where it
    can (and judges it on the stepped model's residual); a result that has
    ``step_error`` in its diagnostics is returned as it is, and one without
    gets the entry saying why nothing was corrected.

    Returns
    -------
    MethodResult
        With ``diagnostics["step_error"]`` (``corrected``, ``engine``,
        ``integrator``, ``dt_s``, ``average_steps``, ``relative_bias``,
        ``iterations``, ``remaining_relative_change``; ``reason`` when not
        corrected) and, when corrected, the parameters moved and a message.
    """
    if "step_error" in result.diagnostics:
        return result
    delays = [d.get("joint_delay_s", 0.0) for d in result.diagnostics["per_recording"]]
    lof = result.diagnostics.get("lack_of_fit") or {}
    corr = correction(method, analyses, result.fit_muscle, delays, lof.get("p_value"), fixed,
                      auto)
    return apply(result, corr, analyses)


def _moved(params: dict, hat: Muscle, corr: Muscle) -> dict:
    """Each estimate scaled by corrected/uncorrected, its interval with it; k from ki, kp."""
    ratio = {n: getattr(corr, n) / getattr(hat, n) for n in NAMES}
    if cf.k_effective(hat) > 0.0:
        ratio["k"] = cf.k_effective(corr) / cf.k_effective(hat)
    out = {}
    for name, e in params.items():
        r = ratio.get(name)
        if e.value is None or e.fixed or r is None:
            out[name] = e
        else:
            ci = None if e.ci95 is None else (e.ci95[0] * r, e.ci95[1] * r)
            out[name] = replace(e, value=e.value * r, ci95=ci)
    return out


def _rel_misfit(analyses, muscle) -> float:
    """Largest over recordings of rms(recording - stepped model) / rms(recording's force)."""
    worst = 0.0
    for a in analyses:
        g = np.asarray(a.rec.g_N, dtype=float)
        e = g - stepped_force(a.rec, muscle)
        worst = max(worst, float(np.sqrt(np.mean(e ** 2)) / max(np.std(g), 1e-300)))
    return worst


def _noise_free(analyses, result, hat, corr, entry, params):
    """The noise-free case (module doc): say what the misfit is; answer where it reproduces."""
    meta = analyses[0].rec.meta
    before, after = _rel_misfit(analyses, hat), _rel_misfit(analyses, corr)
    entry = {**entry, "noise_free": True, "stepped_relative_rms_uncorrected": before,
             "stepped_relative_rms": after}
    msgs = [NOISE_FREE_TEXT.format(dt=float(meta["dt_s"]), integrator=meta["integrator"]),
            "without noise the fit weighs its bins by the local polynomial's own error, not by "
            "a noise: the shift corrected is that fit's (step_error.relative_bias_step and "
            "relative_bias_block_means split it) and may differ much from the shift with noise"]
    other_failure = [d for d in result.diagnostics["per_recording"]
                     if d.get("converged") is False]
    if after <= ROUND_OFF_REL and not other_failure:
        why = (f"noise-free rig recording: the stepped model at this value reproduces every "
               f"recording within {after:.2g} of its force (rms); no interval without noise")
        values = _moved({n: Estimate(getattr(hat, n)) for n in NAMES}, hat, corr)
        k = cf.k_effective(corr)
        out = {n: (params[n] if params[n].fixed else Estimate(values[n].value, None, why))
               for n in NAMES}
        out["k"] = Estimate(k, None, why + " (Eq. 16)")
        msgs.append(f"answered: the stepped model at the corrected parameters reproduces the "
                    f"recordings within {after:.2g} (rms, relative; {before:.2g} before the "
                    "correction)")
        entry["answered"] = True
        return entry, True, out, msgs
    entry["answered"] = False
    msgs.append(f"not answered: the stepped model at the corrected parameters misses the "
                f"recordings by {after:.2g} (rms, relative) > {ROUND_OFF_REL:g}")
    return entry, result.ok, params, msgs

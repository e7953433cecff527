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
last step's size). Intervals keep their relative widths and move with the
value (the step error is a shift, not a spread: the covariance of a
continuous fit and of a stepped one differ by the same 4e-4).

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
from dataclasses import replace

import numpy as np

from rig.engines import Condition
from rig.identify.adequacy.checks import LACK_OF_FIT_ALPHA, NOISE_FREE_TEXT, noise_free
from rig.engines.lti import simulate_lti
from rig.identify.fixed import NAMES
from rig.identify.methods.joint import fit_joint
from rig.identify.methods.residual import reweight
from rig.identify.result import Estimate, MethodResult
from rig.model.params import Muscle
from rig.model.stimulus import StimulusTrain
from rig.theory import closed_form as cf
from rig.theory.sampled import muscle_state_space

__all__ = ["ITERATIONS", "NOISE_FREE_TEXT", "ROUND_OFF_REL", "STEP_ENGINES", "correct",
           "eligible", "noise_free", "stepped_force"]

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


def stepped_force(rec, muscle: Muscle) -> np.ndarray:
    """The noise-free transducer force of ``rec``'s design under ``muscle``, N per sample.

    The lti engine (the exact map of MuJoCo's update) with the recording's
    stimulus times, load, ``dt_s``, integrator and ``average_steps``.
    """
    meta = rec.meta
    train = StimulusTrain(np.asarray(rec.stimulus_times_s, dtype=float),
                          rec.n_samples * rec.sample_interval_s)
    cond = Condition(muscle, rec.load, train, float(meta["dt_s"]), str(meta["integrator"]),
                     average_steps=int(rec.average_steps))
    g = simulate_lti([cond])[0].g_N
    if g.size != rec.n_samples:
        raise ValueError(f"the stepped model gave {g.size} samples for {rec.n_samples}")
    return g


def _stepped_prep(a, prep, muscle):
    y = a.sign * stepped_force(a.rec, muscle)[a.skipped_samples:]
    Y = np.fft.rfft(y - y.mean())
    return replace(prep, Y=Y[prep.bins])


def _preps(method, analyses, result):
    """The preparations the joint fit used: mass loads reweighted as joint_answer does.

    :func:`rig.identify.answer.joint_answer` refits the frequency method with loads
    with mass reweighted by the joint model's residual only where that model passes
    the lack-of-fit test; its reported lack of fit stands for that test here (the
    bias depends on the weights: the wrong ones left 1e-4 of the parameters).
    """
    delays = [d.get("joint_delay_s", 0.0) for d in result.diagnostics["per_recording"]]
    lof = result.diagnostics.get("lack_of_fit") or {}
    fits = lof.get("p_value") is not None and not lof["p_value"] < LACK_OF_FIT_ALPHA
    out = []
    for a, d in zip(analyses, delays):
        pr = a.preps[method]
        if method == "freq" and a.fits[method] is None and fits:
            pr = reweight(pr, muscle_state_space(result.fit_muscle, a.rec.load), d, 1e-300)
        out.append(pr)
    return out, delays


def _muscle(base: Muscle, logs: dict) -> Muscle:
    return Muscle(**{**base.to_si(), **{n: math.exp(v) for n, v in logs.items()}})


def _not_corrected(result, reason, rec=None) -> MethodResult:
    entry = {"corrected": False, "reason": reason}
    if rec is not None:
        entry.update(engine=rec.meta.get("engine"), integrator=rec.meta.get("integrator"),
                     dt_s=rec.meta.get("dt_s"), average_steps=int(rec.average_steps))
    return replace(result, diagnostics={**result.diagnostics, "step_error": entry})


def correct(method, analyses, result: MethodResult, fixed: dict, auto: bool) -> MethodResult:
    """``result`` with the rig's step error taken out of its parameters (module doc).

    Parameters
    ----------
    method : {"freq", "time"}
        The method whose joint fit gave ``result``.
    analyses : sequence of rig.identify.prepare.Analysis
        The per-recording analyses it was fitted to.
    result : MethodResult
        :func:`rig.identify.answer.method_result`'s answer.
    fixed : dict
        Parameters held, name -> SI value.
    auto : bool
        The delays were fitted.

    Returns
    -------
    MethodResult
        With ``diagnostics["step_error"]`` (``corrected``, ``engine``,
        ``integrator``, ``dt_s``, ``average_steps``, ``relative_bias``,
        ``iterations``, ``remaining_relative_change``; ``reason`` when not
        corrected) and, when corrected, the parameters moved and a message.
    """
    why = next((w for w in map(lambda a: eligible(a.rec), analyses) if w), None)
    rec = analyses[0].rec
    if why is not None:
        return _not_corrected(result, why)
    keys = [(a.rec.meta["engine"], a.rec.meta["integrator"], float(a.rec.meta["dt_s"]),
             int(a.rec.average_steps)) for a in analyses]
    if len(set(keys)) > 1:
        return _not_corrected(result, "the recordings differ in engine, integrator, dt or "
                                      "average_steps", rec)
    if result.fit_muscle is None:
        return _not_corrected(result, "no converged joint fit with every parameter identified",
                              rec)
    free = [n for n in NAMES if n not in fixed]
    hat = result.fit_muscle
    log_hat = {n: math.log(getattr(hat, n)) for n in free}
    preps, delays = _preps(method, analyses, result)
    loads = [a.rec.load for a in analyses]
    n_states = [a.n_states for a in analyses]
    theta, change, bias = dict(log_hat), math.inf, {}
    for _ in range(ITERATIONS):
        m_k = _muscle(hat, theta)
        nf = fit_joint([_stepped_prep(a, p, m_k) for a, p in zip(analyses, preps)], loads, m_k,
                       fixed, delays, delay_free=auto, n_states=n_states)
        if not nf.success:
            return _not_corrected(result, "the fit of the noise-free stepped response did not "
                                          f"converge: {nf.message}", rec)
        new = {n: theta[n] - (math.log(getattr(nf.muscle, n)) - log_hat[n]) for n in free}
        bias = {n: math.log(getattr(nf.muscle, n)) - theta[n] for n in free}
        change = max(abs(new[n] - theta[n]) for n in free)
        theta = new
    corr = _muscle(hat, theta)
    eng, integ, dt, avg = keys[0]
    entry = {"corrected": True, "engine": eng, "integrator": integ, "dt_s": dt,
             "average_steps": avg,
             "relative_bias": {n: (math.expm1(bias[n]) if n in bias else 0.0) for n in NAMES},
             "iterations": ITERATIONS, "remaining_relative_change": math.expm1(change)}
    shown = ", ".join(f"{n} {-100 * math.expm1(bias[n]):+.3g} %" for n in free)
    msgs = [f"the rig's step error (dt {dt:g} s, {integ}) corrected: {shown} (the stepped "
            f"model's fit, {ITERATIONS} steps; docs/identify.md)"]
    params = _moved(result.parameters, hat, corr)
    ok = result.ok
    if all(noise_free(a.rec) for a in analyses):
        entry, ok, params, more = _noise_free(analyses, result, hat, corr, entry, params)
        msgs += more
    before = list(result.diagnostics["messages"])
    if ok and not result.ok:                 # answered after all: its "no answer" line goes
        before = [t for t in before if not t.startswith("no answer: ")]
    diag = {**result.diagnostics, "step_error": entry, "messages": before + msgs}
    return replace(result, ok=ok, parameters=params, diagnostics=diag, fit_muscle=corr)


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
    msgs = [NOISE_FREE_TEXT.format(dt=float(meta["dt_s"]), integrator=meta["integrator"])]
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

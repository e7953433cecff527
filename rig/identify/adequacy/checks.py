"""Whether an answer can be trusted: lack of fit, the delays, noise shared between recordings.

A fit always returns numbers; these checks say whether the model behind them
describes the recordings within their noise (issue 13: never tight intervals
around a wrong answer with exit 0):

* **The adequacy rule** (:mod:`rig.identify.adequacy.rule`): the lack of fit
  (:func:`rig.identify.methods.residual.lack_of_fit`) of the joint model (Eq. 7
  at every load) and of each recording's own Eq. (8) fit against the local
  polynomial estimate of the noise, the joint model against free
  per-recording fits (:mod:`.nested`), one beta against one per load
  (:mod:`.shared_beta`) and the periodic design's measured distortion, at
  one family-wise level (Bonferroni, :data:`rig.identify.adequacy.rule.FAMILY_ALPHA`).
  A rejection is no answer (a held parameter that is wrong, a load that is
  wrong, a muscle that is not the linear model, or a noise-free simulation
  whose discretisation error is all there is), with the reason in words,
  unless ``allow_misfit``: then the joint intervals are widened by the
  residual's scale ``sqrt(T / null_mean)`` where the joint lack of fit rejects,
  else by the rejecting nested tests' largest ``sqrt(F)`` and a message says that they are no
  longer 95 % intervals of a model that fits. :data:`LACK_OF_FIT_ALPHA` is
  the level of the pipeline's own choices (reweighting a recording by its
  fit only where the fit holds).
* **Delays**: a fitted delay below -:data:`NEGATIVE_DELAY_S` whose interval
  lies below zero (the response before its stimulus) or one longer than :data:`PLAUSIBLE_DELAY_S` is
  reported in ``messages``. Not fatal on its own: a delay is a nuisance
  parameter, a misfit that moves it fails the lack-of-fit test as well (the
  wrongly held C of the issue: delays of -2 ms and a statistic of 15), and a
  lab's stimulus clock may simply lag its force clock.
* **Clipping, a mirrored spectrum** (:mod:`rig.identify.adequacy.damage`): a force that
  sits at its largest (or smallest) value in more than
  :data:`~rig.identify.adequacy.damage.CLIPPED_FRACTION` of its samples, in many separate
  runs, is a transducer or amplifier at full scale; one whose spectrum's top mirrors its
  response is an interleaved channel or aliasing. The lack-of-fit test cannot see it: for a random train the
  clipped part behaves like noise (the best linear approximation of a
  clipped response is a scaled linear one, which Eq. 8 fits), and two loads
  leave the joint model no spare degree of freedom (clipped at half its peak,
  kp came out 133 [127, 140] g/mm for a truth of 90 with T = 1.005). No
  answer, unless ``allow_misfit``.
* **Shared noise** (:func:`rig.identify.methods.joint.residual_correlation`): reported
  here as a message; the joint fit's covariance already allows for it. Where
  the correlated recordings were driven by the same train, the message says
  that a response the model misses repeats with the train (not shared noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.identify.adequacy.damage import (CLIPPED_FRACTION, MIRROR_RATIO,
                                          clipped, mirrored)
from rig.identify.adequacy.nested import joint_against_free
from rig.identify.adequacy.rule import REASONS, Verdict, adequacy
from rig.identify.adequacy.score import variant_score
from rig.identify.adequacy.shared_beta import shared_beta
from rig.identify.methods.residual import LackOfFit, lack_of_fit
from rig.theory.sampled import muscle_state_space, second_order_state_space

__all__ = ["CLIPPED_FRACTION", "FitChecks", "LACK_OF_FIT_ALPHA", "MIRROR_RATIO", "NEGATIVE_DELAY_S",
           "NOISE_FREE_TEXT", "PLAUSIBLE_DELAY_S", "check_fit", "joint_lack_of_fit", "mirrored",
           "noise_free"]

#: Level of the pipeline's own lack-of-fit choices (reweighting, the mass loads' refit);
#: the answer's verdict is the adequacy rule's (rig.identify.adequacy.rule).
LACK_OF_FIT_ALPHA = 1e-3
#: Delays longer than this are implausible for a nerve-muscle preparation, s
#: (conduction and transducer: a few ms).
PLAUSIBLE_DELAY_S = 0.01
#: A delay counts as negative below minus this, s, with its whole interval below
#: zero (a rig recording's block means, represented by the block centre, leave
#: up to ~0.03 ms).
NEGATIVE_DELAY_S = 1e-4


@dataclass(frozen=True)
class FitChecks:
    """Result of :func:`check_fit`.

    Attributes
    ----------
    per_recording : tuple of LackOfFit or None
        Each recording's own Eq. (8) fit (None: a load with mass or damping,
        or no converged fit).
    joint : LackOfFit or None
        The joint model's, where there is a converged joint fit.
    overall : LackOfFit or None
        ``joint``, else the Eq. (8) fits together (``diagnostics.lack_of_fit``).
    rejected : bool
        Some statistic's p-value is below :data:`LACK_OF_FIT_ALPHA`, or a force
        is clipped.
    joint_factor : float
        The joint intervals' widening (1: none).
    factors : tuple of float
        Each recording's Eq. (8) intervals' widening (1: none).
    messages : tuple of str
        What was found (misfits, delays, shared noise).
    adequacy : rig.identify.adequacy.rule.Verdict or None
        The adequacy rule's verdict (``diagnostics.adequacy``).
    joint_vs_free : dict or None
        The nested test (:func:`rig.identify.adequacy.nested.joint_against_free`).
    shared_beta : dict or None
        The shared-beta test (:func:`rig.identify.adequacy.shared_beta.shared_beta`),
        None when not run.
    variant_score : dict or None
        The score test against the variants
        (:func:`rig.identify.adequacy.score.variant_score`), None when not run.
    """

    per_recording: tuple
    joint: LackOfFit | None
    overall: LackOfFit | None
    rejected: bool
    joint_factor: float
    factors: tuple
    messages: tuple
    adequacy: Verdict | None = None
    joint_vs_free: dict | None = None
    shared_beta: dict | None = None
    variant_score: dict | None = None


def joint_lack_of_fit(analyses, joint, auto: bool) -> LackOfFit:
    """The joint model's lack of fit to all recordings (its free parameters and delays;
    the p-value with fewer effective degrees of freedom where they share noise)."""
    parts = [(a.lof_prep, muscle_state_space(joint.muscle, a.rec.load), d, a.null_ratio)
             for a, (d, _) in zip(analyses, joint.delays)]
    shared = [(pr["correlation"], pr["n_real"]) for pr in joint.correlation.get("pairs", [])
              if pr["significant"]]
    return lack_of_fit(parts, len(joint.free) + (len(analyses) if auto else 0), shared)


def _combined(method, analyses, auto: bool) -> LackOfFit | None:
    parts = [(a.lof_prep, second_order_state_space(a.fits[method].G0.value, a.fits[method].q,
                                                   a.fits[method].p),
              a.fits[method].delay.value, a.null_ratio)
             for a in analyses if a.lof.get(method) is not None]
    if not parts:
        return None
    return lack_of_fit(parts, len(parts) * (4 if auto else 3))


def _misfit_text(what: str, lof: LackOfFit) -> str:
    return (f"{what} does not fit within the measured noise: residual {lof.scale ** 2:.3g} "
            f"times the noise estimate (lack of fit p = {lof.p_value:.2g}, dof {lof.dof})")


def _delay_messages(analyses, delays) -> list:
    out = []
    for a, (d, ci) in zip(analyses, delays):
        if d is None or not math.isfinite(d):
            continue
        if d < -NEGATIVE_DELAY_S and (ci is None or ci[1] < 0.0):
            # a block mean read as a point sample stands half a block late: -0.5 ms at 1 ms
            block = ("; or each sample is a block mean: give average_steps (a manifest "
                     "key, or from_arrays(average_steps=))"
                     if a.rec.average_steps == 1 and a.rec.source != "rig" else "")
            out.append(f"{a.rec.file}: the fitted delay is negative ({d * 1e3:.3g} ms): the "
                       "response comes before its stimulus (the stimulus clock lags the "
                       f"force's, or the model does not fit{block})")
        elif d > PLAUSIBLE_DELAY_S:
            out.append(f"{a.rec.file}: the delay {d * 1e3:.4g} ms is longer than a nerve-muscle "
                       f"preparation's few ms (above {PLAUSIBLE_DELAY_S * 1e3:g} ms): a clock "
                       "offset between stimuli and force?")
    return out


def _same_train(a, b) -> bool:
    ta, tb = a.rec.stimulus_times_s, b.rec.stimulus_times_s
    return ta.size > 0 and ta.size == tb.size and bool(np.allclose(ta, tb, rtol=0.0, atol=1e-9))


def _correlation_messages(analyses, joint, misfit: bool) -> list:
    out = []
    for pr in joint.correlation.get("pairs", []):
        if not pr["significant"]:
            continue
        i, j = pr["recordings"]
        a, b = analyses[i], analyses[j]
        head = (f"{a.rec.file} and {b.rec.file}: their residuals are correlated "
                f"({pr['correlation']:.3g}, p = {pr['p_value']:.2g})")
        if _same_train(a, b):
            # one train drives both: what the model misses repeats with the train
            out.append(head + ": both were driven by the same stimulus train, so what the "
                       "model misses of the response (nonlinear distortion, or a model error) "
                       "repeats in both and correlates them as shared noise would; with "
                       "independent noise it is the model's miss (give each load its own "
                       "train, e.g. its own --seed, to tell the two apart)")
        elif misfit:
            out.append(head + ": the model does not fit (above), and what it misses can "
                       "correlate them; or the noise is shared (one noise stream for both?)")
        else:
            out.append(head + ": the noise is shared (one noise stream for both?); the joint "
                       "intervals allow for it (sandwich covariance)")
    return out


#: Why a rig recording without noise does not fit (rig.identify.stepped answers it
#: where the stepped model reproduces it); formatted with ``dt`` (s) and ``integrator``.
NOISE_FREE_TEXT = ("no measurement noise: the residual is the engine's step error at dt {dt:g} s "
                   "({integrator}) with the block means' (which the continuous model takes as "
                   "a boxcar gain), not noise; add noise (`--noise 1%`) to have intervals, or a "
                   "smaller --dt to shrink the step error")


def noise_free(rec) -> bool:
    """A rig recording made without measurement noise (meta ``noise_fraction`` 0 or absent)."""
    return not float((rec.meta or {}).get("noise_fraction") or 0.0)


def _noise_free_text(analyses) -> str | None:
    """The reason for every test when each recording is the rig's own without noise."""
    recs = [a.rec for a in analyses]
    if not recs or not all(r.source == "rig" and noise_free(r) for r in recs):
        return None
    meta = recs[0].meta or {}
    if meta.get("dt_s") is None:
        return None
    return NOISE_FREE_TEXT.format(dt=float(meta["dt_s"]), integrator=meta.get("integrator", "?"))


def _meter_p(d) -> float | None:
    """The periodic meter's family-wise p (Holm's first step: bands x smallest p)."""
    if not d or d.get("detected") is None or d.get("min_p_value") is None:
        return None
    return min(1.0, float(d["min_p_value"]) * max(1, int(d.get("bands_tested") or 1)))


#: The score test's entry where it is left to the stepped model's residual (:func:`check_fit`).
SCORE_DEFERRED = {"p_value": None, "verdict": (
    "not tested here: the score test is run on the residual that decides the answer (the "
    "stepped model's, for rig recordings: rig.identify.adequacy.stepped_residual)")}


def check_fit(method: str, analyses, joint, auto: bool, allow_misfit: bool, *,
              fixed=None, distortion=None, note: str | None = None,
              score: bool = True) -> FitChecks:
    """Lack of fit, the adequacy rule, delays and shared noise of one answer (module doc).

    Parameters
    ----------
    method : {"freq", "time"}
        The method whose fits are checked.
    analyses : sequence of rig.identify.api.Analysis
        The recordings (each with ``lof_prep``, ``null_ratio`` and ``lof``).
    joint : JointFit or None
        The joint fit, None where the loads cannot determine the muscle.
    auto : bool
        The delays were fitted.
    allow_misfit : bool
        Widen the intervals of a rejected fit instead of giving no answer.
    fixed : dict, optional
        Parameters held (SI), for the shared-beta test (None: not run).
    distortion : sequence of dict or None, optional
        Per recording, the periodic meter's ``nonlinear_distortion``
        (:func:`rig.identify.adequacy.linearity.meter`), or None.
    note : str, optional
        Added to every test's reason in parentheses (what the residual is:
        :mod:`rig.identify.stepped` judges rig recordings on the stepped model's).
    score : bool
        Run the variants' score test (its simulations are a tenth of identify's
        time); False leaves it to the checks that decide, :data:`SCORE_DEFERRED`.
    """
    per = tuple(a.lof.get(method) for a in analyses)
    ok_joint = joint is not None and joint.success
    jl = joint_lack_of_fit(analyses, joint, auto) if ok_joint else None
    overall = jl if jl is not None else _combined(method, analyses, auto)
    nested = joint_against_free(method, analyses, joint)
    score = variant_score(analyses, joint, auto) if score else dict(SCORE_DEFERRED)
    sb = (shared_beta(analyses, fixed, delay_free=auto, method=method,
                      start=joint.muscle if ok_joint and not joint.unidentified else None)
          if fixed is not None else None)
    reasons = dict(REASONS)
    if fixed:                       # a held value that is wrong breaks one muscle too
        held = ", ".join(sorted(fixed))
        for k in ("shared_beta", "joint_vs_free", "variants"):
            reasons[k] = reasons[k].replace(", or a load is wrong",
                                            f", a load is wrong, or a held value ({held}) is")
    noise_free = _noise_free_text(analyses)
    if noise_free:                  # a rig recording without noise: the misfit is the engine's
        reasons = {k: noise_free for k in reasons}
    elif note:
        reasons = {k: f"{v} ({note})" for k, v in reasons.items()}
    # the most specific diagnosis first: its reason leads the message
    tests = []
    seen = set()
    for a, d in zip(analyses, distortion or [None] * len(analyses)):
        label = (d or {}).get("experiment") or a.rec.file
        if d is not None and label not in seen:
            seen.add(label)
            tests.append((f"distortion:{label}", _meter_p(d), f"{label}: {reasons['distortion']}"))
    tests.append(("shared_beta", None if sb is None else sb.get("p_value"),
                  reasons["shared_beta"]))
    tests.append(("joint_vs_free", nested["p_value"], reasons["joint_vs_free"]))
    tests.append(("variants", score["p_value"],
                  reasons["variants"].replace("{strongest}", str(score.get("strongest")))))
    tests.append(("lack_of_fit", None if jl is None else jl.p_value, reasons["lack_of_fit"]))
    tests += [(f"eq8:{a.rec.file}", None if lof is None else lof.p_value,
               f"{a.rec.file}: {reasons['eq8']}") for a, lof in zip(analyses, per)]
    clips = [(a, clipped(a.rec.g_N) or mirrored(a.rec.g_N)) for a in analyses]
    verdict = adequacy(tests, hard=[f"{a.rec.file}: the force {why}" for a, why in clips if why])
    rej = {t["name"] for t in verdict.tests if t["rejected"]}
    msgs = []
    factors = []
    for a, lof in zip(analyses, per):
        bad = f"eq8:{a.rec.file}" in rej
        factors.append(max(1.0, lof.scale) if bad and allow_misfit else 1.0)
        if bad:
            msgs.append(_misfit_text(f"{a.rec.file}: Eq. (8)", lof))
    if "lack_of_fit" in rej:
        msgs.append(_misfit_text("the joint model (Eq. 7 at every load)", jl)
                    + ": a held parameter or a load that is wrong, or a muscle that is not "
                      "the model" + (f" ({note})" if note else ""))
    level = next((t["level"] for t in verdict.tests if t["level"] is not None), None)
    for name, entry in (("joint_vs_free", nested), ("shared_beta", sb), ("variants", score)):
        if name in rej:
            msgs.append(f"{reasons[name].replace('{strongest}', str(entry.get('strongest')))} ({name}: "
                        f"D = {entry['statistic']:.3g} on "
                        f"{entry['dof']} dof, p = {entry['p_value']:.2g} < {level:.2g}, the "
                        f"rule's share of its family-wise level {verdict.family_alpha:g})")
    msgs += [r for r in verdict.reasons if r.startswith(tuple(f"{label}: " for label in seen))]
    msgs += [f"{a.rec.file}: the force {why}" for a, why in clips if why]
    widen = 1.0
    if allow_misfit and verdict.rejected:
        if "lack_of_fit" in rej:                  # as before the rule: the residual's scale
            widen = max(widen, jl.scale)
        else:                                     # a misfit only the nested tests see
            for name, entry in (("joint_vs_free", nested), ("shared_beta", sb),
                                ("variants", score)):
                if name in rej:
                    widen = max(widen, math.sqrt(max(entry["F"], 1.0)))
    if verdict.rejected and not allow_misfit:
        msgs.append("no answer: " + verdict.reasons[0] + "; a model that does not fit gives "
                    "intervals that mean nothing (systematic error dominates the noise); "
                    "allow_misfit (--allow-misfit) gives the fit with its intervals widened")
    elif verdict.rejected:
        msgs.append(f"misfit allowed: the intervals are widened (joint x{widen:.3g}, by the "
                    "residual scale or the nested tests' sqrt(F)); they are not 95 % "
                    "intervals of a model that fits, and a bias (a nonlinear muscle's, "
                    "clipping's) is not in them")
    delays = (joint.delays if ok_joint else
              [((a.fits[method].delay.value, a.fits[method].delay.ci95)
                if a.fits[method] is not None else (None, None)) for a in analyses])
    msgs += _delay_messages(analyses, delays)
    if joint is not None:
        msgs += _correlation_messages(analyses, joint, verdict.rejected)
    return FitChecks(per_recording=per, joint=jl, overall=overall, rejected=verdict.rejected,
                     joint_factor=widen, factors=tuple(factors), messages=tuple(msgs),
                     adequacy=verdict, joint_vs_free=nested, shared_beta=sb,
                     variant_score=score)

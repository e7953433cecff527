"""Whether an answer can be trusted: lack of fit, the delays, noise shared between recordings.

A fit always returns numbers; these checks say whether the model behind them
describes the recordings within their noise (issue 13: never tight intervals
around a wrong answer with exit 0):

* **Lack of fit** (:func:`rig.identify.methods.residual.lack_of_fit`): each recording's
  own Eq. (8) fit, and the joint model (Eq. 7 at every load), against the
  local polynomial estimate of the noise. Below :data:`LACK_OF_FIT_ALPHA`
  there is no answer (a held parameter that is wrong, a clipped transducer,
  a load that is wrong, a muscle that is not the model, or a noise-free
  simulation whose discretisation error is all there is), unless
  ``allow_misfit``: then every interval is widened by the residual's scale,
  ``sqrt(T / null_mean)``, and a message says that they are no longer 95 %
  intervals of a model that fits.
* **Delays**: a fitted delay below -:data:`NEGATIVE_DELAY_S` whose interval
  lies below zero (the response before its stimulus) or one longer than :data:`PLAUSIBLE_DELAY_S` is
  reported in ``messages``. Not fatal on its own: a delay is a nuisance
  parameter, a misfit that moves it fails the lack-of-fit test as well (the
  wrongly held C of the issue: delays of -2 ms and a statistic of 15), and a
  lab's stimulus clock may simply lag its force clock.
* **Clipping**: a force that sits at its largest (or smallest) value in more
  than :data:`CLIPPED_FRACTION` of its samples, reached :data:`CLIPPED_RUNS`
  times or more, is a transducer or amplifier
  at full scale. The lack-of-fit test cannot see it: for a random train the
  clipped part behaves like noise (the best linear approximation of a
  clipped response is a scaled linear one, which Eq. 8 fits), and two loads
  leave the joint model no spare degree of freedom (clipped at half its peak,
  kp came out 133 [127, 140] g/mm for a truth of 90 with T = 1.005). No
  answer, unless ``allow_misfit``.
* **Shared noise** (:func:`rig.identify.methods.joint.residual_correlation`): reported
  here as a message; the joint fit's covariance already allows for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.identify.methods.residual import LackOfFit, lack_of_fit
from rig.theory.sampled import muscle_state_space, second_order_state_space

__all__ = ["CLIPPED_FRACTION", "FitChecks", "LACK_OF_FIT_ALPHA", "NEGATIVE_DELAY_S", "PLAUSIBLE_DELAY_S",
           "check_fit", "joint_lack_of_fit"]

#: Level of the lack-of-fit test: a p-value below it is a model that does not fit.
LACK_OF_FIT_ALPHA = 1e-3
#: Delays longer than this are implausible for a nerve-muscle preparation, s
#: (conduction and transducer: a few ms).
PLAUSIBLE_DELAY_S = 0.01
#: A force at its extreme value (within 1e-9 of its range) in more than this
#: fraction of its samples is clipped (a continuous signal's extreme is one sample;
#: a 12-bit ADC's a few in 64 000).
CLIPPED_FRACTION = 1e-3
#: ... and reaches it in at least this many separate runs of samples.
CLIPPED_RUNS = 5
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
    """

    per_recording: tuple
    joint: LackOfFit | None
    overall: LackOfFit | None
    rejected: bool
    joint_factor: float
    factors: tuple
    messages: tuple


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


def clipped(force_N) -> str | None:
    """Why a force looks clipped (module doc), or None.

    Examples
    --------
    >>> t = np.linspace(0.0, 100.0, 20000)
    >>> clipped(np.sin(t)) is None
    True
    >>> clipped(np.minimum(np.sin(t), 0.5))[:33]
    'sits at its largest value (0.5 N)'
    >>> clipped(np.concatenate([np.zeros(500), 1.0 + np.sin(t)])) is None   # at rest, once
    True
    """
    g = np.asarray(force_N, dtype=float)
    tol = 1e-9 * float(np.ptp(g))
    for name, v, at in (("largest", float(g.max()), g >= g.max() - tol),
                        ("smallest", float(g.min()), g <= g.min() + tol)):
        n = int(np.count_nonzero(at))
        runs = int(np.count_nonzero(np.diff(at.astype(np.int8)) == 1)) + int(at[0])
        # many separate visits: a noise-free record at rest before its first stimulus
        # sits at one value too, but in one run
        if runs >= CLIPPED_RUNS and n > CLIPPED_FRACTION * g.size:
            return (f"sits at its {name} value ({v:.4g} N) in {100.0 * n / g.size:.3g} % of its "
                    "samples: a transducer or amplifier at full scale (clipped); the linear "
                    "model does not describe it")
    return None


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


def check_fit(method: str, analyses, joint, auto: bool, allow_misfit: bool) -> FitChecks:
    """Lack of fit, delays and shared noise of one method's answer (see module doc).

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
    """
    per = tuple(a.lof.get(method) for a in analyses)
    jl = joint_lack_of_fit(analyses, joint, auto) if joint is not None and joint.success else None
    overall = jl if jl is not None else _combined(method, analyses, auto)
    msgs = []
    factors = []
    for a, lof in zip(analyses, per):
        bad = lof is not None and lof.rejects(LACK_OF_FIT_ALPHA)
        factors.append(max(1.0, lof.scale) if bad and allow_misfit else 1.0)
        if bad:
            msgs.append(_misfit_text(f"{a.rec.file}: Eq. (8)", lof))
    jbad = jl is not None and jl.rejects(LACK_OF_FIT_ALPHA)
    if jbad:
        msgs.append(_misfit_text("the joint model (Eq. 7 at every load)", jl)
                    + ": a held parameter or a load that is wrong, or a muscle that is not "
                      "the model")
    clips = [(a, clipped(a.rec.g_N)) for a in analyses]
    msgs += [f"{a.rec.file}: the force {why}" for a, why in clips if why]
    rejected = (jbad or any(f is not None and f.rejects(LACK_OF_FIT_ALPHA) for f in per)
                or any(why for _, why in clips))
    if rejected and not allow_misfit:
        msgs.append("no answer: a model that does not fit gives intervals that mean nothing "
                    "(systematic error dominates the noise); allow_misfit (--allow-misfit) "
                    "gives the fit with its intervals widened by the residual scale")
    elif rejected:
        msgs.append("misfit allowed: the intervals are widened by the residual scale (joint x"
                    f"{max(1.0, jl.scale) if jbad else 1.0:.3g}); they are not 95 % intervals "
                    "of a model that fits, and a bias (clipping) is not in them")
    delays = (joint.delays if joint is not None and joint.success else
              [((a.fits[method].delay.value, a.fits[method].delay.ci95)
                if a.fits[method] is not None else (None, None)) for a in analyses])
    msgs += _delay_messages(analyses, delays)
    if joint is not None:
        for pr in joint.correlation.get("pairs", []):
            if pr["significant"]:
                i, j = pr["recordings"]
                msgs.append(f"{analyses[i].rec.file} and {analyses[j].rec.file}: their residuals "
                            f"are correlated ({pr['correlation']:.3g}, p = {pr['p_value']:.2g}): "
                            "the noise is shared (one noise stream for both?); the joint "
                            "intervals allow for it (sandwich covariance)")
    return FitChecks(per_recording=per, joint=jl, overall=overall, rejected=rejected,
                     joint_factor=max(1.0, jl.scale) if jbad and allow_misfit else 1.0,
                     factors=tuple(factors), messages=tuple(msgs))

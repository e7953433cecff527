"""What the loads determine, and the joint fit run on them (one method).

:func:`joint_answer` decides whether the recordings' loads can determine the
muscle (one elastic load gives only its two rates and G0, unless ``fix``
supplies beta, or ki, kp and B), finds a start (the other method's answer,
the per-recording Eq. (8) fits through Eqs. (9) and (13), or preset shapes
scaled to G0 where loads have mass) and runs the joint fit of
:mod:`rig.identify.methods.joint`, reweighting loads with mass by the joint
model's residual where that model fits. :mod:`rig.identify.answer` turns its
result into the parameters, the per-recording estimates and the verdict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from rig.theory import closed_form as cf
from rig.model.params import Muscle, preset
from rig.identify.adequacy.checks import LACK_OF_FIT_ALPHA, joint_lack_of_fit
from rig.identify.methods.residual import reweight
from rig.theory.sampled import muscle_state_space
from rig.identify.methods.joint import JointFit, fit_joint, initial_muscle

__all__ = ["JointAnswer", "UNBOUNDED", "joint_answer"]

#: Why an estimate with an unbounded interval is given no value.
UNBOUNDED = ("not determined by these recordings: its 95 % interval is unbounded (wider than "
             "a factor e**50 either way)")


def _start_for_masses(analyses, method, fixed, delays0, auto):
    """Starting muscle where the loads have mass or damping: preset shapes scaled to G0."""
    best = None
    a0 = analyses[0]
    for name in ("plantaris", "table1"):
        m = preset(name).replace(**{k: v for k, v in fixed.items()})
        g = cf.G0(m, a0.rec.load)
        if "C" not in fixed:
            m = m.replace(C=m.C * abs(a0.guess["G0"]) / g)
        jf = fit_joint([a.preps[method] for a in analyses], [a.rec.load for a in analyses], m,
                       fixed, delays0, delay_free=auto, n_states=[a.n_states for a in analyses],
                       max_nfev=30)
        if best is None or jf.s2 < best.s2:
            best = jf
    return best.muscle


def _start_from_rates(method, el, el_kes, fixed):
    """Starting muscle from the per-recording Eq. (8) fits (None: they cannot give one)."""
    can_alpha = {"ki", "kp", "B"} <= set(fixed)
    if not (el and (len(el_kes) >= 2 or "beta" in fixed or can_alpha)):
        return None
    fx = dict(fixed)
    if len(el_kes) < 2 and "beta" not in fixed:        # beta from alpha(ki, kp, B)
        probe = Muscle(C=1.0, beta=1.0, **{k: fixed[k] for k in ("ki", "kp", "B")})
        r = el[0].fits[method].rates
        al = cf.alpha(probe, el[0].rec.load)
        fx["beta"] = max((r[0].value, r[1].value), key=lambda v: abs(math.log(v / al)))
    return initial_muscle([(a.fits[method].rates[0].value, a.fits[method].rates[1].value)
                           for a in el], [a.fits[method].G0.value for a in el],
                          [a.rec.load for a in el], fx)


def _mass_weighted(method, analyses, joint):
    """The frequency method's preparations, loads with mass reweighted by the joint fit.

    Loads with mass or damping had no per-recording fit to weight them
    (:func:`rig.identify.methods.residual.reweight`); returns new objects, one per recording.
    """
    out = []
    for a, (d, _) in zip(analyses, joint.delays):
        pr = a.preps[method]
        if a.fits[method] is None:
            pr = reweight(pr, muscle_state_space(joint.muscle, a.rec.load), d, 1e-300)
        out.append(pr)
    return out


@dataclass(frozen=True, eq=False)
class JointAnswer:
    """Result of :func:`joint_answer`.

    Attributes
    ----------
    joint : JointFit or None
        The joint fit (None: the loads cannot determine the muscle).
    reason : str or None
        Why there is no joint fit.
    messages : tuple of str
        What went wrong in the joint fit (not converged, degenerate).
    """

    joint: JointFit | None
    reason: str | None
    messages: tuple


def joint_answer(method, analyses, fixed, auto, start=None) -> JointAnswer:
    """Decide what the loads determine, start and run the joint fit (see module doc).

    ``fixed``: name -> SI value held; ``auto``: fit the delays; ``start``: a
    starting muscle (the other method's answer), else one from the
    per-recording fits (or preset shapes where loads have mass).
    """
    loads = [a.rec.load for a in analyses]
    el = [a for a in analyses if a.fits[method] is not None]
    el_kes = {a.rec.load.ke for a in el}
    masses = [a for a in analyses if a.fits[method] is None]
    can_alpha = {"ki", "kp", "B"} <= set(fixed)
    if not masses and len(el_kes) == 1 and "beta" not in fixed and not can_alpha:
        return JointAnswer(None, "one load: Eq. (8) gives G0 and two rates, not which rate is "
                                 "beta (it is symmetric in them) nor ki, kp, B, C; give a "
                                 "recording under a second load or fix beta", ())
    msgs = []
    delays0 = [(a.fits[method].delay.value if a.fits[method] is not None
                else a.guess["delay_s"]) for a in analyses]
    m0 = start
    if m0 is None:
        m0 = _start_from_rates(method, el, el_kes, fixed)
    if m0 is None:
        m0 = _start_for_masses(analyses, method, fixed, delays0, auto)
    n_states = [a.n_states for a in analyses]
    joint = fit_joint([a.preps[method] for a in analyses], loads, m0, fixed, delays0,
                      delay_free=auto, n_states=n_states)
    if (method == "freq" and masses and joint.success and not joint.unidentified
            and not joint_lack_of_fit(analyses, joint, auto).rejects(LACK_OF_FIT_ALPHA)):
        # reweighted by the joint model's residual only where that model fits
        joint = fit_joint(_mass_weighted(method, analyses, joint), loads, joint.muscle, fixed,
                          [d for d, _ in joint.delays], delay_free=auto, n_states=n_states)
    unbounded = [n for n in joint.free if joint.ci.get(n) is not None
                 and not math.isfinite(joint.ci[n][1])]
    if joint.success and unbounded:
        joint = replace(joint, unidentified={**joint.unidentified,
                                             **{n: UNBOUNDED for n in unbounded}})
    if not joint.success:
        msgs.append(f"joint fit did not converge: {joint.message}")
    elif joint.unidentified and (masses or len(el_kes) >= 2):
        # these loads determine every parameter: a degenerate end point is a failed fit
        if unbounded:
            msgs.append(f"joint fit: the 95 % interval of {', '.join(unbounded)} is unbounded "
                        "although these loads determine every parameter: no answer")
        else:
            msgs.append("joint fit ended where the model is degenerate (cond(J^T J) = "
                        f"{joint.cond:.3g}) although these loads determine every parameter: "
                        "no answer (a start far from the muscle?)")
        joint = replace(joint, success=False)
    return JointAnswer(joint, None, tuple(msgs))

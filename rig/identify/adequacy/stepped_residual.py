"""The stepped model's residual: a rig recording with the rig's step error taken out.

A rig recording (``source == "rig"``, engine ``mujoco`` or ``lti``) is the
lti map of MuJoCo's update at a finite step, block-averaged
(:mod:`rig.engines.lti`); identify's tests of adequacy
(:mod:`rig.identify.adequacy.checks`) compare it with the continuous model
(Eq. 7 at each load, :mod:`rig.theory.sampled`), whose residual then holds the
difference between the two: the engine's step error and the block means,
which the continuous model takes as a boxcar gain on the centre sample
(:class:`rig.theory.sampled.StimulusLayout`; the aliases are not averaged
with their own gain). At 0.1 % noise that difference is many times the
noise and every test rejects a clean recording (docs/identify.md, "The rig's
own step error").

:func:`stepped_analyses` gives each recording's analysis with that
difference, at the corrected parameters ``theta_c`` of
:mod:`rig.identify.stepped`, taken out of its data: in every preparation
(each method's and the lack-of-fit test's, the same bins and weights)

    Y'(k) = Y(k) - S(k; theta_c) + F(k; theta_c),

``S`` the DFT of the noise-free stepped force of the recording's own design
(:func:`stepped_force`) and ``F`` the continuous model's forced response
(:func:`rig.theory.sampled.model_dft`, delay 0), an exact member of the
fitted model. With ``Y = S(theta) + noise + (what the linear model misses)``,
``Y' = F(theta_c) + noise + (what it misses) + S(theta) - S(theta_c)``: the
continuous model's residual on ``Y'`` is the recording's residual against
the stepped model, to first order in ``theta - theta_c`` (the corrected
answer is within its interval of the truth), and the tests judge the noise
and a nonlinear muscle's misfit only. The per-recording Eq. (8) fits of the
method are refitted on ``Y'`` from their own values (the same weights; the
bootstrap's intervals are not used by the tests). The noise estimate, its
null ratios and the meter's distortion are the recording's own: the step
error is smooth in frequency and repeats with each realisation, so the local
polynomial and the meter do not see it.

:func:`judge` runs the adequacy rule (:func:`rig.identify.adequacy.checks.check_fit`)
on those analyses, the joint fit refitted there; :func:`rejudge` is what
:func:`rig.identify.answer.method_result` calls: that, or, where a rig
recording's step error stays in the residual, every reason saying so.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from rig.engines import Condition
from rig.engines.lti import simulate_lti
from rig.identify.adequacy.checks import check_fit, noise_free
from rig.identify.methods.joint import fit_joint
from rig.identify.methods.eq8_fit import fit_second_order_exact
from rig.identify.methods.residual import Prepared, lack_of_fit
from rig.model.params import Muscle
from rig.model.stimulus import StimulusTrain
from rig.theory.sampled import (StimulusLayout, model_dft, muscle_state_space,
                                second_order_state_space, simulate)

__all__ = ["STEPPED_NOTE", "block_mean_force", "judge", "rejudge", "stepped_analyses",
           "stepped_force", "uncorrected_note"]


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


def block_mean_force(rec, muscle: Muscle) -> np.ndarray:
    """The continuous model's force, block-averaged as the rig's samples are, N per sample.

    Eq. (7) at ``rec``'s load, solved exactly at every step ``dt_s`` (the
    exact map of the continuous model, :func:`rig.theory.sampled.simulate`;
    the stimuli on the step grid, as the engines place them) and averaged over
    each block of ``average_steps`` steps: the rig's recording without its
    step error. The continuous model's fit of it is not exact: that model
    takes a block mean as its centre sample times the boxcar's gain, which
    leaves out that an alias is averaged with its own gain (docs/identify.md,
    "The rig's own step error").
    """
    dt, W = float(rec.meta["dt_s"]), int(rec.average_steps)
    pos = np.round(np.asarray(rec.stimulus_times_s, dtype=float) / dt).astype(np.int64)
    fine = StimulusLayout(rec.n_samples * W, dt, 1, pos, 0.0)
    y = simulate(muscle_state_space(muscle, rec.load), fine, 0.0)
    return y.reshape(rec.n_samples, W).mean(axis=1)


#: What the adequacy rule's residual is where the step error is corrected (each reason says it).
STEPPED_NOTE = ("judged on the stepped model's residual: the rig's step error at dt {dt:g} s "
                "is taken out, so it is not the cause")


def uncorrected_note(analyses, corr) -> str | None:
    """What a rejection's reason adds where rig recordings keep their step error, or None.

    Rig recordings with noise and a ``dt_s`` whose step error was not corrected
    (``corr.entry["reason"]``: the mjx engine, nonlinear variants, differing dt):
    the continuous model's residual still holds it.
    """
    recs = [a.rec for a in analyses]
    if corr.muscle is not None or not recs or any(
            r.source != "rig" or noise_free(r) or not (r.meta or {}).get("dt_s") for r in recs):
        return None
    return (f"the rig's step error at dt {float(recs[0].meta['dt_s']):g} s is not taken out "
            f"here ({corr.entry.get('reason')}) and may be part of this misfit: a smaller "
            "--dt shrinks it")


def judge(method, analyses, corr, fixed, auto, allow_misfit, *, distortion=None,
          continuous=None):
    """The adequacy rule on the stepped model's residual (:func:`stepped_analyses`).

    The joint fit is refitted to the recordings with the stepped-vs-continuous
    difference at the corrected parameters taken out (from the continuous
    answer, the same preparations and weights) and every test of
    :func:`rig.identify.adequacy.checks.check_fit` is run on that.

    Parameters
    ----------
    method, analyses, fixed, auto, allow_misfit, distortion
        As for :func:`rig.identify.answer.method_result`.
    corr : rig.identify.stepped.Correction
        The correction, with a corrected muscle.
    continuous : FitChecks, optional
        The rule's checks on the continuous residual: returned where the
        refit fails, else kept in ``step_error.continuous_adequacy``.

    Returns
    -------
    (FitChecks, dict, JointFit or None)
        The checks that decide the answer, the step-error entry (with
        ``judged_on``) and the refitted joint fit (None: it failed, and the
        continuous checks stand): its intervals are the noise's alone.
    """
    adj = stepped_analyses(method, analyses, corr.muscle, auto)
    # the joint fit's own preparations (mass loads reweighted as it was), the data moved
    preps = [replace(p, Y=b.preps[method].Y) for p, b in zip(corr.preps, adj)]
    adj = [replace(b, preps={**b.preps, method: p}) for b, p in zip(adj, preps)]
    j = fit_joint(preps, [a.rec.load for a in adj], corr.hat, fixed, corr.delays,
                  delay_free=auto, n_states=[a.n_states for a in adj])
    entry = dict(corr.entry)
    if continuous is not None and continuous.adequacy is not None:
        entry["continuous_adequacy"] = continuous.adequacy.to_dict()
    if not j.success or j.unidentified or not all(
            c is not None and math.isfinite(c[1]) for n, c in j.ci.items() if n not in fixed):
        entry["judged_on"] = ("the continuous model's residual: the refit on the stepped "
                              "model's did not converge to every parameter")
        return continuous, entry, None
    entry["judged_on"] = "the stepped model's residual"
    checks = check_fit(method, adj, j, auto, allow_misfit, fixed=fixed, distortion=distortion,
                       note=STEPPED_NOTE.format(dt=float(corr.entry["dt_s"])))
    msgs = []
    if continuous is not None and continuous.rejected and not checks.rejected:
        msgs.append("the continuous model's tests reject these rig recordings on the rig's "
                    "step error alone (" + ", ".join(
                        f"{t['name']} p = {t['p_value']:.2g}"
                        for t in continuous.adequacy.tests if t["rejected"])
                    + "): on the stepped model's residual at the corrected parameters every "
                    "test passes (docs/identify.md, \"The rig's own step error\")")
    return replace(checks, messages=tuple(msgs) + checks.messages), entry, j


def rejudge(method, analyses, joint, checks, corr, fixed, auto, allow_misfit, distortion):
    """The checks that decide a rig recording's answer, and what the answer is moved from.

    Where ``corr`` corrected the step error of noisy recordings: :func:`judge`'s
    (the joint fit becomes the refit on the stepped residual, ``corr.hat`` its
    muscle); where rig recordings keep their step error and a test rejects:
    ``checks`` again with :func:`uncorrected_note` in every reason; else
    ``checks``. Returns ``(checks, corr, joint)``.
    """
    if corr.muscle is not None and not all(noise_free(a.rec) for a in analyses):
        checks, entry, j_s = judge(method, analyses, corr, fixed, auto, allow_misfit,
                                   distortion=distortion, continuous=checks)
        corr = replace(corr, entry=entry)
        if j_s is not None:
            joint, corr = j_s, replace(corr, hat=j_s.muscle)
    elif checks.rejected and uncorrected_note(analyses, corr):
        checks = check_fit(method, analyses, joint, auto, allow_misfit, fixed=fixed,
                           distortion=distortion, note=uncorrected_note(analyses, corr))
    return checks, corr, joint


def _moved(pr: Prepared, S: np.ndarray, ss) -> Prepared:
    """``pr`` with ``Y - S + F`` (module doc) at its own bins, weights unchanged."""
    F = model_dft(ss, pr.layout, 0.0, pr.bins, pr.w).forced
    return Prepared(pr.layout, pr.bins, pr.Y - S[pr.bins] + F, pr.scale, pr.n_real,
                    pr.drift_degree)


def _refit(a, method: str, prep, lof_prep, auto: bool):
    """The Eq. (8) fit of ``prep`` from ``a``'s own (or its start), and its lack of fit."""
    f0 = a.fits.get(method)
    start = ({"G0": f0.G0.value, "q": f0.q, "p": f0.p, "delay_s": f0.delay.value}
             if f0 is not None and f0.success else a.guess)
    f = fit_second_order_exact(prep, start, delay_free=auto, seed=[0, a.index])
    if not f.success:
        return f, None
    lof = lack_of_fit([(lof_prep, second_order_state_space(f.G0.value, f.q, f.p),
                        f.delay.value, a.null_ratio)], 4 if auto else 3)
    return f, lof


def stepped_analyses(method: str, analyses, muscle: Muscle, auto: bool) -> list:
    """Each analysis with the stepped-vs-continuous difference out of its data (module doc).

    Parameters
    ----------
    method : {"freq", "time"}
        The method whose Eq. (8) fits are refitted (the others' are dropped).
    analyses : sequence of rig.identify.prepare.Analysis
        Rig recordings whose step error :mod:`rig.identify.stepped` corrected.
    muscle : Muscle
        The corrected parameters ``theta_c``.
    auto : bool
        The delays are fitted.

    Returns
    -------
    list of rig.identify.prepare.Analysis
        New objects (the inputs are not changed).
    """
    out = []
    for a in analyses:
        y = a.sign * stepped_force(a.rec, muscle)[a.skipped_samples:]
        S = np.fft.rfft(y - y.mean())
        ss = muscle_state_space(muscle, a.rec.load)
        preps = {m: _moved(pr, S, ss) for m, pr in a.preps.items()}
        lof_prep = _moved(a.lof_prep, S, ss)
        fits, lofs = {method: None}, {method: None}
        if a.fits.get(method) is not None:
            fits[method], lofs[method] = _refit(a, method, preps[method], lof_prep, auto)
        out.append(replace(a, preps=preps, lof_prep=lof_prep, fits=fits, lof=lofs))
    return out


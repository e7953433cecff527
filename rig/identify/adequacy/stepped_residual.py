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
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rig.engines import Condition
from rig.engines.lti import simulate_lti
from rig.identify.methods.eq8_fit import fit_second_order_exact
from rig.identify.methods.residual import Prepared, lack_of_fit
from rig.model.params import Muscle
from rig.model.stimulus import StimulusTrain
from rig.theory.sampled import (StimulusLayout, model_dft, muscle_state_space,
                                second_order_state_space, simulate)

__all__ = ["block_mean_force", "stepped_analyses", "stepped_force"]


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


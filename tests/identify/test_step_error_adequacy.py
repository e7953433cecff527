"""Clean rig recordings are judged on their noise, not on the rig's step error (issue 21, s.2).

The adequacy rule's tests of a rig recording whose step error is corrected run on
the stepped model's residual (rig.identify.adequacy.stepped_residual). Golden
values: the muscle each recording was simulated with; the exact solution of the
continuous model (rig.theory.sampled.simulate at every step, block-averaged in
the time domain here), never identify's own output.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from rig import Load, Muscle
from rig.engines import simulate
from rig.identify import identify
from rig.identify.api import as_input
from rig.identify.adequacy.stepped_residual import block_mean_force
from rig.identify.stepped import STEPPED_NOTE
from rig.io.noise import add_noise
from rig.model.nonlinearity import Nonlinearity
from rig.theory.sampled import StimulusLayout, muscle_state_space
from rig.theory.sampled import simulate as exact
from rig.workflows.trains import response_condition

NAMES = ("ki", "kp", "B", "C", "beta")
#: The finding's muscles (paper units): refused at 0.1-0.3 % noise before the fix.
STIFF_FAST = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
SLOW_SOFT = Muscle.from_paper_units(ki=100, kp=30, B=8, C=200, beta=5)
LOADS = (Load.from_paper_units(ke=20), Load.from_paper_units(ke=150), Load.isometric())


def _recordings(muscle, noise, *, seconds=16.0, seed=7, engine="lti", nl=None):
    """What `rig response --engine ENGINE --seed 7 --noise N%` makes at the three loads."""
    out = []
    for i, ld in enumerate(LOADS):
        cond = response_condition(muscle, ld, duration_s=seconds, seed=seed, name=f"ke{i}",
                                  nonlinearity=nl)
        out.append(as_input(add_noise(simulate([cond], engine=engine)[0], noise, seed)))
    return out


def _covers(res, muscle):
    out = {}
    for n in NAMES:
        e = res.primary.parameters[n]
        lo, hi = e.ci95
        out[n] = lo <= getattr(muscle, n) <= hi
    return out


@pytest.mark.slow
@pytest.mark.parametrize("noise", [0.001, 0.003])
def test_clean_stiff_fast_recordings_are_answered_and_covered(noise):
    res = identify(_recordings(STIFF_FAST, noise), nthread=1)
    se = res.diagnostics["step_error"]
    # the continuous model's own tests refuse these clean recordings (the step error is
    # many times the noise): what identify answered with before the fix, kept for view
    assert se["continuous_adequacy"]["rejected"]
    assert se["corrected"] and se["judged_on"] == "the stepped model's residual"
    # the score test runs once, on the residual that decides: not in the continuous verdict
    cont = {t["name"]: t for t in se["continuous_adequacy"]["tests"]}
    assert cont["variants"]["p_value"] is None
    assert 0.0 < res.diagnostics["variant_score"]["p_value"] <= 1.0
    assert res.ok, res.diagnostics["adequacy"]["reasons"]
    assert not res.diagnostics["adequacy"]["rejected"]
    assert all(_covers(res, STIFF_FAST).values()), _covers(res, STIFF_FAST)
    msgs = res.diagnostics["messages"]
    assert any(m.startswith("the continuous model's tests reject these rig recordings on "
                            "the rig's step error alone") for m in msgs)
    # the wrong diagnoses of before: a model that does not fit, noise shared by the loads
    assert not any("a muscle that is not the model" in m or "correlated" in m for m in msgs)


def _b2_recordings(noise, seconds=16.0):
    # B2 0.05 g s^2/mm^2: the review's B +54 % at 94 standard errors (issue 21)
    return _recordings(STIFF_FAST, noise, seconds=seconds, engine="mujoco",
                       nl=Nonlinearity.from_paper_units(B2=0.05))


@pytest.mark.slow
def test_a_nonlinear_dashpot_is_still_refused():
    # 8 s: refused at p 4e-129 on 16 s (docs/identify.md); half the record halves log p
    recs = _b2_recordings(0.003, seconds=8.0)
    res = identify(recs, nthread=1)
    # its meta names the variant: not corrected (the lti map is the linear model's)
    assert not res.ok
    assert res.diagnostics["step_error"]["corrected"] is False
    # the same recordings with the variant's record taken out of the meta: identify takes
    # them for a linear rig muscle's, corrects the step error and judges the stepped
    # model's residual, which holds the dashpot's distortion: still refused, and the reason
    # says the step error is not the cause
    bare = [replace(r, meta={**r.meta, "nonlinearity": {"active": False}}) for r in recs]
    res = identify(bare, nthread=1)
    se = res.diagnostics["step_error"]
    assert se["corrected"] and se["judged_on"] == "the stepped model's residual"
    assert not res.ok and res.diagnostics["adequacy"]["rejected"]
    note = STEPPED_NOTE.format(dt=2e-5)
    assert all(r.endswith(f"({note})") for r in res.diagnostics["adequacy"]["reasons"]
               if not r.startswith("no measurement noise"))


def _exact_block_means(rec, muscle):
    # independent of block_mean_force's code path: the continuous model's exact point
    # samples at every step (its own discrete map, padded from rest), averaged by reshape
    dt, W = rec.meta["dt_s"], rec.average_steps
    pos = np.round(np.asarray(rec.stimulus_times_s) / dt).astype(np.int64)
    y = exact(muscle_state_space(muscle, rec.load), StimulusLayout(rec.n_samples * W, dt, 1, pos))
    return y.reshape(rec.n_samples, W).mean(axis=1)


def test_block_mean_force_is_the_stepped_force_without_its_step():
    cond = response_condition(SLOW_SOFT, LOADS[0], duration_s=2.0, seed=7)
    rec = as_input(simulate([cond], engine="lti")[0])
    g = block_mean_force(rec, SLOW_SOFT)
    assert np.array_equal(g, _exact_block_means(rec, SLOW_SOFT))
    # within the step error of the rig's own force (~1e-4 of it at dt 2e-5 s) and not equal
    rel = np.std(g - rec.g_N) / np.std(rec.g_N)
    assert 1e-7 < rel < 1e-3


@pytest.mark.slow
def test_noise_free_shift_is_the_block_means_not_the_step():
    """Finding 2: slow-soft, 16 s, no noise: kp -0.48 %, beta +0.32 % at dt 2e-5 s and
    barely less at 1e-5. The continuous model fitted to its own exact block means (no
    step at all) shows the same shift: it is the block means' (the continuous model takes
    a block mean as its centre sample times the boxcar's gain), not the step's."""
    recs = _recordings(SLOW_SOFT, 0.0)
    res = identify(recs, nthread=1)
    se = res.diagnostics["step_error"]
    assert res.ok and se["answered"]
    # the continuous fit of the exact block means, made here (not by the correction)
    exact_recs = [replace(r, g_N=_exact_block_means(r, SLOW_SOFT),
                          meta={**r.meta, "engine": "exact"}) for r in recs]
    fit = identify(exact_recs, nthread=1, allow_misfit=True).primary.fit_muscle
    for n in ("kp", "beta"):
        shift = getattr(fit, n) / getattr(SLOW_SOFT, n) - 1.0
        # the shift is far beyond the step error's size (~4e-4 of the parameters)
        assert abs(shift) > 2e-3, (n, shift)
        # relative_bias_block_means is that shift (at the corrected parameters, which are
        # the truth to ~1e-7; 2 %: the correction's bias is at its last iterate)
        assert se["relative_bias_block_means"][n] == pytest.approx(shift, rel=0.02), n
        # and the step's part is a small rest: 15 % (measured 12 % of kp, 12 % of beta)
        assert abs(se["relative_bias_step"][n]) < 0.15 * abs(shift), n
        assert (1 + se["relative_bias"][n]) == pytest.approx(
            (1 + se["relative_bias_step"][n]) * (1 + se["relative_bias_block_means"][n]),
            rel=1e-12)
    assert "block means" in se["relative_bias_is"]
    msgs = res.diagnostics["messages"]
    head = next(m for m in msgs if m.startswith("the rig's step error (dt 2e-05 s"))
    assert "the whole shift" in head and "block means'" in head and "step's part" in head
    assert any(m.startswith("without noise the fit weighs its bins") for m in msgs)
    assert math.isfinite(se["remaining_relative_change"])


@pytest.mark.slow
def test_an_uncorrected_rig_recording_names_the_step_error():
    # the same clean 0.1 % recordings, their meta naming an engine the lti map does not
    # hold (mjx): not corrected, refused on the continuous residual, and the reason says
    # that the step error is still in it
    recs = [replace(r, meta={**r.meta, "engine": "mjx"})
            for r in _recordings(STIFF_FAST, 0.001)]
    res = identify(recs, nthread=1)
    assert not res.ok and res.diagnostics["step_error"]["corrected"] is False
    reasons = res.diagnostics["adequacy"]["reasons"]
    assert reasons and all("the rig's step error at dt 2e-05 s is not taken out here "
                           "(engine 'mjx'" in r for r in reasons), reasons

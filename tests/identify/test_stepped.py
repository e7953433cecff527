"""rig.identify.stepped: the rig's own step error out of identify's answer (issue 21, section 2).

Golden values: the muscle each recording was simulated with (its ``truth``,
the meta's ``muscle_si``), never identify's own output.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import rig
from rig import Load, preset
from rig.engines import Condition
from rig.identify import identify, synthetic_recording
from rig.identify.api import as_input
from rig.identify.stepped import NOISE_FREE_TEXT, eligible, noise_free, stepped_force

NAMES = ("ki", "kp", "B", "C", "beta")
KEYS = {"corrected", "engine", "integrator", "dt_s", "average_steps", "relative_bias",
        "iterations", "remaining_relative_change"}


def _rig_inputs(muscle, loads, duration_s=8.0, engine="lti", seed=0):
    out = []
    for i, ld in enumerate(loads):
        cond = Condition(muscle, ld, rig.poisson_train(20.0, duration_s, seed=seed + i),
                         average_steps=50)
        out.append(as_input(rig.simulate(cond, engine=engine), f"rec{i}"))
    return out


@pytest.fixture(scope="module")
def plantaris_inputs():
    loads = [Load.from_paper_units(ke=20), Load.from_paper_units(ke=150), Load.isometric()]
    return _rig_inputs(preset("plantaris"), loads)


def test_stepped_force_is_the_recording(plantaris_inputs):
    # the design (stimuli, dt, integrator, block averaging, node masses) rebuilt from the
    # recording alone gives its force back: the same map, so to round-off of the peak
    for rec in plantaris_inputs:
        g = stepped_force(rec, rec.truth)
        assert np.max(np.abs(g - rec.g_N)) <= 1e-12 * np.max(np.abs(rec.g_N))


def test_eligibility_reasons(plantaris_inputs):
    rec = plantaris_inputs[0]
    assert eligible(rec) is None and noise_free(rec)
    assert "not a rig recording" in eligible(dataclasses.replace(rec, source="file"))
    mjx = dataclasses.replace(rec, meta={**rec.meta, "engine": "mjx"})
    assert "engine 'mjx'" in eligible(mjx)
    bare = dataclasses.replace(rec, meta={k: v for k, v in rec.meta.items() if k != "dt_s"})
    assert "integrator and dt" in eligible(bare)
    noisy = dataclasses.replace(rec, meta={**rec.meta, "noise_fraction": 0.01})
    assert not noise_free(noisy)


@pytest.mark.slow
def test_noise_free_recordings_answered_at_the_truth(plantaris_inputs):
    res = identify(plantaris_inputs)
    d = res.to_dict()
    se = d["diagnostics"]["step_error"]
    assert KEYS <= set(se) and se["corrected"] and se["noise_free"] and se["answered"]
    assert se["engine"] == "lti" and se["integrator"] == "implicitfast"
    assert se["dt_s"] == 2e-5 and se["average_steps"] == 50
    # the uncorrected fit is off by the step error (~4e-4 at dt 2e-5 s, issue 21): the
    # correction has something to remove in ki and B
    assert abs(se["relative_bias"]["ki"]) > 1e-4 and abs(se["relative_bias"]["B"]) > 1e-4
    assert res.ok
    truth = plantaris_inputs[0].truth
    for n in NAMES:
        est = res.methods["freq"].parameters[n]
        # 1e-6: 400 times below the bias removed; the correction reaches ~1e-9 here
        assert est.value == pytest.approx(getattr(truth, n), rel=1e-6), n
        assert est.ci95 is None and "no interval without noise" in est.reason
    msgs = d["diagnostics"]["messages"]
    assert NOISE_FREE_TEXT.format(dt=2e-5, integrator="implicitfast") in msgs
    assert any(m.startswith("the rig's step error (dt 2e-05 s, implicitfast) corrected: ki -")
               for m in msgs)
    assert not any(m.startswith("no answer: ") for m in msgs)


@pytest.mark.slow
def test_another_muscle_with_a_mass_load():
    m = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
    loads = [Load.from_paper_units(ke=30), Load.from_paper_units(ke=300, M=5),
             Load.isometric()]
    res = identify(_rig_inputs(m, loads, seed=7))
    assert res.ok and res.diagnostics["step_error"]["answered"]
    for n in NAMES:
        # as above: far below the ~4e-4 removed (the mass load's weights matter: the
        # frequency method's reweighting must be the joint fit's own)
        assert res.methods["freq"].parameters[n].value == pytest.approx(getattr(m, n),
                                                                       rel=1e-6), n


@pytest.mark.slow
def test_noisy_recordings_shift_with_same_relative_widths(plantaris_inputs):
    rng = np.random.default_rng(5)
    noisy = [dataclasses.replace(r, g_N=r.g_N + 0.01 * np.std(r.g_N)
                                 * rng.standard_normal(r.g_N.size),
                                 meta={**r.meta, "noise_fraction": 0.01})
             for r in plantaris_inputs]
    res = identify(noisy)
    se = res.diagnostics["step_error"]
    assert res.ok and se["corrected"] and "noise_free" not in se
    for n in NAMES:
        est = res.methods["freq"].parameters[n]
        lo, hi = est.ci95
        assert lo < est.value < hi
        # an interval of a fitted value (not None, not zero width)
        assert hi / lo > 1.0 + 1e-6


@pytest.mark.slow
def test_a_recording_not_from_the_rig_is_untouched():
    m = preset("plantaris")
    recs = [synthetic_recording(m, ld, duration_s=8, seed=i, noise_fraction=0.05)
            for i, ld in enumerate([Load.from_paper_units(ke=30), Load.isometric()])]
    res = identify(recs)
    se = res.to_dict()["diagnostics"]["step_error"]
    assert se["corrected"] is False and se["reason"].startswith("not a rig recording")
    assert res.ok and not any("step error" in t for t in res.diagnostics["messages"])
    assert math.isfinite(res.methods["freq"].parameters["ki"].value)

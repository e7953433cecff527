"""rig identify's side of the meter: nonlinear distortion per recording, the linear band,
and the test of one beta for all loads (rig.identify.adequacy.linearity, rig.identify.adequacy.shared_beta)."""

from __future__ import annotations

import numpy as np
import pytest

from rig.identify import identify, synthetic_recording
from rig.identify.api import as_input
from rig.identify.adequacy.linearity import experiments, meter
from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Load, Muscle, preset
from rig.workflows.linearity import run_periodic_response

MUSCLE = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
LOADS = [Load.from_paper_units(ke=30), Load.isometric(), Load.from_paper_units(ke=100)]


def recordings(betas, seed=0, noise=0.05):
    """Lab-like recordings from the exact sampled model (no step error), one beta per load."""
    return [synthetic_recording(MUSCLE.replace(beta=MUSCLE.beta * b), ld, duration_s=16,
                                seed=seed + i, noise_fraction=noise)
            for i, (ld, b) in enumerate(zip(LOADS, betas))]


@pytest.mark.slow
def test_shared_beta_rejects_when_beta_differs_between_loads():
    res = identify(recordings([1.0, 1.15, 1.3]))
    sb = res.to_dict()["diagnostics"]["shared_beta"]
    assert sb["p_value"] < 1e-6 and sb["verdict"].startswith("beta differs")
    betas = [r["beta_per_s"] for r in sb["per_recording_beta"]]
    # each load's own beta comes back within its interval (40, 46, 52 1/s)
    for r, truth in zip(sb["per_recording_beta"], [40.0, 46.0, 52.0]):
        assert r["ci95_per_s"][0] <= truth <= r["ci95_per_s"][1], r
    assert betas[0] < betas[1] < betas[2]


@pytest.mark.slow
def test_shared_beta_accepts_one_beta_on_a_pinned_seed():
    sb = identify(recordings([1.0, 1.0, 1.0], seed=10)).to_dict()["diagnostics"]["shared_beta"]
    # one pinned seed: p is uniform under one beta (the benchmark checks that by KS over
    # seeds); here only that the test does not reject at 5 % and its betas agree
    assert sb["p_value"] > 0.05 and sb["verdict"].startswith("one beta")
    lows = [r["ci95_per_s"][0] for r in sb["per_recording_beta"]]
    highs = [r["ci95_per_s"][1] for r in sb["per_recording_beta"]]
    assert max(lows) < 40.0 < min(highs)
    assert sb["dof"] == 2                          # three loads: two extra betas


@pytest.mark.slow
def test_shared_beta_not_tested_with_one_recording_or_beta_fixed():
    one = identify(recordings([1.0])[:1]).to_dict()["diagnostics"]["shared_beta"]
    assert one["p_value"] is None and "one recording" in one["verdict"]
    held = identify(recordings([1.0, 1.0])[:2], fix={"beta": 40.0}).to_dict()
    assert "beta is held fixed" in held["diagnostics"]["shared_beta"]["verdict"]


def test_identify_reports_the_response_s_verdict_and_fits_the_linear_band():
    lin = run_periodic_response(preset("plantaris"), Load.from_paper_units(ke=66.0),
                                periods=2, realisations=3, duration_s=2.0, engine="lti",
                                noise_fraction=0.01)
    nl = run_periodic_response(preset("plantaris"), Load.from_paper_units(ke=66.0),
                               periods=2, realisations=3, duration_s=2.0, dt=1e-4,
                               noise_fraction=0.01,
                               nonlinearity=Nonlinearity.from_paper_units(kp3=0.56))
    inputs = [as_input(lin.recording, 0), as_input(nl.recording, 1)]
    assert [len(ix) for _, ix in experiments(inputs)] == [1, 1]   # a rig file is one experiment
    got = meter(inputs)
    for g, res in zip(got, (lin, nl)):
        for k in ("detected", "band_hz", "max_ratio_db", "bands_tested"):
            assert g[k] == res.nonlinear_distortion[k], k     # the same file, the same answer
    assert got[0]["detected"] is False and got[1]["detected"] is True
    lo, hi = got[1]["linear_band_hz"]
    assert got[1]["band_hz"][1] < lo < hi               # above the distorted band
    res = identify([inputs[1]], linear_band="auto").to_dict()
    rec = res["diagnostics"]["recordings"][0]
    assert rec["fit_band_hz"] == [lo, hi] and rec["nonlinear_distortion"]["detected"]
    assert any("biased" in m for m in res["diagnostics"]["messages"])
    n_bins = res["methods"]["freq"]["diagnostics"]["per_recording"][0]["n_bins"]
    # the fit sees only the band's bins: (hi - lo) * T_record + 1 at most
    assert n_bins <= (hi - lo) * inputs[1].duration_s + 1
    with pytest.raises(ValueError, match="linear_band = 'some' is not allowed"):
        identify([inputs[1]], linear_band="some")


def test_a_lone_realisation_is_reported_not_measured():
    rec = synthetic_recording(MUSCLE, LOADS[0], duration_s=6, seed=1, noise_fraction=0.05)
    from dataclasses import replace
    got = meter([replace(rec, period_s=2.0, periods=2)])
    assert got[0]["detected"] is None and "one realisation" in got[0]["reason"]
    assert np.isfinite(rec.force_N).all()


def test_from_arrays_takes_the_periodic_design_and_checks_it():
    from rig.io.inputs import InputRecording

    y = np.zeros(6000)
    rec = InputRecording.from_arrays(y, 1000.0, [0.1, 2.1, 4.1], LOADS[0], period_s=2.0,
                                     periods=2, realisation=1, experiment="a")
    assert (rec.period_s, rec.periods, rec.realisation, rec.experiment) == (2.0, 2, 1, "a")
    with pytest.raises(ValueError, match="period_s and periods go together"):
        InputRecording.from_arrays(y, 1000.0, [0.1], LOADS[0], period_s=2.0)
    with pytest.raises(ValueError, match="one transient period and 3 periods of 2 s need 8000"):
        InputRecording.from_arrays(y, 1000.0, [0.1], LOADS[0], period_s=2.0, periods=3)
    with pytest.raises(ValueError, match="period_s = 2.0005 s is not a whole number"):
        InputRecording.from_arrays(y, 1000.0, [0.1], LOADS[0], period_s=2.0005, periods=2)
    with pytest.raises(ValueError, match="realisation and experiment belong"):
        InputRecording.from_arrays(y, 1000.0, [0.1], LOADS[0], realisation=2)


def test_a_recording_and_its_file_are_the_same_input(tmp_path):
    # One conversion (rig.io.input_recording.from_rig_recording) for a Recording object and for its
    # file: the periodic layout, averaging, load and samples agree field by field.
    from rig.identify import load_inputs
    res = run_periodic_response(preset("plantaris"), Load.from_paper_units(ke=66.0),
                                periods=2, realisations=2, duration_s=2.0, engine="lti",
                                noise_fraction=0.01)
    res.recording.save(tmp_path / "p.npz")
    a, (b,) = as_input(res.recording, 0), load_inputs([str(tmp_path / "p.npz")])
    assert (a.period_s, a.periods) == (b.period_s, b.periods) == (2.0, 2)
    assert (a.average_steps, a.step_s, a.interval_s, a.load) == (b.average_steps, b.step_s,
                                                                 b.interval_s, b.load)
    assert np.array_equal(a.force_N, b.force_N)
    assert np.array_equal(a.stimulus_times_s, b.stimulus_times_s)

"""compare_models on lever recordings: each model run on the rig's lever (rig.identify.variants.lever).

Golden values: the generating model's. Each recording is the rig's own lever
run (rig protocol impedance with stimuli, 1 s, MuJoCo at dt 1e-4 s, 2 % noise) of a
muscle beyond plantaris, linear or with a force-velocity law of a vmax set by
hand; the comparison must pick the model that made it and hold the strength.
"""

import math

import numpy as np
import pytest

import rig
from rig.errors import ParameterError
from rig.identify.api import as_input
from rig.identify.lever.design import as_lever_data
from rig.identify.variants import compare_models
from rig.identify.variants.lever import LeverProblem
from rig.model.nonlinearity import Nonlinearity
from rig.output.protocol_recordings import lever_recordings
from rig.protocols.impedance import impedance

MUSCLE = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)


def lever_recording(nl=None, duration_s=1.0, noise=0.02, period_s=0.5):
    run = impedance(MUSCLE, rms_m=2e-4, band_hz=(1.0 / period_s, 50.0), duration_s=duration_s,
                    seed=1, rate_hz=10.0, dt=1e-4, nonlinearity=nl, period_s=period_s)
    rec = lever_recordings("impedance", run, MUSCLE, "npz")["protocol.npz"]
    return as_input(rec.with_noise(noise, noise_seed=4) if noise else rec)


def test_a_trial_is_the_rigs_lever_run_of_the_recording():
    # noise-free: the linear trial at the truth reproduces the recording's force exactly
    # (the same MuJoCo lever, the recording's own length per step and its stimuli)
    rec = lever_recording(duration_s=0.2, noise=0.0, period_s=0.1)
    prob = LeverProblem([as_lever_data(rec)], [0.0])
    (g,), = prob.forces([(MUSCLE, None)])
    np.testing.assert_array_equal(g, rec.force_N)
    assert np.abs(prob.residual([g])).max() == 0.0


def test_lever_and_load_recordings_together_are_refused():
    lever = lever_recording(duration_s=0.2, noise=0.0, period_s=0.1)
    load = rig.response(MUSCLE, rig.Load.isometric(), duration_s=1.0, seed=1).recording
    with pytest.raises(ParameterError, match="beside spring or mass recordings"):
        compare_models([lever, load], ["fv-vmax"])


@pytest.mark.slow
def test_force_velocity_is_picked_on_a_lever_and_vmax_recovered():
    vmax = 300.0                                                       # mm/s, the truth
    c = compare_models([lever_recording(Nonlinearity.from_paper_units(fv_vmax=vmax))],
                       ["fv-vmax"])
    assert c.picked == "fv-vmax" and c.ok, c.verdict
    est = c.row("fv-vmax").parameters["fv_vmax_mm_per_s"]
    # measured 300.9 [297.9, 304.0] (1 s at 0.1 ms): within 3 % and its interval holds it
    assert abs(est["value"] / vmax - 1.0) < 0.03 and est["ci95"][0] <= vmax <= est["ci95"][1]
    # the linear model is refused by identify's own lack of fit, listed with its reason
    assert c.row("linear").refused_reason
    fv = c.row("fv-vmax").parameters
    for key, truth in (("ki_g_per_mm", 500.0), ("B_g_s_per_mm", 9.0), ("beta_per_s", 40.0)):
        assert fv[key]["value"] == pytest.approx(truth, rel=0.01), key


@pytest.mark.slow
def test_a_linear_muscle_on_a_lever_picks_the_linear_model():
    c = compare_models([lever_recording()], ["fv-vmax"])
    assert c.picked == "linear" and c.ok, c.verdict
    assert math.isfinite(c.row("fv-vmax").lr_p) and c.row("fv-vmax").lr_p > 0.01

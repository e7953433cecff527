"""Short reprs: a few lines saying what a result is and its key numbers, never whole arrays.

Every repr is under 600 characters whatever the record's length (the
records here have 300 to 10 000 samples), has no numpy array in it, and
names the numbers a reader looks for first.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import rig
from rig.io.input_recording import from_rig_recording
from rig.model.nonlinearity import Nonlinearity
from rig.workflows.experiments import load_label

MUSCLE = rig.preset("plantaris")
#: Six or more numbers in a row, separated only by commas or spaces: an array's dump.
ARRAY_DUMP = re.compile(r"(?:[-+]?\d[\d.e+-]*[,\s]+){5,}[-+]?\d")


def _short(obj) -> str:
    r = repr(obj)
    assert len(r) < 600, r
    assert "array(" not in r and "..." not in r and not ARRAY_DUMP.search(r), r
    assert len(r.splitlines()) <= 4, r
    return r


@pytest.fixture
def twitch(lti_twitch):
    return lti_twitch


@pytest.fixture
def response(lti_response):
    return lti_response


def test_twitch_result_repr(twitch):
    r = _short(twitch)
    assert r.startswith("<TwitchResult ke=66 g/mm M=300 g")
    assert f"peak {twitch.peak_force_N:.4g} N" in r
    assert f"max error {100 * twitch.max_rel_error:.3g} %" in r


def test_response_result_repr(response):
    r = _short(response)
    err = response.errors()
    assert r.startswith("<ResponseResult ke=66 g/mm")
    assert f"{response.estimate.frequency_hz.size} frequencies" in r
    assert f"gain {100 * err['max_gain_rel_error']:.3g} %" in r
    assert f"alpha {response.fit.alpha_per_s:.4g} 1/s" in r


def test_response_result_repr_of_a_load_with_mass_has_no_fit():
    res = rig.response(MUSCLE, rig.Load.from_paper_units(ke=66, M=300), duration_s=4.0,
                       engine="lti")
    assert res.fit is None and "Eq. (8) fit" not in _short(res)


def test_periodic_result_repr():
    res = rig.response(MUSCLE, rig.Load(ke=647.2), periods=2, realisations=2, duration_s=2.0,
                       engine="lti")
    r = _short(res)
    assert r.startswith(f"<PeriodicResponseResult {load_label(res.recording.load)}: T 2 s, "
                        "P 2, M 2")
    assert "no nonlinear distortion detected" in r


def test_frequency_response_repr(response):
    e = response.estimate
    r = _short(e)
    assert r.startswith(f"<FrequencyResponse full-record: {e.frequency_hz.size} frequencies")
    assert _short(e.band(1e6, 2e6)) == "<FrequencyResponse full-record: no frequencies>"


def test_recording_repr(response):
    rec = response.recording
    r = _short(rec)
    assert f"{rec.time_s.size} samples every 0.001 s" in r
    assert f"{rec.stimulus_times_s.size} stimuli" in r and repr(rec.load) in r


def test_input_recording_repr(response):
    r = _short(from_rig_recording(response.recording, "sim.npz"))
    assert r.startswith("<InputRecording 'sim.npz' (rig): ")
    assert "10000 samples every 0.001 s (10 s)" in r and "average_steps 50" in r  # 1 ms / 20 us


def test_condition_repr():
    cond = rig.Condition(MUSCLE, rig.Load(ke=100.0), rig.poisson_train(20.0, 60.0, seed=1),
                         name="long", nonlinearity=Nonlinearity(kp3=1e9))
    r = _short(cond)
    assert r.startswith("<Condition 'long': Load(ke=100.0, M=0.0, D=0.0), poisson 20/s train")
    assert "variants kp3" in r and repr(MUSCLE) in r


@pytest.mark.parametrize("obj", [MUSCLE, rig.Load.from_paper_units(ke=66, M=300),
                                 rig.Load.isometric()])
def test_parameter_reprs_are_short_and_evaluable(obj):
    r = _short(obj)
    assert eval(r, {"Muscle": rig.Muscle, "Load": rig.Load, "inf": np.inf}) == obj


def _protocol_results():
    P = rig.protocols
    return [
        ("WorkLoopResult", "cycles of 10 Hz", lambda: P.workloop(
            MUSCLE, cycle_frequency_hz=10, amplitude_m=1e-3, cycles=2, stim_rate_hz=200,
            pulses=2, phase_pct=10)),
        ("TetanusResult", "pulses at 100 Hz", lambda: P.tetanus(
            MUSCLE, rate_hz=100, train_duration_s=0.1)),
        ("ForceFrequencyResult", "no sigmoid", lambda: P.force_frequency(
            MUSCLE, rates_hz=[10, 20, 40], train_duration_s=0.2)),
        ("IsovelocityResult", "force at L0", lambda: P.isovelocity(
            MUSCLE, velocities_m_per_s=[-0.01, 0.01], rate_hz=100, train_duration_s=0.1)),
        ("IsotonicResult", "velocity", lambda: P.isotonic(
            MUSCLE, fractions=[0.5], rate_hz=100, train_duration_s=0.2, release_time_s=0.15)),
        ("ImpedanceResult", "dynamic stiffness", lambda: P.impedance(
            MUSCLE, rms_m=5e-5, band_hz=(2.0, 50.0), duration_s=0.4, period_s=0.2)),
    ]


@pytest.mark.parametrize("name,words,make", _protocol_results(),
                         ids=[n for n, _, _ in _protocol_results()])
def test_protocol_results_have_short_reprs(name, words, make):
    r = _short(make())
    assert r.startswith(f"<{name} ") and words in r, r

"""The lever protocols' results carry their Recordings (rig.protocols.recordings).

A Recording holds the run's own rows (nothing computed), the muscle the
protocol ran with and its program in ``meta["lever"]``; the stimulus channel of
a quick release is the tetanus the protocol asked for, counted here on the step
grid (100 Hz at dt = 2e-5 s: a pulse every 500 steps). ``rig.output``'s
``lever_recordings`` names the same Recordings for ``rig protocol``'s files.
"""

from __future__ import annotations

import numpy as np
import pytest

import rig
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import Nonlinearity
from rig.output.protocol_recordings import lever_recordings
from rig.protocols import force_frequency, impedance, isotonic, isovelocity

PLANTARIS = rig.preset("plantaris")
TET = dict(rate_hz=100.0, train_duration_s=0.05)
STEPS_PER_PULSE = 500                         # 1/(100 Hz * 2e-5 s)


def _same_rows(rec, time_s, x_m, x1_m, force_N, active_N):
    for got, want in ((rec.time_s, time_s), (rec.x_m, x_m), (rec.x1_m, x1_m),
                      (rec.g_N, force_N), (rec.f_N, force_N), (rec.active_N, active_N)):
        assert np.array_equal(got, want)


def _same(a, b):
    """Two Recordings equal: every array bit for bit, the metadata, muscle and load."""
    for name in ("time_s", "g_N", "f_N", "x_m", "x1_m", "active_N", "stimulus_counts",
                 "stimulus_times_s"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.meta == b.meta and a.muscle == b.muscle and a.load == b.load


@pytest.fixture(scope="module")
def ramps():
    return isovelocity(PLANTARIS, velocities_m_per_s=[-0.02, 0.02],
                       nonlinearity=Nonlinearity(fv_vmax=0.3), **TET)


@pytest.fixture(scope="module")
def clamps():
    return isotonic(PLANTARIS, fractions=[0.0, 0.5], release_time_s=0.04, **TET)


@pytest.fixture(scope="module")
def perturbation():
    return impedance(PLANTARIS, rms_m=2e-4, band_hz=(2.0, 50.0), duration_s=1.0,
                     period_s=0.5, seed=1)


def test_isovelocity_recordings_are_the_ramps(ramps):
    assert ramps.muscle == PLANTARIS and len(ramps.recordings) == 2
    for v, run, rec in zip([-0.02, 0.02], ramps.runs, ramps.recordings):
        _same_rows(rec, run.time_s, run.x_m, run.x1_m, run.force_N, run.active_N)
        assert np.array_equal(rec.stimulus_counts, run.stimulus_counts)
        assert rec.muscle == PLANTARIS and rec.meta["engine"] == "mujoco-lever"
        assert rec.meta["nonlinearity"] == Nonlinearity(fv_vmax=0.3).to_dict()
        assert rec.meta["lever"] == {"mode": "length", "program": {
            "protocol": "isovelocity", "velocity_m_per_s": v, "rate_hz": 100.0,
            "train_duration_s": 0.05, "crossing_time_s": ramps.crossing_time_s,
            "ramp_start_s": ramps.ramp_start_s}}
    assert ramps.recordings is ramps.recordings            # built once


def test_isotonic_recordings_join_both_parts_and_carry_the_whole_train(clamps):
    assert clamps.muscle == PLANTARIS and len(clamps.recordings) == 2
    for run, rec in zip(clamps.runs, clamps.recordings):
        _same_rows(rec, run.time_s, run.x_m, run.x1_m, run.force_N, run.active_N)
        n = run.time_s.size
        want = np.zeros(n, dtype=rec.stimulus_counts.dtype)
        want[np.arange(0, min(n, 5 * STEPS_PER_PULSE), STEPS_PER_PULSE)] = 1   # 5 pulses in 0.05 s
        assert np.array_equal(rec.stimulus_counts, want)
        assert np.allclose(rec.stimulus_times_s, np.flatnonzero(want) * DEFAULT_DT,
                           rtol=0, atol=1e-15)              # k*dt: round-off only
        assert rec.meta["lever"]["release_step"] == run.release_step == 2000   # 0.04 s / dt
        assert rec.meta["lever"]["program"] == {
            "protocol": "isotonic", "clamp_force_N": run.clamp_force_N, "rate_hz": 100.0,
            "train_duration_s": 0.05, "release_time_s": clamps.release_time_s}


def test_impedance_recording_is_the_run(perturbation):
    run, rec = perturbation.run, perturbation.recording
    _same_rows(rec, run.time_s, run.x_m, run.x1_m, run.force_N, run.active_N)
    assert perturbation.muscle == PLANTARIS and rec.muscle == PLANTARIS
    assert rec.stimulus_counts.sum() == 0 and rec.stimulus_times_s.size == 0   # at rest
    program = rec.meta["lever"]["program"]
    assert program["rms_mm"] == pytest.approx(0.2, rel=1e-12)    # 2e-4 m, *1e3 round-off
    assert {k: program[k] for k in ("band_hz", "period_s", "seed", "stimulus", "rate_hz")} == {
        "band_hz": [2.0, 50.0], "period_s": 0.5, "seed": 1, "stimulus": "none", "rate_hz": None}


def test_force_frequency_recordings_are_its_tetani():
    res = force_frequency(PLANTARIS, rates_hz=[50.0, 100.0], train_duration_s=0.05)
    assert len(res.recordings) == 2
    for t, rec in zip(res.tetani, res.recordings):
        assert rec is t.recording and np.array_equal(rec.g_N, t.force_N)


def test_lever_recordings_names_the_results_own(ramps, clamps, perturbation):
    for name, res, stem in (("isovelocity", ramps, "ramp"), ("isotonic", clamps, "clamp")):
        got = lever_recordings(name, res, PLANTARIS, "npz")
        assert list(got) == [f"protocol-{stem}1.npz", f"protocol-{stem}2.npz"]
        for rec, want in zip(got.values(), res.recordings):
            _same(rec, want)
    got = lever_recordings("impedance", perturbation, PLANTARIS, "ddf")
    assert list(got) == ["protocol.ddf"]
    _same(got["protocol.ddf"], perturbation.recording)
    assert lever_recordings("workloop", perturbation, PLANTARIS, "npz") == {}


def test_lever_recordings_refuses_another_muscle(perturbation):
    other = rig.preset("table1")
    with pytest.raises(ParameterError, match="muscle") as info:
        lever_recordings("impedance", perturbation, other, "npz")
    assert info.value.arguments == ("muscle",)

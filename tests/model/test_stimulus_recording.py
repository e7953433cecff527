"""Stimulus trains and recordings (rig.model.stimulus, rig.io.recording)."""

import numpy as np
import pytest

from rig.errors import ParameterError
from rig.model.params import Load, preset
from rig.io.recording import Recording
from rig.engines import Condition, simulate_one
from rig.model.stimulus import (
    StimulusTrain,
    poisson_train,
    regular_train,
    single_stimulus,
    stimulus_counts,
)


def test_poisson_train_statistics_and_seed():
    a = poisson_train(20.0, 500.0, seed=3)
    b = poisson_train(20.0, 500.0, seed=3)
    np.testing.assert_array_equal(a.times_s, b.times_s)
    n = a.times_s.size
    # Poisson count: mean 10000, sd 100 -> 5 sd
    assert abs(n - 10000) < 500
    isi = np.diff(a.times_s)
    # exponential intervals: coefficient of variation 1 (sd of the estimate ~0.01)
    assert np.std(isi) / np.mean(isi) == pytest.approx(1.0, abs=0.05)
    assert not np.array_equal(a.times_s[:50], poisson_train(20.0, 500.0, seed=4).times_s[:50])


def test_same_seed_same_train_at_any_dt():
    tr = poisson_train(20.0, 5.0, seed=1)
    for dt in (1e-5, 2e-5, 1e-4):
        q = tr.quantized_times(dt)
        assert np.all(np.abs(q - tr.times_s[: q.size]) <= dt / 2 + 1e-15)  # nearest step


def test_counts_convention():
    tr = StimulusTrain(times_s=np.array([0.0, 0.00001, 0.00004, 0.00004]), duration_s=1e-4)
    # dt = 2e-5: 0 -> step 0, 1e-5 rounds half up -> step 1, 4e-5 -> step 2 (twice)
    np.testing.assert_array_equal(tr.counts(2e-5), [1, 1, 2, 0, 0])


def test_stimulus_counts_against_a_plain_loop():
    """The one count helper (engines, recordings) beside a loop over the stimuli."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        n_steps = int(rng.integers(1, 300))
        idx = np.sort(rng.integers(0, n_steps, int(rng.integers(0, 60))))
        start, n, block = int(rng.integers(0, n_steps)), int(rng.integers(0, 80)), \
            int(rng.integers(1, 6))
        want = np.zeros(n, dtype=np.int64)
        for k in idx:                          # each stimulus into its block, if counted
            j = (k - start) // block
            if k >= start and j < n:
                want[j] += 1
        got = stimulus_counts(idx, start, n, block)
        assert got.dtype == np.int64
        np.testing.assert_array_equal(got, want)


def test_regular_and_single():
    tr = regular_train(10.0, 1.0, start_s=0.05)
    np.testing.assert_allclose(tr.times_s, 0.05 + 0.1 * np.arange(10))
    assert single_stimulus(0.5).times_s.tolist() == [0.0]
    assert poisson_train(20.0, 1.0, tail_s=0.5).duration_s == 1.5


@pytest.mark.parametrize("call,match", [
    (lambda: poisson_train(0.0, 1.0), "rate = 0 impulses/s"),
    (lambda: poisson_train(5000.0, 1.0), "rate = 5000 impulses/s"),
    (lambda: poisson_train(20.0, -1.0), "duration = -1 s"),
    (lambda: poisson_train(20.0, 1.0, seed=-2), "seed = -2"),
    (lambda: single_stimulus(0.5, at_s=0.7), "at = 0.7 s"),
    (lambda: StimulusTrain(times_s=np.array([2.0]), duration_s=1.0), r"\[0, 1\) s"),
])
def test_bad_stimulus(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


@pytest.fixture(scope="module")
def recording():
    return simulate_one(Condition(preset("plantaris"), Load.from_paper_units(ke=66.0, M=40.0),
                                  poisson_train(20.0, 0.5, seed=7), name="rt"))


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_save_load_round_trip(tmp_path, recording, suffix):
    path = recording.save(tmp_path / f"rec{suffix}")
    back = Recording.load(path)
    for key in ("time_s", "g_N", "f_N", "x_m", "x1_m", "active_N"):
        # NPZ is bit-exact; CSV writes 17 significant digits (exact for doubles)
        np.testing.assert_array_equal(getattr(back, key), getattr(recording, key))
    np.testing.assert_array_equal(back.stimulus_counts, recording.stimulus_counts)
    np.testing.assert_array_equal(back.stimulus_times_s, recording.stimulus_times_s)
    assert back.muscle == recording.muscle and back.load == recording.load
    for key in ("mujoco_version", "integrator", "dt_s", "seed", "node_mass_m2_kg"):
        assert back.meta[key] == recording.meta[key]


def test_isometric_recording_round_trip(tmp_path):
    rec = simulate_one(Condition(preset("plantaris"), Load.isometric(), single_stimulus(0.05)))
    back = Recording.load(rec.save(tmp_path / "iso.npz"))
    assert back.load.is_isometric and back.meta["node_mass_m2_kg"] is None


def test_bad_file_names_leave_nothing(tmp_path, recording):
    with pytest.raises(ParameterError, match="unknown format '.txt'"):
        recording.save(tmp_path / "rec.txt")
    with pytest.raises(ParameterError, match="does not exist"):
        recording.save(tmp_path / "missing" / "rec.npz")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterError, match="does not exist"):
        Recording.load(tmp_path / "nope.npz")

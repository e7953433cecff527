"""InputRecording.from_arrays: arrays checked exactly as a lab file is (rig.io.inputs)."""

import math

import numpy as np
import pytest

from rig import Load, ParameterError
from rig.io.checks import MIN_SAMPLES
from rig.io.inputs import InputRecording, read_lab_csv

KE = 647.0          # N/m, about 66 g/mm
FS = 1000.0         # Hz


def _force(n=200):
    return 1e-3 * np.sin(np.arange(n) / 7.0)          # N, any finite signal


def test_good_arrays():
    rec = InputRecording.from_arrays(_force(), FS, [0.01, 0.05, 0.05], Load(ke=KE),
                                     name="cell 3", meta={"animal": "cat 7"})
    assert rec.source == "arrays" and rec.file == "cell 3" and rec.meta == {"animal": "cat 7"}
    assert rec.interval_s == 1.0 / FS and rec.n_samples == 200       # Hz in, s inside
    assert rec.average_steps == 1 and rec.step_s is None and rec.truth is None
    np.testing.assert_array_equal(rec.stimulus_times_s, [0.01, 0.05, 0.05])
    assert rec.force_N.dtype == np.float64 and rec.force_N.flags.c_contiguous
    # stimuli on the samples: sub-grid 1, placed exactly (10 and 50 samples in)
    layout, err = rec.layout()
    assert layout.sub == 1 and err == 0.0 and list(layout.positions) == [10, 50, 50]


def test_same_recording_as_the_same_lab_csv(tmp_path):
    """The arrays of a lab CSV give the InputRecording that the file gives."""
    n, force = 300, _force(300)
    counts = np.zeros(n, dtype=int)
    counts[[20, 90, 90]] += 1
    with open(tmp_path / "a.csv", "w") as fh:
        fh.write("time_s,force_N,stimulus\n")
        for k in range(n):
            fh.write(f"{k / FS:.9f},{float(force[k])!r},{counts[k]}\n")
    from_file = read_lab_csv(tmp_path / "a.csv", ke=KE)
    from_arrays = InputRecording.from_arrays(force, FS, np.repeat(np.arange(n) / FS, counts),
                                             Load(ke=KE))
    np.testing.assert_array_equal(from_arrays.force_N, from_file.force_N)    # repr: exact
    assert from_arrays.load == from_file.load
    # the file's interval comes from its written times (9 decimals of 1 ms: exact to
    # round-off), the arrays' from fs
    assert from_file.interval_s == pytest.approx(from_arrays.interval_s, rel=1e-12)
    np.testing.assert_allclose(from_arrays.stimulus_times_s, from_file.stimulus_times_s,
                               rtol=1e-12)


BAD = {
    "force not 1-D": ({"force_N": np.zeros((2, 100))},
                      "arrays: force_N must be a 1-D array of forces in N; got shape (2, 100)"),
    "force not numbers": ({"force_N": ["a"] * 100}, "force_N must be a 1-D array"),
    "too few samples": ({"force_N": np.zeros(MIN_SAMPLES - 1)},
                        f"force_N has {MIN_SAMPLES - 1} samples; at least {MIN_SAMPLES} are "
                        "needed"),
    "NaN force": ({"force_N": np.r_[np.zeros(70), np.nan, np.zeros(29)]},
                  "force_N has a NaN or infinite sample (index 70)"),
    "infinite force": ({"force_N": np.r_[np.inf, np.zeros(99)]},
                       "force_N has a NaN or infinite sample (index 0)"),
    "zero rate": ({"fs_hz": 0.0}, "fs_hz = 0 Hz is out of range; allowed: > 0 and finite Hz"),
    "negative rate": ({"fs_hz": -1000.0}, "fs_hz = -1000 Hz is out of range"),
    "infinite rate": ({"fs_hz": math.inf}, "fs_hz = inf Hz is out of range"),
    "NaN rate": ({"fs_hz": math.nan}, "fs_hz = nan Hz is out of range"),
    "rate not a number": ({"fs_hz": "1kHz"}, "fs_hz = '1kHz' is not a number"),
    "rate a bool": ({"fs_hz": True}, "fs_hz = True Hz is out of range"),
    "no stimuli": ({"stimulus_times_s": []}, "has no stimuli (stimulus_times_s is empty)"),
    "NaN stimulus": ({"stimulus_times_s": [0.01, math.nan]},
                     "stimulus_times_s has a NaN or infinite time (index 1)"),
    "stimuli not 1-D": ({"stimulus_times_s": [[0.01], [0.02]]},
                        "stimulus_times_s must be a 1-D array of times in s"),
    "load not a Load": ({"load": KE}, "load = 647.0 must be a rig.Load"),
    "ke = 0": ({"load": Load(ke=0.0)}, "bad load: ke = 0 N/m gives no transducer force"),
}


@pytest.mark.parametrize("label", sorted(BAD))
def test_bad_arrays_are_refused_naming_the_argument(label):
    changes, match = BAD[label]
    args = {"force_N": _force(), "fs_hz": FS, "stimulus_times_s": [0.01], "load": Load(ke=KE)}
    args.update(changes)
    with pytest.raises(ParameterError) as exc:
        InputRecording.from_arrays(**args)
    msg = str(exc.value)
    assert msg.startswith("arrays: ") and "\n" not in msg, msg      # one line, named first
    assert match in msg, msg


def test_bad_arrays_say_what_the_same_bad_file_says(tmp_path):
    """One check for files and arrays: the same refusal, the label aside."""
    force = _force(100)
    force[30] = math.nan
    with open(tmp_path / "nan.csv", "w") as fh:
        fh.write("time_s,force_N,stimulus\n")
        fh.writelines(f"{k / FS:.9f},{float(force[k])!r},{int(k == 5)}\n" for k in range(100))
    with pytest.raises(ParameterError, match=r"nan\.csv: column force_N has a NaN or infinite "
                                             r"sample \(row 31\)"):
        read_lab_csv(tmp_path / "nan.csv", ke=KE)
    with pytest.raises(ParameterError, match=r"^arrays: force_N has a NaN or infinite sample "
                                             r"\(index 30\)$"):
        InputRecording.from_arrays(force, FS, [0.005], Load(ke=KE))
    force[30] = 0.0
    with open(tmp_path / "good.csv", "w") as fh:
        fh.write("time_s,force_N,stimulus\n")
        fh.writelines(f"{k / FS:.9f},{float(force[k])!r},{int(k == 5)}\n" for k in range(100))
    zero = "bad load: ke = 0 N/m gives no transducer force"
    with pytest.raises(ParameterError, match=r"good\.csv: " + zero):
        read_lab_csv(tmp_path / "good.csv", ke=0.0)
    with pytest.raises(ParameterError, match="^arrays: " + zero):
        InputRecording.from_arrays(force, FS, [0.005], Load(ke=0.0))


@pytest.mark.slow
def test_identify_from_arrays_finds_the_muscle():
    """A notebook's path: arrays in, rig.identify, the muscle that made them out."""
    from rig import Muscle
    from rig.identify import identify, synthetic_recording
    truth = Muscle.from_paper_units(ki=380, kp=103, B=6.4, C=999, beta=13.08)   # Table 1
    recs = []
    for ke in (20.0, 66.0, math.inf):                        # g/mm: two springs, isometric
        s = synthetic_recording(truth, Load.from_paper_units(ke=ke), duration_s=16.0, seed=1,
                                noise_fraction=0.01)
        recs.append(InputRecording.from_arrays(s.force_N, 1.0 / s.interval_s,
                                               s.stimulus_times_s, s.load, name=f"ke {ke:g}"))
    d = identify(recs).to_dict()
    assert [r["file"] for r in d["per_recording"]] == ["ke 20", "ke 66", "ke inf"]
    got = {k: d["parameters"][f"{k}_{u}"]["value"] for k, u in
           (("ki", "g_per_mm"), ("kp", "g_per_mm"), ("B", "g_s_per_mm"), ("C", "g"))}
    # 1 % white noise on 16 s records at three loads: this draw lands within 0.03 % of
    # the truth; 1 % leaves room for another noise draw or a change of the fit's stopping
    for k, v in got.items():
        assert v == pytest.approx(truth.to_paper_units()[k], rel=1e-2), k
    assert d["parameters"]["beta_per_s"]["value"] == pytest.approx(13.08, rel=1e-2)


@pytest.mark.slow
def test_average_steps_places_block_means_as_the_rigs_own_conversion_does():
    """Block means read as point samples shift the delay by (W - 1) dt / 2; average_steps not."""
    import rig
    from rig.identify.api import as_input
    W, dt = 10, 1e-4                       # 1 ms samples, each the mean of 10 steps
    offset_s = (W - 1) * dt / 2            # the block's centre after its first step: 0.45 ms
    rng = np.random.default_rng(0)
    sims = [rig.simulate(rig.Condition(rig.preset("plantaris"), ld,
                                       rig.poisson_train(20.0, 16.0, seed=1), dt=dt,
                                       average_steps=W), engine="lti")
            for ld in (Load.from_paper_units(ke=66), Load.isometric())]
    # noise-free, the arrays give the layout the rig's own conversion gives its Recording
    a = InputRecording.from_arrays(sims[1].g_N, 1.0 / sims[1].sample_interval_s,
                                   sims[1].stimulus_times_s, sims[1].load, average_steps=W)
    b = as_input(sims[1])
    assert (a.average_steps, a.step_s) == (b.average_steps, b.step_s) == (W, dt)
    (la, ea), (lb, eb) = a.layout(), b.layout()
    assert (la.sub, la.offset_s, la.block_steps, ea) == (lb.sub, lb.offset_s, lb.block_steps, eb)
    np.testing.assert_array_equal(la.positions, lb.positions)
    delays = {}
    for steps in (W, 1):
        inputs = [InputRecording.from_arrays(
            s.g_N + 0.01 * np.std(s.g_N) * rng.standard_normal(s.g_N.size),
            1.0 / s.sample_interval_s, s.stimulus_times_s, s.load, name=f"r{i}",
            average_steps=steps) for i, s in enumerate(sims)]
        res = rig.identify(inputs)
        assert res.ok
        delays[steps] = [r["joint_delay_s"] for r in res.primary.diagnostics["per_recording"]]
    # 50 us is a ninth of the offset; measured: 6 and 12 us with average_steps (the lti
    # engine's step of 0.1 ms), -0.455 and -0.457 ms without
    assert all(abs(d) < 5e-5 for d in delays[W])
    assert all(abs(d + offset_s) < 5e-5 for d in delays[1])
    with pytest.raises(ParameterError, match="average_steps = 0 is out of range"):
        InputRecording.from_arrays(_force(), FS, [0.01], Load(ke=KE), average_steps=0)


def test_old_names_are_kept_as_aliases():
    """force_N and interval_s: the names before Recording's g_N and sample_interval_s."""
    from dataclasses import replace
    rec = InputRecording.from_arrays(_force(), FS, [0.01, 0.05], Load(ke=KE))
    assert rec.force_N is rec.g_N and rec.interval_s == rec.sample_interval_s == 1.0 / FS
    doubled = replace(rec, force_N=2 * rec.g_N)          # the old keyword still replaces
    np.testing.assert_array_equal(doubled.g_N, 2 * rec.g_N)
    old = InputRecording(file="x", force_N=rec.g_N, interval_s=1.0 / FS,
                         stimulus_times_s=rec.stimulus_times_s, load=rec.load)
    assert old.sample_interval_s == 1.0 / FS and old.g_N is rec.g_N and old.meta == {}

"""Inputs identify must refuse (issue 13, sections 5-6): one recording twice, a load against a
file, nothing to identify from, clocks that do not meet, broken rig files."""

import io
import json
import math
import shutil
from dataclasses import replace

import numpy as np
import pytest

from rig import Load, Muscle, ParameterError, Recording
from rig.identify import identify, synthetic_recording
from rig.io.identifiable import check_for_identify
from rig.io.inputs import InputRecording, load_inputs
from rig.model import units

MUSCLE = Muscle.from_paper_units(ki=380, kp=103, B=6.4, C=999, beta=13.08)   # Table 1
KE20 = Load.from_paper_units(ke=20)


def as_rig(rec, **meta) -> Recording:
    """A rig Recording holding an InputRecording's force and stimuli (1 step per sample)."""
    n, dt = rec.n_samples, rec.interval_s
    steps = np.round(np.asarray(rec.stimulus_times_s) / dt).astype(np.int64)
    zeros = np.zeros(n)
    return Recording(time_s=np.arange(n) * dt, g_N=np.asarray(rec.force_N, dtype=float),
                     f_N=zeros, x_m=zeros, x1_m=zeros, active_N=zeros,
                     stimulus_counts=np.bincount(steps, minlength=n)[:n],
                     stimulus_times_s=steps * dt, muscle=MUSCLE, load=rec.load,
                     meta={"dt_s": dt, "sample_interval_s": dt, "average_steps": 1,
                           "name": "test", **meta})


@pytest.fixture(scope="module")
def rec():
    return synthetic_recording(MUSCLE, KE20, duration_s=4.0, seed=1, noise_fraction=0.02)


@pytest.fixture(scope="module")
def iso():
    return synthetic_recording(MUSCLE, Load.isometric(), duration_s=4.0, seed=2,
                               noise_fraction=0.02)


def _lab_csv(path, rec, fmt="%.9g"):
    counts = np.bincount(np.round(rec.stimulus_times_s / rec.interval_s).astype(int),
                         minlength=rec.n_samples)
    path.write_text("time_s,force_N,stimulus\n" + "".join(
        f"{k * rec.interval_s:.9f},{fmt % f},{c}\n" for k, (f, c) in
        enumerate(zip(rec.force_N, counts))))
    return path


# ----------------------------------------------------------------------------- the same data twice

def test_the_same_file_twice_is_refused(tmp_path, rec, iso):
    p = as_rig(rec).save(tmp_path / "a.npz")
    q = as_rig(iso).save(tmp_path / "iso.npz")
    identify(load_inputs([p, q]))                               # each once: fine
    with pytest.raises(ParameterError, match=rf"^{p}: is given twice \(also as {p}\).*sqrt\(2\)"):
        identify(load_inputs([p, q, p]))


@pytest.mark.parametrize("second", ["copy.npz", "a.csv", "lab.csv", "inverted"])
def test_two_files_with_the_same_samples_are_refused_naming_both(tmp_path, rec, second):
    p = as_rig(rec).save(tmp_path / "a.npz")
    if second == "copy.npz":
        q = tmp_path / "copy.npz"
        shutil.copyfile(p, q)
        extra = {}
    elif second == "a.csv":
        q = as_rig(rec).save(tmp_path / "a.csv")                 # the rig's CSV, %.17g
        extra = {}
    else:                                                       # a lab's export, 9 digits
        q = _lab_csv(tmp_path / f"{second}.csv", replace(rec, force_N=-rec.force_N)
                     if second == "inverted" else rec)
        extra = {"ke": KE20.ke}
    with pytest.raises(ParameterError, match=rf"^{q}: holds the same samples as {p}: .*once"):
        identify(load_inputs([p, q], **extra))


def test_recordings_with_their_own_noise_are_not_duplicates(rec):
    other = synthetic_recording(MUSCLE, KE20, duration_s=4.0, seed=9, noise_fraction=0.02)
    check_for_identify([rec, other])             # same muscle, load and length; other noise


# ----------------------------------------------------------------------------- loads

@pytest.mark.parametrize("fmt", ["npz", "csv", "nwb"])
def test_a_load_that_contradicts_a_rig_file_is_refused_for_every_format(tmp_path, rec, fmt):
    if fmt == "nwb":
        pytest.importorskip("pynwb")
    p = as_rig(rec).save(tmp_path / f"r.{fmt}")
    (tmp_path / "m.toml").write_text(f'[[recording]]\nfile = "r.{fmt}"\nke = "66"\n')
    with pytest.raises(ParameterError, match=rf"^{p}: is a rig recording with its own load "
                                             r"\(ke = 20 g/mm \(196\.133 N/m\) in its meta\); "
                                             r"ke = 66 g/mm .* from .*m\.toml: \[\[recording\]\] "
                                             r"1 contradicts it"):
        load_inputs([tmp_path / "m.toml"])
    with pytest.raises(ParameterError, match=r"own load.*ke = 66 g/mm .* from --ke"):
        load_inputs([p], ke=units.stiffness_to_si(66))
    with pytest.raises(ParameterError, match=r"own load \(M = 0 g .* M = 300 g .* from --M"):
        load_inputs([p], M=0.3)                     # --M alone is no longer dropped
    (tmp_path / "same.toml").write_text(f'[[recording]]\nfile = "r.{fmt}"\nke = "196.133N/m"\n')
    assert load_inputs([tmp_path / "same.toml"])[0].load == KE20      # agreeing: fine


def test_an_option_that_contradicts_a_manifest_table_is_refused(tmp_path, rec):
    _lab_csv(tmp_path / "a.csv", rec)
    (tmp_path / "m.toml").write_text('[[recording]]\nfile = "a.csv"\nke = 20\n')
    with pytest.raises(ParameterError, match=r"m\.toml: \[\[recording\]\] 1 \(.*a\.csv\): ke = 20 "
                                             r"g/mm .* in the table conflicts with --ke: ke = 66 "
                                             r"g/mm"):
        load_inputs([tmp_path / "m.toml"], ke=units.stiffness_to_si(66))
    with pytest.raises(ParameterError, match=r"M = 0 g .* in the table \(a table with ke has 0 "
                                             r"unless it says otherwise\) conflicts with --M: "
                                             r"M = 300 g"):
        load_inputs([tmp_path / "m.toml"], M=0.3)
    assert load_inputs([tmp_path / "m.toml"], ke=KE20.ke)[0].load == KE20       # agreeing
    # a table without ke takes the option's, and its own M
    (tmp_path / "n.toml").write_text('[[recording]]\nfile = "a.csv"\nM = 300\n')
    got = load_inputs([tmp_path / "n.toml"], ke=KE20.ke)[0].load
    assert got.ke == KE20.ke and got.M == pytest.approx(0.3)


# ----------------------------------------------------------------------------- nothing to identify

@pytest.mark.parametrize("change, match", [
    (lambda f: 0.0 * f, "the force is 0 N at every sample"),
    (lambda f: 0.0 * f + 0.25, r"the force is constant \(0\.25 N at every sample"),
    (lambda f: 1e300 * f, r"the force has a peak of [0-9.]+e\+3\d\d N .*allowed: 1e-30 to 1e\+30 N"),
    (lambda f: 1e-300 * f, r"the force has a peak of [0-9.]+e-3\d\d N .*allowed: 1e-30 to 1e\+30 N"),
])
def test_a_force_with_nothing_to_identify_is_refused(rec, iso, change, match):
    bad = InputRecording.from_arrays(change(rec.force_N), 1.0 / rec.interval_s,
                                     rec.stimulus_times_s, rec.load, name="bad")
    with pytest.raises(ParameterError, match="^bad: " + match):
        identify([bad, iso])


def test_a_single_stimulus_is_refused_naming_a_random_train(tmp_path):
    """rig twitch's recording (one stimulus at t = 0) ended in a LinAlgError."""
    from rig.engines import simulate_one
    from rig.workflows.experiments import twitch_condition
    p = simulate_one(twitch_condition(MUSCLE, KE20, duration_s=0.5)).save(tmp_path / "tw.npz")
    with pytest.raises(ParameterError, match=rf"^{p}: has 1 stimulus in its 0\.5 s record; "
                                             r"identify fits the response to a random train "
                                             r"\(at least 5 stimuli"):
        identify(load_inputs([p]))


def test_an_implausible_stimulus_rate_is_refused(rec):
    n = rec.n_samples
    slow = InputRecording.from_arrays(rec.force_N, 1.0 / rec.interval_s,
                                      0.1 + np.arange(5) * 0.5,
                                      rec.load, name="x")
    check_for_identify([slow])                                  # 5 in 4 s: 1.25/s, fine
    long = InputRecording.from_arrays(np.resize(rec.force_N, 40 * n), 1.0 / rec.interval_s,
                                      np.arange(5) * 1e-3, rec.load, name="long")
    with pytest.raises(ParameterError, match=r"^long: has a mean stimulus rate of 0\.0312 "
                                             r"stimuli/s .*milliseconds"):
        check_for_identify([long])                              # 5 in 160 s
    many = InputRecording.from_arrays(rec.force_N, 1.0 / rec.interval_s,
                                      np.repeat(np.arange(n) * rec.interval_s, 2), rec.load,
                                      name="many")
    with pytest.raises(ParameterError, match=r"^many: has a mean stimulus rate of 2e\+03 .*"
                                             r"a nerve cannot follow"):
        check_for_identify([many])                              # 2 per 1 ms sample


def test_arrays_at_a_rate_read_as_kilohertz_are_refused(rec):
    with pytest.raises(ParameterError, match=r"^arrays: fs_hz = 1\.0 Hz gives a sample "
                                             r"interval of 1 s .*milliseconds"):
        InputRecording.from_arrays(rec.force_N, 1.0, [0.5], rec.load)


def test_complex_arrays_are_refused(rec):
    with pytest.raises(ParameterError, match=r"^arrays: force_N must be real forces in N; got "
                                             r"complex values"):
        InputRecording.from_arrays(rec.force_N + 1j, 1000.0, [0.5], rec.load)


# ----------------------------------------------------------------------------- rig files

def _rewrite_npz(src, dst, change):
    with np.load(src) as z:
        d = {k: z[k] for k in z.files}
    change(d)
    buf = io.BytesIO()
    np.savez(buf, **d)
    dst.write_bytes(buf.getvalue())
    return dst


def _shift_times(by_s):
    def change(d):
        meta = json.loads(str(d["meta"]))
        meta["stimulus_times_s"] = [t + by_s for t in meta["stimulus_times_s"]]
        d["meta"] = np.array(json.dumps(meta))
    return change


def test_rig_stimulus_times_shifted_against_the_counts_are_refused(tmp_path, rec):
    p = as_rig(rec).save(tmp_path / "r.npz")
    Recording.load(p)
    # a whole number of samples: the count total still agrees (all that was checked)
    q = _rewrite_npz(p, tmp_path / "shift.npz", _shift_times(-0.005))
    with pytest.raises(ParameterError, match=r"shift\.npz.*stimulus_times_s disagree with "
                                             r"stimulus_counts at row \d+ .*shifted"):
        Recording.load(q)
    q = _rewrite_npz(p, tmp_path / "half.npz", _shift_times(0.4e-3))     # off the step grid
    with pytest.raises(ParameterError, match=r"half\.npz.*is not on the simulation's step grid"):
        Recording.load(q)
    q = _rewrite_npz(p, tmp_path / "out.npz", _shift_times(100.0))
    with pytest.raises(ParameterError, match=r"out\.npz.*lies outside the record"):
        load_inputs([q])


def test_a_complex_rig_force_is_refused(tmp_path, rec):
    p = as_rig(rec).save(tmp_path / "r.npz")
    q = _rewrite_npz(p, tmp_path / "c.npz",
                     lambda d: d.__setitem__("g_N", d["g_N"] + 1e-3j))
    with pytest.raises(ParameterError, match=r"c\.npz.*column g_N holds complex values"):
        Recording.load(q)


# ----------------------------------------------------------------------------- NWB

def _nwb(path, force, interval, events, *, start=0.0):
    import datetime
    import warnings

    import pynwb
    from pynwb.event import EventsTable, TimestampVectorData
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nwb = pynwb.NWBFile(session_description="lab", identifier=path.name,
                            session_start_time=datetime.datetime(2020, 1, 1,
                                                                 tzinfo=datetime.timezone.utc))
        nwb.add_acquisition(pynwb.TimeSeries(name="force", data=force, unit="N",
                                             rate=1.0 / interval, starting_time=start))
        nwb.add_acquisition(EventsTable(name="stim", description="stimuli", columns=[
            TimestampVectorData(name="timestamp", description="s",
                                data=np.asarray(events, dtype=float))]))
        with pynwb.NWBHDF5IO(str(path), "w") as fh:
            fh.write(nwb)
    return path


@pytest.mark.parametrize("what, match", [
    ("two channels", r"force series 'force' has shape \(4000, 2\); expected one channel"),
    ("events in ms", r"stimulus events 'stim' do not overlap the force series 'force' .* "
                     r"event times in ms"),
    ("another clock", r"stimulus events 'stim' do not overlap"),
    ("a rate in kHz", r"force series 'force' gives a sample interval of 1 s .*milliseconds"),
])
def test_nwb_inputs_that_do_not_fit_together_are_refused(tmp_path, rec, what, match):
    pytest.importorskip("pynwb")
    force, interval, ev, start = rec.force_N, rec.interval_s, rec.stimulus_times_s + 2.0, 2.0
    if what == "two channels":
        force = np.column_stack([force, force])
    elif what == "events in ms":
        ev = ev * 1000.0
    elif what == "another clock":
        ev = ev + 3600.0
    else:
        interval = 1.0
    p = _nwb(tmp_path / "x.nwb", force, interval, ev, start=start)
    with pytest.raises(ParameterError, match=rf"^{p}: " + match):
        load_inputs([p], ke=KE20.ke)
    if what == "events in ms":
        good = _nwb(tmp_path / "good.nwb", rec.force_N, rec.interval_s,
                    rec.stimulus_times_s + 2.0, start=2.0)
        assert math.isclose(load_inputs([good], ke=KE20.ke)[0].stimulus_times_s[0],
                            rec.stimulus_times_s[0], abs_tol=1e-12)

"""The edges issue 21's hostile audit found at identify's door and in its inputs (section 4).

Each case is refused before any work with a ParameterError (a ValueError) or a TypeError
whose one line names the Python argument, its value and what is allowed; none reaches a
traceback from inside the fit.
"""


import math

import numpy as np
import pytest

from rig import Load
from rig.analysis.api import fit_eq8
from rig.errors import ParameterError
from rig.identify import identify
from rig.identify.adequacy.linearity import check_realisations
from rig.identify.api import check_options
from rig.identify.fixed import check_fix
from rig.io.input_recording import InputRecording
from rig.io.inputs import load_inputs, read_lab_csv

ISO = Load(ke=math.inf)



# --------------------------------------------------------------------------- booleans

@pytest.mark.parametrize("value", ["no", "False", 0, 1, None, 0.0])
def test_allow_misfit_is_a_boolean(value):
    """allow_misfit="no" was truthy and answered a misfit with ok=True."""
    with pytest.raises(ParameterError, match=r"allow_misfit = .* allowed: True or False"):
        identify([], allow_misfit=value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_allow_misfit_takes_true_and_false(value):
    check_options(allow_misfit=value)


def test_nthread_is_not_a_boolean():
    """True is an int to Python, not a thread count."""
    with pytest.raises(ParameterError, match=r"nthread = True"):
        check_options(nthread=True)


# --------------------------------------------------------------------------- the door

def test_fit_eq8_names_its_response():
    with pytest.raises(ParameterError, match=r"response = None .* allowed: a rig "
                                             r"FrequencyResponse"):
        fit_eq8(None)


@pytest.mark.parametrize("inputs, found", [
    (None, r"inputs = None is of type NoneType"),
    (3, r"inputs = 3 is of type int"),
    ("a.csv", r"inputs = 'a.csv' is a path; read files with rig.identify.load_inputs"),
])
def test_identify_names_inputs_that_are_no_recordings(inputs, found):
    with pytest.raises(ParameterError, match=found) as err:
        identify(inputs)
    assert err.value.arguments == ("inputs",)


def test_fix_takes_the_command_lines_name_value_form():
    """fix="beta=13.05" is --fix beta=13.05: values as strings, in the paper's units."""
    assert check_fix("beta=13.05") == {"beta": 13.05}          # 1/s in both unit systems
    # ki 380 g/mm = 380 * 9.80665 N/m (g weight per mm), exactly as --fix ki=380
    assert check_fix(" beta=13.05, ki=380 ") == check_fix({"beta": "13.05", "ki": "380"})
    assert check_fix(" beta=13.05, ki=380 ")["ki"] == pytest.approx(380 * 9.80665, rel=1e-15)
    assert check_options(fix="kp=0") == {"kp": 0.0}


@pytest.mark.parametrize("fix, found", [
    ("beta", r"fix = 'beta': 'beta' is not NAME=VALUE"),
    ("beta=", r"'beta=' is not NAME=VALUE"),
    ("beta=1, beta=2", r"beta is held twice"),
    ("alpha=3", r"'alpha' is not a muscle parameter"),
    ([("beta", 13.05)], r"fix = \[\('beta', 13.05\)\] is of type list; allowed: a dict"),
    (13.05, r"fix = 13.05 is of type float"),
])
def test_a_bad_fix_is_named(fix, found):
    with pytest.raises(ParameterError, match=found):
        check_options(fix=fix)


@pytest.mark.parametrize("kw, found", [
    ({"f_max_hz": "x"}, r"f_max_hz = 'x' is not a number"),
    ({"f_max_hz": -5.0}, r"f_max_hz = -5 Hz is out of range"),
    ({"f_max_hz": True}, r"f_max_hz = True is not a number"),
    ({"progress": 3}, r"progress = 3 is not callable"),
])
def test_other_arguments_are_checked_at_the_door(kw, found):
    with pytest.raises(ParameterError, match=found) as err:
        identify([], **kw)
    assert err.value.arguments == tuple(kw)


FORCE = np.zeros(4000)          # 4 s at 1 kHz, N


@pytest.mark.parametrize("args, kw, found, named", [
    ((1000.0, FORCE, [0.5], ISO), {}, r"fs_hz is of type ndarray, not one number; allowed: a "
     r"rate > 0 Hz \(the arguments are from_arrays\(force_N, fs_hz", "fs_hz"),
    ((FORCE, 1000.0, ISO, [0.5]), {}, r"load = \[0.5\] must be a rig.Load .*\(the arguments "
     r"are from_arrays", "load"),
    ((FORCE, 1000.0, [0.5], ISO), {"name": None}, r"name = None must be a string", "name"),
    ((FORCE, 1000.0, [0.5], ISO), {"meta": [1]}, r"meta = \[1\] is of type list; allowed: None "
     r"or a dict", "meta"),
    ((None, 1000.0, [0.5], ISO), {}, r"force_N must be a 1-D array of forces in N; got one "
     r"NoneType \(None\)", None),
    ((FORCE, 1000.0, 0.5, ISO), {}, r"stimulus_times_s must be a 1-D array of times in s; "
     r"got one float \(0.5\)", None),
])
def test_from_arrays_names_a_misplaced_or_mistyped_argument(args, kw, found, named):
    with pytest.raises(ParameterError, match=found) as err:
        InputRecording.from_arrays(*args, **kw)
    if named is not None:
        assert err.value.arguments == (named,)


# --------------------------------------------------------------------------- realisations

def lab_realisation(train_seed, noise_seed, *, realisation, extra=0, fs=1000.0,
                    period_s=2.0, periods=2, name=None):
    """One file of a lab's periodic experiment, as arrays: a two-rate low-pass (13 and 34
    1/s, G0 0.3 N*s/impulse, impulse invariance) driven by a 20/s Bernoulli train repeated
    periods + 1 times, 1 % noise; ``extra`` samples of the train's next period after it."""
    from scipy import signal
    n = int(period_s * fs)
    once = (np.random.default_rng(train_seed).random(n) < 20.0 / fs).astype(float)
    counts = np.tile(once, periods + 2)[:(periods + 1) * n + extra]
    p1, p2 = np.exp(-13.0 / fs), np.exp(-34.0 / fs)
    y = signal.lfilter([0.0, 0.3 * 13.0 * 34.0 / 21.0 * (p1 - p2)],
                       [1.0, -(p1 + p2), p1 * p2], counts)
    y = y + 0.01 * np.std(y) * np.random.default_rng(noise_seed).standard_normal(y.size)
    times = np.repeat(np.arange(counts.size), counts.astype(int)) / fs
    return InputRecording.from_arrays(y, fs, times, Load.from_paper_units(ke=66),
                                      name=name or f"r{realisation}.csv", period_s=period_s,
                                      periods=periods, realisation=realisation)


def test_two_files_with_one_realisation_label_are_refused_naming_both():
    recs = [lab_realisation(1, 11, realisation=1, name="a.csv"),
            lab_realisation(2, 12, realisation=2, name="b.csv"),
            lab_realisation(3, 13, realisation=1, name="c.csv")]
    with pytest.raises(ParameterError, match=r"c.csv: realisation = 1 is also a.csv's") as err:
        identify(recs)
    assert err.value.arguments == ("realisation",)


def test_one_train_played_twice_under_two_labels_is_refused_naming_both():
    """Independent noise, so the samples differ (check_for_identify passes); one train."""
    recs = [lab_realisation(1, 11, realisation=1, name="a.csv"),
            lab_realisation(1, 12, realisation=2, name="b.csv")]
    with pytest.raises(ParameterError, match=r"b.csv: has the same stimulus samples as a.csv"):
        identify(recs)


def test_distinct_realisations_pass_the_check():
    check_realisations([lab_realisation(k, 10 + k, realisation=k) for k in (1, 2, 3)])


def test_a_file_longer_than_its_periods_is_taken_with_a_note():
    exact = lab_realisation(1, 11, realisation=1)
    assert exact.warnings == ()
    longer = lab_realisation(1, 11, realisation=1, extra=500)
    assert longer.warnings == (
        "r1.csv: has 6500 samples, 500 (0.5 s) after one transient period and 2 periods of "
        "2 s: the nonlinear-distortion meter leaves them out, the fits use them; check "
        "period_s and periods",)


def test_rig_identify_refuses_a_repeated_realisation_label_with_exit_2(tmp_path, capsys):
    from rig.cli import main
    tables = []
    for k, label in ((1, 1), (2, 1)):
        rec = lab_realisation(k, 10 + k, realisation=label)
        counts = np.bincount(np.round(rec.stimulus_times_s * 1000.0).astype(int),
                             minlength=rec.n_samples)
        (tmp_path / f"r{k}.csv").write_text("time_s,force_N,stimulus\n" + "".join(
            f"{i / 1000.0:.4f},{f:.9f},{c}\n" for i, (f, c) in enumerate(zip(rec.g_N, counts))))
        tables.append(f'[[recording]]\nfile = "r{k}.csv"\nke = 66\nperiod_s = 2\nperiods = 2\n'
                      f"realisation = {label}\n")
    (tmp_path / "lab.toml").write_text("\n".join(tables))
    assert main(["identify", str(tmp_path / "lab.toml"), "--quiet"]) == 2
    # the readers' notes on counted stimuli first, then the one line of the refusal
    err = [ln for ln in capsys.readouterr().err.strip().splitlines()
           if not ln.startswith("warning: ")]
    assert len(err) == 1 and "r2.csv: realisation = 1 is also " in err[0], err
    assert err[0].endswith("r1.csv's: each realisation of an experiment is one file with a "
                           "label of its own (1, 2, ...)")


# --------------------------------------------------------------------------- lab CSV text

def lab_text(n=5000, *, drop=None, repeat=None, comment=""):
    """A lab CSV's text at 1 kHz: row k + 1 is sample k at k ms; a stimulus every 50 ms."""
    ks = [k for k in range(n) if k != drop]
    if repeat is not None:
        ks.insert(ks.index(repeat), repeat)
    return comment + "time_s,force_N,stimulus\n" + "".join(
        f"{k / 1000:.9f},{np.sin(k / 7):.6f},{int(k % 50 == 3)}\n" for k in ks)


def test_a_latin1_comment_is_named_with_its_line(tmp_path):
    p = tmp_path / "uv.csv"
    p.write_bytes(lab_text(comment="# lab rig 2\n# force in \u00b5V\n").encode("latin-1"))
    with pytest.raises(ParameterError, match=r"uv\.csv: is not UTF-8 at line 2 \(byte 0xb5, "
                                             r"'\u00b5' in Latin-1: a file saved as Latin-1"):
        read_lab_csv(p, ke=100.0)


def test_utf16_with_its_mark_is_read_as_utf8_is(tmp_path):
    text = lab_text(comment="# force in \u00b5V\n")
    (tmp_path / "a.csv").write_text(text, encoding="utf-8")
    (tmp_path / "b.csv").write_text(text, encoding="utf-16")    # Python writes the mark
    a, b = (read_lab_csv(tmp_path / n, ke=100.0) for n in ("a.csv", "b.csv"))
    np.testing.assert_array_equal(a.g_N, b.g_N)
    np.testing.assert_array_equal(a.stimulus_times_s, b.stimulus_times_s)


def test_utf16_without_its_mark_is_named(tmp_path):
    p = tmp_path / "le.csv"
    p.write_bytes(lab_text().encode("utf-16-le"))
    with pytest.raises(ParameterError, match=r"le\.csv: holds NUL bytes \(line 1\): UTF-16 "
                                             r"without a byte-order mark"):
        read_lab_csv(p, ke=100.0)


def test_a_latin1_manifest_is_named_with_its_line(tmp_path):
    p = tmp_path / "m.toml"
    p.write_bytes('# \u00b5V\n[[recording]]\nfile = "a.csv"\n'.encode("latin-1"))
    with pytest.raises(ParameterError, match=r"m\.toml: is not UTF-8 at line 1 \(byte 0xb5"):
        load_inputs([p], ke=100.0)


@pytest.mark.parametrize("kw, found", [
    # sample 3000 twice: row 3002 repeats row 3001's time
    ({"repeat": 3000}, r"row 3002 is at 3\.000000000 s, 0 s after row 3001 where the other "
                       r"rows are 0\.001 s apart \(a repeated or dropped row"),
    # sample 2999 (row 3000) dropped: row 3000 then holds 3 s, 2 ms after row 2999
    ({"drop": 2999}, r"row 3000 is at 3\.000000000 s, 0\.002 s after row 2999 where the "
                     r"other rows are 0\.001 s apart"),
])
def test_a_repeated_or_dropped_row_is_named_where_time_breaks(tmp_path, kw, found):
    """The grid through the first and last rows tilts, and its first row off was row 2."""
    p = tmp_path / "t.csv"
    p.write_text(lab_text(**kw))
    with pytest.raises(ParameterError, match=r"t\.csv: time_s is not uniformly sampled: "
                                             + found):
        read_lab_csv(p, ke=100.0)


# --------------------------------------------------------------------------- block means

def _averaged_recording():
    """A rig response (lti engine, dt 2e-5 s, 50 steps a sample: 1 kHz) with 5 % noise."""
    import rig
    from rig.workflows.experiments import add_noise
    cond = rig.Condition(rig.preset("plantaris"), Load.from_paper_units(ke=20),
                         rig.poisson_train(20.0, 8.0, seed=3), dt=2e-5, average_steps=50)
    return add_noise(rig.simulate(cond, engine="lti"), 0.05, 7)


def test_a_rig_recording_as_npz_lab_csv_or_arrays_is_one_input(tmp_path):
    """The block mean's convention is one: the NPZ's, a lab CSV's with average_steps in its
    manifest, and from_arrays(average_steps=) give one layout and one fitted delay; read as
    point samples the delay is half a block early."""
    from rig.identify.prepare import analyse
    rec = _averaged_recording()
    W, dt = 50, 2e-5
    rec.save(tmp_path / "r.npz")
    n = rec.g_N.size
    times = [repr(float(t)) for t in rec.stimulus_times_s]
    (tmp_path / "r.csv").write_text("time_s,force_N,stimulus_time_s\n" + "".join(
        f"{float(t)!r},{float(g)!r},{times[k] if k < len(times) else ''}\n"
        for k, (t, g) in enumerate(zip(rec.time_s, rec.g_N))))
    table = f'[[recording]]\nfile = "r.csv"\nke = "{rec.load.ke!r}N/m"\n'
    (tmp_path / "m.toml").write_text(table + "average_steps = 50\n")
    (tmp_path / "point.toml").write_text(table)
    npz, = load_inputs([tmp_path / "r.npz"])
    csv, = load_inputs([tmp_path / "m.toml"])
    point, = load_inputs([tmp_path / "point.toml"])
    arrays = InputRecording.from_arrays(rec.g_N, 1.0 / rec.sample_interval_s,
                                        rec.stimulus_times_s, rec.load, average_steps=W)
    assert npz.n_samples == csv.n_samples == arrays.n_samples == n
    ref, _ = npz.layout()
    for other in (csv, arrays):
        lay, _ = other.layout()
        assert (lay.sub, lay.block_steps) == (ref.sub, ref.block_steps) == (W, W)
        np.testing.assert_array_equal(lay.positions, ref.positions)
        # the CSV's interval is its decimal times' (t[-1] / (n - 1)), exact to round-off
        assert lay.offset_s == pytest.approx(ref.offset_s, rel=1e-12)
        assert ref.offset_s == pytest.approx((W - 1) * dt / 2, rel=1e-12)   # the block's centre
    delays = [analyse(0, r, ("freq",), "auto", 100.0, 0).fits["freq"].delay.value
              for r in (npz, csv, arrays, point)]
    # one fit of one input three ways: equal to the fit's round-off (its stopping tolerance)
    assert delays[1] == pytest.approx(delays[0], abs=1e-9)
    assert delays[2] == pytest.approx(delays[0], abs=1e-9)
    # point samples stand (W - 1) dt / 2 = 0.49 ms before their block's centre; the fit's
    # delay moves by that, to within its noise (5 %: well under 0.05 ms on 8 s)
    assert delays[3] - delays[0] == pytest.approx(-(W - 1) * dt / 2, abs=5e-5)


def test_average_steps_in_a_manifest_is_checked(tmp_path):
    rec = _averaged_recording()
    rec.save(tmp_path / "r.npz")
    (tmp_path / "m.toml").write_text('[[recording]]\nfile = "r.npz"\naverage_steps = 10\n')
    with pytest.raises(ParameterError, match=r"average_steps = 10, but .*r\.npz is a rig "
                                             r"recording with its own average_steps = 50"):
        load_inputs([tmp_path / "m.toml"])
    (tmp_path / "same.toml").write_text('[[recording]]\nfile = "r.npz"\naverage_steps = 50\n')
    assert load_inputs([tmp_path / "same.toml"])[0].average_steps == 50
    (tmp_path / "bad.toml").write_text('[[recording]]\nfile = "r.npz"\naverage_steps = 2.5\n')
    with pytest.raises(ParameterError, match=r"average_steps = 2.5 must be a whole number"):
        load_inputs([tmp_path / "bad.toml"])


def test_a_negative_delay_of_point_samples_asks_whether_they_are_block_means():
    from types import SimpleNamespace

    from rig.identify.adequacy.checks import _delay_messages
    arrays = InputRecording.from_arrays(np.sin(np.arange(4000) / 7.0), 1000.0, [0.5], ISO)
    msgs = _delay_messages([SimpleNamespace(rec=arrays)], [(-5e-4, (-6e-4, -4e-4))])
    assert msgs == ["arrays: the fitted delay is negative (-0.5 ms): the response comes "
                    "before its stimulus (the stimulus clock lags the force's, or the model "
                    "does not fit; or each sample is a block mean: give average_steps (a "
                    "manifest key, or from_arrays(average_steps=)))"]
    averaged = InputRecording.from_arrays(np.sin(np.arange(4000) / 7.0), 1000.0, [0.5], ISO,
                                          average_steps=50)
    msgs = _delay_messages([SimpleNamespace(rec=averaged)], [(-5e-4, (-6e-4, -4e-4))])
    assert "block mean" not in msgs[0]

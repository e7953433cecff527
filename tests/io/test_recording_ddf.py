"""Rig recordings saved and loaded as DMC .ddf trials (issue 23, the writer side).

Golden values come from the programs as run (the arguments typed here) and
the format's stated rules, not from the writer:

* DMC puts an event programmed at t on sample round(t * fs) + 1; the rig puts
  a stimulus at t on its nearest sample round(t * fs). So the file, which
  leads with one copy of the rig's sample 0, has the rig's sample k as its
  sample k + 1, and every programmed event on the rig's own stimulus;
* a work loop of t0, f, A, cycles, a train of ``pulses`` at ``rate`` from
  ``phase`` % of each cycle is, in the lab's actions, Stimulus-Train (offset
  t0 + phase/100/f, rate, pulses, train rate f), Sine Wave (f, A mm, cycles)
  at t0, the all-zero train, Stop;
* the columns come back within the 6 printed decimals: 0.5e-6 V x the
  channel's scale (units/V), x 1e-3 to SI.

The program's reading is rig.protocols.ddf_program (independent of the
writer, which may not import it): its pulses must be the recording's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rig
from rig.errors import ParameterError
from rig.io import ddf_write
from rig.io.ddf import read_ddf, write_ddf
from rig.io.ddf_format import CHANNELS, SineWave, Stop, Tetanus, Train, Twitch
from rig.io.recording import COLUMNS, Recording
from rig.protocols import force_frequency, impedance, isotonic, isovelocity, tetanus, workloop
from rig.protocols.ddf_program import program_events, sine_command, stimulus_channel

PLANTARIS = rig.preset("plantaris")
#: The DMC's printed volts: 6 decimals, so each value is within half of 1e-6 V.
HALF_LSB_V = 0.5e-6
#: Each channel's column and its units' factor to SI (mm, mN -> m, N).
CHANNEL_OF = {"x_m": "AI0", "g_N": "AI1", "f_N": "AI3", "x1_m": "AI4", "active_N": "AI5"}
#: A short work loop: 2 cycles of a 0.5 mm sine at 28 Hz from t0 = 10 ms, 3 pulses at 300 Hz
#: from 10 % of each cycle.
WL = dict(cycle_frequency_hz=28.0, amplitude_m=5e-4, cycles=2, phase_pct=10.0,
          stim_rate_hz=300.0, pulses=3, t0_s=0.01)


def _nearest(x: float) -> int:
    """Round half up, by hand (the rule's nearest sample)."""
    return int(math.floor(x + 0.5))


def _lever(name: str, res) -> dict:
    from rig.cli.protocol import _recordings
    return _recordings(name, res, PLANTARIS, "ddf")


def _round_trip(rec: Recording, path):
    """Save, read back both ways, and hold every column to its printed precision."""
    rec.save(path)
    dd = read_ddf(path)
    back = Recording.load(path)
    for col, ch in CHANNEL_OF.items():
        cal = dd.calibration[CHANNELS.index(ch)]
        bound = HALF_LSB_V * cal.scale * 1e-3
        # 1e-9 relative: the volts' own float rounding on top of the printed half digit
        err = np.max(np.abs(getattr(back, col) - getattr(rec, col)))
        assert err <= bound * (1 + 1e-9) + 1e-18, (col, err, bound)
        peak_v = np.max(np.abs(dd.volts[:, CHANNELS.index(ch)]))
        assert peak_v <= 10.0 + 1e-6                 # +-10 V, within the printed digit
        if np.max(np.abs(getattr(rec, col))) >= 1e-5:   # >= 0.01 mm or mN: above the 1e-3 floor
            assert peak_v >= 4.0, (col, peak_v)     # the 1-2-5 ladder: the peak reads 4 to 10 V
    # the time axis: k * interval (1e-12 s: the product's rounding, far below a sample)
    np.testing.assert_allclose(back.time_s, rec.time_s, rtol=0, atol=1e-12)
    assert np.array_equal(back.stimulus_counts, rec.stimulus_counts)
    assert np.array_equal(back.stimulus_times_s, rec.stimulus_times_s)
    assert back.meta == {"format_version": 1, **rec.meta}
    assert back.muscle == rec.muscle and back.load == rec.load
    return dd, back


def _program_matches(rec: Recording, dd) -> None:
    """The protocol array's pulses (rig.protocols.ddf_program) are the recording's, one sample on."""
    ev = program_events(dd.protocol, dd.sample_frequency_hz)
    assert np.array_equal(np.unique(ev.pulse_sample), np.flatnonzero(rec.stimulus_counts) + 1)
    assert np.array_equal(stimulus_channel(ev, dd.n_samples), dd.stimulus)
    assert ev.stop_sample == dd.n_samples == rec.time_s.size + 1
    assert dd.stimulus[0] == 0


# --------------------------------------------------------------------------- the model's runs

def test_a_twitch_round_trips_as_a_stimulus_twitch(tmp_path):
    cond = rig.Condition(PLANTARIS, rig.Load(ke=647.2), rig.single_stimulus(0.1, at_s=0.005))
    rec = rig.simulate(cond, engine="lti")
    dd, _ = _round_trip(rec, tmp_path / "t.ddf")
    fs = 50_000.0                                   # 1/dt at the default dt, 2e-5 s
    assert dd.sample_frequency_hz == fs
    assert [type(a) for a in dd.protocol] == [Twitch, Stop]
    tw = dd.protocol[0]
    assert tw.delay_s == pytest.approx(0.005, abs=1e-12)      # 1e-12 s: 10 printed digits
    assert tw.width_s == pytest.approx(1 / fs, rel=1e-9)      # one sample: the rig's impulse
    assert np.flatnonzero(dd.stimulus).tolist() == [_nearest(0.005 * fs) + 1]   # sample 251
    _program_matches(rec, dd)


def test_a_poisson_response_keeps_its_train_in_the_stim_column(tmp_path):
    # 200/s in 1 ms samples (average_steps 50): some samples hold two stimuli
    cond = rig.Condition(PLANTARIS, rig.Load(ke=647.2), rig.poisson_train(200.0, 0.5, seed=4),
                         average_steps=50)
    rec = rig.simulate(cond, engine="lti")
    assert np.any(rec.stimulus_counts > 1)
    dd, back = _round_trip(rec, tmp_path / "p.ddf")
    assert [type(a) for a in dd.protocol] == [Stop]           # no train action
    lines = dd.comments.splitlines()
    assert any("in the Stim column only" in ln for ln in lines)
    assert any("more than one stimulus" in ln for ln in lines)
    assert np.array_equal(dd.stimulus[1:], (rec.stimulus_counts > 0).astype(int))
    assert dd.stimulus.max() == 1                             # 0/1: the count is lost in the file
    assert back.stimulus_counts.max() > 1                     # and restored from rig-meta


def test_a_work_loop_is_train_sine_zero_train_stop_with_the_run_s_numbers(tmp_path):
    res = workloop(PLANTARIS, **WL)
    rec = res.recording
    dd, _ = _round_trip(rec, tmp_path / "w.ddf")
    fs, f, t0 = 50_000.0, 28.0, 0.01
    train, sine, zero, stop = dd.protocol
    assert isinstance(train, Train) and isinstance(sine, SineWave) and isinstance(stop, Stop)
    # 1e-9 relative: the parameters are printed to 10 digits
    assert train.offset_s == pytest.approx(t0 + 0.10 / f, rel=1e-9)
    assert (train.pulse_rate_hz, train.pulses, train.train_rate_hz) == (300.0, 3, 28.0)
    assert (sine.wait_s, sine.frequency_hz, sine.cycles) == (0.01, 28.0, 2)
    assert sine.amplitude == pytest.approx(5e-4, rel=1e-9)
    assert (zero.offset_s, zero.pulse_rate_hz, zero.pulses, zero.train_rate_hz) == (0, 0, 0, 0)
    assert sine.port == "Length Out" and train.port == zero.port == "Stimulator"
    # each pulse by hand: cycle n from t0 + (n-1)/f, pulse j at 10 % + j/300, one sample on
    want = [_nearest((t0 + n / f + 0.1 / f + j / 300) * fs) + 1 for n in range(2) for j in range(3)]
    assert np.flatnonzero(dd.stimulus).tolist() == want
    _program_matches(rec, dd)
    # the commanded length is the sine the program describes, over the sine's samples
    ev = program_events(dd.protocol, fs)
    (_, s0, s1), = ev.sines
    assert s0 == _nearest(t0 * fs) + 1
    cmd = sine_command(ev, dd.n_samples, fs)
    bound = HALF_LSB_V * dd.calibration[CHANNELS.index("AO0")].scale * 1e-3
    # the printed digit, and the 10-digit amplitude's 5e-10 relative
    np.testing.assert_allclose(dd.commanded_length_m[s0:s1 + 1], cmd[s0:s1 + 1], rtol=0,
                               atol=bound * (1 + 1e-9) + 5e-10 * 5e-4)


def test_a_passive_work_loop_is_the_sine_alone(tmp_path):
    res = workloop(PLANTARIS, cycle_frequency_hz=28.0, amplitude_m=5e-4, cycles=1)
    dd, _ = _round_trip(res.recording, tmp_path / "w0.ddf")
    assert [type(a) for a in dd.protocol] == [SineWave, Stop]
    assert not dd.stimulus.any()


def test_a_tetanus_is_a_stimulus_tetanus_with_the_lab_s_pulse_count(tmp_path):
    # the lab's 275 Hz for 0.081 s: floor(22.275) = 22 pulses from the 10 ms baseline
    res = tetanus(PLANTARIS, rate_hz=275.0, train_duration_s=0.081, tail_s=0.05)
    for name, rec in (("lib", res.recording), ("cli", _lever("tetanus", res)["protocol.ddf"])):
        dd, _ = _round_trip(rec, tmp_path / f"{name}.ddf")
        tet, stop = dd.protocol
        assert isinstance(tet, Tetanus) and isinstance(stop, Stop)
        assert tet.delay_s == pytest.approx(0.01, abs=1e-12)    # 1e-12 s: 10 printed digits
        assert tet.rate_hz == 275.0
        assert math.floor(tet.rate_hz * tet.duration_s + 1e-9) == 22
        fs = 50_000.0                                   # 1/dt at the default dt, 2e-5 s
        want = [_nearest((0.01 + k / 275) * fs) + 1 for k in range(22)]
        assert np.flatnonzero(dd.stimulus).tolist() == want
        assert any("isometric" in ln for ln in dd.comments.splitlines())
        _program_matches(rec, dd)
    assert tet.duration_s == 0.081                              # the run's T, as typed (CLI)


def test_force_frequency_writes_one_tetanus_per_rate(tmp_path):
    res = force_frequency(PLANTARIS, rates_hz=[40.0, 100.0], train_duration_s=0.05, tail_s=0.02)
    recs = _lever("force-frequency", res)
    assert sorted(recs) == ["protocol-100Hz.ddf", "protocol-40Hz.ddf"]
    for file, rec in recs.items():
        dd, _ = _round_trip(rec, tmp_path / file)
        rate = float(file.split("-")[1][:-6])
        assert dd.protocol[0].rate_hz == rate
        assert np.count_nonzero(dd.stimulus) == math.floor(rate * 0.05 + 1e-9)   # 2 and 5
        _program_matches(rec, dd)


def test_isovelocity_ramps_carry_their_command_on_ao0(tmp_path):
    res = isovelocity(PLANTARIS, velocities_m_per_s=[-0.01, 0.01], rate_hz=100.0,
                      train_duration_s=0.1)
    recs = _lever("isovelocity", res)
    assert sorted(recs) == ["protocol-ramp1.ddf", "protocol-ramp2.ddf"]
    for file, rec in recs.items():
        dd, _ = _round_trip(rec, tmp_path / file)
        assert isinstance(dd.protocol[0], Tetanus) and dd.protocol[0].rate_hz == 100.0
        bound = HALF_LSB_V * dd.calibration[CHANNELS.index("AO0")].scale * 1e-3
        # 1e-9 relative: float rounding of the volts
        np.testing.assert_allclose(dd.commanded_length_m[1:], rec.x_m, rtol=0,
                                   atol=bound * (1 + 1e-9))
        assert any("length program is on AO0" in ln for ln in dd.comments.splitlines())
        _program_matches(rec, dd)


def test_an_isotonic_release_says_where_the_force_clamp_starts(tmp_path):
    res = isotonic(PLANTARIS, fractions=[0.5], release_time_s=0.05, rate_hz=100.0,
                   train_duration_s=0.1)
    (file, rec), = _lever("isotonic", res).items()
    dd, _ = _round_trip(rec, tmp_path / file)
    r = _nearest(0.05 / 2e-5)                                  # the release step, 2500
    assert any("force clamp at" in ln and f"from file sample {r + 1} on" in ln
               for ln in dd.comments.splitlines())
    assert dd.commanded_length_m is None and dd.commanded_force_N is None   # no units: unused
    # the record ends 12 ms after the release (the velocity window + 1 ms): its 7 pulses, cut
    assert isinstance(dd.protocol[0], Tetanus)
    _program_matches(rec, dd)


def test_an_impedance_run_with_a_poisson_train_has_no_train_action(tmp_path):
    res = impedance(PLANTARIS, rms_m=1e-4, duration_s=0.2, period_s=0.1, rate_hz=50.0)
    (file, rec), = _lever("impedance", res).items()
    dd, _ = _round_trip(rec, tmp_path / file)
    assert [type(a) for a in dd.protocol] == [Stop]
    assert np.array_equal(dd.stimulus[1:], (rec.stimulus_counts > 0).astype(int))


# --------------------------------------------------------------------------- layout and refusals

def test_the_layout_line_for_line(tmp_path):
    res = workloop(PLANTARIS, **WL)
    p = res.recording.save(tmp_path / "w.ddf")
    lines = p.read_text(encoding="utf-8").split("\n")
    assert lines[:6] == ["DMCv5.3 Data File", "Sample Frequency (Hz): 50000",
                         "Reference Area: NaN sq. mm", "Reference Force: NaN mN",
                         "Reference Length: NaN mm", "Calibration Data:"]
    assert lines[6] == "Channel\tAI0\tAI1\tAI2\tAI3\tAI4\tAI5\tAI6\tAI7\tAO0\tAO1"
    assert lines[7] == "Units\tmm\tmN\tTTL\tmN\tmm\tmN\t\t\tmm\t"
    for row, label in zip(lines[8:11], ("Scale (units/V)", "Offset (volts)", "TADs")):
        cells = row.split("\t")
        assert cells[0] == label and len(cells) == 11
        assert all(len(c.split(".")[1]) == 6 for c in cells[1:])      # %.6f
    assert lines[9] == "Offset (volts)" + "\t0.000000" * 10
    assert lines[11] == "Test Comments:"
    pa = lines.index("Protocol Array:")
    assert lines[pa - 1] == "" and lines[pa + 1] == ""
    assert lines[pa - 2].startswith("rig-meta: {")
    assert all(ln.startswith("rig: ") for ln in lines[12:pa - 2])
    actions = lines[pa + 2:pa + 6]
    assert [a.split("\t")[1] for a in actions] == ["Stimulus-Train", "Sine Wave",
                                                    "Stimulus-Train", "Stop"]
    assert all(a.endswith("\t") and len(a.split("\t")) == 5 for a in actions)
    assert actions[1] == "0.010000\tSine Wave\tLength Out\t28,0.5,2\t"
    assert actions[2] == "0.000000\tStimulus-Train\tStimulator\t0,0,0,0,0\t"
    assert lines[pa + 6:pa + 10] == ["", "", "Test Data in Volts:", ""]
    assert lines[pa + 10] == "Sample\t" + "\t".join(CHANNELS) + "\tStim"
    rows = lines[pa + 11:]
    assert rows[-1] == ""                                  # the file ends with a newline
    rows = rows[:-1]
    assert len(rows) == res.recording.time_s.size + 1
    for k in (0, 1, len(rows) - 1):
        cells = rows[k].split("\t")
        assert len(cells) == 12 and cells[0] == str(k) and cells[-1] in ("0", "1")
        assert all(len(c.split(".")[1]) == 6 for c in cells[1:-1])


def test_a_lab_s_file_is_refused_with_where_to_go(tmp_path):
    p = write_ddf(tmp_path / "lab.ddf", sample_frequency_hz=10_000.0, length_m=np.zeros(11),
                  force_N=np.zeros(11), stimulus=np.zeros(11, int), comments="soleus, 25 C")
    with pytest.raises(ParameterError) as e:
        Recording.load(p)
    msg = str(e.value)
    assert "lab.ddf" in msg and "rig-meta" in msg
    assert "rig.io.ddf.read_ddf" in msg and "rig analyze" in msg


def test_an_edited_stim_column_is_refused(tmp_path):
    rec = workloop(PLANTARIS, **WL).recording
    p = rec.save(tmp_path / "w.ddf")
    text = p.read_text(encoding="utf-8")
    head, _, table = text.partition("Sample\tAI0")
    rows = table.split("\n")
    k = 1 + int(np.flatnonzero(rec.stimulus_counts)[0]) + 1          # a pulse's row
    rows[k] = rows[k][:-1] + "0"
    p.write_text(head + "Sample\tAI0" + "\n".join(rows), encoding="utf-8")
    with pytest.raises(ParameterError, match=r"w\.ddf.*Stim column at sample"):
        Recording.load(p)


def test_a_program_the_printed_digits_would_move_is_refused(tmp_path):
    # t0 = 10.0096 ms is sample 500.48 at 50 kHz (the sine on 501); printed as 0.010010 s it
    # would be 500.5, on 502: the writer refuses rather than describe another program
    rec = workloop(PLANTARIS, cycle_frequency_hz=28.0, amplitude_m=5e-4, cycles=1,
                   t0_s=0.0100096).recording
    with pytest.raises(ParameterError, match="SineWave.*another sample"):
        rec.save(tmp_path / "w.ddf")
    assert not (tmp_path / "w.ddf").exists()


def test_every_column_has_a_channel():
    assert set(CHANNEL_OF) | {"time_s", "stimulus_counts"} == set(COLUMNS)


# --------------------------------------------------------------------------- all or nothing

def _arrays(n=5):
    return dict(sample_frequency_hz=1000.0, length_m=np.zeros(n), force_N=np.zeros(n),
                stimulus=np.zeros(n, int))


def test_a_failed_write_leaves_no_file_and_an_old_one_as_it_was(tmp_path, monkeypatch):
    target = tmp_path / "x.ddf"
    target.write_text("old")
    monkeypatch.setattr(ddf_write, "_CHUNK", 2)                 # several chunks
    calls = []
    real = np.column_stack

    def fails_on_the_second_chunk(arrays):
        calls.append(1)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(arrays)

    monkeypatch.setattr(ddf_write.np, "column_stack", fails_on_the_second_chunk)
    with pytest.raises(OSError):
        write_ddf(target, **_arrays())
    monkeypatch.undo()
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.ddf"]      # no temporary left
    with pytest.raises(ParameterError):
        write_ddf(tmp_path / "y.ddf", **{**_arrays(), "stimulus": np.full(5, 2)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.ddf"]
    write_ddf(target, **_arrays())
    assert read_ddf(target).n_samples == 5


def test_write_ddf_refuses_an_extra_channel_that_is_taken_or_an_output():
    for ch in ("AI0", "AI1", "AI2", "AO0", "AI9"):
        with pytest.raises(ParameterError, match=rf"channels has '{ch}'"):
            write_ddf("never.ddf", **_arrays(), channels={ch: np.zeros(5)})


def test_a_given_protocol_replaces_the_one_read_from_the_meta(tmp_path):
    # a replayed lab program: the caller's actions as given (the meta would give a sine), the
    # Stop added to fit the samples
    from rig.io.recording_ddf import write_recording_ddf
    rec = workloop(PLANTARIS, cycle_frequency_hz=28.0, amplitude_m=5e-4, cycles=1).recording
    p = write_recording_ddf(tmp_path / "r.ddf", meta=rec.full_meta(), columns=rec.columns(),
                            protocol=(Twitch(0.0, 0.005, 2e-4),))
    dd = read_ddf(p)
    assert [type(a) for a in dd.protocol] == [Twitch, Stop]
    assert dd.protocol[0].delay_s == 0.005
    assert dd.n_samples == rec.time_s.size + 1


def test_no_comment_line_holds_protocol_for_workloopr_s_search(tmp_path):
    # workloopR's reader takes the first line after the comments that holds "Protocol" as the
    # protocol array's title: a name with the word must not move it, and must come back
    from dataclasses import replace
    rec = workloop(PLANTARIS, **WL).recording
    rec = replace(rec, meta={**rec.meta, "name": "Protocol 7"})
    p = rec.save(tmp_path / "w.ddf")
    lines = p.read_text(encoding="utf-8").split("\n")
    first = next(i for i, ln in enumerate(lines) if "Protocol" in ln)
    assert lines[first] == "Protocol Array:" and lines[first - 1] == ""
    assert Recording.load(p).meta["name"] == "Protocol 7"


def test_a_lagging_lever_does_not_write_the_seen_length_as_its_command(tmp_path):
    """With a lever bandwidth x_m is the length the muscle saw, not the command: AO0 (the
    command's channel) stays unused and a comment says where the command is."""
    import rig
    from rig.io.ddf import read_ddf
    from rig.protocols import workloop
    res = workloop(rig.preset("plantaris"), cycle_frequency_hz=28.0, amplitude_m=1e-3,
                   cycles=2, lever_bandwidth_hz=500.0)
    d = read_ddf(res.recording.save(tmp_path / "lag.ddf"))
    assert d.commanded_length_m is None
    assert any("500 Hz servo" in line for line in d.comments.splitlines())
    ideal = workloop(rig.preset("plantaris"), cycle_frequency_hz=28.0, amplitude_m=1e-3,
                     cycles=2)
    assert read_ddf(ideal.recording.save(tmp_path / "ideal.ddf")).commanded_length_m is not None

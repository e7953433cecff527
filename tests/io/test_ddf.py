"""The Aurora DMC .ddf reader and writer (issue 23), on files the tests write by hand.

Golden facts are the issue's (from the public DMC files): the work-loop program
(a train at 0, a sine at 0.010 s of 6 cycles at 28 Hz, an all-zero train at
0.224 s, Stop 0.1 s later) has 3244 samples at 10 kHz; the tetanus programmed at
0.1 s has its first pulse on sample 1001; 275 Hz for 0.081 s gives 22 pulses.
Other expected samples are worked out here from the stated rules (an event at
t lands on round(t * fs) + 1), not taken from the code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig.errors import ParameterError
from rig.io.ddf import read_ddf, write_ddf
from rig.io.ddf_format import SineWave, Stop, Tetanus, Train, Twitch
from rig.protocols.ddf_program import program_events, sine_command, stimulus_channel

FS = 10_000.0
CHANNELS = ["AI0", "AI1", "AI2", "AI3", "AI4", "AI5", "AI6", "AI7", "AO0", "AO1"]
WORKLOOP = ["0.000000\tStimulus-Train\tStimulator\t.012, 300, 0.2, 4, 28\t",
            "0.010000\tSine Wave\tLength Out\t28,3.15,6\t",
            "0.000000\tStimulus-Train\tStimulator\t0,0,0,0,0\t",
            "0.100000\tStop\t\t\t"]
TETANUS = ["0.000000\tStimulus-Tetanus\tStimulator\t.1,275,.2, .081\t", "0.750000\tStop\t\t\t"]
TWITCH = ["0.000000\tStimulus-Twitch\tStimulator\t.1,.2\t", "0.400000\tStop\t\t\t"]


def _nearest(x: float) -> int:
    """Round half up, by hand (the rule's 'nearest sample')."""
    return int(math.floor(x + 0.5))


def _head(protocol, *, units="mm\tmN\tTTL\t\t\t\t\t\tmm\tmN", offsets=None, comments=("", "")):
    offs = offsets or ["0.000000"] * 10
    return ["DMCv5.3 Data File", "Sample Frequency (Hz): 10000", "Reference Area: NaN sq. mm",
            "Reference Force: NaN mN", "Reference Length: NaN mm", "Calibration Data:",
            "Channel\t" + "\t".join(CHANNELS), "Units\t" + units,
            "Scale (units/V)\t1.000000\t500.000000\t0.200000" + "\t0.000000" * 5
            + "\t1.000000\t500.000000",
            "Offset (volts)\t" + "\t".join(offs), "TADs" + "\t0.000000" * 10,
            "Test Comments:", *comments, "Protocol Array:", "", *protocol, "", "",
            "Test Data in Volts:", "", "Sample\t" + "\t".join(CHANNELS) + "\tStim"]


def _rows(n, stim=None, ao0=None, ai1=None):
    stim = np.zeros(n, int) if stim is None else stim
    ao0 = np.zeros(n) if ao0 is None else ao0
    ai1 = np.full(n, 0.6) if ai1 is None else ai1
    return [f"{k}\t{ao0[k] + 0.5:.6f}\t{ai1[k]:.6f}\t{4.0 * stim[k]:.6f}" + "\t0.000000" * 5
            + f"\t{ao0[k]:.6f}\t0.000000\t{stim[k]}" for k in range(n)]


def _workloop_stim(n):
    """Pulse starts by hand: train m at 0.012 + m/28 s while before the zero train's 0.224 s."""
    end = 0.010 + 6 / 28                          # the sine holds the list 6 cycles
    starts = [_nearest((0.012 + m / 28 + j / 300) * FS) + 1
              for m in range(10) for j in range(4) if 0.012 + m / 28 + j / 300 < end]
    s = np.zeros(n, int)
    for k in starts:
        s[k:k + 2] = 1                            # 0.2 ms at 10 kHz: 2 samples
    return starts, s


def _write(tmp_path, lines, name="t.ddf", end="\n"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + end, encoding="utf-8")
    return p


@pytest.fixture
def workloop(tmp_path):
    n = 3244                                      # the count for this program at 10 kHz
    starts, stim = _workloop_stim(n)
    k = np.arange(n)
    on = (k >= 101) & (k <= 101 + _nearest(6 / 28 * FS))
    ao0 = np.where(on, 3.15 * np.sin(2 * np.pi * 28 * (k - 101) / FS), 0.0)
    return _write(tmp_path, _head(WORKLOOP) + _rows(n, stim, ao0)), starts, stim, ao0


def test_workloop_program_and_events(workloop):
    p, starts, stim, ao0 = workloop
    r = read_ddf(p)
    assert r.n_samples == 3244 and r.sample_frequency_hz == FS
    train, sine, zero, stop = r.protocol
    assert train == Train(0.0, 0.012, 300.0, 0.2e-3, 4, 28.0)
    assert sine == SineWave(0.010, 28.0, 3.15e-3, 6.0)        # amplitude in m
    assert zero == Train(0.0, 0.0, 0.0, 0.0, 0, 0.0) and stop == Stop(0.1)
    assert [a.line for a in r.protocol] == [17, 18, 19, 20]
    e = program_events(r.protocol, r.sample_frequency_hz)
    assert e.action_start_s == pytest.approx([0.0, 0.010, 0.010 + 6 / 28, 0.110 + 6 / 28],
                                             abs=1e-12)  # float sums of the waits
    assert e.sines[0][1] == 101                    # the sine start
    assert e.pulse_sample[0] == 121 and e.pulse_sample[1] == 154       # 120 + 1; round(153.3) + 1
    assert (e.pulse_sample[0] - e.sines[0][1]) / FS == pytest.approx(0.002)   # 2 ms after L0
    assert list(e.pulse_sample) == starts and len(starts) == 24        # 6 trains of 4
    assert e.stop_sample == 3244
    assert np.array_equal(stimulus_channel(e, r.n_samples), stim)
    cmd = sine_command(e, r.n_samples, FS)
    # the file's AO0 is the same sine printed to 1e-6 mm
    assert np.abs(cmd - ao0 * 1e-3).max() <= 0.5e-9 + 1e-15
    # lengthening first; the sampled peak is within one sample's phase (1e-3) of A
    assert cmd[102] > 0 and cmd.max() == pytest.approx(3.15e-3, rel=1e-3)


def test_channels_in_si_with_offset_and_time(tmp_path):
    offs = ["0.000000", "0.010000"] + ["0.000000"] * 8
    p = _write(tmp_path, _head(TWITCH, offsets=offs, comments=("first line", "second", ""))
               + _rows(4001))
    r = read_ddf(p)
    assert r.time_s[1] == 1 / FS and r.time_s[-1] == 4000 / FS     # k / fs, from 0
    assert r.force_N[0] == pytest.approx((0.6 + 0.01) * 500 * 1e-3, rel=1e-12)   # (V + offset) * scale
    assert r.length_m[0] == pytest.approx(0.5e-3, rel=1e-12)
    assert r.comments == "first line\nsecond"
    assert r.calibration[1].offset_V == 0.01 and r.calibration[2].units == "TTL"
    assert math.isnan(r.reference_area_m2)
    assert r.protocol == (Twitch(0.0, 0.1, 0.2e-3), Stop(0.4))
    e = program_events(r.protocol, FS)
    assert list(e.pulse_sample) == [1001] and list(e.pulse_width_samples) == [2]


def test_tetanus_pulses(tmp_path):
    r = read_ddf(_write(tmp_path, _head(TETANUS) + _rows(7501)))   # round(0.75 * fs) + 1 samples
    assert r.protocol[0] == Tetanus(0.0, 0.1, 275.0, 0.2e-3, 0.081)
    e = program_events(r.protocol, FS)
    want = [_nearest((0.1 + k / 275) * FS) + 1 for k in range(22)]   # floor(22.275) = 22
    assert list(e.pulse_sample) == want and want[0] == 1001


def test_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    n = 3244
    length = 1e-3 * rng.uniform(-3, 3, n)
    force = 1e-3 * rng.uniform(0, 900, n)
    _, stim = _workloop_stim(n)
    program = (Train(0.0, 0.012, 300.0, 0.2e-3, 4, 28.0), SineWave(0.010, 28.0, 3.15e-3, 6.0),
               Train(0.0, 0.0, 0.0, 0.0, 0, 0.0), Stop(0.1))
    p = write_ddf(tmp_path / "w.ddf", sample_frequency_hz=FS, length_m=length, force_N=force,
                  stimulus=stim, commanded_length_m=length, protocol=program,
                  comments="rig trial\nseed 3")
    r = read_ddf(p)
    # 6 printed decimals of volts: 0.5e-6 V * 1 mm/V and * 500 mN/V, plus float round-off
    assert np.abs(r.length_m - length).max() <= 0.5e-9 * (1 + 1e-6)
    assert np.abs(r.force_N - force).max() <= 0.25e-6 * (1 + 1e-6)
    assert np.abs(r.commanded_length_m - length).max() <= 0.5e-9 * (1 + 1e-6)
    assert np.array_equal(r.stimulus, stim) and r.protocol == program
    assert r.comments == "rig trial\nseed 3"
    lines = p.read_text().split("\n")
    want = _head(["0.000000\tStimulus-Train\tStimulator\t0.012,300,0.2,4,28\t",
                  "0.010000\tSine Wave\tLength Out\t28,3.15,6\t",
                  "0.000000\tStimulus-Train\tStimulator\t0,0,0,0,0\t", "0.100000\tStop\t\t\t"],
                 comments=("rig trial", "seed 3", ""))
    assert lines[:len(want)] == want                # DMC's layout, line for line


def test_writer_adds_the_stop(tmp_path):
    n = 2000
    p = write_ddf(tmp_path / "s.ddf", sample_frequency_hz=FS, length_m=np.zeros(n),
                  force_N=np.zeros(n), stimulus=np.zeros(n, int),
                  protocol=(Twitch(0.0, 0.1, 0.2e-3),))
    r = read_ddf(p)
    assert r.n_samples == n and r.protocol[-1] == Stop(0.1999)     # (n - 1) / fs


@pytest.mark.parametrize("kwargs, arg", [
    (dict(stimulus=np.full(10, 2)), "stimulus"),
    (dict(force_N=np.zeros(9)), "force_N"),
    (dict(protocol=(Stop(0.5),)), "protocol"),
    (dict(force_N=np.full(10, np.nan)), "force_N"),
])
def test_writer_refuses(tmp_path, kwargs, arg):
    base = dict(sample_frequency_hz=FS, length_m=np.zeros(10), force_N=np.zeros(10),
                stimulus=np.zeros(10, int))
    with pytest.raises(ParameterError) as exc:
        write_ddf(tmp_path / "x.ddf", **{**base, **kwargs})
    assert arg in exc.value.arguments


def _broken(kind):
    """(file lines, line the message must name, words it must hold) of each broken file."""
    head, rows = _head(TWITCH), _rows(4001)
    h = len(head)                                   # rows[k] is line h + 1 + k
    if kind == "units":
        return _head(TWITCH, units="cm\tmN\tTTL\t\t\t\t\t\tmm\tmN") + rows, 8, "'cm'"
    if kind == "non-numeric":
        rows[5] = rows[5].replace("0.600000", "0.6x", 1)
        return head + rows, h + 6, "'0.6x'"
    if kind == "missing section":
        return [ln for ln in head if ln != "Protocol Array:"] + rows, 12, "'Protocol Array:'"
    if kind == "width":
        rows[7] = rows[7].rsplit("\t", 1)[0]
        return head + rows, h + 8, "12 tab-separated"
    if kind == "skip":
        rows = rows[:3] + rows[4:] + [rows[-1].replace("4000", "4001", 1)]
        return head + rows, h + 4, "sample 4 where sample 3"
    if kind == "truncated rows":
        return head + rows[:2500], h + 2500, "truncated"
    if kind == "truncated mid-row":
        return head + rows[:2499] + [rows[2499][:9]], h + 2500, "12 tab-separated"
    if kind == "no data":
        return head[:-3], 15, "'Test Data in Volts:'"
    if kind == "not dmc":
        return ["time,force"] + head[1:] + rows, 1, "DMC"
    if kind == "stim":
        rows[9] = rows[9][:-1] + "3"
        return head + rows, h + 10, "Stim is 3"
    if kind == "parameters":
        return _head(["0.000000\tStimulus-Twitch\tStimulator\t.1\t", TWITCH[1]]) + rows, 17, \
            "takes 2"
    if kind == "header":
        return head[:-1] + ["Sample\tAI0\tAI1"] + rows, h, "expected the header"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["units", "non-numeric", "missing section", "width", "skip",
                                  "truncated rows", "truncated mid-row", "no data", "not dmc",
                                  "stim", "parameters", "header"])
def test_broken_files_name_file_and_line(tmp_path, kind):
    lines, line, words = _broken(kind)
    p = _write(tmp_path, lines, name="bad.ddf")
    with pytest.raises(ParameterError) as exc:
        read_ddf(p)
    msg = str(exc.value)
    assert msg.startswith(str(p)) and words in msg, msg
    assert f"line {line}:" in msg or f"after line {line} " in msg, msg


def test_latin1_file_is_refused(tmp_path):
    p = tmp_path / "l.ddf"
    p.write_bytes(("\n".join(_head(TWITCH, comments=("5 \u00b5m", ""))) + "\n").encode("latin-1"))
    with pytest.raises(ParameterError, match="line 13"):
        read_ddf(p)


def test_crlf_and_byte_order_mark_read_the_same(tmp_path):
    lines = _head(TWITCH) + _rows(4001)
    plain = read_ddf(_write(tmp_path, lines, name="a.ddf"))
    p = tmp_path / "b.ddf"
    p.write_bytes(b"\xef\xbb\xbf" + ("\r\n".join(lines) + "\r\n").encode())
    other = read_ddf(p)
    assert np.array_equal(plain.volts, other.volts) and plain.protocol == other.protocol


def test_bad_byte_or_blank_line_in_the_table_names_its_line(tmp_path):
    head, rows = _head(TWITCH), _rows(4001)
    p = tmp_path / "c.ddf"
    rows[40] = rows[40].replace("0.600000", "0.6\u00b5", 1)
    p.write_bytes(("\n".join(head + rows) + "\n").encode("latin-1"))
    with pytest.raises(ParameterError, match=f"line {len(head) + 41} "):
        read_ddf(p)
    rows = _rows(4001)
    with pytest.raises(ParameterError, match=f"line {len(head) + 11}: a blank line"):
        read_ddf(_write(tmp_path, head + rows[:10] + [""] + rows[10:], name="d.ddf"))

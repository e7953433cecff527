"""A lab's .ddf program replayed on the virtual muscle (issue 23), on files written here.

Golden values, none from the replay's own output:

* where the pulses land: the issue's rule, an event at t on sample
  round(t fs) + 1 (the twitch programmed at 0.1 s at 10 kHz on sample 1001,
  a sine at 0.010 s starting on sample 101), pulses at the nearest sample of
  each k/rate, floor(rate x duration) of them; worked out here by hand;
* the force: the closed forms of Eq. (1) with x imposed
  (rig.theory.lever.force_impulses for a twitch or a tetanus at L0, force_sine
  for a sine, start transient included), on the file's samples k/fs, within
  the lever's stated bound alpha_iso dt/2 of the peak (docs/lever.md, Eq. 11);
* a passive sine's steady work per cycle: -pi A^2 Im Hx(i 2 pi f)
  (rig.theory.lever.passive_cycle_work, the paper's algebra).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rig
from rig.errors import ParameterError
from rig.io.ddf import read_ddf, write_ddf
from rig.io.ddf_format import OtherAction, SineWave, Stop, Tetanus, Train, Twitch
from rig.model.nonlinearity import Nonlinearity
from rig.protocols.ddf_program import program_events, sine_command, stimulus_channel
from rig.protocols.replay import replay, rising_edges
from rig.theory.closed_form import alpha_isometric
from rig.theory.lever import force_impulses, force_sine, passive_cycle_work, trace_cycle_works

FS = 10_000.0
PLANTARIS = rig.preset("plantaris")
TABLE1 = rig.preset("table1")


def _nearest(x: float) -> int:
    """Round half up, by hand (the rule's 'nearest sample')."""
    return int(math.floor(x + 0.5))


def _stim(n: int, edges, width: int) -> np.ndarray:
    s = np.zeros(n, dtype=int)
    for e in edges:
        s[e:e + width] = 1
    return s


def _lab_file(path, protocol, n, stim, length=None):
    """A lab-like trial: a resting force of 0.3 N plus a bump, L0 read as 0.5 mm."""
    t = np.arange(n) / FS
    force = 0.3 + 0.05 * np.exp(-((t - 0.2) / 0.01) ** 2)
    x = 5e-4 + (np.zeros(n) if length is None else length)
    return write_ddf(path, sample_frequency_hz=FS, length_m=x, force_N=force, stimulus=stim,
                     commanded_length_m=None if length is None else length, protocol=protocol)


def step_bound(muscle, dt):
    """alpha_iso*dt/2 (Eq. 11): the lever's force error of the peak, docs/lever.md."""
    return alpha_isometric(muscle) * dt / 2.0


#: Twitch: programmed at 0.1 s, 0.2 ms wide, Stop 0.4 s later: 4001 samples.
TWITCH = (Twitch(0.0, 0.1, 2e-4), Stop(0.4))
TWITCH_EDGES = [_nearest(0.1 * FS) + 1]                                     # [1001]
#: The lab's tetanus: 275 Hz for 0.081 s from 0.1 s (22 pulses), Stop 0.75 s later.
TETANUS = (Tetanus(0.0, 0.1, 275.0, 2e-4, 0.081), Stop(0.75))
TETANUS_EDGES = [_nearest((0.1 + k / 275.0) * FS) + 1 for k in range(22)]


@pytest.fixture()
def twitch_file(tmp_path):
    n = 4001
    return _lab_file(tmp_path / "twitch.ddf", TWITCH, n, _stim(n, TWITCH_EDGES, 2))


@pytest.fixture()
def tetanus_file(tmp_path):
    n = 7501
    return _lab_file(tmp_path / "tetanus.ddf", TETANUS, n, _stim(n, TETANUS_EDGES, 2))


def _workloop_file(path, amplitude_m=1e-3, pulses=4):
    """workloop.ddf's program: trains from 0.012 s, a 6-cycle 28 Hz sine from 0.010 s."""
    protocol = (Train(0.0, 0.012, 300.0, 2e-4, pulses, 28.0),
                SineWave(0.010, 28.0, amplitude_m, 6.0), Train(0.0, 0.0, 0.0, 0.0, 0, 0.0),
                Stop(0.1))
    ev = program_events(protocol, FS)
    n = ev.stop_sample
    return _lab_file(path, protocol, n, stimulus_channel(ev, n),
                     length=sine_command(ev, n, FS))


def test_a_twitch_lands_on_its_sample_and_is_eq7_there(twitch_file, tmp_path):
    res = replay(twitch_file, PLANTARIS)
    assert res.time_s.size == 4001 and res.dt == pytest.approx(2e-5, rel=1e-12)
    assert np.flatnonzero(res.stimulus_counts).tolist() == TWITCH_EDGES
    assert rising_edges(read_ddf(res.to_ddf(tmp_path / "replay.ddf")).stimulus).tolist() \
        == rising_edges(read_ddf(twitch_file).stimulus).tolist() == TWITCH_EDGES
    assert np.all(res.length_m == 0.0)                    # no sine: held at L0
    exact = force_impulses(PLANTARIS, [TWITCH_EDGES[0] / FS], np.arange(4001) / FS)
    err = np.max(np.abs(res.force_N - exact)) / np.max(exact)
    assert err <= step_bound(PLANTARIS, res.dt)          # the lever's stated bound


def test_a_tetanus_lands_on_the_files_stim_edges_and_is_the_closed_form(tetanus_file, tmp_path):
    res = replay(tetanus_file, TABLE1)
    assert np.flatnonzero(res.stimulus_counts).tolist() == TETANUS_EDGES
    assert TETANUS_EDGES[0] == 1001 and len(TETANUS_EDGES) == 22        # the numbers
    back = read_ddf(res.to_ddf(tmp_path / "replay.ddf"))
    assert rising_edges(back.stimulus).tolist() == TETANUS_EDGES
    assert res.stimulus_matches_file
    exact = force_impulses(TABLE1, np.array(TETANUS_EDGES) / FS, res.time_s)
    err = np.max(np.abs(res.force_N - exact)) / np.max(exact)
    assert err <= step_bound(TABLE1, res.dt)             # the lever's stated bound


@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_a_work_loop_program_is_force_sine_with_its_pulses(muscle, tmp_path):
    path = _workloop_file(tmp_path / "wl.ddf", amplitude_m=2e-4)
    res = replay(path, muscle)
    # the trains: offset 0.012 s + m/28 + j/300, each one sample after its nearest
    edges = sorted(_nearest((0.012 + m / 28.0 + j / 300.0) * FS) + 1
                   for m in range(7) for j in range(4) if 0.012 + m / 28.0 + j / 300.0 < 0.224)
    assert np.flatnonzero(res.stimulus_counts).tolist() == edges
    assert rising_edges(read_ddf(res.to_ddf(tmp_path / "r.ddf")).stimulus).tolist() == edges
    assert res.stimulus_matches_file
    s0 = _nearest(0.010 * FS) + 1                                             # sample 101
    s1 = s0 + _nearest(6 / 28.0 * FS)
    k = np.arange(s1 + 1)
    exact = force_sine(muscle, 2e-4, 28.0, k / FS, t0=s0 / FS,
                       stimulus_times_s=np.array(edges) / FS)
    err = np.max(np.abs(res.force_N[:s1 + 1] - exact)) / np.max(np.abs(exact))
    assert err <= step_bound(muscle, res.dt)             # the lever's stated bound
    assert np.all(res.length_m[s1 + 1:] == 0.0)          # whole cycles: back at L0, held


def test_a_passive_sine_works_as_minus_pi_a2_im_hx(tmp_path):
    A, f = 1e-3, 28.0
    res = replay(_workloop_file(tmp_path / "p.ddf", amplitude_m=A, pulses=0), PLANTARIS)
    s0 = _nearest(0.010 * FS) + 1
    works = trace_cycle_works(res.time_s, res.length_m, res.force_N, f, t0=s0 / FS)
    assert works.size == 8                 # 6 of the sine, then 2 cycles' time held at L0
    exact = passive_cycle_work(PLANTARIS, A, f)
    # force error <= alpha dt/2 of the peak over a path of 4A a cycle (docs/lever.md), plus
    # the start transient left in cycle 6 (e^(-alpha 5/f) of its size, ~1e-6) and the
    # trapezoids on 357 samples a cycle ((w h)^2/12 ~ 3e-5 of |W|)
    bound = 4 * A * step_bound(PLANTARIS, res.dt) * np.max(np.abs(res.force_N)) \
        + 1e-4 * abs(exact)
    assert abs(works[5] - exact) <= bound
    assert works[5] < 0                                   # a passive muscle absorbs work
    assert abs(works[7]) <= 1e-9 * abs(exact)             # held at L0: the relaxation does none


def test_the_replay_writes_the_same_protocol_array_and_its_run(twitch_file, tmp_path):
    res = replay(twitch_file, PLANTARIS)
    back = read_ddf(res.to_ddf(tmp_path / "replay.ddf"))
    lab = read_ddf(twitch_file)
    assert back.protocol == lab.protocol
    assert back.n_samples == lab.n_samples
    # 6 printed decimals of volts at 500 mN/V: 0.25 uN; at 1 mm/V: 0.5 nm
    assert np.max(np.abs(back.force_N - res.force_N)) <= 0.25e-6 * (1 + 1e-9)
    assert np.max(np.abs(back.length_m - res.length_m)) <= 0.5e-9 * (1 + 1e-9)
    assert "replay" in back.comments and "twitch.ddf" in back.comments


def test_to_dict_and_plot(twitch_file):
    res = replay(twitch_file, PLANTARIS)
    d = res.to_dict()
    assert d["protocol"] == "replay" and d["source"] == str(twitch_file)
    assert d["pulse_samples"] == TWITCH_EDGES and d["stimulus_matches_file"] is True
    assert [a["line"] for a in d["program"]] == [17, 18]          # the file's own lines
    # 0.3 N before the first pulse (the bump at 0.2 s is e^-100 of itself there); 0.6 V printed
    assert d["lab"]["resting_force_mN"] == pytest.approx(300.0, abs=1e-9)
    assert d["model"]["peak_force_mN"] == pytest.approx(1e3 * np.max(res.force_N))
    axes = res.plot()
    assert len(axes) == 2 and len(axes[0].lines) >= 2 and len(axes[1].lines) == 2
    import matplotlib.pyplot as plt
    plt.close(axes[0].figure)


def _no_run(monkeypatch):
    def fail(*a, **k):
        raise AssertionError("the run started before the refusal")
    monkeypatch.setattr("rig.protocols.replay.run_lever", fail)


@pytest.mark.parametrize("protocol, words", [
    ((OtherAction(0.0, "Stimulus-Strange", "Stimulator", ("1", "2")), Stop(0.4)),
     ["line 17", "Stimulus-Strange", "cannot run"]),
    ((SineWave(0.01, 28.0, 1e-3, 2.0, port="Force Out"), Stop(0.3)),
     ["line 17", "Sine Wave", "Force Out", "Length Out"]),
    ((SineWave(0.01, 28.0, 1e-3, 2.5), Stop(0.3)), ["line 17", "2.5 cycles", "whole"]),
    ((Twitch(0.0, 0.1, 2e-4), Train(0.0, 0.15, 8000.0, 2e-4, 3, 0.0), Stop(0.3)),
     ["line 18", "Stimulus-Train", "before the one"]),
    ((Twitch(0.0, 0.5, 2e-4), Stop(0.3)), ["line 17", "past the file's 3001 samples"]),
    ((Train(0.0, 0.1, 0.0, 2e-4, 3, 1.0), Stop(0.3)), ["line 17", "pulse rate 0 Hz"]),
])
def test_what_the_rig_cannot_run_is_refused_with_file_and_line(protocol, words, tmp_path,
                                                              monkeypatch):
    from rig.io.ddf_format import action_starts, event_sample
    n = event_sample(action_starts(protocol)[-1], FS)
    path = _lab_file(tmp_path / "bad.ddf", protocol, n, np.zeros(n, dtype=int))
    _no_run(monkeypatch)
    with pytest.raises(ParameterError) as e:
        replay(path, PLANTARIS)
    assert str(e.value).startswith(str(path))
    for w in words:
        assert w in str(e.value)


def test_a_dt_that_does_not_divide_the_sample_interval_is_refused(twitch_file, monkeypatch):
    _no_run(monkeypatch)
    with pytest.raises(ParameterError, match="does not divide") as e:
        replay(twitch_file, PLANTARIS, dt=3e-5)
    assert e.value.arguments == ("dt",)


def test_a_given_dt_is_used_and_gives_the_same_samples(twitch_file):
    res = replay(twitch_file, PLANTARIS, dt=1e-5)
    assert res.program.steps_per_sample == 10 and res.time_s.size == 4001
    exact = force_impulses(PLANTARIS, [TWITCH_EDGES[0] / FS], res.time_s)
    assert np.max(np.abs(res.force_N - exact)) / np.max(exact) <= step_bound(PLANTARIS, 1e-5)  # bound


def test_variants_run_and_friction_is_refused(tetanus_file, monkeypatch):
    res = replay(tetanus_file, PLANTARIS, nonlinearity=Nonlinearity(act_max=2.0))
    assert res.to_dict()["model"]["force_error_bound_of_peak"] is None
    linear = replay(tetanus_file, PLANTARIS)
    assert np.max(res.force_N) < 0.9 * np.max(linear.force_N)   # 22 pulses saturate at 2
    _no_run(monkeypatch)
    with pytest.raises(ParameterError, match="friction"):
        replay(tetanus_file, PLANTARIS, nonlinearity=Nonlinearity(friction=1e-3))


def test_a_stim_column_off_the_program_is_reported_not_followed(tmp_path):
    n = 4001
    path = _lab_file(tmp_path / "off.ddf", TWITCH, n, _stim(n, [TWITCH_EDGES[0] + 1], 2))
    res = replay(path, PLANTARIS)
    assert np.flatnonzero(res.stimulus_counts).tolist() == TWITCH_EDGES   # the program's sample
    assert res.stimulus_matches_file is False
    assert res.to_dict()["stimulus_matches_file"] is False

"""``--lever-bandwidth HZ`` on ``rig protocol workloop|isovelocity|impedance`` and ``--from``.

One library call each (``lever_bandwidth_hz``, rig.protocols.lever_servo): the
JSON is the library's ``to_dict()`` with the same bandwidth; refused (exit 2,
one line naming the option, its value, Hz and what is allowed) where the
lever's servo has nothing to act on (tetanus, force-frequency: the isometric
model; isotonic: a held length, then force control) and outside
0 < f_c <= 1/(10 dt).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import rig
from rig.cli import main
from rig.io.ddf import read_ddf, write_ddf
from rig.io.ddf_format import SineWave, Stop, Train
from rig.io.jsonable import jsonable
from rig.protocols.ddf_program import program_events, sine_command, stimulus_channel
from rig.protocols.lever_servo import follow_command
from rig.protocols.workloop import workloop
from conftest import refused as one_line_refusal

PLANTARIS = rig.preset("plantaris")
FS = 10_000.0


def refused(capsys, *argv) -> str:
    return one_line_refusal(capsys, *argv, prefix="rig protocol")


def _json(capsys, *argv) -> dict:
    assert main([*argv, "--json", "--quiet"]) == 0
    return json.loads(capsys.readouterr().out)


WL = ["protocol", "workloop", "--muscle", "plantaris", "--cycle-frequency", "28",
      "--cycles", "2", "--phase", "10%", "--stim-rate", "300", "--pulses", "3"]
WL_KW = dict(cycle_frequency_hz=28.0, amplitude_m=1e-3, cycles=2, phase_pct=10.0,
             stim_rate_hz=300.0, pulses=3)


@pytest.mark.parametrize("text", ["200", "200Hz", "200/s"])
def test_the_workloops_json_is_the_librarys_with_the_bandwidth(capsys, text):
    d = _json(capsys, *WL, "--lever-bandwidth", text)
    want = jsonable(workloop(PLANTARIS, lever_bandwidth_hz=200.0, **WL_KW).to_dict())
    assert d["lever_bandwidth_hz"] == 200.0
    assert d["cycles"] == want["cycles"] and d["reference"] == want["reference"]


def test_left_out_it_is_todays_workloop(capsys):
    d = _json(capsys, *WL)
    assert "lever_bandwidth_hz" not in d
    assert d["cycles"] == jsonable(workloop(PLANTARIS, **WL_KW).to_dict())["cycles"]


@pytest.mark.slow
def test_the_recording_holds_the_seen_length_and_says_so(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([*WL, "--lever-bandwidth", "200", "--out", str(out), "--quiet"]) == 0
    rec = rig.Recording.load(out / "protocol.npz")
    assert rec.meta["lever"]["lever_bandwidth_hz"] == 200.0
    ideal = workloop(PLANTARIS, **WL_KW)
    # the mocap lever's 0.10 m + x rounds x to 2 ulp of 0.10 m (1.4e-17 m each)
    assert np.allclose(rec.x_m, follow_command(ideal.x_m, 2e-5, 200.0), rtol=0, atol=3e-17)


@pytest.mark.slow
def test_isovelocity_and_impedance_take_it(capsys):
    d = _json(capsys, "protocol", "isovelocity", "--velocities", "-20,0",
              "--lever-bandwidth", "300")
    assert d["lever_bandwidth_hz"] == 300.0
    assert d["reference"]["max_rel_difference"] < 7.6e-4   # alpha_iso dt/2, the step's bound
    d = _json(capsys, "protocol", "impedance", "--duration", "2", "--lever-bandwidth", "500")
    assert d["lever_bandwidth_hz"] == 500.0


@pytest.mark.parametrize("name", ["tetanus", "force-frequency", "isotonic"])
def test_it_is_refused_where_the_servo_has_nothing_to_act_on(capsys, name):
    line = refused(capsys, "protocol", name, "--lever-bandwidth", "200")
    assert "--lever-bandwidth = '200' (Hz)" in line and f"rig protocol {name}" in line
    assert "allowed: leave it out" in line
    assert ("isometric model" in line) if name != "isotonic" else ("force control" in line)


@pytest.mark.parametrize("text,words", [
    ("0", "allowed: > 0 Hz"), ("-5", "allowed: > 0 Hz"), ("nan", "--lever-bandwidth = 'nan' is not a number"),
    ("inf", "allowed: > 0 Hz"), ("fast", "--lever-bandwidth = 'fast'"),
    ("6000", "allowed: > 0 and <= 5000 Hz"),
])
def test_a_bandwidth_out_of_range_is_refused_before_work(capsys, tmp_path, text, words):
    out = tmp_path / "out"
    line = refused(capsys, *WL, "--lever-bandwidth", text, "--out", str(out))
    assert "--lever-bandwidth" in line and words in line
    assert not out.exists()                                           # nothing written


def test_the_top_follows_the_step(capsys):
    line = refused(capsys, *WL, "--lever-bandwidth", "3000", "--dt", "5e-5")
    assert "<= 2000 Hz" in line                                       # 1/(10 dt) at 5e-5 s


def test_typed_before_name_is_refused(capsys):
    line = refused(capsys, "protocol", "--lever-bandwidth", "200", "workloop")
    assert "--lever-bandwidth" in line and "before NAME" in line


def _lab(path):
    protocol = (Train(0.0, 0.012, 300.0, 2e-4, 3, 28.0), SineWave(0.010, 28.0, 5e-4, 2.0),
                Train(0.0, 0.0, 0.0, 0.0, 0, 0.0), Stop(0.1))
    ev = program_events(protocol, FS)
    n = ev.stop_sample
    x = sine_command(ev, n, FS)
    return write_ddf(path, sample_frequency_hz=FS, length_m=x, force_N=0.3 + 0 * x,
                     stimulus=stimulus_channel(ev, n), commanded_length_m=x, protocol=protocol)


def test_from_a_ddf_the_seen_length_is_ai0_and_the_command_ao0(tmp_path, capsys):
    lab, out = _lab(tmp_path / "trial.ddf"), tmp_path / "out"
    assert main(["protocol", "--from", str(lab), "--lever-bandwidth", "120", "--out", str(out),
                 "--quiet"]) == 0
    capsys.readouterr()
    d = json.loads((out / "protocol.json").read_text())
    assert d["lever_bandwidth_hz"] == 120.0
    back, file = read_ddf(out / "replay.ddf"), read_ddf(lab)
    # AO0 is the command; AI0 trails it (at 120 Hz the lag is 1.7 ms: 0.15 mm at 0.5 mm, 28 Hz)
    assert np.allclose(back.commanded_length_m, file.commanded_length_m, rtol=0, atol=1e-9)
    assert np.max(np.abs(back.length_m - back.commanded_length_m)) > 0.1e-3
    assert "critically damped servo of bandwidth 120 Hz" in back.comments
    line = refused(capsys, "protocol", "--from", str(lab), "--lever-bandwidth", "9000")
    assert "--lever-bandwidth" in line and "5000 Hz" in line

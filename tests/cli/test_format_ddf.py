"""``--format ddf``: the commands that write a recording write the lab's DMC trial file (issue 23).

Each file must read back both ways: as the lab's trial (rig.io.ddf.read_ddf:
the protocol array as typed on the command line) and as the rig's recording
(Recording.load: the same samples as the NPZ within the printed precision,
0.5e-6 V x the channel's scale). The programs' numbers are the ones typed.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rig.cli import main
from rig.cli.run import RECORDING_FORMATS
from rig.io.ddf import read_ddf
from rig.io.ddf_format import CHANNELS, SineWave, Stop, Tetanus, Train, Twitch
from rig.io.recording import FORMATS, Recording

#: The DMC's printed volts: 6 decimals.
HALF_LSB_V = 0.5e-6


def _run(capsys, *argv) -> dict:
    assert main([*argv, "--json", "--quiet"]) == 0
    return json.loads(capsys.readouterr().out)


def _same_samples(ddf_path, npz_path) -> Recording:
    """The .ddf's recording is the .npz's within each channel's printed precision."""
    a, b = Recording.load(ddf_path), Recording.load(npz_path)
    dd = read_ddf(ddf_path)
    for col, ch in (("x_m", "AI0"), ("g_N", "AI1"), ("f_N", "AI3"), ("x1_m", "AI4"),
                    ("active_N", "AI5")):
        bound = HALF_LSB_V * dd.calibration[CHANNELS.index(ch)].scale * 1e-3
        # 1e-9 relative: the volts' float rounding on top of the printed half digit
        assert np.max(np.abs(getattr(a, col) - getattr(b, col))) <= bound * (1 + 1e-9) + 1e-18
    assert np.array_equal(a.stimulus_counts, b.stimulus_counts)
    # the provenance differs only by the command line's --format
    meta_a = {k: v for k, v in a.meta.items() if k != "provenance"}
    meta_b = {k: v for k, v in b.meta.items() if k != "provenance"}
    assert meta_a == meta_b and a.meta["provenance"]["argv"][0] == "rig"
    return a


def test_the_option_offers_every_format_the_recording_writes():
    assert RECORDING_FORMATS == FORMATS and "ddf" in FORMATS


def test_an_unknown_format_is_refused(capsys, tmp_path):
    assert main(["twitch", "--format", "dmc", "--out", str(tmp_path / "t"), "--quiet"]) == 2
    assert "--format" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


@pytest.mark.slow
def test_twitch_writes_a_stimulus_twitch(capsys, tmp_path):
    d = _run(capsys, "twitch", "--duration", "0.05", "--format", "ddf", "--out",
             str(tmp_path / "a"))
    assert d["files"][-1] == str(tmp_path / "a" / "twitch.ddf")
    _run(capsys, "twitch", "--duration", "0.05", "--out", str(tmp_path / "b"))
    _same_samples(tmp_path / "a" / "twitch.ddf", tmp_path / "b" / "twitch.npz")
    dd = read_ddf(tmp_path / "a" / "twitch.ddf")
    # one stimulus at t = 0: the twitch's delay 0, on the file's sample 1 (DMC's round(t fs) + 1)
    assert [type(a) for a in dd.protocol] == [Twitch, Stop] and dd.protocol[0].delay_s == 0
    assert np.flatnonzero(dd.stimulus).tolist() == [1]


@pytest.mark.slow
def test_response_writes_its_poisson_train_in_the_stim_column(capsys, tmp_path):
    argv = ("response", "--ke", "66", "--duration", "4", "--seed", "2")
    _run(capsys, *argv, "--format", "ddf", "--out", str(tmp_path / "a"))
    _run(capsys, *argv, "--out", str(tmp_path / "b"))
    rec = _same_samples(tmp_path / "a" / "response.ddf", tmp_path / "b" / "response.npz")
    dd = read_ddf(tmp_path / "a" / "response.ddf")
    assert [type(a) for a in dd.protocol] == [Stop]
    assert np.array_equal(dd.stimulus[1:], (rec.stimulus_counts > 0).astype(int))


@pytest.mark.slow
def test_protocol_workloop_writes_the_program_typed(capsys, tmp_path):
    argv = ("protocol", "workloop", "--cycle-frequency", "28", "--amplitude", "0.5",
            "--cycles", "2", "--phase", "10%", "--stim-rate", "300", "--pulses", "3")
    d = _run(capsys, *argv, "--format", "ddf", "--out", str(tmp_path / "a"))
    assert d["files"][-1] == str(tmp_path / "a" / "protocol.ddf")
    _run(capsys, *argv, "--out", str(tmp_path / "b"))
    _same_samples(tmp_path / "a" / "protocol.ddf", tmp_path / "b" / "protocol.npz")
    train, sine, zero, stop = read_ddf(tmp_path / "a" / "protocol.ddf").protocol
    assert isinstance(train, Train) and isinstance(sine, SineWave) and isinstance(stop, Stop)
    # 10 % of a 28 Hz cycle from t0 = 0; 1e-9 relative: the parameters' 10 printed digits
    assert train.offset_s == pytest.approx(0.1 / 28, rel=1e-9)
    assert (train.pulse_rate_hz, train.pulses, train.train_rate_hz) == (300.0, 3, 28.0)
    assert (sine.frequency_hz, sine.cycles) == (28.0, 2)
    assert sine.amplitude == pytest.approx(5e-4, rel=1e-9)
    assert zero.pulses == 0


@pytest.mark.slow
def test_protocol_tetanus_and_isotonic_write_their_runs(capsys, tmp_path):
    out = tmp_path / "tet"
    _run(capsys, "protocol", "tetanus", "--rate", "275", "--train-duration", "0.081",
         "--tail", "0.05", "--format", "ddf", "--out", str(out))
    tet, _ = read_ddf(out / "protocol.ddf").protocol
    assert isinstance(tet, Tetanus) and (tet.rate_hz, tet.duration_s) == (275.0, 0.081)
    assert int(Recording.load(out / "protocol.ddf").stimulus_counts.sum()) == 22
    out = tmp_path / "it"
    d = _run(capsys, "protocol", "isotonic", "--forces", "30%,60%", "--rate", "200",
             "--train-duration", "0.1", "--release-time", "0.08", "--format", "ddf",
             "--out", str(out))
    assert d["files"][2:] == [str(out / "protocol-clamp1.ddf"), str(out / "protocol-clamp2.ddf")]
    rec = Recording.load(out / "protocol-clamp2.ddf")
    assert rec.meta["lever"]["release_step"] == 4000          # 0.08 s at 2e-5 s
    assert int(rec.stimulus_counts.sum()) == 18               # k/200 < 0.087 s, k = 0..17

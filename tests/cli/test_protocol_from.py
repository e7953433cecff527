"""``rig protocol --from FILE.ddf``: a lab's trial replayed from the command line (issue 23).

The command makes one library call (:func:`rig.protocols.replay.replay`) and
writes replay.ddf, protocol.json and protocol.png all or nothing; its JSON is
the library's ``to_dict()`` for the same muscle typed in SI here. Bad input
is exit 2 with ``rig protocol: error:`` naming the file (and the line).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import rig
from rig.cli import main
from rig.io.ddf import read_ddf, write_ddf
from rig.io.ddf_format import OtherAction, SineWave, Stop, Train
from rig.io.jsonable import jsonable
from rig.protocols.ddf_program import program_events, sine_command, stimulus_channel
from rig.protocols.replay import replay, rising_edges
from conftest import refused as one_line_refusal

FS = 10_000.0


def _workloop(path, *, actions=None):
    """workloop.ddf's program (a 0.5 mm sine here), the Stim column from its events."""
    protocol = actions or (Train(0.0, 0.012, 300.0, 2e-4, 4, 28.0),
                           SineWave(0.010, 28.0, 5e-4, 6.0),
                           Train(0.0, 0.0, 0.0, 0.0, 0, 0.0), Stop(0.1))
    ev = program_events([a for a in protocol if not isinstance(a, OtherAction)], FS)
    n = ev.stop_sample
    x = sine_command(ev, n, FS)
    return write_ddf(path, sample_frequency_hz=FS, length_m=x, force_N=0.3 + 0 * x,
                     stimulus=stimulus_channel(ev, n), commanded_length_m=x, protocol=protocol)


@pytest.fixture()
def lab(tmp_path):
    return _workloop(tmp_path / "trial.ddf")


def refused(capsys, *argv) -> str:
    return one_line_refusal(capsys, *argv, prefix="rig protocol")


def test_the_replay_writes_its_three_files_and_the_librarys_json(lab, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["protocol", "--from", str(lab), "--muscle", "table1", "--out", str(out),
                 "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "replay of" in text and "wrote" in text
    assert sorted(p.name for p in out.iterdir()) == ["protocol.json", "protocol.png",
                                                     "replay.ddf"]
    d = json.loads((out / "protocol.json").read_text())
    want = jsonable(replay(lab, rig.preset("table1")).to_dict())
    for key in ("program", "pulse_samples", "sines", "lab", "model", "dt_s", "muscle_si"):
        assert d[key] == want[key], key
    assert set(d["analysis"]) >= {"lab", "model"}
    back, file = read_ddf(out / "replay.ddf"), read_ddf(lab)
    assert back.protocol == file.protocol                                 # the same program
    assert rising_edges(back.stimulus).tolist() == rising_edges(file.stimulus).tolist()


def test_the_analyses_of_both_files_are_rig_analyzes(lab, tmp_path, capsys):
    analyze = pytest.importorskip("rig.protocols.analyze").analyze
    out = tmp_path / "out"
    assert main(["protocol", "--from", str(lab), "--out", str(out), "--quiet"]) == 0
    d = json.loads((out / "protocol.json").read_text())
    assert d["analysis"]["lab"] == jsonable(analyze([lab]).to_dict())
    model = jsonable(analyze([out / "replay.ddf"]).to_dict())
    assert set(d["analysis"]["model"]) == set(model)                      # the same keys
    assert ".rig-staging" not in json.dumps(d["analysis"])               # the final name
    capsys.readouterr()


def test_json_is_one_line_and_nothing_is_written_without_out(lab, tmp_path, capsys):
    assert main(["protocol", "--from", str(lab), "--json", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    d = json.loads(out)
    assert d["protocol"] == "replay" and d["stimulus_matches_file"] is True
    assert "files" not in d
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial.ddf"]


def test_a_muscle_option_reaches_the_library(lab, capsys):
    main(["protocol", "--from", str(lab), "--muscle", "plantaris", "--ki", "300", "--json",
          "--quiet"])
    d = json.loads(capsys.readouterr().out)
    m = rig.preset("plantaris").replace(ki=300 * 9.80665)      # 300 g/mm in N/m, by hand
    assert d["model"]["peak_force_mN"] == pytest.approx(
        1e3 * np.max(replay(lab, m).force_N), rel=1e-12)


def test_name_and_from_together_are_refused(lab, capsys):
    for argv in (["protocol", "workloop", "--from", str(lab)],
                 ["protocol", "--from", str(lab), "workloop"]):
        assert "--from" in refused(capsys, *argv)


def test_a_names_option_before_name_is_refused(capsys):
    line = refused(capsys, "protocol", "--muscle", "table1", "workloop")
    assert "--muscle" in line and "before NAME" in line


def test_neither_name_nor_from_is_refused(capsys):
    assert "--from FILE.ddf" in refused(capsys, "protocol")


def test_bad_files_are_refused_with_their_name_and_line(lab, tmp_path, capsys):
    missing = tmp_path / "none.ddf"
    assert str(missing) in refused(capsys, "protocol", "--from", str(missing))
    csv = tmp_path / "trial.csv"
    csv.write_text("time,length\n")
    assert "not a .ddf file" in refused(capsys, "protocol", "--from", str(csv))
    strange = _workloop(tmp_path / "strange.ddf", actions=(
        OtherAction(0.0, "Stimulus-Strange", "Stimulator", ("1",)), Stop(0.1)))
    line = refused(capsys, "protocol", "--from", str(strange))
    assert line.startswith("rig protocol: error: ") and str(strange) in line
    assert "line 17" in line and "Stimulus-Strange" in line
    broken = tmp_path / "broken.ddf"
    broken.write_text(lab.read_text().replace("Sample Frequency (Hz): 10000",
                                              "Sample Frequency (Hz): ten"))
    assert "line 2" in refused(capsys, "protocol", "--from", str(broken))


def test_a_dt_that_does_not_divide_the_sample_interval_is_exit_2(lab, capsys):
    assert "--dt" in refused(capsys, "protocol", "--from", str(lab), "--dt", "3e-5")

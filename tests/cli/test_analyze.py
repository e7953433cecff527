"""``rig analyze FILE...``: the same numbers and keys as ``rig protocol`` on the run that made the file.

* ``rig protocol workloop`` integrates cycle n over [(n - 1)/f, n/f]; at 10 Hz and
  dt = 1e-4 s each L0 is a sample, so ``rig analyze``'s L0-to-L0 cycles 1 and 2 are the
  same samples and the same trapezoids: the work agrees to round-off. (Its last L0
  cycle runs to the last peak, workloopR's rule, so it is not compared.)
* ``rig protocol tetanus``'s ``isometric_timing`` is the timing table of the same force
  and stimulus: the same dict.
* Bad files and options: exit 2, one line naming the file and line or the option typed,
  nothing written.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rig.cli import main
from rig.io.ddf import write_ddf
from rig.io.ddf_format import OtherAction
from conftest import refused


def run_json(capsys, *argv) -> dict:
    assert main([*argv, "--json", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    return json.loads(out)


@pytest.mark.slow
def test_workloop_cycles_equal_rig_protocols(tmp_path, capsys):
    run = tmp_path / "run"
    made = run_json(capsys, "protocol", "workloop", "--out", str(run), "--format", "npz")
    got = run_json(capsys, "analyze", str(run / "protocol.npz"), "--out", str(tmp_path / "a"))
    assert got["type"] == "workloop" and got["cycle_frequency_hz"] == made["cycle_frequency_hz"]
    for mine, theirs in zip(got["cycles"][:2], made["cycles"][:2]):
        assert set(theirs) <= set(mine)                        # rig protocol's keys, all kept
        assert mine["cycle"] == theirs["cycle"]
        assert mine["start_s"] == pytest.approx(theirs["start_s"], abs=1e-12)
        assert mine["end_s"] == pytest.approx(theirs["end_s"], abs=1e-12)
        # the same samples and trapezoids (boundaries on samples): round-off only
        assert mine["work_J"] == pytest.approx(theirs["work_J"], rel=1e-12)
        assert mine["net_power_W"] == pytest.approx(theirs["net_power_W"], rel=1e-12)
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert files == ["analyze.csv", "analyze.json", "analyze.png"]
    rows = (tmp_path / "a" / "analyze.csv").read_text().splitlines()
    assert rows[0].startswith("file,mtime,cycle,start_s,end_s,work_J,net_power_W")
    assert len(rows) == 1 + len(got["cycles"])


def test_tetanus_timing_equals_rig_protocols(tmp_path, capsys):
    run = tmp_path / "run"
    made = run_json(capsys, "protocol", "tetanus", "--rate", "275", "--train-duration", "0.081",
                    "--tail", "0.1", "--out", str(run), "--format", "npz")
    got = run_json(capsys, "analyze", str(run / "protocol.npz"))
    assert got["type"] == "tetanus"
    assert got["isometric_timing"] == made["isometric_timing"]


def _sine_csv(path, scale):
    fs, f, n = 1e4, 25.0, 2100
    k = np.arange(n)
    x = np.where((k >= 100) & (k <= 2100), 1e-3 * np.sin(2 * np.pi * f * (k - 100) / fs), 0.0)
    F = scale * (0.2 + 0.1 * np.cos(2 * np.pi * f * (k - 100) / fs + 0.3))
    lines = ["# a lab table", "time_s,length_mm,force_mN,stimulus"]
    lines += [f"{float(kk / fs)!r},{float(1e3 * xx)!r},{float(1e3 * FF)!r},0"
              for kk, xx, FF in zip(k, x, F)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_several_lab_tables_and_time_correct(tmp_path, capsys):
    import os
    paths = []
    for i, scale in enumerate((1.0, 0.9, 0.8)):
        p = _sine_csv(tmp_path / f"t{i}.csv", scale)
        os.utime(p, (1e9 + 100 * i, 1e9 + 100 * i))
        paths.append(str(p))
    out = tmp_path / "out"
    d = run_json(capsys, "analyze", *paths, "--type", "workloop", "--cycle-frequency", "25",
                 "--keep-cycles", "2:3", "--out", str(out))
    assert [len(t["cycles"]) for t in d["trials"]] == [2, 2, 2]
    assert [c["cycle"] for c in d["trials"][0]["cycles"]] == [2, 3]
    w0 = d["trials"][0]["mean_work_J"]
    # F = 0.2 + 0.1 cos(w tau + 0.3) N on x = 1 mm sin(w tau): -closed F dx = -pi A F1 cos(0.3)
    # (the part of F in phase with dx/dt), times the sampled loop's sin(w dt)/(w dt)
    # (tests/protocols/test_analyze_library.py): 1 - 4.1e-5, inside rel 1e-4
    assert w0 == pytest.approx(-np.pi * 1e-3 * 0.1 * np.cos(0.3), rel=1e-4)
    corrected = [r["time_corrected_work_J"] for r in d["time_correct"]["rows"]]
    np.testing.assert_allclose(corrected, w0, rtol=1e-12)     # a linear decline: removed
    assert (out / "time_correct.csv").read_text().count("\n") == 4


def test_a_file_with_only_unknown_actions(tmp_path, capsys):
    n = 1001
    p = write_ddf(tmp_path / "odd.ddf", sample_frequency_hz=1e4, length_m=np.zeros(n),
                  force_N=np.zeros(n), stimulus=np.zeros(n),
                  protocol=(OtherAction(0.0, "Stimulus-Strange", "Stimulator", ("1",)),))
    line = refused(capsys, "analyze", str(p), "--out", str(tmp_path / "o"))
    assert line.startswith("rig analyze: error: ") and "odd.ddf: line 17" in line
    assert "--type" in line and "Stimulus-Strange" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("header,row,where", [
    ("time_s,length_cm,force_mN,stimulus", "0,0,0,0", "line 1: column 'length_cm'"),
    ("time_s,length_mm,force_mN,stimulus", "0.0003,x,0,0", "line 5: length_mm = 'x'"),
    ("time_s,force_mN,stimulus", "0.0003,0,0", "line 1: no length column"),
])
def test_broken_lab_tables_name_the_line(tmp_path, capsys, header, row, where):
    p = tmp_path / "bad.csv"
    body = [header, "0,0,0,0", "0.0001,0,0,0", "0.0002,0,0,0"]
    if header.count(",") == 2:
        body = [header, "0,0,0", "0.0001,0,0", "0.0002,0,0"]
    p.write_text("\n".join(body + [row]) + "\n")
    line = refused(capsys, "analyze", str(p), "--type", "twitch")
    assert "bad.csv: " + where in line, line


@pytest.mark.parametrize("argv,flag", [
    (["--keep-cycles", "4:2"], "--keep-cycles = '4:2'"),
    (["--gear-ratio", "x"], "--gear-ratio = 'x'"),
    (["--gear-ratio", "0"], "--gear-ratio = '0' is out of range"),
    (["--cycle-frequency", "0"], "--cycle-frequency"),
    (["--rising", "90,10"], "--rising"),
])
def test_bad_options_are_refused_before_any_file(tmp_path, capsys, argv, flag):
    line = refused(capsys, "analyze", str(tmp_path / "none.ddf"), *argv)
    assert flag in line, line
    assert "none.ddf" not in line                      # the options first, before any file


def test_a_missing_file(tmp_path, capsys):
    line = refused(capsys, "analyze", str(tmp_path / "none.ddf"))
    assert "none.ddf: does not exist" in line


def test_a_truncated_ddf_names_its_line(tmp_path, capsys):
    n = 1001
    p = write_ddf(tmp_path / "cut.ddf", sample_frequency_hz=1e4, length_m=np.zeros(n),
                  force_N=np.zeros(n), stimulus=np.zeros(n))
    lines = p.read_text().splitlines()
    p.write_text("\n".join(lines[:-10]) + "\n")             # the last 10 samples lost
    line = refused(capsys, "analyze", str(p), "--type", "twitch")
    assert f"cut.ddf: line {len(lines) - 10}: {n - 10} samples" in line, line


def test_keep_cycles_beyond_the_record_is_said_as_typed(tmp_path, capsys):
    p = _sine_csv(tmp_path / "t.csv", 1.0)
    line = refused(capsys, "analyze", str(p), "--type", "workloop", "--cycle-frequency", "25",
                   "--keep-cycles", "2:40")
    assert "--keep-cycles = '2:40' asks for cycle" in line and "allowed: 1 to" in line

"""``task = "protocol"`` sweeps: each cell is ``rig protocol NAME`` (rig.cli.sweep_protocol).

A cell's row holds what its own command line prints; a SPEC's bad option or
value is refused before any work (exit 2), a program the library refuses is
the cell's status ``refused`` in the flags' words.
"""

from __future__ import annotations

import json
import shlex

import pytest

from rig.cli import main

SPEC = '''
title = "work loop phase"
task = "protocol"
seeds = 1

[fixed]
protocol = "workloop"
amplitude = "0.5"
cycles = "2"
stim-rate = "300"
pulses = "3"

[axes]
phase = ["10%", "50%"]
'''


def write(tmp_path, text: str):
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.slow
def test_a_cell_is_its_command_line(tmp_path, capsys):
    import pandas as pd
    out = tmp_path / "out"
    assert main(["sweep", write(tmp_path, SPEC), "--out", str(out), "--workers", "1",
                 "--quiet"]) == 0
    capsys.readouterr()
    df = pd.read_parquet(out / "results.parquet")
    assert list(df["status"]) == ["ok", "ok"]
    for _, row in df.iterrows():
        argv = shlex.split(row["command"])[1:]
        assert argv[:2] == ["protocol", "workloop"]
        assert main(argv) == 0
        d = json.loads(capsys.readouterr().out)
        for n, c in enumerate(d["cycles"]):
            assert row[f"cycles.{n}.net_power_W"] == c["net_power_W"]
            assert row[f"cycles.{n}.work_J"] == c["work_J"]


@pytest.mark.parametrize("change, words", [
    (("[fixed]\n", "[fixed]\nrates = \"10,20\"\n"), ("rig protocol workloop has no option",
                                                   "--rates")),
    (('protocol = "workloop"\n', ""), ("protocol = None", "workloop")),
    (('protocol = "workloop"\n', 'protocol = "swim"\n'), ("protocol = 'swim'",)),
    (("seeds = 1", "seeds = 3"), ("no --seed",)),
    (('phase = ["10%", "50%"]', 'phase = ["10%", "50"]'), ("phase", "'50'", "percent sign")),
])
def test_bad_specs_are_refused_before_any_work(tmp_path, capsys, change, words):
    out = tmp_path / "out"
    text = SPEC.replace(*change)
    assert text != SPEC
    assert main(["sweep", write(tmp_path, text), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words), err
    assert not out.exists()


@pytest.mark.slow
def test_a_cell_the_library_refuses_is_refused_in_the_flags_words(tmp_path, capsys):
    # 90 % of a 10 Hz cycle plus two pulses at 300 Hz runs past the cycle: the library's check
    import pandas as pd
    out = tmp_path / "out"
    text = SPEC.replace('phase = ["10%", "50%"]', 'phase = ["99%"]').replace(
        'cycles = "2"', 'cycles = "1"\ncycle-frequency = "10"')
    assert main(["sweep", write(tmp_path, text), "--out", str(out), "--workers", "1",
                 "--quiet"]) == 1
    capsys.readouterr()
    row = pd.read_parquet(out / "results.parquet").iloc[0]
    assert row["status"] == "refused"
    assert row["error"].startswith("--phase = 99 %") and "--stim-rate" in row["error"]

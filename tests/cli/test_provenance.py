"""Every output records the command line that made it (issue 16, "Python, provenance").

The JSON a command writes and prints, and the recording file it saves (NPZ and CSV
meta), carry ``provenance = {argv, rig_version}``; rerunning that argv gives the same
recording. Golden values: the argv as typed here.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rig.cli import main
from rig.cli.provenance import stamped
from rig.io.recording import Recording
from rig.version import __version__


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["npz", "csv"])
def test_a_recording_file_says_which_command_made_it(tmp_path, capsys, fmt):
    out = tmp_path / "tw"
    args = ["twitch", "--engine", "lti", "--quiet", "--json", "--format", fmt, "--out", str(out)]
    assert main(args) == 0
    printed = json.loads(capsys.readouterr().out)
    rec = Recording.load(out / f"twitch.{fmt}")
    prov = rec.meta["provenance"]
    assert prov["argv"] == ["rig", *args] and prov["rig_version"] == __version__
    assert printed["provenance"]["argv"] == ["rig", *args]
    written = json.loads((out / "twitch.json").read_text())
    assert written["provenance"]["argv"] == ["rig", *args]
    # The command line rerun (into another folder) makes the same trace.
    again = tmp_path / "again"
    assert main([*prov["argv"][1:-1], str(again)]) == 0
    capsys.readouterr()
    assert np.array_equal(Recording.load(again / f"twitch.{fmt}").g_N, rec.g_N)


def test_outside_a_command_a_recording_is_left_as_it_is():
    # The Python API runs no command: nothing to record, the object is returned unchanged.
    import rig
    rec = rig.simulate(rig.Condition(rig.preset("plantaris"), rig.Load.isometric(),
                                     rig.poisson_train(20.0, 0.5, 1, 0.5)), engine="lti")
    assert stamped(rec) is rec

"""rig sweep: the edges a hostile audit found (issue 21, section 4), each exit 2 before work."""

from __future__ import annotations

import re

import pytest

from rig.cli import main


def _sweep(tmp_path, text: str, *extra: str) -> tuple[int, str, object]:
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    return main(["sweep", str(spec), "--out", str(out), *extra]), spec, out


@pytest.mark.parametrize("text,match", [
    # an axis value that is a list would give --C once per item (and the last would win)
    ('task = "twitch"\n[axes]\nC = [["200", "300"]]\n',
     r'\[axes\] C = \["200", "300"\]: --C takes one value'),
    ('task = "response"\n[fixed]\nke = ["20", "66"]\n',
     r'\[fixed\] ke = \["20", "66"\]: --ke takes one value'),
    ('task = "identify"\n[[recording]]\nke = ["20", "66"]\n',
     r'\[\[recording\]\] 1 ke = \["20", "66"\]: --ke takes one value'),
])
def test_a_list_for_an_option_that_takes_one_value_is_refused(tmp_path, capsys, text, match):
    code, _, out = _sweep(tmp_path, text)
    err = capsys.readouterr().err
    assert code == 2, err
    assert re.search(match, err), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_a_list_for_identify_fix_is_still_a_repeated_option(tmp_path, capsys):
    # --fix is meant to repeat: a list in [identify] is checked, not refused as a list
    text = ('task = "identify"\n[[recording]]\nke = "20"\n[identify]\n'
            'fix = ["beta=13.05", "wobble=1"]\n')
    code, _, _ = _sweep(tmp_path, text)
    err = capsys.readouterr().err
    assert code == 2 and "takes one value" not in err and "wobble" in err, err

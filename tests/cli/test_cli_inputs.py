"""Bad input is refused before any work, with one line naming the option (issue 7).

The option grid calls the CLI's ``main()`` in-process: every numeric option
against negative, zero, NaN, +-inf, overflowing, empty, text and wrong-unit
values; each must give exit 2 and a message naming the option as typed and
the value given.
"""

import json

import pytest

from rig.cli import main
from rig.model.units import parse_quantity

BAD = ["-1", "nan", "-inf", "1e400", "", "abc", "5furlongs"]

# (command prefix, option, extra bad values for this option)
GRID = [
    (["twitch"], "--ki", ["0", "inf"]),
    (["twitch"], "--kp", ["inf"]),
    (["twitch"], "--B", ["0", "inf"]),
    (["twitch"], "--C", ["0", "inf"]),
    (["twitch"], "--beta", ["0", "inf"]),
    (["twitch"], "--ke", ["0"]),
    (["twitch"], "--M", ["inf"]),
    (["twitch"], "--D", ["inf"]),
    (["twitch"], "--dt", ["0", "inf", "0.5"]),
    (["twitch"], "--duration", ["0", "inf"]),
    (["twitch"], "--every", ["0", "inf", "1.5"]),
    (["twitch"], "--threads", ["0", "inf"]),
    (["response"], "--rate", ["0", "inf", "5000"]),
    (["response"], "--seed", ["inf", "1.5"]),
    (["response"], "--tail", ["inf"]),
    (["response"], "--duration", ["0"]),
    (["render", "--out", "x.mp4"], "--width", ["0", "inf"]),
    (["render", "--out", "x.mp4"], "--fps", ["0", "inf"]),
    (["render", "--out", "x.mp4"], "--seed", ["1.5"]),
    (["render", "--out", "x.mp4"], "--magnify", ["0"]),
    (["reproduce", "--out", "d"], "--seed", ["1.5"]),
    (["verify"], "--rate", ["0"]),
]
CASES = [(cmd, opt, v) for cmd, opt, extra in GRID for v in BAD + extra
         if not (opt == "--seed" and v == "-1" and False)]


@pytest.mark.parametrize("cmd,opt,value", CASES,
                         ids=[f"{c[0]}{o}={v!r}" for c, o, v in CASES])
def test_bad_value_exit_2_names_option_and_value(cmd, opt, value, capsys, tmp_path,
                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([*cmd, opt, value, "--quiet"]) == 2
    err = capsys.readouterr()
    lines = err.err.strip().splitlines()
    assert len(lines) == 1, err.err
    assert f"{opt} = {value!r}" in lines[0], lines[0]
    assert "allowed" in lines[0] or "give" in lines[0], lines[0]
    assert err.out == ""
    assert list(tmp_path.iterdir()) == []          # nothing written, not even --out folders


@pytest.mark.parametrize("text,kind,si", [
    ("66", "stiffness", 66 * 9.80665),
    ("66g/mm", "stiffness", 66 * 9.80665),
    ("66 g/mm", "stiffness", 66 * 9.80665),
    ("647N/m", "stiffness", 647.0),
    ("4.1g*s/mm", "viscosity", 4.1 * 9.80665),
    ("4.1gs/mm", "viscosity", 4.1 * 9.80665),
    ("40Ns/m", "viscosity", 40.0),
    ("300g", "force", 300 * 9.80665e-3),
    ("2.94N", "force", 2.94),
    ("300g", "mass", 0.3),
    ("0.3kg", "mass", 0.3),
    ("13.05/s", "rate", 13.05),
    ("13.05 1/s", "rate", 13.05),
    ("inf", "stiffness", float("inf")),
])
def test_paper_and_si_suffixes(text, kind, si):
    # the factors are the paper's g-weight/mm units with standard gravity (units.py)
    assert parse_quantity(text, kind, name="--x") == pytest.approx(si, rel=1e-15)


def test_paper_suffix_gives_the_same_run_as_a_bare_number(capsys):
    outs = []
    for ke, M in (("66", "300"), ("66g/mm", "300g"), ("647.238900N/m", "0.3kg")):
        assert main(["twitch", "--ke", ke, "--M", M, "--duration", "0.05", "--json",
                     "--quiet"]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    assert outs[0]["load_si"] == outs[1]["load_si"]
    assert outs[0]["force_sim_N"] == outs[1]["force_sim_N"]
    assert outs[2]["load_si"]["M"] == 0.3


@pytest.mark.parametrize("argv,match", [
    (["twitch", "--ke", "inf", "--D", "1"], "--D = '1' is not allowed with --ke inf"),
    (["twitch", "--ke", "inf", "--M", "1"], "--M = '1' is not allowed with --ke inf"),
    (["twitch", "--dt", "3e-7"], "--dt = 3e-07 s with --C = 300 g"),
    (["twitch", "--C", "1e7"], "allowed: --dt >= "),
    (["twitch", "--dt", "1e-12"], "--dt = 1e-12 s is too small"),
    (["twitch", "--M", "1e-300"], "--M = 1e-300 g at --dt"),
    (["twitch", "--M", "1", "--dt", "1e-3"], "allowed: --dt <= "),
    (["response", "--duration", "1e5"], "--duration = 100000 s needs about"),
    (["response", "--duration", "1e300"], "--duration = 1e+300 s needs about"),
    (["response", "--beta", "0.5", "--duration", "4", "--tail", "2"], "--tail = 2"),
    (["twitch", "--out", ""], "--out = '' is empty"),
    (["twitch", "--dur", "1"], "unrecognized arguments: --dur"),
    (["render", "--out", "x.avi"], "--out = 'x.avi': unknown format"),
])
def test_refused_up_front(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err


def test_out_names_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["twitch", "--out", str(f), "--quiet"]) == 2
    assert "--out" in capsys.readouterr().err
    assert f.read_text() == "x"

"""The command line: JSON contracts, options, bad input (rig.cli)."""

import json
import os
import subprocess
import sys

import pytest

from conftest import refused
from rig.cli import main

TWITCH_KEYS = {"peak_force_N", "time_to_peak_s", "oscillation_period_s", "max_rel_error",
               "time_s", "force_sim_N", "force_closed_form_N"}
RESPONSE_KEYS = {"frequency_hz", "gain_sim", "gain_closed_form", "phase_sim_deg",
                 "phase_closed_form_deg", "coherence", "alpha_fit_per_s", "beta_fit_per_s",
                 "G0_fit"}


def run_json(capsys, *argv):
    assert main([*argv, "--json", "--quiet"]) == 0
    return json.loads(capsys.readouterr().out)


def test_twitch_json_contract(capsys):
    out = run_json(capsys, "twitch", "--ke", "66", "--M", "300", "--duration", "0.5")
    assert TWITCH_KEYS <= out.keys()
    assert len(out["time_s"]) == len(out["force_sim_N"]) == len(out["force_closed_form_N"])
    # the 300 g twitch oscillates with the poles' period (72.0 ms); trace reading, 1 %
    assert out["oscillation_period_s"] == pytest.approx(out["oscillation_period_closed_form_s"],
                                                        rel=0.01)
    assert out["max_rel_error"] < 0.005   # verify tolerance (first-order integration)


def test_twitch_elastic_has_no_oscillation(capsys):
    out = run_json(capsys, "twitch", "--ke", "647N/m", "--duration", "0.3")
    assert out["oscillation_period_s"] is None
    assert out["load_si"]["ke"] == 647.0


def test_isometric_and_si_suffixes(capsys):
    out = run_json(capsys, "twitch", "--ke", "inf", "--ki", "2157N/m", "--C", "2.94N",
                   "--B", "40Ns/m", "--duration", "0.3")
    assert out["load_si"]["ke"] is None          # inf is written as null
    assert out["muscle_si"]["ki"] == 2157.0 and out["muscle_si"]["C"] == 2.94


@pytest.mark.slow
def test_response_json_contract(capsys, tmp_path):
    out = run_json(capsys, "response", "--ke", "66", "--duration", "32", "--out", str(tmp_path))
    assert RESPONSE_KEYS <= out.keys()
    n = len(out["frequency_hz"])
    assert all(len(out[k]) == n for k in ("gain_sim", "gain_closed_form", "coherence"))
    # elastic load: the fit recovers Eq. (9)'s alpha and beta (0.5 %: estimate is ~0.1 % exact)
    assert out["alpha_fit_per_s"] == pytest.approx(out["alpha_closed_form_per_s"], rel=5e-3)
    assert out["beta_fit_per_s"] == pytest.approx(out["beta_true_per_s"], rel=5e-3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["response.json", "response.npz",
                                                          "response.png"]


@pytest.mark.slow
def test_response_with_mass_has_no_second_order_fit(capsys):
    out = run_json(capsys, "response", "--ke", "66", "--M", "300", "--duration", "8")
    assert out["alpha_fit_per_s"] is None and out["G0_fit"] is None


# rig verify --json: tests/engines/test_engine.py (on the default run's own report)


@pytest.mark.parametrize("argv,match", [
    (["twitch", "--ki", "-3"], "--ki = '-3' is out of range; allowed: > 0 g/mm"),
    (["twitch", "--ke", "fast"], "--ke = 'fast' is not a number"),
    (["twitch", "--M", "3lb"], "--M = '3lb': unknown unit"),
    (["twitch", "--dt", "0.5"], "--dt = '0.5' is out of range; allowed: > 0 and <= 0.001 s"),
    (["twitch", "--ke", "inf", "--M", "300"], "--M = '300' is not allowed with --ke inf"),
    (["twitch", "--ke", "inf", "--D", "1"], "--D = '1' is not allowed with --ke inf"),
    (["response", "--rate", "-1"], "--rate = '-1' is out of range"),
    (["response", "--seed", "x"], "--seed = 'x' is not an integer"),
    (["twitch", "--muscle", "frog"], "invalid choice: 'frog'"),
    (["response", "--beta", "0.5", "--duration", "4", "--tail", "2"], "--tail = 2"),
    (["response", "--tail", "-1"], "--tail = '-1' is out of range"),
])
def test_bad_input_one_line_exit_2(argv, match, capsys):
    assert match in refused(capsys, *argv)


@pytest.mark.slow
@pytest.mark.parametrize("argv,match", [
    (["twitch", "--ki", "-3"], "--ki = '-3' is out of range; allowed: > 0 g/mm"),
    (["twitch", "--muscle", "frog"], "invalid choice: 'frog'"),                # argparse's own
])
def test_bad_input_through_the_console_command(argv, match):
    # the same refusals end to end, in a process of their own (its stderr, its exit status)
    proc = subprocess.run([sys.executable, "-m", "rig.cli", *argv, "--quiet"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_unwritable_out_leaves_no_file(tmp_path):
    target = tmp_path / "ro"
    target.mkdir()
    os.chmod(target, 0o500)
    try:
        if os.access(target, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root)")
        assert main(["twitch", "--out", str(target), "--quiet"]) == 2
        assert list(target.iterdir()) == []
    finally:
        os.chmod(target, 0o700)


def test_out_is_a_file_not_a_folder(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["twitch", "--out", str(f / "sub"), "--quiet"]) == 2
    assert "--out" in capsys.readouterr().err


@pytest.mark.slow
def test_help_documents_every_option():
    proc = subprocess.run([sys.executable, "-m", "rig.cli", "twitch", "--help"],
                          capture_output=True, text=True)
    for opt in ("--muscle", "--ki", "--kp", "--B", "--C", "--beta", "--ke", "--M", "--D", "--dt",
                "--duration", "--json", "--out"):
        assert opt in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "rig.cli", "response", "--help"],
                          capture_output=True, text=True)
    assert "--rate" in proc.stdout and "--seed" in proc.stdout


@pytest.mark.parametrize("cmd", [[], ["twitch"], ["response"], ["verify"], ["reproduce"],
                                 ["render"], ["regress"], ["identify"]])
def test_every_help_page_renders(cmd, capsys):
    # argparse formats help strings with %: a stray percent sign breaks --help
    with pytest.raises(SystemExit) as exc:
        main([*cmd, "--help"])
    assert exc.value.code == 0
    assert "usage: rig" in capsys.readouterr().out

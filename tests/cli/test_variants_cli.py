"""The nonlinear variants on the command line: options, JSON, refusals (exit 2/3)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rig.cli import main
from rig.io.recording import Recording

OPTIONS = ("--ki2", "--ki3", "--kp2", "--kp3", "--B2", "--B3", "--fv-vmax", "--act-max",
           "--friction")
TWITCH = ("twitch", "--duration", "0.2")


def run_json(capsys, *argv):
    assert main([*argv, "--json", "--quiet"]) == 0
    return json.loads(capsys.readouterr().out)


def fails(capsys, code, *argv):
    assert main([*argv, "--quiet"]) == code
    return capsys.readouterr().err


@pytest.mark.parametrize("command", ["twitch", "response", "reproduce", "render", "verify"])
def test_every_simulating_command_offers_the_variants(capsys, command):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert all(opt in text for opt in OPTIONS)


def test_variants_in_paper_units_and_si_reach_the_json(capsys):
    out = run_json(capsys, *TWITCH, "--ki2", "200", "--kp3", "9.80665e8N/m^3", "--B2", "0.05",
                   "--fv-vmax", "40", "--act-max", "1.5")
    nl = out["nonlinearity"]
    assert nl["active"] == ["ki2", "kp3", "B2", "fv_vmax", "act_max"]
    si, paper = nl["si"], nl["paper_units"]
    # 200 g/mm^2 = 200 * 9.80665e-3 N / 1e-6 m^2; 9.80665e8 N/m^3 = 100 g/mm^3; 40 mm/s
    assert si["ki2"] == pytest.approx(1.96133e6) and paper["kp3"] == pytest.approx(100.0)
    assert si["fv_vmax"] == pytest.approx(0.04) and si["act_max"] == 1.5
    assert si["friction"] == 0.0 and paper["B3"] == 0.0
    assert out["predicted_max_rel_error"] is None
    assert "no prediction with --ki2" in out["predicted_max_rel_error_reason"]


def test_off_values_typed_out_are_todays_run(capsys):
    today = run_json(capsys, *TWITCH)
    off = run_json(capsys, *TWITCH, *[x for opt in OPTIONS for x in
                                      (opt, "inf" if opt in ("--fv-vmax", "--act-max") else "0")])
    assert np.array_equal(today["force_sim_N"], off["force_sim_N"])
    assert off["nonlinearity"]["active"] == [] and "predicted_max_rel_error_reason" not in off
    assert off["predicted_max_rel_error"] == today["predicted_max_rel_error"]


def test_friction_run_reports_its_creep_and_the_recording_names_the_variant(capsys, tmp_path):
    out = run_json(capsys, *TWITCH, "--M", "300", "--friction", "5", "--out", str(tmp_path))
    (creep,) = out["nonlinearity"]["friction_creep"]
    assert creep["load_mass_g"] == 300.0 and creep["friction_g"] == 5.0
    # 1/c with c = 9999 * 0.3 kg * 2/(0.9999 * 2 * 2e-5 s), in mm/s per g of sub-threshold force
    c = 9999 * 0.3 * 2 / (0.9999 * 4e-5)
    assert creep["creep_mm_per_s_per_g"] == pytest.approx(9.80665e-3 / c * 1e3, rel=1e-9)
    assert creep["measured_creep_mm_per_s_per_g"] == pytest.approx(
        creep["creep_mm_per_s_per_g"], rel=1e-3)
    rec = Recording.load(tmp_path / "twitch.npz")
    assert rec.meta["nonlinearity"]["active"] == ["friction"]
    assert rec.meta["nonlinearity"]["paper_units"]["friction"] == pytest.approx(5.0)


def test_response_runs_a_variant(capsys):
    out = run_json(capsys, "response", "--duration", "4", "--B3", "1e-3")
    assert out["nonlinearity"]["active"] == ["B3"] and out["predicted_max_rel_error"] is None
    assert out["alpha_fit_per_s"] is not None          # the linear fit is still made


@pytest.mark.parametrize("argv, match", [
    ((*TWITCH, "--friction", "2"), r"--friction = 2 g needs a load mass"),
    ((*TWITCH, "--friction", "2", "--ke", "inf"), r"--friction = 2 g is not allowed with --ke inf"),
    ((*TWITCH, "--act-max", "3", "--engine", "lti"), r"--act-max with --engine lti"),
    ((*TWITCH, "--kp3", "100", "--engine", "mjx"), r"--kp3 with --engine mjx: MJX"),
    ((*TWITCH, "--B2", "0.05", "--dt", "auto"), r"--dt = 'auto' is not available with --B2"),
    ((*TWITCH, "--ki2", "-2000"), r"--ki2: the series spring's force loses its sign"),
    ((*TWITCH, "--fv-vmax", "0"), r"--fv-vmax = '0' is out of range; allowed: > 0 or inf mm/s"),
    ((*TWITCH, "--B3", "1e-3g/mm"), r"--B3 = '1e-3g/mm': unknown unit"),
    (("verify", "--kp2", "-50", "--duration", "4"), r"--kp2: rig verify holds the engine to the "
                                                    r"closed form of the linear model"),
])
def test_refused_before_any_work(capsys, tmp_path, argv, match):
    import re
    err = fails(capsys, 2, *argv, "--out", str(tmp_path / "out"))
    assert re.search(match, err), err
    assert not (tmp_path / "out").exists()


def test_a_run_that_loses_the_sign_beyond_the_linear_reach_exits_3(capsys):
    # kp + kp2 x1 = 0 at x1 = -90/72 mm = -1.25 mm, beyond the linear twitch's -1.18 mm
    err = fails(capsys, 3, "twitch", "--duration", "0.3", "--kp2", "72")
    assert "--kp2 loses its force's sign from x1 = -1.25 mm" in err


def test_render_a_variant(capsys, tmp_path, opengl):
    out = tmp_path / "v.gif"
    assert main(["render", "--out", str(out), "--duration", "0.05", "--kp3", "100",
                 "--width", "64", "--height", "48", "--fps", "10", "--quiet"]) == 0
    assert out.stat().st_size > 0


@pytest.mark.slow
def test_reproduce_quick_with_a_variant(capsys, tmp_path, monkeypatch):
    # --quick's protocol made smaller (five springs and the clamp, 4 s trains, as
    # tests/workflows/test_open_questions.py's): the variant's path, not the study, is tested
    from rig.workflows import reproduce as rp
    monkeypatch.setattr(rp, "QUICK", rp.Protocol(
        name="small", springs_g_per_mm=(5.0, 20.0, 66.0, 200.0, 1000.0), n_weak=3,
        weak_variants=(3,), partridge_ke_g_per_mm=2.0, partridge_masses_g=(50.0, 1500.0),
        duration_s=4.0, bins_per_band=1))
    out = run_json(capsys, "reproduce", "--quick", "--B2", "0.02", "--out", str(tmp_path))
    assert out["protocol"]["name"] == "small"
    assert out["nonlinearity"]["active"] == ["B2"]
    assert out["protocol"]["nonlinearity"]["active"] == ["B2"]
    assert out["predicted_max_rel_error"]["worst"] is None
    assert "checks_note" in out["nonlinearity"]

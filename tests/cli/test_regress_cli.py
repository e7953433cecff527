"""``rig regress`` on the command line: exit codes, baselines, other engines (issue 8)."""

import json

import pytest

from rig.cli import main


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    d = tmp_path_factory.mktemp("regress")
    assert main(["regress", "--quick", "--integrators", "implicitfast,euler", "--save-baseline",
                 str(d / "base.json"), "--out", str(d / "out"), "--quiet"]) == 0
    return d


@pytest.mark.slow
def test_quick_run_writes_its_outputs_and_a_baseline(baseline):
    assert sorted(p.name for p in (baseline / "out").iterdir()) == [
        "convergence.png", "regress.json", "regress.md"]
    d = json.loads((baseline / "out" / "regress.json").read_text())
    assert d["passed"] and {c["integrator"] for c in d["cells"]} == {"implicitfast", "euler"}
    ran = [c for c in d["cells"] if c["skipped"] is None]
    assert ran and all(c["max_rel_error_discrete"] <= 1e-10 for c in ran)   # round-off
    assert json.loads((baseline / "base.json").read_text())["cells"]
    lever = d["lever_cells"]            # the lever's quick set under implicitfast (no euler map)
    assert len(lever) == 10 and {c["integrator"] for c in lever} == {"implicitfast"}
    assert all(c["passed"] and c["max_rel_error_discrete"] <= 1e-10 for c in lever)  # round-off
    assert "| plantaris lever random | length |" in (baseline / "out" / "regress.md").read_text()


@pytest.mark.slow
def test_an_unchanged_engine_matches_its_baseline(baseline, capsys):
    assert main(["regress", "--quick", "--integrators", "implicitfast,euler", "--baseline",
                 str(baseline / "base.json"), "--json", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["baseline"]["problems"] == []


@pytest.mark.slow
def test_a_moved_figure_fails_against_the_baseline(baseline, tmp_path, capsys):
    base = json.loads((baseline / "base.json").read_text())
    cell = next(c for c in base["cells"] if c["skipped"] is None)
    cell["max_rel_error_continuous"] *= 1.001       # far beyond the 1e-6 relative tolerance
    (tmp_path / "moved.json").write_text(json.dumps(base))
    assert main(["regress", "--quick", "--integrators", "implicitfast,euler", "--baseline",
                 str(tmp_path / "moved.json"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert cell["case"] in err and "baseline" in err


@pytest.mark.slow
def test_a_moved_lever_figure_fails_and_an_old_baseline_is_compared_without_them(
        baseline, tmp_path, capsys):
    base = json.loads((baseline / "base.json").read_text())
    moved = json.loads(json.dumps(base))
    moved["lever_cells"][0]["max_rel_error_continuous"] *= 1.001   # beyond the 1e-6 tolerance
    (tmp_path / "moved.json").write_text(json.dumps(moved))
    assert main(["regress", "--quick", "--integrators", "implicitfast,euler", "--baseline",
                 str(tmp_path / "moved.json"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "baseline: lever plantaris lever sine / implicitfast / dt=2e-05 s" in err
    del base["lever_cells"]                                        # a baseline from before them
    (tmp_path / "old.json").write_text(json.dumps(base))
    assert main(["regress", "--quick", "--integrators", "implicitfast,euler", "--baseline",
                 str(tmp_path / "old.json"), "--json", "--quiet"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["baseline"]["problems"] == []
    assert "baseline: note: the baseline has no lever cells" in out.err


@pytest.mark.slow
def test_lti_is_held_to_the_map_and_to_mujoco_in_every_cell(capsys):
    assert main(["regress", "--quick", "--engine", "lti", "--integrators", "implicitfast,rk4",
                 "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    ran = [c for c in d["cells"] if c["skipped"] is None]
    assert d["engine"] == "lti" and ran
    assert all(c["max_rel_error_discrete"] <= 1e-10 for c in ran)
    assert all(c["max_rel_error_vs_mujoco"] <= 1e-10 for c in ran)
    assert d["lever_cells"] == []          # the lever runs on MuJoCo only


@pytest.mark.parametrize("value,match", [
    ("discrete", "'discrete' is not an integrator the exact map covers"),
    ("ImplicitFast", "'ImplicitFast' is not an integrator"),
    ("implicitfast,", "is not a comma list"),
])
def test_bad_integrator_lists_are_exit_2(value, match, capsys):
    assert main(["regress", "--quick", "--integrators", value, "--quiet"]) == 2
    assert match in capsys.readouterr().err


def test_a_missing_baseline_is_exit_2(tmp_path, capsys):
    assert main(["regress", "--quick", "--baseline", str(tmp_path / "none.json"), "--quiet"]) == 2
    assert "--baseline" in capsys.readouterr().err

"""``rig identify --variants``: the option's checks, the JSON's model_comparison, exit codes."""

import argparse
import json

import pytest

import rig
from rig.cli import main
from rig.errors import ParameterError
from rig.model.nonlinearity import Nonlinearity

MUSCLE = rig.Muscle.from_paper_units(ki=300, kp=80, B=4, C=600, beta=25)


def test_unknown_variant_exits_2_naming_the_option_and_the_allowed(tmp_path, capsys):
    # the option is checked before any input is read (the file does not exist)
    assert main(["identify", str(tmp_path / "none.npz"), "--variants", "kp3,kp4"]) == 2
    err = capsys.readouterr().err
    assert "--variants = 'kp4'" in err
    assert "allowed: ki2, ki3, kp2, kp3, B2, B3, fv-vmax, act-max" in err


def test_variants_with_sysid_or_both_exit_2(tmp_path, capsys):
    for m in ("sysid", "both"):
        assert main(["identify", str(tmp_path / "none.npz"), "--variants", "kp3",
                     "--method", m, "--delay", "0"]) == 2
        assert f"--method {m} is not allowed with --variants" in capsys.readouterr().err


def test_a_sweep_cell_refuses_variants_rather_than_drop_them():
    from rig.cli.identify import library_kwargs
    args = argparse.Namespace(variants="kp3", method="freq")
    with pytest.raises(ParameterError, match="--variants is rig identify's own"):
        library_kwargs(args)


def _save(tmp_path, nl, tag):
    files = []
    for i, ke in enumerate((30.0, 150.0, float("inf"))):
        rec = rig.response(MUSCLE, rig.Load.from_paper_units(ke=ke), duration_s=1.0,
                           seed=700 + i, noise_fraction=0.02, nonlinearity=nl).recording
        files.append(str(rec.save(tmp_path / f"{tag}{i}.npz")))
    return files


@pytest.mark.slow
def test_linear_recordings_exit_0_with_the_comparison_and_its_figure(tmp_path, capsys):
    files = _save(tmp_path, None, "lin")
    out = tmp_path / "o"
    assert main(["identify", *files, "--variants", "kp3", "--json", "--quiet",
                 "--out", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    mc = d["model_comparison"]
    assert mc["picked"] == "linear" and mc["ok"] is True
    assert [r["model"] for r in mc["models"]] == ["linear", "kp3"]
    am = mc["models"][1]
    # five linear parameters, the strength, and each recording's delay offset (identify
    # fitted the delays: --delay auto)
    assert am["n_params"] == 5 + 1 + 3 and set(am["parameters"]) >= {"kp3_g_per_mm3",
                                                                      "ki_g_per_mm"}
    assert (out / "variants.png").stat().st_size > 0
    assert "Which model?" in (out / "report.md").read_text()
    assert "model_comparison" in json.loads((out / "identify.json").read_text())


@pytest.mark.slow
def test_every_model_refused_exits_1(tmp_path, capsys):
    # a stiffening series spring (ki3) that neither the linear model nor kp3 follows
    files = _save(tmp_path, Nonlinearity.from_paper_units(ki3=40.0), "ki3")
    assert main(["identify", *files, "--variants", "kp3", "--json", "--quiet"]) == 1
    captured = capsys.readouterr()
    mc = json.loads(captured.out)["model_comparison"]
    assert mc["ok"] is False and "every model is refused" in mc["verdict"]
    assert all(r["refused_reason"] for r in mc["models"])        # listed, with the reason

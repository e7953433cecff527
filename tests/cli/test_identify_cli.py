"""``rig identify`` on the command line: inputs, options, exit codes, outputs (issue 9)."""

import json

import pytest

from rig import Load, Muscle
from rig.cli import main
from rig.identify import synthetic_recording

from conftest import write_lab_csv

#: A muscle that is not a preset (paper units).
MUSCLE = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)


def lab_csv(path, load, *, seed, noise=0.02, duration=16.0, grams=False, sign=1.0):
    """A lab CSV (time_s, force, stimulus) from the independent exact-model path."""
    r = synthetic_recording(MUSCLE, load, duration_s=duration, seed=seed, noise_fraction=noise)
    return write_lab_csv(path, r, grams=grams, sign=sign, t0_s=0.0, comment=None, fmt="%.12g")


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    d = tmp_path_factory.mktemp("lab")
    lab_csv(d / "ke30.csv", Load.from_paper_units(ke=30), seed=1)
    lab_csv(d / "iso.csv", Load.isometric(), seed=2, grams=True, sign=-1.0)
    (d / "exp.toml").write_text('[[recording]]\nfile = "ke30.csv"\nke = "30"\n\n'
                                '[[recording]]\nfile = "iso.csv"\nke = "inf"\nM = 0\n')
    return d


@pytest.mark.slow
def test_manifest_gives_all_five_parameters_with_intervals(lab, tmp_path, capsys):
    assert main(["identify", str(lab / "exp.toml"), "--json", "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    truth = MUSCLE.to_paper_units()
    for key, name in (("ki_g_per_mm", "ki"), ("kp_g_per_mm", "kp"), ("B_g_s_per_mm", "B"),
                      ("C_g", "C"), ("beta_per_s", "beta")):
        e = d["parameters"][key]
        # 2 % noise on 16 s: the estimates are within 2 % (the Monte Carlo RMS is ~0.1 % at 64 s)
        assert e["value"] == pytest.approx(truth[name], rel=0.02), key
        assert e["ci95"][0] < e["value"] < e["ci95"][1]
    signs = [r["sign"] for r in d["per_recording"]]
    assert sorted(signs) == [-1, 1]                  # the inverted transducer is found
    files = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert {"identify.json", "report.md", "fig2.png", "fig3.png"} <= set(files)


@pytest.mark.slow
def test_same_seed_same_json(lab, capsys):
    outs = []
    for _ in range(2):
        assert main(["identify", str(lab / "exp.toml"), "--json", "--seed", "4", "--quiet"]) == 0
        outs.append(capsys.readouterr().out)
    assert outs[0] == outs[1]


def test_one_elastic_recording_gives_rates_and_G0_only(lab, capsys):
    assert main(["identify", str(lab / "ke30.csv"), "--ke", "30", "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["parameters"]["beta_per_s"]["value"] is None and d["parameters"]["beta_per_s"]["reason"]
    rates = d["per_recording"][0]["rates_per_s"]
    assert len(rates) == 2 and rates[0]["value"] > rates[1]["value"]       # fastest first
    assert d["per_recording"][0]["G0_g_s_per_impulse"]["value"] > 0


def test_fix_beta_makes_one_recording_enough(lab, capsys):
    assert main(["identify", str(lab / "ke30.csv"), "--ke", "30", "--fix", "beta=40",
                 "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["parameters"]["beta_per_s"]["value"] == pytest.approx(40.0)     # held
    # with beta known, the other rate of the pair is alpha (Eq. 9)
    from rig.theory import closed_form as cf
    alpha = d["per_recording"][0]["alpha_per_s"]["value"]
    # 2 % noise on 16 s: the rate is within 2 %
    assert alpha == pytest.approx(cf.alpha(MUSCLE, Load.from_paper_units(ke=30)), rel=0.02)


@pytest.mark.parametrize("argv,match", [
    (["{lab}/ke30.csv"], "ke"),                                   # a lab CSV without --ke
    (["{lab}/nope.csv", "--ke", "30"], "nope.csv"),
    (["{lab}/ke30.csv", "--ke", "30", "--fix", "alpha=3"], "--fix = 'alpha=3'"),
    (["{lab}/ke30.csv", "--ke", "30", "--fix", "beta=-1"], "--fix beta = '-1'"),
    (["{lab}/ke30.csv", "--ke", "30", "--delay", "2 weeks"], "--delay = '2 weeks'"),
    (["{lab}/ke30.csv", "--ke", "0"], "--ke = '0'"),
    (["{lab}/ke30.csv", "--ke", "30", "--seed", "x"], "--seed = 'x'"),
])
def test_bad_input_is_exit_2_naming_it(lab, argv, match, capsys):
    assert main(["identify", *[a.format(lab=lab) for a in argv], "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err


def test_malformed_lab_csvs_are_exit_2(tmp_path, capsys):
    cases = {
        "empty.csv": "",
        "header.csv": "time_s,force_N,stimulus\n",
        "cols.csv": "t,f,s\n0,1,0\n",
        "jitter.csv": "time_s,force_N,stimulus\n" + "".join(
            f"{k * 1e-3 + (2e-4 if k == 50 else 0):.6f},0.1,{k % 7 == 0:d}\n" for k in range(200)),
        "nan.csv": "time_s,force_N,stimulus\n" + "".join(
            f"{k * 1e-3:.6f},{'nan' if k == 9 else 0.1},{k % 7 == 0:d}\n" for k in range(200)),
        "nostim.csv": "time_s,force_N,stimulus\n" + "".join(
            f"{k * 1e-3:.6f},0.1,0\n" for k in range(200)),
        "bad.toml": "[[recording]\nfile = 1\n",
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        assert main(["identify", str(tmp_path / name), "--ke", "30", "--quiet"]) == 2, name
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and name in err[0], (name, err)


@pytest.mark.slow
def test_delay_is_parsed_in_ms_and_s(lab, capsys):
    # the records have no delay: a held 2 ms is a misfit (exit 1 by default), so the fit
    # is asked for anyway and the delay it held read back
    for value in ("2ms", "0.002s", "0.002"):
        assert main(["identify", str(lab / "exp.toml"), "--delay", value, "--json",
                     "--quiet", "--allow-misfit"]) == 0
        assert json.loads(capsys.readouterr().out)["diagnostics"]["delay"] == 0.002


@pytest.mark.slow
def test_method_sysid_fills_parameters_from_mujoco_in_the_loop(tmp_path, capsys, monkeypatch):
    # three loads, 2 s each, 1 % noise: the rig's MuJoCo model through mujoco.sysid
    for name, ld, seed in (("a.csv", Load.from_paper_units(ke=50), 1),
                           ("b.csv", Load.from_paper_units(ke=200), 2),
                           ("c.csv", Load.isometric(), 3)):
        lab_csv(tmp_path / name, ld, seed=seed, noise=0.01, duration=2.0)
    (tmp_path / "m.toml").write_text('[[recording]]\nfile = "a.csv"\nke = 50\n'
                                     '[[recording]]\nfile = "b.csv"\nke = 200\n'
                                     '[[recording]]\nfile = "c.csv"\nke = "inf"\n')
    assert main(["identify", str(tmp_path / "m.toml"), "--method", "sysid", "--delay", "auto",
                 "--quiet"]) == 2                       # sysid needs a given delay
    assert "--method sysid needs a given --delay" in capsys.readouterr().err
    # the command prints what its one library call gives: the call is watched, not repeated
    import rig.identify as ri
    calls, library = [], ri.identify

    def watched(inputs, **kw):
        calls.append((inputs, kw, library(inputs, **kw)))
        return calls[-1][2]
    monkeypatch.setattr(ri, "identify", watched)
    code = main(["identify", str(tmp_path / "m.toml"), "--method", "sysid", "--delay", "0",
                 "--json", "--quiet"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["method"] == "sysid" and "sysid" in d["methods"]
    (inputs, kw, res), = calls
    assert kw["method"] == "sysid" and kw["delay"] == 0.0
    assert [(r.file, r.load) for r in inputs] == [
        (r.file, r.load) for r in ri.load_inputs([str(tmp_path / "m.toml")])]
    assert {k: v for k, v in d.items() if k != "provenance"} == res.to_dict()
    truth = MUSCLE.to_paper_units()
    for key, name in (("ki_g_per_mm", "ki"), ("beta_per_s", "beta"), ("C_g", "C")):
        # 1 % noise on 2 s records: within 3 % (the seed studies give half-widths of ~1 %)
        assert d["parameters"][key]["value"] == pytest.approx(truth[name], rel=0.03), key

"""The linearity meter on the command line: rig response --periods --realisations."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rig.cli import main
from rig.io.recording import Recording

BLA_KEYS = {"bla_gain", "bla_phase_deg", "bla_std", "noise_std", "distortion_std",
            "bla_std_ci_low", "bla_std_ci_high", "noise_std_ci_low", "noise_std_ci_high",
            "distortion_std_ci_low", "distortion_std_ci_high", "bla_gain_ci_low",
            "bla_gain_ci_high", "bla_phase_ci_deg"}
SMALL = ("response", "--engine", "lti", "--duration", "2", "--periods", "2",
         "--realisations", "3")


def run_json(capsys, *argv):
    assert main([*argv, "--json", "--quiet"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_periodic_response_json_figure_and_recording(capsys, tmp_path):
    out = run_json(capsys, *SMALL, "--noise", "1%", "--out", str(tmp_path))
    assert BLA_KEYS <= out.keys()
    n = len(out["frequency_hz"])
    assert n > 10 and all(len(out[k]) == n for k in BLA_KEYS)
    # the BLA is the estimate the response keys show (one estimate, two names)
    np.testing.assert_allclose(out["bla_gain"], out["gain_sim"], rtol=1e-12)
    nd = out["nonlinear_distortion"]
    assert {"detected", "band_hz", "max_ratio_db", "method"} <= nd.keys()
    assert nd["detected"] is False and nd["band_hz"] is None and "Holm" in nd["method"]
    assert out["periodic"] == {"period_s": 2.0, "periods": 2, "realisations": 3,
                               "transient_periods": 1}
    for lo, v, hi in zip(out["noise_std_ci_low"], out["noise_std"], out["noise_std_ci_high"]):
        assert lo <= v <= hi
    names = {p.rsplit("/", 1)[-1] for p in out["files"]}
    assert names == {"response.json", "response.png", "bla.png", "response.npz"}
    assert (tmp_path / "bla.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rec = Recording.load(tmp_path / "response.npz")
    lay = rec.meta["periodic"]
    assert (lay["period_s"], lay["periods"], lay["realisations"]) == (2.0, 2, 3)
    segs = lay["segments"]
    assert len(segs) == 3 * 3 and segs[-1]["stop_sample"] == rec.g_N.size
    assert [(s["realisation"], s["period"]) for s in segs[:3]] == [(0, 0), (0, 1), (0, 2)]
    # the file alone gives the same answer: the layout and the trains are in it
    from rig.workflows.linearity import periodic_response_result
    again = periodic_response_result(rec).to_dict()
    np.testing.assert_allclose(again["distortion_std"], out["distortion_std"], rtol=1e-9)
    assert again["nonlinear_distortion"] == nd


def test_default_response_has_no_periodic_keys(capsys):
    out = run_json(capsys, "response", "--engine", "lti", "--duration", "8")
    assert not (BLA_KEYS & out.keys()) and "nonlinear_distortion" not in out


def test_periodic_text_output_names_the_verdict(capsys):
    assert main([*SMALL, "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "periodic design T 2 s, P 2, M 3; nonlinear distortion not detected" in text


@pytest.mark.parametrize("argv, message", [
    (("--periods", "2"), "--periods needs --realisations too"),
    (("--realisations", "2"), "--realisations needs --periods too"),
    (("--periods", "1", "--realisations", "2"), "--periods = '1' is out of range"),
    (("--periods", "2", "--realisations", "two"), "--realisations = 'two' is not an integer"),
    (("--periods", "2", "--realisations", "2", "--duration", "1"),
     r"--duration = 1 s is too short a period .* allowed: --duration >= 2 s"),
    (("--periods", "2", "--realisations", "2", "--duration", "2.0005"),
     r"period \(--duration\) = 2.0005 s is not a whole number of samples"),
    (("--periods", "2", "--realisations", "2", "--tail", "3"),
     "--tail = '3' does not apply to the periodic design"),
])
def test_periodic_bad_input_is_exit_2_before_work(capsys, tmp_path, argv, message):
    import re
    assert main(["response", "--engine", "lti", *argv, "--out", str(tmp_path / "o"),
                 "--quiet"]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_a_variant_under_the_periodic_design_is_detected(capsys):
    out = run_json(capsys, "response", "--duration", "2", "--periods", "2", "--realisations",
                   "3", "--dt", "1e-4", "--kp3", "0.56", "--noise", "1%")
    nd = out["nonlinear_distortion"]
    assert nd["detected"] is True and nd["band_hz"][0] < nd["band_hz"][1]
    assert out["nonlinearity"]["active"] == ["kp3"]
    assert out["predicted_max_rel_error"] is None and out["predicted_max_rel_error_reason"]


@pytest.mark.parametrize("argv, message", [
    (("--engine", "lti", "--kp3", "0.56"), "--kp3 with --engine lti"),
    (("--friction", "2"), "--friction"),
])
def test_periodic_variant_refusals_are_exit_2(capsys, argv, message):
    assert main(["response", "--duration", "2", "--periods", "2", "--realisations", "2",
                 *argv, "--quiet"]) == 2
    assert message in capsys.readouterr().err


def write_lab_experiment(folder, *, saturate: bool, seed: int, realisations: int = 4,
                         period_s: float = 2.0, periods: int = 2, fs: float = 1000.0):
    """A lab's periodic experiment from an independent generator, one CSV per realisation.

    A two-rate low-pass (rates 13 and 34 1/s, G0 0.3 N*s/impulse) sampled by impulse
    invariance, driven by a Bernoulli lattice train at 20/s repeated periods + 1 times,
    optionally a saturating transducer y_s tanh(y/y_s) (y_s = 2 rms), 1 % noise; and the
    manifest naming them (ke 66 g/mm, period_s, periods, realisation).
    """
    from scipy import signal

    rng = np.random.default_rng(seed)
    p1, p2 = np.exp(-13.0 / fs), np.exp(-34.0 / fs)
    k = 0.3 * 13.0 * 34.0 / 21.0
    n = int(period_s * fs)
    tables = []
    folder.mkdir()
    for m in range(realisations):
        counts = np.tile((rng.random(n) < 20.0 / fs).astype(int), periods + 1)
        y = signal.lfilter([0.0, k * (p1 - p2)], [1.0, -(p1 + p2), p1 * p2], counts * 1.0)
        if saturate:
            y = 2 * np.std(y) * np.tanh(y / (2 * np.std(y)))
        y = y + 0.01 * np.std(y) * rng.standard_normal(y.size)
        name = f"r{m + 1}.csv"
        (folder / name).write_text("time_s,force_N,stimulus\n" + "\n".join(
            f"{i / fs:.4f},{y[i]:.9f},{counts[i]}" for i in range(y.size)) + "\n")
        tables.append(f'[[recording]]\nfile = "{name}"\nke = 66\nperiod_s = {period_s}\n'
                      f"periods = {periods}\nrealisation = {m + 1}\n")
    (folder / "lab.toml").write_text("\n".join(tables))
    return folder / "lab.toml"


@pytest.mark.slow
def test_identify_on_a_lab_s_periodic_files_gives_both_verdicts(capsys, tmp_path):
    verdicts = {}
    for saturate in (False, True):
        # seed 6: a pinned seed of a 5 % test (seed 5's linear set is one of the 5 % false
        # alarms, min p 0.0018 < 0.05/12; the benchmark measures the rate, not this test)
        manifest = write_lab_experiment(tmp_path / f"sat{saturate}", saturate=saturate,
                                        seed=6)
        # saturated with no band free of it, the model does not fit: the answer is asked for
        # anyway (issue 13's lack-of-fit test), the meter's verdicts are what is checked
        out = run_json(capsys, "identify", str(manifest), "--linear-band", "auto",
                       "--allow-misfit")
        recs = out["diagnostics"]["recordings"]
        nds = [r["nonlinear_distortion"] for r in recs]
        assert len({(d["experiment"], d["detected"]) for d in nds}) == 1   # one experiment
        assert nds[0]["realisations"] == 4 and nds[0]["periods"] == 2
        verdicts[saturate] = nds[0]["detected"]
        if nds[0]["detected"]:
            assert any("biased" in m for m in out["diagnostics"]["messages"])
            assert all(r["fit_band_hz"] == nds[0]["linear_band_hz"] for r in recs)
        # four recordings under one load: the shared-beta test runs (and has nothing to find)
        assert out["diagnostics"]["shared_beta"]["verdict"]
    assert verdicts == {False: False, True: True}


def test_identify_refuses_a_manifest_design_it_cannot_use(capsys, tmp_path):
    manifest = write_lab_experiment(tmp_path / "bad", saturate=False, seed=1, realisations=2)
    text = manifest.read_text().replace("periods = 2", "periods = 5", 1)
    manifest.write_text(text)
    assert main(["identify", str(manifest), "--quiet"]) == 2
    assert "one transient period and 5 periods of 2 s need 12000" in capsys.readouterr().err
    manifest.write_text(text.replace("periods = 5", "periods = 2.5", 1))
    assert main(["identify", str(manifest), "--quiet"]) == 2
    assert "periods = 2.5 must be a whole number" in capsys.readouterr().err

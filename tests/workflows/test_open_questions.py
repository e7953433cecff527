"""Tests of ``rig reproduce --open-questions`` and of a variant's estimates (records not at rest).

Golden values: the band ratio and its interval by hand; the paper's-way prediction
from the paper's algebra on the TRUE parameters (closed-form alphas through the
straight line, Eq. 10-11, C by Eq. 14), never from the code's own output; the
local polynomial estimate of a record that does not end at rest against Eq. (7).
The end-to-end study runs once, through ``rig reproduce --quick --open-questions`` with
a small protocol as --quick's (module fixture: the study and the command line's outputs
are tested on the one run); its tests are slow-marked, as is the command-line run with
friction (the same small protocol).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rig.analysis.paper_way import paper_line_method
from rig.analysis.response import FrequencyResponse
from rig.cli import main
from rig.engines import simulate
from rig.errors import ParameterError
from rig.model.params import Load, Muscle, preset
from rig.theory import closed_form as cf
from rig.workflows import reproduce as rp
from rig.workflows.experiments import response_condition, response_result
from rig.workflows.reproduce.estimate import response_result_any_end
from rig.workflows.reproduce.gain_ratio import band_ratio

MUSCLE = preset("plantaris")
#: A small protocol: five springs (three weak, <= 66 g/mm) and isometric, 4 s trains.
SMALL = rp.Protocol(name="small", springs_g_per_mm=(5.0, 20.0, 66.0, 200.0, 1000.0), n_weak=3,
                    weak_variants=(3,), partridge_ke_g_per_mm=2.0,
                    partridge_masses_g=(50.0, 1500.0), duration_s=4.0, bins_per_band=1)
FRICTION = rp.Candidate("pulley friction", "friction", (10.0,), "g")


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """``rig reproduce --quick --open-questions --seed 3`` with the small protocol as --quick's
    and friction as its one candidate: the exit code, the folder and results.json."""
    out = tmp_path_factory.mktemp("open-questions")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rp, "QUICK", SMALL)
        mp.setattr(rp, "QUICK_CANDIDATES", (FRICTION,))
        code = main(["reproduce", "--quick", "--quiet", "--open-questions", "--seed", "3",
                     "--out", str(out)])
    return code, out, json.loads((out / "results.json").read_text())


@pytest.fixture(scope="module")
def study(cli_run):
    """The small study (the control and 10 g of friction), as the command line wrote it: the
    same call as ``rp.run_open_questions(MUSCLE, SMALL, (FRICTION,), seed=3)``, run once for
    this module's study tests and its command-line test."""
    return cli_run[2]["open_questions"]


def _row(study, run, way):
    return next(r for r in study["candidates"] if r["run"] == run and r["predicted_from"] == way)


# ----------------------------------------------------------------------------- the ratio


def test_band_ratio_and_interval_by_hand():
    # 39 local-polynomial bins in the band, measured 0.9 of the prediction, 2 % relative sd
    # per bin: one independent estimate per 13 bins, so 3; half-width 0.9*1.96*0.02/sqrt(3).
    f = np.linspace(0.5, 2.0, 39)
    H = np.full(39, 0.9 + 0j)
    var = np.full(39, 2 * (0.02 * 0.9) ** 2)
    est = FrequencyResponse(f, H, np.ones(39), 3.0, f, f, f, method="local-polynomial",
                            bins=np.arange(39), H_var=var, noise_var=var, dof=10.0)
    r, (lo, hi), n = band_ratio(est, lambda x: np.ones_like(x), (0.5, 2.0))
    half = 0.9 * 1.959963984540054 * 0.02 / math.sqrt(3.0)
    assert n == 39 and r == pytest.approx(0.9, rel=1e-12)
    assert (lo, hi) == (pytest.approx(0.9 - half, rel=1e-12), pytest.approx(0.9 + half, rel=1e-12))


def test_band_ratio_refuses_an_empty_band():
    f = np.array([3.0, 4.0, 5.0])
    est = FrequencyResponse(f, np.ones(3, complex), np.ones(3), 1.0, f, f, f)
    with pytest.raises(ParameterError, match="holds no estimate"):
        band_ratio(est, lambda x: np.ones_like(x), (0.5, 2.0))


def test_candidate_strengths_and_refusals():
    fv = rp.Candidate("force-velocity", "fv_vmax", (1 / 250.0,), "s/mm")
    assert fv.value(1 / 250.0) == pytest.approx(250.0)               # vmax, mm/s
    assert fv.nonlinearity(1 / 250.0).fv_vmax == pytest.approx(0.25)  # m/s
    sat = rp.Candidate("saturation", "act_max", (0.4,), "1/impulse")
    assert sat.nonlinearity(0.4).act_max == pytest.approx(2.5)
    with pytest.raises(ParameterError, match="not a variant"):
        rp.Candidate("x", "ki4", (1.0,), "g/mm^4")
    with pytest.raises(ParameterError, match="values > 0"):
        rp.Candidate("x", "kp3", (0.0,), "g/mm^3")


# ----------------------------------------------------------------------------- records not at rest


def test_a_record_not_at_rest_is_estimated_by_the_local_polynomial_method():
    # The train runs to the record's end (no silent tail): the full-record estimator
    # refuses it; the auto choice takes the local polynomial method, which matches
    # Eq. (7) within 0.5 % over 1-50 Hz (noise-free; the transient is removed to
    # second order, far below that).
    load = Load.from_paper_units(ke=66.0)
    rec = simulate(response_condition(MUSCLE, load, duration_s=8.0, seed=2, tail_s=0.05),
                   engine="lti")
    with pytest.raises(ParameterError, match="too short|still"):
        response_result(rec, 2)
    r = response_result_any_end(rec, 2)
    assert r.estimate.method == "local-polynomial"
    band = r.estimate.band_mask(1.0, 50.0)
    G = cf.G(MUSCLE, load, 2j * np.pi * r.estimate.frequency_hz[band])
    assert np.max(np.abs(r.estimate.H[band] / G - 1.0)) < 5e-3


def test_a_record_at_rest_is_estimated_as_the_linear_path_does():
    rec = simulate(response_condition(MUSCLE, Load.from_paper_units(ke=20.0), duration_s=4.0,
                                      seed=1), engine="lti")
    a, b = response_result(rec, 2), response_result_any_end(rec, 2)
    assert b.estimate.method == "full-record"
    assert np.array_equal(a.estimate.H, b.estimate.H)
    assert np.array_equal(a.estimate.frequency_hz, b.estimate.frequency_hz)
    assert a.fit.alpha_per_s == b.fit.alpha_per_s


# ----------------------------------------------------------------------------- the study


@pytest.mark.slow
def test_control_exact_fit_predicts_the_linear_rig(study):
    # The exact Eq. (9) fit recovers B, kp, ki within ~0.5 % and the rig's gain error is
    # ~0.1 % at dt = 2e-5 s: the ratio is 1 within 2 %.
    row = _row(study, "linear", "exact_fit")
    for k in ("40", "300", "1500"):
        assert row["low_freq_gain_ratio"][k] == pytest.approx(1.0, abs=0.02)
    assert row["reproduces_paper_pattern"] is False     # each interval holds 1


@pytest.mark.slow
def test_control_paper_way_matches_the_papers_algebra(study):
    # The paper's straight line through the closed-form alphas of the weak springs
    # (Eq. 10), ki by Eq. (11), C by Eq. (14); the linear truth's gain over that
    # prediction, band-averaged, is the ratio a noise-free rig must give.
    ke = np.array(SMALL.springs_g_per_mm[:SMALL.n_weak])
    from rig.model import units
    alpha = [cf.alpha(MUSCLE, Load(ke=units.stiffness_to_si(k))) for k in ke]
    pw = paper_line_method(ke, np.array(alpha), cf.alpha(MUSCLE, Load.isometric()))
    t = MUSCLE.to_paper_units()
    C = t["C"] * t["ki"] / (t["kp"] + t["ki"]) * (pw.kp + pw.ki) / pw.ki      # Eq. (14)
    pred = Muscle.from_paper_units(ki=pw.ki, kp=pw.kp, B=pw.B, C=C, beta=t["beta"])
    row = _row(study, "linear", "paper_way")
    f = np.linspace(0.5, 2.0, 200)
    for m in (40.0, 300.0, 1500.0):
        load = Load.from_paper_units(ke=66.0, M=m)
        want = np.mean(np.abs(cf.G(MUSCLE, load, 2j * np.pi * f) / cf.G(pred, load,
                                                                          2j * np.pi * f)))
        # 1 %: the alphas' estimation error (~0.3 %) through the line, and the band's
        # sampling (7 bins of a 6 s record against a fine grid)
        assert row["low_freq_gain_ratio"][f"{m:g}"] == pytest.approx(want, rel=0.01)
        assert want > 1.05          # the paper's line predicts too low a gain here


@pytest.mark.slow
def test_friction_shares_the_sweep_and_only_moves_the_inertial_gains(study):
    # 6 sweep + 3 Fig. 4 conditions for the control, 3 Fig. 4 ones for friction.
    assert study["protocol"]["n_conditions_simulated"] == 6 + 3 + 3
    row = _row(study, "--friction 10", "exact_fit")
    ctrl = _row(study, "linear", "exact_fit")
    assert row["sweep_shared_with_control"] and row["parameters"] == ctrl["parameters"]
    assert all(v == 0.0 for v in row["parameter_shift_vs_control"].values())
    # Coulomb friction opposes the load's motion: the 40 g load moves less, its force too.
    assert row["measured_over_linear_truth"]["40"] < 1.0
    for k in ("40", "300", "1500"):
        lo, hi = row["low_freq_gain_ratio_ci95"][k]
        assert lo < row["low_freq_gain_ratio"][k] < hi
    assert row["reproduces_paper_pattern"] == (row["low_freq_gain_ratio_ci95"]["40"][1] < 1.0
                                               and row["low_freq_gain_ratio_ci95"]["1500"][0]
                                               > 1.0)


@pytest.mark.slow
def test_results_are_json_and_the_report_is_written(study, tmp_path):
    from rig.output.reproduce.open_questions import write_open_questions
    res = {"open_questions": json.loads(json.dumps(study, allow_nan=False))}
    md, png = write_open_questions(res, tmp_path)
    text = md.read_text()
    assert "## Verdict" in text and "fig4-candidates.png" in text and "pulley friction" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert study["band_hz"] == [0.5, 2.0] and study["lack_of_fit"]["available"]
    assert "lack-of-fit p" in text and study["verdict"]["misfit_text"] in text


# ----------------------------------------------------------------------------- lack of fit


@pytest.mark.slow
def test_every_run_reports_identifys_lack_of_fit_p(study):
    # Each run's 9 recordings (6 sweep + 3 Fig. 4) with 1 % noise go to rig identify; both
    # rows of a run (paper's way, exact fit) carry that run's one test.
    for run in ("linear", "--friction 10"):
        a, b = _row(study, run, "paper_way"), _row(study, run, "exact_fit")
        assert a["lack_of_fit"] == b["lack_of_fit"]
        lof = a["lack_of_fit"]
        assert lof["n_recordings"] == 9 and lof["noise_fraction"] == 0.01
        assert 0.0 <= a["lack_of_fit_p"] <= 1.0 and a["lack_of_fit_p"] == lof["p_value"]
        # identify's misfit rule: any of its fits below 0.001 (the joint p is one of them)
        assert lof["rejected"] >= (lof["p_value"] < 1e-3)
        assert lof["warned"] == (lof["rejected"] or not lof["identify_ok"])
        assert len(lof["per_recording_p"]) == 9


@pytest.mark.slow
def test_the_linear_control_passes_the_lack_of_fit_test(study):
    # The linear rig with 1 % noise is the model identify fits: rejecting it would be a
    # false alarm (rate 0.1 % by the test's level); identify's answer is the truth within
    # 3 % (1 % noise on 4 s records: its intervals are ~1 %, and the rig's step error).
    row = _row(study, "linear", "exact_fit")
    lof = row["lack_of_fit"]
    assert lof["rejected"] is False and lof["warned"] is False and lof["joint_converged"]
    t = MUSCLE.to_paper_units()
    for q, v in row["lack_of_fit"]["parameters"].items():
        assert v == pytest.approx(t[q], rel=0.03), q


@pytest.mark.slow
def test_lack_of_fit_of_run_rejects_recordings_no_one_linear_muscle_made():
    # Two linear muscles (beta 13 and 30 /s) on two loads: each recording alone is linear,
    # but no one set of parameters explains both, so the joint test must reject (the
    # channel that reports a misfit, checked without a variant).
    from rig.workflows.reproduce.misfit import lack_of_fit_of_run
    other = Muscle.from_paper_units(**{**MUSCLE.to_paper_units(), "beta": 30.0})
    recs = [simulate(response_condition(mu, ld, duration_s=16.0, seed=s), engine="lti")
            for mu, ld, s in ((MUSCLE, Load.from_paper_units(ke=30.0), 1),
                              (other, Load.isometric(), 2))]
    got = lack_of_fit_of_run(recs, [1, 2])
    assert got["rejected"] is True and got["warned"] is True and got["p_value"] < 1e-3
    same = lack_of_fit_of_run([recs[0], simulate(response_condition(
        MUSCLE, Load.isometric(), duration_s=16.0, seed=2), engine="lti")], [1, 2])
    assert same["rejected"] is False


# ----------------------------------------------------------------------------- the command line


@pytest.mark.parametrize("extra, match", [
    (["--kp3", "1"], "--open-questions"),
    (["--dt", "auto"], "--dt auto"),
    (["--engine", "lti"], "--engine"),
])
def test_open_questions_refuses_before_work(tmp_path, capsys, extra, match):
    out = tmp_path / "oq"
    assert main(["reproduce", "--open-questions", "--quick", "--quiet", "--out", str(out),
                 *extra]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_reproduce_with_friction_runs_on_records_not_at_rest(tmp_path, monkeypatch):
    # 10 g of friction holds the loads displaced: before, the full-record estimator
    # refused the records (exit 2); now the inertial loads' records go to the local
    # polynomial method and the run completes. The small protocol as --quick's: it holds
    # both kinds of load (the 5 g/mm spring, the 40 g mass on 66 g/mm).
    monkeypatch.setattr(rp, "QUICK", SMALL)
    assert main(["reproduce", "--quick", "--quiet", "--friction", "10", "--out",
                 str(tmp_path)]) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    methods = {c["load"]: c["method"] for c in res["protocol"]["estimators"]["per_condition"]}
    assert methods["ke=66 g/mm M=40 g"] == "local-polynomial"
    assert methods["ke=5 g/mm"] == "full-record"        # no friction without a mass


@pytest.mark.slow
def test_reproduce_open_questions_writes_its_outputs(cli_run):
    # The module's run: the reproduction, then the study with one candidate (friction's
    # sweep is shared: 3 more conditions).
    code, out, res = cli_run
    assert code == 0
    oq = res["open_questions"]
    assert [r["run"] for r in oq["candidates"]] == ["linear", "linear", "--friction 10",
                                                    "--friction 10"]
    assert res["protocol"]["duration_s"] == SMALL.duration_s         # --quick's protocol ran
    assert oq["protocol"]["duration_s"] == SMALL.duration_s          # 4 s: under the 10 s cap
    assert rp.open_questions_protocol(rp.DEFAULT).duration_s == 10.0  # 32 s: cut to the cap
    for name in ("open-questions.md", "fig4-candidates.png", "report.md", "fig4.png"):
        assert (out / name).stat().st_size > 0, name

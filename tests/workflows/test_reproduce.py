"""Tests of rig.workflows.reproduce and ``rig reproduce`` (the quick protocol).

Golden values come from the paper's algebra on the TRUE parameters of the
preset (rig.theory.closed_form: Eqs. 9, 11, 14-16, 18-19, 22 and the poles of
Eq. 7), never from the code's own output. The quick protocol runs once
(module fixture, ~15 s on 2 cores); the Partridge slope band is also tried on
muscles beyond the preset (the Table-1 means, a stiff fast muscle and one whose
slopes never settle below 200 Hz).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rig.theory import closed_form as cf
from rig.model import units
from rig.cli import main
from rig.workflows.experiments import response_condition
from rig.model.params import Load, Muscle, preset
from rig.workflows import reproduce as rp
from rig.workflows.reproduce.partridge import _estimate, _log_slope
from rig.engines import simulate

MUSCLE = preset("plantaris")
TABLE1 = preset("table1")
STIFF = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
#: B = 2 g*s/mm puts a real pole at 55 Hz: the slopes are still bending at 200 Hz.
UNSETTLED = Muscle.from_paper_units(ki=500, kp=200, B=2, C=1000, beta=40)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The quick protocol through the CLI: (results.json, out dir)."""
    d = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(d)]) == 0
    return json.loads((d / "results.json").read_text()), d


@pytest.mark.slow
def test_files_written(run):
    res, d = run
    for name in ("results.json", "report.md", "fig2.png", "fig3.png", "fig4.png", "fig5.png",
                 "partridge.png"):
        assert (d / name).stat().st_size > 0, name
    text = (d / "report.md").read_text()
    assert "![Fig. 2](fig2.png)" in text and "| quantity |" in text


@pytest.mark.slow
def test_contract_keys(run):
    res, _ = run
    need = {"fig2": ("ke_g_per_mm", "alpha_per_s", "slope_per_s_per_g_per_mm", "intercept_per_s",
                     "correlation", "alpha_isometric_per_s", "B_g_s_per_mm", "kp_g_per_mm",
                     "ki_g_per_mm", "k_g_per_mm", "B_truth_g_s_per_mm", "B_paper_g_s_per_mm"),
            "fig2_exact": ("B_g_s_per_mm", "kp_g_per_mm", "ki_g_per_mm", "k_g_per_mm"),
            "fig3": ("k_g_per_mm", "C_g", "k_truth_g_per_mm", "C_paper_g"),
            "fig4": ("peak_hz", "peak_closed_form_hz"),
            "fig5": ("period_ms", "period_closed_form_ms"),
            "partridge": ("low_freq_amplitude_ratio", "slope_G", "slope_F"),
            "truth": ("ki_g_per_mm", "kp_g_per_mm", "B_g_s_per_mm", "C_g", "beta_per_s")}
    for section, keys in need.items():
        for k in keys:
            assert k in res[section], f"{section}.{k}"
    for section, key in (("fig4", "peak_hz"), ("fig5", "period_ms")):
        assert set(res[section][key]) == {"40", "300", "1500"}
    assert isinstance(res["fig2"]["alpha_per_s"], list)


@pytest.mark.slow
def test_truth_keys_in_paper_units(run):
    res, d = run
    tr = res["truth"]
    # the paper's names and the preset's values (shared/paper/EQUATIONS.md, Figs. 2-3)
    want = {"ki": 220.0, "kp": 90.0, "B": 4.1, "C": 300.0,
            "beta": MUSCLE.to_paper_units()["beta"]}
    for k, v in want.items():
        assert tr[k] == pytest.approx(v, rel=1e-12), k      # a unit round trip, no more
    for k, suffixed in (("ki", "ki_g_per_mm"), ("kp", "kp_g_per_mm"), ("B", "B_g_s_per_mm"),
                        ("C", "C_g"), ("beta", "beta_per_s")):
        assert tr[suffixed] == tr[k]                         # the suffixed keys stay beside
    text = (d / "report.md").read_text()
    assert ("ki = 220 g/mm, kp = 90 g/mm, B = 4.1 g*s/mm, C = 300 g, beta = 13.05 1/s"
            in text)


@pytest.mark.slow
def test_alpha_matches_eq9(run):
    res, _ = run
    f2 = res["fig2"]
    want = [cf.alpha(MUSCLE, Load(ke=units.stiffness_to_si(k))) for k in f2["ke_g_per_mm"]]
    # 1 %: an 8 s train with single-bin estimates fits alpha to ~0.1 % (engine gain
    # error ~0.1 %); 1 % leaves room for other seeds.
    np.testing.assert_allclose(f2["alpha_per_s"], want, rtol=0.01)
    assert f2["alpha_isometric_per_s"] == pytest.approx(cf.alpha_isometric(MUSCLE), rel=0.01)


@pytest.mark.slow
def test_exact_fit_recovers_truth(run):
    res, _ = run
    ex, tr = res["fig2_exact"], MUSCLE.to_paper_units()
    # 3 %: the target; alpha errors of ~0.1 % propagate to ~0.1-1 %.
    assert ex["B_g_s_per_mm"] == pytest.approx(tr["B"], rel=0.03)
    assert ex["kp_g_per_mm"] == pytest.approx(tr["kp"], rel=0.03)
    assert ex["ki_g_per_mm"] == pytest.approx(tr["ki"], rel=0.03)


@pytest.mark.slow
def test_paper_way_is_biased_high(run):
    """The Eq. (10) line through exact Eq. (9) alphas over the same springs gives the
    golden biased values; the rig reproduces that bias (it is algebra, not noise)."""
    res, _ = run
    f2 = res["fig2"]
    ke = np.array(f2["ke_g_per_mm"][:f2["n_weak"]])
    a = np.array([cf.alpha(MUSCLE, Load(ke=units.stiffness_to_si(k))) for k in ke])
    slope, intercept = np.polyfit(ke, a, 1)
    B, kp = 1 / slope, intercept / slope
    ki = cf.alpha_isometric(MUSCLE) * B - kp
    # 2 %: alpha errors of ~0.1 % amplified by the short lever of three weak springs.
    assert f2["B_g_s_per_mm"] == pytest.approx(B, rel=0.02)
    assert f2["kp_g_per_mm"] == pytest.approx(kp, rel=0.02)
    assert f2["ki_g_per_mm"] == pytest.approx(ki, rel=0.02)
    assert B > 1.1 * MUSCLE.to_paper_units()["B"]            # the bias is large (> 10 %)


@pytest.mark.slow
def test_fig3_k_and_C(run):
    res, _ = run
    k = units.stiffness_from_si(cf.k_effective(MUSCLE))       # Eq. (16)
    # 5 %: the target (Eq. 15 is exact; G0, beta fitted to ~0.1 %).
    assert res["fig3"]["k_g_per_mm"] == pytest.approx(k, rel=0.05)
    assert res["fig3"]["C_g"] == pytest.approx(MUSCLE.to_paper_units()["C"], rel=0.05)


@pytest.mark.slow
def test_fig4_peaks_and_fig5_periods(run):
    res, _ = run
    for m in rp.FIG4_MASSES_G:
        key, load = f"{m:g}", Load.from_paper_units(ke=66, M=m)
        want = cf.resonance_peak_hz(MUSCLE, load)
        got = res["fig4"]["peak_hz"][key]
        if want is None:                                     # 300 g: only a shoulder
            assert got is None
        else:
            # 3 %: the estimate's bins are 0.1 Hz apart, refined by a parabola.
            assert got == pytest.approx(want, rel=0.03)
        per = cf.oscillation_period_s(MUSCLE, load)          # 2 pi / |Im p|
        p = cf.poles(MUSCLE, load)
        dt = res["protocol"]["dt_s"]
        # |p| dt/2: the period is that of the trace's pole pair (rig.features), which a
        # first-order integrator moves by p dt/2 relative (<= 0.4 % here; the spacing of
        # extrema, tilted by the active state's decay, would be off by up to 5 %)
        assert res["fig5"]["period_ms"][key] == pytest.approx(
            1e3 * per, rel=float(np.max(np.abs(p[p.imag > 0]))) * dt / 2)


@pytest.mark.slow
def test_partridge(run):
    res, _ = run
    p = res["partridge"]
    assert p["mass_ratio"] >= 28
    # 2 %: Eq. (18) is the f -> 0 limit; at <= 0.2 Hz the closed form is within 0.3 %.
    assert p["low_freq_amplitude_ratio"] == pytest.approx(1.0, abs=0.02)
    assert p["low_freq_F_grows_with_mass"]
    # 0.2: Eqs. (19), (22) are asymptotes; the closed form over the band is within 0.05.
    assert p["slope_G"] == pytest.approx(-4.0, abs=0.2)
    assert p["slope_F"] == pytest.approx(-2.0, abs=0.2)
    _check_band(MUSCLE, Load.from_paper_units(ke=2, M=max(p["masses_g"])), p)


def _check_band(muscle, heavy_load, p):
    """The band chosen from the recordings is one where the truth is asymptotic."""
    lo, hi = p["slope_band_hz"]
    assert p["slope_band_settled"] and lo in rp.SLOPE_F_LO_CANDIDATES_HZ and hi == 200.0
    f = np.geomspace(1.0, 200.0, 4000)
    s = 2j * np.pi * f
    # 0.05: where the measured curve is straight the closed form's band slope is its
    # asymptote (Eqs. 19, 22) to within the settling tolerance itself
    assert _log_slope(f, np.abs(cf.G(muscle, heavy_load, s)), lo, hi) == pytest.approx(-4, abs=0.05)
    assert _log_slope(f, np.abs(cf.F(muscle, heavy_load, s)), lo, hi) == pytest.approx(-2, abs=0.05)
    # 0.02: the estimate is exact per bin up to the engine's ~0.1-0.5 % gain error,
    # which moves a slope over >= one octave by < 0.01
    assert p["slope_G"] == pytest.approx(p["slope_G_closed_form"], abs=0.02)
    assert p["slope_F"] == pytest.approx(p["slope_F_closed_form"], abs=0.02)


@pytest.fixture(scope="module")
def partridge_recs():
    """Partridge recordings (2 g/mm) of muscles beyond the preset: 4 s trains."""
    spec = {"table1": (TABLE1, (50.0, 1500.0)), "stiff": (STIFF, (50.0, 1500.0)),
            "unsettled": (UNSETTLED, (1500.0,))}
    conds, keys = [], []
    for name, (m, masses) in spec.items():
        for i, mass in enumerate(masses):
            conds.append(response_condition(m, Load.from_paper_units(ke=2.0, M=mass),
                                            duration_s=4.0, seed=10 + i))
            keys.append(name)
    recs = simulate(conds)
    return {name: [r for r, k in zip(recs, keys) if k == name] for name in spec}


@pytest.mark.slow
@pytest.mark.parametrize("name, muscle", [("table1", TABLE1), ("stiff", STIFF)])
def test_partridge_band_from_recordings_beyond_the_preset(partridge_recs, name, muscle):
    recs = partridge_recs[name]
    protocol = rp.Protocol(name="t", springs_g_per_mm=rp.QUICK.springs_g_per_mm, n_weak=3,
                           weak_variants=(3,), partridge_ke_g_per_mm=2.0,
                           partridge_masses_g=(50.0, 1500.0), duration_s=4.0)
    p = rp.analyse_partridge(muscle, protocol, recs)
    _check_band(muscle, recs[1].load, p)
    # the truth only stands beside the estimates: a wrong muscle changes no estimate
    wrong = rp.analyse_partridge(MUSCLE, protocol, recs)
    for k in ("slope_band_hz", "slope_G", "slope_F", "low_freq_amplitude_ratio"):
        assert wrong[k] == p[k], k


@pytest.mark.slow
def test_partridge_band_not_settled_is_said(partridge_recs):
    rec = partridge_recs["unsettled"][0]
    eG, eF = _estimate(rec, rec.g_N), _estimate(rec, rec.f_N)
    band = rp.slope_band_hz(eG.frequency_hz, np.abs(eG.H), np.abs(eF.H))
    assert not band.settled and band.band == (rp.SLOPE_F_LO_CANDIDATES_HZ[-1], 200.0)
    # the closed form agrees: its local slope d log|G| / d log f still changes by more
    # than the tolerance between 100 and 200 Hz (the 55 Hz pole)
    f = np.array([100.0, 100.01, 200.0, 200.02])
    g = np.log(np.abs(cf.G(UNSETTLED, rec.load, 2j * np.pi * f)))
    local = np.diff(g)[::2] / np.diff(np.log(f))[::2]
    assert abs(local[1] - local[0]) > rp.SLOPE_SETTLED_SPREAD


def test_slope_band_rule_on_power_laws():
    f = np.linspace(0.1, 200.0, 2000)
    band = rp.slope_band_hz(f, f ** -4.0, 3.0 * f ** -2.0)
    # a power law is straight everywhere: the lowest candidate, spreads at round-off
    assert band.settled and band.band == (rp.SLOPE_F_LO_CANDIDATES_HZ[0], 200.0)
    assert band.spread_G < 1e-9 and band.spread_F < 1e-9
    # G = 1/(f^2 (f^2 + fc^2)): local slope -2 - 2 f^2/(f^2 + fc^2) by hand, falling
    # with f. A sub-band's fitted slope is a positive-weighted average of the local
    # slopes inside it, so the rule settles no later than the first candidate whose
    # local slopes spread by <= 0.05 (80 Hz) ...
    fc = 10.0
    gain = 1.0 / (f ** 2 * (f ** 2 + fc ** 2))
    band = rp.slope_band_hz(f, gain, f ** -2.0)

    def local(x):
        return -2 - 2 * x ** 2 / (x ** 2 + fc ** 2)
    first_ok = min(lo for lo in rp.SLOPE_F_LO_CANDIDATES_HZ if local(lo) - local(200.0) <= 0.05)
    assert first_ok == 80.0 and band.settled and band.f_lo_hz <= first_ok
    # ... and not at 30 Hz: its 5 sub-bands are 200/30 ** (1/5) = 1.46 wide, so the first
    # one's slope is above local(43.8 Hz) and the last one's below local(137 Hz), which
    # are 0.089 apart
    r = (200.0 / 30.0) ** 0.2
    assert local(30.0 * r) - local(200.0 / r) > 0.05 and band.f_lo_hz > 30.0


# --------------------------------------------------------------------------- report.md's sentences

def _row(q, a, b):
    return {"quantity": q, "rig_paper_way_rel_error": a, "rig_exact_rel_error": b,
            "rig_paper_way": 1.0 + a, "truth": 1.0, "paper_table1": 2.0}


def test_report_says_which_side_of_the_truth_the_paper_way_fell():
    from rig.output.reproduce.report import _measured_gap
    # a made-up row each way: the sentence follows the sign and the ratio of the errors
    assert _measured_gap(_row("kp", 0.30, 0.001)) == (". Here (a) is above the truth, 300 "
                                                       "times as far from it as (b).")
    assert _measured_gap(_row("kp", -0.02, 0.01)) == (". Here (a) is below the truth, 2 "
                                                       "times as far from it as (b).")
    assert _measured_gap(_row("kp", 0.01, 0.01)) == ". Here (a) is above the truth."


def test_report_says_whether_the_bias_grows_with_the_stiffest_spring():
    from rig.output.reproduce.report import _weak_spring_summary

    def cut(ke, ratio, bias):
        return {"ke_max_g_per_mm": ke, "ke_max_over_ki_truth": ratio,
                "bias": dict.fromkeys(("B", "kp", "ki", "k"), bias)}
    rows = [_row("k from alpha (Eq. 16)", 0.5, 0.0), _row("k from G0*beta (Eq. 15)", 0.0, 0.0)]
    grows = _weak_spring_summary([cut(66, 0.3, 0.1), cut(200, 0.9, 0.4)], rows)
    assert "B +10.00 % to +40.00 % (growing with the stiffest spring)" in grows
    assert "stiffest spring 0.3 to 0.9 of ki" in grows
    assert "k = 1.5 g/mm from alpha and 1 g/mm from G0*beta" in grows
    shrinks = _weak_spring_summary([cut(66, 0.3, 0.4), cut(200, 0.9, 0.1)], rows)
    assert "(not growing steadily with the stiffest spring)" in shrinks


@pytest.mark.slow
def test_report_sentences_match_the_run(run):
    res, d = run
    text = (d / "report.md").read_text()
    for row in res["table1"]:
        line = next(ln for ln in text.splitlines() if ln.startswith(f"| {row['quantity']} ("))
        side = "above" if row["rig_paper_way_rel_error"] > 0 else "below"
        assert f"Here (a) is {side} the truth" in line, row["quantity"]
    # no conclusion that the run did not measure (the old fixed text claimed both)
    assert "10-40 %" not in text and "less viscous" not in text

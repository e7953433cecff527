"""Tests of rig.reproduce and ``rig reproduce`` (the quick protocol).

Golden values come from the paper's algebra on the TRUE parameters of the
preset (rig.closed_form: Eqs. 9, 11, 14-16, 18-19, 22 and the poles of
Eq. 7), never from the code's own output. The quick protocol runs once
(module fixture, ~15 s on 2 cores).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rig import closed_form as cf
from rig import units
from rig.cli import main
from rig.errors import ParameterError
from rig.params import Load, preset
from rig import reproduce as rp

MUSCLE = preset("plantaris")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The quick protocol through the CLI: (results.json, out dir)."""
    d = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(d)]) == 0
    return json.loads((d / "results.json").read_text()), d


def test_files_written(run):
    res, d = run
    for name in ("results.json", "report.md", "fig2.png", "fig3.png", "fig4.png", "fig5.png",
                 "partridge.png"):
        assert (d / name).stat().st_size > 0, name
    text = (d / "report.md").read_text()
    assert "![Fig. 2](fig2.png)" in text and "| quantity |" in text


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


def test_alpha_matches_eq9(run):
    res, _ = run
    f2 = res["fig2"]
    want = [cf.alpha(MUSCLE, units.stiffness_to_si(k)) for k in f2["ke_g_per_mm"]]
    # 1 %: an 8 s train with single-bin estimates fits alpha to ~0.1 % (engine gain
    # error ~0.1 %); 1 % leaves room for other seeds.
    np.testing.assert_allclose(f2["alpha_per_s"], want, rtol=0.01)
    assert f2["alpha_isometric_per_s"] == pytest.approx(cf.alpha_isometric(MUSCLE), rel=0.01)


def test_exact_fit_recovers_truth(run):
    res, _ = run
    ex, tr = res["fig2_exact"], MUSCLE.to_paper_units()
    # 3 %: the target; alpha errors of ~0.1 % propagate to ~0.1-1 %.
    assert ex["B_g_s_per_mm"] == pytest.approx(tr["B"], rel=0.03)
    assert ex["kp_g_per_mm"] == pytest.approx(tr["kp"], rel=0.03)
    assert ex["ki_g_per_mm"] == pytest.approx(tr["ki"], rel=0.03)


def test_paper_way_is_biased_high(run):
    """The Eq. (10) line through exact Eq. (9) alphas over the same springs gives the
    golden biased values; the rig reproduces that bias (it is algebra, not noise)."""
    res, _ = run
    f2 = res["fig2"]
    ke = np.array(f2["ke_g_per_mm"][:f2["n_weak"]])
    a = np.array([cf.alpha(MUSCLE, units.stiffness_to_si(k)) for k in ke])
    slope, intercept = np.polyfit(ke, a, 1)
    B, kp = 1 / slope, intercept / slope
    ki = cf.alpha_isometric(MUSCLE) * B - kp
    # 2 %: alpha errors of ~0.1 % amplified by the short lever of three weak springs.
    assert f2["B_g_s_per_mm"] == pytest.approx(B, rel=0.02)
    assert f2["kp_g_per_mm"] == pytest.approx(kp, rel=0.02)
    assert f2["ki_g_per_mm"] == pytest.approx(ki, rel=0.02)
    assert B > 1.1 * MUSCLE.to_paper_units()["B"]            # the bias is large (> 10 %)


def test_fig3_k_and_C(run):
    res, _ = run
    k = units.stiffness_from_si(cf.k_effective(MUSCLE))       # Eq. (16)
    # 5 %: the target (Eq. 15 is exact; G0, beta fitted to ~0.1 %).
    assert res["fig3"]["k_g_per_mm"] == pytest.approx(k, rel=0.05)
    assert res["fig3"]["C_g"] == pytest.approx(MUSCLE.to_paper_units()["C"], rel=0.05)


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
        # 3 %: extrema of dg/dt spaced at the damped period; decay shifts them slightly.
        assert res["fig5"]["period_ms"][key] == pytest.approx(1e3 * per, rel=0.03)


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


def test_gain_peak_finder_on_closed_form():
    f = np.linspace(0.25, 100, 400)
    for m in (40.0, 1500.0):
        load = Load.from_paper_units(ke=66, M=m)
        got = rp.gain_peak_hz(f, np.abs(cf.G(MUSCLE, load, 2j * np.pi * f)))
        # 1 %: 0.25 Hz grid refined by a parabola in log-log.
        assert got == pytest.approx(cf.resonance_peak_hz(MUSCLE, load), rel=0.01)
    assert rp.gain_peak_hz(f, np.abs(cf.G(MUSCLE, Load.from_paper_units(ke=66, M=300),
                                          2j * np.pi * f))) is None


def test_bad_protocol_raises():
    bad = rp.Protocol(name="bad", springs_g_per_mm=(5.0, 20.0, 66.0, 200.0), n_weak=3,
                      weak_variants=(3,), partridge_ke_g_per_mm=2.0,
                      partridge_masses_g=(100.0, 1000.0), duration_s=8.0)
    with pytest.raises(ParameterError, match="factor >= 28"):
        rp.check_protocol(bad)


@pytest.mark.parametrize("argv", [["reproduce", "--quick", "--ki", "-5"],
                                  ["reproduce", "--quick", "--seed", "x"],
                                  ["reproduce", "--quick", "--dt", "0.5"],
                                  ["reproduce", "--quick", "--muscle", "soleus"]])
def test_bad_option_exits_2(argv, tmp_path, capsys):
    argv = argv + ["--out", str(tmp_path / "o")]
    try:
        rc = main(argv)
    except SystemExit as exc:                                # argparse errors
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]


def test_out_required(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--quick"])
    assert exc.value.code == 2

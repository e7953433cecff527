"""report.md of a reproduction: paper / closed form / rig side by side, with reasons.

The numbers all come from the results dict (:func:`rig.workflows.reproduce.analyse`).
"""

from __future__ import annotations

import math
from pathlib import Path

from rig.io.recording import atomic_write


def _f(v, fmt=".4g"):
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, float) and not math.isfinite(v):
        return "-"
    return format(v, fmt)


def _pct(v):
    return "-" if v is None else f"{100 * v:+.2f} %"


def _rel(x, ref):
    """x against ref as a signed percentage (``-`` where either is missing or ref is 0)."""
    return "-" if x is None or ref in (None, 0) else _pct(x / ref - 1)


def _why_fig45(key: str, f4: dict, f5: dict) -> str:
    """Why the Fig. 4-5 numbers of one mass differ, from the numbers themselves."""
    pk_cf, pk, dnf = (f4["peak_closed_form_hz"][key], f4["peak_hz"][key],
                      f4["damped_natural_frequency_hz"][key])
    paper_hz, paper_ms = f4["peak_paper_hz"].get(key), f5["period_paper_ms"].get(key)
    per_cf = f5["period_closed_form_ms"][key]
    out = []
    if pk_cf is None:
        out.append("the closed form has no gain maximum here, only a shoulder"
                   + ("" if pk is None else f", yet the rig found one at {pk:.3g} Hz"))
        if paper_hz is not None and dnf is not None:
            out.append(f"what the paper calls its peak compares with the damped natural "
                       f"frequency, {dnf:.3g} Hz")
    else:
        out.append(f"the closed form peaks at {pk_cf:.3g} Hz"
                   + ("" if dnf is None else
                      f", {'below' if pk_cf < dnf else 'above'} the damped natural frequency "
                      f"{dnf:.3g} Hz (the other poles tilt the curve)")
                   + ("; the rig finds no peak" if pk is None else
                      f"; the rig agrees within {abs(100 * (pk / pk_cf - 1)):.2g} %"))
    if paper_ms is not None and per_cf is not None:
        out.append(f"the paper's {paper_ms:g} ms period is {100 * (paper_ms / per_cf - 1):+.0f} % "
                   f"from 2pi/\\|Im p\\| of this muscle ({per_cf:.3g} ms)")
    if f5["period_ms"][key] is not None and per_cf is not None:
        out.append("the rig's period is that of the pole pair fitted to the simulated twitch")
    return "; ".join(out) + "."


def _measured_gap(row: dict) -> str:
    """What this run measured for one Table 1 row: how far (a) and (b) are from the truth."""
    a, b = row["rig_paper_way_rel_error"], row["rig_exact_rel_error"]
    if a is None or b is None:
        return "."
    side = "above" if a > 0 else "below" if a < 0 else "at"
    ratio = ("" if b == 0 or a == b else
             f", {abs(a / b):.3g} times as far from it as (b)")
    return f". Here (a) is {side} the truth{ratio}."


def _weak_spring_summary(cutoffs: list[dict], table1: list[dict]) -> str:
    """The paper's way against the springs chosen, and the two k's, as this run found them."""
    out, spans = [], []
    if cutoffs:
        lo, hi = (min(v["ke_max_over_ki_truth"] for v in cutoffs),
                  max(v["ke_max_over_ki_truth"] for v in cutoffs))
        for p in ("B", "kp", "ki", "k"):
            biases = [v["bias"][p] for v in sorted(cutoffs, key=lambda v: v["ke_max_g_per_mm"])
                      if v["bias"].get(p) is not None]
            if not biases:
                continue
            grows = all(abs(y) >= abs(x) for x, y in zip(biases, biases[1:]))
            spans.append(f"{p} {_pct(min(biases))} to {_pct(max(biases))}"
                         + ("" if len(biases) < 2 else
                            " (growing with the stiffest spring)" if grows else
                            " (not growing steadily with the stiffest spring)"))
    if spans:
        out.append(f"Eq. (10) is the ke -> 0 limit of Eq. (9). Over the weak-spring choices "
                   f"above (stiffest spring {lo:.3g} to {hi:.3g} of ki), the paper's way "
                   f"was off the truth by: {'; '.join(spans)}.")
    rows = {r["quantity"]: r for r in table1}
    ka, kg = rows.get("k from alpha (Eq. 16)"), rows.get("k from G0*beta (Eq. 15)")
    if ka and kg and ka["rig_paper_way"] is not None and kg["rig_paper_way"] is not None:
        out.append(f"The paper's way gives k = {ka['rig_paper_way']:.4g} g/mm from alpha and "
                   f"{kg['rig_paper_way']:.4g} g/mm from G0*beta on this muscle (truth "
                   f"{_f(ka['truth'])}); the paper's Table 1 has {_f(ka['paper_table1'])} and "
                   f"{_f(kg['paper_table1'])}.")
    return " ".join(out) + "\n"


def report_markdown(res: dict) -> str:
    """The side-by-side report (paper / closed form / rig)."""
    f2, f3, f4, f5, p, tr = (res["fig2"], res["fig3"], res["fig4"], res["fig5"],
                             res["partridge"], res["truth"])
    pr = res["protocol"]
    L = []
    A = L.append
    A("# Reproduction of Bawa, Mannard & Stein (1976)\n")
    A(f"Protocol `{pr['name']}`: {len(pr['springs_g_per_mm'])} external springs "
      f"({_f(pr['springs_g_per_mm'][0])}-{_f(pr['springs_g_per_mm'][-1])} g/mm) plus isometric, "
      f"Poisson trains of {pr['duration_s']:g} s at {pr['rate_hz']:g} impulses/s (seed "
      f"{pr['seed']}) with a {pr['train_tail_s']:.3g} s silent tail, dt = {_dt_text(pr)} "
      f"({pr['integrator']}, engine {pr.get('engine', 'mujoco')}). "
      f"Muscle simulated (the truth): ki = {tr['ki']:.4g} g/mm, "
      f"kp = {tr['kp']:.4g} g/mm, B = {tr['B']:.4g} g*s/mm, "
      f"C = {tr['C']:.4g} g, beta = {tr['beta']:.4g} 1/s. Every rig number is "
      "estimated from the simulated recordings; the closed form is the paper's algebra on the "
      "truth. The paper's Figs. 2-3 numbers are for its one plantaris muscle (the `plantaris` "
      "preset uses them as the truth); Table 1 is the mean of at least eight muscles.\n")
    A(f"All accuracy checks passed: **{res['all_passed']}**.\n")

    A("## Table 1 and Figs. 2-3\n")
    A("| quantity | paper Fig. 2-3 | paper Table 1 | truth / closed form | rig, paper's way (a) "
      "| rig, Eq. (9) fit (b) | why they differ |")
    A("|---|---|---|---|---|---|---|")
    how = {
        "ki": "(a) from B and kp of the weak-spring line (Eq. 10, the ke -> 0 limit of Eq. 9); "
              "(b) from the exact Eq. (9) fit",
        "kp": "(a) the weak-spring line's intercept times its B (Eq. 10); (b) the exact Eq. (9) "
              "fit",
        "B": "(a) 1/slope of the weak-spring line (Eq. 10); (b) the exact Eq. (9) fit",
        "C": "Eq. (14) with the isometric G0 and beta; (a) takes its kp and ki through "
             "(kp + ki)/ki",
        "k from alpha (Eq. 16)": "Eq. (16) from (a)'s or (b)'s kp and ki",
        "k from G0*beta (Eq. 15)": "the line of G0*beta against 1/ke (Eq. 15, exact for a "
                                   "constant beta), the same for (a) and (b)",
    }
    for row in res["table1"]:
        q = row["quantity"]
        A(f"| {q} ({row['unit']}) | {_f(row['paper_fig2_3'])} | {_f(row['paper_table1'])} | "
          f"{_f(row['truth'])} ({_f(row['truth_si'])} {row['si_unit']}) | "
          f"{_f(row['rig_paper_way'])} ({_pct(row['rig_paper_way_rel_error'])}) | "
          f"{_f(row['rig_exact'])} ({_pct(row['rig_exact_rel_error'])}) | "
          f"{how[q]}{_measured_gap(row)} |")
    A("")
    A(f"Fig. 2 line (a) over {f2['weak_rule']}: slope {f2['slope_per_s_per_g_per_mm']:.4f} "
      f"± {f2['slope_se']:.4f} (1/s)/(g/mm) (paper 0.24 ± 0.06; 1/B = "
      f"{f2['slope_truth_per_s_per_g_per_mm']:.4f}), intercept {f2['intercept_per_s']:.3f} ± "
      f"{f2['intercept_se']:.3f} 1/s (paper 21.5 ± 2.0; kp/B = {f2['intercept_truth_per_s']:.3f}), "
      f"correlation {f2['correlation']:.4f} (paper 0.77). "
      f"Isometric alpha {f2['alpha_isometric_per_s']:.3f} 1/s (Eq. 11: "
      f"{f2['alpha_isometric_closed_form_per_s']:.3f}; paper 74.4 ± 2.4). The same line through "
      f"the closed-form alphas gives slope {f2['slope_closed_form_per_s_per_g_per_mm']:.4f} and "
      f"intercept {f2['intercept_closed_form_per_s']:.3f}: the rig's line is "
      f"{_rel(f2['slope_per_s_per_g_per_mm'], f2['slope_closed_form_per_s_per_g_per_mm'])} and "
      f"{_rel(f2['intercept_per_s'], f2['intercept_closed_form_per_s'])} from it, the closed "
      f"form's {_rel(f2['slope_closed_form_per_s_per_g_per_mm'], f2['slope_truth_per_s_per_g_per_mm'])}"
      f" and {_rel(f2['intercept_closed_form_per_s'], f2['intercept_truth_per_s'])} from 1/B and "
      "kp/B.\n")
    A(f"Every alpha of the sweep is within {100 * f2['max_abs_alpha_rel_error']:.3f} % of Eq. (9); "
      f"the betas assigned by constancy spread by {100 * f2['beta_log_spread']:.3f} % "
      f"(alphas {100 * f2['alpha_log_spread']:.0f} %).\n")
    A("### How the paper's way depends on the springs chosen\n")
    A("| weak springs | ke max (g/mm) | ke max / ki | B (bias) | kp (bias) | ki (bias) | "
      "k (bias) | correlation |")
    A("|---|---|---|---|---|---|---|---|")
    for v in f2["weak_cutoffs"]:
        b = v["bias"]
        A(f"| {v['n_weak']} | {v['ke_max_g_per_mm']:g} | {v['ke_max_over_ki_truth']:.3f} | "
          f"{v['B_g_s_per_mm']:.3f} ({_pct(b['B'])}) | {v['kp_g_per_mm']:.1f} ({_pct(b['kp'])}) "
          f"| {v['ki_g_per_mm']:.1f} ({_pct(b['ki'])}) | {v['k_g_per_mm']:.1f} ({_pct(b['k'])}) "
          f"| {v['correlation']:.4f} |")
    A("")
    A(_weak_spring_summary(f2["weak_cutoffs"], res["table1"]))
    A(f"Fig. 3: slope {f3['slope_per_mm']:.5g} 1/mm (kp/C = {f3['slope_truth_per_mm']:.5g}), "
      f"intercept {f3['intercept_per_g']:.5g} 1/g ((kp+ki)/(ki C) = "
      f"{f3['intercept_truth_per_g']:.5g}), k = {f3['k_g_per_mm']:.3f} g/mm (Eq. 16: "
      f"{f3['k_truth_g_per_mm']:.3f}; paper 66). C: {f3['C_method']}; = {f3['C_g']:.2f} g "
      f"(truth {f3['C_truth_g']:g}; paper 300); with (a)'s kp, ki {f3['C_paper_way_g']:.2f} g; "
      f"kp/slope {f3['C_from_slope_g']:.2f} g.\n")
    A("![Fig. 2](fig2.png)\n")
    A("![Fig. 3](fig3.png)\n")

    A("## Figs. 4-5: ke = 66 g/mm with 40, 300 and 1500 g\n")
    A("| mass | paper peak | closed-form peak (Hz) | rig peak (Hz) | damped natural freq. "
      "\\|Im p\\|/2pi (Hz) | paper period (ms) | closed-form period 2pi/\\|Im p\\| (ms) | rig period "
      "(ms) | why they differ |")
    A("|---|---|---|---|---|---|---|---|---|---|")
    for key in f4["peak_hz"]:
        A(f"| {key} g | {f4['peak_paper'][key]} | {_f(f4['peak_closed_form_hz'][key], '.3f')} | "
          f"{_f(f4['peak_hz'][key], '.3f')} ({_pct(f4['peak_rel_error'][key])}) | "
          f"{_f(f4['damped_natural_frequency_hz'][key], '.3f')} | "
          f"{_f(f5['period_paper_ms'][key])} | {_f(f5['period_closed_form_ms'][key], '.2f')} | "
          f"{_f(f5['period_ms'][key], '.2f')} ({_pct(f5['period_rel_error'][key])}) | "
          f"{_why_fig45(key, f4, f5)} |")
    A("")
    A("![Fig. 4](fig4.png)\n")
    A("![Fig. 5](fig5.png)\n")

    A(f"## Partridge's experiment: ke = {p['ke_g_per_mm']:g} g/mm, masses "
      f"{', '.join(f'{m:g}' for m in p['masses_g'])} g (factor {p['mass_ratio']:g})\n")
    A("| quantity | paper (equation) | closed form | rig | why they differ |")
    A("|---|---|---|---|---|")
    A(f"| low-frequency \\|X\\| ratio, largest/smallest mass, mean over "
      f"{p['x_band_hz'][0]:g}-{p['x_band_hz'][1]:g} Hz | 1 (Eq. 18) | "
      f"{p['low_freq_amplitude_ratio_closed_form']:.5f} | {p['low_freq_amplitude_ratio']:.5f} | "
      "Eq. (18) is the f -> 0 limit; at any frequency of the band above 0 the mass term "
      "M s^2 still counts. |")
    A(f"| low-frequency \\|F\\| ratio, mean over {p['f_band_hz'][0]:g}-{p['f_band_hz'][1]:g} Hz | "
      f"grows with M (Eq. 21) | {p['low_freq_F_ratio_closed_form']:.4g} | "
      f"{p['low_freq_F_ratio']:.4g} (grows with M: {p['low_freq_F_grows_with_mass']}) | "
      "F(0) itself does not depend on M; above the zero of Eq. (21) at sqrt(ke/M) the "
      "inertial term M s^2 dominates and F grows with M. |")
    A(f"| high-frequency slope of log\\|G\\|, {p['slope_mass_g']:g} g, {p['slope_band_hz'][0]:g}-"
      f"{p['slope_band_hz'][1]:g} Hz | -4 (Eq. 19) | {p['slope_G_closed_form']:.4f} | "
      f"{p['slope_G']:.4f} | the band is finite: the poles still tilt the curve there. |")
    A(f"| high-frequency slope of log\\|F\\|, same band | -2 (Eq. 22) | "
      f"{p['slope_F_closed_form']:.4f} | {p['slope_F']:.4f} | as for G. |")
    A("")
    sp = p["slope_band_spread"]
    A(f"The slope band was chosen from the recordings, not from the muscle: the "
      f"{p['slope_band_rule']}. Over {p['slope_band_hz'][0]:g}-{p['slope_band_hz'][1]:g} Hz "
      f"they spread by {_f(sp['G'], '.3f')} (G) and {_f(sp['F'], '.3f')} (F)"
      + ("." if p["slope_band_settled"] else
         "; no candidate settled, so the highest was taken and the slopes are not yet "
         "asymptotic.") + "\n")
    A("![Partridge](partridge.png)\n")

    A("## Checks\n")
    A("| check | value | tolerance | passed |")
    A("|---|---|---|---|")
    for k, c in res["checks"].items():
        A(f"| {k} | {_f(c['value'])} | {_f(c['tolerance'])} | {c['passed']} |")
    A("")
    return "\n".join(L)


def write_report(res: dict, out_dir) -> Path:
    """Write ``report.md`` into ``out_dir`` (atomically) and return its path."""
    path = Path(out_dir) / "report.md"
    atomic_write(path, report_markdown(res).encode())
    return path


def _dt_text(pr: dict) -> str:
    """The timestep line: fixed, or chosen per condition by --dt auto."""
    if pr.get("dt_mode") == "auto":
        dts = [c["dt_s"] for c in pr.get("dt_s_per_condition", [])] or [pr["dt_s"]]
        return f"auto ({min(dts):g}-{max(dts):g} s per condition)"
    return f"{pr['dt_s']:g} s"

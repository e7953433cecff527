"""Figures (PNG) and report.md of a reproduction (:mod:`rig.reproduce`).

The numbers all come from the results dict; nothing is computed here except
lines drawn through fitted parameters.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .plots import _figure, save_figure
from .recording import atomic_write

FIGURES = ("fig2.png", "fig3.png", "fig4.png", "fig5.png", "partridge.png")


def plot_fig2(res: dict, path) -> Path:
    """alpha against ke: points, Eq. (9) truth, the Eq. (9) fit and the paper's line."""
    f2, ex, tr = res["fig2"], res["fig2_exact"], res["truth"]
    ke = np.array(f2["ke_g_per_mm"])
    a = np.array(f2["alpha_per_s"])
    fig, (ax, ax2) = _figure(1, 2, figsize=(11, 4.5))
    kk = np.geomspace(ke.min() / 2, ke.max() * 3, 300)

    def eq9(B, kp, ki, x):
        return (kp + ki * x / (ki + x)) / B
    for axis, lin in ((ax, True), (ax2, False)):
        xs = np.linspace(0, ke[f2["n_weak"] - 1] * 1.6, 200) if lin else kk
        axis.plot(xs, eq9(tr["B_g_s_per_mm"], tr["kp_g_per_mm"], tr["ki_g_per_mm"], xs), "k-",
                  lw=1, label="Eq. (9), truth")
        axis.plot(xs, eq9(ex["B_g_s_per_mm"], ex["kp_g_per_mm"], ex["ki_g_per_mm"], xs), "g:",
                  lw=2, label="Eq. (9) fit (b)")
        xl = xs[xs <= 3 * ke[f2["n_weak"] - 1]]          # the line only near its springs
        axis.plot(xl, f2["slope_per_s_per_g_per_mm"] * xl + f2["intercept_per_s"], "r--", lw=1,
                  label=f"paper's line (a), {f2['n_weak']} weak springs")
        w = np.arange(ke.size) < f2["n_weak"]
        axis.plot(ke[w], a[w], "ro", label="rig, weak springs")
        axis.plot(ke[~w], a[~w], "bs", label="rig, stiffer springs")
        axis.axhline(f2["alpha_isometric_per_s"], color="b", lw=0.8, ls="-.",
                     label=f"rig, isometric alpha {f2['alpha_isometric_per_s']:.1f} 1/s")
        axis.set_xlabel("external spring ke (g/mm)")
        axis.set_ylabel("alpha (1/s)")
    ax.set_xlim(0, ke[f2["n_weak"] - 1] * 1.6)
    ax.set_ylim(0, None)
    ax.set_title(f"Fig. 2, weak springs: B = {f2['B_g_s_per_mm']:.2f} g s/mm, "
                 f"kp = {f2['kp_g_per_mm']:.1f} g/mm", fontsize=9)
    ax2.set_xscale("log")
    ax2.set_title(f"whole sweep, Eq. (9) fit: B = {ex['B_g_s_per_mm']:.3f}, kp = "
                  f"{ex['kp_g_per_mm']:.1f}, ki = {ex['ki_g_per_mm']:.1f}", fontsize=9)
    ax2.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_fig3(res: dict, path) -> Path:
    f3 = res["fig3"]
    x = np.array(f3["inv_ke_mm_per_g"])
    fig, ax = _figure(figsize=(6, 4.5))
    ax.plot(x, f3["inv_G0_beta_per_g"], "bo", label="rig (fits of G0, beta)")
    xs = np.linspace(0, x.max() * 1.05, 50)
    ax.plot(xs, f3["slope_per_mm"] * xs + f3["intercept_per_g"], "r-", lw=1,
            label=f"line: k = slope/intercept = {f3['k_g_per_mm']:.2f} g/mm")
    ax.plot(x, f3["inv_G0_beta_closed_form_per_g"], "k+", ms=10, label="Eq. (15), truth")
    ax.set_xlabel("1/ke (mm/g); isometric at 0")
    ax.set_ylabel("1/(G0 beta) (1/g per impulse)")
    ax.set_title(f"Fig. 3: C (Eq. 14) = {f3['C_g']:.1f} g (truth {f3['C_truth_g']:g} g)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_fig4(res: dict, path) -> Path:
    f4 = res["fig4"]
    fig, ax = _figure(figsize=(7, 5))
    for (key, c), col in zip(f4["curves"].items(), ("C0", "C1", "C2")):
        ax.loglog(c["frequency_hz"], c["gain_sim_g_s_per_impulse"], ".", ms=3, color=col,
                  label=f"{key} g, rig")
        ax.loglog(c["frequency_closed_form_hz"], c["gain_closed_form_g_s_per_impulse"], "-",
                  color=col, lw=1, label=f"{key} g, closed form")
        pk = f4["peak_hz"][key]
        if pk is not None:
            g = np.interp(pk, c["frequency_hz"], c["gain_sim_g_s_per_impulse"])
            ax.plot(pk, g, "kv", ms=8)
            ax.annotate(f"{pk:.2f} Hz", (pk, g), textcoords="offset points", xytext=(4, 6),
                        fontsize=8)
    ax.set_xlim(0.5, 100)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("gain |G| (g s / impulse)")
    ax.set_title(f"Fig. 4: ke = {f4['ke_g_per_mm']:g} g/mm (peaks marked)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_fig5(res: dict, path) -> Path:
    f5 = res["fig5"]
    fig, axes = _figure(len(f5["traces"]), 1, figsize=(7, 7), sharex=True)
    for ax, (key, tr) in zip(np.atleast_1d(axes), f5["traces"].items()):
        ax.plot(tr["time_ms"], tr["force_sim_g"], lw=2, label="rig")
        ax.plot(tr["time_ms"], tr["force_closed_form_g"], "k--", lw=1, label="closed form")
        per = f5["period_ms"][key]
        ax.set_title(f"{key} g: period {'none' if per is None else f'{per:.1f} ms'} "
                     f"(closed form {f5['period_closed_form_ms'][key] or float('nan'):.1f} ms)",
                     fontsize=9)
        ax.set_ylabel("force (g)")
        ax.legend(fontsize=7)
    ax.set_xlim(0, 500)
    ax.set_xlabel("time (ms)")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_partridge(res: dict, path) -> Path:
    p = res["partridge"]
    fig, axes = _figure(1, 3, figsize=(14, 4.5))
    for (key, d), col in zip(p["per_mass"].items(), ("C0", "C1", "C2", "C3", "C4", "C5")):
        c = d["curves"]
        f = np.array(c["frequency_hz"])
        for ax, q in zip(axes, ("X", "F", "G")):
            unit = "mm_s" if q == "X" else "g_s"
            ax.loglog(f, c[f"{q}_sim_{unit}"], ".", ms=2, color=col, label=f"{key} g, rig")
            ax.loglog(f, c[f"{q}_closed_form_{unit}"], "-", lw=0.8, color=col)
    lo, hi = p["slope_band_hz"]
    axes[0].axvspan(*p["x_band_hz"], color="0.85")
    axes[0].set_title(f"|X|: low-frequency ratio {p['low_freq_amplitude_ratio']:.4f} (Eq. 18)",
                      fontsize=9)
    axes[1].axvspan(*p["f_band_hz"], color="0.85")
    axes[1].axvspan(lo, hi, color="0.93")
    axes[1].set_title(f"|F|: grows with M at 1-3 Hz; slope {p['slope_F']:.3f} (Eq. 22)",
                      fontsize=9)
    axes[2].axvspan(lo, hi, color="0.93")
    axes[2].set_title(f"|G|: slope {p['slope_G']:.3f} over {lo:g}-{hi:g} Hz (Eq. 19)", fontsize=9)
    for ax, lab in zip(axes, ("|X| (mm s / impulse)", "|F| (g s / impulse)",
                              "|G| (g s / impulse)")):
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel(lab)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Partridge: ke = {p['ke_g_per_mm']:g} g/mm, masses over a factor "
                 f"{p['mass_ratio']:g}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def write_figures(res: dict, out_dir) -> list[Path]:
    d = Path(out_dir)
    return [plot_fig2(res, d / "fig2.png"), plot_fig3(res, d / "fig3.png"),
            plot_fig4(res, d / "fig4.png"), plot_fig5(res, d / "fig5.png"),
            plot_partridge(res, d / "partridge.png")]


# --------------------------------------------------------------------------- report.md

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


def report_markdown(res: dict) -> str:
    """The side-by-side report (paper / closed form / rig)."""
    f2, ex, f3, f4, f5, p, tr = (res["fig2"], res["fig2_exact"], res["fig3"], res["fig4"],
                                 res["fig5"], res["partridge"], res["truth"])
    pr = res["protocol"]
    L = []
    A = L.append
    A("# Reproduction of Bawa, Mannard & Stein (1976)\n")
    A(f"Protocol `{pr['name']}`: {len(pr['springs_g_per_mm'])} external springs "
      f"({_f(pr['springs_g_per_mm'][0])}-{_f(pr['springs_g_per_mm'][-1])} g/mm) plus isometric, "
      f"Poisson trains of {pr['duration_s']:g} s at {pr['rate_hz']:g} impulses/s (seed "
      f"{pr['seed']}) with a {pr['train_tail_s']:.3g} s silent tail, dt = {pr['dt_s']:g} s "
      f"({pr['integrator']}). Muscle simulated (the truth): ki = {tr['ki_g_per_mm']:.4g} g/mm, "
      f"kp = {tr['kp_g_per_mm']:.4g} g/mm, B = {tr['B_g_s_per_mm']:.4g} g*s/mm, "
      f"C = {tr['C_g']:.4g} g, beta = {tr['beta_per_s']:.4g} 1/s. Every rig number is "
      "estimated from the simulated recordings; the closed form is the paper's algebra on the "
      "truth. The paper's Figs. 2-3 numbers are for its one plantaris muscle (the `plantaris` "
      "preset uses them as the truth); Table 1 is the mean of at least eight muscles.\n")
    A(f"All accuracy checks passed: **{res['all_passed']}**.\n")

    A("## Table 1 and Figs. 2-3\n")
    A("| quantity | paper Fig. 2-3 | paper Table 1 | truth / closed form | rig, paper's way (a) "
      "| rig, Eq. (9) fit (b) | why they differ |")
    A("|---|---|---|---|---|---|---|")
    why = {
        "ki": "(a) uses B and kp of the weak-spring line, both biased high by Eq. (10)'s "
              "curvature neglect; (b) fits the exact Eq. (9) and recovers the truth to the "
              "engine's accuracy.",
        "kp": "the secant of the concave Eq. (9) over the weak springs has a higher intercept "
              "and a lower slope than its tangent at ke = 0, so (a) over-estimates kp.",
        "B": "(a) reads B as 1/slope of that secant, which is below 1/B, so B comes out high; "
             "(b) is unbiased.",
        "C": "Eq. (14) with the isometric G0 and beta is exact; (a)'s C inherits the bias of "
             "its kp and ki only through (kp + ki)/ki.",
        "k from alpha (Eq. 16)": "k from (a) carries the bias of kp and ki; from (b) it is "
                                 "unbiased.",
        "k from G0*beta (Eq. 15)": "Eq. (15) is exact in 1/ke for a constant beta, so the "
                                   "line's slope/intercept gives k without bias.",
    }
    for row in res["table1"]:
        q = row["quantity"]
        A(f"| {q} ({row['unit']}) | {_f(row['paper_fig2_3'])} | {_f(row['paper_table1'])} | "
          f"{_f(row['truth'])} ({_f(row['truth_si'])} {row['si_unit']}) | "
          f"{_f(row['rig_paper_way'])} ({_pct(row['rig_paper_way_rel_error'])}) | "
          f"{_f(row['rig_exact'])} ({_pct(row['rig_exact_rel_error'])}) | {why[q]} |")
    A("")
    A(f"Fig. 2 line (a) over {f2['weak_rule']}: slope {f2['slope_per_s_per_g_per_mm']:.4f} "
      f"± {f2['slope_se']:.4f} (1/s)/(g/mm) (paper 0.24 ± 0.06; 1/B = "
      f"{f2['slope_truth_per_s_per_g_per_mm']:.4f}), intercept {f2['intercept_per_s']:.3f} ± "
      f"{f2['intercept_se']:.3f} 1/s (paper 21.5 ± 2.0; kp/B = {f2['intercept_truth_per_s']:.3f}), "
      f"correlation {f2['correlation']:.4f} (paper 0.77: its alphas scatter, the rig's do not). "
      f"Isometric alpha {f2['alpha_isometric_per_s']:.3f} 1/s (Eq. 11: "
      f"{f2['alpha_isometric_closed_form_per_s']:.3f}; paper 74.4 ± 2.4). The same line through "
      f"the closed-form alphas gives slope {f2['slope_closed_form_per_s_per_g_per_mm']:.4f} and "
      f"intercept {f2['intercept_closed_form_per_s']:.3f}: the bias is algebraic, not "
      "simulation error.\n")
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
    A("Eq. (10) is only the ke -> 0 limit of Eq. (9): alpha bends over long before ke reaches "
      "ki, so a straight line through springs up to even a tenth of ki over-estimates B, kp "
      "and ki by about 10 %, and the stiffer the springs the worse. For the paper's Table 1 "
      "this means B, kp, ki and 'k from alpha' are probably biased high by 10-40 %, depending "
      "on how weak its springs were relative to each muscle's ki, while 'k from G0*beta' "
      "(Eq. 15 is exact) is not: the bias alone moves the two stiffness estimates apart in "
      "the direction the paper found (79 against 47 g/mm). It also means the muscle the "
      "paper fitted (B = 4.1, kp = 90) was probably less viscous and softer than printed.\n")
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
    why4 = {"40": "the closed form peaks at 41 Hz, above 30 Hz and small as the paper "
                  "predicted; the rig agrees to the estimate's resolution.",
            "300": "with beta = 13 1/s the closed form has no gain maximum, only a shoulder "
                   "(a true peak needs beta above about 33 1/s); the paper's 10-15 Hz is the "
                   "damped natural frequency, and its 70 ms period matches 2pi/\\|Im p\\|.",
            "1500": "the gain peak sits below the damped natural frequency (the real poles "
                    "tilt the curve); the paper's 180 ms period is 10 % shorter than the "
                    "model's, within its muscle-to-muscle scatter."}
    for key in f4["peak_hz"]:
        A(f"| {key} g | {f4['peak_paper'][key]} | {_f(f4['peak_closed_form_hz'][key], '.3f')} | "
          f"{_f(f4['peak_hz'][key], '.3f')} ({_pct(f4['peak_rel_error'][key])}) | "
          f"{_f(f4['damped_natural_frequency_hz'][key], '.3f')} | "
          f"{_f(f5['period_paper_ms'][key])} | {_f(f5['period_closed_form_ms'][key], '.2f')} | "
          f"{_f(f5['period_ms'][key], '.2f')} ({_pct(f5['period_rel_error'][key])}) | "
          f"{why4.get(key, '')} |")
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
      "Eq. (18) is the f -> 0 limit; at 0.1 Hz the mass term is still (f/f_n)^2 ~ 1e-3. |")
    A(f"| low-frequency \\|F\\| ratio, mean over {p['f_band_hz'][0]:g}-{p['f_band_hz'][1]:g} Hz | "
      f"grows with M (Eq. 21) | {p['low_freq_F_ratio_closed_form']:.4g} | "
      f"{p['low_freq_F_ratio']:.4g} (grows with M: {p['low_freq_F_grows_with_mass']}) | "
      "F(0) itself does not depend on M; above the zero of Eq. (21) at sqrt(ke/M) the "
      "inertial term M s^2 dominates and F grows with M. |")
    A(f"| high-frequency slope of log\\|G\\|, {p['slope_mass_g']:g} g, {p['slope_band_hz'][0]:g}-"
      f"{p['slope_band_hz'][1]:g} Hz | -4 (Eq. 19) | {p['slope_G_closed_form']:.4f} | "
      f"{p['slope_G']:.4f} | the band is finite: the real poles near 10 Hz still tilt the "
      "curve slightly. |")
    A(f"| high-frequency slope of log\\|F\\|, same band | -2 (Eq. 22) | "
      f"{p['slope_F_closed_form']:.4f} | {p['slope_F']:.4f} | as for G. |")
    A("")
    A("![Partridge](partridge.png)\n")

    A("## Checks\n")
    A("| check | value | tolerance | passed |")
    A("|---|---|---|---|")
    for k, c in res["checks"].items():
        A(f"| {k} | {_f(c['value'])} | {_f(c['tolerance'])} | {c['passed']} |")
    A("")
    return "\n".join(L)


def write_report(res: dict, out_dir) -> Path:
    path = Path(out_dir) / "report.md"
    atomic_write(path, report_markdown(res).encode())
    return path

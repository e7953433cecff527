"""Figures (PNG) of a reproduction, drawn from its results dict.

The numbers all come from the results dict (:func:`rig.workflows.reproduce.analyse`);
nothing is computed here except lines drawn through fitted parameters.
Paper units on every axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rig.output.plots import save_figure, subplots

FIGURES = ("fig2.png", "fig3.png", "fig4.png", "fig5.png", "partridge.png")


def plot_fig2(res: dict, path) -> Path:
    """alpha against ke: points, Eq. (9) truth, the Eq. (9) fit and the paper's line."""
    f2, ex, tr = res["fig2"], res["fig2_exact"], res["truth"]
    ke = np.array(f2["ke_g_per_mm"])
    a = np.array(f2["alpha_per_s"])
    fig, (ax, ax2) = subplots(1, 2, figsize=(11, 4.5))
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
    """1/(G0 beta) against 1/ke with the Eq. (15) line and the truth."""
    f3 = res["fig3"]
    x = np.array(f3["inv_ke_mm_per_g"])
    fig, ax = subplots(figsize=(6, 4.5))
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
    """Estimated and closed-form gain curves of the Fig. 4 loads, peaks marked."""
    f4 = res["fig4"]
    fig, ax = subplots(figsize=(7, 5))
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
    """Simulated and closed-form twitches of the Fig. 5 loads, with their periods."""
    f5 = res["fig5"]
    fig, axes = subplots(len(f5["traces"]), 1, figsize=(7, 7), sharex=True)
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
    """|X|, |F|, |G| of the Partridge masses, with the bands used."""
    p = res["partridge"]
    fig, axes = subplots(1, 3, figsize=(14, 4.5))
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
    """Write the five PNGs (:data:`FIGURES`) into ``out_dir``; returns their paths."""
    d = Path(out_dir)
    return [plot_fig2(res, d / "fig2.png"), plot_fig3(res, d / "fig3.png"),
            plot_fig4(res, d / "fig4.png"), plot_fig5(res, d / "fig5.png"),
            plot_partridge(res, d / "partridge.png")]

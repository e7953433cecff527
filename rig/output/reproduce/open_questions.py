"""open-questions.md and fig4-candidates.png of ``rig reproduce --open-questions``.

Drawn from results.json's ``open_questions`` section
(:func:`rig.workflows.reproduce.open_questions.run_open_questions`); nothing
is computed here but the text. Paper units (g*s per impulse, Hz, g/mm).
"""

from __future__ import annotations

from pathlib import Path

from rig.io.recording import atomic_write
from rig.output.plots import save_figure, subplots

OPEN_QUESTIONS_FILES = ("open-questions.md", "fig4-candidates.png")
_MASSES = ("40", "300", "1500")
_COLOURS = {"40": "tab:blue", "300": "tab:green", "1500": "tab:red"}
_WAY_TEXT = {"paper_way": "paper's way", "exact_fit": "exact Eq. (9) fit"}


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:+.1f} %"


def ratio_text(row: dict, key: str, digits: int = 4) -> str:
    """A row's ratio at one mass with its 95 % interval, ``1.0000 [0.9980, 1.0010]``."""
    r, ci = row.get("low_freq_gain_ratio"), row.get("low_freq_gain_ratio_ci95")
    if not r:
        return "–"
    return f"{r[key]:.{digits}f} [{ci[key][0]:.{digits}f}, {ci[key][1]:.{digits}f}]"


def lack_of_fit_text(row: dict) -> str:
    """The run's lack-of-fit p-value, bold where rig identify would have exited 1."""
    p = row.get("lack_of_fit_p")
    if p is None:
        return "–"
    text = f"{p:.2g}"
    lof = row.get("lack_of_fit") or {}
    text += "" if lof.get("joint_converged", True) else " (no joint fit)"
    return f"**{text}**" if lof.get("warned") else text


def _strength(row: dict) -> str:
    if row["variant"] is None:
        return "0"
    return f"{row['strength']:.4g} {row['strength_unit']} (`{row['option']} {row['value_paper_units']:g}`)"


def _candidate_lines(rows: list) -> list[str]:
    """One bullet per candidate: its ratios per strength both ways, and its parameter shift."""
    names = list(dict.fromkeys(r["name"] for r in rows))
    out = []
    for name in names:
        mine = [r for r in rows if r["name"] == name and r.get("low_freq_gain_ratio")]
        if not mine:
            out.append(f"- **{name}**: no prediction (see the table above).")
            continue
        parts = []
        for way in ("exact_fit", "paper_way"):
            got = [r for r in mine if r["predicted_from"] == way]
            vals = ", ".join(
                (f"{r['value_paper_units']:g}: " if r["variant"] else "")
                + f"{r['low_freq_gain_ratio']['40']:.3f} / {r['low_freq_gain_ratio']['1500']:.3f}"
                + (" (pattern)" if r["reproduces_paper_pattern"] else "") for r in got)
            parts.append(f"{_WAY_TEXT[way]} {vals}")
        strongest = [r for r in mine if r["predicted_from"] == "exact_fit"][-1]
        sh = (strongest.get("parameter_bias_vs_truth") if strongest["variant"] is None
              else strongest.get("parameter_shift_vs_control")) or {}
        what = "bias against the truth" if strongest["variant"] is None else (
            f"at {strongest['option']} {strongest['value_paper_units']:g} the exact fit's "
            "parameters move")
        hits = [r for r in mine if r["reproduces_paper_pattern"]]
        verdict = ("reproduces the pattern: " + ", ".join(
            f"{r['option'] or 'strength'} {r['value_paper_units'] or 0:g} ({_WAY_TEXT[r['predicted_from']]})"
            for r in hits) if hits else "does not reproduce the pattern")
        opt = f" (`{mine[0]['option']}`)" if mine[0]["option"] else ""
        out.append(f"- **{name}**{opt}: 40 g / 1500 g ratios, " + "; ".join(parts) + f". {what}: "
                   + ", ".join(f"{q} {_pct(sh.get(q))}" for q in ("ki", "kp", "B", "C", "beta"))
                   + f". It {verdict}.")
    return out


def open_questions_markdown(res: dict) -> str:
    """The study's report (see the module docstring); ``res``: results.json's dict."""
    oq = res["open_questions"]
    pr = oq["protocol"]
    rows = oq["candidates"]
    L = []
    A = L.append
    A("# The paper's open question: Fig. 4's low-frequency gains\n")
    A(f"*{oq['question']}.* Each candidate cause is switched on in the rig, the paper's protocol is "
      f"run on it (elastic sweep {pr['springs_g_per_mm'][0]:g}-{pr['springs_g_per_mm'][-1]:g} "
      f"g/mm plus isometric, then Fig. 4's {', '.join(f'{m:g}' for m in pr['fig4_masses_g'])} g "
      f"on {pr['fig4_ke_g_per_mm']:g} g/mm; Poisson trains of {pr['duration_s']:g} s at "
      f"{pr['rate_hz']:g}/s, seed {pr['seed']}, {pr['trains']}; dt = {pr['dt_s']:g} s, "
      f"{pr['integrator']}, engine {pr['engine']}), B, kp, ki, C and beta are estimated from "
      "that rig's own sweep recordings two ways, and Fig. 4's measured gains are divided by "
      "the linear model's prediction with them.\n")
    A(f"- **Band:** {oq['band_hz'][0]:g}-{oq['band_hz'][1]:g} Hz: {oq['band_reason']}.")
    A(f"- **Ratio:** {oq['ratio']}.")
    A(f"- **95 % interval:** {oq['ci95_source']}.")
    A(f"- **Pattern:** {oq['pattern_rule']}.")
    lof = oq["lack_of_fit"]
    A("- **Lack of fit:** " + (f"{lof['test']}; {lof['rule']} (`lack_of_fit_p` per row; "
                               f"{lof['why_noise']})." if lof["available"]
                               else f"not available: {lof['reason']}."))
    A(f"- {pr['friction_sweep']}.\n")
    A("## Verdict\n")
    A(oq["verdict"]["text"] + ".\n")
    if oq["verdict"].get("misfit_text"):
        A(oq["verdict"]["misfit_text"] + ".\n")
    A("### Candidate by candidate\n")
    A("Ratios at 40 g and 1500 g (measured / predicted; the paper saw 40 g below 1 and "
      "1500 g above), the exact Eq. (9) fit's and the paper's way's, for each strength; and "
      "how the strongest strength moves the parameters the exact fit identifies.\n")
    for line in _candidate_lines(rows):
        A(line)
    A("")
    A("## Ratios (measured / predicted, mean over the band, [95 % interval])\n")
    A("| candidate | strength | predicted from | 40 g | 300 g | 1500 g | pattern | "
      "lack-of-fit p |")
    A("|---|---|---|---|---|---|---|---|")
    for r in rows:
        A(f"| {r['name']} | {_strength(r)} | {_WAY_TEXT[r['predicted_from']]} | "
          + " | ".join(ratio_text(r, k) for k in _MASSES)
          + f" | {'**yes**' if r['reproduces_paper_pattern'] else 'no'} | {lack_of_fit_text(r)} |")
    A("")
    A("## What each candidate does to the measured gains and to the identified parameters\n")
    A("Measured gain over the simulated muscle's own linear gain (its linear coefficients, "
      "Eq. 7), mean over the band; and the parameters identified from the sweep, relative to "
      "the control's identified the same way (the candidate's bias; the control's own bias "
      "against the truth is in its row).\n")
    A("| candidate | strength | way | measured/linear 40 g | 1500 g | ki | kp | B | C | beta |")
    A("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ml = r.get("measured_over_linear_truth") or {}
        sh = (r.get("parameter_bias_vs_truth") if r["variant"] is None
              else r.get("parameter_shift_vs_control")) or {}
        tag = " (vs truth)" if r["variant"] is None else ""
        A(f"| {r['name']} | {_strength(r)} | {_WAY_TEXT[r['predicted_from']]}{tag} | "
          f"{ml.get('40', float('nan')):.4f} | {ml.get('1500', float('nan')):.4f} | "
          + " | ".join(_pct(sh.get(q)) for q in ("ki", "kp", "B", "C", "beta")) + " |")
    A("")
    errs = [r for r in rows if r.get("error")]
    if errs:
        A("Runs without a prediction: " + "; ".join(f"{r['run']} ({r['predicted_from']}): "
                                                    f"{r['error']}" for r in errs) + "\n")
    A("## Figure\n")
    A("![Fig. 4 under each candidate](fig4-candidates.png)\n")
    A("Each panel: one candidate at its strongest strength; solid, Fig. 4's gains estimated "
      "from the rig's recordings; dashed, the linear prediction from the exact Eq. (9) fit; "
      "dotted, from the paper's straight line. Last panel: the 40 g and 1500 g ratios of every "
      "run with their 95 % intervals.\n")
    return "\n".join(L)


def plot_fig4_candidates(res: dict, path) -> Path:
    """Fig. 4's gains under each candidate beside the linear predictions, and the ratios."""
    oq = res["open_questions"]
    rows, curves = oq["candidates"], oq["curves"]
    runs = []                                             # strongest run of each candidate
    for r in rows:
        if r["predicted_from"] != "exact_fit":
            continue
        if runs and runs[-1]["name"] == r["name"]:
            runs[-1] = r
        else:
            runs.append(r)
    n = len(runs) + 1
    ncol = 4
    nrow = -(-n // ncol)
    fig, axes = subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    flat = list(axes.ravel())
    for ax, r in zip(flat, runs):
        c = curves[r["run"]]
        for k in _MASSES:
            m = c["measured"][k]
            ax.plot(m["frequency_hz"], m["gain_g_s_per_impulse"], "-", color=_COLOURS[k], lw=1.2,
                    label=f"{k} g, rig")
            for way, ls in (("exact_fit", "--"), ("paper_way", ":")):
                p = c["predicted"].get(way)
                if p:
                    ax.plot(p["frequency_hz"], p[k], ls, color=_COLOURS[k], lw=1)
        ax.axvspan(*oq["band_hz"], color="0.9", zorder=0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(0.3, 100.0)
        ax.set_title(r["name"] if r["variant"] is None else
                     f"{r['name']}: {r['option']} {r['value_paper_units']:g}", fontsize=9)
        ax.set_xlabel("frequency (Hz)", fontsize=8)
        ax.set_ylabel("gain (g s / impulse)", fontsize=8)
        ax.tick_params(labelsize=7)
    flat[0].legend(fontsize=7, loc="lower left")
    ax = flat[len(runs)]
    for i, r in enumerate(rows):
        if not r.get("low_freq_gain_ratio"):
            continue
        off = -0.15 if r["predicted_from"] == "paper_way" else 0.15
        for k, mk in (("40", "o"), ("1500", "s")):
            v, ci = r["low_freq_gain_ratio"][k], r["low_freq_gain_ratio_ci95"][k]
            ax.errorbar(i // 2 + off, v, yerr=[[v - ci[0]], [ci[1] - v]], fmt=mk,
                        color=_COLOURS[k], mfc="none" if off < 0 else _COLOURS[k], ms=4, lw=0.8)
    ax.axhline(1.0, color="k", lw=0.8)
    labels = [r["run"] for r in rows if r["predicted_from"] == "exact_fit"]
    ax.set_xticks(range(len(labels)))
    ax.set_xticklabels(labels, rotation=70, fontsize=6)
    ax.set_ylabel("measured / predicted, band mean", fontsize=8)
    ax.set_title("40 g (o) and 1500 g (s); open: paper's way", fontsize=9)
    for extra in flat[len(runs) + 1:]:
        extra.set_visible(False)
    fig.tight_layout()
    return save_figure(fig, path)


def write_open_questions(res: dict, out_dir) -> list[Path]:
    """Write open-questions.md and fig4-candidates.png into ``out_dir`` (atomically)."""
    out_dir = Path(out_dir)
    md = out_dir / OPEN_QUESTIONS_FILES[0]
    atomic_write(md, open_questions_markdown(res).encode())
    return [md, plot_fig4_candidates(res, out_dir / OPEN_QUESTIONS_FILES[1])]

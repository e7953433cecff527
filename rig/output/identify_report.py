"""identify.json, report.md and the figures of an identification.

:func:`write_outputs` writes into a folder the caller gives (the CLI stages
it and moves it into place): ``identify.json`` (the ``--json`` object),
``report.md`` (tables and the figures), one ``recording_<i>.png`` per
recording (gain and phase of the local-polynomial estimate with its 95 %
band, the phase only where it is known, :func:`supported_phase`; the
recording's own Eq. (8) fit and the joint model), ``fig2.png``
(alpha against ke with the joint model's Eq. (9) and the paper's line) and
``fig3.png`` (``1/(G0 beta)`` against ``1/ke``, Eq. 15). The numbers never
depend on matplotlib; figures are drawn from the result only.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from rig.theory import closed_form as cf
from rig.model import units
from rig.model.params import Load
from rig.errors import ParameterError

__all__ = ["PHASE_CI_MAX_DEG", "render_markdown", "supported_phase", "write_outputs"]

#: The per-recording figure draws the estimate's phase where its 95 % half-width
#: is at most this, deg (the half-width is t * sd of the relative error of H, in
#: radians: 45 deg is a 95 % relative error of 0.79).
PHASE_CI_MAX_DEG = 45.0

_LABELS = {"ki_g_per_mm": "ki (g/mm)", "kp_g_per_mm": "kp (g/mm)",
           "B_g_s_per_mm": "B (g*s/mm)", "C_g": "C (g)", "beta_per_s": "beta (1/s)",
           "k_g_per_mm": "k (g/mm)"}


def _fmt(e: dict | None) -> str:
    if not isinstance(e, dict) or e.get("value") is None:
        return "-- (" + (e or {}).get("reason", "n/a") + ")" if isinstance(e, dict) else "--"
    v = e["value"]
    if e.get("ci95"):
        return f"{v:.5g} [{e['ci95'][0]:.5g}, {e['ci95'][1]:.5g}]"
    return f"{v:.5g}" + (" (fixed)" if e.get("fixed") else "")


def render_markdown(d: dict, figures: list[str], truth: dict | None = None) -> str:
    """report.md from the result's dictionary and the figure file names.

    ``truth`` (paper units, keys as in ``parameters``), where the recordings
    are simulations that carry one, adds a column: for comparison only.
    """
    lines = ["# Identification report", "",
             f"Method: `{d['method']}`; answer given: "
             f"{'yes' if d['diagnostics']['ok'] else 'NO (see diagnostics)'}; seed "
             f"{d['diagnostics']['seed']}; delay {d['diagnostics']['delay']}.", ""]
    names = list(d["methods"])
    extra = " truth (stored in the files; not used) |" if truth else ""
    lines += ["## Parameters (95 % intervals)", "",
              "| parameter | " + " | ".join(names) + " | paper's way |" + extra,
              "|---|" + "---|" * (len(names) + 1 + bool(truth))]
    pw = d.get("paper_way") or {}
    for key, label in _LABELS.items():
        row = [_fmt(d["methods"][n]["parameters"][key]) for n in names]
        pkey = {"k_g_per_mm": "k_g_per_mm"}.get(key, key)
        pv = pw.get(pkey) if pw.get("available") else None
        row.append(_fmt(pv) if isinstance(pv, dict) else "--")
        if truth:
            row.append(f"{truth[key]:.5g}")
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    if pw.get("available") and isinstance(pw.get("k_from_G0_beta_g_per_mm"), dict):
        lines += ["", f"Paper's Fig. 3 (Eq. 15): k = "
                      f"{pw['k_from_G0_beta_g_per_mm']['value']:.5g} g/mm. "
                      "The straight line of Fig. 2 is the weak-spring limit of Eq. (9) and is "
                      "biased; the joint fit of the exact model is the answer."]
    lines += ["", "## Loads used", "", d["loads_used"]["reason"], "",
              "## Per recording", "",
              "| file | ke (g/mm) | M (g) | D (g*s/mm) | rates (1/s) | alpha | beta | "
              "G0 (g*s/impulse) | coherence | sign |", "|---|" + "---|" * 9]
    for r in d["per_recording"]:
        ke = "inf" if r["isometric"] else f"{r['ke_g_per_mm']:.4g}"
        rates = "; ".join(_fmt(x) for x in r["rates_per_s"])
        lines.append(f"| {r['file']} | {ke} | {r['M_g']:.4g} | {r['D_g_s_per_mm']:.4g} | "
                     f"{rates} | {_fmt(r['alpha_per_s'])} | {_fmt(r['beta_per_s'])} | "
                     f"{_fmt(r['G0_g_s_per_impulse'])} | {r['coherence_mean']:.3f} | "
                     f"{r['sign']:+d} |")
    msgs = d["diagnostics"].get("messages") or []
    lines += ["", "## Diagnostics", ""] + ([f"- {m}" for m in msgs] or ["- none"])
    for n in names:
        j = d["methods"][n]["diagnostics"].get("joint")
        if j:
            lines.append(f"- {n}: joint fit {'converged' if j['converged'] else 'FAILED'}, "
                         f"cond(J^T J) = {j['cond_JtJ']:.3g}, residual variance "
                         f"{j['residual_variance']:.4g} (dof {j['dof']})")
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(lines)


def _truth(result) -> dict | None:
    """The simulated muscle the recordings carry, if they all carry the same one."""
    ts = [a.rec.truth for a in result.analyses]
    if not ts or any(t is None for t in ts) or any(t != ts[0] for t in ts):
        return None
    p = ts[0].to_paper_units()
    return {"ki_g_per_mm": p["ki"], "kp_g_per_mm": p["kp"], "B_g_s_per_mm": p["B"],
            "C_g": p["C"], "beta_per_s": p["beta"],
            "k_g_per_mm": units.stiffness_from_si(cf.k_effective(ts[0]))}


def supported_phase(spectrum, reference=None) -> tuple[np.ndarray, np.ndarray]:
    """The estimate's phase where the data support it, in degrees, never walking off.

    Where noise dominates (low coherence) the phase of ``H`` is uniform on
    the circle, and unwrapping it over every bin walks off by thousands of
    degrees. A bin is shown where its 95 % half-width ``phase_ci_deg`` is at
    most :data:`PHASE_CI_MAX_DEG`, as the gain's interval band shows where the
    gain is known. With a ``reference`` (a fitted model's response at the same
    frequencies) each shown bin is the reference's unwrapped phase plus the
    estimate's difference from it, wrapped to +-180 deg: one bad bin cannot
    shift the rest. Without one, the shown bins are unwrapped in order (two
    of them differ by the response's change plus, at 95 %, at most 90 deg).

    Parameters
    ----------
    spectrum : rig.analysis.response.FrequencyResponse
        A recording's estimate (``H``, ``phase_ci_deg``).
    reference : array_like of complex, optional
        A model's response at ``spectrum.frequency_hz``.

    Returns
    -------
    phase_deg : numpy.ndarray
        Phase, degrees; NaN where not shown.
    shown : numpy.ndarray of bool
        The bins shown.
    """
    ci = np.asarray(spectrum.phase_ci_deg, dtype=float)
    H = np.asarray(spectrum.H)
    shown = np.isfinite(ci) & (ci <= PHASE_CI_MAX_DEG) & np.isfinite(H)
    phase = np.full(H.shape, np.nan)
    if reference is not None:
        ref = np.asarray(reference, dtype=complex)
        shown &= np.isfinite(ref) & (ref != 0)
        if shown.any():
            base = np.unwrap(np.angle(ref))
            phase[shown] = np.degrees(base[shown] + np.angle(H[shown] / ref[shown]))
    elif shown.any():
        phase[shown] = np.degrees(np.unwrap(np.angle(H[shown])))
    return phase, shown


def _figures(result, folder: Path) -> list[str]:
    from rig.output.plots import subplots

    names = []
    method = "freq" if "freq" in result.methods else "time"
    muscle = result.methods[method].muscle
    for a in result.analyses:
        sp = a.spectrum
        f = sp.frequency_hz
        fig, (ax1, ax2) = subplots(2, 1, figsize=(7, 6), sharex=True)
        g = units.force_from_si(np.abs(sp.H))
        ax1.fill_between(f, units.force_from_si(sp.gain_ci_low),
                         units.force_from_si(sp.gain_ci_high), color="0.8", lw=0,
                         label="95 % interval")
        ax1.loglog(f, g, color="0.3", lw=0.6, label="estimate (LPM)")
        fit = a.fits.get(method)
        Hm = fit.response(f) if fit is not None else None
        ph, shown = supported_phase(sp, Hm)
        ax2.fill_between(f, ph - sp.phase_ci_deg, ph + sp.phase_ci_deg, where=shown,
                         color="0.8", lw=0)
        ax2.semilogx(f, ph, color="0.3", lw=0.6,
                     label=f"estimate, where its 95 % interval is within ±{PHASE_CI_MAX_DEG:g} deg")
        curves = [ph[shown]]
        if fit is not None:
            ax1.loglog(f, units.force_from_si(np.abs(Hm)), "C0", lw=1.2, label="Eq. (8) fit")
            curves.append(np.degrees(np.unwrap(np.angle(Hm))))
            ax2.semilogx(f, curves[-1], "C0", lw=1.2)
        if muscle is not None:
            jd = result.methods[method].diagnostics["per_recording"][a.index].get(
                "joint_delay_s", 0.0)
            Hj = cf.G(muscle, a.rec.load, 2j * np.pi * f) * np.exp(-2j * np.pi * f * jd)
            ax1.loglog(f, units.force_from_si(np.abs(Hj)), "C3--", lw=1.0, label="joint model")
            curves.append(np.degrees(np.unwrap(np.angle(Hj))))
            ax2.semilogx(f, curves[-1], "C3--", lw=1.0)
        ok = np.isfinite(g) & (g > 0)
        if ok.any():
            ax1.set_ylim(0.3 * np.percentile(g[ok], 1), 3.0 * g[ok].max())
        every = np.concatenate(curves)
        every = every[np.isfinite(every)]
        if every.size:
            ax2.set_ylim(every.min() - 30.0, max(every.max(), 0.0) + 30.0)
        ax1.set_ylabel("gain (g*s/impulse)")
        ax2.set_ylabel("phase (deg)")
        ax2.set_xlabel("frequency (Hz)")
        ld = a.rec.load.to_paper_units()
        ax1.set_title(f"{Path(a.rec.file).name}: ke {ld['ke']:.4g} g/mm, M {ld['M']:.4g} g, "
                      f"D {ld['D']:.4g} g*s/mm" + (", sign inverted" if a.sign < 0 else ""),
                      fontsize=9)
        ax1.legend(fontsize=8)
        ax2.legend(fontsize=8, loc="lower left")
        fig.tight_layout()
        name = f"recording_{a.index}.png"
        fig.savefig(folder / name, dpi=110)
        names.append(name)
    per = result.methods[method].per_recording
    el = [r for r in per if r.alpha.value is not None]
    if el:
        fig, ax = subplots(figsize=(6, 4))
        fin = [r for r in el if not math.isinf(r.ke)]
        kes = np.array([units.stiffness_from_si(r.ke) for r in fin])
        xmax = (kes.max() if kes.size else 100.0) * 3.0
        for r in el:
            x = xmax if math.isinf(r.ke) else units.stiffness_from_si(r.ke)
            lo, hi = r.alpha.ci95 or (r.alpha.value, r.alpha.value)
            ax.errorbar([x], [r.alpha.value], yerr=[[r.alpha.value - lo], [hi - r.alpha.value]],
                        fmt="ko", ms=4)
        if muscle is not None:
            xs = np.logspace(math.log10(max(kes.min() / 2, 0.1) if kes.size else 1.0),
                             math.log10(xmax), 200)
            ax.plot(xs, [cf.alpha(muscle, Load.from_paper_units(ke=x)) for x in xs], "C3",
                    label="joint fit, Eq. (9)")
            ax.axhline(cf.alpha_isometric(muscle), color="C3", ls=":", lw=0.8)
        pw = result.paper_way
        if pw.get("available") and "fig2_line" in pw:
            ln = pw["fig2_line"]
            xs = np.logspace(math.log10(min(pw["weak_springs_g_per_mm"]) / 2),
                             math.log10(max(pw["weak_springs_g_per_mm"]) * 1.5), 50)
            ax.plot(xs, ln["slope_per_s_per_g_per_mm"] * xs
                    + ln["intercept_per_s"], "C0--", label="paper's line, Eq. (10)")
        ax.set_xscale("log")
        ax.set_xlabel("ke (g/mm); isometric at the right")
        ax.set_ylabel("alpha (1/s)")
        ax.legend(fontsize=8)
        ax.set_title("Fig. 2: the visco-elastic rate against the spring", fontsize=9)
        fig.tight_layout()
        fig.savefig(folder / "fig2.png", dpi=110)
        names.append("fig2.png")
        fig, ax = subplots(figsize=(6, 4))
        beta = result.methods[method].parameters["beta"].value
        for r in el:
            if r.G0.value is None or r.beta.value is None:
                continue
            x = 0.0 if math.isinf(r.ke) else 1.0 / units.stiffness_from_si(r.ke)
            y = 1.0 / (units.force_from_si(r.G0.value) * r.beta.value)
            ax.plot([x], [y], "ko", ms=4)
        if muscle is not None:
            xs = np.linspace(0.0, 1.0 / max(kes.min(), 1e-3) if kes.size else 0.1, 50)
            kp, ki, C = (units.stiffness_from_si(muscle.kp), units.stiffness_from_si(muscle.ki),
                         units.force_from_si(muscle.C))
            ax.plot(xs, ((kp + ki) / ki + kp * xs) / C, "C3", label="joint fit, Eq. (15)")
        if pw.get("available") and "fig3_line" in pw:
            ln = pw["fig3_line"]
            xs = np.linspace(0.0, 1.0 / max(kes.min(), 1e-3) if kes.size else 0.1, 50)
            ax.plot(xs, ln["slope_per_mm"] * xs + ln["intercept_per_g"], "C0--",
                    label="paper's line")
        ax.set_xlabel("1/ke (mm/g); isometric at 0")
        ax.set_ylabel("1/(G0 beta) (1/g per impulse)")
        ax.set_title("Fig. 3: slope/intercept = k (Eq. 16)" +
                     ("" if beta is not None else " (beta not identified)"), fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(folder / "fig3.png", dpi=110)
        names.append("fig3.png")
    return names


def write_outputs(result, folder) -> list[Path]:
    """Write identify.json, report.md and the figures into ``folder`` (which must exist).

    Returns
    -------
    list of Path
        The files written, in order.

    Raises
    ------
    ParameterError
        If ``folder`` is not an existing folder.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ParameterError(f"output folder {str(folder)!r} does not exist or is not a folder")
    d = result.to_dict()
    out = [folder / "identify.json"]
    out[0].write_text(json.dumps(d, indent=2) + "\n")
    figs = _figures(result, folder)
    (folder / "report.md").write_text(render_markdown(d, figs, _truth(result)))
    return out + [folder / "report.md"] + [folder / f for f in figs]

"""identify.json, report.md and the figures of an identification.

:func:`write_outputs` writes into a folder the caller gives (the CLI stages
it and moves it into place): ``identify.json`` (the ``--json`` object),
``report.md`` (tables, the paper's way against the joint fit as this run
measured it, :func:`paper_way_against_joint`, and the figures), one ``recording_<i>.png`` per
recording (gain and phase of the local-polynomial estimate with its 95 %
band, the phase only where it is known,
:func:`rig.identify.drawing.supported_phase`; the recording's own Eq. (8) fit
and the joint model), ``fig2.png`` (alpha against ke with the joint model's
Eq. (9) and the paper's line) and ``fig3.png`` (``1/(G0 beta)`` against
``1/ke``, Eq. 15). With ``--variants``, :func:`write_comparison` adds
``model_comparison`` to identify.json, a "Which model?" section to report.md
and ``variants.png`` (each model's force over each recording,
:meth:`rig.identify.variants.ModelComparison.plot`). The numbers never depend on matplotlib; the figures are
the result's own drawings (:meth:`rig.identify.IdentifyResult.plot`,
:mod:`rig.identify.drawing`), saved.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rig.theory import closed_form as cf
from rig.model import units
from rig.errors import ParameterError
from rig.identify.drawing import PHASE_CI_MAX_DEG as PHASE_CI_MAX_DEG
from rig.identify.drawing import draw_fig2, draw_fig3, draw_recording
from rig.identify.drawing import supported_phase as supported_phase

__all__ = ["PHASE_CI_MAX_DEG", "paper_way_against_joint", "render_markdown", "supported_phase",
           "write_comparison", "write_outputs"]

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


def _value(e) -> float | None:
    return e.get("value") if isinstance(e, dict) else None


def paper_way_against_joint(d: dict) -> str | None:
    """The paper's way (Figs. 2-3) measured against the joint fit of the exact model.

    For each parameter both give (B, kp, ki, C, k), the paper's value as a
    percentage above (+) or below (-) the answer's value (``d["parameters"]``:
    the joint fit of ``freq``, of ``time`` where only it ran, or of
    ``sysid``), and whether the paper's value lies outside or inside the
    answer's 95 % interval.

    Parameters
    ----------
    d : dict
        :meth:`rig.identify.IdentifyResult.to_dict`.

    Returns
    -------
    str or None
        One sentence, or None where the paper's way gave no value to compare.
    """
    pw = d.get("paper_way") or {}
    if not pw.get("available"):
        return None
    joint = d["parameters"]
    method = d["method"] if d["method"] == "sysid" else \
        ("freq" if "freq" in d["methods"] else "time")
    diffs, outside, inside = [], [], []
    for key, label in _LABELS.items():
        p, j = _value(pw.get(key)), _value(joint.get(key))
        if p is None or not j:
            continue
        name = label.split(" ")[0]
        diffs.append(f"{name} {100.0 * (p - j) / j:+.3g} %")
        ci = joint[key].get("ci95")
        if ci:
            (inside if ci[0] <= p <= ci[1] else outside).append(name)
    if not diffs:
        return None
    where = []
    if outside or inside:
        where.append("outside the joint fit's 95 % interval: " + (", ".join(outside) or "none"))
        where.append("inside it: " + (", ".join(inside) or "none"))
    return (f"The paper's way against the joint fit of the exact model (`{method}`), "
            "as a difference from the joint fit's value: " + ", ".join(diffs)
            + ("; " + "; ".join(where) if where else "") + ".")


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
                      f"{pw['k_from_G0_beta_g_per_mm']['value']:.5g} g/mm."]
    against = paper_way_against_joint(d)
    if against:
        lines += ["", against]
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


def _figures(result, folder: Path) -> list[str]:
    """The figures the result draws (:mod:`rig.identify.drawing`; a lever result's own
    ``plot``, one per recording), saved into ``folder``."""
    names = []
    for a in result.analyses:
        name = f"recording_{a.index}.png"
        _save(draw_recording(result, a.index), folder / name)
        names.append(name)
    lever_data = getattr(result, "lever_data", ())
    if lever_data:        # a lever result: the model over each recording's force, the length
        if getattr(result, "lever_fit", None) is not None:
            for i in range(len(lever_data)):
                name = f"recording_{i}.png"
                _save(result.plot(figure=i), folder / name)
                names.append(name)
        return names
    method = "freq" if "freq" in result.methods else "time"
    if any(r.alpha.value is not None for r in result.methods[method].per_recording):
        _save(draw_fig2(result), folder / "fig2.png")
        _save(draw_fig3(result), folder / "fig3.png")
        names += ["fig2.png", "fig3.png"]
    return names


def _save(axes, path: Path) -> None:
    np.ravel(np.asarray(axes, dtype=object))[0].figure.savefig(path, dpi=110)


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


def write_comparison(comparison, folder) -> list[Path]:
    """:func:`write_outputs` of identify's answer, with the model comparison added.

    identify.json gains ``model_comparison`` (:meth:`ModelComparison.to_dict`),
    report.md a "Which model?" table, and ``variants.png`` draws each model
    over each recording.
    """
    folder = Path(folder)
    files = write_outputs(comparison.identify, folder)
    d = comparison.document()
    mc = d["model_comparison"]
    files[0].write_text(json.dumps(d, indent=2) + "\n")
    _save(comparison.plot(), folder / "variants.png")
    lines = ["", "## Which model? (--variants)", "", f"Picked: **{mc['picked']}**. "
             f"{mc['verdict']}.", "",
             "| model | lack-of-fit p | refused | log L (+ const) | k | BIC | LR p |",
             "|---|---|---|---|---|---|---|"]

    def num(v, f=".4g"):
        return "--" if v is None else format(v, f)
    for r in mc["models"]:
        lines.append(f"| {r['model']} | {num(r['lack_of_fit_p'], '.3g')} | "
                     f"{r['refused_reason'] or 'no'} | {num(r['log_likelihood'], '.6g')} | "
                     f"{r['n_params']} | {num(r['bic'], '.6g')} | {num(r['lr_p'], '.3g')} |")
    lines += ["", "![variants.png](variants.png)", ""]
    report = folder / "report.md"
    report.write_text(report.read_text() + "\n".join(lines))
    return files + [folder / "variants.png"]

"""A sweep's summary.md and figures, drawn from :func:`rig.workflows.sweep.summarise`.

Figures: each numeric result against each axis (the mean over the seeds with
its 95 % interval, one line per combination of the other axes, pooled over
them when there are many), and, where the task has intervals and a truth, the
coverage of each interval against each axis with its Clopper–Pearson 95 %
interval and the nominal 95 % line: :func:`rig.workflows.sweep.plot.draw_curve` and
:func:`~rig.workflows.sweep.plot.draw_coverage`, the drawings a notebook gets from
:func:`rig.workflows.sweep.plot.plot`, on a Figure with its own Agg canvas
(:func:`rig.output.plots.subplots`); the user's matplotlib state is untouched.
"""

from __future__ import annotations

import re

from rig.output.plots import save_figure, subplots
from rig.workflows.sweep.plot import draw_coverage, draw_curve


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", text).strip("_")[:80]


def figures(summary: dict) -> list[tuple[str, object]]:
    """``(file name, writer(path))`` of every figure of a sweep."""
    out = []
    for c in summary["curves"]:
        name = f"fig-{_slug(c['result'])}-vs-{_slug('+'.join(c['axis']))}.png"
        out.append((name, lambda p, c=c: _curve(c, p)))
    axes = [", ".join(a["options"]) for a in summary["axes"]]
    if summary["coverage"]:
        for ax in axes:
            name = f"fig-coverage-vs-{_slug(ax.replace(', ', '+'))}.png"
            out.append((name, lambda p, ax=ax: _coverage(summary["coverage"], ax, p)))
    return out


def _curve(c: dict, path) -> None:
    fig, ax = subplots(figsize=(6, 4), layout="constrained")
    draw_curve(ax, c)
    save_figure(fig, path)


def _coverage(cov: list[dict], axis: str, path) -> None:
    fig, ax = subplots(figsize=(6, 4), layout="constrained")
    draw_coverage(ax, cov, axis)
    save_figure(fig, path)


def _f(v, fmt: str = ".4g") -> str:
    return "--" if v is None else format(v, fmt)


def markdown(summary: dict, figure_names: list[str]) -> str:
    """summary.md: what ran, what failed, each result by point and axis, coverage."""
    s = summary
    c = s["counts"]
    lines = [f"# rig sweep: {s['title'] or s['task']}", "",
             f"Task `{s['task']}`; {s['points']} point(s) x {s['seeds']} seed(s) = "
             f"{s['cells']} cell(s): {c['ok']} ok, {c['failed']} failed, {c['refused']} refused.",
             ""]
    if s["fixed"]:
        lines += ["Fixed: " + ", ".join(f"`{k} = {v}`" for k, v in s["fixed"].items()) + ".", ""]
    for a in s["axes"]:
        lines.append(f"- axis {', '.join(a['options'])}: " + "; ".join(a["values"]))
    lines.append("")
    if s["failed"]:
        lines += ["## Cells that did not end ok", "", "| cell | status | options | error |",
                  "|---|---|---|---|"]
        for f in s["failed"][:200]:
            opts = ", ".join(f"{k}={v}" for k, v in f["options"].items())
            err = str(f["error"]).replace("|", "\\|").replace("\n", " ")
            lines.append(f"| {f['cell']} | {f['status']} | {opts} | {err} |")
        if len(s["failed"]) > 200:
            lines.append(f"| ... | | | {len(s['failed']) - 200} more (see results.csv) |")
        lines += ["", "Rerun one alone with the `command` column of results.csv.", ""]
    if s["coverage"]:
        lines += ["## Intervals against the truth", "",
                  "Relative error of the value (bias, RMS, %) and coverage of its 95 % "
                  "interval with the Clopper-Pearson 95 % interval of that coverage; honest = "
                  "that interval contains 95 %.", "",
                  "| result | n | bias % | RMS % | coverage | 95 % CI | honest |",
                  "|---|---|---|---|---|---|---|"]
        for item in s["coverage"]:
            a = item["all"]
            ci = "--" if a["coverage_ci95"] is None else \
                f"[{a['coverage_ci95'][0]:.3f}, {a['coverage_ci95'][1]:.3f}]"
            hon = "--" if a["honest"] is None else ("yes" if a["honest"] else "no")
            lines.append(f"| {item['name']} | {a['n']} | {_f(a['bias_pct'], '+.3f')} | "
                         f"{_f(a['rms_pct'], '.3f')} | {_f(a['coverage'], '.3f')} | {ci} | "
                         f"{hon} |")
        lines.append("")
    for cur in s["curves"]:
        lines += [f"## {cur['result']} against {', '.join(cur['axis'])}", "",
                  "| line | " + ", ".join(cur["axis"]) + " | n | mean | 95 % interval |",
                  "|---|---|---|---|---|"]
        for line in cur["lines"]:
            for x, p in zip(cur["x_labels"], line["points"]):
                iv = "--" if p["lo"] is None else f"[{p['lo']:.6g}, {p['hi']:.6g}]"
                lines.append(f"| {line['label'] or 'all'} | {x} | {p['n']} | "
                             f"{_f(p['mean'], '.6g')} | {iv} |")
        lines.append("")
    if figure_names:
        lines += ["## Figures", ""] + [f"- [{n}]({n})" for n in figure_names] + [""]
    return "\n".join(lines)

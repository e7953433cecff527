"""A sweep's summary.md and figures, drawn from :func:`rig.workflows.sweep.summarise`.

Figures: each numeric result against each axis (the mean over the seeds with
its 95 % interval, one line per combination of the other axes, pooled over
them when there are many), and, where the task has intervals and a truth, the
coverage of each interval against each axis with its Clopper–Pearson 95 %
interval and the nominal 95 % line. Drawn on a Figure with its own Agg canvas
(:func:`rig.output.plots.subplots`); the user's matplotlib state is untouched.
"""

from __future__ import annotations

import re

import numpy as np

from rig.output.plots import save_figure, subplots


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


def _xs(c: dict):
    if c["x_numeric"] is not None:
        return np.asarray(c["x_numeric"], dtype=float), None
    return np.arange(len(c["x_labels"]), dtype=float), c["x_labels"]


def _curve(c: dict, path) -> None:
    fig, ax = subplots(figsize=(6, 4), layout="constrained")
    x, labels = _xs(c)
    for k, line in enumerate(c["lines"]):
        pts = line["points"]
        m = np.array([np.nan if p["mean"] is None else p["mean"] for p in pts])
        lo = np.array([np.nan if p["lo"] is None else p["lo"] for p in pts])
        hi = np.array([np.nan if p["hi"] is None else p["hi"] for p in pts])
        shift = 0.0 if labels is None else 0.06 * (k - (len(c["lines"]) - 1) / 2)
        ax.errorbar(x + shift, m, yerr=[np.nan_to_num(m - lo), np.nan_to_num(hi - m)],
                    marker="o", capsize=3, label=line["label"] or None)
    if labels is not None:
        ax.set_xticks(x, labels, rotation=30 if len(labels) > 4 else 0, ha="right"
                      if len(labels) > 4 else "center")
    ax.set_xlabel(", ".join(c["axis"]))
    ax.set_ylabel(c["result"])
    ax.set_title("mean over seeds, 95 % interval", fontsize=9)
    if any(line["label"] for line in c["lines"]):
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    save_figure(fig, path)


def _coverage(cov: list[dict], axis: str, path) -> None:
    fig, ax = subplots(figsize=(6, 4), layout="constrained")
    labels = [g["group"] for g in cov[0]["by_axis"][axis]]
    x = np.arange(len(labels), dtype=float)
    for k, item in enumerate(cov):
        rows = item["by_axis"][axis]
        c = np.array([np.nan if r["coverage"] is None else r["coverage"] for r in rows])
        lo = np.array([np.nan if r["coverage_ci95"] is None else r["coverage_ci95"][0]
                       for r in rows])
        hi = np.array([np.nan if r["coverage_ci95"] is None else r["coverage_ci95"][1]
                       for r in rows])
        shift = 0.08 * (k - (len(cov) - 1) / 2)
        ax.errorbar(x + shift, c, yerr=[np.nan_to_num(c - lo), np.nan_to_num(hi - c)],
                    marker="o", capsize=3, linestyle="none", label=item["name"].split(".")[-1])
    ax.axhline(0.95, color="k", lw=0.8, ls="--")
    ax.set_xticks(x, labels, rotation=30 if len(labels) > 4 else 0)
    ax.set_xlabel(axis)
    ax.set_ylabel("coverage of the 95 % interval")
    ax.set_title("Clopper-Pearson 95 % interval of the coverage", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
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

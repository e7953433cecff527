"""The sweep's summary numbers: each result against each axis, and interval coverage.

For a numeric result and an axis, the cells that ran (status ``ok``) are
grouped by the axis's value and, unless there are too many, by the values of
the other axes (one line each): the mean over the seeds, its 95 % interval
(Student's t, ``mean ± t(0.975, n - 1) s / sqrt(n)``) and n. Where a result
has an interval and the task a truth (``….value`` with ``….ci95.lo/hi`` and
a ``truth.<name>`` column: rig identify's parameters), the coverage of the
interval (the fraction of cells whose interval holds the truth) is given with
its Clopper–Pearson 95 % interval, and the relative error's mean (bias) and
RMS beside it. Plain numbers in, plain dicts out: :mod:`rig.output.sweep_report`
draws and writes them.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

#: Above this many combinations of the other axes, a result is pooled over them.
MAX_LINES = 6


def mean_ci(x) -> dict:
    """n, mean, sd and the 95 % t-interval of the mean of the finite values of ``x``."""
    x = np.asarray([v for v in x if v is not None and np.isfinite(v)], dtype=float)
    n = int(x.size)
    if n == 0:
        return {"n": 0, "mean": None, "sd": None, "lo": None, "hi": None}
    m = float(x.mean())
    if n == 1:
        return {"n": 1, "mean": m, "sd": None, "lo": None, "hi": None}
    sd = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return {"n": n, "mean": m, "sd": sd, "lo": m - half, "hi": m + half}


def clopper_pearson(k: int, n: int) -> tuple[float, float]:
    """The exact (Clopper–Pearson) 95 % interval of a binomial proportion k / n."""
    if n <= 0:
        return (math.nan, math.nan)
    lo = 0.0 if k == 0 else float(stats.beta.ppf(0.025, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(0.975, k + 1, n - k))
    return lo, hi


def numeric_columns(df, names) -> list[str]:
    """The columns of ``names`` (or prefixes ending in '.') that hold numbers."""
    out = []
    for name in names:
        cols = [c for c in df.columns if c == name or (name.endswith(".") and c.startswith(name))]
        for c in cols:
            if c not in out and _is_numeric(df[c]):
                out.append(c)
    return out


def check_results(df, names) -> None:
    """Refuse a ``[report] results`` name that no numeric column of an ok cell matches.

    Checked once cells ran (the columns are the task's JSON); the cells stay
    committed and the SPEC's digest leaves [report] out, so a corrected name
    only needs the sweep run again with resume.
    """
    from rig.errors import ParameterError
    ok = df[df["status"] == "ok"] if "status" in df.columns else df
    if ok.empty:
        return                          # no result to match (every cell failed): nothing said
    for name in names:
        if not numeric_columns(ok.dropna(axis=1, how="all"), [name]):
            have = [c for c in ok.columns if _is_numeric(ok[c]) and ok[c].notna().any()]
            shown = ", ".join(have[:40]) + (", ..." if len(have) > 40 else "")
            raise ParameterError(f"[report] results names {name!r}, which is no numeric result "
                                 f"of this task; allowed: {shown} (or a prefix ending in '.'); "
                                 "the cells are kept: correct the name and run again with "
                                 "resume=True (rig sweep: --resume)")


def _is_numeric(s) -> bool:
    import pandas as pd
    return pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)


def interval_results(df) -> list[dict]:
    """Results with a value, a 95 % interval and a truth: ``{name, value, lo, hi, truth}``."""
    out = []
    for c in df.columns:
        if not c.endswith(".ci95.lo"):
            continue
        base = c[: -len(".ci95.lo")]
        truth = f"truth.{base.rsplit('.', 1)[-1]}"
        if truth in df.columns and f"{base}.value" in df.columns:
            out.append({"name": base, "value": f"{base}.value", "lo": c,
                        "hi": f"{base}.ci95.hi", "truth": truth})
    return out


def _key(frame, opts: list[str]):
    """Per row, the values of ``opts`` as one label ("20, 0")."""
    if len(opts) == 1:
        return frame[opts[0]].astype(str)
    return frame[opts].astype(str).agg(", ".join, axis=1)


def against_axis(df, axis_opts: list[str], all_axis_opts: list[str], column: str) -> dict:
    """One result against one axis (a zip's options move together), one line per
    combination of the other axes' values (pooled over them when there are many)."""
    ok = df[df["status"] == "ok"]
    xs = list(dict.fromkeys(_key(df, axis_opts)))
    okx = _key(ok, axis_opts)
    others = [c for c in all_axis_opts if c not in axis_opts]
    lines = [("", np.ones(len(ok), dtype=bool))]
    if others and len(ok):
        okey = _key(ok, others)
        labels = list(dict.fromkeys(okey))
        if len(labels) > MAX_LINES:
            lines = [(f"pooled over {', '.join(others)}", np.ones(len(ok), dtype=bool))]
        else:
            lines = [(f"{', '.join(others)} = {lab}", (okey == lab).to_numpy())
                     for lab in labels]
    out = []
    values, keys = ok[column].to_numpy(), okx.to_numpy()
    for label, mask in lines:
        groups: dict = {}
        for k, v in zip(keys[mask], values[mask]):
            groups.setdefault(k, []).append(v)
        out.append({"label": label,
                    "points": [{"x": x, **mean_ci(groups.get(x, []))} for x in xs]})
    return {"result": column, "axis": axis_opts, "x_labels": xs,
            "x_numeric": _numeric_x(df, axis_opts, xs), "lines": out}


def _numeric_x(df, axis_opts, xs):
    """The axis's values as finite numbers (one option only), or None: categorical."""
    if len(axis_opts) > 1:
        return None
    try:
        vals = [float(x) for x in xs]
    except ValueError:
        return None
    return vals if all(math.isfinite(v) for v in vals) else None


def labelled(df, spec):
    """The table with each axis column as the SPEC wrote its values ("20", "inf", "5%")."""
    from rig.workflows.sweep.cells import point_options
    lab = df.copy()
    cache: dict = {}
    for opt in spec.axis_options:
        vals = []
        for p in df["point"]:
            if p not in cache:
                cache[p] = point_options(spec, int(p))
            v = cache[p][opt]
            vals.append(", ".join(map(str, v)) if isinstance(v, list) else str(v))
        lab[opt] = vals
    return lab


def coverage(df, item: dict, axis_opts: list[str] | None = None) -> list[dict]:
    """Coverage of one interval result: overall, or per value of an axis."""
    ok = df[df["status"] == "ok"]
    if axis_opts:
        key = _key(ok, axis_opts)
        groups = [(lab, (key == lab).to_numpy()) for lab in dict.fromkeys(key)]
    else:
        groups = [("all", np.ones(len(ok), dtype=bool))]
    cols = {k: ok[item[k]].to_numpy(dtype=float, na_value=np.nan)
            for k in ("value", "lo", "hi", "truth")}
    out = []
    for label, m in groups:
        v, lo, hi, t = (cols[k][m] for k in ("value", "lo", "hi", "truth"))
        has = np.isfinite(lo) & np.isfinite(hi) & np.isfinite(t)
        hits = int(np.sum((lo <= t) & (t <= hi) & has))
        n = int(np.sum(has))
        fin = np.isfinite(v) & np.isfinite(t) & (t != 0)
        rel = v[fin] / t[fin] - 1.0
        cp = clopper_pearson(hits, n)
        out.append({"group": label, "n_intervals": n, "hits": hits,
                    "coverage": hits / n if n else None,
                    "coverage_ci95": None if not n else list(cp),
                    "honest": None if not n else bool(cp[0] <= 0.95 <= cp[1]),
                    "n": int(rel.size),
                    "bias_pct": 100 * float(rel.mean()) if rel.size else None,
                    "rms_pct": 100 * float(np.sqrt(np.mean(rel ** 2))) if rel.size else None})
    return out


def summarise(df, spec, results: list[str]) -> dict:
    """Everything summary.md and the figures show, as plain JSON-ready data."""
    counts = {s: int((df["status"] == s).sum()) for s in ("ok", "failed", "refused")}
    df = labelled(df, spec)
    axes = [list(a.options) for a in spec.axes]
    all_opts = spec.axis_options
    check_results(df, spec.report.get("results") or [])
    cols = numeric_columns(df, results)
    curves = [against_axis(df, ax, all_opts, c) for c in cols for ax in axes]
    items = interval_results(df)
    cov = [{"name": it["name"], "truth": it["truth"], "all": coverage(df, it)[0],
            "by_axis": {", ".join(ax): coverage(df, it, ax) for ax in axes}} for it in items]
    bad = df[df["status"] != "ok"]
    failed = [{"cell": int(r["cell"]), "status": r["status"], "error": r["error"],
               "options": {o: r[o] for o in all_opts}, "command": r["command"]}
              for _, r in bad.iterrows()]
    return {"task": spec.task, "title": spec.title, "cells": int(len(df)),
            "points": spec.n_points, "seeds": spec.seeds, "counts": counts,
            "axes": [{"options": list(a.options), "values": [a.label(j) for j in range(len(a))]}
                     for a in spec.axes],
            "fixed": spec.fixed, "results": cols, "curves": curves, "coverage": cov,
            "failed": failed}

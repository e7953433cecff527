"""A sweep's table drawn: a result against an axis, and the coverage of intervals.

:func:`plot` draws one result of a table (the mean over the seeds with its
95 % interval, one line per combination of the other axes, pooled over them
when there are many: :func:`rig.workflows.sweep.summary.against_axis`) and
returns the matplotlib Axes, as python-control's ``.plot()`` does. The
figures ``rig sweep`` writes (:mod:`rig.output.sweep_report`) are drawn by the
same :func:`draw_curve` and :func:`draw_coverage`, so there is one drawing of
each. A new figure is a :class:`matplotlib.figure.Figure` on its own Agg
canvas: pyplot and the user's backend are never touched.
"""

from __future__ import annotations

import numpy as np


def new_axes(figsize=(6, 4)):
    """An Axes on a new Figure with its own Agg canvas (not registered with pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig.subplots()


def _xs(c: dict):
    if c["x_numeric"] is not None:
        return np.asarray(c["x_numeric"], dtype=float), None
    return np.arange(len(c["x_labels"]), dtype=float), c["x_labels"]


def _bars(points, key="mean"):
    m = np.array([np.nan if p[key] is None else p[key] for p in points], dtype=float)
    lo = np.array([np.nan if p["lo"] is None else p["lo"] for p in points], dtype=float)
    hi = np.array([np.nan if p["hi"] is None else p["hi"] for p in points], dtype=float)
    return m, [np.nan_to_num(m - lo), np.nan_to_num(hi - m)]


def draw_curve(ax, c: dict):
    """One result against one axis (a curve of :func:`~.summary.against_axis`) on ``ax``."""
    x, labels = _xs(c)
    for k, line in enumerate(c["lines"]):
        m, err = _bars(line["points"])
        shift = 0.0 if labels is None else 0.06 * (k - (len(c["lines"]) - 1) / 2)
        ax.errorbar(x + shift, m, yerr=err, marker="o", capsize=3, label=line["label"] or None)
    if labels is not None:
        ax.set_xticks(x, labels, rotation=30 if len(labels) > 4 else 0, ha="right"
                      if len(labels) > 4 else "center")
    ax.set_xlabel(", ".join(c["axis"]))
    ax.set_ylabel(c["result"])
    ax.set_title("mean over seeds, 95 % interval", fontsize=9)
    if any(line["label"] for line in c["lines"]):
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return ax


def draw_coverage(ax, cov: list[dict], axis: str):
    """The coverage of each interval result (summary ``coverage``) against one axis."""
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
    return ax


def axis_columns(table) -> list[str]:
    """A sweep table's axis columns: those between ``rep`` and the seeds (or ``status``)."""
    cols = list(table.columns)
    try:
        start = cols.index("rep") + 1
        end = next(i for i, c in enumerate(cols) if c in ("seed", "status"))
    except (ValueError, StopIteration):
        from rig.errors import ParameterError
        raise ParameterError("table= is not a sweep's table (no rep, seed or status column)",
                             arguments=("table",)) from None
    return cols[start:end]


def plot(table, x, y: str, *, ax=None):
    """Draw result ``y`` of a sweep's table against axis ``x``; returns the Axes.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`rig.sweep` (or a sweep's results.parquet).
    x : str or list of str
        The axis (an option of the grid; a zip's options together).
    y : str
        A numeric result column (e.g. ``"alpha_fit_per_s"``).
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new Figure with its own Agg canvas).

    Returns
    -------
    matplotlib.axes.Axes
        The mean over the cells that ended ok at each value of ``x`` with its
        95 % t-interval, one line per combination of the other axes (pooled
        over them when there are more than
        :data:`rig.workflows.sweep.summary.MAX_LINES`).

    Examples
    --------
    >>> ax = plot(df, "ke", "alpha_fit_per_s")                  # doctest: +SKIP
    >>> ax.figure.savefig("alpha.png")                           # doctest: +SKIP
    """
    from rig.errors import ParameterError
    from rig.workflows.sweep.summary import against_axis, numeric_columns
    axes = axis_columns(table)
    xs = [x] if isinstance(x, str) else list(x)
    bad = [c for c in xs if c not in axes]
    if bad:
        raise ParameterError(f"x={bad[0]!r} is not an axis of the table; allowed: "
                             f"{', '.join(map(repr, axes)) or '(no axes)'}", arguments=("x",))
    if y not in table.columns or not numeric_columns(table, [y]):
        raise ParameterError(f"y={y!r} is not a numeric result column of the table",
                             arguments=("y",))
    return draw_curve(new_axes() if ax is None else ax, against_axis(table, xs, axes, y))

"""``rig analyze``'s figure: the loops and per-cycle bars, the isometric force with its set points.

Two panels on a new Agg Figure, or on two given Axes: work loops (force
against length of each kept cycle, every trial) above the work of each cycle
as bars grouped by trial; or, with no work loop, the force of each twitch or
tetanus against time with its stimulus, peak and set points above the time to
peak per trial. Nothing here computes a number the result does not hold.
"""

from __future__ import annotations

import numpy as np

from rig.analysis.drawing import axes_target
from rig.protocols.lab_units import mm, mN

__all__ = ["draw_analyze"]

#: The legend names at most this many lines.
LEGEND_LINES = 8


def _loops(a0, a1, wl) -> None:
    from matplotlib import colormaps
    cmap = colormaps["viridis"]
    n_lines = 0
    width = 0.8 / max(1, len(wl))
    for j, t in enumerate(wl):
        x, F = mm(t.length_m), mN(t.force_N)
        k = len(t.cycles.numbers)
        for i, ((lo, hi), n, w) in enumerate(zip(t.cycles.bounds, t.cycles.numbers, t.work_J)):
            label = (f"{t.trial.path.name} cycle {n}: {w:.3g} J" if n_lines < LEGEND_LINES
                     else None)
            a0.plot(x[lo:hi + 1], F[lo:hi + 1], lw=1.0, color=cmap(i / max(1, k - 1)),
                    ls="-" if j == 0 else ("--", ":", "-.")[j % 3], label=label)
            n_lines += 1
        a1.bar(t.cycles.numbers + (j - (len(wl) - 1) / 2) * width, t.work_J, width=width,
               label=t.trial.path.name)
    a0.set_xlabel("length change (mm, lengthening +)")
    a0.set_ylabel("force (mN)")
    a0.set_title("work loops of the kept cycles; work = -∮F dx")
    a0.legend(fontsize="x-small", loc="upper left")
    a1.axhline(0.0, color="k", lw=0.5)
    a1.set_xticks(sorted({int(n) for t in wl for n in t.cycles.numbers}))
    a1.set_xlabel("cycle")
    a1.set_ylabel("work per cycle (J)")
    a1.legend(fontsize="x-small")


def _isometric(a0, a1, iso) -> None:
    for t in iso:
        tm = t.timing
        line, = a0.plot(t.trial.time_s, mN(t.force_N), lw=1.0,
                        label=f"{t.trial.path.name} ({t.type})")
        c = line.get_color()
        a0.plot([tm.time_stim_s], [mN(tm.force_stim_N)], "v", color=c)
        a0.plot([tm.time_peak_s], [mN(tm.force_peak_N)], "o", color=c)
        for p in (*tm.rising, *tm.relaxing):
            if p.time_s is not None:
                a0.plot([p.time_s], [mN(p.force_N)], "s", color=c, ms=4)
                a0.annotate(f"{p.percent:g} %", (p.time_s, mN(p.force_N)), fontsize="x-small")
    a0.set_xlabel("time (s)")
    a0.set_ylabel("force (mN)")
    a0.set_title("isometric timing: stimulus (v), peak (o), set points (squares)")
    a0.legend(fontsize="x-small")
    names = [t.trial.path.name for t in iso]
    a1.bar(np.arange(len(iso)), [1e3 * (t.timing.time_peak_s - t.timing.time_stim_s)
                                 for t in iso])
    a1.set_xticks(np.arange(len(iso)), names, fontsize="x-small")
    a1.set_ylabel("time to peak (ms)")


def draw_analyze(res, ax=None):
    """The figure of an :class:`rig.protocols.analyze.AnalyzeResult`; returns the axes."""
    wl = [t for t in res.trials if t.type == "workloop"]
    iso = [t for t in res.trials if t.type != "workloop"]
    axes, out, fig = axes_target(ax, ("trace", "bars"), figsize=(6.5, 7.0),
                                 layout="constrained")
    a1 = axes[1] if len(axes) > 1 else axes[0].inset_axes([0.6, 0.05, 0.38, 0.3])
    if wl:
        _loops(axes[0], a1, wl)
    else:
        _isometric(axes[0], a1, iso)
    return out

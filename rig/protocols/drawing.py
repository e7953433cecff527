"""The protocols' standard figures, in the lab's units (mm, mN, W).

Drawn on a new Agg Figure (rig.analysis.drawing.subplots) or on given Axes;
nothing here computes a number a result does not already hold.
"""

from __future__ import annotations

import numpy as np

from rig.analysis.drawing import axes_target
from rig.protocols.lab_units import mm, mN

__all__ = ["draw_workloop", "draw_tetanus", "draw_force_frequency"]

#: The work-loop legend names at most this many cycles (the colour runs on for the rest).
LEGEND_CYCLES = 8
#: A tetanus figure draws one line per pulse up to this many, else shades the train.
STIMULUS_LINES = 30


def draw_workloop(res, ax=None):
    """Force against length per cycle (coloured; stimulated part thick) and -F dx/dt."""
    axes, out, fig = axes_target(ax, ("loops", "power"), figsize=(6.5, 7.0), layout="constrained")
    a0 = axes[0]
    t, x, F = res.time_s, mm(res.x_m), mN(res.force_N)
    from matplotlib import colormaps
    cmap = colormaps["viridis"]
    bounds = res.cycle_bounds_s()
    on = _stimulated(res)
    for n, (lo, hi) in enumerate(bounds):
        sel = (t >= lo) & (t <= hi)
        c = cmap(n / max(1, res.cycles - 1))
        label = f"cycle {n + 1}: {res.work_J[n]:.3g} J" if n < LEGEND_CYCLES else None
        a0.plot(x[sel], F[sel], color=c, lw=1.0, label=label)
        a0.plot(np.where(on & sel, x, np.nan), np.where(on & sel, F, np.nan), color=c, lw=3.0)
    a0.set_xlabel("length change x (mm, lengthening +)")
    a0.set_ylabel("force (mN)")
    a0.set_title("work loop (thick: while stimulated); work = -∮F dx")
    a0.legend(fontsize="small", loc="upper left",
              title=None if res.cycles <= LEGEND_CYCLES else f"first {LEGEND_CYCLES} of "
              f"{res.cycles} cycles")
    if len(axes) > 1:
        a1 = axes[1]
        a1.plot(t, res.power_W, lw=0.8, color="k")
        for lo, _ in bounds:
            a1.axvline(lo, color="0.7", lw=0.5)
        a1.axvline(bounds[-1, 1], color="0.7", lw=0.5)
        a1.set_xlabel("time (s)")
        a1.set_ylabel("power -F dx/dt (W)")
    return out


def _stimulated(res) -> np.ndarray:
    """Samples from each cycle's first pulse to its last pulse plus one pulse interval."""
    t = res.time_s
    on = np.zeros(t.size, dtype=bool)
    if not res.offsets_s.size:
        return on
    span = res.offsets_s[-1] - res.offsets_s[0] + 1.0 / res.stim_rate_hz
    for lo, _ in res.cycle_bounds_s():
        start = lo + res.offsets_s[0]
        on |= (t >= start) & (t <= start + span)
    return on


def draw_tetanus(res, ax=None):
    """Force against time with the timing table's points (stimulus, peak, set points)."""
    axes, out, fig = axes_target(ax, ("force",), figsize=(6.5, 4.0), layout="constrained")
    a = axes[0]
    a.plot(res.time_s, mN(res.force_N), color="k", lw=1.0, label="force")
    tm = res.timing
    a.plot([tm.time_stim_s], [mN(tm.force_stim_N)], "v", color="tab:blue", label="stimulus")
    a.plot([tm.time_peak_s], [mN(tm.force_peak_N)], "o", color="tab:red", label="peak")
    for points, marker, colour in ((tm.rising, "^", "tab:green"),
                                   (tm.relaxing, "s", "tab:purple")):
        for p in points:
            if p.time_s is None:               # never reached in the record (null in the JSON)
                continue
            a.plot([p.time_s], [mN(p.force_N)], marker, color=colour)
            a.annotate(f"{p.percent:g} %", (p.time_s, mN(p.force_N)), fontsize="small")
    stim = res.stimulus_times_s
    if stim.size <= STIMULUS_LINES:
        for s in stim:
            a.axvline(s, color="0.85", lw=0.5, zorder=0)
    else:                                          # a dense train: its span, shaded
        a.axvspan(stim[0], stim[-1], color="0.93", zorder=0, label="train")
    a.set_xlabel("time (s)")
    a.set_ylabel("force (mN)")
    a.set_title(f"isometric, {res.rate_hz:g} Hz for {res.train_duration_s:g} s")
    a.legend(fontsize="small")
    return out


def draw_force_frequency(res, ax=None):
    """Peak and plateau force against rate, with the sigmoid where one was fitted."""
    axes, out, fig = axes_target(ax, ("curve",), figsize=(6.0, 4.0), layout="constrained")
    a = axes[0]
    r = res.rates_hz
    a.plot(r, mN(res.peak_force_N), "o-", label="peak")
    a.plot(r, mN(res.plateau_force_N), "s-", label="plateau (mean over the last period)")
    if res.sigmoid is not None:
        ff = np.geomspace(r[0], r[-1], 200)
        a.plot(ff, mN(res.sigmoid.evaluate(ff)), "--", color="k",
               label=f"sigmoid: f50 {res.sigmoid.f50_hz:.3g} Hz")
    else:
        import textwrap
        a.text(0.02, 0.97, textwrap.fill("no sigmoid: " + res.sigmoid_reason, 80),
               transform=a.transAxes, fontsize="x-small", va="top")
    a.set_xlabel("stimulus rate (Hz)")
    a.set_ylabel("force (mN)")
    a.set_title("force-frequency (isometric)")
    a.legend(fontsize="small", loc="lower right")
    return out

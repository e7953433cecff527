"""The replay's figure: the lab's force and the model's on one panel, the lengths below.

Nothing here computes a number the result does not hold, except the lab's
resting force and length reading it subtracts (:class:`rig.protocols.replay.ReplayResult`
holds both), so that both traces start from L0 and no force.
"""

from __future__ import annotations


from rig.analysis.drawing import axes_target
from rig.protocols.lab_units import mm, mN

__all__ = ["draw_replay"]

#: A figure marks each pulse with a line up to this many, else shades the stimulated span.
PULSE_LINES = 40


def _pulses(a, res) -> None:
    t = res.time_s[res.program.events.pulse_sample]
    if t.size <= PULSE_LINES:
        for k, tk in enumerate(t):
            a.axvline(tk, color="tab:red", lw=0.4, alpha=0.5,
                      label="the file's pulses" if k == 0 else None)
    elif t.size:
        a.axvspan(t[0], t[-1], color="tab:red", alpha=0.08, label="the file's pulses")


def draw_replay(res, ax=None):
    """Force against time (lab minus its resting force, model) and length (lab minus L0, model)."""
    axes, out, fig = axes_target(ax, ("force", "length"), figsize=(7.0, 6.0),
                                 layout="constrained")
    f = res.file
    t = res.time_s
    a0 = axes[0]
    a0.plot(t, mN(f.force_N - res.lab_resting_force_N), color="0.35", lw=0.9,
            label=f"lab ({f.path.name}) minus its resting "
                  f"{mN(res.lab_resting_force_N):.4g} mN")
    a0.plot(t, mN(res.force_N), color="tab:blue", lw=1.1, label="virtual muscle (rig)")
    _pulses(a0, res)
    a0.set_ylabel("force (mN)")
    a0.set_title(f"replay of {f.path.name}'s protocol array on the virtual muscle")
    a0.legend(fontsize="small", loc="upper right")
    if len(axes) > 1:
        a1 = axes[1]
        a1.plot(t, mm(f.length_m - res.lab_rest_length_m), color="0.35", lw=0.9,
                label=f"lab, measured, minus its L0 reading {mm(res.lab_rest_length_m):.4g} mm")
        a1.plot(t, mm(res.length_m), color="tab:blue", lw=1.1, ls="--",
                label="virtual muscle (the program)")
        a1.set_xlabel("time (s), sample k at k/fs")
        a1.set_ylabel("length change (mm, lengthening +)")
        a1.legend(fontsize="small", loc="upper right")
    else:
        a0.set_xlabel("time (s), sample k at k/fs")
    return out

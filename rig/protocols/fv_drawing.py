"""Figures of the force-velocity and impedance protocols, in the lab's units (mm, mN).

Drawn on a new Agg Figure (rig.analysis.drawing.axes_target) or on given
Axes; nothing here computes a number the result does not already hold, but
for evaluating its fitted curves.
"""

from __future__ import annotations

import textwrap

import numpy as np

from rig.analysis.drawing import axes_target
from rig.protocols.lab_units import mm, mN

__all__ = ["draw_isovelocity", "draw_isotonic", "draw_impedance"]


def _note(a, text: str) -> None:
    a.text(0.02, 0.97, textwrap.fill(text, 80), transform=a.transAxes, fontsize="x-small",
           va="top")


def draw_isovelocity(res, ax=None):
    """Force at L0 against the ramp's velocity, the closed-form line where there is one."""
    axes, out, _ = axes_target(ax, ("curve",), figsize=(6.0, 4.0), layout="constrained")
    a = axes[0]
    v = mm(res.velocities_m_per_s)
    a.plot(v, mN(res.force_N), "o", color="k", label="rig (force at L0)")
    if res.reference_force_N is not None:
        vv = np.linspace(v[0], v[-1], 50)
        a.plot(vv, mN(res.intercept_N) + res.slope_N_per_m_per_s * vv, "--", color="tab:red",
               label=f"Eq. (1) closed form: slope {res.slope_N_per_m_per_s:.4g} mN/(mm/s)")
    _note(a, res.law)
    a.set_xlabel("ramp velocity (mm/s, shortening -)")
    a.set_ylabel("force at L0 (mN)")
    a.set_title(f"isovelocity, tetanus {res.rate_hz:g} Hz, L0 at {res.crossing_time_s:g} s")
    a.legend(fontsize="small", loc="lower right")
    return out


def draw_isotonic(res, ax=None):
    """Shortening speed after the recoil against the clamp, with Hill's hyperbola if fitted."""
    axes, out, _ = axes_target(ax, ("curve",), figsize=(6.0, 4.0), layout="constrained")
    a = axes[0]
    F = mN(res.force_N)
    a.plot(F, -mm(res.velocity_m_per_s), "o", color="k", label="rig (after the recoil)")
    if res.hill is not None:
        FF = np.linspace(0.0, res.hill.F0_N, 100)
        a.plot(mN(FF), mm(res.hill.speed(FF)), "--", color="tab:red",
               label=f"Hill: a {mN(res.hill.a_N):.3g} mN, b {mm(res.hill.b_m_per_s):.3g} mm/s")
    else:
        _note(a, "no hyperbola: " + res.hill_reason)
    a.set_xlabel("clamp force (mN)")
    a.set_ylabel("shortening speed (mm/s)")
    a.set_title(f"isotonic quick release at {res.release_time_s:g} s, F0 "
                f"{mN(res.force_at_release_N):.4g} mN")
    a.legend(fontsize="small", loc="upper right")
    return out


def draw_impedance(res, ax=None):
    """Gain (mN/mm) and phase (deg) against frequency: estimate, Hx's closed form, the fit."""
    axes, out, _ = axes_target(ax, ("gain", "phase"), figsize=(6.5, 6.0), layout="constrained")
    f = res.frequency_hz
    fit = res.fit.evaluate(f)
    g, p = axes[0], axes[1] if len(axes) > 1 else None
    g.loglog(f, res.gain_N_per_m, ".", color="k", label="H1 estimate")
    g.loglog(f, np.abs(res.Hx_closed), "-", color="tab:red", label="Hx closed form")
    g.loglog(f, np.abs(fit), "--", color="tab:blue",
             label=f"fit: ki {res.fit.ki:.4g}, kp {res.fit.kp:.4g} mN/mm, B {res.fit.B:.4g} mN s/mm")
    g.set_ylabel("dynamic stiffness (mN/mm)")
    g.set_title(f"impedance, rms {mm(res.rms_m):.3g} mm, stimulus: {res.stimulus}")
    g.legend(fontsize="x-small")
    if p is not None:
        p.semilogx(f, res.phase_deg, ".", color="k")
        p.semilogx(f, np.degrees(np.angle(res.Hx_closed)), "-", color="tab:red")
        p.semilogx(f, np.degrees(np.angle(fit)), "--", color="tab:blue")
        p.set_xlabel("frequency (Hz)")
        p.set_ylabel("phase (deg, force leads +)")
    return out

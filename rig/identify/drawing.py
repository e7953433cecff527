"""How an identification draws itself: the report's figures, drawn into given Axes.

python-control's convention, as :mod:`rig.analysis.drawing`: a result's
``.plot(ax=None)`` calls one of these and returns the Axes it drew on; the
numbers never depend on matplotlib, imported only when a figure is drawn.
``rig identify --out``'s figures (:mod:`rig.output.identify_report`) are these
same drawings, saved: there is one drawing of each.

* :func:`draw_recording` - one recording's gain and phase (the local polynomial
  estimate with its 95 % band, its own Eq. (8) fit, the joint model);
* :func:`draw_fig2` - alpha against ke with the joint model's Eq. (9) and the
  paper's line (Fig. 2);
* :func:`draw_fig3` - ``1/(G0 beta)`` against ``1/ke`` (Fig. 3, Eq. 15);
* :func:`draw_parameters` - sysid's estimates against its start, with their
  95 % intervals;
* :func:`supported_phase` - the estimate's phase where the data support it.

A new Figure (on its own Agg canvas, :func:`rig.analysis.drawing.subplots`)
is made only when no ``ax`` is given; pyplot and the user's backend are
never touched.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rig.analysis.drawing import subplots
from rig.errors import ParameterError
from rig.model import units
from rig.model.params import Load
from rig.theory import closed_form as cf

__all__ = ["PHASE_CI_MAX_DEG", "draw_fig2", "draw_fig3", "draw_parameters", "draw_recording",
           "supported_phase"]

#: The per-recording figure draws the estimate's phase where its 95 % half-width
#: is at most this, deg (the half-width is t * sd of the relative error of H, in
#: radians: 45 deg is a 95 % relative error of 0.79).
PHASE_CI_MAX_DEG = 45.0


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


def _method(result) -> str:
    """The spectral method whose fits the figures show (freq unless only time ran)."""
    return "freq" if "freq" in result.methods else "time"


def _elastic(result) -> list:
    """The per-recording estimates that give alpha (elastic and isometric loads)."""
    el = [r for r in result.methods[_method(result)].per_recording if r.alpha.value is not None]
    if not el:
        raise ParameterError("no recording gives alpha (only elastic and isometric loads do); "
                             "allowed: figure = a recording's index")
    return el


def _axes(ax, n: int, **figure_kw):
    """(the n axes to draw on, what to return, the new Figure or None)."""
    if ax is None:
        fig, axes = subplots(n, 1, **figure_kw)
        return list(np.atleast_1d(axes)), axes, fig
    axes = [ax] if hasattr(ax, "plot") else list(np.ravel(np.asarray(ax, dtype=object)))
    if len(axes) != n or not all(hasattr(a, "plot") for a in axes):
        raise ParameterError(f"ax = {ax!r} gives {len(axes)} axes; allowed: None (a new "
                             f"figure) or {n} Axes")
    return axes, ax, None


def draw_recording(result, index: int = 0, ax=None):
    """One recording's gain and phase, its Eq. (8) fit and the joint model (``recording_<i>.png``).

    Parameters
    ----------
    result : rig.identify.IdentifyResult
    index : int
        The recording, in the order of the inputs.
    ax : pair of Axes, optional
        The gain's and the phase's; None: a new 7 x 6 inch Figure.

    Returns
    -------
    numpy.ndarray of Axes or the pair given
    """
    if not 0 <= int(index) < len(result.analyses):
        raise ParameterError(f"recording = {index!r} is out of range; allowed: 0 to "
                             f"{len(result.analyses) - 1}")
    method = _method(result)
    muscle = result.methods[method].muscle
    a = result.analyses[int(index)]
    (ax1, ax2), out, fig = _axes(ax, 2, figsize=(7, 6), sharex=True)
    sp = a.spectrum
    f = sp.frequency_hz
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
    if fig is not None:
        fig.tight_layout()
    return out


def _springs(el) -> np.ndarray:
    return np.array([units.stiffness_from_si(r.ke) for r in el if not math.isinf(r.ke)])


def draw_fig2(result, ax=None):
    """Fig. 2: alpha against ke, the joint fit's Eq. (9) and the paper's line (``fig2.png``).

    Parameters
    ----------
    result : rig.identify.IdentifyResult
    ax : Axes, optional
        None: a new 6 x 4 inch Figure.

    Returns
    -------
    Axes

    Raises
    ------
    ParameterError
        No recording under an elastic or isometric load (no alpha to draw).
    """
    el = _elastic(result)
    muscle = result.methods[_method(result)].muscle
    (ax,), out, fig = _axes(ax, 1, figsize=(6, 4))
    kes = _springs(el)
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
    if fig is not None:
        fig.tight_layout()
    return out


def draw_fig3(result, ax=None):
    """Fig. 3: ``1/(G0 beta)`` against ``1/ke``, slope/intercept = k (Eq. 15, 16; ``fig3.png``).

    Parameters
    ----------
    result : rig.identify.IdentifyResult
    ax : Axes, optional
        None: a new 6 x 4 inch Figure.

    Returns
    -------
    Axes

    Raises
    ------
    ParameterError
        No recording under an elastic or isometric load.
    """
    el = _elastic(result)
    method = _method(result)
    muscle = result.methods[method].muscle
    (ax,), out, fig = _axes(ax, 1, figsize=(6, 4))
    kes = _springs(el)
    pw = result.paper_way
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
    if fig is not None:
        fig.tight_layout()
    return out


def draw_parameters(parameters: dict, start: dict | None = None, ax=None, *,
                    title: str | None = None):
    """Each estimate's 95 % interval relative to it, in %, and where the fit started.

    Parameters
    ----------
    parameters : dict
        name (ki, kp, B, C, beta, k) -> :class:`rig.identify.result.Estimate`.
    start : dict, optional
        The start, paper units (``diagnostics["start"]`` of sysid).
    ax : Axes, optional
        None: a new 6 x 4 inch Figure.
    title : str, optional

    Returns
    -------
    Axes
    """
    (ax,), out, fig = _axes(ax, 1, figsize=(6, 4))
    names = [n for n, e in parameters.items() if e.value is not None]
    for i, n in enumerate(names):
        e = parameters[n]
        if e.ci95 is not None:
            lo, hi = (100.0 * (c / e.value - 1.0) for c in e.ci95)
            ax.errorbar([i], [0.0], yerr=[[-lo], [hi]], fmt="ko", ms=4, capsize=3)
        else:
            ax.plot([i], [0.0], "ks", ms=4)          # held fixed: no interval
        if start and n in start and n != "k":        # start: paper units
            conv = {"ki": units.stiffness_to_si, "kp": units.stiffness_to_si,
                    "B": units.viscosity_to_si, "C": units.force_to_si}.get(n, float)
            ax.plot([i], [100.0 * (conv(start[n]) / e.value - 1.0)], "C0x", ms=6,
                    label="start" if i == 0 else None)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xticks(range(len(names)), names)
    ax.set_ylabel("relative to the estimate (%)")
    ax.set_title(title or "estimates with their 95 % intervals", fontsize=9)
    if start:
        ax.legend(fontsize=8)
    if fig is not None:
        fig.tight_layout()
    return out

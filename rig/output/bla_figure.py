"""``bla.png``: the best linear approximation with its noise and distortion levels.

The textbook figure of the robust method (Pintelon & Schoukens 2012, Fig.
4-4; Schoukens, Vaes & Pintelon 2016): on one dB axis against frequency, the
BLA's gain, the noise level and the nonlinear distortion level (each the
standard deviation of one realisation's response, rig.analysis.bla), and the
closed form's gain beside them when the rig knows it. The numbers come from
:class:`rig.analysis.bla.BLAEstimate`; nothing here computes them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rig.output.plots import save_figure, subplots

__all__ = ["draw_bla", "plot_bla"]


def _db(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(x > 0, 20.0 * np.log10(np.where(x > 0, x, 1.0)), np.nan)


def draw_bla(ax, est, *, closed_form=None, detection: dict | None = None,
             f_max_hz: float = 100.0, floor: bool = True) -> None:
    """Draw the BLA figure on ``ax`` (dB re 1 N*s/impulse, log frequency).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    est : rig.analysis.bla.BLAEstimate
    closed_form : array_like, optional
        Closed-form response at ``est.frequency_hz`` (complex, N*s/impulse).
    detection : dict, optional
        rig.analysis.bla.detect_nonlinear_distortion's summary; its band is shaded.
    f_max_hz : float
        Highest frequency drawn, Hz.
    floor : bool
        Draw the aliasing floor where the estimate has one.
    """
    f = est.frequency_hz
    keep = (f > 0) & (f <= f_max_hz)
    fk = f[keep]
    ax.semilogx(fk, _db(est.gain[keep]), "o", ms=3, color="C0", label="BLA gain")
    if closed_form is not None:
        ax.semilogx(fk, _db(np.abs(np.asarray(closed_form)[keep])), "k-", lw=1.0,
                    label="closed form, Eq. (7)")
    ax.semilogx(fk, _db(np.sqrt(est.noise_var[keep])), "-", color="C2", lw=1.2,
                label="noise level")
    ax.semilogx(fk, _db(np.sqrt(est.distortion_var[keep])), ".", ms=4, color="C3",
                label="nonlinear distortion level")
    if floor and np.any(est.floor_var[keep] > 0):
        ax.semilogx(fk, _db(np.sqrt(est.floor_var[keep])), ":", color="0.4", lw=1.0,
                    label="aliasing floor (block-averaged force)")
    if detection and detection.get("band_hz"):
        lo, hi = detection["band_hz"]
        ax.axvspan(lo, hi, color="C3", alpha=0.12, lw=0, label="distortion detected")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("dB re 1 N s / impulse")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, loc="lower left")


def plot_bla(result, path: str | Path, *, f_max_hz: float = 100.0, title: str | None = None) -> Path:
    """Write ``bla.png`` for a periodic response (rig.workflows.linearity.PeriodicResponseResult).

    Parameters
    ----------
    result : PeriodicResponseResult
        Its ``bla``, ``closed_form`` and ``nonlinear_distortion`` are drawn.
    path : path
        The PNG file (written atomically).
    f_max_hz : float
        Highest frequency drawn, Hz.
    title : str, optional
        Figure title (default: the load and the design).
    """
    fig, ax = subplots(figsize=(7, 4.8))
    draw_bla(ax, result.bla, closed_form=result.closed_form,
             detection=result.nonlinear_distortion, f_max_hz=f_max_hz)
    if title is None:
        from rig.workflows.experiments import load_label
        lay, nd = result.layout, result.nonlinear_distortion
        verdict = "distortion detected" if nd["detected"] else "no distortion detected"
        title = (f"How linear is it? {load_label(result.recording.load)}: T {lay.period_s:g} s, "
                 f"P {lay.periods}, M {lay.realisations}; {verdict}")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)

"""Figures (PNG) of results; the numbers never depend on matplotlib.

Every figure is a :class:`matplotlib.figure.Figure` with its own Agg canvas
(:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`), never a pyplot
figure: the user's backend (``matplotlib.use``) and pyplot's list of open
figures are left as they were, and nothing needs closing.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from rig.io.recording import atomic_write

#: Keyword arguments of :func:`subplots` that belong to the Figure, not to its axes.
_FIGURE_KW = ("figsize", "dpi", "facecolor", "edgecolor", "layout")


def subplots(nrows: int = 1, ncols: int = 1, **kw):
    """A new Figure on an Agg canvas and its axes, as ``pyplot.subplots`` returns them.

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    **kw
        ``figsize`` (inches), ``dpi``, ``facecolor``, ``edgecolor`` and ``layout``
        go to :class:`matplotlib.figure.Figure`; the rest (``sharex``,
        ``squeeze``, ``gridspec_kw`` ...) to :meth:`Figure.subplots`.

    Returns
    -------
    fig : matplotlib.figure.Figure
        Not registered with pyplot: it is freed with its last reference.
    axes : Axes or array of Axes
        Squeezed as by ``pyplot.subplots`` unless ``squeeze=False``.

    Examples
    --------
    >>> fig, ax = subplots(figsize=(4, 3))
    >>> type(fig.canvas).__name__
    'FigureCanvasAgg'
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(**{k: kw.pop(k) for k in _FIGURE_KW if k in kw})
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kw)


def save_figure(fig, path: str | Path, *, dpi: float = 120) -> Path:
    """Save a figure as PNG atomically (all of it or nothing at ``path``).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        From :func:`subplots`.
    path : path
        The PNG file.
    dpi : float
        Resolution, dots per inch.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    atomic_write(Path(path), buf.getvalue())
    return Path(path)


def plot_twitch(result, path: str | Path) -> Path:
    """Simulated twitch and its closed form (Eq. 7), with the error below."""
    r = result.recording
    fig, (ax, ax2) = subplots(2, 1, figsize=(7, 5.5), sharex=True,
                             gridspec_kw={"height_ratios": [3, 1]})
    t_ms = r.time_s * 1e3
    ax.plot(t_ms, r.g_N, lw=2.0, label="MuJoCo rig")
    ax.plot(t_ms, result.force_closed_form_N, "k--", lw=1.0, label="closed form, Eq. (7)")
    ax.set_ylabel("transducer force g (N)")
    from rig.workflows.experiments import load_label
    ax.set_title(f"Twitch, {load_label(r.load)}  (dt = {r.meta['dt_s']:g} s)")
    ax.legend()
    ax2.plot(t_ms, 100 * (r.g_N - result.force_closed_form_N) / result.peak_force_N, lw=1.0)
    ax2.set_ylabel("error (% of peak)")
    ax2.set_xlabel("time (ms)")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_response(result, path: str | Path, f_max_hz: float = 100.0) -> Path:
    """Gain and phase of the estimate and of the closed form (log-log, as Fig. 4)."""
    e = result.estimate
    keep = (e.frequency_hz > 0) & (e.frequency_hz <= f_max_hz)
    f = e.frequency_hz[keep]
    fig, (ax, ax2) = subplots(2, 1, figsize=(7, 6), sharex=True)
    ax.loglog(f, np.abs(e.H[keep]), ".", ms=3, label="rig (H1 estimate)")
    ax.loglog(f, np.abs(result.closed_form[keep]), "k-", lw=1.0, label="closed form, Eq. (7)")
    ax.fill_between(f, e.gain_ci_low[keep], e.gain_ci_high[keep], alpha=0.3, lw=0)
    ax.set_ylabel("gain (N s / impulse)")
    from rig.workflows.experiments import load_label
    ax.set_title(f"Frequency response, {load_label(result.recording.load)}")
    ax.legend()
    ax2.semilogx(f, np.degrees(np.angle(e.H[keep])), ".", ms=3)
    ax2.semilogx(f, np.degrees(np.angle(result.closed_form[keep])), "k-", lw=1.0)
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    fig.tight_layout()
    return save_figure(fig, path)


__all__ = ["plot_response", "plot_twitch", "save_figure", "subplots"]

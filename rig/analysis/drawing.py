"""How the results draw themselves: each figure the commands write, drawn into given Axes.

python-control's convention: a result's ``.plot(ax=None)`` calls one plotting
function and returns the Axes it drew on; the numbers never depend on
matplotlib, which is imported only when a figure is drawn. The commands'
PNG files (:mod:`rig.output.plots`, :mod:`rig.output.bla_figure`) are these
same drawings, saved: there is one drawing of each figure.

* :func:`subplots` - a Figure on its own Agg canvas (never pyplot's);
* :func:`draw_twitch` - a twitch beside its closed form (Eq. 7), the error below;
* :func:`draw_frequency_response` - gain and phase, log frequency (as Fig. 4);
* :func:`draw_bla` - the best linear approximation with its noise and distortion levels.

A new Figure is made only when no ``ax`` is given; the user's backend
(``matplotlib.use``) and pyplot's list of figures are never touched.

Examples
--------
>>> import numpy as np
>>> from rig.analysis.response import FrequencyResponse
>>> f = np.array([1.0, 2.0, 4.0])
>>> fr = FrequencyResponse(f, np.array([1j, -1.0, -1j]), np.ones(3), 8.0,
...                        0.9 * np.ones(3), 1.1 * np.ones(3), np.zeros(3))
>>> axes = draw_frequency_response(fr)
>>> [len(a.lines) for a in axes]            # the estimate's gain, and its phase
[1, 1]
"""

from __future__ import annotations

import math

import numpy as np

from rig.errors import ParameterError

__all__ = ["axes_target", "draw_bla", "draw_frequency_response", "draw_twitch", "subplots"]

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


def axes_target(ax, panels: tuple[str, ...], **figure_kw):
    """(axes to draw on, what to return, the new Figure or None) for ``ax``.

    ``ax`` None: a new Figure with one row per panel (``figure_kw`` as for
    :func:`subplots`), returned as its squeezed axes. One Axes: the first
    panel only, on it. A sequence of Axes: one per panel, in order.
    """
    if ax is None:
        fig, axes = subplots(len(panels), 1, **figure_kw)
        return list(np.atleast_1d(axes)), axes, fig
    if hasattr(ax, "plot"):
        return [ax], ax, None
    axes = list(np.ravel(np.asarray(ax, dtype=object)))
    if len(axes) != len(panels) or not all(hasattr(a, "plot") for a in axes):
        raise ParameterError(
            f"ax = {ax!r} gives {len(axes)} axes; allowed: None (a new figure), one Axes "
            f"(the {panels[0]} only) or {len(panels)} Axes ({', '.join(panels)})")
    return axes, ax, None


def draw_twitch(time_s, force_N, closed_form_N, ax=None, *, peak_N: float,
                label: str = "MuJoCo rig", title: str | None = None):
    """A simulated twitch and its closed form (Eq. 7), with the error in % of the peak below.

    Parameters
    ----------
    time_s, force_N, closed_form_N : array_like
        Sample times (s), the simulated transducer force and Eq. (7) at the
        same times (N).
    ax : Axes or pair of Axes, optional
        None: a new 7 x 5.5 inch Figure with both panels (the twitch command's
        ``twitch.png``). One Axes: the traces only. Two: the traces and the
        error.
    peak_N : float
        The peak the error is a percentage of, N.
    label : str
        Legend entry of the simulated trace.
    title : str, optional
        Title of the traces' panel.

    Returns
    -------
    matplotlib.axes.Axes or numpy.ndarray of Axes
        ``ax`` when given; else the new Figure's two axes.
    """
    axes, out, fig = axes_target(ax, ("traces", "error"), figsize=(7, 5.5), sharex=True,
                             gridspec_kw={"height_ratios": [3, 1]})
    force_N, closed_form_N = np.asarray(force_N), np.asarray(closed_form_N)
    t_ms = np.asarray(time_s) * 1e3
    a = axes[0]
    a.plot(t_ms, force_N, lw=2.0, label=label)
    a.plot(t_ms, closed_form_N, "k--", lw=1.0, label="closed form, Eq. (7)")
    a.set_ylabel("transducer force g (N)")
    if title is not None:
        a.set_title(title)
    a.legend()
    if len(axes) > 1:
        a2 = axes[1]
        a2.plot(t_ms, 100 * (force_N - closed_form_N) / peak_N, lw=1.0)
        a2.set_ylabel("error (% of peak)")
    axes[-1].set_xlabel("time (ms)")
    if fig is not None:
        fig.tight_layout()
    return out


def draw_frequency_response(fr, ax=None, *, closed_form=None, f_max_hz: float = math.inf,
                            label: str = "rig (H1 estimate)", title: str | None = None):
    """Gain (log-log, with its 95 % interval) and phase (log frequency) of an estimate (Fig. 4).

    Parameters
    ----------
    fr : rig.analysis.response.FrequencyResponse
        The estimate; its ``H`` in N*s/impulse for a force.
    ax : Axes or pair of Axes, optional
        None: a new 7 x 6 inch Figure with both panels (the response
        command's ``response.png``). One Axes: the gain only. Two: the gain
        and the phase.
    closed_form : array_like, optional
        Complex response at ``fr.frequency_hz`` (N*s/impulse), drawn as a
        black line beside the estimate.
    f_max_hz : float
        Highest frequency drawn, Hz (the zero bin is never drawn: log axes).
    label : str
        Legend entry of the estimate.
    title : str, optional
        Title of the gain's panel.

    Returns
    -------
    matplotlib.axes.Axes or numpy.ndarray of Axes
        ``ax`` when given; else the new Figure's two axes.
    """
    axes, out, fig = axes_target(ax, ("gain", "phase"), figsize=(7, 6), sharex=True)
    f_all = np.asarray(fr.frequency_hz)
    keep = (f_all > 0) & (f_all <= f_max_hz)
    f, H = f_all[keep], np.asarray(fr.H)[keep]
    cf = None if closed_form is None else np.asarray(closed_form)[keep]
    a = axes[0]
    a.loglog(f, np.abs(H), ".", ms=3, label=label)
    if cf is not None:
        a.loglog(f, np.abs(cf), "k-", lw=1.0, label="closed form, Eq. (7)")
    a.fill_between(f, np.asarray(fr.gain_ci_low)[keep], np.asarray(fr.gain_ci_high)[keep],
                   alpha=0.3, lw=0)
    a.set_ylabel("gain (N s / impulse)")
    if title is not None:
        a.set_title(title)
    a.legend()
    if len(axes) > 1:
        a2 = axes[1]
        a2.semilogx(f, np.degrees(np.angle(H)), ".", ms=3)
        if cf is not None:
            a2.semilogx(f, np.degrees(np.angle(cf)), "k-", lw=1.0)
        a2.set_ylabel("phase (deg)")
    axes[-1].set_xlabel("frequency (Hz)")
    if fig is not None:
        fig.tight_layout()
    return out


def _db(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(x > 0, 20.0 * np.log10(np.where(x > 0, x, 1.0)), np.nan)


def draw_bla(est, ax=None, *, closed_form=None, detection: dict | None = None,
             f_max_hz: float = 100.0, floor: bool = True, title: str | None = None):
    """The BLA figure on one dB axis (re 1 N*s/impulse) against log frequency.

    The textbook figure of the robust method (Pintelon & Schoukens 2012, Fig.
    4-4; Schoukens, Vaes & Pintelon 2016): the BLA's gain, the noise level and
    the nonlinear distortion level (each the standard deviation of one
    realisation's response, rig.analysis.bla), and the closed form's gain
    beside them when it is known.

    Parameters
    ----------
    est : rig.analysis.bla.BLAEstimate
    ax : matplotlib.axes.Axes, optional
        Drawn on; None: a new 7 x 4.8 inch Figure (``bla.png``).
    closed_form : array_like, optional
        Closed-form response at ``est.frequency_hz`` (complex, N*s/impulse).
    detection : dict, optional
        rig.analysis.bla.detect_nonlinear_distortion's summary; its band is shaded.
    f_max_hz : float
        Highest frequency drawn, Hz.
    floor : bool
        Draw the aliasing floor where the estimate has one.
    title : str, optional
        The axes' title (font size 9).

    Returns
    -------
    matplotlib.axes.Axes
    """
    axes, out, fig = axes_target(ax, ("BLA",), figsize=(7, 4.8))
    a = axes[0]
    f = est.frequency_hz
    keep = (f > 0) & (f <= f_max_hz)
    fk = f[keep]
    a.semilogx(fk, _db(est.gain[keep]), "o", ms=3, color="C0", label="BLA gain")
    if closed_form is not None:
        a.semilogx(fk, _db(np.abs(np.asarray(closed_form)[keep])), "k-", lw=1.0,
                   label="closed form, Eq. (7)")
    a.semilogx(fk, _db(np.sqrt(est.noise_var[keep])), "-", color="C2", lw=1.2,
               label="noise level")
    a.semilogx(fk, _db(np.sqrt(est.distortion_var[keep])), ".", ms=4, color="C3",
               label="nonlinear distortion level")
    if floor and np.any(est.floor_var[keep] > 0):
        a.semilogx(fk, _db(np.sqrt(est.floor_var[keep])), ":", color="0.4", lw=1.0,
                   label="aliasing floor (block-averaged force)")
    if detection and detection.get("band_hz"):
        lo, hi = detection["band_hz"]
        a.axvspan(lo, hi, color="C3", alpha=0.12, lw=0, label="distortion detected")
    a.set_xlabel("frequency (Hz)")
    a.set_ylabel("dB re 1 N s / impulse")
    a.grid(True, which="both", lw=0.3, alpha=0.5)
    a.legend(fontsize=8, loc="lower left")
    if title is not None:
        a.set_title(title, fontsize=9)
    if fig is not None:
        fig.tight_layout()
    return out

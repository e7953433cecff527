"""Figures (PNG) of results; the numbers never depend on matplotlib.

Each figure is the result's own drawing (its ``.plot()``, from
:mod:`rig.analysis.drawing`), saved: the commands' files and a notebook's
figure are one drawing. Every figure is a :class:`matplotlib.figure.Figure`
with its own Agg canvas (:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`),
never a pyplot figure: the user's backend (``matplotlib.use``) and pyplot's
list of open figures are left as they were, and nothing needs closing.
"""

from __future__ import annotations

import io
from pathlib import Path

from rig.analysis.drawing import subplots
from rig.io.recording import atomic_write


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
    """Write ``twitch.png``: the twitch and its closed form (Eq. 7), the error below.

    The drawing is :meth:`rig.workflows.experiments.TwitchResult.plot`'s.
    """
    return save_figure(result.plot()[0].figure, path)


def plot_response(result, path: str | Path, f_max_hz: float = 100.0) -> Path:
    """Write ``response.png``: gain and phase of the estimate and of the closed form (Fig. 4).

    The drawing is :meth:`rig.workflows.experiments.ResponseResult.plot`'s, also
    for a periodic result (whose own ``plot`` draws the BLA figure).
    """
    from rig.workflows.experiments import ResponseResult
    return save_figure(ResponseResult.plot(result, f_max_hz=f_max_hz)[0].figure, path)


__all__ = ["plot_response", "plot_twitch", "save_figure", "subplots"]

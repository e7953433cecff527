"""``bla.png``: the best linear approximation with its noise and distortion levels.

The figure is the periodic result's own drawing
(:meth:`rig.workflows.linearity.PeriodicResponseResult.plot`, from
:func:`rig.analysis.drawing.draw_bla`), saved. The numbers come from
:class:`rig.analysis.bla.BLAEstimate`; nothing here computes them.
"""

from __future__ import annotations

from pathlib import Path

from rig.output.plots import save_figure

__all__ = ["plot_bla"]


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
    return save_figure(result.plot(f_max_hz=f_max_hz, title=title).figure, path)

"""Figures and report.md of a reproduction: kept importable from here.

They live in :mod:`rig.reproduce.figures` and :mod:`rig.reproduce.report`.
"""

from .reproduce.figures import (FIGURES, plot_fig2, plot_fig3, plot_fig4, plot_fig5,
                                plot_partridge, write_figures)
from .reproduce.report import report_markdown, write_report

__all__ = ["FIGURES", "plot_fig2", "plot_fig3", "plot_fig4", "plot_fig5", "plot_partridge",
           "report_markdown", "write_figures", "write_report"]

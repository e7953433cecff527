"""Figures and report.md of a reproduction: kept importable from here.

They live in :mod:`rig.output.reproduce.figures` and :mod:`rig.output.reproduce.report`.
"""

from rig.output.reproduce.figures import (
    FIGURES,
    plot_fig2,
    plot_fig3,
    plot_fig4,
    plot_fig5,
    plot_partridge,
    write_figures,
)
from rig.output.reproduce.report import report_markdown, write_report

__all__ = ["FIGURES", "plot_fig2", "plot_fig3", "plot_fig4", "plot_fig5", "plot_partridge",
           "report_markdown", "write_figures", "write_report"]

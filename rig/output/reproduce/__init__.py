"""Figures and report.md of a reproduction: kept importable from here.

* :mod:`.figures` - the figures (PNG), drawn from the results dict;
* :mod:`.report` - report.md: paper, closed form and rig side by side;
* :mod:`.open_questions` - open-questions.md and fig4-candidates.png of
  ``rig reproduce --open-questions``.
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

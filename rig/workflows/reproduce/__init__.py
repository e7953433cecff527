"""Reproduce the paper's Figs. 2-5, Table 1 and Partridge's experiment.

Bawa, Mannard & Stein (1976). One protocol (:class:`Protocol`) lists every
simulated experiment; :func:`run_reproduction` simulates them all in one call
to :func:`rig.engines.mujoco.simulate` (parallel threads) and :func:`analyse` turns
the recordings into one JSON-ready results dict; :mod:`rig.output.reproduce`
draws it (figures and report.md). Every estimate comes from the simulated
recordings; the truth (the muscle simulated) and the closed form are only put
beside it, with the paper's own numbers where it prints them.

Modules, in the order the data flows:

* :mod:`.protocol`: the experiments and their loads;
* :mod:`.run`: simulate a protocol and analyse it;
* :mod:`.fig23`: Figs. 2-3 (alpha against ke, B, kp, ki two ways, k, C);
* :mod:`.fig45`: Figs. 4-5 (gain peaks, twitch periods);
* :mod:`.partridge`: Partridge's experiment (Eqs. 18-22), with the
  high-frequency slope band chosen from the recordings;
* :mod:`.analysis`: all of them, Table 1 and the accuracy checks;
* :mod:`.estimate`: the estimates of a variant's run (records that need not
  end at rest);
* :mod:`.misfit`: whether the linear model fits a run of the open-questions study
  (``rig identify``'s lack-of-fit test);
* :mod:`.open_questions`, :mod:`.gain_ratio`: the paper's open question
  (Fig. 4's low-frequency gains under each candidate cause;
  ``rig reproduce --open-questions``);
* :mod:`.paper`, :mod:`.common`: the paper's numbers; shared helpers.
"""

from rig.workflows.reproduce.analysis import TARGETS, analyse, checks
from rig.analysis.paper_way import fit_eq9
from rig.workflows.reproduce.fig23 import analyse_fig2, analyse_fig3
from rig.workflows.reproduce.fig45 import (
    PEAK_F_MAX_HZ,
    PEAK_F_MIN_HZ,
    PEAK_MIN_PROMINENCE,
    analyse_fig4,
    analyse_fig5,
    gain_peak_hz,
)
from rig.workflows.reproduce.paper import (
    PAPER_FIG2,
    PAPER_FIG3,
    PAPER_FIG4,
    PAPER_FIG4_HZ,
    PAPER_FIG5_MS,
    PAPER_TABLE1,
)
from rig.workflows.reproduce.partridge import (
    PARTRIDGE_F_BAND_HZ,
    PARTRIDGE_X_BAND_HZ,
    SLOPE_F_HI_HZ,
    SLOPE_F_LO_CANDIDATES_HZ,
    SLOPE_SETTLED_SPREAD,
    SlopeBand,
    analyse_partridge,
    slope_band_hz,
    subband_slopes,
)
from rig.workflows.reproduce.protocol import (
    DEFAULT,
    FIG4_KE_G_PER_MM,
    FIG4_MASSES_G,
    PROTOCOLS,
    QUICK,
    Protocol,
    check_protocol,
    protocol_loads,
)
from rig.workflows.reproduce.gain_ratio import LOW_FREQ_BAND_HZ, band_ratio
from rig.workflows.reproduce.open_questions import (
    CANDIDATES,
    OPEN_QUESTIONS_MAX_DURATION_S,
    QUICK_CANDIDATES,
    Candidate,
    open_questions_protocol,
    run_open_questions,
)
from rig.workflows.reproduce.run import run_reproduction

__all__ = [
    "CANDIDATES", "Candidate", "LOW_FREQ_BAND_HZ", "OPEN_QUESTIONS_MAX_DURATION_S",
    "QUICK_CANDIDATES", "band_ratio", "open_questions_protocol", "run_open_questions",
    "DEFAULT", "FIG4_KE_G_PER_MM", "FIG4_MASSES_G", "PAPER_FIG2", "PAPER_FIG3",
    "PAPER_FIG4", "PAPER_FIG4_HZ", "PAPER_FIG5_MS", "PAPER_TABLE1", "PARTRIDGE_F_BAND_HZ",
    "PARTRIDGE_X_BAND_HZ", "PEAK_F_MAX_HZ", "PEAK_F_MIN_HZ", "PEAK_MIN_PROMINENCE", "PROTOCOLS",
    "Protocol", "QUICK", "SLOPE_F_HI_HZ", "SLOPE_F_LO_CANDIDATES_HZ", "SLOPE_SETTLED_SPREAD",
    "SlopeBand", "TARGETS", "analyse", "analyse_fig2", "analyse_fig3", "analyse_fig4",
    "analyse_fig5", "analyse_partridge", "check_protocol", "checks", "fit_eq9", "gain_peak_hz",
    "protocol_loads", "run_reproduction", "slope_band_hz", "subband_slopes",
]

"""The paper's own numbers (shared/paper/EQUATIONS.md, "Numbers the paper reports").

Paper units: g weight, g/mm, g*s/mm, 1/s, ms; mass keys are grams of mass.
"""

from __future__ import annotations

#: Fig. 2 (one plantaris muscle): the weak-spring line and what it gives.
PAPER_FIG2 = {"slope_per_s_per_g_per_mm": 0.24, "slope_se": 0.06, "intercept_per_s": 21.5,
              "intercept_se": 2.0, "correlation": 0.77, "B_g_s_per_mm": 4.1,
              "kp_g_per_mm": 90.0, "alpha_isometric_per_s": 74.4, "ki_g_per_mm": 220.0,
              "k_g_per_mm": 63.0}
#: Fig. 3: k from G0*beta (Eq. 15) and C (Eq. 14).
PAPER_FIG3 = {"k_g_per_mm": 66.0, "C_g": 300.0}
#: Table 1: means of at least eight muscles.
PAPER_TABLE1 = {"k_alpha_g_per_mm": 79.0, "k_G0beta_g_per_mm": 47.0, "ki_g_per_mm": 380.0,
                "kp_g_per_mm": 103.0, "B_g_s_per_mm": 6.4, "C_g": 999.0}
#: Figs. 4-5 (ke = 66 g/mm), keyed by the mass in grams: gain peaks and periods.
PAPER_FIG4 = {"40": "above 30 Hz, small", "300": "10-15 Hz", "1500": "about 5 Hz"}
PAPER_FIG4_HZ = {"40": None, "300": 12.5, "1500": 5.0}
PAPER_FIG5_MS = {"40": None, "300": 70.0, "1500": 180.0}

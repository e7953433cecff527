"""Figs. 2-3: alpha against ke, B, kp and ki two ways, k and C (Eqs. 9-16).

Fig. 2: alpha for each external spring ke is the visco-elastic rate of a
second-order fit (Eq. 8) to the H1 estimate over 0.5-50 Hz; which of the two
fitted rates is alpha is decided across the whole sweep by
:func:`rig.analysis.fitting.assign_rates_by_constancy` (beta is the rate that stays
constant). Then B, kp, ki two ways:

(a) the paper's way: a straight line alpha = (kp + ke)/B (Eq. 10) over the
    weak springs, B = 1/slope and kp = intercept/slope, and ki from the
    isometric alpha through Eq. (11), ki = alpha_iso*B - kp. "Weak" is the
    weakest springs of the sweep (``Protocol.n_weak``); the fit is repeated
    for other numbers of weak springs to show how the bias depends on them.
(b) a least-squares fit of the exact Eq. (9) over the whole sweep, isometric
    included.

k = kp*ki/(kp + ki) (Eq. 16) both ways. Both methods live in
:mod:`rig.analysis.paper_way` (``rig identify`` reports them too).

Fig. 3: 1/(G0*beta) against 1/ke (G0, beta from the fits; the isometric point
sits at 1/ke = 0), a straight line; Eq. (15) gives slope = kp/C and intercept
= (kp + ki)/(ki*C), so k = slope/intercept (Eq. 16). C from Eq. (14):
C = G0_iso*beta_iso*(kp + ki)/ki with the isometric fit's G0 and beta and kp,
ki of the Eq. (9) fit (b).

Paper units throughout (g/mm, g*s/mm, g, 1/s).
"""

from __future__ import annotations

import math

import numpy as np

from rig.theory import closed_form as cf
from rig.model import units
from rig.workflows.experiments import ResponseResult
from rig.analysis.paper_way import (LineFit, assign_rates_by_constancy, fit_eq9, fit_line,
                                    paper_line_method)
from rig.model.params import Muscle
from rig.workflows.reproduce.common import rel as _rel
from rig.workflows.reproduce.common import truth as _truth
from rig.workflows.reproduce.paper import PAPER_FIG2, PAPER_FIG3
from rig.workflows.reproduce.protocol import Protocol


def analyse_fig2(muscle: Muscle, protocol: Protocol, sweep: list[ResponseResult]) -> tuple:
    """Fig. 2 both ways; returns ``(fig2, fig2_exact, rates)``."""
    truth = _truth(muscle)
    ke_g = np.array(protocol.springs_g_per_mm, dtype=float)
    rates = assign_rates_by_constancy([r.fit for r in sweep])
    alpha = np.array(rates.alpha_per_s)
    alpha_cf = np.array([cf.alpha(muscle, r.recording.load) for r in sweep])
    a_fin, a_iso = alpha[:-1], float(alpha[-1])
    n = protocol.n_weak
    pw = paper_line_method(ke_g[:n], a_fin[:n], a_iso)
    pw_cf = paper_line_method(ke_g[:n], alpha_cf[:-1][:n], float(alpha_cf[-1]))
    line = pw.line
    variants = []
    for m in protocol.weak_variants:
        v = paper_line_method(ke_g[:m], a_fin[:m], a_iso)
        vc = paper_line_method(ke_g[:m], alpha_cf[:-1][:m], float(alpha_cf[-1]))
        variants.append({
            "n_weak": m, "ke_max_g_per_mm": float(ke_g[m - 1]),
            "ke_max_over_ki_truth": float(ke_g[m - 1] / truth["ki_g_per_mm"]),
            "B_g_s_per_mm": v.B, "kp_g_per_mm": v.kp, "ki_g_per_mm": v.ki,
            "k_g_per_mm": v.k, "correlation": v.line.r,
            "B_closed_form_g_s_per_mm": vc.B, "kp_closed_form_g_per_mm": vc.kp,
            "ki_closed_form_g_per_mm": vc.ki, "k_closed_form_g_per_mm": vc.k,
            "bias": {q: _rel(getattr(v, q),
                             truth[f"{q}_g_per_mm" if q != "B" else "B_g_s_per_mm"])
                     for q in ("B", "kp", "ki", "k")}})
    fig2 = {
        "ke_g_per_mm": ke_g.tolist(),
        "alpha_per_s": a_fin.tolist(),
        "alpha_closed_form_per_s": alpha_cf[:-1].tolist(),
        "alpha_rel_error": (a_fin / alpha_cf[:-1] - 1.0).tolist(),
        "beta_per_s": list(rates.beta_per_s[:-1]),
        "beta_isometric_per_s": rates.beta_per_s[-1],
        "beta_log_spread": rates.beta_log_spread,
        "alpha_log_spread": rates.alpha_log_spread,
        "alpha_isometric_per_s": a_iso,
        "alpha_isometric_closed_form_per_s": float(alpha_cf[-1]),
        "alpha_isometric_paper_per_s": PAPER_FIG2["alpha_isometric_per_s"],
        "alpha_isometric_rel_error": _rel(a_iso, float(alpha_cf[-1])),
        "max_abs_alpha_rel_error": float(np.max(np.abs(alpha / alpha_cf - 1.0))),
        "weak_rule": f"the weakest {n} springs of the sweep (ke <= {ke_g[n - 1]:g} g/mm)",
        "n_weak": n, "weak_ke_max_g_per_mm": float(ke_g[n - 1]),
        "slope_per_s_per_g_per_mm": line.slope, "slope_se": line.slope_se,
        "intercept_per_s": line.intercept, "intercept_se": line.intercept_se,
        "correlation": line.r,
        "slope_closed_form_per_s_per_g_per_mm": pw_cf.line.slope,
        "intercept_closed_form_per_s": pw_cf.line.intercept,
        "slope_truth_per_s_per_g_per_mm": 1.0 / truth["B_g_s_per_mm"],
        "intercept_truth_per_s": truth["kp_g_per_mm"] / truth["B_g_s_per_mm"],
        "slope_paper_per_s_per_g_per_mm": PAPER_FIG2["slope_per_s_per_g_per_mm"],
        "intercept_paper_per_s": PAPER_FIG2["intercept_per_s"],
        "correlation_paper": PAPER_FIG2["correlation"],
        "weak_cutoffs": variants,
    }
    for q, unit in (("B", "g_s_per_mm"), ("kp", "g_per_mm"), ("ki", "g_per_mm"),
                    ("k", "g_per_mm")):
        fig2[f"{q}_{unit}"] = getattr(pw, q)
        fig2[f"{q}_closed_form_{unit}"] = getattr(pw_cf, q)
        fig2[f"{q}_truth_{unit}"] = truth[f"{q}_{unit}"]
        fig2[f"{q}_paper_{unit}"] = PAPER_FIG2[f"{q}_{unit}"]
        fig2[f"{q}_bias"] = _rel(getattr(pw, q), truth[f"{q}_{unit}"])
    ke_all = np.concatenate([ke_g, [math.inf]])
    ex = fit_eq9(ke_all, alpha, (pw.B, pw.kp, max(pw.ki, 1.0)))
    fig2_exact = {"method": "least squares of Eq. (9) over the whole sweep incl. isometric "
                            "(relative residuals)"}
    for q, unit in (("B", "g_s_per_mm"), ("kp", "g_per_mm"), ("ki", "g_per_mm"),
                    ("k", "g_per_mm")):
        fig2_exact[f"{q}_{unit}"] = ex[q]
        if q != "k":
            fig2_exact[f"{q}_se_{unit}"] = ex[f"{q}_se"]
        fig2_exact[f"{q}_truth_{unit}"] = truth[f"{q}_{unit}"]
        fig2_exact[f"{q}_paper_{unit}"] = PAPER_FIG2[f"{q}_{unit}"]
        fig2_exact[f"{q}_rel_error"] = _rel(ex[q], truth[f"{q}_{unit}"])
    fig2_exact["rms_rel_residual"] = ex["rms_rel_residual"]
    return fig2, fig2_exact, rates


def analyse_fig3(muscle: Muscle, sweep: list[ResponseResult], rates, fig2_exact: dict,
                 fig2: dict) -> dict:
    """1/(G0 beta) against 1/ke (Eq. 15), k = slope/intercept, C from Eq. (14)."""
    truth = _truth(muscle)
    ke_g = np.array([units.stiffness_from_si(r.recording.load.ke) for r in sweep])
    inv_ke = np.where(np.isinf(ke_g), 0.0, 1.0 / ke_g)            # mm/g; isometric at 0
    G0_g_s = np.array([units.force_from_si(r.fit.G0) for r in sweep])   # g*s/impulse
    beta = np.array(rates.beta_per_s)
    y = 1.0 / (G0_g_s * beta)                                      # 1/g per impulse
    y_cf = np.array([1.0 / units.force_from_si(1.0 / cf.inverse_G0_beta(muscle, r.recording.load))
                     for r in sweep])
    line: LineFit = fit_line(inv_ke, y)
    k = line.slope / line.intercept
    kp, ki = fig2_exact["kp_g_per_mm"], fig2_exact["ki_g_per_mm"]
    C = G0_g_s[-1] * beta[-1] * (kp + ki) / ki                     # Eq. (14)
    kp_a, ki_a = fig2["kp_g_per_mm"], fig2["ki_g_per_mm"]
    return {
        "inv_ke_mm_per_g": inv_ke.tolist(), "inv_G0_beta_per_g": y.tolist(),
        "inv_G0_beta_closed_form_per_g": y_cf.tolist(),
        "G0_g_s_per_impulse": G0_g_s.tolist(),
        "G0_closed_form_g_s_per_impulse": [units.force_from_si(cf.G0(muscle, r.recording.load))
                                           for r in sweep],
        "beta_per_s": beta.tolist(),
        "slope_per_mm": line.slope, "slope_se": line.slope_se,
        "intercept_per_g": line.intercept, "intercept_se": line.intercept_se,
        "correlation": line.r,
        "slope_truth_per_mm": truth["kp_g_per_mm"] / truth["C_g"],
        "intercept_truth_per_g": (truth["kp_g_per_mm"] + truth["ki_g_per_mm"])
                                 / (truth["ki_g_per_mm"] * truth["C_g"]),
        "k_g_per_mm": k, "k_truth_g_per_mm": truth["k_g_per_mm"],
        "k_paper_g_per_mm": PAPER_FIG3["k_g_per_mm"], "k_rel_error": _rel(k, truth["k_g_per_mm"]),
        "C_g": C, "C_truth_g": truth["C_g"], "C_paper_g": PAPER_FIG3["C_g"],
        "C_rel_error": _rel(C, truth["C_g"]),
        "C_method": "Eq. (14): C = G0_iso*beta_iso*(kp + ki)/ki, G0 and beta of the isometric "
                    "fit, kp and ki of the Eq. (9) fit",
        "C_paper_way_g": G0_g_s[-1] * beta[-1] * (kp_a + ki_a) / ki_a,
        "C_from_slope_g": kp / line.slope,
    }

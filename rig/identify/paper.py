"""The paper's way (Figs. 2 and 3) on the per-recording estimates, reported beside the joint fit.

Bawa, Mannard & Stein estimate B and kp from a straight line of alpha
against ke over weak springs (Eq. 10, slope 1/B, intercept kp/B), ki from
the isometric alpha (Eq. 11), k from Eq. (16), and independently k from the
line of ``1/(G0 beta)`` against ``1/ke`` (Eq. 15, slope/intercept) and C from
Eq. (14). Eq. (10) is only the weak-spring limit of Eq. (9), so the line is
biased (+33 % on B with springs up to 0.3 ki, ``rig reproduce``); the line
and the exact Eq. (9) fit are those of :mod:`rig.analysis.paper_way`, which
``rig reproduce`` uses too.

Which springs are "weak": those up to :data:`WEAK_KE_MAX_G_PER_MM` (the
range of the paper's Fig. 2 line), or the three weakest where fewer lie
there (a line needs three points for its standard errors).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from rig.model import units
from rig.analysis.paper_way import assign_rates_by_constancy, fit_eq9, fit_line, paper_line_method

__all__ = ["WEAK_KE_MAX_G_PER_MM", "paper_way"]

#: Springs up to this (g/mm) are the paper's weak springs (Fig. 2).
WEAK_KE_MAX_G_PER_MM = 66.0


def _null(reason: str) -> dict:
    return {"value": None, "ci95": None, "reason": reason}


def paper_way(rates, G0s, loads) -> dict:
    """Figs. 2-3 of the paper from per-recording ``(fast, slow)`` rates and G0 (SI).

    Parameters
    ----------
    rates : list of (float, float)
        Each elastic or isometric recording's two rates, 1/s.
    G0s : list of float
        Their zero-frequency gains, N*s per impulse.
    loads : list of Load
        Their loads.

    Returns
    -------
    dict
        JSON-ready, paper units: the Fig. 2 line (slope, intercept with
        standard errors, r), ``B_g_s_per_mm`` and ``kp_g_per_mm`` with 95 %
        intervals from the line, ``ki_g_per_mm`` and ``k_g_per_mm`` (values),
        the Fig. 3 line and ``k_from_G0_beta_g_per_mm``, ``C_g`` (Eq. 14), the
        exact Eq. (9) fit over all loads (``eq9_fit``), and ``available`` /
        ``reason`` when the loads do not allow it.
    """
    if len(rates) < 3 or len({ld.ke for ld in loads}) < 3:
        return {"available": False,
                "reason": "the paper's lines need at least three elastic or isometric loads "
                          "(two weak springs and the isometric at the least)"}
    asg = assign_rates_by_constancy(rates)
    alpha = np.array(asg.alpha_per_s)
    beta = np.array(asg.beta_per_s)
    ke_g = np.array([units.stiffness_from_si(ld.ke) for ld in loads])
    iso = np.isinf(ke_g)
    out = {"available": True,
           "method": "Fig. 2: alpha vs ke over the weak springs (Eq. 10), ki from the isometric "
                     "alpha (Eq. 11); Fig. 3: 1/(G0 beta) vs 1/ke (Eq. 15); C from Eq. (14); "
                     "beta told from alpha by constancy across the loads",
           "alpha_per_s": alpha.tolist(), "beta_per_s": beta.tolist(),
           "ke_g_per_mm": [None if math.isinf(k) else float(k) for k in ke_g]}
    fin = np.flatnonzero(~iso)
    order = fin[np.argsort(ke_g[fin])]
    weak = [i for i in order if ke_g[i] <= WEAK_KE_MAX_G_PER_MM]
    if len(weak) < 3:
        weak = list(order[:3])
    out["weak_springs_g_per_mm"] = [float(ke_g[i]) for i in weak]
    if len(weak) < 3 or not iso.any():
        out.update({k: _null("needs three finite springs and the isometric load")
                    for k in ("B_g_s_per_mm", "kp_g_per_mm", "ki_g_per_mm", "k_g_per_mm")})
    else:
        a_iso = float(alpha[iso][0])
        pw = paper_line_method(ke_g[weak], alpha[weak], a_iso)
        line = pw.line
        t = float(stats.t.ppf(0.975, line.n - 2))
        xm = float(np.mean(ke_g[weak]))
        cov_si = -xm * line.slope_se ** 2           # cov(slope, intercept) of OLS
        lo_s, hi_s = line.slope - t * line.slope_se, line.slope + t * line.slope_se
        B_ci = [1.0 / hi_s, 1.0 / lo_s] if lo_s > 0 else None
        kp = pw.kp
        g = np.array([-line.intercept / line.slope ** 2, 1.0 / line.slope])   # d kp/d(s, i)
        C2 = np.array([[line.slope_se ** 2, cov_si], [cov_si, line.intercept_se ** 2]])
        se_kp = math.sqrt(max(float(g @ C2 @ g), 0.0))
        out["fig2_line"] = {"slope_per_s_per_g_per_mm": line.slope, "slope_se": line.slope_se,
                            "intercept_per_s": line.intercept,
                            "intercept_se": line.intercept_se, "correlation": line.r,
                            "n": line.n}
        out["B_g_s_per_mm"] = {"value": pw.B, "ci95": B_ci}
        out["kp_g_per_mm"] = {"value": kp, "ci95": [kp - t * se_kp, kp + t * se_kp]}
        out["ki_g_per_mm"] = {"value": pw.ki, "ci95": None,
                              "reason": "the straight-line method gives no interval for ki"}
        out["k_g_per_mm"] = {"value": pw.k, "ci95": None,
                             "reason": "the straight-line method gives no interval for k"}
        out["alpha_isometric_per_s"] = a_iso
    # Fig. 3: 1/(G0 beta) against 1/ke (isometric at 0).
    G0_g = np.array([units.force_from_si(g) for g in G0s])
    y = 1.0 / (G0_g * beta)
    x = np.where(iso, 0.0, 1.0 / np.where(iso, 1.0, ke_g))
    l3 = fit_line(x, y)
    k3 = l3.slope / l3.intercept
    out["fig3_line"] = {"slope_per_mm": l3.slope, "slope_se": l3.slope_se,
                        "intercept_per_g": l3.intercept, "intercept_se": l3.intercept_se,
                        "correlation": l3.r, "n": l3.n}
    out["k_from_G0_beta_g_per_mm"] = {"value": k3, "ci95": None,
                                      "reason": "a ratio of line coefficients; no interval"}
    if iso.any() and isinstance(out.get("ki_g_per_mm"), dict) and \
            out["ki_g_per_mm"].get("value") is not None:
        kp, ki = out["kp_g_per_mm"]["value"], out["ki_g_per_mm"]["value"]
        C = float(G0_g[iso][0] * beta[iso][0] * (kp + ki) / ki)
        out["C_g"] = {"value": C, "ci95": None,
                      "reason": "Eq. (14) with the line's kp and ki; no interval"}
    else:
        out["C_g"] = _null("Eq. (14) needs the isometric load and the line's kp, ki")
    ke_all = np.where(iso, np.inf, ke_g)
    try:
        guess = (out["B_g_s_per_mm"]["value"] or 5.0, out["kp_g_per_mm"]["value"] or 50.0,
                 max(out["ki_g_per_mm"]["value"] or 200.0, 1.0))
        ex = fit_eq9(ke_all, alpha, guess)
        out["eq9_fit"] = {k: ex[k] for k in ("B", "kp", "ki", "k", "B_se", "kp_se", "ki_se",
                                             "rms_rel_residual")}
        out["eq9_fit"]["units"] = "g/mm, g*s/mm (B)"
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        out["eq9_fit"] = {"available": False, "reason": f"Eq. (9) fit failed: {exc}"}
    return out

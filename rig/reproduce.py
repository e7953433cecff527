"""Reproduce the paper's Figs. 2-5, Table 1 and Partridge's experiment.

Bawa, Mannard & Stein (1976). One protocol (:class:`Protocol`) lists every
simulated experiment; :func:`run_reproduction` simulates them all in one call
to :func:`rig.simulate.simulate` (parallel threads) and :func:`analyse` turns
the recordings into one JSON-ready results dict. Every estimate comes from
the simulated recordings (fits of the estimated frequency responses, features
of the simulated twitches); the truth (the muscle simulated) and the closed
form (:mod:`rig.closed_form`) are only put beside it, with the paper's own
numbers where it prints them.

Units: SI inside; the results are in the paper's units (g weight, g/mm,
g*s/mm, grams of mass, 1/s, Hz, ms) with the unit in every key, plus SI for
Table 1.

Estimates
---------
* Fig. 2: alpha for each external spring ke is the visco-elastic rate of a
  second-order fit (Eq. 8) to the H1 estimate over 0.5-50 Hz; which of the
  two fitted rates is alpha is decided across the whole sweep by
  :func:`rig.fitting.assign_rates_by_constancy` (beta is the rate that stays
  constant). Then B, kp, ki two ways:

  (a) the paper's way: a straight line alpha = (kp + ke)/B (Eq. 10) over the
      weak springs, B = 1/slope and kp = intercept/slope, and ki from the
      isometric alpha through Eq. (11), ki = alpha_iso*B - kp. "Weak" is the
      weakest half of the sweep (``Protocol.n_weak``); the fit is repeated for
      other numbers of weak springs to show how the bias depends on them.
  (b) a least-squares fit of the exact Eq. (9) over the whole sweep,
      isometric included.

  k = kp*ki/(kp + ki) (Eq. 16) both ways.
* Fig. 3: 1/(G0*beta) against 1/ke (G0, beta from the fits; the isometric
  point sits at 1/ke = 0), a straight line; Eq. (15) gives slope = kp/C and
  intercept = (kp + ki)/(ki*C), so k = slope/intercept (Eq. 16). C from
  Eq. (14): C = G0_iso*beta_iso*(kp + ki)/ki with the isometric fit's G0 and
  beta and kp, ki of the Eq. (9) fit (b).
* Fig. 4: the resonance peak is the most prominent local maximum (f > 0.5 Hz)
  of the lightly smoothed estimated gain, refined by a parabola in log-log;
  None where there is none.
* Fig. 5: the damped-oscillation period measured on the simulated twitch
  (:func:`rig.closed_form.twitch_features`).
* Partridge: weak spring, masses over a factor >= 28. Low-frequency movement
  amplitude: mean |X| (H1 of the muscle length x) over (0, 0.2] Hz, where the
  closed form is within 0.2 % of X(0) (Eq. 18) for every mass; the muscle's
  force F: mean |F| over 1-3 Hz, above the zero of Eq. (21) at
  sqrt(ke/M); high-frequency slopes of log|G|, log|F| against log f over a
  band chosen from the closed form of the heaviest mass (the lowest band
  edge at which its slopes are within 0.05 of -4 and -2).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.optimize

from . import closed_form as cf
from . import units
from .errors import ParameterError
from .experiments import (BAND_HZ, ResponseResult, TwitchResult, response_condition,
                          response_result, twitch_condition, twitch_result)
from .fitting import LineFit, assign_rates_by_constancy, fit_line
from .model import DEFAULT_DT
from .params import Load, Muscle
from .simulate import ProgressFn, simulate
from .spectra import FrequencyResponse, estimate_frequency_response_full_record

#: The paper's own numbers (EQUATIONS.md, "Numbers the paper reports").
PAPER_FIG2 = {"slope_per_s_per_g_per_mm": 0.24, "slope_se": 0.06, "intercept_per_s": 21.5,
              "intercept_se": 2.0, "correlation": 0.77, "B_g_s_per_mm": 4.1,
              "kp_g_per_mm": 90.0, "alpha_isometric_per_s": 74.4, "ki_g_per_mm": 220.0,
              "k_g_per_mm": 63.0}
PAPER_FIG3 = {"k_g_per_mm": 66.0, "C_g": 300.0}
PAPER_TABLE1 = {"k_alpha_g_per_mm": 79.0, "k_G0beta_g_per_mm": 47.0, "ki_g_per_mm": 380.0,
                "kp_g_per_mm": 103.0, "B_g_s_per_mm": 6.4, "C_g": 999.0}
PAPER_FIG4 = {"40": "above 30 Hz, small", "300": "10-15 Hz", "1500": "about 5 Hz"}
PAPER_FIG4_HZ = {"40": None, "300": 12.5, "1500": 5.0}
PAPER_FIG5_MS = {"40": None, "300": 70.0, "1500": 180.0}

#: Fig. 4-5 loads: ke = 66 g/mm and these masses, g.
FIG4_KE_G_PER_MM = 66.0
FIG4_MASSES_G = (40.0, 300.0, 1500.0)
#: Partridge: low-frequency bands, Hz (see the module docstring).
PARTRIDGE_X_BAND_HZ = (0.0, 0.2)
PARTRIDGE_F_BAND_HZ = (1.0, 3.0)
#: Partridge high-frequency band: upper edge (the estimator's default f_max,
#: well below the 500 Hz Nyquist frequency of the 1 kHz log) and candidate
#: lower edges, Hz; tolerance of the closed-form slope against -4 / -2.
SLOPE_F_HI_HZ = 200.0
SLOPE_F_LO_CANDIDATES_HZ = (20.0, 30.0, 50.0, 80.0, 100.0)
SLOPE_ASYMPTOTE_TOLERANCE = 0.05
#: Peak search: frequencies above this, Hz; a local maximum counts when it
#: rises this fraction above the lowest gain before it (0.1 %: ten times the
#: estimate's gain error, far below the 40 g peak's prominence).
PEAK_F_MIN_HZ = 0.5
PEAK_F_MAX_HZ = 100.0
PEAK_MIN_PROMINENCE = 1e-3


@dataclass(frozen=True)
class Protocol:
    """The set of simulated experiments.

    Attributes
    ----------
    name : str
        ``"default"`` or ``"quick"``.
    springs_g_per_mm : tuple of float
        Fig. 2-3 sweep of external springs, g/mm (ascending; the isometric
        condition is added).
    n_weak : int
        How many of the weakest springs the paper's straight line (Eq. 10)
        uses; ``weak_variants`` lists other counts to show the bias.
    weak_variants : tuple of int
    partridge_ke_g_per_mm : float
        Weak spring of Partridge's experiment, g/mm.
    partridge_masses_g : tuple of float
        Masses, g (largest/smallest >= 28).
    duration_s : float
        Poisson-train length per condition, s (a silent tail follows).
    rate_hz : float
        Mean stimulus rate, impulses/s.
    bins_per_band : int
        DFT bins averaged per estimate (the estimate is exact per bin for a
        noise-free record that ends at rest; few bins keep band-average bias off).
    twitch_duration_s : float
        Twitch record, s.
    """

    name: str
    springs_g_per_mm: tuple
    n_weak: int
    weak_variants: tuple
    partridge_ke_g_per_mm: float
    partridge_masses_g: tuple
    duration_s: float
    rate_hz: float = 20.0
    bins_per_band: int = 2
    twitch_duration_s: float = 1.0


DEFAULT = Protocol(name="default",
                   springs_g_per_mm=(5.0, 10.0, 20.0, 40.0, 66.0, 100.0, 200.0, 400.0, 1000.0,
                                     3000.0),
                   n_weak=5, weak_variants=(3, 4, 5, 6, 7),
                   partridge_ke_g_per_mm=2.0, partridge_masses_g=(50.0, 200.0, 600.0, 1500.0),
                   duration_s=32.0)
QUICK = Protocol(name="quick", springs_g_per_mm=(5.0, 20.0, 66.0, 200.0, 1000.0, 3000.0),
                 n_weak=3, weak_variants=(3, 4), partridge_ke_g_per_mm=2.0,
                 partridge_masses_g=(50.0, 1500.0), duration_s=8.0, bins_per_band=1,
                 twitch_duration_s=1.0)
PROTOCOLS = {"default": DEFAULT, "quick": QUICK}


def _key(mass_g: float) -> str:
    return f"{mass_g:g}"


def _rel(value, ref):
    if value is None or ref is None or ref == 0:
        return None
    return float(value / ref - 1.0)


# --------------------------------------------------------------------------- simulation

def protocol_loads(protocol: Protocol) -> dict:
    """The loads of every experiment: ``{"sweep", "fig4", "partridge"}`` lists of Load."""
    sweep = [Load.from_paper_units(ke=k) for k in protocol.springs_g_per_mm] + [Load.isometric()]
    fig4 = [Load.from_paper_units(ke=FIG4_KE_G_PER_MM, M=m) for m in FIG4_MASSES_G]
    part = [Load.from_paper_units(ke=protocol.partridge_ke_g_per_mm, M=m)
            for m in protocol.partridge_masses_g]
    return {"sweep": sweep, "fig4": fig4, "partridge": part}


def check_protocol(protocol: Protocol) -> None:
    """Raise ParameterError for a protocol that cannot give the paper's estimates."""
    k = protocol.springs_g_per_mm
    if len(k) < 4 or any(b <= a for a, b in zip(k, k[1:])):
        raise ParameterError(f"springs_g_per_mm = {k!r}: allowed: at least 4 ascending springs")
    if not 3 <= protocol.n_weak <= len(k) or any(not 3 <= n <= len(k)
                                                  for n in protocol.weak_variants):
        raise ParameterError(f"n_weak = {protocol.n_weak}: allowed: 3 .. {len(k)} weak springs")
    m = protocol.partridge_masses_g
    if len(m) < 2 or max(m) / min(m) < 28.0:
        raise ParameterError(f"partridge_masses_g = {m!r}: allowed: at least 2 masses spanning "
                             "a factor >= 28")


def run_reproduction(muscle: Muscle, protocol: Protocol = DEFAULT, *, seed: int = 0,
                     dt: float = DEFAULT_DT, integrator: str = "implicitfast",
                     nthread: int | None = None, progress: ProgressFn | None = None) -> dict:
    """Simulate the whole protocol in one parallel call and analyse it.

    Parameters
    ----------
    muscle : Muscle
        The muscle simulated (SI); its parameters are the "truth".
    protocol : Protocol
        :data:`DEFAULT` or :data:`QUICK`.
    seed : int
        Seed of the Poisson trains (condition i uses ``seed + i``).
    dt : float
        Timestep, s.
    nthread : int, optional
        Rollout threads (default: all cores).
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    dict
        JSON-ready results (see :func:`analyse`).
    """
    check_protocol(protocol)
    loads = protocol_loads(protocol)
    conds, tags = [], []
    i = 0
    for group in ("sweep", "fig4", "partridge"):
        for ld in loads[group]:
            conds.append(response_condition(muscle, ld, dt=dt, duration_s=protocol.duration_s,
                                            rate_hz=protocol.rate_hz, seed=seed + i,
                                            integrator=integrator, name=f"{group} {i}"))
            tags.append(group)
            i += 1
    for ld in loads["fig4"]:
        conds.append(twitch_condition(muscle, ld, dt=dt, duration_s=protocol.twitch_duration_s,
                                      integrator=integrator, name="twitch"))
        tags.append("twitch")
    recs = simulate(conds, nthread=nthread, progress=progress)
    by = {g: [r for r, t in zip(recs, tags) if t == g]
          for g in ("sweep", "fig4", "partridge", "twitch")}
    sweep = [response_result(r, protocol.bins_per_band) for r in by["sweep"]]
    fig4 = [response_result(r, protocol.bins_per_band) for r in by["fig4"]]
    twitches = [twitch_result(r) for r in by["twitch"]]
    return analyse(muscle, protocol, sweep, fig4, by["partridge"], twitches,
                   seed=seed, dt=dt, integrator=integrator)


# --------------------------------------------------------------------------- Fig. 2

def _paper_way(ke, alpha, alpha_iso) -> dict:
    """Eq. (10) line over (ke, alpha) (g/mm, 1/s) and Eq. (11) for ki."""
    line = fit_line(ke, alpha)
    B = 1.0 / line.slope
    kp = line.intercept / line.slope
    ki = alpha_iso * B - kp
    return {"line": line, "B": B, "kp": kp, "ki": ki, "k": kp * ki / (kp + ki)}


def _eq9(p, ke):
    B, kp, ki = p
    ke = np.asarray(ke, dtype=float)
    return np.where(np.isinf(ke), (kp + ki) / B,
                    (kp + ki * ke / (ki + np.where(np.isinf(ke), 1.0, ke))) / B)


def fit_eq9(ke, alpha, guess) -> dict:
    """Least-squares fit of the exact Eq. (9) to (ke, alpha), isometric as ke = inf.

    Relative residuals (alpha errors are relative); parameters fitted in log
    so they stay positive. Returns B (g*s/mm), kp, ki, k (g/mm) and standard
    errors of B, kp, ki from the Jacobian.
    """
    ke = np.asarray(ke, dtype=float)
    alpha = np.asarray(alpha, dtype=float)

    def resid(q):
        return _eq9(np.exp(q), ke) / alpha - 1.0

    q0 = np.log(np.clip(np.asarray(guess, dtype=float), 1e-6, None))
    res = scipy.optimize.least_squares(resid, q0, method="lm", xtol=1e-14, ftol=1e-14)
    B, kp, ki = np.exp(res.x)
    dof = max(1, ke.size - 3)
    s2 = float(res.fun @ res.fun) / dof
    try:
        cov = np.linalg.inv(res.jac.T @ res.jac) * s2
        se = np.sqrt(np.diag(cov)) * np.exp(res.x)       # d p = p d log p
    except np.linalg.LinAlgError:
        se = np.full(3, math.nan)
    return {"B": float(B), "kp": float(kp), "ki": float(ki), "k": float(kp * ki / (kp + ki)),
            "B_se": float(se[0]), "kp_se": float(se[1]), "ki_se": float(se[2]),
            "rms_rel_residual": float(np.sqrt(np.mean(res.fun ** 2)))}


def _truth(muscle: Muscle) -> dict:
    p = muscle.to_paper_units()
    return {"ki_g_per_mm": p["ki"], "kp_g_per_mm": p["kp"], "B_g_s_per_mm": p["B"],
            "C_g": p["C"], "beta_per_s": p["beta"],
            "k_g_per_mm": units.stiffness_from_si(cf.k_effective(muscle)),
            "alpha_isometric_per_s": cf.alpha_isometric(muscle),
            "si": {"ki_N_per_m": muscle.ki, "kp_N_per_m": muscle.kp, "B_N_s_per_m": muscle.B,
                   "C_N": muscle.C, "beta_per_s": muscle.beta,
                   "k_N_per_m": cf.k_effective(muscle)}}


def analyse_fig2(muscle: Muscle, protocol: Protocol, sweep: list[ResponseResult]) -> tuple:
    """Fig. 2 both ways; returns ``(fig2, fig2_exact, rates)``."""
    truth = _truth(muscle)
    ke_g = np.array(protocol.springs_g_per_mm, dtype=float)
    ke_si = [r.recording.load.ke for r in sweep]
    rates = assign_rates_by_constancy([r.fit for r in sweep])
    alpha = np.array(rates.alpha_per_s)
    alpha_cf = np.array([cf.alpha(muscle, k) for k in ke_si])
    a_fin, a_iso = alpha[:-1], float(alpha[-1])
    n = protocol.n_weak
    pw = _paper_way(ke_g[:n], a_fin[:n], a_iso)
    pw_cf = _paper_way(ke_g[:n], alpha_cf[:-1][:n], float(alpha_cf[-1]))
    line = pw["line"]
    variants = []
    for m in protocol.weak_variants:
        v = _paper_way(ke_g[:m], a_fin[:m], a_iso)
        vc = _paper_way(ke_g[:m], alpha_cf[:-1][:m], float(alpha_cf[-1]))
        variants.append({
            "n_weak": m, "ke_max_g_per_mm": float(ke_g[m - 1]),
            "ke_max_over_ki_truth": float(ke_g[m - 1] / truth["ki_g_per_mm"]),
            "B_g_s_per_mm": v["B"], "kp_g_per_mm": v["kp"], "ki_g_per_mm": v["ki"],
            "k_g_per_mm": v["k"], "correlation": v["line"].r,
            "B_closed_form_g_s_per_mm": vc["B"], "kp_closed_form_g_per_mm": vc["kp"],
            "ki_closed_form_g_per_mm": vc["ki"], "k_closed_form_g_per_mm": vc["k"],
            "bias": {q: _rel(v[q], truth[f"{q}_g_per_mm" if q != "B" else "B_g_s_per_mm"])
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
        "slope_closed_form_per_s_per_g_per_mm": pw_cf["line"].slope,
        "intercept_closed_form_per_s": pw_cf["line"].intercept,
        "slope_truth_per_s_per_g_per_mm": 1.0 / truth["B_g_s_per_mm"],
        "intercept_truth_per_s": truth["kp_g_per_mm"] / truth["B_g_s_per_mm"],
        "slope_paper_per_s_per_g_per_mm": PAPER_FIG2["slope_per_s_per_g_per_mm"],
        "intercept_paper_per_s": PAPER_FIG2["intercept_per_s"],
        "correlation_paper": PAPER_FIG2["correlation"],
        "weak_cutoffs": variants,
    }
    for q, unit in (("B", "g_s_per_mm"), ("kp", "g_per_mm"), ("ki", "g_per_mm"),
                    ("k", "g_per_mm")):
        fig2[f"{q}_{unit}"] = pw[q]
        fig2[f"{q}_closed_form_{unit}"] = pw_cf[q]
        fig2[f"{q}_truth_{unit}"] = truth[f"{q}_{unit}"]
        fig2[f"{q}_paper_{unit}"] = PAPER_FIG2[f"{q}_{unit}"]
        fig2[f"{q}_bias"] = _rel(pw[q], truth[f"{q}_{unit}"])
    ke_all = np.concatenate([ke_g, [math.inf]])
    ex = fit_eq9(ke_all, alpha, (pw["B"], pw["kp"], max(pw["ki"], 1.0)))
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


# --------------------------------------------------------------------------- Fig. 3

def analyse_fig3(muscle: Muscle, sweep: list[ResponseResult], rates, fig2_exact: dict,
                 fig2: dict) -> dict:
    """1/(G0 beta) against 1/ke (Eq. 15), k = slope/intercept, C from Eq. (14)."""
    truth = _truth(muscle)
    ke_g = np.array([units.stiffness_from_si(r.recording.load.ke) for r in sweep])
    inv_ke = np.where(np.isinf(ke_g), 0.0, 1.0 / ke_g)            # mm/g; isometric at 0
    G0_g_s = np.array([units.force_from_si(r.fit.G0) for r in sweep])   # g*s/impulse
    beta = np.array(rates.beta_per_s)
    y = 1.0 / (G0_g_s * beta)                                      # 1/g per impulse
    y_cf = np.array([1.0 / units.force_from_si(1.0 / cf.inverse_G0_beta(muscle, r.recording.load.ke))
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
        "G0_closed_form_g_s_per_impulse": [units.force_from_si(cf.G0(muscle, r.recording.load.ke))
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


# --------------------------------------------------------------------------- Fig. 4

def _parabola_vertex(x, y, i):
    if i <= 0 or i >= len(y) - 1:
        return x[i], y[i]
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    curv = y0 - 2 * y1 + y2
    if curv >= 0:
        return x[i], y1
    d = 0.5 * (y0 - y2) / curv
    # non-uniform x (band centres): interpolate the offset linearly
    xv = x[i] + d * (x[i + 1] - x[i]) if d >= 0 else x[i] + d * (x[i] - x[i - 1])
    return xv, y1 - 0.25 * (y0 - y2) * d


def gain_peak_hz(frequency_hz, gain, f_min_hz: float = PEAK_F_MIN_HZ,
                 f_max_hz: float = PEAK_F_MAX_HZ,
                 min_prominence: float = PEAK_MIN_PROMINENCE) -> float | None:
    """Resonance peak of an estimated gain curve, Hz, or None.

    The log gain is smoothed by a 3-point moving average; among its local
    maxima above ``f_min_hz`` the one rising most above the lowest gain
    before it is taken if that rise exceeds ``min_prominence`` (fraction);
    a parabola through log gain against log f refines it.
    """
    f = np.asarray(frequency_hz, dtype=float)
    g = np.asarray(gain, dtype=float)
    keep = (f >= f_min_hz) & (f <= f_max_hz) & (g > 0)
    f, lg = f[keep], np.log(g[keep])
    if f.size < 5:
        return None
    s = lg.copy()
    s[1:-1] = (lg[:-2] + lg[1:-1] + lg[2:]) / 3.0
    best, best_prom = None, min_prominence
    for i in range(1, s.size - 1):
        if s[i] > s[i - 1] and s[i] >= s[i + 1]:
            prom = math.exp(s[i] - s[:i].min()) - 1.0
            if prom > best_prom:
                best, best_prom = i, prom
    if best is None:
        return None
    i = best - 1 + int(np.argmax(lg[best - 1:best + 2]))   # the raw maximum near it
    xv, _ = _parabola_vertex(np.log(f), lg, i)
    return float(math.exp(xv))


def analyse_fig4(muscle: Muscle, fig4: list[ResponseResult]) -> dict:
    out = {"ke_g_per_mm": FIG4_KE_G_PER_MM, "masses_g": list(FIG4_MASSES_G), "peak_hz": {},
           "peak_closed_form_hz": {}, "peak_rel_error": {}, "damped_natural_frequency_hz": {},
           "peak_paper": PAPER_FIG4, "peak_paper_hz": PAPER_FIG4_HZ,
           "max_gain_rel_error_0p5_50_hz": {}, "curves": {}}
    for m, r in zip(FIG4_MASSES_G, fig4):
        key = _key(m)
        e = r.estimate
        pk = gain_peak_hz(e.frequency_hz, np.abs(e.H))
        pk_cf = cf.resonance_peak_hz(muscle, r.recording.load)
        p = cf.poles(muscle, r.recording.load)
        im = np.abs(p.imag)
        out["peak_hz"][key] = pk
        out["peak_closed_form_hz"][key] = pk_cf
        out["peak_rel_error"][key] = _rel(pk, pk_cf)
        out["damped_natural_frequency_hz"][key] = (float(im.max() / (2 * math.pi))
                                                   if im.max() > 1e-9 else None)
        out["max_gain_rel_error_0p5_50_hz"][key] = r.errors()["max_gain_rel_error"]
        keep = (e.frequency_hz > 0) & (e.frequency_hz <= 100.0)
        f = e.frequency_hz[keep]
        fl = np.geomspace(0.1, 100.0, 300)
        out["curves"][key] = {
            "frequency_hz": f.tolist(),
            "gain_sim_g_s_per_impulse": [units.force_from_si(v) for v in np.abs(e.H[keep])],
            "frequency_closed_form_hz": fl.tolist(),
            "gain_closed_form_g_s_per_impulse": [
                units.force_from_si(v) for v in np.abs(cf.G(muscle, r.recording.load,
                                                             2j * np.pi * fl))]}
    out["note"] = ("a peak is a local maximum of |G|; where the closed form has none (300 g "
                   "with beta below about 33 1/s: only a shoulder) the damped natural "
                   "frequency |Im p|/2pi of the complex pole pair is the 'resonance' the paper "
                   "quotes")
    return out


# --------------------------------------------------------------------------- Fig. 5

def analyse_fig5(twitches: list[TwitchResult]) -> dict:
    out = {"ke_g_per_mm": FIG4_KE_G_PER_MM, "period_ms": {}, "period_closed_form_ms": {},
           "period_rel_error": {}, "period_paper_ms": PAPER_FIG5_MS, "max_rel_error_vs_closed_form":
           {}, "traces": {}}
    for m, t in zip(FIG4_MASSES_G, twitches):
        key = _key(m)
        per = t.oscillation_period_s
        per_cf = t.oscillation_period_closed_form_s
        out["period_ms"][key] = None if per is None else 1e3 * per
        out["period_closed_form_ms"][key] = None if per_cf is None else 1e3 * per_cf
        out["period_rel_error"][key] = _rel(per, per_cf)
        out["max_rel_error_vs_closed_form"][key] = t.max_rel_error
        r = t.recording
        every = max(1, int(round(1e-3 / r.sample_interval_s)))   # 1 ms for the figure
        out["traces"][key] = {
            "time_ms": (1e3 * r.time_s[::every]).tolist(),
            "force_sim_g": [units.force_from_si(v) for v in r.g_N[::every]],
            "force_closed_form_g": [units.force_from_si(v) for v in t.force_closed_form_N[::every]]}
    return out


# --------------------------------------------------------------------------- Partridge

def _estimate(rec, y, nb: int = 1) -> FrequencyResponse:
    return estimate_frequency_response_full_record(
        rec.stimulus_times_s, y, rec.sample_rate_hz, average_steps=rec.meta["average_steps"],
        step_s=rec.meta["dt_s"], bins_per_band=nb, f_max_hz=SLOPE_F_HI_HZ)


def _band_mean(f, v, band):
    sel = (f > band[0]) & (f <= band[1])
    if not sel.any():
        raise ParameterError(f"band {band} Hz holds no frequency of the estimate; allowed: a "
                             "longer record")
    return float(np.mean(v[sel]))


def _log_slope(f, v, f_lo, f_hi):
    sel = (f >= f_lo) & (f <= f_hi) & (v > 0)
    return float(np.polyfit(np.log(f[sel]), np.log(v[sel]), 1)[0])


def slope_band_hz(muscle: Muscle, load: Load) -> tuple:
    """Lowest candidate band (f_lo, 200 Hz) where the closed-form slopes of |G|, |F| are
    within 0.05 of -4 and -2 (Eqs. 19, 22); the highest candidate if none is."""
    f = np.geomspace(1.0, SLOPE_F_HI_HZ, 2000)
    s = 2j * np.pi * f
    gG, gF = np.abs(cf.G(muscle, load, s)), np.abs(cf.F(muscle, load, s))
    for lo in SLOPE_F_LO_CANDIDATES_HZ:
        if (abs(_log_slope(f, gG, lo, SLOPE_F_HI_HZ) + 4) < SLOPE_ASYMPTOTE_TOLERANCE and
                abs(_log_slope(f, gF, lo, SLOPE_F_HI_HZ) + 2) < SLOPE_ASYMPTOTE_TOLERANCE):
            return lo, SLOPE_F_HI_HZ
    return SLOPE_F_LO_CANDIDATES_HZ[-1], SLOPE_F_HI_HZ


def analyse_partridge(muscle: Muscle, protocol: Protocol, recs) -> dict:
    """Eqs. (18), (19), (21), (22) from the weak-spring, varied-mass recordings."""
    heavy = recs[int(np.argmax(protocol.partridge_masses_g))]
    band = slope_band_hz(muscle, heavy.load)
    per = {}
    for m, rec in zip(protocol.partridge_masses_g, recs):
        eX, eF, eG = _estimate(rec, rec.x_m), _estimate(rec, rec.f_N), _estimate(rec, rec.g_N)
        f = eX.frequency_hz
        s = 2j * np.pi * f
        X_cf, F_cf, G_cf = (np.abs(cf.X(muscle, rec.load, s)), np.abs(cf.F(muscle, rec.load, s)),
                            np.abs(cf.G(muscle, rec.load, s)))
        per[_key(m)] = {
            "low_freq_X_mm_s_per_impulse": 1e3 * _band_mean(f, np.abs(eX.H), PARTRIDGE_X_BAND_HZ),
            "low_freq_X_closed_form_mm_s_per_impulse": 1e3 * _band_mean(f, X_cf,
                                                                        PARTRIDGE_X_BAND_HZ),
            "X0_closed_form_mm_s_per_impulse": 1e3 * abs(float(cf.X(muscle, rec.load, 0.0).real)),
            "low_freq_F_g_s_per_impulse": units.force_from_si(
                _band_mean(f, np.abs(eF.H), PARTRIDGE_F_BAND_HZ)),
            "low_freq_F_closed_form_g_s_per_impulse": units.force_from_si(
                _band_mean(f, F_cf, PARTRIDGE_F_BAND_HZ)),
            "slope_G": _log_slope(f, np.abs(eG.H), *band),
            "slope_G_closed_form": _log_slope(f, G_cf, *band),
            "slope_F": _log_slope(f, np.abs(eF.H), *band),
            "slope_F_closed_form": _log_slope(f, F_cf, *band),
            "curves": {"frequency_hz": f.tolist(),
                       "X_sim_mm_s": (1e3 * np.abs(eX.H)).tolist(),
                       "F_sim_g_s": [units.force_from_si(v) for v in np.abs(eF.H)],
                       "G_sim_g_s": [units.force_from_si(v) for v in np.abs(eG.H)],
                       "X_closed_form_mm_s": (1e3 * X_cf).tolist(),
                       "F_closed_form_g_s": [units.force_from_si(v) for v in F_cf],
                       "G_closed_form_g_s": [units.force_from_si(v) for v in G_cf]},
        }
    keys = [_key(m) for m in protocol.partridge_masses_g]
    lo, hi = keys[int(np.argmin(protocol.partridge_masses_g))], keys[int(np.argmax(
        protocol.partridge_masses_g))]
    ratio = per[hi]["low_freq_X_mm_s_per_impulse"] / per[lo]["low_freq_X_mm_s_per_impulse"]
    ratio_cf = (per[hi]["low_freq_X_closed_form_mm_s_per_impulse"]
                / per[lo]["low_freq_X_closed_form_mm_s_per_impulse"])
    Fs = [per[k]["low_freq_F_g_s_per_impulse"] for k in keys]
    return {
        "ke_g_per_mm": protocol.partridge_ke_g_per_mm,
        "masses_g": list(protocol.partridge_masses_g),
        "mass_ratio": max(protocol.partridge_masses_g) / min(protocol.partridge_masses_g),
        "x_band_hz": list(PARTRIDGE_X_BAND_HZ), "f_band_hz": list(PARTRIDGE_F_BAND_HZ),
        "low_freq_amplitude_ratio": ratio,
        "low_freq_amplitude_ratio_closed_form": ratio_cf,
        "low_freq_amplitude_ratio_eq18": 1.0,
        "low_freq_F_ratio": Fs[keys.index(hi)] / Fs[keys.index(lo)],
        "low_freq_F_ratio_closed_form": (per[hi]["low_freq_F_closed_form_g_s_per_impulse"]
                                         / per[lo]["low_freq_F_closed_form_g_s_per_impulse"]),
        "low_freq_F_grows_with_mass": bool(all(b > a for a, b in zip(Fs, Fs[1:]))),
        "slope_band_hz": list(band), "slope_mass_g": float(max(protocol.partridge_masses_g)),
        "slope_G": per[hi]["slope_G"], "slope_G_closed_form": per[hi]["slope_G_closed_form"],
        "slope_G_eq19": -4.0,
        "slope_F": per[hi]["slope_F"], "slope_F_closed_form": per[hi]["slope_F_closed_form"],
        "slope_F_eq22": -2.0,
        "per_mass": per,
    }


# --------------------------------------------------------------------------- all

def _table1(truth: dict, fig2: dict, ex: dict, fig3: dict) -> list:
    rows = []
    spec = (("ki", "g/mm", "ki_g_per_mm", units.stiffness_to_si, "N/m"),
            ("kp", "g/mm", "kp_g_per_mm", units.stiffness_to_si, "N/m"),
            ("B", "g*s/mm", "B_g_s_per_mm", units.viscosity_to_si, "N*s/m"),
            ("C", "g", "C_g", units.force_to_si, "N"),
            ("k from alpha (Eq. 16)", "g/mm", "k_g_per_mm", units.stiffness_to_si, "N/m"),
            ("k from G0*beta (Eq. 15)", "g/mm", None, units.stiffness_to_si, "N/m"))
    paper_fig = {"ki": 220.0, "kp": 90.0, "B": 4.1, "C": 300.0, "k from alpha (Eq. 16)": 63.0,
                 "k from G0*beta (Eq. 15)": 66.0}
    paper_t1 = {"ki": 380.0, "kp": 103.0, "B": 6.4, "C": 999.0, "k from alpha (Eq. 16)": 79.0,
                "k from G0*beta (Eq. 15)": 47.0}
    for name, unit, key, to_si, si_unit in spec:
        if name == "C":
            a, b, t = fig3["C_paper_way_g"], fig3["C_g"], truth["C_g"]
        elif key is None:
            a = b = fig3["k_g_per_mm"]
            t = truth["k_g_per_mm"]
        else:
            a, b, t = fig2[key], ex[key], truth[key]
        rows.append({"quantity": name, "unit": unit, "si_unit": si_unit,
                     "paper_fig2_3": paper_fig[name], "paper_table1": paper_t1[name],
                     "truth": t, "rig_paper_way": a, "rig_exact": b,
                     "truth_si": to_si(t), "rig_paper_way_si": to_si(a),
                     "rig_exact_si": to_si(b),
                     "rig_paper_way_rel_error": _rel(a, t), "rig_exact_rel_error": _rel(b, t)})
    return rows


#: Accuracy targets of the default protocol (name -> tolerance, as a fraction
#: or, for slopes, absolute).
TARGETS = {"alpha": 0.03, "B_kp_ki_exact": 0.03, "k_fig3": 0.05, "C": 0.05, "peaks": 0.03,
           "periods": 0.03, "partridge_ratio": 0.02, "slopes": 0.2}


def checks(res: dict) -> dict:
    """Each accuracy target with its value, tolerance and pass/fail."""
    ex = res["fig2_exact"]
    out = {}

    def add(name, value, tol):
        out[name] = {"value": value, "tolerance": tol,
                     "passed": bool(value is not None and abs(value) <= tol)}
    add("alpha_max_rel_error", res["fig2"]["max_abs_alpha_rel_error"], TARGETS["alpha"])
    for q in ("B", "kp", "ki"):
        add(f"{q}_exact_rel_error", ex[f"{q}_rel_error"], TARGETS["B_kp_ki_exact"])
    add("k_fig3_rel_error", res["fig3"]["k_rel_error"], TARGETS["k_fig3"])
    add("C_rel_error", res["fig3"]["C_rel_error"], TARGETS["C"])
    for k, v in res["fig4"]["peak_rel_error"].items():
        if res["fig4"]["peak_closed_form_hz"][k] is None:
            out[f"peak_{k}g"] = {"value": None, "tolerance": None,
                                 "passed": res["fig4"]["peak_hz"][k] is None}
        else:
            add(f"peak_{k}g_rel_error", v, TARGETS["peaks"])
    for k, v in res["fig5"]["period_rel_error"].items():
        if res["fig5"]["period_closed_form_ms"][k] is not None:
            add(f"period_{k}g_rel_error", v, TARGETS["periods"])
    p = res["partridge"]
    add("partridge_ratio_minus_1", p["low_freq_amplitude_ratio"] - 1.0, TARGETS["partridge_ratio"])
    add("slope_G_plus_4", p["slope_G"] + 4.0, TARGETS["slopes"])
    add("slope_F_plus_2", p["slope_F"] + 2.0, TARGETS["slopes"])
    out["partridge_F_grows_with_mass"] = {"value": p["low_freq_F_grows_with_mass"],
                                          "tolerance": None,
                                          "passed": p["low_freq_F_grows_with_mass"]}
    return out


def analyse(muscle: Muscle, protocol: Protocol, sweep, fig4, partridge_recs, twitches, *,
            seed: int = 0, dt: float = DEFAULT_DT, integrator: str = "implicitfast") -> dict:
    """All analyses; returns the results dict (see the module docstring)."""
    truth = _truth(muscle)
    fig2, fig2_exact, rates = analyse_fig2(muscle, protocol, sweep)
    fig3 = analyse_fig3(muscle, sweep, rates, fig2_exact, fig2)
    res = {
        "protocol": {**asdict(protocol), "seed": seed, "dt_s": dt, "integrator": integrator,
                     "train_tail_s": sweep[0].recording.time_s[-1]
                     - protocol.duration_s + sweep[0].recording.sample_interval_s,
                     "alpha_fit_band_hz": list(BAND_HZ)},
        "truth": truth,
        "fig2": fig2, "fig2_exact": fig2_exact, "fig3": fig3,
        "table1": _table1(truth, fig2, fig2_exact, fig3),
        "fig4": analyse_fig4(muscle, fig4),
        "fig5": analyse_fig5(twitches),
        "partridge": analyse_partridge(muscle, protocol, partridge_recs),
    }
    res["checks"] = checks(res)
    res["all_passed"] = all(c["passed"] for c in res["checks"].values())
    return res

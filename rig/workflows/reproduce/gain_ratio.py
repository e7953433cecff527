"""Fig. 4's low-frequency gain against the linear prediction from the identified parameters.

For one run of the open-questions study (:mod:`rig.workflows.reproduce.open_questions`):
the parameters ki, kp, B, C and beta come from the run's own elastic sweep,
two ways (the paper's straight line, Eq. 10 with Eq. 11, and the exact Eq. 9
fit; C from Eq. 14, beta the isometric fit's slow rate), and the linear
model with them (Eq. 7) predicts the gain of each Fig. 4 load. The ratio is

    r = mean over the band's estimates of |H_measured(f)| / |G_predicted(f)|

over :data:`LOW_FREQ_BAND_HZ`. Its 95 % interval comes from the per-bin
uncertainty of the measured gain (not from seeds): the local polynomial
estimate of the same record (:mod:`rig.analysis.lpm`, whichever estimator
gave the gain) measures at each bin the variance that the train's
realisation leaves in the estimate, nonlinear distortion included (it acts
as noise), ``sd = sqrt(H_var/2)/|H|`` relative; its windows of 2R + 1 bins
overlap, and only the windows that share no bins are independent, so the
band's mean counts one independent estimate per 2R + 1 bins (which
overstates the interval). The full-record estimate's own coherence cannot
serve: with one or two bins per band it is 1, or nearly, by construction.
The predicted gain is taken as exact: it is a deterministic function of the
identified parameters, whose bias is what the study measures. A run
reproduces the paper's pattern when the 40 g ratio's interval lies wholly
below 1 and the 1500 g ratio's wholly above.

Units: paper units (g weight, g/mm, g*s/mm, g*s per impulse, Hz).
"""

from __future__ import annotations

import math

import numpy as np

from rig.analysis.lpm import LPM_HALF_WIDTH, estimate_frequency_response_lpm
from rig.analysis.spectra import Z95
from rig.errors import ParameterError
from rig.model import units
from rig.model.params import Muscle
from rig.theory import closed_form as cf
from rig.workflows.reproduce.common import mass_key, rel
from rig.workflows.reproduce.common import truth as truth_of
from rig.workflows.reproduce.fig23 import analyse_fig2, analyse_fig3
from rig.workflows.reproduce.protocol import FIG4_MASSES_G

#: The low-frequency band, Hz: from the paper's lowest resolved frequency (its trains give
#: 0.5-50 Hz) up to 2 Hz, a factor 2.5 below the lowest resonance of Fig. 4 (1500 g, about
#: 5 Hz), where every Fig. 4 gain is still near its plateau (the 1500 g gain rises by about
#: 1/(1 - (2/5)^2) = 1.19 at the top); the band of the issue's first look at friction.
LOW_FREQ_BAND_HZ = (0.5, 2.0)
BAND_REASON = ("0.5 Hz is the lowest frequency the paper's trains resolve (its range is "
               "0.5-50 Hz); 2 Hz is a factor 2.5 below Fig. 4's lowest resonance (1500 g, "
               "about 5 Hz), so the band is the gains' low-frequency plateau for every mass "
               "(the 1500 g gain has risen by at most about 19 % at 2 Hz)")
CI_SOURCE = ("the per-bin uncertainty of the measured gain, from the local polynomial "
             "estimate of the same record (sqrt(H_var/2)/|H| per bin, nonlinear distortion "
             f"included; one independent estimate per 2R + 1 = {2 * LPM_HALF_WIDTH + 1} bins, "
             "which overstates the interval); not from seeds (every run uses the same trains); "
             "the predicted gain is taken as exact: it is a function of the identified "
             "parameters, whose bias is what the study measures")
#: Highest frequency of the local polynomial estimate behind the interval, Hz: its windows
#: and noise average need 37 bins (rig.analysis.lpm.min_bins), more than 0-2 Hz of a
#: 12 s record holds (24); 10 Hz of a 6 s record holds 60.
CI_LPM_F_MAX_HZ = 10.0
PATTERN_RULE = ("reproduces_paper_pattern: the 40 g ratio is below 1 and the 1500 g ratio "
                "above 1, each by more than its 95 % interval (interval [low, high] wholly "
                "below 1 at 40 g and wholly above 1 at 1500 g)")
LACK_OF_FIT = {"available": True,
               "test": "rig identify's lack-of-fit test (diagnostics.lack_of_fit, joint over "
                       "the run's sweep and Fig. 4 recordings, frequency method, "
                       "--allow-misfit) on the run's recordings with 1 % white measurement "
                       "noise (seeded by train and load: the same noise in every run)",
               "rule": "rejected: rig identify's misfit rule (any of its fits, the joint "
                       "model or a recording's Eq. 8, with p < 0.001); warned: rejected, or "
                       "no answer at all (a joint fit that does not converge): the exit 1 a "
                       "lab fitting the linear model would have got",
               "why_noise": "the study's recordings are noise-free; the test compares the "
                            "residual with the local polynomial noise estimate, which "
                            "without noise is the rig's step error (the linear control "
                            "would be rejected); 1 % is the smallest noise at which the "
                            "test holds its level on the linear rig"}
WAYS = ("paper_way", "exact_fit")
_PARAM_KEYS = (("ki", "ki_g_per_mm"), ("kp", "kp_g_per_mm"), ("B", "B_g_s_per_mm"),
               ("C", "C_g"), ("beta", "beta_per_s"))


def identified_parameters(fig2: dict, fig2_exact: dict, fig3: dict) -> dict:
    """``{"paper_way": {ki, kp, B, C, beta}, "exact_fit": {...}}`` in paper units.

    ki, kp, B: the straight line (Eq. 10, ki by Eq. 11) or the Eq. (9) fit; C by
    Eq. (14) with that way's kp and ki; beta: the isometric fit's slow rate (the
    beta of Eq. 14's G0*beta).
    """
    beta = fig2["beta_isometric_per_s"]
    return {"paper_way": {"ki": fig2["ki_g_per_mm"], "kp": fig2["kp_g_per_mm"],
                          "B": fig2["B_g_s_per_mm"], "C": fig3["C_paper_way_g"], "beta": beta},
            "exact_fit": {"ki": fig2_exact["ki_g_per_mm"], "kp": fig2_exact["kp_g_per_mm"],
                          "B": fig2_exact["B_g_s_per_mm"], "C": fig3["C_g"], "beta": beta}}


def relative_sd(est) -> np.ndarray:
    """Relative standard deviation of each gain estimate: sqrt(H_var/2)/|H| (local
    polynomial), else sqrt((1 - coh)/(2 n_d coh)) from the coherence."""
    if est.H_var is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            sd = np.sqrt(est.H_var / 2.0) / np.abs(est.H)
    else:
        coh = np.clip(est.coherence, 0.0, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            sd = np.sqrt((1.0 - coh) / (coh * 2.0 * est.n_averages))
    return np.nan_to_num(sd, nan=np.inf, posinf=np.inf)


def band_ratio(est, predicted_gain, band_hz=LOW_FREQ_BAND_HZ, uncertainty=None) -> tuple:
    """Mean of measured/predicted gain over the band, and its 95 % interval [low, high].

    Parameters
    ----------
    est : FrequencyResponse
        The measured response (any estimator of the rig).
    predicted_gain : callable
        ``f_hz -> |G|`` of the prediction, same unit as ``est.H``.
    band_hz : tuple of float
        The band, Hz.
    uncertainty : FrequencyResponse, optional
        The estimate whose per-bin relative standard deviation
        (:func:`relative_sd`) over the band gives the interval (default
        ``est``). A local polynomial estimate counts one independent estimate
        per ``2 LPM_HALF_WIDTH + 1`` bins, any other one per band.

    Returns
    -------
    (float, [float, float], int)
        The ratio, its interval and the number of estimates averaged.

    Examples
    --------
    A measured gain 10 % above the prediction, with 1 % relative noise per bin
    from the coherence (n_d = 2), averaged over 25 independent bands:

    >>> from rig.analysis.response import FrequencyResponse
    >>> f = np.linspace(0.52, 1.96, 25)
    >>> coh = np.full(25, 1.0 / (1.0 + 2 * 2 * 0.01 ** 2))    # sd = 1 %
    >>> est = FrequencyResponse(f, np.full(25, 1.1 + 0j), coh, 2.0, f, f, f)
    >>> r, (lo, hi), n = band_ratio(est, lambda f: np.ones_like(f))
    >>> round(r, 6), round((hi - r) / 1.1, 5), n       # 1.96 * 1 % / sqrt(25)
    (1.1, 0.00392, 25)
    """
    f = est.frequency_hz
    sel = (f >= band_hz[0]) & (f <= band_hz[1])
    n = int(np.count_nonzero(sel))
    if n == 0:
        raise ParameterError(f"the band {band_hz[0]:g}-{band_hz[1]:g} Hz holds no estimate of a "
                             f"{est.record_s:.3g} s record; allowed: a longer record")
    r = np.abs(est.H[sel]) / np.asarray(predicted_gain(f[sel]), dtype=float)
    m = float(np.mean(r))
    u = est if uncertainty is None else uncertainty
    usel = (u.frequency_hz >= band_hz[0]) & (u.frequency_hz <= band_hz[1])
    nu = int(np.count_nonzero(usel))
    if nu == 0:
        raise ParameterError(f"the band {band_hz[0]:g}-{band_hz[1]:g} Hz holds no estimate of "
                             "the uncertainty; allowed: a longer record")
    n_eff = nu if u.H_var is None else max(1.0, nu / (2 * LPM_HALF_WIDTH + 1))
    half = m * Z95 * math.sqrt(float(np.mean(relative_sd(u)[usel] ** 2)) / n_eff)
    return m, [m - half, m + half], n


def uncertainty_estimate(rec) -> object:
    """The local polynomial estimate of a record's force up to CI_LPM_F_MAX_HZ (the interval's)."""
    return estimate_frequency_response_lpm(
        rec.stimulus_times_s, rec.g_N, rec.sample_rate_hz,
        average_steps=rec.meta["average_steps"], step_s=rec.meta["dt_s"],
        f_max_hz=CI_LPM_F_MAX_HZ)


def _thin(f, g, n: int = 150):
    """Log-spaced subsample of a curve for the figure (f > 0, f <= 100 Hz)."""
    keep = np.flatnonzero((f > 0) & (f <= 100.0))
    if keep.size > n:
        idx = np.unique(np.round(np.geomspace(1, keep.size, n)).astype(int) - 1)
        keep = keep[idx]
    return [float(v) for v in f[keep]], [units.force_from_si(float(v)) for v in g[keep]]


def run_rows(muscle: Muscle, protocol, run: dict, sweep, fig4, band_hz=LOW_FREQ_BAND_HZ, *,
             sweep_shared: bool = False, misfit: dict | None = None) -> tuple:
    """The rows (one per way of predicting) and the figure's curves of one run.

    ``run``: ``{"label", "candidate" (Candidate or None for the control),
    "strength", "nl"}``; ``sweep``, ``fig4``: its ResponseResults; ``misfit``:
    the run's lack-of-fit test (:func:`rig.workflows.reproduce.misfit.lack_of_fit_of_run`),
    the same for both rows (``lack_of_fit_p`` its p-value).
    """
    c = run["candidate"]
    base = {"name": "linear (control)" if c is None else c.name,
            "variant": None if c is None else c.field,
            "option": None if c is None else c.option, "strength": run["strength"],
            "strength_unit": None if c is None else c.strength_unit,
            "value_paper_units": None if c is None else c.value(run["strength"]),
            "run": run["label"], "sweep_shared_with_control": bool(sweep_shared),
            "estimators": {mass_key(m): r.estimate.method for m, r in zip(FIG4_MASSES_G, fig4)},
            "lack_of_fit_p": None if misfit is None else misfit["p_value"],
            "lack_of_fit": misfit}
    tr = truth_of(muscle)
    unc = [uncertainty_estimate(r.recording) for r in fig4]
    f_lin = {}
    meas = {}
    for m, r in zip(FIG4_MASSES_G, fig4):
        load = r.recording.load
        ratio, _, _ = band_ratio(r.estimate, lambda f, ld=load: np.abs(
            cf.G(muscle, ld, 2j * np.pi * f)), band_hz)
        f_lin[mass_key(m)] = ratio
        meas[mass_key(m)] = _thin(r.estimate.frequency_hz, np.abs(r.estimate.H))
    curve = {"measured": {k: {"frequency_hz": v[0], "gain_g_s_per_impulse": v[1]}
                          for k, v in meas.items()}, "predicted": {}}
    try:
        with np.errstate(over="ignore"):        # a strong variant's sweep may overflow a trial
            fig2, fig2_exact, rates = analyse_fig2(muscle, protocol, sweep)
            fig3 = analyse_fig3(muscle, sweep, rates, fig2_exact, fig2)
        params = identified_parameters(fig2, fig2_exact, fig3)
    except (ParameterError, ValueError, ZeroDivisionError, np.linalg.LinAlgError) as exc:
        why = f"the sweep gave no parameters: {exc}"
        return [{**base, "predicted_from": w, "parameters": None, "error": why,
                 "low_freq_gain_ratio": None, "low_freq_gain_ratio_ci95": None,
                 "reproduces_paper_pattern": False, "measured_over_linear_truth": f_lin}
                for w in WAYS], curve
    fl = np.geomspace(0.3, 100.0, 120)
    rows = []
    for way in WAYS:
        p = params[way]
        row = {**base, "predicted_from": way, "parameters": p,
               "parameter_bias_vs_truth": {q: rel(p[q], tr[key]) for q, key in _PARAM_KEYS},
               "measured_over_linear_truth": f_lin, "n_estimates_in_band": {}}
        try:
            pred = Muscle.from_paper_units(**p)
        except ParameterError as exc:
            rows.append({**row, "error": f"the identified parameters are not a muscle: {exc}",
                         "low_freq_gain_ratio": None, "low_freq_gain_ratio_ci95": None,
                         "reproduces_paper_pattern": False})
            continue
        ratio, ci = {}, {}
        curve["predicted"][way] = {"frequency_hz": fl.tolist()}
        for m, r, u in zip(FIG4_MASSES_G, fig4, unc):
            load, key = r.recording.load, mass_key(m)
            ratio[key], ci[key], row["n_estimates_in_band"][key] = band_ratio(
                r.estimate, lambda f, ld=load, mu=pred: np.abs(cf.G(mu, ld, 2j * np.pi * f)), band_hz,
                uncertainty=u)
            curve["predicted"][way][key] = [units.force_from_si(float(v)) for v in
                                            np.abs(cf.G(pred, load, 2j * np.pi * fl))]
        rows.append({**row, "low_freq_gain_ratio": ratio, "low_freq_gain_ratio_ci95": ci,
                     "reproduces_paper_pattern": bool(ci["40"][1] < 1.0 and ci["1500"][0] > 1.0)})
    return rows, curve


def _shift_vs_control(rows: list) -> None:
    """Each row's parameters and ratios relative to the control's, the same way (in place)."""
    ctrl = {r["predicted_from"]: r for r in rows if r["variant"] is None}
    for r in rows:
        c = ctrl.get(r["predicted_from"])
        ok = c is not None and r.get("parameters") and c.get("parameters")
        r["parameter_shift_vs_control"] = (
            {q: rel(r["parameters"][q], c["parameters"][q]) for q in r["parameters"]}
            if ok else None)


def summary(rows: list, band_hz=LOW_FREQ_BAND_HZ) -> dict:
    """The study's section of results.json: rows, band and definitions, lack of fit, verdict."""
    _shift_vs_control(rows)
    yes = [r for r in rows if r["reproduces_paper_pattern"]]
    no = [r for r in rows if not r["reproduces_paper_pattern"]]

    def label(r):
        return (f"{r['name']} ({r['option']} {r['value_paper_units']:g}) {r['predicted_from']}"
                if r["variant"] else f"linear rig {r['predicted_from']}")
    by_way = {w: [r for r in rows if r["predicted_from"] == w] for w in WAYS}
    text = []
    for w in WAYS:
        hits = [label(r) for r in by_way[w] if r["reproduces_paper_pattern"]]
        text.append(f"predicted the {'paper' if w == 'paper_way' else 'exact-fit'} way: "
                    + (f"{len(hits)} of {len(by_way[w])} runs reproduce the pattern ("
                       + "; ".join(hits) + ")" if hits else
                       f"none of the {len(by_way[w])} runs reproduces the pattern"))
    runs = {r["run"]: r for r in rows}
    seen = [k for k, r in runs.items() if (r.get("lack_of_fit") or {}).get("warned")]
    unseen = [k for k, r in runs.items() if (r.get("lack_of_fit") or {}).get("warned") is False]
    misfit_text = None
    if seen or unseen:
        misfit_text = (f"rig identify (1 % noise) warns that the linear model does not fit "
                       f"in {len(seen)} of {len(seen) + len(unseen)} runs"
                       + (f" ({', '.join(seen)})" if seen else "")
                       + (f"; it does not warn for {', '.join(unseen)}" if unseen else ""))
    return {
        "question": ("Fig. 4: measured low-frequency gains lay below the prediction for small "
                     "inertial masses and above it for the largest; the authors suggest static "
                     "friction of the pulley or a muscle non-linearity and leave it open"),
        "band_hz": list(band_hz), "band_reason": BAND_REASON,
        "ratio": "measured gain / gain predicted by the linear model (Eq. 7) with the "
                 "parameters the same rig's elastic sweep gave, averaged over the band's "
                 "estimates",
        "ci95_source": CI_SOURCE, "ci95_form": "[low, high]", "pattern_rule": PATTERN_RULE,
        "lack_of_fit": dict(LACK_OF_FIT),
        "candidates": rows,
        "verdict": {"reproduce": [label(r) for r in yes],
                    "do_not_reproduce": [label(r) for r in no],
                    "text": "; ".join(text), "misfit_text": misfit_text,
                    "misfit_rejected_runs": seen, "misfit_not_rejected_runs": unseen},
    }

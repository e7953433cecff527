"""Is beta shared by every load? The paper's third open point, as a test of nested fits.

The joint fit (:mod:`rig.identify.methods.joint`) assumes one active-state rate constant beta for
all recordings. Here the same exact model is fitted twice to the same
prepared recordings (the same weighted, transient-free residuals of
:mod:`rig.identify.methods.residual`):

* **restricted**: ki, kp, B, C and one beta (the joint fit, restarted from its answer);
* **full**: ki, kp, B, C shared, and one beta per recording.

Both are fitted to the method's weighted residuals, then compared on the
lack-of-fit test's weighting (the local polynomial noise floored at the fits'
precision, ``lof_prep``): with X_0 and X_1 their weighted residual sums
there, mu_0 the noise estimate's null mean and q = n - 1 extra parameters,

``D = (X_0 - X_1) / mu_0``, ``p = 1 - chi2_cdf(D; q)``

(the extra-sum-of-squares test of nested nonlinear least squares with the
noise measured independently of the fits; Bates & Watts, *Nonlinear
Regression Analysis*, 1988, Sec. 3.5). ``F`` is ``D / q``. Under one beta and
Gaussian noise independent across recordings, p is uniform; an exact,
noise-free record is not rejected (both residuals sit below the precision
floor). The per-recording betas come with Wald intervals in log space from
the full fit's covariance.

Needs noise that is independent across recordings and well above the
discretisation error of the recordings (a noise-free simulation's step error
is systematic and is found as "different betas").
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from rig.identify.methods.residual import projected_residual, solve
from rig.identify.fixed import NAMES
from rig.identify.methods.joint import DELAY_UNIT_S, fit_joint
from rig.model.params import Muscle
from rig.theory.sampled import muscle_state_space

__all__ = ["ALPHA", "shared_beta"]

#: Level of the test: "beta differs between loads" when p < ALPHA.
ALPHA = 0.05


def _not_tested(reason: str) -> dict:
    return {"p_value": None, "per_recording_beta": [], "verdict": f"not tested: {reason}"}


def _full_fit(preps, loads, m0: Muscle, fixed: dict, delays0, *, delay_free, n_states):
    """ki, kp, B, C shared (those not fixed) and one beta per recording (log-parametrised)."""
    shared = tuple(n for n in NAMES if n not in fixed and n != "beta")
    ns, nr = len(shared), len(preps)
    base = m0.to_si()
    base.update(fixed)

    def muscle_of(x, r):
        vals = dict(base)
        vals.update({n: math.exp(v) for n, v in zip(shared, x[:ns])})
        vals["beta"] = math.exp(x[ns + r])
        return Muscle(**vals)

    def delay_of(x, r):
        return x[ns + nr + r] * DELAY_UNIT_S if delay_free else delays0[r]

    def one(x, r):
        return projected_residual(preps[r], muscle_state_space(muscle_of(x, r), loads[r]),
                                  delay_of(x, r))[0]

    sizes = []

    def fun(x):
        parts = [one(x, r) for r in range(nr)]
        if not sizes:
            sizes.extend(p.size for p in parts)
        return np.concatenate(parts)

    x0 = np.concatenate([np.log([base[n] for n in shared]), np.full(nr, math.log(m0.beta))])
    if delay_free:
        x0 = np.concatenate([x0, np.asarray(delays0, dtype=float) / DELAY_UNIT_S])
    fun(x0)
    edges = np.concatenate([[0], np.cumsum(sizes)])

    def blocks(j, xp):
        if j < ns:
            return slice(None), fun(xp)
        r = (j - ns) % nr
        return slice(edges[r], edges[r + 1]), one(xp, r)

    sol = solve(fun, x0, np.full(x0.size, 1e-6), blocks=blocks)
    n_real = sum(p.n_real for p in preps)
    dof = max(1, n_real - x0.size - sum(n_states) - sum(p.drift_degree for p in preps))
    models = [(muscle_state_space(muscle_of(sol.x, r), loads[r]), delay_of(sol.x, r))
              for r in range(nr)]
    return sol, ns, dof, models


def _measured(analyses, models) -> float:
    """Weighted residual sum on the lack-of-fit test's weighting (the measured noise)."""
    X = 0.0
    for a, (ss, d) in zip(analyses, models):
        r, _ = projected_residual(a.lof_prep, ss, d)
        X += float(r @ r)
    return X


def shared_beta(analyses, fixed: dict, *, delay_free: bool, start: Muscle | None,
                method: str = "freq") -> dict:
    """``diagnostics.shared_beta``: the test of one beta for all loads (module doc).

    Parameters
    ----------
    analyses : sequence of rig.identify.api.Analysis
        The per-recording stage (its ``preps[method]``, loads, delays).
    fixed : dict
        Parameters held (SI); with beta held there is nothing to test.
    delay_free : bool
        Fit one delay per recording (``delay="auto"``).
    start : Muscle or None
        The joint answer (None: there is none, nothing to test).
    method : str
        The preparations used (``"freq"``: noise-weighted bins).

    Returns
    -------
    dict
        ``p_value`` (None when not tested), ``statistic`` (D), ``F`` (D / q),
        ``dof`` (q),
        ``per_recording_beta`` (``file``, ``beta_per_s``, ``ci95_per_s``),
        ``beta_shared_per_s``, ``alpha`` and ``verdict`` (a sentence).
    """
    if len(analyses) < 2:
        return _not_tested("one recording (the test compares loads)")
    if "beta" in fixed:
        return _not_tested("beta is held fixed")
    if start is None:
        return _not_tested("the joint fit gave no answer")
    if any(method not in a.preps for a in analyses):
        return _not_tested(f"the {method} preparations are missing")
    preps = [a.preps[method] for a in analyses]
    loads = [a.rec.load for a in analyses]
    n_states = [a.n_states for a in analyses]
    delays0 = [(a.fits[method].delay.value if a.fits.get(method) is not None
                else a.guess["delay_s"]) for a in analyses]
    restricted = fit_joint(preps, loads, start, fixed, delays0, delay_free=delay_free,
                           n_states=n_states)
    if not restricted.success or restricted.unidentified:
        return _not_tested("the one-beta fit did not converge or is not identified")
    sol, ns, dof1, models = _full_fit(preps, loads, restricted.muscle, fixed,
                                      [d for d, _ in restricted.delays], delay_free=delay_free,
                                      n_states=n_states)
    q = len(analyses) - 1
    if not (sol.success and np.all(np.isfinite(sol.x))):
        return _not_tested("the per-recording-beta fit did not converge")
    X1 = _measured(analyses, models)
    X0 = _measured(analyses, [(muscle_state_space(restricted.muscle, ld), d)
                              for ld, (d, _) in zip(loads, restricted.delays)])
    mu0 = (sum(float(np.sum(a.null_ratio)) for a in analyses)
           / max(1, sum(a.lof_prep.bins.size for a in analyses)))
    if not (np.isfinite(X0) and np.isfinite(X1)):
        return _not_tested("a residual that is not finite")
    D = max(X0 - X1, 0.0) / mu0
    p = float(stats.chi2.sf(D, q))
    F = D / q
    rss1 = float(sol.fun @ sol.fun)
    per = []
    try:
        cov = (max(rss1, 1e-300) / dof1) * np.linalg.inv(sol.jac.T @ sol.jac)
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se = np.full(sol.x.size, np.nan)
    t = float(stats.t.ppf(0.975, dof1))
    for r, a in enumerate(analyses):
        b = math.exp(sol.x[ns + r])
        w = t * se[ns + r]
        ci = [b * math.exp(-w), b * math.exp(w)] if np.isfinite(w) and w < 50 else None
        per.append({"file": a.rec.file, "beta_per_s": b, "ci95_per_s": ci})
    if p < ALPHA:
        verdict = (f"beta differs between the loads (p = {p:.3g} < {ALPHA:g}): one "
                   "active-state rate constant does not describe every recording")
    else:
        verdict = (f"one beta is consistent with every load (p = {p:.3g} >= {ALPHA:g})")
    return {"p_value": p, "F": F, "statistic": D, "dof": q, "per_recording_beta": per,
            "beta_shared_per_s": float(restricted.muscle.beta), "alpha": ALPHA,
            "verdict": verdict,
            "method": "extra-sum-of-squares test against the measured noise: one beta vs "
                      "one beta per recording, ki, kp, B, C shared (fitted on the method's "
                      "weighted residuals, compared on the lack-of-fit test's weighting)"}

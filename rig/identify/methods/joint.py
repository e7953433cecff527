"""Joint fit of the exact model to all recordings at once: ki, kp, B, C, beta.

Every recording is compared with Eq. (7) (Eq. 8 for an elastic load, its
isometric limit for ke = inf) at its own load, through the exact sampled
model (:mod:`rig.theory.sampled`) and the weighted, transient-free residual
of :mod:`rig.identify.methods.residual`; the five muscle parameters (log-parametrised,
those held by ``fix`` left out) and one delay per recording are fitted to
all residuals together. beta is then simply the rate the loads share, and
alpha follows Eq. (9) at each load: there is no rate assignment to get
wrong and no weak-spring approximation (the paper's straight line, Eq. 10,
is reported beside it by :mod:`rig.identify.paper`).

Intervals are Wald intervals in log space, ``exp(log v +- t se)``, from the
Gauss-Newton covariance ``s2 (J^T J)^-1`` of the projected residual (the
transient coefficients marginalised), with ``s2`` the residual variance and
Student's t for its degrees of freedom; derived quantities (k of Eq. 16,
alpha of Eq. 9, G0 of Eq. 13) by the delta method.

What the loads determine is checked, not assumed: the columns of the
Jacobian for the muscle parameters, scaled to unit length, are decomposed
by singular values; a parameter with a component in a direction whose
singular value is below :data:`RANK_TOL` of the largest is reported as not
identifiable (with ``cond(J^T J)``), never given a number.

Noise shared between recordings. The covariance above assumes the
recordings' noise independent. Recordings on one clock (the same number of
samples, interval and bins) are tested for it: the correlation of their
weighted residuals, bin by bin (:func:`residual_correlation`). Where it is
significant the covariance is the sandwich ``M J^T S J M`` (``M =
(J^T J)^-1``, ``S`` the measured correlation between the pairs' residuals),
which is what the Gauss-Newton estimate's covariance is under that
correlation. Shared noise matters where the recordings also share their
stimulus train (their regressors then line up bin by bin): for plantaris
under ke 20 g/mm and the clamp, one 16 s train and one noise stream (5 %),
the independent-noise formula made k's interval 5 times too wide
(standardised errors spread 0.19 over 30 seeds) and the sandwich 0.95; the
other parameters 0.55-0.95 without it, 0.82-0.87 with it. Under independent
trains it changes little, as it should.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import optimize, stats

from rig.theory import closed_form as cf
from rig.analysis.paper_way import assign_rates_by_constancy
from rig.model.params import Load, Muscle
from rig.identify.methods.residual import Prepared, projected_residual, solve
from rig.identify.fixed import NAMES
from rig.theory.sampled import muscle_state_space

__all__ = ["CORRELATION_ALPHA", "JointFit", "NAMES", "fit_joint", "initial_muscle",
           "residual_correlation"]

#: Singular values below this fraction of the largest count as zero (scaled
#: Jacobian columns; cond(J^T J) above 1/RANK_TOL**2 = 1e14).
RANK_TOL = 1e-7
#: A parameter whose component in the null space exceeds this is not identified.
NULL_COMPONENT_TOL = 1e-3
#: The delays are fitted in units of this, s.
DELAY_UNIT_S = 0.01
#: Familywise level of the test of residual correlation between recordings.
CORRELATION_ALPHA = 1e-3


@dataclass(frozen=True, eq=False)
class JointFit:
    """Result of :func:`fit_joint` (SI).

    Attributes
    ----------
    muscle : Muscle
        Point estimate (unidentified parameters at their last iterate: never
        report those; see ``unidentified``).
    ci : dict
        name -> (low, high) 95 % interval, SI; None for fixed or
        unidentified parameters.
    fixed : tuple of str
        Parameters held.
    free : tuple of str
        Parameters fitted.
    unidentified : dict
        name -> reason.
    delays : list of tuple
        Per recording ``(value_s, (low, high) or None)``.
    cond : float
        ``cond(J^T J)`` of the scaled muscle columns.
    singular_values : tuple of float
        Of the scaled muscle columns, largest first.
    s2 : float
        Residual variance of the weighted residual.
    dof : int
        Its degrees of freedom.
    success : bool
        Converged to finite values with a usable covariance.
    message : str
        The optimiser's message.
    nfev : int
        Function evaluations.
    """

    muscle: Muscle
    ci: dict
    fixed: tuple
    free: tuple
    unidentified: dict
    delays: list
    cond: float
    singular_values: tuple
    s2: float
    dof: int
    success: bool
    message: str
    nfev: int
    cov: np.ndarray = field(repr=False, default=None)
    t95: float = 1.96
    correlation: dict = field(default_factory=lambda: {"pairs": [], "significant": False})

    def inflated(self, factor: float) -> "JointFit":
        """The same fit with every standard error times ``factor`` (>= 1; intervals widened)."""
        if factor <= 1.0 or self.cov is None:
            return self
        cov = self.cov * factor ** 2
        nr = len(self.delays)
        free_delays = any(ci is not None for _, ci in self.delays)
        ci, delays = _intervals(self.muscle, self.free, cov, self.t95,
                                [d for d, _ in self.delays], free_delays and nr > 0)
        ci = {n: (ci[n] if self.ci.get(n) is not None else None) for n in NAMES}
        return replace(self, cov=cov, ci=ci, delays=delays)

    def derived(self, func) -> tuple[float, tuple | None]:
        """A positive quantity ``func(muscle)`` with its delta-method 95 % interval."""
        v = float(func(self.muscle))
        if self.cov is None or not np.all(np.isfinite(self.cov)) or self.unidentified:
            return v, None
        x = np.log([getattr(self.muscle, n) for n in self.free])
        g = np.zeros(len(self.free))
        for j, name in enumerate(self.free):
            h = 1e-6
            m2 = self.muscle.replace(**{name: math.exp(x[j] + h)})
            g[j] = (math.log(func(m2)) - math.log(v)) / h
        nf = len(self.free)
        w = self.t95 * math.sqrt(max(float(g @ self.cov[:nf, :nf] @ g), 0.0))
        return v, ((v * math.exp(-w), v * math.exp(w)) if w < 50.0 else (0.0, math.inf))


def _features(m: Muscle, ke: float) -> np.ndarray:
    return np.log([cf.alpha(m, Load(ke=ke)), m.beta, cf.G0(m, Load(ke=ke))])


def initial_muscle(rates, G0s, loads, fixed: dict) -> Muscle | None:
    """Starting muscle from per-recording Eq. (8) fits (elastic and isometric loads).

    beta is told from alpha in every pair by constancy across the loads
    (:func:`rig.analysis.paper_way.assign_rates_by_constancy`), or by nearness to a
    fixed beta; then ``log alpha`` (Eq. 9), ``log beta`` and ``log G0``
    (Eq. 13) of all recordings are fitted by the closed form over the free
    parameters from a few starting scales (the rates fix only ratios k/B;
    G0's dependence on the known ke fixes the scale). Returns None when the
    pairs cannot be assigned (one load and beta unknown) or a fit gave no
    rate or G0 (not finite and > 0: a recording of noise).
    """
    pairs = [tuple(r) for r in rates]
    if not all(math.isfinite(v) and v > 0.0 for v in [*np.ravel(pairs), *G0s]):
        return None
    kes = [ld.ke for ld in loads]
    if len({k for k in kes}) >= 2:
        asg = assign_rates_by_constancy(pairs)
        alpha, beta = list(asg.alpha_per_s), list(asg.beta_per_s)
    elif "beta" in fixed:
        b = fixed["beta"]
        beta = [min(p, key=lambda r: abs(math.log(r / b))) for p in pairs]
        alpha = [p[0] if p[1] == bb else p[1] for p, bb in zip(pairs, beta)]
    else:
        return None
    free = [n for n in NAMES if n not in fixed]
    target = np.array([[math.log(a), math.log(b), math.log(g)]
                       for a, b, g in zip(alpha, beta, G0s)]).ravel()
    a_lo, a_hi = min(alpha), max(alpha)
    beta0 = float(np.exp(np.mean(np.log(beta))))
    best = None
    for B0 in (0.3, 3.0, 30.0, 300.0):
        base = {"B": B0, "kp": 0.8 * a_lo * B0, "ki": max(1.1 * a_hi - 0.8 * a_lo, 0.2 * a_lo) * B0,
                "beta": beta0}
        base.update({k: v for k, v in fixed.items() if k != "C"})
        probe = Muscle(C=1.0, **{k: base[k] for k in ("ki", "kp", "B", "beta")})
        ke_max = max(kes)
        base["C"] = fixed.get("C", max(G0s) / cf.G0(probe, Load(ke=ke_max)))
        x0 = np.log([max(base[n], 1e-12) for n in free])

        def resid(x, base=base):
            vals = dict(base)
            vals.update(fixed)
            vals.update({n: math.exp(v) for n, v in zip(free, x)})
            m = Muscle(**vals)
            return np.concatenate([_features(m, ke) for ke in kes]) - target

        try:
            sol = optimize.least_squares(resid, x0, method="trf", xtol=1e-12, ftol=1e-12,
                                         max_nfev=400)
        except (ValueError, ArithmeticError):
            continue
        if best is None or sol.cost < best[0]:
            vals = dict(base)
            vals.update(fixed)
            vals.update({n: math.exp(v) for n, v in zip(free, sol.x)})
            best = (sol.cost, Muscle(**vals))
    return None if best is None else best[1]


def fit_joint(preps: list[Prepared], loads: list[Load], muscle0: Muscle, fixed: dict,
              delays0: list[float], *, delay_free: bool, n_states: list[int],
              max_nfev: int | None = None) -> JointFit:
    """Fit the exact model to all prepared recordings (see module doc).

    Parameters
    ----------
    preps : list of Prepared
        One per recording (sign corrected, weights set for the method).
    loads : list of Load
        The recordings' loads.
    muscle0 : Muscle
        Starting point (fixed parameters at their fixed values).
    fixed : dict
        name -> SI value held.
    delays0 : list of float
        Starting (or given) delay per recording, s.
    delay_free : bool
        Fit the delays.
    n_states : list of int
        States per recording's model (transient coefficients), for the dof.
    """
    free = tuple(n for n in NAMES if n not in fixed)
    nf = len(free)
    nr = len(preps)
    base = muscle0.to_si()
    base.update(fixed)
    sizes = []

    def muscle_of(x):
        vals = dict(base)
        vals.update({n: math.exp(v) for n, v in zip(free, x[:nf])})
        return Muscle(**vals)

    def delay_of(x, r):
        return x[nf + r] * DELAY_UNIT_S if delay_free else delays0[r]

    def one(x, r, m=None):
        m = muscle_of(x) if m is None else m
        return projected_residual(preps[r], muscle_state_space(m, loads[r]), delay_of(x, r))[0]

    def fun(x):
        m = muscle_of(x)
        parts = [one(x, r, m) for r in range(nr)]
        if not sizes:
            sizes.extend(p.size for p in parts)
        return np.concatenate(parts)

    x0 = np.log([base[n] for n in free])
    if delay_free:
        x0 = np.concatenate([x0, np.asarray(delays0) / DELAY_UNIT_S])
    fun(x0)
    edges = np.concatenate([[0], np.cumsum(sizes)])

    def blocks(j, xp):
        if j < nf:
            return slice(None), fun(xp)
        r = j - nf
        return slice(edges[r], edges[r + 1]), one(xp, r)

    steps = np.full(x0.size, 1e-6)
    sol = solve(fun, x0, steps, blocks=blocks, max_nfev=max_nfev)
    m = muscle_of(sol.x)
    n_real = sum(p.n_real for p in preps)
    # the transient's (one per state) and the drift's coefficients are fitted too
    dof = max(1, n_real - sol.x.size - sum(n_states) - sum(p.drift_degree for p in preps))
    s2 = float(sol.fun @ sol.fun) / dof
    t = float(stats.t.ppf(0.975, dof))
    J = sol.jac
    Jm = J[:, :nf]
    norms = np.linalg.norm(Jm, axis=0)
    norms[norms == 0] = 1.0
    _, sv, Vt = np.linalg.svd(Jm / norms, full_matrices=False)
    cond = float((sv[0] / sv[-1]) ** 2) if sv[-1] > 0 else math.inf
    unident = {}
    null = Vt[sv < RANK_TOL * sv[0]]
    if null.size:
        for j, name in enumerate(free):
            if np.max(np.abs(null[:, j])) > NULL_COMPONENT_TOL:
                unident[name] = (f"not identifiable from these loads: the joint model's "
                                 f"Jacobian is rank-deficient (cond(J^T J) = {cond:.3g})")
    cov = None
    ci = {n: None for n in NAMES}
    delays = [(delay_of(sol.x, r), None) for r in range(nr)]
    ok_cov = False
    corr = residual_correlation(preps, sol.fun, edges)
    if not unident:
        try:
            M = np.linalg.inv(J.T @ J)
            cov = s2 * M
            if corr["significant"]:
                cov = s2 * _sandwich(M, J, edges, corr)
            d = np.diag(cov)
            ok_cov = bool(np.all(np.isfinite(d)) and np.all(d >= 0))
        except np.linalg.LinAlgError:
            cov = None
        if ok_cov:
            ci, delays = _intervals(m, free, cov, t, [delay_of(sol.x, r) for r in range(nr)],
                                    delay_free)
        else:
            cov = None
    return JointFit(muscle=m, ci=ci, fixed=tuple(n for n in NAMES if n in fixed), free=free,
                    unidentified=unident, delays=delays, cond=cond,
                    singular_values=tuple(float(v) for v in sv), s2=s2, dof=int(dof),
                    success=bool(sol.success and (ok_cov or bool(unident))),
                    message=sol.message, nfev=sol.nfev, cov=cov, t95=t, correlation=corr)


def _intervals(m: Muscle, free, cov, t, delay_values, delay_free):
    """Wald intervals in log space of the free parameters, and of the delays (linear)."""
    se = np.sqrt(np.diag(cov))
    ci = {n: None for n in NAMES}
    for j, name in enumerate(free):
        v = getattr(m, name)
        w = t * se[j]
        # a factor beyond e**50 is no interval at all: report it as unbounded
        ci[name] = (v * math.exp(-w), v * math.exp(w)) if w < 50.0 else (0.0, math.inf)
    nf = len(free)
    if delay_free:
        delays = [(d, (d - t * se[nf + r] * DELAY_UNIT_S, d + t * se[nf + r] * DELAY_UNIT_S))
                  for r, d in enumerate(delay_values)]
    else:
        delays = [(d, None) for d in delay_values]
    return ci, delays


def residual_correlation(preps, residual: np.ndarray, edges) -> dict:
    """Correlation of the weighted residuals between recordings on one clock (module doc).

    Two recordings with the same number of samples, interval and fitted bins
    have residuals bin by bin; under independent noise the correlation ``c``
    of their weighted residuals (each real residual of unit variance) is
    about normal with variance ``1 / n`` (n real residuals), ``z = c sqrt(n)``.
    A pair whose two-sided p-value is below :data:`CORRELATION_ALPHA` divided
    by the number of pairs (Bonferroni) is significant.

    Returns
    -------
    dict
        ``pairs`` (``recordings`` [i, j], ``correlation``, ``z``, ``p_value``,
        ``n_real``, ``significant``), ``significant``, ``alpha``; JSON-ready.
    """
    pairs = []
    for i in range(len(preps)):
        for j in range(i + 1, len(preps)):
            a, b = preps[i], preps[j]
            if (a.layout.n_samples != b.layout.n_samples or a.layout.interval_s != b.layout.interval_s
                    or a.bins.size != b.bins.size or not np.array_equal(a.bins, b.bins)):
                continue
            ra, rb = residual[edges[i]:edges[i + 1]], residual[edges[j]:edges[j + 1]]
            den = math.sqrt(float(ra @ ra) * float(rb @ rb))
            c = float(ra @ rb) / den if den > 0 else 0.0
            z = c * math.sqrt(ra.size)
            pairs.append({"recordings": [i, j], "correlation": c, "z": z,
                          "p_value": float(2.0 * stats.norm.sf(abs(z))), "n_real": int(ra.size)})
    level = CORRELATION_ALPHA / max(len(pairs), 1)
    for pr in pairs:
        pr["significant"] = pr["p_value"] < level
    return {"pairs": pairs, "significant": any(pr["significant"] for pr in pairs),
            "alpha": CORRELATION_ALPHA}


def _sandwich(M: np.ndarray, J: np.ndarray, edges, corr: dict) -> np.ndarray:
    """``M (J^T S J) M`` with ``S`` the residuals' correlation (unit variances, ``c`` I per
    significant pair): the Gauss-Newton covariance when the noise is shared."""
    A = J.T @ J
    for pr in corr["pairs"]:
        if pr["significant"]:
            i, j = pr["recordings"]
            Ji, Jj = J[edges[i]:edges[i + 1]], J[edges[j]:edges[j + 1]]
            X = Ji.T @ Jj
            A = A + pr["correlation"] * (X + X.T)
    return M @ A @ M

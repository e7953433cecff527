"""Joint fit of the exact model to all recordings at once: ki, kp, B, C, beta.

Every recording is compared with Eq. (7) (Eq. 8 for an elastic load, its
isometric limit for ke = inf) at its own load, through the exact sampled
model (:mod:`rig.theory.sampled`) and the weighted, transient-free residual
of :mod:`rig.identify.core`; the five muscle parameters (log-parametrised,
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from rig.theory import closed_form as cf
from rig.analysis.paper_way import assign_rates_by_constancy
from rig.model.params import Load, Muscle
from rig.identify.core import Prepared, projected_residual, solve
from rig.identify.fixed import NAMES
from rig.theory.sampled import muscle_state_space

__all__ = ["JointFit", "NAMES", "fit_joint", "initial_muscle"]

#: Singular values below this fraction of the largest count as zero (scaled
#: Jacobian columns; cond(J^T J) above 1/RANK_TOL**2 = 1e14).
RANK_TOL = 1e-7
#: A parameter whose component in the null space exceeds this is not identified.
NULL_COMPONENT_TOL = 1e-3
#: The delays are fitted in units of this, s.
DELAY_UNIT_S = 0.01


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
    return np.log([cf.alpha(m, ke), m.beta, cf.G0(m, ke)])


def initial_muscle(rates, G0s, loads, fixed: dict) -> Muscle | None:
    """Starting muscle from per-recording Eq. (8) fits (elastic and isometric loads).

    beta is told from alpha in every pair by constancy across the loads
    (:func:`rig.analysis.paper_way.assign_rates_by_constancy`), or by nearness to a
    fixed beta; then ``log alpha`` (Eq. 9), ``log beta`` and ``log G0``
    (Eq. 13) of all recordings are fitted by the closed form over the free
    parameters from a few starting scales (the rates fix only ratios k/B;
    G0's dependence on the known ke fixes the scale). Returns None when the
    pairs cannot be assigned (one load and beta unknown).
    """
    pairs = [tuple(r) for r in rates]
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
        base["C"] = fixed.get("C", max(G0s) / cf.G0(probe, ke_max))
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
    dof = max(1, n_real - sol.x.size - sum(n_states))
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
    if not unident:
        try:
            cov = s2 * np.linalg.inv(J.T @ J)
            d = np.diag(cov)
            ok_cov = bool(np.all(np.isfinite(d)) and np.all(d >= 0))
        except np.linalg.LinAlgError:
            cov = None
        if ok_cov:
            se = np.sqrt(np.diag(cov))
            for j, name in enumerate(free):
                v = getattr(m, name)
                w = t * se[j]
                # a factor beyond e**50 is no interval at all: report it as unbounded
                ci[name] = (v * math.exp(-w), v * math.exp(w)) if w < 50.0 else (0.0, math.inf)
            if delay_free:
                delays = [(delay_of(sol.x, r),
                           (delay_of(sol.x, r) - t * se[nf + r] * DELAY_UNIT_S,
                            delay_of(sol.x, r) + t * se[nf + r] * DELAY_UNIT_S))
                          for r in range(nr)]
        else:
            cov = None
    return JointFit(muscle=m, ci=ci, fixed=tuple(n for n in NAMES if n in fixed), free=free,
                    unidentified=unident, delays=delays, cond=cond,
                    singular_values=tuple(float(v) for v in sv), s2=s2, dof=int(dof),
                    success=bool(sol.success and (ok_cov or bool(unident))),
                    message=sol.message, nfev=sol.nfev, cov=cov, t95=t)

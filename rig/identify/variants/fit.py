"""One model's fit to the recordings: the five linear parameters and, for a variant, its strength.

The parameters are ``log ki, log kp, log B, log C, log beta`` (the free
ones; ``fix`` holds the rest) and, for a variant, its dimensionless strength
``z`` (:mod:`.strengths`). The residual is :class:`.problem.Problem`'s, each
recording's part divided by ``sqrt(mu0)`` so that under a right model every
real residual has unit variance: ``X = |r|^2`` is -2 log-likelihood up to a
constant shared by all models of the same recordings. The fit is scipy's
trust-region reflective least squares (bounds on ``z``) with a forward-
difference Jacobian, all its columns simulated in one batched
:func:`rig.simulate` call, each pass stopped once its steps fall under
:data:`STOP_SE` standard errors (the Jacobian's, at each step) and X's fall
under :data:`STOP_X` (or on scipy's own tolerances); then the defect correction of :mod:`.problem` is
refreshed at the estimate and the fit repeated until the estimate moves by
less than :data:`PASS_TOL` standard errors (at most :data:`MAX_PASSES`).

Where identify fitted the delays (``delay="auto"``), the refit after the noise
is measured again (:func:`rig.identify.variants.compare_models`) fits each
recording's delay offset from identify's estimate too (``shifts``; applied as a
phase, :func:`.problem.shifted_dft`): held at identify's estimate, the delay's
own error (tens of microseconds) moved the linear parameters by up to six of
their standard errors (docs/nonlinear-variants.md), and now it is in their
intervals.

Intervals: Wald, ``theta +- 1.96 se`` with ``cov = (J^T J)^-1`` of the unit-
variance residual (a strength the residual does not feel, act-max at its null,
gets an infinite variance and the others the inverse without it) (the Jacobian and the measured noise, as identify's);
the linear parameters' in log space (exponentiated), the strength's in
``z`` (clipped at its bound) and mapped to the variant's field. Lack of fit:
``P(chi2(dof) > X)``, ``dof = n_real - n_lin - n_free`` (identify's test
with the simulated model; each recording's alone with its own ``n_real -
n_lin``), judged by the adequacy rule (:func:`rig.identify.adequacy.rule.adequacy`,
Bonferroni at :data:`rig.identify.adequacy.rule.FAMILY_ALPHA`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from rig.errors import DivergenceError, ParameterError
from rig.identify.adequacy.rule import Verdict, adequacy
from rig.identify.fixed import NAMES
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Muscle
from rig.identify.variants.problem import shifted

__all__ = ["MAX_PASSES", "ModelFit", "PASS_TOL", "STOP_SE", "STOP_X", "Z95", "fit_model"]

#: The two-sided 95 % normal quantile.
Z95 = float(stats.norm.ppf(0.975))
#: The defect correction is refreshed until the estimate moves by less than this many
#: standard errors (in every parameter).
PASS_TOL = 0.05
#: A least-squares pass ends when its last step, and the distance still to go that the
#: steps' shrinking implies (``s rate / (1 - rate)``), are both under this many standard
#: errors in every parameter (a fifth of PASS_TOL) ...
STOP_SE = 0.01
#: ... and the last step lowered X, and the shrinking implies it will still lower it, by
#: less than this (X's units: chi2 ones; the likelihood-ratio tests' critical values > 2).
STOP_X = 0.01
#: Most refreshes of the defect correction.
MAX_PASSES = 2
#: Forward-difference steps: log units for the linear parameters, and for z.
FD_LOG, FD_Z = 1e-5, 1e-4
#: Evaluations (not counting the Jacobian's) of one least-squares pass.
MAX_NFEV = 30
#: Forward-difference step of a delay offset, s, and the offsets' bound either way (a
#: delay a millisecond from identify's is no offset but another fit).
FD_SHIFT_S, MAX_SHIFT_S = 1e-6, 1e-3


@dataclass(frozen=True, eq=False)
class ModelFit:
    """One model's fit (SI inside).

    Attributes
    ----------
    variant : Variant or None
        None: the linear model.
    x : numpy.ndarray
        The estimate (log linear parameters, then z).
    cov : numpy.ndarray or None
        Its covariance (None: singular Jacobian).
    muscle : Muscle
        The estimate's linear parameters.
    nonlinearity : Nonlinearity
        The estimate's variant (all off for the linear model).
    unit : float
        SI unit of z (:meth:`Variant.unit_si`).
    X : float
        Weighted squared residual (-2 log L + const).
    dof : int
        Its degrees of freedom.
    X_parts : tuple of (float, int)
        Each recording's weighted squared residual and its dof.
    converged : bool
        The least-squares fit ended on a tolerance.
    message : str
        Why not, when it did not.
    free : tuple of str
        The free linear parameters (NAMES order).
    evaluations : int
        Model evaluations (each one simulation per recording).
    forces : list of numpy.ndarray
        The estimate's sampled force per recording (defect and delay offset included), N.
    shifts_s : tuple of float
        Each recording's fitted delay offset from identify's, s (empty: held).
    """

    variant: object
    x: np.ndarray
    cov: np.ndarray | None
    muscle: Muscle
    nonlinearity: Nonlinearity
    unit: float
    X: float
    dof: int
    X_parts: tuple
    converged: bool
    message: str
    free: tuple
    evaluations: int
    forces: list = field(default_factory=list, repr=False)
    shifts_s: tuple = ()

    @property
    def n_params(self) -> int:
        """Fitted parameters (free linear ones, and the strength)."""
        return len(self.x)

    @property
    def lack_of_fit_p(self) -> float:
        """``P(chi2(dof) > X)``: the joint lack-of-fit test's p-value."""
        return float(stats.chi2.sf(self.X, max(1, self.dof)))

    def se(self) -> np.ndarray | None:
        """Standard errors of x (None when the covariance is singular)."""
        return None if self.cov is None else np.sqrt(np.maximum(np.diag(self.cov), 0.0))

    def verdict(self, files) -> Verdict:
        """The adequacy rule on the joint and per-recording lack of fit (module doc)."""
        what = "the linear model" if self.variant is None else \
            f"the model with {self.variant.name}"
        tests = [("lack_of_fit", self.lack_of_fit_p,
                  f"{what} does not fit the recordings within their measured noise")]
        for f, (X, dof) in zip(files, self.X_parts):
            tests.append((f"recording:{f}", float(stats.chi2.sf(X, max(1, dof))),
                          f"{what} does not fit {f} within its noise"))
        hard = () if self.converged else (f"{what}: the fit did not converge ({self.message})",)
        return adequacy(tests, hard)


def _covariance(J: np.ndarray) -> np.ndarray | None:
    """``(J^T J)^-1``; a column the residual does not feel (a strength at its null, where
    act-max is never reached) gets an infinite variance and the rest their own inverse."""
    norms = np.linalg.norm(J, axis=0)
    dead = norms <= 1e-9 * max(float(norms.max()), 1e-300)
    keep = ~dead
    cov = np.full((J.shape[1], J.shape[1]), 0.0)
    try:
        cov[np.ix_(keep, keep)] = np.linalg.inv(J[:, keep].T @ J[:, keep])
    except np.linalg.LinAlgError:
        return None
    cov[dead, dead] = np.inf
    return cov


def _trial(x, free, fixed, variant, unit):
    vals, i = {}, 0
    for n in NAMES:
        if n in fixed:
            vals[n] = fixed[n]
        else:
            vals[n] = float(np.exp(x[i]))
            i += 1
    muscle = Muscle(**vals)
    if variant is None:
        return muscle, LINEAR
    return muscle, Nonlinearity(**{variant.field: variant.value_si(float(x[-1]), unit)})


def fit_model(problem, variant, start: Muscle, fixed: dict, unit: float = 1.0,
              z0: float | None = None, passes: int = MAX_PASSES,
              shifts: bool = False) -> ModelFit:
    """Fit the linear model (``variant`` None) or one variant to the problem's recordings.

    Parameters
    ----------
    problem : Problem
        The recordings (:class:`.problem.Problem`).
    variant : Variant or None
        The variant whose strength is fitted with the linear parameters.
    start : Muscle
        The start (identify's answer, or the linear fit's).
    fixed : dict
        Held linear parameters, SI.
    unit : float
        SI unit of the strength z (:meth:`Variant.unit_si`).
    z0 : float, optional
        Start of z (default: a twentieth of its bound's span from 0).
    passes : int
        Most refreshes of the defect correction (1: a refit from a converged
        start, after :meth:`.problem.Problem.remeasure_noise`).
    shifts : bool
        Fit each recording's delay offset too, where the problem has them
        (``problem.n_shifts``; the delays identify fitted), from 0.

    Returns
    -------
    ModelFit
    """
    free = tuple(n for n in NAMES if n not in fixed)
    x = np.array([math.log(getattr(start, n)) for n in free])
    lo = np.full(x.size, -np.inf)
    hi = np.full(x.size, np.inf)
    steps = [FD_LOG] * x.size
    # each recording's delay offset, where identify fitted the delays (module doc)
    n_lin, n_sh = x.size, int(problem.n_shifts) if shifts else 0
    x = np.append(x, np.zeros(n_sh))
    lo, hi = np.append(lo, np.full(n_sh, -MAX_SHIFT_S)), np.append(hi, np.full(n_sh, MAX_SHIFT_S))
    steps += [FD_SHIFT_S] * n_sh
    if variant is not None:
        zlo, zhi = variant.z_bounds
        if z0 is None:
            z0 = 0.05 * min(zhi, 1.0) if variant.boundary else 0.0
        x = np.append(x, z0)
        lo, hi = np.append(lo, zlo), np.append(hi, zhi)
        steps.append(FD_Z)
    sqrt_mu0 = np.concatenate([np.full(p.n_residual, math.sqrt(p.mu0))
                               for p in problem.parts])
    start_evals = problem.evaluations

    def forces(xs):
        return problem.forces([_trial(v, free, fixed, variant, unit) for v in xs])

    def res(g, v):
        if not n_sh:
            return problem.residual(g) / sqrt_mu0
        return problem.residual(g, shifts=v[n_lin:n_lin + n_sh]) / sqrt_mu0

    def fun(v):
        try:
            g = forces([v])[0]
        except (DivergenceError, ParameterError):
            return np.full(sqrt_mu0.size, 1e6)         # out of the model's range: far off
        return res(g, v)

    last = {}

    def jac(v):
        r0 = fun(v)
        pts = []
        for j, h in enumerate(steps):
            w = v.copy()
            w[j] += h if w[j] + h <= hi[j] else -h
            pts.append(w)
        try:
            gs = forces(pts)
        except (DivergenceError, ParameterError):
            gs = None
        J = np.empty((r0.size, len(steps)))
        for j, w in enumerate(pts):
            rj = res(gs[j], w) if gs is not None else fun(w)
            J[:, j] = (rj - r0) / (w[j] - v[j])
        last["x"], last["J"] = v.copy(), J
        return J

    def small_steps(intermediate_result):
        """Stop a pass when its steps are under STOP_SE standard errors (module doc)."""
        x_now, prev = np.array(intermediate_result.x, dtype=float), last.get("at")
        last["at"] = x_now
        if prev is None or not np.any(x_now != prev):       # the start, or a step refused
            return False
        J = last.get("J") if np.array_equal(last.get("x"), x_now) else None
        c = None if J is None else _covariance(J)
        if c is None:
            return False
        with np.errstate(divide="ignore", invalid="ignore"):
            s = float(np.max(np.abs(x_now - prev) / np.sqrt(np.maximum(np.diag(c), 1e-300))))
        X = 2.0 * float(intermediate_result.cost)
        before, last["step"] = last.get("step"), s
        dX, last["X"] = last.get("X", math.inf) - X, X
        rate = math.inf if not before else s / before      # the shrinking: two steps at least
        left = s * rate / (1.0 - rate) if rate < 1.0 else math.inf
        left_X = dX * rate ** 2 / (1.0 - rate ** 2) if rate < 1.0 else math.inf
        if max(s, left) <= STOP_SE and max(dX, left_X) <= STOP_X:
            raise StopIteration                              # scipy's status -2
        return False

    converged, message, sol = True, "", None
    cov = None
    for _ in range(max(1, int(passes))):
        problem.set_defect(*_trial(x, free, fixed, variant, unit))
        x_in = np.clip(x, lo, hi)
        last.clear()
        last["at"] = x_in
        r_in = fun(x_in)
        last["X"] = float(r_in @ r_in)
        sol = optimize.least_squares(fun, x_in, jac=jac, bounds=(lo, hi), method="trf",
                                     x_scale="jac", xtol=1e-10, ftol=1e-12, gtol=1e-10,
                                     max_nfev=MAX_NFEV, callback=small_steps)
        move = sol.x - x
        x = sol.x
        cov = _covariance(sol.jac)
        se = np.full(x.size, np.inf) if cov is None else np.sqrt(np.maximum(np.diag(cov),
                                                                            1e-300))
        converged = bool(sol.status > 0 or sol.status == -2)
        message = (f"steps under {STOP_SE} standard errors and {STOP_X} in X"
                   if sol.status == -2 else str(sol.message))
        if np.all(np.abs(move) <= PASS_TOL * se):
            break
    # the final point on the fine model's defect
    problem.set_defect(*_trial(x, free, fixed, variant, unit))
    r = fun(x)
    converged = converged and bool(np.all(np.isfinite(r))) and float(r @ r) < 1e11
    parts = problem.per_recording(r * sqrt_mu0)
    X_parts = tuple((float(pr @ pr) / p.mu0, int(p.n_real - p.n_lin))
                    for pr, p in zip(parts, problem.parts))
    muscle, nl = _trial(x, free, fixed, variant, unit)
    shifts = tuple(float(v) for v in x[n_lin:n_lin + n_sh])
    try:
        g = forces([x])[0]
        shown = [gi + (p.delta if p.delta is not None else 0.0)
                 for gi, p in zip(g, problem.parts)]
        if shifts:
            shown = [shifted(gi, p.rec.sample_interval_s, sh)
                     for gi, p, sh in zip(shown, problem.parts, shifts)]
    except (DivergenceError, ParameterError):
        shown = []
    return ModelFit(variant=variant, x=x, cov=cov, muscle=muscle, nonlinearity=nl, unit=unit,
                    X=float(r @ r), dof=int(problem.n_real - problem.n_lin - x.size),
                    X_parts=X_parts, converged=converged, message=message, free=free,
                    evaluations=problem.evaluations - start_evals, forces=shown,
                    shifts_s=shifts)

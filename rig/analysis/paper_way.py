"""The paper's method (Figs. 2-3): its sweep, its straight lines, and the exact Eq. (9) fit.

Bawa, Mannard & Stein (1976) estimate the muscle from the visco-elastic rate
alpha measured under a sweep of external springs ke. Which of Eq. (8)'s two
fitted rates is alpha is told by :func:`assign_rates_by_constancy` (beta is
the one that stays constant); :func:`fit_line` is the ordinary least-squares
line of Figs. 2 and 3 (alpha against ke, Eq. 10; ``1/(G0 beta)`` against
``1/ke``, Eq. 15). Then

* Eq. (10), the weak-spring limit of Eq. (9): ``alpha = (kp + ke)/B``, a
  straight line in ke with slope ``1/B`` and intercept ``kp/B``;
* Eq. (11), the isometric limit: ``alpha_iso = (kp + ki)/B``, so
  ``ki = alpha_iso B - kp``;
* Eq. (16): ``k = kp ki/(kp + ki)``.

:func:`paper_line_method` is that method; :func:`fit_eq9` fits the exact
Eq. (9), ``alpha = (kp + ki ke/(ki + ke))/B``, over the whole sweep
(isometric included as ``ke = inf``), which has no weak-spring bias. Both
``rig reproduce`` (:mod:`rig.workflows.reproduce.fig23`) and ``rig identify``
(:mod:`rig.identify.paper`) use them. Paper units throughout (g/mm,
g*s/mm, 1/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np
import scipy.optimize

from rig.errors import ParameterError

__all__ = ["LineFit", "PaperLineResult", "RateAssignment", "assign_rates_by_constancy",
           "eq9_alpha", "fit_eq9", "fit_line", "paper_line_method"]


@dataclass(frozen=True)
class RateAssignment:
    """Result of :func:`assign_rates_by_constancy`.

    Attributes
    ----------
    alpha_per_s : tuple of float
        alpha for each condition of the sweep, 1/s, in input order.
    beta_per_s : tuple of float
        beta for each condition, 1/s.
    beta_reference_per_s : float
        Geometric mean of the betas, 1/s: the value the betas stay near.
    beta_log_spread : float
        Standard deviation of ``log(beta)`` across the sweep (about the
        relative spread of beta); compare with that of ``log(alpha)``.
    alpha_log_spread : float
        Standard deviation of ``log(alpha)`` across the sweep.
    """

    alpha_per_s: Tuple[float, ...]
    beta_per_s: Tuple[float, ...]
    beta_reference_per_s: float
    beta_log_spread: float
    alpha_log_spread: float


def assign_rates_by_constancy(rate_pairs: Sequence) -> RateAssignment:
    """Tell alpha from beta across a sweep of external springs.

    The Eq. (8) form is symmetric in its two rates. The paper tells them
    apart across a sweep of external springs ``ke``: alpha moves with ``ke``
    (Eq. 9, from ``(kp + ke)/B`` towards ``(kp + ki)/B``) while beta, the
    decay of the active state, stays roughly constant. This picks, in every
    pair, the member that keeps the betas closest together:

    1. For each candidate value ``c`` among all fitted rates, the cost is
       ``sum_i min_j |log r_ij - log c|`` (the distance of each pair's
       nearer member to ``c``); the cheapest ``c`` seeds the beta track.
    2. In every pair, beta is the member nearer to ``c`` in log; alpha the
       other. ``c`` is then replaced by the geometric mean of those betas
       and the choice repeated until it no longer changes.

    Parameters
    ----------
    rate_pairs : sequence
        One entry per spring: a pair ``(r1, r2)`` of rates, 1/s, in any
        order, or a :class:`rig.analysis.fitting.SecondOrderFit` (its
        ``rates_per_s`` is used).
        At least two entries.

    Returns
    -------
    RateAssignment

    Raises
    ------
    ParameterError
        Fewer than two pairs, or rates not finite and > 0.

    Notes
    -----
    Where alpha comes within the scatter of beta (nearly repeated rates) the
    pair is ambiguous for any method; check ``beta_log_spread`` against
    ``alpha_log_spread``. The paper also notes that beta shifts
    systematically with the series stiffness; the rule needs only that beta
    varies much less than alpha.

    Examples
    --------
    >>> a = assign_rates_by_constancy([(13.0, 25.0), (40.0, 13.5), (12.8, 70.0)])
    >>> a.beta_per_s
    (13.0, 13.5, 12.8)
    """
    pairs = []
    for item in rate_pairs:
        item = getattr(item, "rates_per_s", item)       # a SecondOrderFit: its two rates
        pairs.append(tuple(float(v) for v in item))
    if len(pairs) < 2 or any(len(p) != 2 for p in pairs):
        raise ParameterError(
            f"rate_pairs has {len(pairs)} entries; allowed: at least 2 pairs (r1, r2) of rates "
            "in 1/s")
    r = np.asarray(pairs, dtype=float)
    if not np.all(np.isfinite(r)) or np.any(r <= 0.0):
        raise ParameterError("rate_pairs has rates that are not finite and > 0 1/s; allowed: "
                             "finite rates > 0 1/s")
    lr = np.log(r)
    cands = lr.ravel()
    cost = [np.abs(lr - c).min(axis=1).sum() for c in cands]
    c = cands[int(np.argmin(cost))]
    pick = None
    for _ in range(len(pairs) + 1):
        new = np.argmin(np.abs(lr - c), axis=1)
        if pick is not None and np.array_equal(new, pick):
            break
        pick = new
        c = lr[np.arange(len(pairs)), pick].mean()
    idx = np.arange(len(pairs))
    beta = r[idx, pick]
    alpha = r[idx, 1 - pick]
    return RateAssignment(
        alpha_per_s=tuple(float(v) for v in alpha),
        beta_per_s=tuple(float(v) for v in beta),
        beta_reference_per_s=float(np.exp(np.log(beta).mean())),
        beta_log_spread=float(np.log(beta).std()),
        alpha_log_spread=float(np.log(alpha).std()))


@dataclass(frozen=True)
class LineFit:
    """Ordinary least-squares line ``y = slope * x + intercept``.

    Attributes
    ----------
    slope : float
        Unit of y per unit of x.
    intercept : float
        Unit of y.
    slope_se, intercept_se : float
        Standard errors (residual variance with n - 2 degrees of freedom).
    r : float
        Pearson correlation coefficient, dimensionless.
    n : int
        Number of points.
    """

    slope: float
    intercept: float
    slope_se: float
    intercept_se: float
    r: float
    n: int

    def predict(self, x) -> np.ndarray:
        """``slope * x + intercept`` (unit of y)."""
        return self.slope * np.asarray(x, dtype=float) + self.intercept


def fit_line(x, y) -> LineFit:
    """Ordinary least-squares straight line through ``(x, y)``.

    Closed form, with ``Sxx = sum (x - xm)**2``, ``Sxy = sum (x - xm)(y - ym)``,
    ``Syy = sum (y - ym)**2``:

    * ``slope = Sxy / Sxx``, ``intercept = ym - slope * xm``
    * ``s2 = sum(residual**2) / (n - 2)``
    * ``slope_se = sqrt(s2 / Sxx)``,
      ``intercept_se = sqrt(s2 * (1/n + xm**2 / Sxx))``
    * ``r = Sxy / sqrt(Sxx * Syy)``

    The paper's Fig. 2 fits alpha against ``ke`` (slope ``1/B``, intercept
    ``kp/B``, Eq. 10); Fig. 3 fits ``1/(G0*beta)`` against ``1/ke``
    (slope/intercept = k, Eqs. 15-16).

    Parameters
    ----------
    x, y : array_like
        1-D, same length, at least 3 points, finite; ``x`` not all equal.

    Returns
    -------
    LineFit

    Raises
    ------
    ParameterError
        For mismatched or too short inputs, non-finite values, or constant
        ``x``.

    Examples
    --------
    >>> fit = fit_line([0.0, 1.0, 2.0, 3.0], [1.0, 3.0, 5.0, 7.0])
    >>> fit.slope, fit.intercept, fit.r
    (2.0, 1.0, 1.0)
    """
    xa = np.asarray(x, dtype=float)
    ya = np.asarray(y, dtype=float)
    if xa.ndim != 1 or ya.shape != xa.shape:
        raise ParameterError(
            f"x (shape {xa.shape}) and y (shape {ya.shape}) must be 1-D and of equal length")
    n = xa.size
    if n < 3:
        raise ParameterError(f"x has {n} points; allowed: at least 3 points (n - 2 > 0 "
                             "degrees of freedom for the standard errors)")
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
        raise ParameterError("x or y has non-finite values; allowed: finite values")
    xm, ym = xa.mean(), ya.mean()
    dx, dy = xa - xm, ya - ym
    sxx = float(dx @ dx)
    if sxx == 0.0:
        raise ParameterError("x is constant; allowed: at least two distinct x values")
    sxy = float(dx @ dy)
    syy = float(dy @ dy)
    slope = sxy / sxx
    intercept = float(ym - slope * xm)
    resid = ya - (slope * xa + intercept)
    s2 = float(resid @ resid) / (n - 2)
    slope_se = math.sqrt(s2 / sxx)
    intercept_se = math.sqrt(s2 * (1.0 / n + xm * xm / sxx))
    r = sxy / math.sqrt(sxx * syy) if syy > 0.0 else float("nan")
    r = max(-1.0, min(1.0, r)) if math.isfinite(r) else r
    return LineFit(slope=float(slope), intercept=intercept, slope_se=slope_se,
                   intercept_se=intercept_se, r=float(r), n=int(n))


@dataclass(frozen=True)
class PaperLineResult:
    """Result of :func:`paper_line_method` (paper units).

    Attributes
    ----------
    line : LineFit
        The Eq. (10) line of alpha (1/s) against ke (g/mm).
    B : float
        ``1/slope``, g*s/mm.
    kp : float
        ``intercept/slope``, g/mm.
    ki : float
        ``alpha_iso B - kp`` (Eq. 11), g/mm.
    k : float
        ``kp ki/(kp + ki)`` (Eq. 16), g/mm.
    """

    line: LineFit
    B: float
    kp: float
    ki: float
    k: float


def paper_line_method(ke_g_per_mm, alpha_per_s, alpha_isometric_per_s: float) -> PaperLineResult:
    """B, kp, ki and k the paper's way: the Eq. (10) line and Eq. (11).

    Parameters
    ----------
    ke_g_per_mm : array_like
        The weak springs, g/mm (at least three, not all equal).
    alpha_per_s : array_like
        alpha under each, 1/s.
    alpha_isometric_per_s : float
        The isometric alpha, 1/s (Eq. 11).

    Returns
    -------
    PaperLineResult

    Raises
    ------
    ParameterError
        From :func:`rig.analysis.fitting.fit_line` (fewer than three points,
        constant ke, non-finite values).

    Examples
    --------
    Points on the exact line of B = 4 g*s/mm, kp = 80 g/mm (Eq. 10) and an
    isometric alpha of (80 + 240)/4 = 80 1/s (Eq. 11) give the muscle back:

    >>> r = paper_line_method([10.0, 20.0, 30.0], [22.5, 25.0, 27.5], 80.0)
    >>> round(r.B, 9), round(r.kp, 9), round(r.ki, 9), round(r.k, 9)
    (4.0, 80.0, 240.0, 60.0)
    """
    line = fit_line(ke_g_per_mm, alpha_per_s)
    B = 1.0 / line.slope
    kp = line.intercept / line.slope
    ki = float(alpha_isometric_per_s) * B - kp
    return PaperLineResult(line=line, B=B, kp=kp, ki=ki, k=kp * ki / (kp + ki))


def eq9_alpha(B: float, kp: float, ki: float, ke) -> np.ndarray:
    """Eq. (9), ``alpha = (kp + ki ke/(ki + ke))/B``; ``ke = inf`` gives Eq. (11).

    Parameters
    ----------
    B : float
        Viscosity, g*s/mm.
    kp, ki : float
        Parallel and series stiffness, g/mm.
    ke : array_like
        External springs, g/mm (``inf``: isometric).

    Returns
    -------
    numpy.ndarray
        alpha, 1/s.

    Examples
    --------
    >>> eq9_alpha(4.0, 80.0, 240.0, [240.0, float("inf")])
    array([50., 80.])
    """
    ke = np.asarray(ke, dtype=float)
    iso = np.isinf(ke)
    return np.where(iso, (kp + ki) / B, (kp + ki * ke / (ki + np.where(iso, 1.0, ke))) / B)


def fit_eq9(ke, alpha, guess) -> dict:
    """Least-squares fit of the exact Eq. (9) to (ke, alpha), isometric as ke = inf.

    Relative residuals (alpha errors are relative); parameters fitted in log
    so they stay positive.

    Parameters
    ----------
    ke : array_like
        External springs, g/mm (``inf``: isometric).
    alpha : array_like
        alpha under each, 1/s.
    guess : tuple of float
        Start ``(B, kp, ki)``, g*s/mm and g/mm.

    Returns
    -------
    dict
        ``B`` (g*s/mm), ``kp``, ``ki``, ``k`` (g/mm), standard errors
        ``B_se``, ``kp_se``, ``ki_se`` from the Jacobian, and
        ``rms_rel_residual``.

    Examples
    --------
    >>> ke = [10.0, 30.0, 100.0, 300.0, float("inf")]
    >>> ex = fit_eq9(ke, eq9_alpha(4.0, 80.0, 240.0, ke), (5.0, 50.0, 200.0))
    >>> round(ex["B"], 6), round(ex["kp"], 6), round(ex["ki"], 6)
    (4.0, 80.0, 240.0)
    """
    ke = np.asarray(ke, dtype=float)
    alpha = np.asarray(alpha, dtype=float)

    def resid(q):
        B, kp, ki = np.exp(q)
        return eq9_alpha(B, kp, ki, ke) / alpha - 1.0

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

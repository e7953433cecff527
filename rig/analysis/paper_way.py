"""The paper's straight-line method (Figs. 2-3) and the exact Eq. (9) fit beside it.

Bawa, Mannard & Stein (1976) estimate the muscle from the visco-elastic rate
alpha measured under a sweep of external springs ke:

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

import numpy as np
import scipy.optimize

from rig.analysis.fitting import LineFit, fit_line

__all__ = ["PaperLineResult", "eq9_alpha", "fit_eq9", "paper_line_method"]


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

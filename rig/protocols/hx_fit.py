"""Fit ki, kp, B to a measured dynamic stiffness Hx(i w) (the lever's impedance protocol).

Model (Eq. 1 with x imposed, rig.theory.lever)::

    Hx(s) = ki (B s + kp)/(B s + kp + ki),  s = 2 pi i f

Start (Levy's linearisation): H (s + alpha) = ki s + c with alpha = (kp + ki)/B
and c = ki kp/B is linear in (alpha, ki, c); complex least squares gives them,
then B = ki/(alpha - c/ki), kp = c B/ki.

Fit: weighted nonlinear least squares (scipy.optimize.least_squares) on the
real and imaginary parts of H - Hx(p), in log p (positive parameters), each
bin weighted by 1/sigma_k with

    sigma_k^2 = sd_k^2 + (e_step |H_k|)^2,

sd_k = |H_k| eps_k the estimator's random error per component (Bendat &
Piersol's eps = sqrt((1 - coh)/(2 n_d coh)), rig.analysis.spectra) and
e_step = alpha_iso dt/2 (:func:`step_error_bound`), the lever engine's bound on
its force error relative to the peak (docs/lever.md), as a systematic floor: a
noise-free record (coherence 1) then has intervals of the step's size, not zero.
Covariance (J^T J)^-1 in log p, scaled by the reduced chi^2 when it exceeds 1
(the residuals larger than sigma say). 95 % intervals exp(log p +- h) with
h = sqrt((1.96 sd)^2 + e_step^2): the random part and the step's systematic
part (a bias shared by all bins, which the per-bin floor alone would average
away). A parameter the data do not determine (its Jacobian column vanishes:
e.g. kp when the low band is swamped by a Poisson train's force) gets (0, inf).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError
from rig.model.params import Muscle
from rig.theory.closed_form import alpha_isometric

__all__ = ["HxFit", "fit_hx", "hx_model", "step_error_bound", "levy_start"]

#: Two-sided 95 % point of the standard normal distribution.
Z95 = 1.959963984540054
#: A parameter whose Jacobian column is below this fraction of the largest is undetermined
#: (its interval is (0, inf)).
UNDETERMINED = 1e-6


def step_error_bound(muscle: Muscle, dt: float) -> float:
    """alpha_iso dt/2, the lever's force error relative to its peak at step dt (docs/lever.md)."""
    return 0.5 * alpha_isometric(muscle) * dt


def hx_model(f_hz, ki: float, kp: float, B: float) -> np.ndarray:
    """ki (B s + kp)/(B s + kp + ki) at s = 2 pi i f, N/m (f in Hz, ki, kp N/m, B N s/m)."""
    s = 2j * math.pi * np.asarray(f_hz, dtype=float)
    return ki * (B * s + kp) / (B * s + kp + ki)


@dataclass(frozen=True)
class HxFit:
    """Fitted ki, kp (N/m), B (N s/m) with 95 % intervals ``(low, high)``."""

    ki: float
    kp: float
    B: float
    intervals: dict
    chi2_reduced: float
    step_floor: float

    def evaluate(self, f_hz) -> np.ndarray:
        """The fitted Hx at f (Hz), N/m."""
        return hx_model(f_hz, self.ki, self.kp, self.B)

    def covers(self, muscle: Muscle) -> dict:
        """Whether each 95 % interval holds the muscle's own value."""
        return {k: bool(self.intervals[k][0] <= getattr(muscle, k) <= self.intervals[k][1])
                for k in ("ki", "kp", "B")}

    def to_dict(self) -> dict:
        """JSON-ready (N/m = mN/mm, N s/m = mN s/mm)."""
        unit = {"ki": "ki_mN_per_mm", "kp": "kp_mN_per_mm", "B": "B_mN_s_per_mm"}
        out = {unit[k]: {"value": getattr(self, k), "ci95": list(self.intervals[k])}
               for k in unit}
        return out | {"chi2_reduced": self.chi2_reduced, "step_error_floor": self.step_floor,
                      "method": "weighted least squares on the complex H (log parameters), "
                                "sigma^2 = estimator variance + (step floor |H|)^2, covariance "
                                "scaled by max(1, reduced chi^2)"}


def levy_start(f_hz, H) -> tuple[float, float, float]:
    """(ki, kp, B) from Levy's linear least squares (module docstring)."""
    s = 2j * math.pi * np.asarray(f_hz, dtype=float)
    H = np.asarray(H, dtype=complex)
    M = np.column_stack([-H, s, np.ones_like(s)])
    rhs = H * s
    A = np.vstack([M.real, M.imag])
    b = np.concatenate([rhs.real, rhs.imag])
    alpha, ki, c = np.linalg.lstsq(A, b, rcond=None)[0]
    B = ki / (alpha - c / ki)
    return float(ki), float(c * B / ki), float(B)


def fit_hx(f_hz, H, sd, step_floor: float) -> HxFit:
    """Fit (ki, kp, B) to H(f) (N/m) with per-bin random error ``sd`` (N/m); see the module."""
    from scipy import optimize

    f = np.asarray(f_hz, dtype=float)
    H = np.asarray(H, dtype=complex)
    sigma = np.sqrt(np.asarray(sd, dtype=float) ** 2 + (step_floor * np.abs(H)) ** 2)
    if f.size < 2 or not np.all(np.isfinite(H)) or not np.all(sigma > 0):
        raise ParameterError("the impedance fit needs >= 2 frequencies with a finite estimate "
                             "and a positive error", arguments=("band_hz",))
    p0 = np.array(levy_start(f, H))
    if not np.all(np.isfinite(p0)) or np.any(p0 <= 0):
        p0 = np.array([np.abs(H[-1]), 0.5 * np.abs(H[0]), np.abs(H[-1]) / (2 * math.pi * f[0])])

    def resid(q):
        r = (H - hx_model(f, *np.exp(q))) / sigma
        return np.concatenate([r.real, r.imag])

    sol = optimize.least_squares(resid, np.log(p0), method="lm", xtol=1e-14, ftol=1e-14)
    q = sol.x
    dof = 2 * f.size - 3
    chi2 = float(np.sum(sol.fun ** 2) / dof) if dof > 0 else math.nan
    J = sol.jac
    cov = np.linalg.pinv(J.T @ J) * (max(1.0, chi2) if math.isfinite(chi2) else 1.0)
    sdq = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    half = np.sqrt((Z95 * sdq) ** 2 + step_floor ** 2)  # random and systematic (the step's)
    col = np.linalg.norm(J, axis=0)
    lost = col <= UNDETERMINED * np.max(col)            # the data do not hold this parameter
    p = np.exp(q)
    with np.errstate(over="ignore", under="ignore"):   # an interval beyond e**709 is [0, inf)
        iv = {k: ((0.0, math.inf) if lost[i] else
                  (float(np.exp(q[i] - half[i])), float(np.exp(q[i] + half[i]))))
              for i, k in enumerate(("ki", "kp", "B"))}
    return HxFit(ki=float(p[0]), kp=float(p[1]), B=float(p[2]), intervals=iv, chi2_reduced=chi2,
                 step_floor=float(step_floor))

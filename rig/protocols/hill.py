"""Hill's force-velocity hyperbola, fitted to an isotonic curve only where it is meaningful.

Model (Hill 1938), with u = -v the shortening speed (m/s) and F the clamp (N)::

    (F + a)(u + b) = (F0 + a) b,     u = b (F0 - F)/(F + a)

F0 the isometric force at the release (fixed: measured, not fitted), a (N) and
b (m/s) fitted by least squares (scipy.optimize.curve_fit); 95 % intervals
estimate +- t(0.975, n - 2) * standard error from the residual scale. The
model's own law is not Hill's hyperbola: the residuals say how well the shape
fits, not a measurement noise.

When there is no fit (the reason is returned instead):

* the linear muscle (no ``fv_vmax``): its velocity after the recoil is affine
  in the clamp, B x1' + kp x1 = F_c - C a (the dashpot's line), so the
  curve is a straight line and a hyperbola would only fit it with a -> inf;
* a curve that is a line to within :data:`LINE_TOLERANCE` of its range of
  speeds, whatever the variants;
* fewer than :data:`MIN_FORCES` forces (two parameters and one degree of freedom);
* a fit that does not converge to a > 0, b > 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Hill", "fit_hill", "MIN_FORCES", "LINE_TOLERANCE"]

#: Fewest forces a fit takes (a, b and one degree of freedom for the intervals).
MIN_FORCES = 3
#: A line through the rows within this fraction of their speed range: no curvature to fit.
LINE_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Hill:
    """A fitted hyperbola: a (N), b (m/s), F0 (N, fixed), 95 % intervals as ``(low, high)``."""

    a_N: float
    b_m_per_s: float
    F0_N: float
    intervals: dict
    rms_residual_m_per_s: float

    @property
    def vmax_m_per_s(self) -> float:
        """The unloaded shortening speed b F0/a, m/s."""
        return self.b_m_per_s * self.F0_N / self.a_N

    def speed(self, force_N) -> np.ndarray:
        """u = b (F0 - F)/(F + a) at the forces, m/s (shortening > 0)."""
        return _model(np.asarray(force_N, dtype=float), self.a_N, self.b_m_per_s, self.F0_N)

    def to_dict(self) -> dict:
        """JSON-ready in mN and mm/s."""
        return {"a_mN": {"value": 1e3 * self.a_N, "ci95": [1e3 * v for v in self.intervals["a"]]},
                "b_mm_per_s": {"value": 1e3 * self.b_m_per_s,
                               "ci95": [1e3 * v for v in self.intervals["b"]]},
                "F0_mN": 1e3 * self.F0_N, "vmax_mm_per_s": 1e3 * self.vmax_m_per_s,
                "rms_residual_mm_per_s": 1e3 * self.rms_residual_m_per_s,
                "model": "(F + a)(u + b) = (F0 + a) b, u = -velocity the shortening speed, "
                         "F0 the force at the release (fixed)"}


def _model(F, a, b, F0):
    return b * (F0 - F) / (F + a)


def fit_hill(force_N, velocity_m_per_s, F0_N: float, nonlinearity) -> tuple[Hill | None, str | None]:
    """Fit the hyperbola to (F, v) rows (v < 0 shortening); (fit, None) or (None, reason)."""
    from scipy import optimize, stats

    F = np.asarray(force_N, dtype=float)
    u = -np.asarray(velocity_m_per_s, dtype=float)
    if math.isinf(nonlinearity.fv_vmax):
        return None, ("the linear dashpot: the velocity after the recoil is affine in the "
                      "clamp (B x1' + kp x1 = F_c - C a), a straight line, so no hyperbola; "
                      "fv_vmax gives the curve a bend")
    if F.size < MIN_FORCES:
        return None, f"{F.size} forces; the hyperbola (a, b, with intervals) needs >= {MIN_FORCES}"
    line = np.polyval(np.polyfit(F, u, 1), F)
    span = float(np.ptp(u))
    if span == 0.0 or float(np.max(np.abs(u - line))) <= LINE_TOLERANCE * span:
        return None, (f"the curve is a straight line within {LINE_TOLERANCE:g} of its speed "
                      "range: no curvature for a hyperbola")
    b0 = max(float(np.max(u)), 1e-6) * 0.25
    try:
        p, cov = optimize.curve_fit(lambda f, a, b: _model(f, a, b, F0_N), F, u,
                                    p0=(0.25 * F0_N, b0), bounds=((1e-12, 1e-12), np.inf),
                                    maxfev=20000)
    except (RuntimeError, ValueError, optimize.OptimizeWarning) as exc:
        return None, f"the hyperbola's least squares did not converge ({exc})"
    a, b = (float(v) for v in p)
    if not (np.all(np.isfinite(cov)) and a > 0 and b > 0):
        return None, "the hyperbola's fit is not determined (a or b unbounded)"
    resid = u - _model(F, a, b, F0_N)
    t = float(stats.t.ppf(0.975, F.size - 2))
    se = np.sqrt(np.diag(cov))
    return Hill(a_N=a, b_m_per_s=b, F0_N=float(F0_N),
                intervals={"a": (a - t * se[0], a + t * se[0]), "b": (b - t * se[1], b + t * se[1])},
                rms_residual_m_per_s=float(np.sqrt(np.mean(resid**2)))), None

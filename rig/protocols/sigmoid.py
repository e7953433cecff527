"""The force-frequency sigmoid, fitted only where the curve saturates.

Model (a Hill curve in the stimulus rate f, Hz)::

    F(f) = Fmin + (Fmax - Fmin) f^h / (f^h + f50^h)

with Fmin, Fmax in N, f50 (the rate of half the rise) in Hz and h (the slope)
dimensionless. Fitted by least squares (scipy.optimize.curve_fit); each
parameter's 95 % interval is estimate +- t(0.975, n - 4) * its standard
error from the residual scale. On a noise-free model curve the residuals are
the sigmoid's own misfit of the model's shape, so the intervals say how well
the shape fits, not a measurement noise.

Saturation (the rule that decides whether a fit is meaningful): the curve
saturates when the slope over its last two rates is below
:data:`SATURATION_RATIO` of its mean slope from the first rate to the last.
The linear muscle's plateau is rate * G0 (the isometric twitch's integral,
Hu(0) = ki C/(beta (ki + kp))): a straight line, slope ratio 1, growing
without bound; its fit is refused with that reason. At least
:data:`MIN_RATES` rates are needed (four parameters and one degree of freedom).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SATURATION_RATIO", "MIN_RATES", "Sigmoid", "saturation_reason", "fit_sigmoid"]

#: The last slope must be below this fraction of the mean slope for the curve to saturate.
SATURATION_RATIO = 0.2
#: Fewest rates a fit takes (4 parameters + 1 degree of freedom for the intervals).
MIN_RATES = 5


@dataclass(frozen=True)
class Sigmoid:
    """A fitted sigmoid (N, Hz) with 95 % intervals as ``(low, high)``."""

    Fmin_N: float
    Fmax_N: float
    f50_hz: float
    slope: float
    intervals: dict
    rms_residual_N: float

    def evaluate(self, rate_hz) -> np.ndarray:
        """F at the rates, N."""
        return _model(np.asarray(rate_hz, dtype=float), self.Fmin_N, self.Fmax_N, self.f50_hz,
                      self.slope)

    def to_dict(self) -> dict:
        """JSON-ready, forces in mN: each parameter with its 95 % interval."""
        scale = {"Fmin": 1e3, "Fmax": 1e3, "f50": 1.0, "slope": 1.0}
        name = {"Fmin": "Fmin_mN", "Fmax": "Fmax_mN", "f50": "f50_hz", "slope": "slope"}
        value = {"Fmin": self.Fmin_N, "Fmax": self.Fmax_N, "f50": self.f50_hz,
                 "slope": self.slope}
        return {name[k]: {"value": value[k] * scale[k],
                          "ci95": [self.intervals[k][0] * scale[k],
                                   self.intervals[k][1] * scale[k]]}
                for k in name} | {"rms_residual_mN": 1e3 * self.rms_residual_N,
                                  "model": "F = Fmin + (Fmax - Fmin) f^slope / (f^slope + "
                                           "f50^slope)"}


def _model(f, Fmin, Fmax, f50, h):
    return Fmin + (Fmax - Fmin) / (1.0 + (f50 / f) ** h)


def saturation_reason(rates_hz, force_N) -> str | None:
    """Why no sigmoid can be fitted to this curve (None when it saturates)."""
    r = np.asarray(rates_hz, dtype=float)
    F = np.asarray(force_N, dtype=float)
    if r.size < MIN_RATES:
        return (f"{r.size} rates; a sigmoid (4 parameters, with intervals) needs at least "
                f"{MIN_RATES}")
    mean = (F[-1] - F[0]) / (r[-1] - r[0])
    last = (F[-1] - F[-2]) / (r[-1] - r[-2])
    if not mean > 0:
        return "the force does not rise from the lowest rate to the highest"
    ratio = last / mean
    if ratio >= SATURATION_RATIO:
        return (f"the curve does not saturate: its slope over the last two rates is "
                f"{ratio:.3g} of its mean slope (saturation needs < {SATURATION_RATIO:g}); the "
                "linear model's plateau grows without bound (plateau = rate * G0, the "
                "isometric twitch's integral)")
    return None


def fit_sigmoid(rates_hz, force_N) -> tuple[Sigmoid | None, str | None]:
    """The sigmoid of a saturating curve, or (None, the reason)."""
    from scipy.optimize import curve_fit
    from scipy.stats import t as student_t
    reason = saturation_reason(rates_hz, force_N)
    if reason is not None:
        return None, reason
    r = np.asarray(rates_hz, dtype=float)
    F = np.asarray(force_N, dtype=float)
    half = 0.5 * (F[0] + F[-1])
    f50_0 = float(np.interp(half, F, r)) if np.all(np.diff(F) > 0) else float(np.median(r))
    p0 = [float(F[0]), float(F[-1]), f50_0, 2.0]
    try:
        p, cov = curve_fit(_model, r, F, p0=p0, maxfev=20000,
                           bounds=([-np.inf, -np.inf, 1e-9 * r[0], 1e-3],
                                   [np.inf, np.inf, 1e3 * r[-1], 1e3]))
    except (RuntimeError, ValueError) as exc:
        return None, f"the sigmoid fit did not converge ({exc})"
    resid = F - _model(r, *p)
    dof = r.size - 4
    se = np.sqrt(np.clip(np.diag(cov), 0.0, np.inf))
    if not np.all(np.isfinite(se)):
        return None, "the sigmoid's parameters are not determined by these rates"
    if not (r[0] <= p[2] <= r[-1]):
        # the half-way rate outside the rates tested: the data hold one flank of the
        # sigmoid at most, and its four parameters trade against each other (act-max 1.5
        # at 10-200 Hz gave f50 0.03 Hz and Fmin -4e6 mN)
        return None, (f"the fitted half-way rate f50 = {p[2]:.3g} Hz lies outside the rates "
                      f"tested ({r[0]:g}-{r[-1]:g} Hz): these rates do not hold the sigmoid's "
                      "rise; test lower rates")
    q = float(student_t.ppf(0.975, dof))
    keys = ("Fmin", "Fmax", "f50", "slope")
    ci = {k: (float(v - q * s), float(v + q * s)) for k, v, s in zip(keys, p, se)}
    return Sigmoid(float(p[0]), float(p[1]), float(p[2]), float(p[3]), ci,
                   float(math.sqrt(np.mean(resid**2)))), None

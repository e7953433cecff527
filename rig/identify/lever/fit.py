"""The time method on lever recordings: least squares in log space, intervals from the Jacobian.

Model (rig.identify.lever.model): F_i = Hx X_i + Hu U_i + F0_i for each
recording i, sharing the muscle, one offset F0_i each. The fitted vector is
theta = (log p_1, ..., log p_m, d_j/DELAY_UNIT_S, ..., F0_1/w_1, ...): p the
regime's parameters (:data:`REGIMES`), d_j the delays fitted (one per
recording whose delay is free, linear: it may come out below 0, so that a
recording without a delay gives an interval about 0), by scipy.optimize.least_squares (``method="lm"``) on the
residuals (F_model - F)/sigma_i, sigma_i each recording's noise level by
:func:`noise_sd` (second differences).

Intervals: cov = s^2 (J^T J)^-1 at the optimum, s^2 = RSS/(N - p) (the
residual's own level, so that a wrong sigma_i scale cancels); 95 % intervals
exp(log p +- 1.96 sd), so never below 0 (a delay's: d +- 1.96 sd), and never narrower than the fit's own
precision (:data:`PRECISION`, 1e-9 relative: round-off, on a noise-free rig
recording). They are honest where the noise is
white and the model is right: the Monte Carlo of scripts/lever_identify_coverage.py
measures it. Where the noise is not white the Jacobian's intervals are too
narrow (red noise) or too wide (blue); the lack-of-fit test (:func:`lack_of_fit`)
sees red noise as a misfit (the difference estimate of sigma is low there) and
refuses the answer, as the adequacy rule does, instead of giving narrow
intervals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.stats

from rig.model.params import Muscle
from rig.identify.lever.model import force_isometric, predict
from rig.identify.methods.eq8_fit import DELAY_UNIT_S

__all__ = ["LeverFit", "REGIMES", "fit_lever", "lack_of_fit", "noise_sd"]

#: What each regime fits (all positive, fitted as logs).
REGIMES = {"five": ("ki", "kp", "B", "C", "beta"), "passive": ("ki", "kp", "B"),
           "isometric": ("G", "r1", "r2")}
#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054
#: Lack of fit is declared below this p (the adequacy rule's threshold, rig.identify.adequacy).
LACK_OF_FIT_P = 1e-3
#: The smallest relative half-width an interval is given: the fit's own precision. The
#: stepped model reproduces MuJoCo's lever force to 2e-13 relative, least_squares stops at
#: xtol 1e-12, and the Jacobian's conditioning multiplies both by up to ~1e3 (a noise-free
#: rig recording's kp came back 8e-14 off with a Jacobian half-width of 3e-14).
PRECISION = 1e-9
#: A Jacobian column below this fraction of the largest is no information (its parameter
#: has no interval): round-off of the largest is 1e-16, a parameter run to its bound in log
#: space (kp 8.6e-9 g/mm on workloopR's workloop.ddf, allow_misfit) gave 1e-13.
NULL_COLUMN = 1e-8
#: log of the largest float: an interval factor beyond it is (0, inf), none.
_LOG_MAX = math.log(np.finfo(float).max)
#: Stand-ins for C and beta in a passive fit (no stimuli: they do not enter the force).
_PASSIVE_C, _PASSIVE_BETA = 1.0, 1.0


def noise_sd(force: np.ndarray) -> float:
    """The force's white-noise level from its second differences, N: sqrt(mean(d^2)/6).

    d_k = F_{k+1} - 2 F_k + F_{k-1} has variance 6 sigma^2 for white noise; a
    smooth signal adds (w h)^4 of its own (w its frequency, h the interval),
    which makes the estimate high (conservative) on a coarsely sampled fast
    signal. Floored at 1e-12 of the force's range (a noise-free record).
    """
    d = np.diff(np.asarray(force, dtype=float), 2)
    s = math.sqrt(float(np.mean(d * d)) / 6.0)
    return max(s, 1e-12 * float(np.ptp(force)) + 1e-300)


def lack_of_fit(residual: np.ndarray, sigma: float) -> dict:
    """The residual's variance against the second-difference noise estimate (white noise).

    R = mean(r^2)/sigma_d^2 is 1 for a right model on white noise; for Gaussian
    noise its variance is 17/(9 n) (mean(e^2) has 2/n, mean(d^2)/6 35/(9 n),
    their covariance 2/n; d the second difference), so z = (R - 1)/sqrt(17/(9n))
    and p = P(Z > z): one-sided, a misfit makes the residual larger. p below
    :data:`LACK_OF_FIT_P` is a misfit.
    """
    r = np.asarray(residual, dtype=float)
    n = r.size
    ratio = float(np.mean(r * r)) / sigma**2
    z = (ratio - 1.0) / math.sqrt(17.0 / (9.0 * n))
    p = float(scipy.stats.norm.sf(z))
    lag1 = float(np.dot(r[1:], r[:-1]) / max(float(np.dot(r, r)), 1e-300))
    return {"variance_ratio": ratio, "z": z, "p": p, "residual_lag1_correlation": lag1,
            "rejected": bool(p < LACK_OF_FIT_P)}


def _muscle(regime: str, v: dict) -> Muscle:
    if regime == "passive":
        return Muscle(ki=v["ki"], kp=v["kp"], B=v["B"], C=_PASSIVE_C, beta=_PASSIVE_BETA)
    return Muscle(ki=v["ki"], kp=v["kp"], B=v["B"], C=v["C"], beta=v["beta"])


def _model(regime: str, v: dict, data, delay_s: float) -> np.ndarray:
    if regime == "isometric":
        return force_isometric(v["G"], v["r1"], v["r2"], data, delay_s)
    return predict(_muscle(regime, v), data, delay_s=delay_s)


@dataclass(frozen=True, eq=False)
class LeverFit:
    """The fit's answer (SI).

    ``values`` name -> value; ``log_cov`` the covariance of the logs (in
    :data:`REGIMES` order); ``offsets_N`` one F0 per recording; ``fitted_N`` the
    model's force per recording; ``residual_sd_N`` and ``noise_sd_N`` per
    recording; ``lack_of_fit`` per recording (:func:`lack_of_fit`);
    ``success`` and ``message`` least_squares'; ``cost`` the weighted sum of squares;
    ``delays_s`` one per recording (s) and ``delay_ci95_s`` its 95 % interval
    (None where it was held).
    """

    regime: str
    values: dict
    log_cov: np.ndarray
    offsets_N: tuple
    fitted_N: tuple
    residual_sd_N: tuple
    noise_sd_N: tuple
    lack_of_fit: tuple
    success: bool
    message: str
    n_samples: int
    n_parameters: int
    cost: float = float("inf")
    delays_s: tuple = ()
    delay_ci95_s: tuple = ()

    def interval(self, name: str) -> tuple | None:
        """The 95 % interval of one parameter, exp(log value +- 1.96 sd); None if undetermined."""
        sd = self.log_sd(name)
        if not math.isfinite(sd) or Z95 * sd > _LOG_MAX:       # exp would overflow: (0, inf)
            return None
        v = self.values[name]
        return (v * math.exp(-Z95 * sd), v * math.exp(Z95 * sd))

    def log_sd(self, name: str) -> float:
        """The sd of log(value), at least :data:`PRECISION`/1.96 (the fit's own precision).

        inf where the recordings do not determine it (:func:`_covariance`).
        """
        i = REGIMES[self.regime].index(name)
        var = float(self.log_cov[i, i])
        if not math.isfinite(var):
            return math.inf
        return max(math.sqrt(max(var, 0.0)), PRECISION / Z95)


def _covariance(J: np.ndarray, s2: float) -> np.ndarray:
    """s^2 (J^T J)^-1, by the inverse of its correlation form; inf where not determined.

    A column of J below :data:`NULL_COLUMN` of the largest (a parameter run to
    its bound, kp -> 0 in log space) has no interval: its rows and columns are
    inf, as is everything where J^T J is singular (a pseudo-inverse would give
    such a direction a variance of 0, an interval of zero width).
    """
    jtj = J.T @ J
    d = np.sqrt(np.maximum(np.diag(jtj), 0.0))
    p = d.size
    cov = np.full((p, p), np.inf)
    ok = d > NULL_COLUMN * (d.max() if p else 0.0)
    if not ok.any():
        return cov
    scale = np.outer(d[ok], d[ok])
    try:
        inv = np.linalg.inv(jtj[np.ix_(ok, ok)] / scale)
    except np.linalg.LinAlgError:
        return cov
    if np.all(np.isfinite(inv)):
        cov[np.ix_(ok, ok)] = s2 * inv / scale
    return cov


def fit_lever(datas, regime: str, start: dict, delays=None) -> LeverFit:
    """Fit ``regime``'s parameters to the recordings from ``start`` (module docstring).

    ``delays``: per recording, the delay held (s) or None (fitted from
    ``start["delays"]``); all held at 0 when not given.
    """
    names = REGIMES[regime]
    delays = [0.0] * len(datas) if delays is None else list(delays)
    free = [i for i, d in enumerate(delays) if d is None]
    d0 = start.get("delays") or [0.0] * len(datas)
    sig = np.array([noise_sd(d.force_N) for d in datas])
    m, nf = len(names), len(free)
    theta0 = np.concatenate([np.log([start[n] for n in names]),
                             np.asarray([d0[i] for i in free], dtype=float) / DELAY_UNIT_S,
                             np.asarray(start["offsets"], dtype=float) / sig])

    def unpack(theta):
        v = dict(zip(names, np.exp(theta[:m])))
        dv = list(delays)
        for j, i in enumerate(free):
            dv[i] = float(theta[m + j]) * DELAY_UNIT_S
        return v, dv, theta[m + nf:] * sig

    def residuals(theta):
        v, dv, off = unpack(theta)
        try:
            parts = [(_model(regime, v, d, dv[i]) + off[i] - d.force_N) / sig[i]
                     for i, d in enumerate(datas)]
        except (ValueError, ArithmeticError):
            return np.full(sum(d.n for d in datas), 1e10)
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, 1e10)

    with np.errstate(all="ignore"):
        sol = scipy.optimize.least_squares(residuals, theta0, method="lm", x_scale="jac",
                                           xtol=1e-12, ftol=1e-12, gtol=1e-12,
                                           max_nfev=400 * (theta0.size + 1))
    v, dv, off = unpack(sol.x)
    J = sol.jac
    N, p = J.shape
    r = sol.fun
    s2 = float(r @ r) / max(N - p, 1)
    cov = _covariance(J, s2)
    fitted, rsd, lof = [], [], []
    start_i = 0
    for i, d in enumerate(datas):
        ri = r[start_i:start_i + d.n] * sig[i]
        start_i += d.n
        fitted.append(d.force_N + ri)
        rsd.append(float(np.std(ri)))
        lof.append(lack_of_fit(ri, float(sig[i])))
    dci = [None] * len(datas)
    for j, i in enumerate(free):
        var = float(cov[m + j, m + j])
        sd = math.sqrt(max(var, 0.0)) * DELAY_UNIT_S if math.isfinite(var) else math.inf
        sd = max(sd, PRECISION * DELAY_UNIT_S / Z95)        # the fit's own precision
        dci[i] = (dv[i] - Z95 * sd, dv[i] + Z95 * sd) if math.isfinite(sd) else None
    if regime == "isometric" and v["r1"] > v["r2"]:        # unordered: report ascending
        v = {"G": v["G"], "r1": v["r2"], "r2": v["r1"]}
        perm = [0, 2, 1]
        cov = cov[np.ix_(perm + list(range(3, p)), perm + list(range(3, p)))]
    return LeverFit(regime=regime, values={k: float(x) for k, x in v.items()},
                    log_cov=cov[:m, :m],
                    offsets_N=tuple(float(o) for o in off), fitted_N=tuple(fitted),
                    residual_sd_N=tuple(rsd), noise_sd_N=tuple(float(s) for s in sig),
                    lack_of_fit=tuple(lof), success=bool(sol.success),
                    message=str(sol.message), n_samples=int(N), n_parameters=int(p),
                    cost=float(r @ r), delays_s=tuple(float(x) for x in dv),
                    delay_ci95_s=tuple(dci))

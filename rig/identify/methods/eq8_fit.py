"""Per-recording fit of Eq. (8): G0 and the two rates, with a delay and the sign.

Eq. (8), ``G(s) = G0 alpha beta / ((s + alpha)(s + beta))``, is symmetric in
its two rates, and at ``alpha = beta`` the rates are a double root whose
individual values have an unbounded standard error to first order (the
model depends on their difference only through its square). The fit is
therefore done in the denominator's coefficients, ``q = alpha + beta`` and
``p = alpha beta`` (log-parametrised: both stay positive, and both are
smooth, well-conditioned functions of the data at the double root), with
``G0`` and the delay; the rates are the roots of ``s**2 + q s + p``,
ascending (:data:`rig.analysis.eq8.RATE_ORDER`; the JSON lists them fastest
first). Their 95 % intervals come from a seeded parametric bootstrap of the
fitted ``(log G0, log q, log p)`` (the Gaussian of the fit's covariance,
:data:`N_DRAWS` draws), which stays honest where the root map is not smooth
(near-equal rates); a complex pair of fitted roots (``q**2 < 4 p``) is
reported as the repeated rate ``q/2``.

The fit is the exact sampled model (:mod:`rig.theory.sampled`) against the
recording's DFT with the transient projected out (:mod:`rig.identify.methods.residual`),
started from a linear Sanathanan-Koerner fit to the local-polynomial
estimate over a grid of delays. A negative low-frequency gain (a transducer
wired with the opposite sign) is detected there and the force is inverted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

from rig.analysis.eq8 import rates_from_qp, sanathanan_koerner
from rig.identify.methods.residual import Prepared, projected_residual, solve
from rig.theory.sampled import second_order_state_space
from rig.analysis.response import FrequencyResponse

__all__ = ["RecordingFit", "fit_second_order_exact", "initial_guess"]

#: Draws of the parametric bootstrap for the rates' intervals.
N_DRAWS = 4000
#: Delay grid of the starting guess, s (conduction and transducer delays are ms).
DELAY_GRID_MAX_S = 0.02
#: The delay is fitted in units of this, s (scales its finite-difference step).
DELAY_UNIT_S = 0.01
#: Highest frequency of the starting guess, Hz.
GUESS_F_MAX_HZ = 50.0


@dataclass(frozen=True)
class Interval:
    """A value with its 95 % interval (SI unit of the quantity)."""

    value: float
    ci95: tuple[float, float] | None


@dataclass(frozen=True, eq=False)
class RecordingFit:
    """Result of :func:`fit_second_order_exact`.

    Attributes
    ----------
    G0 : Interval
        Zero-frequency gain, N*s per impulse (Eq. 13; Eq. 14 when isometric).
    rates : tuple of Interval
        The two rates, ascending (slower first), 1/s.
    q, p : float
        ``alpha + beta`` (1/s) and ``alpha * beta`` (1/s**2).
    delay : Interval
        Delay, s (``ci95`` None when it was given).
    complex_roots : bool
        The fitted ``q**2 < 4 p`` (rates reported as ``q/2``).
    cov : numpy.ndarray
        Covariance of ``(log G0, log q, log p)``.
    s2 : float
        Residual variance of the weighted residual (1 when the noise model
        is right; the trace's noise variance, N**2, for the time method).
    dof : int
        Degrees of freedom of ``s2``.
    success : bool
        The optimiser converged to finite values.
    message : str
        The optimiser's message.
    nfev : int
        Model evaluations.
    """

    G0: Interval
    rates: tuple
    q: float
    p: float
    delay: Interval
    complex_roots: bool
    cov: np.ndarray
    s2: float
    dof: int
    success: bool
    message: str
    nfev: int

    def inflated(self, factor: float) -> "RecordingFit":
        """The same fit with its intervals widened ``factor`` times about the value (log
        scale for G0 and the rates, linear for the delay)."""
        if factor <= 1.0:
            return self

        def wide(iv, log=True):
            if iv.ci95 is None:
                return iv
            lo, hi = iv.ci95
            v = iv.value
            if not log:
                return Interval(v, (v - factor * (v - lo), v + factor * (hi - v)))
            if not (lo > 0.0 and math.isfinite(hi) and v > 0.0):
                return Interval(v, (0.0, math.inf))
            return Interval(v, (v * (lo / v) ** factor, v * (hi / v) ** factor))

        return replace(self, G0=wide(self.G0), rates=tuple(wide(r) for r in self.rates),
                       delay=wide(self.delay, log=False), cov=self.cov * factor ** 2)

    def response(self, frequency_hz) -> np.ndarray:
        """The fitted Eq. (8) times the delay, at ``frequency_hz``, N*s per impulse."""
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        return (self.G0.value * self.p / (s * s + self.q * s + self.p)
                * np.exp(-s * self.delay.value))


def _log_interval(v: float, half: float) -> tuple[float, float]:
    """``v exp(+-half)``; beyond a factor e**50 no interval at all: ``(0, inf)``."""
    return (v * math.exp(-half), v * math.exp(half)) if half < 50.0 else (0.0, math.inf)


def _sk(s: np.ndarray, H: np.ndarray, w: np.ndarray, n_iter: int = 4):
    """:func:`rig.analysis.eq8.sanathanan_koerner` and its weighted error; None if it failed."""
    lin = sanathanan_koerner(s, H, w, n_iter)
    if not lin.finite:
        return None
    model = lin.b0 / (s * s + lin.a1 * s + lin.a0)
    return lin.a1, lin.a0, lin.b0, float(np.sum(w * np.abs(H - model) ** 2))


def initial_guess(spectrum: FrequencyResponse, interval_s: float, *, delay_s: float | None = None,
                  f_max_hz: float = GUESS_F_MAX_HZ) -> dict:
    """Starting values ``G0`` (signed), ``q``, ``p`` and delay from the LPM estimate.

    A linear Sanathanan-Koerner fit of ``G0 p / (s**2 + q s + p)`` to
    ``H exp(j omega d)`` (inverse-variance weights) for each delay ``d`` of a
    grid (or the given one); the delay with the smallest weighted error wins.
    The sign of ``G0`` is the transducer's sign.
    """
    m = (spectrum.frequency_hz <= f_max_hz) & np.isfinite(spectrum.H_var) & \
        (spectrum.H_var > 0)
    step = max(1, int(m.sum() // 800))
    f = spectrum.frequency_hz[m][::step]
    H = spectrum.H[m][::step]
    w = 1.0 / spectrum.H_var[m][::step]
    s = 2j * np.pi * f
    grid = [delay_s] if delay_s is not None else \
        np.arange(0.0, DELAY_GRID_MAX_S + 1e-12, max(interval_s / 4.0, 1e-4))
    best = None
    for d in grid:
        out = _sk(s, H * np.exp(s * d), w)
        if out is None:
            continue
        a1, a0, b0, cost = out
        if a1 > 0 and a0 > 0 and (best is None or cost < best[-1]):
            best = (float(d), a1, a0, b0, cost)
    if best is None:                       # fall back: rates at the band's geometric middle
        wm = 2 * np.pi * math.sqrt(max(f.min(), 0.1) * f.max())
        g = float(np.real(H[0]))
        return {"G0": g if g != 0 else 1e-3, "q": 2.5 * wm, "p": wm * wm,
                "delay_s": 0.0 if delay_s is None else delay_s}
    d, a1, a0, b0, _ = best
    return {"G0": b0 / a0, "q": a1, "p": a0, "delay_s": d}


def fit_second_order_exact(pr: Prepared, guess: dict, *, delay_free: bool, seed,
                           max_nfev: int | None = None) -> RecordingFit:
    """Fit the exact sampled Eq. (8) to one prepared recording (see module doc).

    Parameters
    ----------
    pr : Prepared
        The recording's DFT and weights (sign already corrected).
    guess : dict
        ``G0`` (> 0), ``q``, ``p``, ``delay_s`` from :func:`initial_guess`.
    delay_free : bool
        Fit the delay (else hold ``guess["delay_s"]``).
    seed : int or sequence of int
        Seed of the bootstrap (``numpy.random.default_rng``).
    """
    d0 = float(guess["delay_s"])

    def unpack(x):
        G0, q, p = np.exp(x[:3])
        d = x[3] * DELAY_UNIT_S if delay_free else d0
        return G0, q, p, d

    def fun(x):
        G0, q, p, d = unpack(x)
        return projected_residual(pr, second_order_state_space(G0, q, p), d)[0]

    x0 = np.log([abs(guess["G0"]), guess["q"], guess["p"]])
    steps = [1e-6, 1e-6, 1e-6]
    if delay_free:
        x0 = np.append(x0, d0 / DELAY_UNIT_S)
        steps.append(1e-6)
    sol = solve(fun, x0, np.array(steps), max_nfev=max_nfev)
    G0, q, p, d = unpack(sol.x)
    n_lin = 2 + pr.drift_degree       # transient (two states) and drift coefficients
    dof = max(1, pr.n_real - sol.x.size - n_lin)
    s2 = float(sol.fun @ sol.fun) / dof
    try:
        cov = s2 * np.linalg.inv(sol.jac.T @ sol.jac)
        ok_cov = bool(np.all(np.isfinite(np.diag(cov))) and np.all(np.diag(cov) >= 0))
    except np.linalg.LinAlgError:
        cov, ok_cov = np.full((sol.x.size, sol.x.size), np.nan), False
    t = float(stats.t.ppf(0.975, dof))
    finite = all(math.isfinite(v) and v > 0.0 for v in (G0, q, p))
    ok_cov = ok_cov and finite                # exp() of a log beyond 709 is no fit
    slow, fast, cplx = rates_from_qp(q, p) if finite else (math.nan, math.nan, False)
    if ok_cov:
        se_g = math.sqrt(cov[0, 0])
        G0_iv = Interval(G0, _log_interval(G0, t * se_g))
        rng = np.random.default_rng(seed)
        draws = rng.multivariate_normal(sol.x[:3], cov[:3, :3], size=N_DRAWS, method="cholesky"
                                        if np.all(np.linalg.eigvalsh(cov[:3, :3]) > 0) else "svd")
        with np.errstate(over="ignore", invalid="ignore"):    # an unbounded interval: inf
            qd, pd = np.exp(draws[:, 1]), np.exp(draws[:, 2])
            disc = np.clip(qd * qd / 4.0 - pd, 0.0, None)
            fd = qd / 2.0 + np.sqrt(disc)
            sd = pd / fd
        rates = (Interval(slow, tuple(float(v) for v in np.percentile(sd, [2.5, 97.5]))),
                 Interval(fast, tuple(float(v) for v in np.percentile(fd, [2.5, 97.5]))))
        delay_iv = Interval(d, (d - t * math.sqrt(cov[3, 3]) * DELAY_UNIT_S,
                                d + t * math.sqrt(cov[3, 3]) * DELAY_UNIT_S)
                            ) if delay_free else Interval(d, None)
    else:
        G0_iv = Interval(G0, None)
        rates = (Interval(slow, None), Interval(fast, None))
        delay_iv = Interval(d, None)
    return RecordingFit(G0=G0_iv, rates=rates, q=float(q), p=float(p), delay=delay_iv,
                        complex_roots=cplx, cov=cov[:3, :3], s2=s2, dof=int(dof),
                        success=sol.success and ok_cov,
                        message=sol.message if ok_cov else
                        ("the fit's covariance is singular (the data do not determine the model)"
                         if finite else "the fit ran off to a gain or rate that is not finite "
                         "and > 0 (Eq. 8 does not describe the record)"),
                        nfev=sol.nfev)

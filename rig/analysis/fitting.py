"""Fits of the paper's model forms to estimated frequency responses and lines.

* :func:`fit_second_order` fits the elastic-load transfer function, Eq. (8)
  of Bawa, Mannard & Stein (1976),
  ``G(s) = G0 * alpha * beta / ((s + alpha) * (s + beta))``,
  to a complex frequency-response estimate (:mod:`rig.analysis.spectra`),
  from the linear start of :mod:`rig.analysis.eq8` (the form, its start and
  its rate order live there, shared with ``rig identify``).
* :func:`assign_rates_by_constancy` (alpha told from beta across a sweep of
  springs) and :func:`fit_line` (the straight lines of Figs. 2-3) live in
  :mod:`rig.analysis.paper_way`, with the rest of the paper's method; they
  are importable from here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np
from scipy import optimize

from rig.analysis.eq8 import sanathanan_koerner, second_order_response
from rig.analysis.paper_way import LineFit, RateAssignment, assign_rates_by_constancy, fit_line
from rig.errors import ParameterError

__all__ = [
    "LineFit",
    "RateAssignment",
    "SecondOrderFit",
    "assign_rates_by_constancy",
    "coherence_weights",
    "fit_line",
    "fit_second_order",
    "second_order_response",
]


def coherence_weights(coherence, max_coherence: float = 0.9999) -> np.ndarray:
    """Inverse-variance weights ``coh/(1 - coh)`` for a log-residual fit.

    The random error of ``log H1`` has variance proportional to
    ``(1 - coh)/coh`` (Bendat & Piersol, Random Data, 4th ed., Table 9.6), so
    its inverse weights the squared log residual. The coherence is clipped
    to ``max_coherence`` so that a noise-free estimate (coherence 1) does not
    get an infinite weight.

    Parameters
    ----------
    coherence : array_like
        Magnitude-squared coherence, dimensionless, [0, 1].
    max_coherence : float, optional
        Upper clip, (0, 1).

    Returns
    -------
    numpy.ndarray
        Weights, dimensionless, >= 0.
    """
    if not 0.0 < max_coherence < 1.0:
        raise ParameterError(
            f"max_coherence = {max_coherence!r} is out of range; allowed: 0 < max_coherence < 1")
    c = np.clip(np.asarray(coherence, dtype=float), 0.0, max_coherence)
    return c / (1.0 - c)


@dataclass(frozen=True)
class SecondOrderFit:
    """Result of :func:`fit_second_order` (the Eq. 8 form).

    Attributes
    ----------
    alpha_per_s : float
        The rate taken as the visco-elastic constant alpha (Eq. 9), 1/s.
    beta_per_s : float
        The rate taken as the active-state decay beta, 1/s.
    G0 : float
        Zero-frequency gain, Eq. (13); unit of ``H`` (N*s/impulse).
    rates_per_s : tuple of float
        Both fitted rates, ascending, 1/s.
    f_lo_hz, f_hi_hz : float
        The band fitted, Hz.
    rms_log_residual : float
        RMS over the fitted points of ``|log(model/H)|``, i.e.
        ``sqrt(mean(dlog|G|**2 + dphase**2))`` (nepers and radians;
        0.01 is about 1 % in gain and 0.57 degree in phase).
    n_points : int
        Number of frequencies fitted (in the band with weight > 0).
    alpha_se_per_s, beta_se_per_s : float
        Standard errors of alpha and beta, 1/s, from the Jacobian (see
        :func:`fit_second_order`); ``nan`` where it is singular.
    G0_se : float
        Standard error of ``G0``, unit of ``G0``.
    alpha_is : str
        How alpha was chosen from the two rates: ``"larger"`` or
        ``"smaller"``.
    """

    alpha_per_s: float
    beta_per_s: float
    G0: float
    rates_per_s: Tuple[float, float]
    f_lo_hz: float
    f_hi_hz: float
    rms_log_residual: float
    n_points: int
    alpha_se_per_s: float = float("nan")
    beta_se_per_s: float = float("nan")
    G0_se: float = float("nan")
    alpha_is: str = "larger"

    def response(self, frequency_hz) -> np.ndarray:
        """The fitted model at ``frequency_hz`` (Hz), unit of ``G0``."""
        return second_order_response(frequency_hz, self.G0, self.alpha_per_s, self.beta_per_s)

    def to_dict(self) -> dict:
        """JSON-ready dictionary of the fit."""
        return {
            "alpha_per_s": float(self.alpha_per_s),
            "beta_per_s": float(self.beta_per_s),
            "G0": float(self.G0),
            "rates_per_s": [float(r) for r in self.rates_per_s],
            "f_lo_hz": float(self.f_lo_hz),
            "f_hi_hz": float(self.f_hi_hz),
            "rms_log_residual": float(self.rms_log_residual),
            "n_points": int(self.n_points),
            "alpha_se_per_s": float(self.alpha_se_per_s),
            "beta_se_per_s": float(self.beta_se_per_s),
            "G0_se": float(self.G0_se),
            "alpha_is": self.alpha_is,
        }


def _initial_guess(s: np.ndarray, H: np.ndarray, w: np.ndarray,
                   n_iter: int = 5) -> Tuple[float, float, float]:
    """Start ``G0, r1, r2`` (ascending rates) from :func:`rig.analysis.eq8.sanathanan_koerner`.

    A complex pair of roots starts from two distinct rates about the natural
    frequency; a start with a non-positive coefficient falls back to corners
    at the band's geometric middle.
    """
    lin = sanathanan_koerner(s, H, w, n_iter)
    a1, a0, b0 = lin.a1, lin.a0, lin.b0
    disc = a1 * a1 - 4.0 * a0
    if np.isfinite(disc) and a1 > 0.0 and a0 > 0.0:
        if disc > 0.0:
            root = math.sqrt(disc)
            r1, r2 = (a1 - root) / 2.0, (a1 + root) / 2.0
        else:  # complex pair: start from distinct rates about the natural frequency
            wn = math.sqrt(a0)
            r1, r2 = wn * math.exp(-0.1), wn * math.exp(0.1)
        G0 = b0 / a0
        if r1 > 0.0 and r2 > 0.0 and G0 > 0.0:
            return float(G0), float(r1), float(r2)
    # Fallback: corners at the geometric middle of the band, gain from the low end.
    w_mid = float(np.sqrt(np.abs(s).min() * np.abs(s).max()))
    return float(np.abs(H[np.argmin(np.abs(s))])), 0.5 * w_mid, 2.0 * w_mid


def fit_second_order(
    frequency_hz,
    H,
    *,
    weights=None,
    f_lo_hz: float = 0.5,
    f_hi_hz: float = 50.0,
    alpha_is: str = "larger",
) -> SecondOrderFit:
    """Fit ``G(s) = G0*r1*r2/((s + r1)(s + r2))`` (Eq. 8) to a frequency response.

    Minimises the weighted squared complex log residual
    ``log(G(2j*pi*f)) - log(H(f))``, whose real part is the log-gain error
    (nepers) and imaginary part the phase error (radians), over
    ``log r1, log r2, log G0`` with :func:`scipy.optimize.least_squares`
    (Levenberg-Marquardt, analytic Jacobian), from a linear Levy /
    Sanathanan-Koerner initial guess.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies, Hz, 1-D.
    H : array_like of complex
        Frequency-response estimate at ``frequency_hz`` (e.g.
        ``FrequencyResponse.H``, N*s/impulse), same shape.
    weights : array_like, optional
        Non-negative weight per frequency, same shape; multiplies the squared
        residual, so use inverse variances, e.g.
        :func:`coherence_weights` (``coh/(1 - coh)``), or a 0/1 mask. Default:
        equal weights.
    f_lo_hz, f_hi_hz : float, optional
        Band fitted, Hz (``0 < f_lo_hz < f_hi_hz``); the paper's trains
        resolve about 0.5 to 50 Hz.
    alpha_is : {"larger", "smaller"}, optional
        Which fitted rate is reported as alpha. The Eq. (8) form is
        symmetric in the two rates, so the fit alone cannot tell alpha from
        beta. ``"larger"`` (default) suits the paper's muscles, where
        ``alpha >= kp/B ~= 21.5 1/s`` (Eq. 10) exceeds ``beta ~= 13 1/s``.
        Where the two can cross, fit a sweep over springs and use
        :func:`assign_rates_by_constancy`.

    Returns
    -------
    SecondOrderFit

    Raises
    ------
    ParameterError
        For mismatched shapes, a bad band, bad weights, fewer than 3 usable
        points, non-finite or zero ``H``, or an unknown ``alpha_is``.

    Notes
    -----
    Standard errors come from the Jacobian ``J`` of the weighted residuals at
    the optimum: ``cov = s2 * inv(J.T J)`` with
    ``s2 = (sum of squared weighted residuals) / (2 n - 3)`` (each frequency
    gives two real residuals), as :func:`scipy.optimize.curve_fit` does with
    ``absolute_sigma=False``; an error in ``log r`` is mapped to ``r`` by
    multiplying with ``r``. Neighbouring bins of a Hann-windowed estimate are
    correlated, so these errors are somewhat optimistic. When the rates are
    nearly equal the model depends on their difference only to second order
    and its standard error grows without bound: the product and sum of the
    rates stay well determined, the individual rates do not.

    A response with an underdamped (complex) pair of poles has no exact fit
    with real rates; the fit then tends to repeated rates.

    Examples
    --------
    >>> f = np.linspace(0.5, 50.0, 100)
    >>> fit = fit_second_order(f, second_order_response(f, 0.05, 13.0, 35.0))
    >>> round(fit.alpha_per_s, 6), round(fit.beta_per_s, 6), round(fit.G0, 9)
    (35.0, 13.0, 0.05)
    """
    if alpha_is not in ("larger", "smaller"):
        raise ParameterError(
            f"alpha_is = {alpha_is!r} is not allowed; allowed: 'larger' or 'smaller'")
    f = np.asarray(frequency_hz, dtype=float)
    Hc = np.asarray(H, dtype=complex)
    if f.ndim != 1 or Hc.shape != f.shape:
        raise ParameterError(
            f"frequency_hz (shape {f.shape}) and H (shape {Hc.shape}) must be 1-D and of the "
            "same shape")
    lo, hi = float(f_lo_hz), float(f_hi_hz)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise ParameterError(
            f"f_lo_hz = {f_lo_hz!r} Hz, f_hi_hz = {f_hi_hz!r} Hz is not a valid band; allowed: "
            "0 < f_lo_hz < f_hi_hz, finite")
    if weights is None:
        w = np.ones_like(f)
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != f.shape:
            raise ParameterError(
                f"weights has shape {w.shape}, frequency_hz {f.shape}; allowed: the same shape")
        if not np.all(np.isfinite(w)) or np.any(w < 0.0):
            raise ParameterError(
                "weights has negative or non-finite entries; allowed: finite values >= 0 "
                "(clip a coherence of 1 with coherence_weights)")
    use = (f >= lo) & (f <= hi) & (w > 0.0)
    n = int(use.sum())
    if n < 3:
        raise ParameterError(
            f"only {n} frequencies with weight > 0 lie in f_lo_hz = {lo:g} Hz .. f_hi_hz = "
            f"{hi:g} Hz; allowed: at least 3")
    fb, Hb, wb = f[use], Hc[use], w[use]
    if not np.all(np.isfinite(Hb)) or np.any(Hb == 0.0):
        raise ParameterError("H has zero or non-finite values in the band; allowed: finite, "
                             "non-zero")
    s = 2j * np.pi * fb
    sw = np.sqrt(wb)

    G0_0, r1_0, r2_0 = _initial_guess(s, Hb, wb)

    def residual(p):
        lr1, lr2, lg = p
        r1, r2 = math.exp(lr1), math.exp(lr2)
        d = (lg + lr1 + lr2 - np.log(s + r1) - np.log(s + r2)) - np.log(Hb)
        # Principal branch: the phase error lies in (-pi, pi].
        d = d.real + 1j * np.angle(np.exp(1j * d.imag))
        d = d * sw
        return np.concatenate([d.real, d.imag])

    def jac(p):
        r1, r2 = math.exp(p[0]), math.exp(p[1])
        j1 = s / (s + r1) * sw          # d log G / d log r1
        j2 = s / (s + r2) * sw
        j3 = np.ones_like(s) * sw      # d log G / d log G0
        J = np.stack([j1, j2, j3], axis=1)
        return np.concatenate([J.real, J.imag])

    p0 = np.log([r1_0, r2_0, G0_0])
    sol = optimize.least_squares(residual, p0, jac=jac, method="lm",
                                 xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    lr1, lr2, lg = sol.x
    r1, r2, G0 = math.exp(lr1), math.exp(lr2), math.exp(lg)

    # Standard errors (see Notes).
    res = sol.fun
    dof = res.size - 3
    se = np.full(3, np.nan)
    if dof > 0:
        J = jac(sol.x)
        s2 = float(res @ res) / dof
        try:
            cov = s2 * np.linalg.inv(J.T @ J)
            diag = np.diag(cov)
            if np.all(np.isfinite(diag)) and np.all(diag >= 0.0):
                se = np.sqrt(diag)
        except np.linalg.LinAlgError:
            pass
    se_r1, se_r2, se_G0 = r1 * se[0], r2 * se[1], G0 * se[2]

    model = second_order_response(fb, G0, r1, r2)
    dlog = np.log(model / Hb)
    rms = float(np.sqrt(np.mean(dlog.real ** 2 + dlog.imag ** 2)))

    (r_small, se_small), (r_large, se_large) = sorted([(r1, se_r1), (r2, se_r2)])
    if alpha_is == "larger":
        alpha, alpha_se, beta, beta_se = r_large, se_large, r_small, se_small
    else:
        alpha, alpha_se, beta, beta_se = r_small, se_small, r_large, se_large
    return SecondOrderFit(
        alpha_per_s=float(alpha), beta_per_s=float(beta), G0=float(G0),
        rates_per_s=(float(r_small), float(r_large)), f_lo_hz=lo, f_hi_hz=hi,
        rms_log_residual=rms, n_points=n, alpha_se_per_s=float(alpha_se),
        beta_se_per_s=float(beta_se), G0_se=float(se_G0), alpha_is=alpha_is)

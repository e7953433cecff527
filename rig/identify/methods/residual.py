"""The weighted, transient-free residual of one recording, shared by every fit.

Both methods compare the recording's DFT with the exact model's
(:func:`rig.theory.sampled.model_dft`) bin by bin,
``e(k) = s(k) [Y(k) - forced(k) - transient(k) @ xi]``, with the transient
coefficients ``xi`` (real, one per state) eliminated by linear least squares
for every trial of the other parameters (variable projection; Golub &
Pereyra 1973: the Jacobian of the projected residual gives the covariance of
the remaining parameters with ``xi`` marginalised).

* ``"freq"``: the bins of the analysis band, ``s(k) = sqrt(2 / noise(k))``
  with the output noise variance of the local polynomial estimate
  (:mod:`rig.analysis.lpm`): each real residual has unit variance for
  any smooth noise spectrum (the coherence weighting of Bendat & Piersol,
  done with the measured noise instead of the coherence).
* ``"time"``: every bin from 1 to N/2, ``s(k) = sqrt(2/N)`` (``sqrt(1/N)``
  at N/2). By Parseval's identity the squared residual is then exactly the
  squared residual of the force trace in the time domain, with a free DC
  offset and a free initial state: a least-squares fit of the trace.

Baseline drift. A record's baseline may wander; its DC offset is never fitted
(bin 0 is left out), and a polynomial drift of degree d, the free response of
a chain of d poles at z = 1, has a DFT that lies exactly in the span of
``(1 + w_k) / w_k**j``, j = 1 .. d, with real coefficients (``w = z - 1``;
for k != 0, to round-off). Those d columns join the transient's and are
projected out with it (:data:`DRIFT_DEGREE`, one: a ramp), so a drift
widens the intervals by the few degrees of freedom it takes instead of
biasing the estimates (without them a ramp of 3 force standard deviations
over 64 s moved beta by 9 standard errors).

Lack of fit. :func:`lack_of_fit` measures a fitted model against the local
polynomial estimate of the noise, never against weights taken from a fit's
own residual (those absorb a misfit by construction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from rig.analysis.lpm import NOISE_HALF_WIDTH, moving_mean
from rig.analysis.lpm_null import null_spread, spread_bins
from rig.theory.sampled import StateSpace, StimulusLayout, bin_w, model_dft

__all__ = ["DRIFT_DEGREE", "LackOfFit", "Prepared", "drift_columns", "fd_jacobian",
           "lack_of_fit", "projected_residual", "reweight", "solve"]

#: Degree of the baseline drift rig.identify fits with every model (module doc): 1, a ramp.
DRIFT_DEGREE = 1
#: A transient or drift column whose part outside the others' span is below this
#: fraction of its norm adds nothing the fit can use: it is left out.
INDEPENDENT_TOL = 1e-10


def drift_columns(w: np.ndarray, degree: int) -> np.ndarray:
    """``(1 + w) / w**j``, j = 1 .. ``degree``, at ``w = z_k - 1``: shape (K, degree).

    The DFT (k != 0) of every polynomial drift of that degree is a real
    combination of these columns (module doc).

    Examples
    --------
    A ramp and a parabola over N = 200 samples, in the span of two columns:

    >>> N, k = 200, np.arange(1, 101)
    >>> w = np.expm1(2j * np.pi * k / N)
    >>> n = np.arange(N, dtype=float)
    >>> Y = np.fft.rfft(0.3 * n - 2e-3 * n ** 2)[k]
    >>> A = drift_columns(w, 2)
    >>> coef, *_ = np.linalg.lstsq(np.concatenate([A.real, A.imag]),
    ...                            np.concatenate([Y.real, Y.imag]), rcond=None)
    >>> bool(np.allclose(A @ coef, Y, rtol=1e-9, atol=1e-9 * np.abs(Y).max()))
    True
    """
    if degree <= 0:
        return np.zeros((w.size, 0), dtype=complex)
    return np.stack([(1.0 + w) / w ** j for j in range(1, int(degree) + 1)], axis=1)


@dataclass(eq=False)
class Prepared:
    """One recording made ready for a fit.

    Attributes
    ----------
    layout : StimulusLayout
        Stimuli and sampling.
    bins : numpy.ndarray of int
        DFT bins fitted.
    Y : numpy.ndarray
        The force's DFT at ``bins`` (sign-corrected), N.
    scale : numpy.ndarray
        Weight ``s(k)`` per bin, 1/N (see module doc).
    n_real : int
        Number of real residuals carrying information.
    drift_degree : int
        Degree of the baseline drift projected out with the transient (0, the
        default: none; :func:`rig.identify.identify` uses :data:`DRIFT_DEGREE`).
        Its coefficients count as linear parameters in every fit's degrees of
        freedom.
    """

    layout: StimulusLayout
    bins: np.ndarray
    Y: np.ndarray
    scale: np.ndarray
    n_real: int
    drift_degree: int = 0

    def __post_init__(self) -> None:
        self.w = bin_w(self.bins, self.layout.n_samples)
        self.drift = drift_columns(self.w, self.drift_degree)

    def with_scale(self, scale: np.ndarray) -> "Prepared":
        """The same recording and bins with other weights (a new object)."""
        return Prepared(self.layout, self.bins, self.Y, scale, self.n_real, self.drift_degree)

    def subset(self, keep: np.ndarray) -> "Prepared":
        """Only the bins where ``keep`` is True (a new object)."""
        return Prepared(self.layout, self.bins[keep], self.Y[keep], self.scale[keep],
                        2 * int(np.count_nonzero(keep)), self.drift_degree)


def projected_residual(pr: Prepared, ss: StateSpace, delay_s: float) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Weighted residual with the transient projected out; returns ``(residual, xi)``.

    The residual is the real and imaginary parts of every bin (interleaved),
    so its squared norm is the weighted squared error.
    """
    md = model_dft(ss, pr.layout, delay_s, pr.bins, pr.w)
    e = (pr.Y - md.forced) * pr.scale
    T = np.concatenate([md.transient, pr.drift], axis=1) * pr.scale[:, None]
    # Modified Gram-Schmidt, twice (orthogonal to round-off however close the columns:
    # a slow pole's transient and the drift's 1/(z - 1) nearly coincide at high
    # frequency, where the normal equations would lose half the digits), in the real
    # inner product <a, b> = Re sum conj(a) b; elementwise products column by column
    # (n <= 5): thin products through a threaded BLAS are slower on a loaded machine.
    n = T.shape[1]
    Q, used = [], []
    R = np.zeros((n, n))

    def dot(a, b):
        return float(np.sum(a[0] * b[0]) + np.sum(a[1] * b[1]))

    for i in range(n):
        v = [np.array(T[:, i].real), np.array(T[:, i].imag)]
        size = math.sqrt(dot(v, v))
        for _ in range(2):
            for j, q in zip(used, Q):
                h = dot(q, v)
                v[0] -= h * q[0]
                v[1] -= h * q[1]
                R[j, i] += h
        rest = math.sqrt(dot(v, v))
        if size > 0.0 and rest > INDEPENDENT_TOL * size:
            Q.append([v[0] / rest, v[1] / rest])
            R[i, i] = rest
            used.append(i)
    r = [np.array(e.real), np.array(e.imag)]
    c = np.zeros(n)
    for _ in range(2):
        for j, q in zip(used, Q):
            h = dot(q, r)
            r[0] -= h * q[0]
            r[1] -= h * q[1]
            c[j] += h
    xi = np.zeros(n)
    if used:
        Ru = R[np.ix_(used, used)]
        xi[used] = np.linalg.solve(Ru, c[used]) if np.all(np.diag(Ru) > 0) else 0.0
    out = np.empty(2 * e.size)
    out[0::2], out[1::2] = r[0], r[1]
    return out, xi


def fd_jacobian(fun, x: np.ndarray, steps: np.ndarray, f0: np.ndarray | None = None,
                blocks=None) -> np.ndarray:
    """Forward-difference Jacobian of ``fun`` at ``x`` with per-parameter ``steps``.

    ``blocks``, if given, is a callable ``blocks(j, x)`` returning
    ``(rows, values)``: the residual rows parameter j can change and their
    values at the perturbed point (so a recording's own delay re-evaluates
    that recording only).
    """
    f0 = fun(x) if f0 is None else f0
    J = np.zeros((f0.size, x.size))
    for j in range(x.size):
        xp = x.copy()
        xp[j] += steps[j]
        if blocks is None:
            J[:, j] = (fun(xp) - f0) / steps[j]
        else:
            rows, vals = blocks(j, xp)
            J[rows, j] = (vals - f0[rows]) / steps[j]
    return J


@dataclass(frozen=True)
class Solution:
    """Result of :func:`solve`: parameters, residual, Jacobian, convergence."""

    x: np.ndarray
    fun: np.ndarray
    jac: np.ndarray
    success: bool
    nfev: int
    message: str


def solve(fun, x0: np.ndarray, steps: np.ndarray, *, blocks=None, max_iter: int = 50,
          max_nfev: int | None = None, rtol: float = 1e-10, xtol: float = 1e-10) -> Solution:
    """Least-squares fit: :func:`scipy.optimize.least_squares` (trust-region reflective).

    The Jacobian is :func:`fd_jacobian`'s forward differences with the given
    per-parameter ``steps`` (``blocks`` re-evaluates only the rows a
    parameter moves: a recording's own delay), scaled by its columns
    (``x_scale="jac"``, Marquardt's scaling). It stops when the cost changes
    by less than ``rtol`` (relative) or the step by less than ``xtol`` (the
    parameters are logs and scaled delays, so this is relative).
    ``success`` is scipy's: one of those tests met, never a cap reached
    (``max_iter`` trial points, or ``max_nfev`` evaluations with the
    Jacobian's columns counted). A trial where the model raises or is not
    finite is refused (the trust region shrinks). Returns the Jacobian at
    the solution, for the covariance.
    """
    from scipy.optimize import least_squares
    x = np.asarray(x0, dtype=float).copy()
    nfev = [0]
    last = {}

    def f(xv):
        nfev[0] += 1
        with np.errstate(all="ignore"):
            try:
                out = np.asarray(fun(xv), dtype=float)
            except (ValueError, FloatingPointError, ArithmeticError):
                out = None
        if out is None or not np.all(np.isfinite(out)):
            out = np.full(last["f"].size if "f" in last else 1, np.inf)
        last["x"], last["f"] = xv.copy(), out
        return out

    def jac(xv):
        f0 = last["f"] if "x" in last and np.array_equal(last["x"], xv) else f(xv)
        nfev[0] += xv.size
        with np.errstate(all="ignore"):
            return fd_jacobian(fun, xv, steps, f0=f0, blocks=blocks)

    f0 = f(x)
    if not np.all(np.isfinite(f0)):
        return Solution(x, f0, np.full((f0.size, x.size), np.nan), False, nfev[0],
                        "non-finite residual at the start")
    trials = max_iter if max_nfev is None else min(max_iter, max(1, max_nfev // (x.size + 1)))
    sol = least_squares(f, x, jac=jac, method="trf", ftol=rtol, xtol=xtol, gtol=None,
                        x_scale="jac", max_nfev=trials)
    ok = bool(sol.status > 0 and np.all(np.isfinite(sol.fun)))
    return Solution(x=sol.x, fun=sol.fun, jac=sol.jac, success=ok, nfev=nfev[0],
                    message=str(sol.message))


def reweight(pr: Prepared, ss, delay_s: float, floor: float) -> Prepared:
    """The frequency method's weights from a fitted exact model's residual.

    The local polynomial's noise estimate contains the polynomial's own misfit
    where the response or the transient bends within the window (toward DC,
    and more so in a short record); an exact model's residual is the noise
    alone. Its power, averaged over ``2 * NOISE_HALF_WIDTH + 1`` bins, gives
    the weights of the refit (one weight in 65 comes from a bin's own
    residual: no bias worth the name).
    """
    r, _ = projected_residual(pr, ss, delay_s)
    e2 = np.abs(r.view(np.complex128) / pr.scale) ** 2
    nv = np.maximum(moving_mean(e2, NOISE_HALF_WIDTH), floor)
    return pr.with_scale(np.sqrt(2.0 / nv))


@dataclass(frozen=True)
class LackOfFit:
    """Result of :func:`lack_of_fit`: a fitted model's residual against the noise estimate.

    Attributes
    ----------
    statistic : float
        ``T = X / dof``, ``X`` the sum over bins of ``2 |e_k|**2 / noise_k``
        (``e_k`` the residual with the transient and drift projected out,
        ``noise_k`` the local polynomial estimate): about ``null_mean`` when
        the model fits, above it when it does not.
    dof : int
        Real residuals less the fitted parameters (nonlinear and linear).
    p_value : float
        ``P(chi2(nu) > nu * T / null_mean)``, ``nu`` the effective degrees
        of freedom: the chance of a ``T`` this large if the model fits. The
        statistic's spread is narrower than chi2(dof)'s (its noise estimate
        shares bins with it: :mod:`rig.analysis.lpm_null`), so ``nu`` is
        ``dof / v`` with the estimator's measured variance factor ``v``
        for the band's size (0.73 over 4096 bins, 0.78 over 150; the
        recordings' mean, by real residuals), which makes the p-value
        uniform on records of an independent generator
        (``scripts/bench_lof_independent.py``).
    null_mean : float
        The mean of ``T`` for noise alone through the same estimate
        (:func:`rig.analysis.lpm.null_noise_ratio`; seeded Monte Carlo with
        control variates, ~3e-4), about 1.009 for white noise.
    n_bins : int
        DFT bins compared.
    effective_dof : float
        The degrees of freedom of the p-value, ``nu = dof / v``
        (:func:`rig.analysis.lpm_null.null_spread`), fewer where the recordings
        share noise (their squared residuals then add correlated terms:
        ``dof / (v (1 + 2 sum c**2 n_pair / n))`` for the pairs' correlations c).
    """

    statistic: float
    dof: int
    p_value: float
    null_mean: float
    n_bins: int
    effective_dof: float = 0.0

    @property
    def scale(self) -> float:
        """The residual's scale against the noise, ``sqrt(T / null_mean)`` (>= 1 used)."""
        return math.sqrt(max(self.statistic / self.null_mean, 0.0))

    def rejects(self, alpha: float) -> bool:
        """The model does not fit at level ``alpha`` (p-value below it)."""
        return self.p_value < alpha

    def to_dict(self) -> dict:
        """JSON form (``diagnostics.lack_of_fit``)."""
        return {"statistic": float(self.statistic), "dof": int(self.dof),
                "p_value": float(self.p_value), "null_mean": float(self.null_mean),
                "n_bins": int(self.n_bins), "effective_dof": float(self.effective_dof)}


def lack_of_fit(parts, n_params: int, shared_pairs=()) -> LackOfFit:
    """Lack of fit of models to recordings, against the local polynomial noise estimate.

    Parameters
    ----------
    parts : sequence of (Prepared, StateSpace, float, numpy.ndarray)
        Per recording: the recording weighted by ``sqrt(2 / noise_k)`` with
        the local polynomial noise (never a fit's own residual), the fitted
        model, its delay (s), and the per-bin null ratio of
        :func:`rig.analysis.lpm.null_noise_ratio` at the same bins.
    n_params : int
        Nonlinear parameters fitted to these recordings together (the
        transient and drift coefficients are counted here, per recording).
    shared_pairs : sequence of (float, int)
        Correlation and number of real residuals of each pair of these
        recordings whose noise is shared (:func:`rig.identify.methods.joint.residual_correlation`).

    Returns
    -------
    LackOfFit
    """
    X = 0.0
    n_real = n_lin = n_bins = 0
    ratio = spread = 0.0
    for pr, ss, delay, null in parts:
        r, xi = projected_residual(pr, ss, delay)
        X += float(r @ r)
        spread += null_spread(spread_bins(pr.bins.size)) * pr.n_real
        n_real += pr.n_real
        n_lin += xi.size
        n_bins += pr.bins.size
        ratio += float(np.sum(null))
    dof = max(1, n_real - int(n_params) - n_lin)
    mu0 = ratio / max(n_bins, 1)
    T = X / dof
    # a pair with correlation c adds 2 c**2 per residual to the variance of X (of 2 per
    # residual when independent): the same mean, fewer effective degrees of freedom; the
    # noise estimate's own coupling of bins takes the factor v off the variance, more
    # (Satterthwaite; rig.analysis.lpm_null)
    v = spread / n_real if n_real else 1.0
    eff = dof / (v * (1.0 + sum(2.0 * c * c * n for c, n in shared_pairs) / max(n_real, 1)))
    if not math.isfinite(T):
        return LackOfFit(math.inf, dof, 0.0, mu0, n_bins, eff)
    p = float(stats.chi2.sf(eff * T / mu0, eff))
    return LackOfFit(T, dof, p, mu0, n_bins, eff)

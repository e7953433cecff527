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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.analysis.lpm import NOISE_HALF_WIDTH, moving_mean
from rig.theory.sampled import StateSpace, StimulusLayout, bin_w, model_dft

__all__ = ["Prepared", "fd_jacobian", "projected_residual", "reweight", "solve"]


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
    """

    layout: StimulusLayout
    bins: np.ndarray
    Y: np.ndarray
    scale: np.ndarray
    n_real: int

    def __post_init__(self) -> None:
        self.w = bin_w(self.bins, self.layout.n_samples)


def projected_residual(pr: Prepared, ss: StateSpace, delay_s: float) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Weighted residual with the transient projected out; returns ``(residual, xi)``.

    The residual is the real and imaginary parts of every bin (interleaved),
    so its squared norm is the weighted squared error.
    """
    md = model_dft(ss, pr.layout, delay_s, pr.bins, pr.w)
    e = (pr.Y - md.forced) * pr.scale
    T = md.transient * pr.scale[:, None]
    # Elementwise products and sums, column by column (n <= 4): thin products
    # through a threaded BLAS are many times slower on a loaded machine.
    n = T.shape[1]
    Tr = [np.ascontiguousarray(T[:, i].real) for i in range(n)]
    Ti = [np.ascontiguousarray(T[:, i].imag) for i in range(n)]
    er, ei = e.real, e.imag
    gram = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            gram[i, j] = gram[j, i] = np.sum(Tr[i] * Tr[j]) + np.sum(Ti[i] * Ti[j])
    rhs = np.array([np.sum(Tr[i] * er) + np.sum(Ti[i] * ei) for i in range(n)])
    d = np.sqrt(np.diag(gram))
    d[d == 0.0] = 1.0
    w, V = np.linalg.eigh(gram / np.outer(d, d))
    keep = w > 1e-12 * w.max()
    xi = (V[:, keep] @ ((V[:, keep].T @ (rhs / d)) / w[keep])) / d
    r = e.copy()
    for i in range(n):
        r -= T[:, i] * xi[i]
    return r.view(np.float64), xi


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
    """Levenberg-Marquardt fit with the finite-difference Jacobian.

    Marquardt's scaled damping, ``(J^T J + lam diag(J^T J)) dx = -J^T f``,
    with ``lam`` divided by 3 after a step that lowers the cost and
    multiplied by 4 after one that does not; it stops when a step lowers
    the cost by less than ``rtol`` (relative) or changes no parameter by
    more than ``xtol`` (the parameters are logs and scaled delays, so this
    is relative). Works on ``J^T J`` (a few
    parameters, many residuals: cheap). Returns the Jacobian at the
    solution, for the covariance.
    """
    x = np.asarray(x0, dtype=float).copy()
    f = fun(x)
    cost = float(f @ f)
    nfev = 1
    if not np.isfinite(cost):
        return Solution(x, f, np.full((f.size, x.size), np.nan), False, nfev,
                        "non-finite residual at the start")
    J = fd_jacobian(fun, x, steps, f0=f, blocks=blocks)
    nfev += x.size
    lam = 1e-3
    message = "maximum number of iterations reached"
    converged = False
    for _ in range(max_iter):
        A = J.T @ J
        g = J.T @ f
        dA = np.diag(A).copy()
        dA[dA <= 0] = 1.0
        accepted = False
        for _ in range(30):
            try:
                dx = np.linalg.solve(A + lam * np.diag(dA), -g)
            except np.linalg.LinAlgError:
                lam *= 4.0
                continue
            xn = x + dx
            with np.errstate(all="ignore"):
                try:
                    fn = fun(xn)
                except (ValueError, FloatingPointError, ArithmeticError):
                    fn = None
            nfev += 1
            cn = float(fn @ fn) if fn is not None else np.inf
            if np.isfinite(cn) and cn <= cost:
                accepted = True
                break
            lam *= 4.0
        if not accepted:
            message = "no step lowers the cost (converged to the numerical floor)"
            converged = True
            break
        small_step = float(np.max(np.abs(dx))) <= xtol
        small_gain = (cost - cn) <= rtol * cost
        x, f, cost = xn, fn, cn
        lam = max(lam / 3.0, 1e-12)
        J = fd_jacobian(fun, x, steps, f0=f, blocks=blocks)
        nfev += x.size
        if small_gain or small_step:
            message = "converged (relative cost change below rtol)"
            converged = True
            break
        if max_nfev is not None and nfev >= max_nfev:
            message = "maximum number of evaluations reached"
            break
    return Solution(x=x, fun=f, jac=J, success=converged and bool(np.all(np.isfinite(f))),
                    nfev=nfev, message=message)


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
    return Prepared(pr.layout, pr.bins, pr.Y, np.sqrt(2.0 / nv), pr.n_real)

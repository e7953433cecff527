"""The Eq. (8) form, its linear start and its rates: shared by every Eq. (8) fit.

Eq. (8) of Bawa, Mannard & Stein (1976), the elastic-load transfer function,
is ``G(s) = G0 alpha beta / ((s + alpha)(s + beta))``, i.e.
``b0 / (s**2 + a1 s + a0)`` with ``a1 = alpha + beta``, ``a0 = alpha beta``
and ``b0 = G0 a0``. Two fits use it: :func:`rig.analysis.fitting.fit_second_order`
(log residuals of a frequency-response estimate) and the exact sampled fit of
``rig identify`` (:mod:`rig.identify.methods.eq8_fit`). Both start from
:func:`sanathanan_koerner`, and both keep the two rates in one order,
:data:`RATE_ORDER`: ascending, the slower rate first (the identify JSON lists
them fastest first, as it always has; it reverses them at its edge).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LinearEq8", "RATE_ORDER", "rates_from_qp", "sanathanan_koerner",
           "second_order_response"]

#: The order of the two rates of Eq. (8) everywhere inside the rig.
RATE_ORDER = "ascending"


def second_order_response(frequency_hz, G0: float, r1: float, r2: float) -> np.ndarray:
    """The Eq. (8) form ``G0 * r1 * r2 / ((s + r1) * (s + r2))``, ``s = 2j*pi*f``.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies, Hz.
    G0 : float
        Zero-frequency gain, Eq. (13) (N*s/impulse for the transducer force).
    r1, r2 : float
        The two rate constants, 1/s (``alpha`` and ``beta`` in either order).

    Returns
    -------
    numpy.ndarray
        Complex response, unit of ``G0``.

    Examples
    --------
    >>> complex(second_order_response(0.0, 2.0, 13.0, 35.0))
    (2+0j)
    """
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    return G0 * r1 * r2 / ((s + r1) * (s + r2))


@dataclass(frozen=True)
class LinearEq8:
    """Result of :func:`sanathanan_koerner`: ``b0 / (s**2 + a1 s + a0)``.

    Attributes
    ----------
    a1 : float
        ``alpha + beta``, 1/s.
    a0 : float
        ``alpha beta``, 1/s**2.
    b0 : float
        ``G0 a0``, unit of ``H`` per s**2.
    finite : bool
        Every pass kept a finite, non-zero denominator (False: the
        coefficients are those of the pass that lost it).
    """

    a1: float
    a0: float
    b0: float
    finite: bool


def sanathanan_koerner(s: np.ndarray, H: np.ndarray, w: np.ndarray,
                       n_iter: int) -> LinearEq8:
    """Linear (Levy / Sanathanan-Koerner) fit of ``b0 / (s**2 + a1 s + a0)`` to ``H``.

    Minimises ``sum w |H (s**2 + a1 s + a0) - b0|**2 / |A_prev(s)|**2`` over the
    real ``a1, a0, b0`` (linear least squares, columns scaled to unit norm).
    The first pass (``A_prev = 1``) is Levy's (1959) method; later passes
    divide by the previous denominator (Sanathanan & Koerner 1963), which
    removes Levy's emphasis on high frequencies. Exact for noise-free data.

    Parameters
    ----------
    s : numpy.ndarray of complex
        ``2j pi f``, rad/s.
    H : numpy.ndarray of complex
        The response at ``s``.
    w : numpy.ndarray
        Weights on ``|error|**2`` (inverse variances), >= 0.
    n_iter : int
        Passes (>= 1); stops early when a denominator is not finite or zero.

    Returns
    -------
    LinearEq8

    Examples
    --------
    >>> s = 2j * np.pi * np.linspace(0.5, 50.0, 50)
    >>> H = 3.0 * 13.0 * 35.0 / ((s + 13.0) * (s + 35.0))
    >>> r = sanathanan_koerner(s, H, np.ones(50), 4)
    >>> round(r.a1, 9), round(r.a0, 9), round(r.b0 / r.a0, 9)
    (48.0, 455.0, 3.0)
    """
    sw = np.sqrt(w)
    den = np.ones_like(s)
    sol = None
    for _ in range(n_iter):
        k = sw / np.abs(den)
        cols = np.stack([H * s, H, -np.ones_like(H)], axis=1) * k[:, None]
        rhs = -H * s * s * k
        A = np.concatenate([cols.real, cols.imag])
        b = np.concatenate([rhs.real, rhs.imag])
        nrm = np.linalg.norm(A, axis=0)
        nrm[nrm == 0] = 1.0
        sol = np.linalg.lstsq(A / nrm, b, rcond=None)[0] / nrm
        den = s * s + sol[0] * s + sol[1]
        if not np.all(np.isfinite(den)) or np.any(den == 0):
            return LinearEq8(float(sol[0]), float(sol[1]), float(sol[2]), False)
    return LinearEq8(float(sol[0]), float(sol[1]), float(sol[2]), True)


def rates_from_qp(q: float, p: float) -> tuple[float, float, bool]:
    """Roots of ``s**2 + q s + p`` as positive rates, ascending; complex -> (q/2, q/2).

    Parameters
    ----------
    q : float
        ``alpha + beta``, 1/s.
    p : float
        ``alpha beta``, 1/s**2.

    Returns
    -------
    tuple
        ``(slow, fast, complex)``: the rates in 1/s (:data:`RATE_ORDER`) and
        whether the roots were a complex pair (reported as the repeated rate
        ``q/2``).

    Examples
    --------
    >>> rates_from_qp(48.0, 455.0)
    (13.0, 35.0, False)
    >>> rates_from_qp(2.0, 5.0)
    (1.0, 1.0, True)
    """
    disc = q * q / 4.0 - p
    if disc <= 0.0:
        return q / 2.0, q / 2.0, disc < 0.0
    r = math.sqrt(disc)
    # The smaller root by p / larger: no cancellation when the rates differ a lot.
    fast = q / 2.0 + r
    return p / fast, fast, False

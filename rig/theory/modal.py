"""The sampled recursion ``x[n+1] = Phi x[n] + w[n]`` run in the time domain, mode by mode.

:func:`rig.theory.sampled.simulate` needs a model's output at every sample
of a long record from rest. Its DFT form pads the record until the slowest
mode has decayed and takes two FFTs of the padded length (a rig recording
at its 20 us step: a million points and more). The same exact map runs in
the time domain at the cost of one first-order filter per mode: with
``A = T diag(lambda) T^-1`` the modal states ``q = T^-1 x`` obey

    q_i[n+1] = p_i q_i[n] + (T^-1 w[n])_i,   p_i = exp(lambda_i * interval),

and ``y[n] = (c T) q[n]``; :func:`scipy.signal.lfilter` runs each
recursion in compiled code, with no padding and no wrap-around. Each step
adds round-off of ``eps`` relative to the state, so N steps lose about
``sqrt(N) eps``, and the change of basis multiplies that by the
eigenvector matrix's condition number: the modal form is taken only where
that number is below :data:`MAX_COND` (a pair of nearly repeated rates,
alpha close to beta, is left to the DFT form, which needs no special case).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

__all__ = ["MAX_COND", "modal_response"]

#: Largest condition number of the eigenvector matrix T the modal form accepts: the
#: result then carries at most ~1e6 * sqrt(N) * eps ~ 1e-7 relative error on a 1e6-step
#: record in the worst case and, at the muscles' distinct rates (cond ~1-100), round-off.
MAX_COND = 1e6


def modal_response(A: np.ndarray, c: np.ndarray, interval_s: float, w: np.ndarray,
                   x0: np.ndarray | None = None) -> np.ndarray | None:
    """``y[n] = c x[n]`` of ``x[n+1] = expm(A interval) x[n] + w[n]``, ``x[0] = x0``.

    Parameters
    ----------
    A : numpy.ndarray
        Continuous state matrix, 1/s, shape (n, n).
    c : numpy.ndarray
        Output row, shape (n,).
    interval_s : float
        Step of the recursion, s.
    w : numpy.ndarray
        State injected over each interval, shape (N, n): ``w[k]`` enters ``x[k+1]``.
    x0 : numpy.ndarray, optional
        Initial state (zero: from rest).

    Returns
    -------
    numpy.ndarray or None
        The output at the N samples (unit of ``c @ x``), or None where A's
        eigenvectors are too close to dependent (condition above
        :data:`MAX_COND`) for the modal form to keep its digits.
    """
    lam, T = np.linalg.eig(A)
    if not np.all(np.isfinite(lam)) or np.linalg.cond(T) > MAX_COND:
        return None
    Ti = np.linalg.inv(T)
    p = np.exp(lam * interval_s)
    q_in = w @ Ti.T                                        # (N, n) modal injections
    out = np.asarray(c, dtype=float) @ T                  # (n,) output weights
    y = np.zeros(w.shape[0], dtype=complex)
    q0 = Ti @ np.asarray(x0, dtype=float) if x0 is not None else None
    n_idx = np.arange(w.shape[0]) if q0 is not None else None
    for i in range(lam.size):
        # a complex pair's second mode is the first's conjugate: one filter gives both
        twice = lam[i].imag > 0.0
        if out[i] == 0.0 or lam[i].imag < 0.0:
            continue
        # q[n] = p q[n-1] + u[n-1]: the filter (z^-1) / (1 - p z^-1)
        u, pole = (q_in[:, i], p[i]) if lam[i].imag else (q_in[:, i].real, p[i].real)
        q = lfilter([0.0, 1.0], [1.0, -pole], u)
        if q0 is not None and q0[i] != 0.0:
            q = q + q0[i] * np.exp(lam[i] * interval_s * n_idx)
        y += (2.0 if twice else 1.0) * out[i] * q
    return y.real

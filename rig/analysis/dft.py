"""Fourier transforms of what the rig logs: a stimulus train's impulses, a block-averaged force.

Both the full-record estimator (:mod:`rig.analysis.spectra`) and the local
polynomial one (:mod:`rig.analysis.lpm`) compare ``Y(f)``, the DFT of the
logged force, with ``U(f) = sum_i exp(-2j pi f t_i)``, the exact transform
of the stimulus impulses at their own times (not rounded onto samples).
The force is logged as the mean of each block of ``average_steps`` engine
steps; that mean is a boxcar whose response on the rig's sample clock,
``mean_j exp(2j pi f j step)`` (:func:`boxcar_response`), is divided out of
``Y`` (gain and phase), so that ``Y/U`` is the muscle's, not the logger's.
The periodic estimator (:mod:`rig.analysis.line_spectra`) uses the same two.
Units: s, Hz; U in impulses.
"""

from __future__ import annotations

import numpy as np

from rig.errors import ParameterError

#: Frequencies per chunk of the stimulus DFT: bounds its memory to 512 x stimuli values.
CHUNK = 512


def impulse_dft(times_s, frequency_hz) -> np.ndarray:
    """``U(f) = sum_i exp(-2j pi f t_i)`` of impulses at ``times_s``, at each frequency.

    On an evenly spaced grid ``f_k = f_0 + k df`` (every caller's: DFT bins or
    a period's lines) the sum is factored, ``exp(-2j pi (f_0 + (a + j) df) t_i)
    = q_i w_i^a w_i^j`` with ``k = a + j``, into a (chunk x stimuli) by
    (stimuli x chunks) matrix product: about ``2 sqrt(K)`` exponentials per
    stimulus instead of ``K``, the same sum to round-off (each term is a product
    of three unit phasors whose arguments are smaller than the direct one's).
    Any other grid is summed directly, in chunks of :data:`CHUNK` frequencies.

    Examples
    --------
    >>> import numpy as np
    >>> U = impulse_dft([0.0, 0.25], np.array([0.0, 2.0]))   # at 2 Hz: 1 + exp(-1j pi)
    >>> np.round(np.abs(U), 12).tolist()
    [2.0, 0.0]
    """
    t = np.asarray(times_s, dtype=float).ravel()
    f = np.asarray(frequency_hz, dtype=float).ravel()
    if f.size >= 4 and t.size >= 4:
        df = (f[-1] - f[0]) / (f.size - 1)
        grid = f[0] + df * np.arange(f.size)
        if df > 0 and np.all(np.abs(f - grid) <= 1e-12 * np.abs(f).max()):
            return _grid_dft(t, f[0], df, f.size)
    return _direct_dft(t, f)


def _direct_dft(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """The sum term by term, :data:`CHUNK` frequencies at a time (bounded memory)."""
    U = np.empty(f.size, dtype=complex)
    for a in range(0, f.size, CHUNK):
        U[a:a + CHUNK] = np.exp(-2j * np.pi * np.outer(f[a:a + CHUNK], t)).sum(axis=1)
    return U


def _grid_dft(t: np.ndarray, f0: float, df: float, n: int) -> np.ndarray:
    """The sum on ``f_0 + k df``, ``k < n``, as ``W (q V)`` (see :func:`impulse_dft`)."""
    c = max(1, int(np.ceil(np.sqrt(n))))                # frequencies per chunk
    m = -(-n // c)                                       # chunks
    W = np.exp(-2j * np.pi * df * np.outer(np.arange(c), t))                # (c, N)
    V = np.exp(-2j * np.pi * np.outer(t, f0 + df * c * np.arange(m)))       # (N, m)
    return (W @ V).T.ravel()[:n]


def boxcar_response(frequency_hz, average_steps: int, step_s: float | None) -> np.ndarray:
    """The logger's block mean at each frequency, ``mean_j exp(2j pi f j step_s)`` (1 for point samples).

    Raises
    ------
    ParameterError
        If ``average_steps > 1`` and ``step_s`` is None.

    Examples
    --------
    >>> import numpy as np
    >>> b = boxcar_response(np.array([0.0, 250.0]), 2, 1e-3)   # (1 + exp(0.5j pi)) / 2
    >>> np.round(b, 12).tolist()
    [(1+0j), (0.5+0.5j)]
    """
    f = np.asarray(frequency_hz, dtype=float)
    if average_steps <= 1:
        return np.ones_like(f, dtype=complex)
    if step_s is None:
        raise ParameterError("step_s is needed when average_steps > 1")
    j = np.arange(int(average_steps))
    return np.exp(2j * np.pi * np.outer(f, j * step_s)).mean(axis=1)


def undo_block_average(Y, frequency_hz, average_steps: int, step_s: float | None) -> np.ndarray:
    """``Y`` with the logger's block mean (:func:`boxcar_response`) divided out."""
    if average_steps <= 1:
        return Y
    return Y / boxcar_response(frequency_hz, average_steps, step_s)


__all__ = ["CHUNK", "boxcar_response", "impulse_dft", "undo_block_average"]

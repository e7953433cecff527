"""Exact block means of an impulse-driven system in block-modal form (rig.engines.lti.modal).

The system is s[k+1] = (I + E) s[k] + gamma w[k+1], s[0] = s_init + gamma w[0],
y[k] = H s[k], with w[k] the (weighted) impulses of step k, held as a
:class:`rig.engines.lti.modal.ModalForm`; :func:`block_means` returns the means of y
over blocks of B steps, exactly (to round-off), in O(#strides + #impulses)
work per mode.

Two-level evaluation
--------------------
With B steps per output block and a stride of S = R*B >= ``STRIDE_STEPS``
steps, the modal state at each stride start, Z[j] = zeta[jS], obeys

    Z[j] = T^S Z[j-1] + sum_{impulses k in ((j-1)S, jS]} w_k T^(jS-k) g,

a first-order recursion per mode (``scipy.signal.lfilter``) whose pole
1 + E_S is S times farther from 1 than the step's. Inside a stride the
block means are exact sums of powers: block r gets H S(B) T^(rB) Z[j] / B,
and an impulse at offset kappa = r1*B - p (0 <= p < B) adds H S(p) g / B to
block r1 - 1 (the part of that block after it) and H S(B) T^((r-r1)B) T^p g / B
to every block r >= r1, with S(L) = sum_{r<L} T^r. The work is O(#strides +
#impulses * R) per mode, and the chunks (whole strides) carry Z across, so
memory is bounded by the chunk and the result does not depend on its size.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.signal

from rig.engines.lti.modal import ModalBlock, ModalForm, power_sums

#: Smallest stride of the recursion, steps: the stride's pole is at least this
#: many times farther from 1 than the step's, so storing it costs
#: eps / (64 * dt * rate) (1.3e-14 at dt = 1e-5 s for beta = 13 1/s).
STRIDE_STEPS = 64
#: Distinct exponents raised to a power at a time (bounds memory).
POWER_BATCH = 4096
#: Impulses whose within-stride tails are scattered at a time (bounds memory).
TAIL_BATCH = 4096


def _power_table(E: np.ndarray, g: np.ndarray, p: np.ndarray):
    """T^p g and S(p) g for each p, computed once per distinct p (in batches).

    Returns ``(Tg, Sg)``, arrays of shape (len(p), m).
    """
    uniq, inv = np.unique(p, return_inverse=True)
    Tg = np.empty((uniq.size, E.shape[0]), dtype=complex)
    Sg = np.empty_like(Tg)
    for i in range(0, uniq.size, POWER_BATCH):
        Ep, Sp = power_sums(E, uniq[i:i + POWER_BATCH])
        Tg[i:i + POWER_BATCH] = g + Ep @ g
        Sg[i:i + POWER_BATCH] = Sp @ g
    return Tg[inv], Sg[inv]


def _bincount_complex(idx: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    return (np.bincount(idx, weights=w.real, minlength=n)
            + 1j * np.bincount(idx, weights=w.imag, minlength=n))


@dataclass(frozen=True, eq=False)
class _Prepared:
    """Per-block tables of :func:`block_means` (stride R*B steps)."""

    lam_S: np.ndarray       # (m,) diagonal of T^S (the stride poles)
    E_S: np.ndarray         # (m, m) T^S - I
    C: np.ndarray           # (R, p, m) H S(B) T^(rB) / B
    C_re: np.ndarray        # its real and imaginary parts (contiguous)
    C_im: np.ndarray
    HS_over_B: np.ndarray   # (p, m) H / B (partial sums use S(p) g)


def _prepare(blk: ModalBlock, B: int, R: int) -> _Prepared:
    Ep, Sp = power_sums(blk.E, np.concatenate(([R * B, B], np.arange(R) * B)))
    ES, SB, Er = Ep[0], Sp[1], Ep[2:]
    eye = np.eye(blk.E.shape[0])
    C = (blk.H @ SB / B)[None, :, :] @ (eye[None] + Er)
    return _Prepared(lam_S=1.0 + np.diag(ES), E_S=ES, C=C, C_re=np.ascontiguousarray(C.real),
                     C_im=np.ascontiguousarray(C.imag), HS_over_B=blk.H / B)


def block_means(form: ModalForm, steps: np.ndarray, weights: np.ndarray, n_blocks: int,
                block: int, *, initial: np.ndarray | None = None, chunk_blocks: int = 65536,
                progress: Callable[[int], None] | None = None) -> np.ndarray:
    """Exact block means of the output of the impulse-driven system.

    Parameters
    ----------
    form : ModalForm
        The system.
    steps : 1-D int array
        Step index of each impulse, sorted (repeats: several impulses on a step).
    weights : 1-D float array
        State added by each impulse, in units of gamma.
    n_blocks : int
        Output blocks; steps at or beyond ``n_blocks * block`` are not logged.
    block : int
        Steps per output block, B >= 1.
    initial : (n,) array, optional
        A state added at step 0, besides the impulses (default none).
    chunk_blocks : int
        Output blocks per chunk (memory; the result does not depend on it).
    progress : callable, optional
        Called with the number of blocks done after each chunk.

    Returns
    -------
    numpy.ndarray
        (p, n_blocks) real block means of y.
    """
    B = int(block)
    R = max(1, -(-STRIDE_STEPS // B))
    S = R * B
    k = np.asarray(steps, dtype=np.int64)
    w = np.asarray(weights, dtype=float)
    keep = k < n_blocks * B
    k, w = k[keep], w[keep]
    npout = form.blocks[0].H.shape[0]
    out = np.empty((npout, n_blocks))
    n_strides = -(-n_blocks // R)
    prep = [_prepare(blk, B, R) for blk in form.blocks]
    carry = [np.zeros(blk.E.shape[0], dtype=complex) for blk in form.blocks]   # Z[j0 - 1]
    j_in = (k + S - 1) // S                               # stride whose start state holds k
    q_in = j_in * S - k
    j_at = k // S                                         # stride that contains k
    kappa = k - j_at * S
    r1 = -(-kappa // B)                                   # first block (in the stride) after k
    p_at = r1 * B - kappa
    chunk = max(1, int(chunk_blocks) // R)
    for j0 in range(0, n_strides, chunk):
        j1 = min(n_strides, j0 + chunk)
        Ls = j1 - j0
        y = np.zeros((npout, Ls * R))
        y3 = y.reshape(npout, Ls, R)                      # a view: block r of stride j
        tmp = np.empty_like(y3)
        lo, hi = np.searchsorted(j_in, [j0, j1])
        xi, xq, xw = j_in[lo:hi] - j0, q_in[lo:hi], w[lo:hi]
        lo, hi = np.searchsorted(j_at, [j0, j1])
        inside = kappa[lo:hi] > 0
        tj, tr1 = j_at[lo:hi][inside] - j0, r1[lo:hi][inside]
        tp, tw = p_at[lo:hi][inside], w[lo:hi][inside]
        for c, (blk, pr) in enumerate(zip(form.blocks, prep)):
            m = blk.E.shape[0]
            Tg, Sg = _power_table(blk.E, blk.g, np.concatenate((xq, tp)))
            X = np.zeros((m, Ls), dtype=complex)
            if j0 == 0 and initial is not None:
                X[:, 0] = blk.L @ np.asarray(initial, dtype=float)
            if xi.size:
                gq = Tg[:xi.size] * xw[:, None]                           # w T^q g
                for r in range(m):
                    X[r] += _bincount_complex(xi, gq[:, r], Ls)
            Z = np.empty((m, Ls), dtype=complex)
            for r in range(m - 1, -1, -1):                 # cascade, last mode first
                inp = X[r]
                for qq in range(r + 1, m):
                    prev = np.concatenate(([carry[c][qq]], Z[qq, :-1]))
                    inp = inp + pr.E_S[r, qq] * prev
                lam = pr.lam_S[r]
                Z[r] = scipy.signal.lfilter([1.0], [1.0, -lam], inp, zi=[lam * carry[c][r]])[0]
            carry[c] = Z[:, -1].copy()
            # Block means from the stride states: y[o, j*R + r] = Re(sum_i C[r, o, i] Z[i, j]).
            for i in range(m):
                Cr, Ci = pr.C[:, :, i].real.T, pr.C[:, :, i].imag.T         # (p, R)
                np.multiply(Cr[:, None, :], Z[i].real[None, :, None], out=tmp)
                y3 += tmp
                np.multiply(Ci[:, None, :], Z[i].imag[None, :, None], out=tmp)
                y3 -= tmp
            if tj.size:
                _add_within_stride(y, pr, tj, tr1, tp, tw, Tg[xi.size:], Sg[xi.size:], R)
        nb = min(n_blocks, j1 * R) - j0 * R
        out[:, j0 * R:j0 * R + nb] = y[:, :nb]
        if progress is not None:
            progress(j0 * R + nb)
    return out


def _add_within_stride(y, pr, tj, tr1, tp, tw, Tg, Sg, R) -> None:
    """Add the impulses' contributions to the blocks of their own stride (see module doc).

    ``Tg``, ``Sg``: T^p g and S(p) g of each impulse. Batches of impulses are
    cut at stride boundaries only, so every output sample is summed in the
    same order whatever the chunking (bit-identical).
    """
    npout, width = y.shape
    part = tp > 0
    if np.any(part):                                      # block r1 - 1: H S(p) g / B
        v = (pr.HS_over_B @ Sg[part].T).real * tw[part]
        idx = tj[part] * R + tr1[part] - 1
        for o in range(npout):
            y[o] += np.bincount(idx, weights=v[o], minlength=width)
    n_tail = R - tr1                                      # whole blocks r1 .. R-1
    if R == 1 or not np.any(n_tail > 0):
        return
    m = Tg.shape[1]
    cum = np.concatenate(([0], np.cumsum(n_tail)))
    cuts = np.concatenate((np.flatnonzero(tj[1:] != tj[:-1]) + 1, [tj.size]))
    a = 0
    while a < tj.size:
        i = max(int(np.searchsorted(cum[cuts], cum[a] + TAIL_BATCH * R, side="right")) - 1,
                int(np.searchsorted(cuts, a, side="right")))
        b = int(cuts[i])
        nt = n_tail[a:b]
        gp = Tg[a:b] * tw[a:b, None]                      # w T^p g, (n, m)
        owner = np.repeat(np.arange(b - a), nt)
        d = np.arange(owner.size) - np.repeat(cum[a:b] - cum[a], nt)
        val = np.zeros((owner.size, npout))
        for i_m in range(m):
            gr, gi = gp[owner, i_m].real[:, None], gp[owner, i_m].imag[:, None]
            val += pr.C_re[d, :, i_m] * gr
            val -= pr.C_im[d, :, i_m] * gi
        idx = tj[a:b][owner] * R + tr1[a:b][owner] + d
        for o in range(npout):
            y[o] += np.bincount(idx, weights=val[:, o], minlength=width)
        a = b

"""Block-modal form of a small discrete-time linear system driven by sparse impulses.

The system is the per-step map

    s[k+1] = (I + E) s[k] + gamma w[k+1],   s[0] = gamma w[0],   y[k] = H s[k],

where ``w[k]`` is the (weighted) number of impulses of step k, a sparse
sequence, and the output is wanted as block means
``ybar[b] = mean(y[bB : (b+1)B])``. :mod:`rig.engines.lti.rollout` uses it for the rig's
network (3 or 5 states).

Why this form
-------------
At small steps every slow pole z = 1 + mu of the map sits near 1
(|mu| ~ dt * rate ~ 1e-4), where a transfer-function filter of high order
loses digits, and where even a single pole stored as a double, fl(1 + mu),
is off by eps/|mu| in its rate. So the map is held as E = Phi - I
(computed without forming I + E) and taken to a block-modal form by
transforms whose conditioning is controlled:

1. diagonal balancing, ``E_b = D^-1 E D`` (powers of two: exact);
2. complex Schur form, ``E_b = Q U Q^H`` (unitary);
3. block diagonalisation (Bavely & Stewart 1979): the leading cluster of U
   is split from the rest by the Sylvester equation U11 X - X U22 = -U12
   when ||X|| <= ``bound``; otherwise the eigenvalue of U22 nearest to the
   cluster is swapped next to it (LAPACK ``ztrexc``) and joins it. Distinct
   poles end as 1x1 blocks (first-order modes); repeated or near-repeated
   ones (alpha ~ beta, a critically damped load) stay in a small
   upper-triangular block, run as a cascade of first-order recursions, exact
   for defective matrices too;
4. each first-order mode is refined by one step with exact residuals (its
   right and left eigenvectors, then its pole as the two-sided Rayleigh
   quotient y E x / (y x); error-free products and ``math.fsum``), so the slow
   modes keep relative, not just normwise, accuracy beside the fast ones.

Powers are kept in delta form, T^p = I + E_p with E_(a+b) = E_a + E_b + E_a E_b
(:func:`power_sums`), so no power is ever rounded near 1.

The evaluation of the form (block means, chunks) is :mod:`rig.engines.lti.blocks`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.linalg import lapack

#: Largest ||X|| (Frobenius) accepted to split a cluster off: the transform's
#: condition number stays below ~(1 + bound)^2 per split, a loss of at most
#: ~4 digits (to ~1e-12), far inside the engine's 1e-10 check.
DEFAULT_SPLIT_BOUND = 100.0


@dataclass(frozen=True, eq=False)
class ModalBlock:
    """One diagonal block of the modal form: T = I + E on its own modal state.

    Attributes
    ----------
    E : numpy.ndarray
        (m, m) complex upper-triangular T - I (m = 1: a first-order mode).
    g : numpy.ndarray
        (m,) complex input vector (the modal image of gamma, ``L @ gamma``).
    H : numpy.ndarray
        (p, m) complex output matrix.
    L : numpy.ndarray
        (m, n) complex left basis: the block's modal coordinates of a
        physical state s are ``L @ s``.
    """

    E: np.ndarray
    g: np.ndarray
    H: np.ndarray
    L: np.ndarray


@dataclass(frozen=True, eq=False)
class ModalForm:
    """A discrete-time system in block-modal form (see the module docstring).

    Attributes
    ----------
    blocks : tuple of ModalBlock
        The decoupled blocks; y = Re(sum over blocks of H zeta).
    mu : numpy.ndarray
        Poles minus one, z - 1 (complex), block by block.
    transform_condition : float
        2-norm condition number of the modal transform (balancing excluded).
    """

    blocks: tuple
    mu: np.ndarray
    transform_condition: float

    @property
    def block_sizes(self) -> tuple:
        """Sizes of the blocks (1 for each first-order mode)."""
        return tuple(b.E.shape[0] for b in self.blocks)

    @property
    def spectral_radius(self) -> float:
        """max |1 + mu|; above 1 the map is unstable."""
        return float(np.max(np.abs(1.0 + self.mu)))


def modal_form(E: np.ndarray, gamma: np.ndarray, H: np.ndarray, *,
               bound: float = DEFAULT_SPLIT_BOUND) -> ModalForm:
    """Take the map (I + E, gamma, H) to block-modal form.

    Parameters
    ----------
    E : (n, n) real array
        Per-step state matrix minus the identity, Phi - I.
    gamma : (n,) real array
        State added by one impulse.
    H : (p, n) real array
        Output matrix.
    bound : float
        Largest ||X|| accepted when splitting a cluster off.

    Returns
    -------
    ModalForm
    """
    E = np.asarray(E, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    H = np.asarray(H, dtype=float)
    n = E.shape[0]
    _, (scale, _) = scipy.linalg.matrix_balance(E, permute=False, separate=True)
    U, Q = scipy.linalg.schur(E * scale[None, :] / scale[:, None], output="complex")
    Qinv = Q.conj().T
    sizes, s = [], 0
    while s < n:
        size = 1
        while s + size < n:
            a = s + size
            X = scipy.linalg.solve_sylvester(U[s:a, s:a], -U[a:, a:], -U[s:a, a:])
            if np.all(np.isfinite(X)) and np.linalg.norm(X) <= bound:
                # Y = [[I, X], [0, I]]: U <- Y^-1 U Y zeroes U12; Q <- Q Y; Qinv <- Y^-1 Qinv
                U[s:a, a:] = 0.0
                Q[:, a:] += Q[:, s:a] @ X
                Qinv[s:a, :] -= X @ Qinv[a:, :]
                break
            # Too close to split off: move the nearest remaining pole next to the cluster.
            d = np.diag(U)
            j = a + int(np.argmin(np.min(np.abs(d[a:, None] - d[None, s:a]), axis=1)))
            if j != a:
                t2, q, info = lapack.ztrexc(np.ascontiguousarray(U[a:, a:]),
                                            np.eye(n - a, dtype=complex), j - a + 1, 1)
                if info != 0:
                    raise np.linalg.LinAlgError(f"ztrexc failed (info = {info})")
                U[a:, a:] = t2
                U[:a, a:] = U[:a, a:] @ q
                Q[:, a:] = Q[:, a:] @ q
                Qinv[a:, :] = q.conj().T @ Qinv[a:, :]
            size += 1
        sizes.append(size)
        s += size
    W = scale[:, None] * Q                                 # modal -> physical
    Winv = Qinv / scale[None, :]                           # physical -> modal
    Lm = Winv.copy()
    Hm = H @ W
    starts = np.cumsum([0] + sizes[:-1])
    for i, m in zip(starts, sizes):
        if m == 1:                                        # a first-order mode: refine it
            x, y, U[i, i] = _refined_mode(E, W, Winv, U, starts, sizes, i)
            Lm[i] = y / (y @ x)
            Hm[:, i] = H @ x
    g = Lm @ gamma
    mu = np.diag(U).copy()
    blocks = []
    for s0, m in zip(starts, sizes):
        sl = slice(s0, s0 + m)
        blocks.append(ModalBlock(E=np.triu(U[sl, sl]), g=g[sl].copy(), H=Hm[:, sl].copy(),
                                 L=Lm[sl].copy()))
    return ModalForm(blocks=tuple(blocks), mu=mu, transform_condition=float(np.linalg.cond(Q)))


def _refined_mode(E, W, Winv, U, starts, sizes, i) -> tuple[np.ndarray, np.ndarray, complex]:
    """One refinement step of mode i with exact residuals: right and left vectors, pole.

    The similarity transforms are normwise backward stable, so an entry of E
    much smaller than ||E|| (the slow dynamics beside the fast node modes)
    can be off relative to itself, and with it the slow eigenvectors (their
    sensitivity is ||E|| / gap). The residuals r = (E - mu) x and
    s = y (E - mu) are summed exactly, and the corrections solved in the
    other modes' coordinates, x -= sum_c W_c (U_c - mu)^-1 Winv_c r (likewise
    for y); the pole is then the two-sided Rayleigh quotient y E x / (y x),
    again summed exactly, which is off by O(|dx| |dy| ||E||) only.
    """
    mu = U[i, i]
    x, y = W[:, i].copy(), Winv[i, :].copy()
    cx = Winv @ _exact_residual(E, x, mu)                 # residuals in modal coordinates
    cy = _exact_residual(E.T, y, mu) @ W
    for s0, m in zip(starts, sizes):
        sl = slice(s0, s0 + m)
        if s0 == i:
            cx[sl], cy[sl] = 0.0, 0.0                     # the mode itself: the pole's change
        elif m == 1:
            cx[sl] /= U[s0, s0] - mu
            cy[sl] /= U[s0, s0] - mu
        else:
            shifted = U[sl, sl] - mu * np.eye(m)
            cx[sl] = np.linalg.solve(shifted, cx[sl])
            cy[sl] = np.linalg.solve(shifted.T, cy[sl])
    x, y = x - W @ cx, y - cy @ Winv
    return x, y, _refined_pole(E, x, y)


def _exact_residual(E: np.ndarray, x: np.ndarray, mu: complex) -> np.ndarray:
    """(E - mu I) x for real E and complex x, mu: every sum exact, rounded once."""
    n = x.size
    xr, xi = x.real, x.imag
    cols = np.empty((n, n + 2))
    cols[:, :n] = E
    re_b = np.column_stack((np.broadcast_to(xr, (n, n)), xr, xi))
    im_b = np.column_stack((np.broadcast_to(xi, (n, n)), xi, xr))
    cols[:, n], cols[:, n + 1] = -mu.real, mu.imag
    re = _exact_row_sums(cols, re_b)
    cols[:, n + 1] = -mu.imag
    return re + 1j * _exact_row_sums(cols, im_b)


def _exact_row_sums(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row sums of a * b (2-D, same shape), each exact and rounded once."""
    p, e = _two_product(a, b)
    return np.array([math.fsum(row) for row in np.concatenate((p, e), axis=1).tolist()])


def _refined_pole(E: np.ndarray, x: np.ndarray, y: np.ndarray) -> complex:
    """Two-sided Rayleigh quotient y E x / (y x), its sums computed exactly.

    With x and y right and left eigenvectors accurate to O(d), the quotient
    is off by O(d^2 ||E||) only; each sum is taken exactly (error-free
    products, :func:`math.fsum`) and rounded once, so mu gets relative
    accuracy even when |mu| << ||E|| (a slow pole beside the fast node modes).
    """
    E = np.asarray(E, dtype=float)
    yr, yi, xr, xi = y.real[:, None], y.imag[:, None], x.real[None, :], x.imag[None, :]
    Ey = [_two_product(E, np.broadcast_to(v, E.shape)) for v in (yr, yi)]   # exact y_i E_ij

    def terms(k: int, v: np.ndarray) -> list:          # y(k)_i E_ij v_j, exactly
        out = []
        for part in Ey[k]:
            out.extend(_two_product(part, np.broadcast_to(v, E.shape)))
        return [t.ravel() for t in out]

    num_re = _fsum(terms(0, xr)) - _fsum(terms(1, xi))
    num_im = _fsum(terms(0, xi)) + _fsum(terms(1, xr))
    den_re = _fsum(_two_product(y.real, x.real)) - _fsum(_two_product(y.imag, x.imag))
    den_im = _fsum(_two_product(y.real, x.imag)) + _fsum(_two_product(y.imag, x.real))
    return complex(num_re, num_im) / complex(den_re, den_im)


def _fsum(parts) -> float:
    """Correctly rounded sum of all entries of a sequence of arrays."""
    return math.fsum(np.concatenate([np.ravel(q) for q in parts]).tolist())


def _two_product(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p, e with p + e = a*b exactly (Dekker's algorithm, Veltkamp splitting)."""
    p = a * b
    f = 134217729.0                                       # 2^27 + 1
    ca, cb = f * a, f * b
    ah, bh = ca - (ca - a), cb - (cb - b)
    al, bl = a - ah, b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def power_sums(E: np.ndarray, p) -> tuple[np.ndarray, np.ndarray]:
    """Delta-form powers: E_p = T^p - I and S(p) = sum_{r<p} T^r for T = I + E.

    Binary powering with T^(a+b) - I = E_a + E_b + E_a E_b and
    S(a+b) = S(a) + S(b) + E_a S(b), so a power close to the identity keeps
    its small part to relative accuracy (errors ~ log2(p) round-offs).

    Parameters
    ----------
    E : (m, m) array
    p : 1-D array of int >= 0

    Returns
    -------
    (Ep, Sp) : complex arrays of shape (len(p), m, m)
    """
    E = np.asarray(E, dtype=complex)
    p = np.asarray(p, dtype=np.int64)
    m = E.shape[0]
    if m == 1:                                            # scalar modes: no matrix products
        Ep = np.zeros(p.size, dtype=complex)
        Sp = np.zeros(p.size, dtype=complex)
        A, SA = complex(E[0, 0]), 1.0 + 0j                # T^(2^j) - 1, S(2^j)
        rem = p.copy()
        while rem.any():
            sel = (rem & 1).astype(bool)
            Sp = np.where(sel, Sp + SA + Ep * SA, Sp)
            Ep = np.where(sel, Ep + A + Ep * A, Ep)
            SA = 2.0 * SA + A * SA
            A = 2.0 * A + A * A
            rem >>= 1
        return Ep.reshape(-1, 1, 1), Sp.reshape(-1, 1, 1)
    Ep = np.zeros((p.size, m, m), dtype=complex)
    Sp = np.zeros((p.size, m, m), dtype=complex)
    A, SA = E.copy(), np.eye(m, dtype=complex)            # T^(2^j) - I, S(2^j)
    rem = p.copy()
    while rem.any():
        sel = (rem & 1).astype(bool)[:, None, None]
        Sp = np.where(sel, Sp + SA + Ep @ SA, Sp)
        Ep = np.where(sel, Ep + A + Ep @ A, Ep)
        SA = 2.0 * SA + A @ SA
        A = 2.0 * A + A @ A
        rem >>= 1
    return Ep, Sp

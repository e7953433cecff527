"""Exact sampled response of a linear model to a stimulus train, in the DFT domain.

Identification needs the model's force at the sample times of a recording, for
any parameters, thousands of times. This module gives it exactly (to
round-off) and fast, for a continuous-time model ``x' = A x + b u, y = c x``
driven by impulses (``u = sum_i delta(t - tau_i)``; ``b`` in state units per
impulse, ``y`` in N):

* :func:`muscle_state_space` realises Eq. (7) (Eq. 8 for an elastic load, the
  isometric limit of Eq. 8 for ke = inf) with the physical states of Fig. 1
  (active state, x1, x, dx/dt), so no partial fractions are formed and
  repeated rates (alpha = beta) need no special case.
* :func:`second_order_state_space` realises the Eq. (8) form
  ``G0 * p / (s**2 + q*s + p)`` by its polynomial coefficients
  ``q = alpha + beta`` and ``p = alpha * beta`` (well conditioned at
  alpha = beta, where the individual rates are not).

Sampling
--------
Sample n is the signal at ``n * interval``. Over one interval the state moves
by the exact map ``x[n+1] = Phi x[n] + w[n]``, ``Phi = expm(A * interval)``;
an impulse at ``tau`` in ``[n*interval, (n+1)*interval)`` adds
``w = expm(A * theta) b`` with ``theta = (n+1)*interval - tau``. Taking the
N-point DFT of this recursion over a record of N samples gives, at every bin
k, with ``z_k = exp(2j*pi*k/N)``,

    X(k) = (z_k I - Phi)^-1 [W(k) + z_k (x[0] - x[N])],    Y(k) = c X(k),

an identity, not an approximation (Pintelon & Schoukens, *System
Identification: A Frequency Domain Approach*, 2nd ed. 2012, Sec. 6.3). The
term ``z_k (x[0] - x[N])`` is the transient: a record that does not start or
end at rest (a lab's train runs on) adds ``c (z_k I - Phi)^-1 z_k xi`` with
an unknown real vector ``xi``, which enters linearly and is fitted with the
other linear terms (:class:`ModelDFT`). Fitting all bins with free ``xi`` is
the same as fitting the trace in the time domain with a free initial state
(Parseval's identity; ``xi`` and ``x[0]`` determine each other).

Numerical form
--------------
At a short interval every pole of Phi sits near z = 1, where a polynomial in
z loses digits. The resolvent is therefore written in ``w = z - 1`` and
``E = Phi - I``, computed without cancellation as ``E = X phi1(X)``,
``X = A * interval`` (``phi1`` from the matrix exponential of an augmented
matrix). With the Faddeev-LeVerrier recursion (n <= 4 states)

    (w I - E)^-1 = sum_m w^(n-1-m) N_m / det(w I - E),

and ``w_k = exp(2j*pi*k/N) - 1`` evaluated by ``expm1``, every factor stays
of the size of the poles' distance from z = 1: no cancellation.

Stimulus times
--------------
Stimuli are placed on a sub-grid of ``interval / sub`` (``sub = 1`` for a
lab's stimuli delivered at sample times; the simulation step for a rig
recording). With a delay ``d`` the impulse times ``tau = t + d - offset``
fall, within each sample interval, on at most ``sub`` distinct positions,
so ``W(k)`` is ``sub`` FFTs of stimulus counts (cached per whole number of
sub-steps of delay) times ``sub`` vectors ``expm(A theta_j) b``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError
from rig.model.params import Load, Muscle
from rig.theory.modal import modal_response
from rig.theory.stimulus_layout import StimulusLayout, boxcar_gain, stimulus_dft

__all__ = [
    "ModelDFT",
    "StateSpace",
    "StimulusLayout",
    "boxcar_gain",
    "model_dft",
    "muscle_state_space",
    "second_order_state_space",
    "simulate",
    "stimulus_dft",
]

#: A simulated record is padded until the slowest mode has decayed by exp(-40).
PAD_DECAY = 40.0


@dataclass(frozen=True, eq=False)
class StateSpace:
    """A continuous-time model ``x' = A x + b u``, ``y = c x`` (SI).

    Attributes
    ----------
    A : numpy.ndarray
        State matrix, 1/s, shape (n, n), n <= 4.
    b : numpy.ndarray
        State jump per impulse (state units per impulse), shape (n,).
    c : numpy.ndarray
        Output row (N per state unit), shape (n,); ``c @ b == 0`` for the
        muscle (the response is 0 at the stimulus instant).
    """

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray

    @property
    def n(self) -> int:
        """Number of states."""
        return self.b.size

    def transfer(self, s) -> np.ndarray:
        """``c (sI - A)^-1 b`` at complex ``s`` (1/s); N*s per impulse for the muscle."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        M = s[:, None, None] * np.eye(self.n) - self.A
        x = np.linalg.solve(M, np.broadcast_to(self.b.astype(complex), (s.size, self.n))[..., None])
        return x[..., 0] @ self.c


def muscle_state_space(muscle: Muscle, load: Load) -> StateSpace:
    """Eq. (7) as a state-space model with the physical states of Fig. 1.

    States (SI): active-state force ``a`` (N), ``x1`` (m) and, where the load
    moves with its own dynamics, ``x`` (m) and ``dx/dt`` (m/s):

    * ``a' = -beta a + C u``                    (each impulse adds C)
    * ``B x1' = ki (x - x1) - kp x1 - a``        (Eq. 1, x2 = x - x1)
    * ``M x'' + D x' + ke x + ki (x - x1) = 0``  (Eq. 2)
    * transducer ``g = -ke x`` (Eq. 6).

    With M = D = 0, Eq. (2) is algebraic, ``x = ki x1 / (ki + ke)``, and two
    states remain (Eq. 8); with M = 0 < D three; isometric (ke = inf) two,
    with ``g = ki x2 = -ki x1``. Each gives ``c (sI - A)^-1 b = G(s)`` of
    :func:`rig.theory.closed_form.tf_G`.
    """
    ki, kp, B, C, beta = muscle.ki, muscle.kp, muscle.B, muscle.C, muscle.beta
    if load.is_isometric or load.is_elastic:
        kl = ki if load.is_isometric else ki * load.ke / (ki + load.ke)
        A = np.array([[-beta, 0.0], [-1.0 / B, -(kp + kl) / B]])
        return StateSpace(A, np.array([C, 0.0]), np.array([0.0, -kl]))
    ke, M, D = load.ke, load.M, load.D
    if M == 0.0:
        A = np.array([[-beta, 0.0, 0.0],
                      [-1.0 / B, -(ki + kp) / B, ki / B],
                      [0.0, ki / D, -(ki + ke) / D]])
        return StateSpace(A, np.array([C, 0.0, 0.0]), np.array([0.0, 0.0, -ke]))
    A = np.array([[-beta, 0.0, 0.0, 0.0],
                  [-1.0 / B, -(ki + kp) / B, ki / B, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, ki / M, -(ki + ke) / M, -D / M]])
    return StateSpace(A, np.array([C, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, -ke, 0.0]))


def second_order_state_space(G0: float, q: float, p: float) -> StateSpace:
    """The Eq. (8) form ``G0 * p / (s**2 + q s + p)`` in companion form.

    Parameters
    ----------
    G0 : float
        Zero-frequency gain, N*s per impulse (Eq. 13).
    q, p : float
        ``alpha + beta`` (1/s) and ``alpha * beta`` (1/s**2); the rates are
        the roots of ``s**2 + q s + p``.
    """
    A = np.array([[0.0, 1.0], [-p, -q]])
    return StateSpace(A, np.array([0.0, 1.0]), np.array([G0 * p, 0.0]))


@dataclass(frozen=True, eq=False)
class _Discrete:
    E: np.ndarray            # Phi - I
    char: np.ndarray         # [1, a1, ..., an]: det(wI - E) = sum char[m] w^(n-m)
    cN: np.ndarray           # rows c N_m, shape (n, n)


def expm_small(X: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small matrix: scaling and squaring with a Taylor series.

    ``X`` is scaled by ``2**-s`` to a 1-norm <= 1/2, where the Taylor series to
    degree 18 has a truncation error below ``0.5**19 / 19! ~ 2e-23``
    (relative), then squared ``s`` times (Higham 2005, the method's classic
    form). For the few-state models here it is exact to round-off and, for
    a 4x4 matrix, ~50 times faster than :func:`scipy.linalg.expm`'s general
    Pade path.
    """
    norm = float(np.max(np.sum(np.abs(X), axis=0))) if X.size else 0.0
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    Y = X / (2.0 ** s)
    n = X.shape[0]
    out = np.eye(n)
    term = np.eye(n)
    for k in range(1, 19):
        term = term @ Y / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def _phi(A: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``expm(A t)`` and ``expm(A t) - I`` (the latter without cancellation)."""
    n = A.shape[0]
    aug = np.zeros((2 * n, 2 * n))
    aug[:n, :n] = A * t
    aug[:n, n:] = np.eye(n)
    ex = expm_small(aug)
    E = (A * t) @ ex[:n, n:]
    return ex[:n, :n], E


def _discretise(ss: StateSpace, interval: float) -> _Discrete:
    _, E = _phi(ss.A, interval)
    n = ss.n
    N = np.eye(n)
    char = [1.0]
    cN = [ss.c @ N]
    for m in range(1, n + 1):
        EN = E @ N
        a = -np.trace(EN) / m
        char.append(a)
        N = EN + a * np.eye(n)
        if m < n:
            cN.append(ss.c @ N)
    return _Discrete(E=E, char=np.array(char), cN=np.array(cN))


def _resolvent_row(disc: _Discrete, w: np.ndarray) -> np.ndarray:
    """``c (z I - Phi)^-1`` at ``z = 1 + w`` (rows, shape (K, n))."""
    acc = np.broadcast_to(disc.cN[0].astype(complex), (w.size, disc.cN.shape[1])).copy()
    for m in range(1, disc.cN.shape[0]):
        acc = acc * w[:, None] + disc.cN[m]
    det = np.full(w.shape, disc.char[0], dtype=complex)
    for a in disc.char[1:]:
        det = det * w + a
    return acc / det[:, None]


def bin_w(bins: np.ndarray, n_samples: int) -> np.ndarray:
    """``exp(2j*pi*k/N) - 1`` at DFT bins k, without cancellation."""
    return np.expm1(2j * np.pi * np.asarray(bins, dtype=float) / n_samples)


def injection_vectors(ss: StateSpace, layout: StimulusLayout, rho: float) -> np.ndarray:
    """``expm(A theta_j) b`` for the ``sub`` positions j (rows).

    ``theta_j = (sub - j - rho) * step``: the time from the impulse to the
    end of its sample interval.
    """
    step = layout.step_s
    first, _ = _phi(ss.A, (1.0 - rho) * step)
    V = np.empty((layout.sub, ss.n))
    V[-1] = first @ ss.b
    if layout.sub > 1:
        Es, _ = _phi(ss.A, step)
        for j in range(layout.sub - 2, -1, -1):
            V[j] = Es @ V[j + 1]
    return V


def _mix(F: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``F @ V`` for complex F (K, sub) and real V (sub, n), without a complex BLAS call."""
    if F.shape[1] == 1:
        return F[:, :1] * V[0]
    return (F.real @ V) + 1j * (F.imag @ V)


@dataclass(frozen=True, eq=False)
class ModelDFT:
    """The model's DFT at chosen bins: ``Y(k) = forced(k) + transient(k) @ xi``.

    Attributes
    ----------
    forced : numpy.ndarray
        ``c (z_k I - Phi)^-1 W(k)``, N (a DFT sum), shape (K,).
    transient : numpy.ndarray
        ``c (z_k I - Phi)^-1 z_k``, shape (K, n): the columns that a start or
        end away from rest adds, with real coefficients ``xi``.
    """

    forced: np.ndarray
    transient: np.ndarray


def model_dft(ss: StateSpace, layout: StimulusLayout, delay_s: float,
              bins: np.ndarray, w: np.ndarray | None = None) -> ModelDFT:
    """The model's response to the recording's stimuli at DFT ``bins`` (see module doc).

    Parameters
    ----------
    ss : StateSpace
        The model.
    layout : StimulusLayout
        The recording's stimuli and sampling.
    delay_s : float
        Pure delay between stimulus and response, s.
    bins : numpy.ndarray of int
        DFT bins, 0 <= k <= N/2.
    w : numpy.ndarray, optional
        ``bin_w(bins, N)``, if already computed.
    """
    disc = _discretise(ss, layout.interval_s)
    D, rho = layout.split(delay_s)
    V = injection_vectors(ss, layout, rho)
    F = layout.group_dft(D, bins)
    Wf = _mix(F, V)                                # (K, n)
    if w is None:
        w = bin_w(bins, layout.n_samples)
    r = _resolvent_row(disc, w)
    forced, transient = np.einsum("kn,kn->k", r, Wf), (1.0 + w)[:, None] * r
    gain = layout.block_gain(bins)
    if gain is not None:
        forced, transient = forced * gain, transient * gain[:, None]
    return ModelDFT(forced=forced, transient=transient)


def simulate(ss: StateSpace, layout: StimulusLayout, delay_s: float = 0.0,
             x0: np.ndarray | None = None) -> np.ndarray:
    """The model's output at the N sample times, from rest (or from ``x0``).

    Point samples (``layout.block_steps`` 1) run the exact recursion in the
    time domain, one first-order filter per mode
    (:func:`rig.theory.modal.modal_response`). Otherwise, and where nearly
    repeated rates make the modes ill-conditioned, the DFT identity of the
    module doc: the record is padded with silence until the slowest mode has
    decayed by ``exp(-PAD_DECAY)``, so the periodic solution equals the
    solution from rest to that accuracy. Stimuli outside the record are
    ignored either way.

    Returns
    -------
    numpy.ndarray
        Output at ``n * interval`` (unit of ``c @ x``, N), shape (N,).

    Raises
    ------
    ParameterError
        If the model is not stable (a mode that does not decay).
    """
    decay = float(-np.max(np.linalg.eigvals(ss.A).real))
    if not decay > 0.0:
        raise ParameterError("the model has a mode that does not decay; simulate needs a "
                             "stable model (all rates > 0 1/s)")
    N = layout.n_samples
    D, rho = layout.split(delay_s)
    V = injection_vectors(ss, layout, rho)
    if layout.block_steps <= 1:
        # the same recursion in the time domain, mode by mode (rig.theory.modal): no
        # padding, no FFTs of it; None where nearly repeated rates leave it to the DFT
        y = modal_response(ss.A, ss.c, layout.interval_s, layout.counts(D) @ V, x0)
        if y is not None:
            return y
    pad = int(math.ceil(PAD_DECAY / (decay * layout.interval_s)))
    total = N + min(pad, 50 * N + 1000)
    F = np.fft.rfft(layout.counts(D, total), axis=0)
    bins = np.arange(F.shape[0])
    w = bin_w(bins, total)
    r = _resolvent_row(_discretise(ss, layout.interval_s), w)
    Y = np.einsum("kn,kn->k", r, _mix(F, V))
    if x0 is not None:
        Y = Y + ((1.0 + w)[:, None] * r) @ np.asarray(x0, dtype=float)
    gain = layout.block_gain(bins, total)
    if gain is not None:
        Y = Y * gain
    return np.fft.irfft(Y, n=total)[:N]

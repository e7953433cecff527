"""Frequency responses from several inputs at once by the local polynomial method.

With the lever in length mode the force answers two inputs, the imposed
length x and the stimuli u (rig.theory.lever): ``F(k) = Hx(k) X(k) + Hu(k)
U(k) + T(k) + V(k)`` at DFT bin k, ``T`` the transient (the responses cut at
the record's edges, smooth in k) and ``V`` the noise. The two inputs are
independent by design (a multisine or band-limited noise against a Poisson
train), so both responses come out of one record. The local polynomial
method with several inputs (Pintelon, Schoukens, Vandersteen & Barbe 2010,
*Mech. Syst. Signal Process.* 24:573-595, section 5) fits, over a window of
``2R + 1`` bins ``k + r`` around each centre k,

    Y(k + r) = sum_i (g_i0 + g_i1 r + g_i2 r**2) U_i(k + r) + (t0 + t1 r + t2 r**2)
               + d D(k + r) + V(k + r)

by complex least squares (``D`` the DFT of a baseline ramp,
:func:`rig.analysis.lpm.drift_dft`, replaced by ``r**3`` where it is a
quadratic to round-off, as in :mod:`rig.analysis.lpm`). ``g_i0`` is input
i's response at bin k; the residual gives the noise variance with ``q = 2R
+ 1 - n_par`` complex degrees of freedom (``n_par = (m + 1)(deg + 1) + 1``
for m inputs: 10 for two inputs, so ``R = 8`` leaves q = 7), and the
covariance of ``(g_10, ..., g_m0)`` is ``sigma2 [(K^H K)^-1]`` at their
indices, ``K`` the window's design.

Why the local polynomial method and not the cross-spectra: a lab's record
neither starts nor ends at rest, its stimulus train runs past both edges,
and a Welch estimate with two inputs (H = S_yu S_uu^-1) takes the transient
for response (leakage, biased at every segment) and needs a window; the
local polynomial removes the transient exactly to the order of its
polynomial and states its own noise from the residual, with its degrees of
freedom.

Windows are disjoint (centres ``2R + 1`` bins apart): estimates from
overlapping windows share bins and are correlated, which a fit of a
parametric model to them (rig.identify.lever.freq) would count twice. The
noise variance of a window is the mean of the local ones of ``2S + 1``
neighbouring windows (a smooth noise spectrum: ``S = 3``, 7 windows), which
gives it ``nu = 2 q n_w`` real degrees of freedom (``n_w`` the windows
averaged, fewer at the band's ends). For a circular complex Gaussian noise,
``e = g_hat - g`` is complex Gaussian with covariance ``sigma2 P`` (``P``
the window's part of ``(K^H K)^-1``), so ``2 e^H (sigma2_hat P)^-1 e`` is
``2 m`` times an F(2m, nu) variate: the check of tests/analysis/test_lpm2.py.

The transient near DC. A record that starts at rest and ends in the middle of
a stimulated force has a large transient (the state at the end against rest:
for a 10 Hz train, thousands of times the noise per bin at a few Hz), shaped
like ``1/(a + i w)`` for each rate a of the muscle, which a quadratic over a
window follows poorly in the lowest windows: there its misfit is tens of
times the noise (measured on the rig's impedance recordings, the lowest
window at 4-8 Hz of a 4 s record: 18 to 36 times; the next 1 to 2.5
times). Two guards: each window's noise variance is at least its own local
residual's (``conservative``, the default: a window with misfit is not given
its quieter neighbours' noise, so its estimate is weighted down; its
neighbours, whose average takes its residual in, are stated a little
noisier than they are); and, optionally (``trim``), the leading windows
whose local residual is above :data:`LEADING_RATIO` times the band's median
are left out (noise alone exceeds it with p = 0.02 per window). The trim
does not remove all of the misfit: a window just below the threshold still
carries it into its estimate (2 e^H C^-1 e of 5.6 where 4.2 is expected, the
lowest window kept in 63 of 120 draws of an 8 s record at 2 % noise), which
is why rig.identify.lever.freq does not use it
(scripts/lever_freq_coverage.py measures both).

Units: the DFTs are plain sums (``numpy.fft.rfft``); ``H[:, i]`` is in
output units per unit of input i (N/m for a length in m; N*s per impulse
for a stimulus rate signal in 1/s, counts per sample over the interval, as
:meth:`rig.io.recording.Recording.stimulus_rate_signal`).

Examples
--------
Two pure gains (3 and -2) come back exactly from noise-free data:

>>> rng = np.random.default_rng(0)
>>> U = rng.standard_normal((400, 2)) + 1j * rng.standard_normal((400, 2))
>>> fr = multi_input_lpm(U @ np.array([3.0, -2.0]), U, np.arange(1, 401), n_samples=4000)
>>> bool(np.allclose(fr.H, [3.0, -2.0]))
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.analysis.lpm import DRIFT_MIN_PART, drift_dft, moving_mean
from rig.errors import ParameterError

__all__ = ["DEGREE", "HALF_WIDTH", "NOISE_WINDOWS", "MultiInputResponse", "multi_input_lpm",
           "lever_response"]

#: Half-width R of a window, bins (17 bins: q = 7 complex dof with two inputs).
HALF_WIDTH = 8
#: Half-width S of the noise average, windows (7 windows: nu = 98 real dof with two inputs).
NOISE_WINDOWS = 3
#: Polynomial degree of the local models of the responses and of the transient.
DEGREE = 2
#: A leading window whose residual exceeds this times the band's median is transient (module
#: doc): for noise alone chi-square(14)/14 over its median (0.95), above 2 with p = 0.02.
LEADING_RATIO = 2.0


@dataclass(frozen=True, eq=False)
class MultiInputResponse:
    """Responses of one output to m inputs at the centres of disjoint windows.

    Attributes
    ----------
    frequency_hz : numpy.ndarray
        Centre frequencies, Hz, shape (L,).
    bins : numpy.ndarray of int
        Centre DFT bins, shape (L,).
    H : numpy.ndarray
        Complex responses, shape (L, m): output unit per input unit.
    H_cov : numpy.ndarray
        Their complex covariance per line, shape (L, m, m), Hermitian
        (``E[e e^H]`` of the circular error e): output unit**2 per input unit**2.
    noise_var : numpy.ndarray
        Output noise variance per DFT bin (``E|V(k)|**2``), shape (L,): output unit**2.
    dof : numpy.ndarray
        Real degrees of freedom ``nu`` of ``noise_var`` per line (module doc).
    local_dof : int
        Complex degrees of freedom ``q`` of one window's residual.
    coherence : numpy.ndarray
        Multiple coherence per line, ``1 - noise_var / mean|Y|**2`` over the
        window, clipped to [0, 1].
    record_s : float
        Record length, s (bin k is at k / record_s Hz).
    """

    frequency_hz: np.ndarray
    bins: np.ndarray
    H: np.ndarray
    H_cov: np.ndarray
    noise_var: np.ndarray
    dof: np.ndarray
    local_dof: int
    coherence: np.ndarray
    record_s: float

    @property
    def n_inputs(self) -> int:
        """m, the inputs."""
        return int(self.H.shape[1])

    @property
    def n_lines(self) -> int:
        """L, the lines (windows)."""
        return int(self.H.shape[0])


def _design(Uw: np.ndarray, D: np.ndarray | None, R: int, degree: int,
            tdeg: int) -> np.ndarray:
    """Each window's regressors, shape (L, 2R + 1, n_par) (module doc)."""
    L, nwin, m = Uw.shape
    r = np.arange(-R, R + 1) / R                              # local offset, scaled
    powers = np.stack([r ** p for p in range(degree + 1)], axis=1)      # (nwin, deg+1)
    cols = [Uw[:, :, i, None] * powers[None] for i in range(m)]
    tpow = np.stack([r ** p for p in range(tdeg + 1)], axis=1)
    poly = np.broadcast_to(tpow, (L, nwin, tdeg + 1)).astype(complex)
    cols.append(poly)
    if D is not None:
        # the ramp's DFT outside the window's polynomial; where nothing is left
        # (a quadratic to round-off, far from DC) the next power instead
        Pq, _ = np.linalg.qr(poly[0])
        proj = np.eye(nwin) - Pq @ Pq.conj().T
        Dp = D @ proj.T
        nD = np.linalg.norm(Dp, axis=1)
        part = nD / np.maximum(np.linalg.norm(D, axis=1), 1e-300)
        nxt = proj @ r ** (tdeg + 1)
        nxt = nxt / np.linalg.norm(nxt)
        use = (part > DRIFT_MIN_PART)[:, None]
        cols.append(np.where(use, Dp / np.maximum(nD, 1e-300)[:, None], nxt[None, :])[..., None])
    return np.concatenate(cols, axis=2)


def multi_input_lpm(Y, U, bins, *, n_samples: int, half_width: int = HALF_WIDTH,
                    noise_windows: int = NOISE_WINDOWS, degree: int = DEGREE,
                    transient_degree: int | None = None, drift: bool = True,
                    record_s: float | None = None, trim: bool = False,
                    conservative: bool = True) -> MultiInputResponse:
    """The local polynomial estimate with m inputs at disjoint windows (module doc).

    Parameters
    ----------
    Y : array_like, complex, shape (K,)
        DFT (sum) of the output at ``bins``.
    U : array_like, complex, shape (K, m) or (K,)
        DFTs of the m inputs at ``bins``.
    bins : array_like of int, shape (K,)
        Contiguous DFT bins (k >= 1), at least ``2 * half_width + 1``.
    n_samples : int
        N, the record's samples (the ramp's DFT depends on it).
    half_width, noise_windows, degree : int
        R (bins), S (windows) and the responses' polynomial degree (module doc).
    transient_degree : int, optional
        The transient's polynomial degree (default ``degree``).
    drift : bool
        Include the ramp's DFT in the transient's model.
    record_s : float, optional
        Record length, s, for ``frequency_hz`` (default: N, i.e. bins per sample).
    trim : bool
        Leave out the leading windows whose residual is above :data:`LEADING_RATIO`
        times the band's median (the transient, module doc).
    conservative : bool
        Each window's noise variance at least its own local one (module doc).

    Returns
    -------
    MultiInputResponse

    Raises
    ------
    ParameterError
        Shapes that disagree, a band narrower than one window, a window with
        no residual degree of freedom, or a design that does not separate the
        inputs in any window.
    """
    Y = np.asarray(Y, dtype=complex).ravel()
    U = np.asarray(U, dtype=complex)
    U = U[:, None] if U.ndim == 1 else U
    bins = np.asarray(bins).astype(np.int64).ravel()
    K = bins.size
    if U.ndim != 2 or U.shape[0] != K or Y.size != K:
        raise ParameterError(f"Y ({Y.size}), U {U.shape} and bins ({K}) must agree: one "
                             "output value and m input values per bin", arguments=("Y", "U"))
    if K > 1 and np.any(np.diff(bins) != 1) or (K and bins[0] < 1):
        raise ParameterError("bins must be contiguous DFT bins from k >= 1",
                             arguments=("bins",))
    R, deg, m = int(half_width), int(degree), U.shape[1]
    tdeg = deg if transient_degree is None else int(transient_degree)
    nwin = 2 * R + 1
    n_par = m * (deg + 1) + tdeg + 1 + bool(drift)
    q = nwin - n_par
    if R < 1 or deg < 0 or tdeg < 0 or q < 1:
        raise ParameterError(f"half_width = {R}, degree = {deg} with {m} input(s) leave "
                             f"{q} degrees of freedom in a window; allowed: 2 half_width + 1 "
                             f"> {n_par}", arguments=("half_width", "degree"))
    L = K // nwin
    if L < 1:
        raise ParameterError(f"the band has {K} bins; the local polynomial method needs at "
                             f"least {nwin} (a longer record or a wider band)",
                             arguments=("bins",))
    off = (K - L * nwin) // 2                                 # centre the windows in the band
    idx = off + np.arange(L)[:, None] * nwin + np.arange(nwin)[None, :]
    D = drift_dft(bins[idx], int(n_samples)) if drift else None
    Kmat = _design(U[idx], D, R, deg, tdeg)
    # column scaling: the inputs' DFTs may differ by orders of magnitude (m against 1/s)
    scale = np.maximum(np.linalg.norm(Kmat, axis=1), 1e-300)  # (L, n_par)
    Qm, Rr = np.linalg.qr(Kmat / scale[:, None, :])
    Yw = Y[idx]
    proj = np.einsum("lwp,lw->lp", Qm.conj(), Yw)
    res = Yw - np.einsum("lwp,lp->lw", Qm, proj)
    local_var = np.sum(np.abs(res) ** 2, axis=1) / q
    lead = _leading_transient(local_var, q) if trim else 0
    S = int(noise_windows)
    noise_var = np.full(L, np.nan)
    noise_var[lead:] = moving_mean(local_var[lead:], S)
    if conservative:
        noise_var = np.maximum(noise_var, local_var)
    dof = np.zeros(L)
    dof[lead:] = 2.0 * q * _window_counts(L - lead, S)
    sv = np.linalg.svd(Rr, compute_uv=False)
    good = sv[:, -1] > 1e-10 * sv[:, 0]
    if not good.any():
        raise ParameterError("no window separates the inputs (their DFTs are proportional "
                             "or one is nil in the band); allowed: independent inputs, each "
                             "exciting the band", arguments=("U",))
    Rinv = np.full_like(Rr, np.nan)
    Rinv[good] = np.linalg.inv(Rr[good])
    theta = np.einsum("lpq,lq->lp", Rinv, proj) / scale
    at = np.arange(m) * (deg + 1)                             # g_i0's columns
    H = theta[:, at]
    Pi = Rinv[:, at, :] / scale[:, at, None]                  # rows of R^-1 (unscaled)
    P = np.einsum("lip,ljp->lij", Pi, Pi.conj())              # [(K^H K)^-1] at g_i0
    H_cov = noise_var[:, None, None] * P
    ym = np.mean(np.abs(Yw) ** 2, axis=1)
    coh = np.clip(1.0 - noise_var / np.maximum(ym, 1e-300), 0.0, 1.0)
    centre = bins[idx[:, R]]
    keep = good & (np.arange(L) >= lead)
    T = float(record_s) if record_s is not None else float(n_samples)
    return MultiInputResponse(frequency_hz=centre[keep] / T, bins=centre[keep], H=H[keep],
                              H_cov=H_cov[keep], noise_var=noise_var[keep], dof=dof[keep],
                              local_dof=int(q), coherence=coh[keep], record_s=T)


def _leading_transient(local_var: np.ndarray, q: int) -> int:
    """How many leading windows hold more residual than noise (module doc: the transient).

    A window's local variance over the median of the band's is chi-square(2q)/2q
    for noise alone; the leading run above :data:`LEADING_RATIO` is left out.
    """
    med = float(np.median(local_var))
    j = 0
    while j < local_var.size - 1 and local_var[j] > LEADING_RATIO * med:
        j += 1
    return j


def _window_counts(L: int, S: int) -> np.ndarray:
    """How many windows each window's noise average holds (fewer at the band's ends)."""
    i = np.arange(L)
    return (np.minimum(i + S, L - 1) - np.maximum(i - S, 0) + 1).astype(float)


def lever_response(force_N, interval_s: float, *, length_m=None, stimulus_counts=None,
                   band_hz=None, half_width: int = HALF_WIDTH,
                   noise_windows: int = NOISE_WINDOWS, degree: int = DEGREE,
                   transient_degree: int | None = None, drift: bool = True,
                   trim: bool = False, conservative: bool = True) -> MultiInputResponse:
    """Hx and/or Hu of a lever record by :func:`multi_input_lpm` (module doc).

    Parameters
    ----------
    force_N : array_like
        The force, N, one sample per ``interval_s``.
    interval_s : float
        Sample interval, s (> 0).
    length_m : array_like, optional
        The imposed length change, m, one per sample (the input of Hx, N/m).
    stimulus_counts : array_like, optional
        Stimuli per sample; the input is the rate signal ``counts / interval_s``
        (1/s), so Hu is in N*s per impulse.
    band_hz : (float, float), optional
        Lowest and highest frequency, Hz (default: bin 1 to a tenth of the
        sampling rate).
    half_width, noise_windows, degree, transient_degree, drift, trim, conservative
        As :func:`multi_input_lpm`.

    Returns
    -------
    MultiInputResponse
        ``H[:, 0]`` is Hx where a length is given, the last column Hu where
        stimuli are.

    Raises
    ------
    ParameterError
        No input, inputs of another length than the force, a band outside
        (0, fs/2) or too narrow.
    """
    y = np.asarray(force_N, dtype=float)
    dt = float(interval_s)
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"interval_s = {interval_s!r} s; allowed: > 0",
                             arguments=("interval_s",))
    n = y.size
    cols = []
    for name, sig, unit in (("length_m", length_m, 1.0), ("stimulus_counts",
                                                          stimulus_counts, 1.0 / dt)):
        if sig is None:
            continue
        s = np.asarray(sig, dtype=float)
        if s.shape != y.shape or not np.all(np.isfinite(s)):
            raise ParameterError(f"{name} must be finite, one value per force sample ({n})",
                                 arguments=(name,))
        cols.append(np.fft.rfft(s * unit))
    if not cols:
        raise ParameterError("no input: give length_m, stimulus_counts or both",
                             arguments=("length_m", "stimulus_counts"))
    T = n * dt
    lo, hi = (1.0 / T, 0.1 / dt) if band_hz is None else (float(b) for b in band_hz)
    k_lo, k_hi = max(1, int(np.ceil(lo * T - 1e-9))), min(int(np.floor(hi * T + 1e-9)),
                                                            (n - 1) // 2)
    if not (0 < lo < hi) or k_hi <= k_lo:
        raise ParameterError(f"band_hz = ({lo:g}, {hi:g}) Hz holds no DFT bin of a {T:g} s "
                             f"record; allowed: 0 < low < high < {0.5 / dt:g} Hz",
                             arguments=("band_hz",))
    bins = np.arange(k_lo, k_hi + 1)
    Y = np.fft.rfft(y)[bins]
    U = np.stack([c[bins] for c in cols], axis=1)
    return multi_input_lpm(Y, U, bins, n_samples=n, half_width=half_width,
                           noise_windows=noise_windows, degree=degree,
                           transient_degree=transient_degree, drift=drift, record_s=T,
                           trim=trim, conservative=conservative)

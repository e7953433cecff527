"""Features of a sampled twitch: peak, time to peak and oscillation period.

The transducer force of a twitch (Bawa, Mannard & Stein 1976, Eq. 7) is a sum
of decaying exponentials: the active state (rate beta), the visco-elastic
poles of P(s) and, with a load mass, a damped oscillation (the complex pole
pair of Fig. 5). A simulated trace adds two things the paper's model does not
have: first-order integration error, and the ringing of the light node masses
at their own frequency 1/dt rad/s (rig.model.builder.node_masses), which semi-implicit
Euler samples at pi/3 rad per step, 6 samples per period. The ringing is a few
tenths of a per cent of an elastic load's force (1.6 % for 1000 g/mm at
dt = 1e-4 s), but being that fast its slope is as large as the twitch's own.
So every feature is measured on a low-passed copy of the trace:

* the low-pass is a linear-phase FIR filter (Kaiser window, 120 dB): periods
  longer than 1.6 times the cut-off pass with a gain of 1 +- 1e-6, so the
  peak is as accurate as on the raw samples; the ringing, and anything faster
  than ``min_period_s``, is attenuated to 1e-6. A linear filter keeps every
  exponential e^(p t) of the trace with its pole p;
* an oscillation is reported only where the trace shows one: after the main
  peak, a minimum of dy/dt followed by a maximum, each confirmed by a swing
  back larger than ``threshold``. A twitch whose poles are all real (elastic
  or isometric loads, an overdamped mass) cannot do that: its G(s) (Eq. 7)
  has a constant numerator, so its impulse response is a Polya frequency
  density, whose derivative has a single extremum after the peak;
* the period is 2 pi/|Im p| of the damped pole pair found in the trace by
  the matrix-pencil method (Hua & Sarkar 1990), which fits the sum of
  exponentials without a starting guess. The spacing of the extrema is no
  substitute: the decaying active state tilts them (Table-1 mean muscle,
  1500 g on 66 g/mm: maxima of the force 5 % closer than the period, minima
  5 % further apart).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from rig.errors import ParameterError

#: Periods shorter than this many samples are always removed: the node-mass
#: ringing of a simulated trace has 6.
MIN_STOP_PERIOD_SAMPLES = 7.0
#: Low-pass: passband edge at this factor times the stop period; stopband
#: and passband ripple 1e-6 (120 dB).
PASS_OVER_STOP_PERIOD = 1.6
LOWPASS_ATTENUATION_DB = 120.0
#: Matrix pencil: at most this many points after decimation, a pencil
#: parameter (Hankel columns) of at most this many, and this many exponentials;
#: singular values below this fraction of the largest are noise.
PENCIL_POINTS = 400
PENCIL_MAX_COLUMNS = 40
PENCIL_MAX_MODES = 12
PENCIL_RANK_TOL = 1e-10
#: Samples per period of the oscillation after decimation (at most: fewer
#: where the record would otherwise leave under PENCIL_MIN_POINTS), and the
#: fewest points the pencil is run on (a pair of modes plus a few slow ones).
PENCIL_SAMPLES_PER_PERIOD = 16
PENCIL_MIN_POINTS = 40
PENCIL_FEWEST_POINTS = 12
#: The pencil's pair is taken when its period is within this factor of the
#: estimate from the spacing of the extrema (which the tilt moves by ~5 %).
PENCIL_MATCH_FACTOR = 1.5
#: Gaussian anti-alias kernels before decimation are cut at this many sigma.
KERNEL_HALF_WIDTH_SIGMA = 6.0


def lowpass_kernel(sample_interval_s: float, min_period_s: float) -> np.ndarray:
    """Linear-phase FIR low-pass (odd length, DC gain 1) for a trace sampled at h.

    Periods up to ``max(min_period_s, 7 h)`` are stopped (gain < 1e-6),
    periods above 1.6 times that pass with gain 1 +- 1e-6 (Kaiser window,
    :func:`scipy.signal.kaiserord`).
    """
    h = sample_interval_s
    stop = max(min_period_s, MIN_STOP_PERIOD_SAMPLES * h)
    th_s = 2.0 * math.pi * h / stop                  # rad per sample
    th_p = th_s / PASS_OVER_STOP_PERIOD
    n, beta = scipy.signal.kaiserord(LOWPASS_ATTENUATION_DB, (th_s - th_p) / math.pi)
    n |= 1                                           # odd: a centred, zero-phase kernel
    return scipy.signal.firwin(n, 0.5 * (th_s + th_p) / math.pi, window=("kaiser", beta))


def _gaussian_kernel(sigma: float) -> np.ndarray:
    """Sampled Gaussian (sum 1) of ``sigma`` samples, half width 6 sigma."""
    half = int(math.ceil(KERNEL_HALF_WIDTH_SIGMA * sigma))
    k = np.arange(-half, half + 1, dtype=float)
    g = np.exp(-0.5 * (k / sigma) ** 2)
    return g / g.sum()


def _filter(z: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Centred convolution of z with an odd-length kernel.

    z is extended at both ends by odd reflection about its end samples (as
    :func:`scipy.signal.filtfilt` pads), which continues its value and slope:
    the kink of a twitch that starts with a finite slope (an elastic or
    isometric load) becomes a jump in curvature only, too small to ripple.
    """
    half = kernel.size // 2
    padded = np.pad(z, half, mode="reflect", reflect_type="odd")
    return scipy.signal.fftconvolve(padded, kernel, mode="valid")


def _parabolic(t: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """Vertex (time, value) of the parabola through samples i-1, i, i+1."""
    if i <= 0 or i >= y.size - 1:
        return float(t[i]), float(y[i])
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    curv = y0 - 2.0 * y1 + y2
    if curv == 0.0:
        return float(t[i]), float(y1)
    d = 0.5 * (y0 - y2) / curv          # offset in samples, |d| <= 0.5 at a true extremum
    return float(t[i] + d * (t[i + 1] - t[i])), float(y1 - 0.25 * (y0 - y2) * d)


def _zigzag(y: np.ndarray, start: int, stop: int, threshold: float) -> list[int]:
    """Indices of alternating extrema in y[start+1:stop] (a minimum first), each
    confirmed by a later swing back of more than ``threshold``."""
    found, looking_for_min, cand = [], True, start + 1
    for k in range(start + 1, stop):
        if looking_for_min:
            if y[k] < y[cand]:
                cand = k
            elif y[k] > y[cand] + threshold:
                found.append(cand)
                looking_for_min, cand = False, k
        else:
            if y[k] > y[cand]:
                cand = k
            elif y[k] < y[cand] - threshold:
                found.append(cand)
                looking_for_min, cand = True, k
    return found


def matrix_pencil_poles(x: np.ndarray, h: float, max_modes: int = PENCIL_MAX_MODES,
                        rank_tol: float = PENCIL_RANK_TOL) -> tuple[np.ndarray, np.ndarray]:
    """Poles (1/s) and complex amplitudes of a sum of exponentials sampled at interval h (s).

    Hua & Sarkar's matrix pencil: the Hankel matrix of the samples has rank
    equal to the number of exponentials; its leading right singular vectors,
    shifted by one sample, are related by a matrix whose eigenvalues are
    z_k = exp(p_k h). The number of modes is the number of singular values
    above ``rank_tol`` times the largest (at most ``max_modes``). Amplitudes
    a_k (x_n = sum a_k z_k^n) by linear least squares.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    L = min(n // 3, PENCIL_MAX_COLUMNS)
    if L < 2:
        return np.array([], dtype=complex), np.array([], dtype=complex)
    Y = np.lib.stride_tricks.sliding_window_view(x, L + 1)      # (n - L) x (L + 1) Hankel
    _, sv, vh = np.linalg.svd(Y, full_matrices=False)
    if sv[0] == 0.0:
        return np.array([], dtype=complex), np.array([], dtype=complex)
    M = int(min(max_modes, np.count_nonzero(sv > rank_tol * sv[0]), L))
    V = vh[:M].conj().T                                          # (L + 1) x M
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    z = z[np.abs(z) > 0]
    Z = z[None, :] ** np.arange(n)[:, None]
    amp = np.linalg.lstsq(Z, x.astype(complex), rcond=None)[0]
    return np.log(z) / h, amp


def _pencil_period(zf: np.ndarray, h: float, skip: int, rough_period: float,
                   min_period_s: float) -> float | None:
    """Period (s) of the trace's damped pole pair nearest ``rough_period``, or None.

    ``zf`` is the low-passed trace and ``skip`` the number of samples at each
    end that its kernel draws from the padding. The trace is decimated to
    about 16 samples per period (after a Gaussian anti-alias of sigma = the
    decimation factor, which, being linear, keeps the poles) and handed to
    :func:`matrix_pencil_poles`; among the decaying pairs slower than
    ``min_period_s`` and within a factor 1.5 of ``rough_period`` the one with
    the most energy over the window is taken.
    """
    usable = zf.size - 2 * skip - 2
    # about 16 samples per period, but at least PENCIL_MIN_POINTS left after the
    # Gaussian's own edges (6 sigma = 6 q samples at each end)
    q = max(1, min(int(rough_period / (PENCIL_SAMPLES_PER_PERIOD * h)),
                   int(usable / (PENCIL_MIN_POINTS + 12))))
    x, first, last = zf, skip + 2, zf.size - 1 - skip       # +2: past the stimulus step
    if q > 1:
        g = _gaussian_kernel(float(q))
        x = _filter(zf, g)
        first, last = first + g.size // 2, last - g.size // 2
    last = min(last, first + q * (PENCIL_POINTS - 1))
    if last - first < (PENCIL_FEWEST_POINTS - 1) * q:
        return None
    x = x[first:last + 1:q]
    hd = q * h
    p, amp = matrix_pencil_poles(x, hd)
    if p.size == 0:
        return None
    mag = np.abs(np.exp(p * hd))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        energy = np.abs(amp) ** 2 * np.where(np.isclose(mag, 1.0), float(x.size),
                                             (1.0 - mag ** (2 * x.size)) / (1.0 - mag ** 2))
    ok = (p.imag > 0) & (p.real < 0)
    ok &= 2.0 * math.pi / np.where(ok, p.imag, 1.0) >= max(min_period_s, 4.0 * hd)
    periods = 2.0 * math.pi / p.imag[ok]
    near = np.abs(np.log(periods / rough_period)) <= math.log(PENCIL_MATCH_FACTOR)
    if not near.any():
        return None
    return float(periods[near][np.argmax(energy[ok][near])])


def twitch_features(t, y, threshold: float = 1e-3, min_period_s: float = 1e-3) -> dict:
    """Peak, time to peak and oscillation period of a sampled twitch.

    Parameters
    ----------
    t : 1-D array, s
        Uniformly spaced sample times, from the stimulus on.
    y : 1-D array
        The twitch (force in N, or length in m); its largest |y| is the main
        peak.
    threshold : float
        Smallest swing between successive extrema of the low-passed dy/dt
        that counts as an oscillation, as a fraction of its largest |dy/dt|
        (rejects round-off and integration ripple).
    min_period_s : float
        Oscillations faster than this are removed, s (and the low-pass
        removes periods of fewer than 7 samples whatever this is, so the
        6-sample node-mass ringing of a simulated trace never counts).

    Returns
    -------
    dict
        ``peak`` (signed, unit of y) and ``time_to_peak_s`` (s): the vertex
        of the parabola through the three low-passed samples around the
        largest |y|; ``oscillation_period_s`` (s): 2 pi/|Im p| of the
        trace's damped pole pair (matrix pencil), or None where the trace
        shows no oscillation (see the module docstring) or is too short past
        the filter's edges (about 10 ms at each end, for the default
        ``min_period_s``) to fit one.

    Raises
    ------
    ParameterError
        For arrays of different shapes or fewer than 3 samples, non-uniform
        or non-increasing t, non-finite samples, or min_period_s <= 0.

    Notes
    -----
    Exact for a sum of exponentials (the pencil fits them exactly; a
    simulated trace is one, the engine being linear). The None-for-real-poles
    argument needs a transfer function with a constant numerator (G, Eq. 7,
    and X, Eq. 5); the muscle's own force F (Eq. 21) has zeros and may dip
    below its final decay without oscillating.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 0.6, 1e-4)
    >>> y = np.exp(-15 * t) * np.sin(2 * np.pi * t / 0.07)
    >>> round(twitch_features(t, y)["oscillation_period_s"], 9)
    0.07
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size < 3:
        raise ParameterError("t and y must be 1-D arrays of equal length >= 3")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ParameterError("t and y must be finite (no NaN or inf samples)")
    h = float(t[1] - t[0])
    if not h > 0 or not np.allclose(np.diff(t), h, rtol=1e-6, atol=0.0):
        raise ParameterError("t must be uniformly spaced and increasing (s)")
    if not min_period_s > 0:
        raise ParameterError(f"min_period_s = {min_period_s!r} s is out of range: must be > 0")
    ker = lowpass_kernel(h, min_period_s)
    skip = ker.size // 2
    yf = _filter(y, ker)
    ip = int(np.argmax(np.abs(yf)))
    sign = 1.0 if yf[ip] >= 0 else -1.0
    zf = sign * yf                              # the main peak becomes a maximum
    tp, zp = _parabolic(t, zf, ip)
    dz = np.gradient(zf, h)
    stop = zf.size - skip                       # beyond it the kernel sees the padding
    ext = _zigzag(dz, ip, stop, threshold * float(np.max(np.abs(dz[:stop]))))
    period = None
    if len(ext) >= 2:
        times = np.array([_parabolic(t, dz, k)[0] for k in ext])
        rough = 2.0 * float(np.mean(np.diff(times)))     # extrema of dy/dt: half a period apart
        period = _pencil_period(zf, h, skip, rough, min_period_s)
    return {"peak": sign * zp, "time_to_peak_s": tp, "oscillation_period_s": period}

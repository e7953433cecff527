"""The muscle under an imposed length (the lever's length mode), in closed form.

Bawa, Mannard & Stein (1976), Eq. (1) with the whole-muscle length x(t) given
by the lever instead of by the load's Eq. (2). SI throughout (N, m, s).

Derivation
----------
Notation of /work/shared/paper/EQUATIONS.md: x1 is the length change of the
parallel group (kp, B and the active state, the contractile node), x2 that of
the series spring ki, x = x1 + x2 that of the whole muscle; lengthening is
positive. The active state is A(t) = C sum_k e^(-beta (t - t_k)) over the
stimuli t_k <= t, i.e. A(s) = C U(s)/(s + beta) with U the train in impulses
(U(s) = sum_k e^(-s t_k)). The force on the lever is the series spring's
tension F = ki x2 = ki (x - x1) (Eq. 20's f).

Eq. (1), kp x1 + B x1' + A = ki x2 = ki (x - x1), with x imposed, is one
first-order equation for x1::

    B x1' + (kp + ki) x1 = ki x - A,          x1' = -alpha x1 + (ki/B) x - A/B

with alpha = (kp + ki)/B, Eq. (11)'s isometric rate. From rest (x1(0) = 0),
X1 = (ki X - A)/(B s + kp + ki), and F = ki (X - X1) gives

    F(s) = Hx(s) X(s) + Hu(s) U(s),
    Hx(s) = ki (B s + kp)/(B s + kp + ki) = ki - (ki^2/B)/(s + alpha),
    Hu(s) = ki C / ((s + beta)(B s + kp + ki)).

This is the issue's formula, term for term: Hx is the series spring ki in
series with the parallel spring and dashpot (kp + B s); Hu is the isometric
twitch of Eq. (8) as ke -> inf (rig.theory.closed_form.tf_G of
``Load.isometric()``), so holding x = 0 on the lever is the isometric rig.
Hx(0) = ki kp/(ki + kp), Eq. (16)'s k; Hx(inf) = ki (the dashpot locks, the
series spring alone is felt). Units: Hx in N/m, Hu in N*s per impulse.

Time domain (exact, all from the impulse responses ki delta(t) - (ki^2/B) e^(-alpha t)
of Hx and (ki C/B) E(alpha, beta, t) of Hu, E(a, b, t) = int_0^t e^(-a(t-s)) e^(-b s) ds
= t e^(-min(a,b) t) phi1(|a - b| t), phi1(z) = (1 - e^-z)/z, which needs no
special case at alpha = beta):

* sine from rest, x = A sin(w tau), tau = t - t0 >= 0:
  F = ki A sin(w tau) - (ki^2 A/B) [alpha sin(w tau) - w cos(w tau) + w e^(-alpha tau)]
  / (alpha^2 + w^2) (the last term is the start transient);
* ramp from rest, x = v tau: F = v [k tau + (ki/(ki + kp))^2 B (1 - e^(-alpha tau))],
  k of Eq. (16) (a series of ki and the dashpot B feels B (ki/(ki+kp))^2 at steady velocity);
* any x sampled at t_0 < t_1 < ...: with y' = -alpha y + x (y = B x1_x/ki), x linear
  on each interval of length h, z = alpha h,
  y_{j+1} = e^-z y_j + h phi1(z) x_j + h phi2(z) (x_{j+1} - x_j), phi2(z) = (z - 1 + e^-z)/z^2,
  the exact solution of the first-order state equation of Hx under a first-order hold.
  F_x = ki (x - (ki/B) y). The muscle rests at x = 0 before t_0; a nonzero x_0 is a
  step at t_0 (F jumps by ki x_0, Hx(inf) = ki);
* the stimulus part: between stimuli, the state (a, x1_u) moves in closed form
  (a e^(-beta tau), x1_u e^(-alpha tau) - (C/B) a E(alpha, beta, tau)); each stimulus
  adds 1 to a. F_u = -ki x1_u; it is exact at any sample times, on or off the stimuli.

Work per cycle (steady state of x = A sin(w (t - t0)), w = 2 pi f, W = -closed
integral of F dx, positive when the muscle does work on the lever): for
F = Re(F1 e^(iwt)), x = Re(X1 e^(iwt)), the integral of F x' over one period is
pi Im(F1 conj(X1)). The passive part has F1 = Hx(iw) X1, so

    W_x = -pi A^2 Im Hx(iw) = -pi A^2 ki^2 B w / ((kp + ki)^2 + B^2 w^2)  < 0

(a passive visco-elastic element absorbs work). A stimulus train repeated each
cycle at offsets o_j from the cycle's start has the fundamental
(1/T) sum_j e^(-iw o_j) e^(iw (t - t0)); with X1 = -iA,

    W_u = -2 pi A f Re[Hu(iw) sum_j e^(-iw o_j)]

(only the fundamental of F does work on a sinusoidal length). W = W_x + W_u.

Examples
--------
>>> from rig.model.params import preset
>>> m = preset("plantaris")
>>> bool(abs(Hx(m, 0.0) - m.ki * m.kp / (m.ki + m.kp)) < 1e-9 * m.ki)
True
>>> passive_cycle_work(m, 1e-3, 5.0) < 0
True
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from rig.errors import ParameterError, check_range
from rig.model.params import Muscle
from rig.theory.closed_form import alpha_isometric, evaluate

__all__ = ["alpha_isometric", "tf_Hx", "tf_Hu", "Hx", "Hu", "force_sine", "force_ramp",
           "force_impulses", "force_imposed", "passive_cycle_work", "active_cycle_work",
           "cycle_work", "trace_work", "trace_cycle_works"]

#: Below this |z| phi2 uses its Taylor series (its direct form loses ~eps/z^2).
_PHI2_SERIES = 1e-2


# --------------------------------------------------------------------------- helpers

def _finite(name: str, value, unit: str) -> float:
    """A finite real number (of either sign), else ParameterError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number; allowed: a finite "
                             f"number in {unit}", arguments=(name,)) from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} = {v:g} {unit} is out of range; allowed: a finite "
                             f"number in {unit}", arguments=(name,))
    return v


def _times(name: str, t, *, strict: bool) -> np.ndarray:
    """A 1-D finite array of times, s, increasing (strictly when ``strict``)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ParameterError(f"{name} must be a 1-D array of finite times in s",
                             arguments=(name,))
    d = np.diff(t)
    if np.any(d <= 0) if strict else np.any(d < 0):
        raise ParameterError(f"{name} must be {'strictly ' if strict else ''}increasing "
                             "(times in s)", arguments=(name,))
    return t


def _phi1(z):
    """(1 - e^-z)/z, with the value 1 at z = 0 (vectorised)."""
    z = np.asarray(z, dtype=float)
    out = np.ones_like(z)
    nz = z != 0.0
    out[nz] = -np.expm1(-z[nz]) / z[nz]
    return out


def _phi2(z):
    """(z - 1 + e^-z)/z^2, with its Taylor series near 0 (value 1/2 at z = 0)."""
    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    small = np.abs(z) < _PHI2_SERIES
    zs = z[small]
    out[small] = 0.5 - zs / 6.0 + zs**2 / 24.0 - zs**3 / 120.0 + zs**4 / 720.0
    zl = z[~small]
    out[~small] = (zl + np.expm1(-zl)) / zl**2
    return out


def _E(a: float, b: float, tau):
    """int_0^tau e^(-a(tau-s)) e^(-b s) ds for tau >= 0: the cascade of two first-order lags."""
    tau = np.asarray(tau, dtype=float)
    return tau * np.exp(-min(a, b) * tau) * _phi1(abs(a - b) * tau)


# --------------------------------------------------------------------------- transfer functions

def tf_Hx(muscle: Muscle) -> tuple[np.ndarray, np.ndarray]:
    """Force per imposed length, Hx = ki (B s + kp)/(B s + kp + ki), as ``(num, den)``, N/m."""
    ki, kp, B = muscle.ki, muscle.kp, muscle.B
    return np.array([ki * B, ki * kp]), np.array([B, kp + ki])


def tf_Hu(muscle: Muscle) -> tuple[np.ndarray, np.ndarray]:
    """Force per stimulus at fixed length, Hu = ki C/((s + beta)(B s + kp + ki)), N*s per impulse.

    The isometric twitch: the ke -> inf limit of Eq. (8).
    """
    return (np.array([muscle.ki * muscle.C]),
            np.polymul([1.0, muscle.beta], [muscle.B, muscle.kp + muscle.ki]))


def Hx(muscle: Muscle, s) -> np.ndarray:
    """Hx at complex s (1/s; s = 2j pi f for the dynamic stiffness), N/m."""
    return evaluate(tf_Hx(muscle), s)


def Hu(muscle: Muscle, s) -> np.ndarray:
    """Hu at complex s (1/s), N*s per impulse."""
    return evaluate(tf_Hu(muscle), s)


# --------------------------------------------------------------------------- time domain

def force_impulses(muscle: Muscle, stimulus_times_s, t) -> np.ndarray:
    """Force at fixed length for a stimulus train: Hu's impulse responses superposed, N.

    Exact at any sample times ``t`` (s, non-decreasing); stimuli (s, any
    order, a repeated time is that many impulses) need not lie on the samples.
    Cost: one closed-form update per stimulus, vectorised over the samples
    between stimuli.

    Examples
    --------
    >>> from rig.model.params import preset
    >>> F = force_impulses(preset("plantaris"), [0.0], [0.0, 0.05])   # one twitch
    >>> bool(F[0] == 0.0 and F[1] > 0.0)
    True
    """
    t = _times("t", t, strict=False)
    stim = _times("stimulus_times_s", np.sort(np.ravel(np.asarray(stimulus_times_s,
                                                                  dtype=float))), strict=False)
    ki, B, C, beta = muscle.ki, muscle.B, muscle.C, muscle.beta
    alpha = alpha_isometric(muscle)
    out = np.zeros_like(t)
    first = np.searchsorted(t, stim, side="left")     # first sample at or after each stimulus
    a, x1 = 0.0, 0.0                                   # state just after the stimulus at ts
    for k, ts in enumerate(stim):
        if k:                                          # move the state from stim[k-1] to ts
            tau = ts - stim[k - 1]
            x1 = x1 * math.exp(-alpha * tau) - (C / B) * a * float(_E(alpha, beta, tau))
            a *= math.exp(-beta * tau)
        a += 1.0
        stop = first[k + 1] if k + 1 < stim.size else t.size
        tau = t[first[k]:stop] - ts
        out[first[k]:stop] = -ki * (x1 * np.exp(-alpha * tau) - (C / B) * a * _E(alpha, beta, tau))
    return out


def _with_stimuli(muscle: Muscle, force: np.ndarray, stimulus_times_s, t) -> np.ndarray:
    if stimulus_times_s is None or np.size(stimulus_times_s) == 0:
        return force
    return force + force_impulses(muscle, stimulus_times_s, t)


def force_sine(muscle: Muscle, amplitude_m: float, frequency_hz: float, t, t0: float = 0.0,
               stimulus_times_s=()) -> np.ndarray:
    """Force from rest for x = A sin(2 pi f (t - t0)) from t0 on (x = 0 before), N.

    Includes the start transient (see the module docstring); ``stimulus_times_s``
    (s) adds :func:`force_impulses`. ``amplitude_m`` in m (lengthening first when
    > 0), ``frequency_hz`` in Hz (> 0), ``t`` and ``t0`` in s.
    """
    A = _finite("amplitude_m", amplitude_m, "m")
    f = check_range("frequency_hz", frequency_hz, "Hz")
    t0 = _finite("t0", t0, "s")
    t = _times("t", t, strict=False)
    ki, B = muscle.ki, muscle.B
    alpha, w = alpha_isometric(muscle), 2.0 * math.pi * f
    tau = np.maximum(t - t0, 0.0)
    y = (alpha * np.sin(w * tau) - w * np.cos(w * tau) + w * np.exp(-alpha * tau)) / (
        alpha**2 + w**2)
    force = np.where(t >= t0, ki * A * np.sin(w * tau) - (ki**2 / B) * A * y, 0.0)
    return _with_stimuli(muscle, force, stimulus_times_s, t)


def force_ramp(muscle: Muscle, velocity_m_per_s: float, t, t0: float = 0.0,
               stimulus_times_s=()) -> np.ndarray:
    """Force from rest for x = v (t - t0) from t0 on (x = 0 before), N.

    F = v [k tau + (ki/(ki+kp))^2 B (1 - e^(-alpha tau))], k of Eq. (16);
    ``velocity_m_per_s`` in m/s (shortening < 0); ``stimulus_times_s`` (s) adds
    :func:`force_impulses`.
    """
    v = _finite("velocity_m_per_s", velocity_m_per_s, "m/s")
    t0 = _finite("t0", t0, "s")
    t = _times("t", t, strict=False)
    ki, kp, B = muscle.ki, muscle.kp, muscle.B
    tau = np.maximum(t - t0, 0.0)
    k = ki * kp / (ki + kp)
    force = v * (k * tau - (ki / (ki + kp))**2 * B * np.expm1(-alpha_isometric(muscle) * tau))
    return _with_stimuli(muscle, np.where(t >= t0, force, 0.0), stimulus_times_s, t)


def force_imposed(muscle: Muscle, t, x, stimulus_times_s=()) -> np.ndarray:
    """Force for an arbitrary imposed length, exact for x linear between the samples, N.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    t : 1-D array, s
        Strictly increasing sample times; the muscle rests at x = 0 before t[0]
        (a nonzero x[0] is a step there).
    x : 1-D array (m) of the same length, or a callable x(t) -> m
        The imposed whole-muscle length change (lengthening > 0), taken as
        linear between the samples (a first-order hold).
    stimulus_times_s : array, s, optional
        Stimuli, anywhere (their part is exact at any time, :func:`force_impulses`).

    Returns
    -------
    numpy.ndarray
        F = ki x2 at each t, N (the exact discrete solution of Hx's first-order
        state equation, see the module docstring, plus the stimulus part).
    """
    t = _times("t", t, strict=True)
    xs = np.asarray(x(t) if callable(x) else x, dtype=float)
    if xs.shape != t.shape or not np.all(np.isfinite(xs)):
        raise ParameterError(f"x must be finite lengths in m, one per sample of t "
                             f"({t.size}); got shape {xs.shape}", arguments=("x",))
    ki, B = muscle.ki, muscle.B
    alpha = alpha_isometric(muscle)
    y = np.zeros_like(t)
    if t.size > 1:
        h = np.diff(t)
        z = alpha * h
        decay = np.exp(-z)
        drive = h * _phi1(z) * xs[:-1] + h * _phi2(z) * np.diff(xs)   # y_{j+1} - e^-z y_j
        if np.allclose(h, h[0], rtol=1e-12, atol=0.0):
            y[1:] = scipy.signal.lfilter([1.0], [1.0, -decay[0]], drive)
        else:
            for j in range(h.size):
                y[j + 1] = decay[j] * y[j] + drive[j]
    return _with_stimuli(muscle, ki * (xs - (ki / B) * y), stimulus_times_s, t)


# --------------------------------------------------------------------------- work per cycle

def passive_cycle_work(muscle: Muscle, amplitude_m: float, frequency_hz: float) -> float:
    """Steady-state work per cycle of x = A sin(2 pi f t) without stimuli, J.

    W_x = -pi A^2 Im Hx(2j pi f) < 0: the passive muscle absorbs work
    (W = -closed integral of F dx, positive when the muscle works on the lever).
    """
    A = _finite("amplitude_m", amplitude_m, "m")
    f = check_range("frequency_hz", frequency_hz, "Hz")
    return float(-math.pi * A**2 * Hx(muscle, 2j * math.pi * f).imag)


def active_cycle_work(muscle: Muscle, amplitude_m: float, frequency_hz: float,
                      stimulus_offsets_s) -> float:
    """Steady-state work per cycle of a stimulus train repeated every cycle, J.

    W_u = -2 pi A f Re[Hu(2j pi f) sum_j e^(-2j pi f o_j)], with o_j (s) the
    stimuli's times from each cycle's start (x = A sin(2 pi f (t - t0)) rising
    through 0 there); an offset and the same offset plus whole periods are
    the same stimulus of the periodic train.
    """
    A = _finite("amplitude_m", amplitude_m, "m")
    f = check_range("frequency_hz", frequency_hz, "Hz")
    o = np.atleast_1d(np.asarray(stimulus_offsets_s, dtype=float))
    if o.ndim != 1 or not np.all(np.isfinite(o)):
        raise ParameterError("stimulus_offsets_s must be a 1-D array of finite times in s",
                             arguments=("stimulus_offsets_s",))
    w = 2.0 * math.pi * f
    phasor = np.sum(np.exp(-1j * w * o))
    return float(-2.0 * math.pi * A * f * (Hu(muscle, 1j * w) * phasor).real)


def cycle_work(muscle: Muscle, amplitude_m: float, frequency_hz: float,
               stimulus_offsets_s=()) -> float:
    """Steady-state work per cycle, passive plus stimulated (W_x + W_u), J."""
    w = passive_cycle_work(muscle, amplitude_m, frequency_hz)
    if np.size(stimulus_offsets_s):
        w += active_cycle_work(muscle, amplitude_m, frequency_hz, stimulus_offsets_s)
    return w


def trace_work(x_m, force_N) -> float:
    """-integral of F dx along a sampled trace (trapezoids), J: the numerical check."""
    x = np.asarray(x_m, dtype=float)
    F = np.asarray(force_N, dtype=float)
    if x.shape != F.shape or x.ndim != 1:
        raise ParameterError(f"x_m and force_N must be 1-D of one length; got {x.shape} and "
                             f"{F.shape}", arguments=("x_m", "force_N"))
    return float(-np.sum(0.5 * (F[1:] + F[:-1]) * np.diff(x)))


def trace_cycle_works(t, x_m, force_N, frequency_hz: float, t0: float = 0.0) -> np.ndarray:
    """Work of each whole cycle in a trace, J: cycle n (from 1) spans [t0 + (n-1)/f, t0 + n/f].

    Element i is cycle i + 1; only whole cycles inside the trace count. The
    cycle boundaries are added to the samples by linear interpolation of x and
    F, then :func:`trace_work` integrates each cycle (t0 >= t[0], s).
    """
    t = _times("t", t, strict=True)
    x = np.asarray(x_m, dtype=float)
    F = np.asarray(force_N, dtype=float)
    if x.shape != t.shape or F.shape != t.shape:
        raise ParameterError("x_m and force_N must have one value per sample of t",
                             arguments=("x_m", "force_N"))
    f = check_range("frequency_hz", frequency_hz, "Hz")
    t0 = _finite("t0", t0, "s")
    if t0 < t[0] - 1e-12 * max(1.0, abs(t[0])):
        raise ParameterError(f"t0 = {t0:g} s is before the trace's first sample "
                             f"({t[0]:g} s); allowed: t0 >= t[0]", arguments=("t0",))
    works = []
    for n in range(math.floor((t[-1] - t0) * f + 1e-9)):   # whole cycles only
        a, b = t0 + n / f, t0 + (n + 1) / f
        inside = (t > a) & (t < b)
        tt = np.concatenate([[a], t[inside], [b]])
        works.append(trace_work(np.interp(tt, t, x), np.interp(tt, t, F)))
    return np.asarray(works)

"""The paper's closed-form theory, as plain functions of (muscle, load) in SI.

Bawa, Mannard & Stein (1976), Eqs. (4)-(22). Everything is in N, m, s, kg.
A transfer function is a pair ``(num, den)`` of numpy polynomial coefficient
arrays, highest power of s first. G and F (forces) are in N*s per impulse,
X (muscle length) in m*s per impulse: read as Laplace transforms they are the
response to one stimulus; read at s = 2j*pi*f they are the frequency response
to a stimulus train (impulses per second).

Isometric loads (``ke = inf``) have no finite P(s); there G = F is the limit
of Eq. (8) as ke -> inf, ki*C / ((s + beta)(B s + kp + ki)), and X = 0.

One convention: a function whose equation depends on the load takes
``(muscle, load, ...)`` with a :class:`~rig.model.params.Load` (its ``ke``,
``M`` and ``D`` as the equation needs them). The few whose equation fixes the
load take the muscle alone: Eq. (11) (isometric), Eq. (12) (ke = ki), Eq. (16)
(no load) and Eq. (18) (ke -> 0).

Examples
--------
>>> from rig.model.params import Load, preset
>>> muscle = preset("plantaris")
>>> round(alpha(muscle, Load.isometric()), 2)   # Eq. (11), 1/s
75.61
>>> bool(abs(G(muscle, Load.isometric(), 0.0) - G0(muscle, Load.isometric())) < 1e-12)
True
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.optimize

from rig.errors import ParameterError, check_range
from rig.model.params import Load, Muscle

SIGNALS = ("g", "f", "x")


def _trim(c) -> np.ndarray:
    """Drop leading zero coefficients; the zero polynomial stays ``[0.0]``."""
    c = np.trim_zeros(np.atleast_1d(np.asarray(c, dtype=float)), "f")
    return c if c.size else np.array([0.0])


def _s_plus_beta(muscle: Muscle) -> np.ndarray:
    """Denominator of the active state A(s) = C/(s + beta)."""
    return np.array([1.0, muscle.beta])


def _check_load(load) -> Load:
    """The load itself; a bare number (the old ``ke`` argument) is refused by name."""
    if not isinstance(load, Load):
        raise TypeError(f"load = {load!r} ({type(load).__name__}) is not a Load: the closed "
                        "form takes (muscle, load, ...); allowed: a rig.Load, e.g. "
                        "Load(ke=...) in N/m or Load.isometric()")
    return load


def _check_signal(signal: str) -> str:
    if signal not in SIGNALS:
        raise ParameterError(f"signal = {signal!r} is not allowed; allowed: 'g', 'f', 'x'")
    return signal


# --------------------------------------------------------------------------- Eqs. (4)-(8), (21)

def P_coefficients(muscle: Muscle, load: Load) -> np.ndarray:
    """Coefficients of the characteristic cubic P(s) of Eq. (4), highest power first.

    P(s) = M B s^3 + [M(ki+kp) + D B] s^2 + [D(ki+kp) + B(ki+ke)] s
    + (kp ki + kp ke + ki ke), in N/m * N/m (constant term). Leading zeros are
    trimmed (M = 0 gives a quadratic, M = D = 0 a line, as in Eq. 8).

    Raises
    ------
    ParameterError
        For an isometric load (ke = inf); use :func:`tf_G` for that case.
    """
    if load.is_isometric:
        raise ParameterError("ke = inf N/m (isometric) has no finite P(s) of Eq. (4); "
                             "tf_G/tf_F handle the isometric limit separately")
    ki, kp, B = muscle.ki, muscle.kp, muscle.B
    ke, M, D = load.ke, load.M, load.D
    return _trim([M * B, M * (ki + kp) + D * B, D * (ki + kp) + B * (ki + ke),
                  kp * ki + kp * ke + ki * ke])


def _isometric_den(muscle: Muscle) -> np.ndarray:
    return np.polymul(_s_plus_beta(muscle), [muscle.B, muscle.kp + muscle.ki])


def _den(muscle: Muscle, load: Load) -> np.ndarray:
    return np.polymul(_s_plus_beta(muscle), P_coefficients(muscle, load))


def tf_X(muscle: Muscle, load: Load) -> tuple[np.ndarray, np.ndarray]:
    """Muscle length per stimulus, Eq. (5): X = -ki C / ((s+beta) P(s)), m*s per impulse.

    Isometric: X = 0 (``num = [0.0]``) over the denominator of the isometric G.
    """
    if load.is_isometric:
        return np.array([0.0]), _isometric_den(muscle)
    return np.array([-muscle.ki * muscle.C]), _den(muscle, load)


def tf_G(muscle: Muscle, load: Load) -> tuple[np.ndarray, np.ndarray]:
    """Transducer force per stimulus, Eq. (7) (Eq. 8 when elastic), N*s per impulse.

    G = ke ki C / ((s+beta) P(s)); with M = D = 0, P is Eq. (8)'s
    B(ki+ke) s + kp(ki+ke) + ki ke. Isometric: ki C / ((s+beta)(B s + kp + ki)).
    """
    if load.is_isometric:
        return np.array([muscle.ki * muscle.C]), _isometric_den(muscle)
    return _trim([load.ke * muscle.ki * muscle.C]), _den(muscle, load)


def tf_F(muscle: Muscle, load: Load) -> tuple[np.ndarray, np.ndarray]:
    """Force the muscle produces per stimulus, Eq. (21), N*s per impulse.

    F = ki C (M s^2 + D s + ke) / ((s+beta) P(s)). Isometric: equal to G.
    """
    if load.is_isometric:
        return tf_G(muscle, load)
    num = muscle.ki * muscle.C * np.array([load.M, load.D, load.ke])
    return _trim(num), _den(muscle, load)


def evaluate(tf: tuple, s) -> np.ndarray:
    """Evaluate a ``(num, den)`` pair at complex s (scalar or array, 1/s)."""
    num, den = tf
    s = np.asarray(s, dtype=complex)
    return np.polyval(num, s) / np.polyval(den, s)


def G(muscle: Muscle, load: Load, s) -> np.ndarray:
    """Eq. (7) at complex s, N*s per impulse (s = 2j*pi*f for a frequency response)."""
    return evaluate(tf_G(muscle, load), s)


def F(muscle: Muscle, load: Load, s) -> np.ndarray:
    """Eq. (21) at complex s, N*s per impulse."""
    return evaluate(tf_F(muscle, load), s)


def X(muscle: Muscle, load: Load, s) -> np.ndarray:
    """Eq. (5) at complex s, m*s per impulse (negative: shortening)."""
    return evaluate(tf_X(muscle, load), s)


# --------------------------------------------------------------------------- Eqs. (9)-(19), (22)

def alpha(muscle: Muscle, load: Load) -> float:
    """Visco-elastic rate constant, Eq. (9): [kp + ki ke/(ki+ke)]/B, 1/s (ke = inf: Eq. 11).

    Only the load's ``ke`` (N/m) enters: Eq. (9) is the elastic load's rate.
    """
    ke = _check_load(load).ke
    if load.is_isometric:
        return alpha_isometric(muscle)
    return (muscle.kp + muscle.ki * ke / (muscle.ki + ke)) / muscle.B


def alpha_weak_spring(muscle: Muscle, load: Load) -> float:
    """Eq. (10), the ke -> 0 form of Eq. (9): (kp + ke)/B, 1/s (the load's ``ke``, N/m)."""
    return (muscle.kp + _check_load(load).ke) / muscle.B


def alpha_isometric(muscle: Muscle) -> float:
    """Eq. (11), the ke -> inf limit of Eq. (9): (kp + ki)/B, 1/s."""
    return (muscle.kp + muscle.ki) / muscle.B


def alpha_half_way(muscle: Muscle) -> float:
    """Eq. (12), Eq. (9) at ke = ki: (kp + ki/2)/B, 1/s."""
    return (muscle.kp + muscle.ki / 2.0) / muscle.B


def G0(muscle: Muscle, load: Load) -> float:
    """Low-frequency gain, Eq. (13): ki ke C / (beta [kp ki + ke(kp+ki)]), N*s per impulse.

    The load's ``ke`` (N/m; M and D do not change G at s = 0); ke = inf gives
    the isometric Eq. (14), ki C / ((kp + ki) beta).
    """
    ki, kp, C, beta = muscle.ki, muscle.kp, muscle.C, muscle.beta
    ke = _check_load(load).ke
    if load.is_isometric:
        return ki * C / ((kp + ki) * beta)
    return ki * ke * C / (beta * (kp * ki + ke * (kp + ki)))


def inverse_G0_beta(muscle: Muscle, load: Load) -> float:
    """Eq. (15): 1/(G0 beta) = [(kp+ki)/ki + kp/ke] / C, 1/N (linear in 1/ke).

    The load's ``ke`` (N/m); slope/intercept of this line against 1/ke is
    k_effective (Eq. 16).
    """
    ke = _check_load(load).ke
    inv_ke = 0.0 if math.isinf(ke) else (math.inf if ke == 0 else 1.0 / ke)
    return ((muscle.kp + muscle.ki) / muscle.ki + muscle.kp * inv_ke) / muscle.C


def k_effective(muscle: Muscle) -> float:
    """Eq. (16): kp ki/(kp + ki), N/m (the two muscle springs in series)."""
    return muscle.kp * muscle.ki / (muscle.kp + muscle.ki)


def G_high_frequency_asymptote(muscle: Muscle, load: Load, s) -> np.ndarray:
    """Eq. (17): G -> G0 alpha beta / s^2 for an elastic load as s -> inf, N*s per impulse.

    G0 (Eq. 13) and alpha (Eq. 9) of the load's ``ke``.
    """
    return G0(muscle, load) * alpha(muscle, load) * muscle.beta / np.asarray(s, dtype=complex) ** 2


def X0_weak_spring(muscle: Muscle) -> float:
    """Eq. (18): X(0) -> -C/(beta kp) as ke -> 0, m*s per impulse, for any M and D."""
    if muscle.kp == 0.0:
        raise ParameterError("kp = 0 N/m: X(0) of Eq. (18) is unbounded; allowed: kp > 0 N/m")
    return -muscle.C / (muscle.beta * muscle.kp)


def G_inertial_asymptote(muscle: Muscle, load: Load, s) -> np.ndarray:
    """Eq. (19): G -> ke ki C / (M B s^4) as s -> inf (M > 0), N*s per impulse."""
    if load.is_isometric or load.M == 0.0:
        raise ParameterError(f"M = {load.M:g} kg, ke = {load.ke:g} N/m: Eq. (19) needs "
                             "M > 0 kg and finite ke")
    s = np.asarray(s, dtype=complex)
    return load.ke * muscle.ki * muscle.C / (load.M * muscle.B * s ** 4)


def F_high_frequency_asymptote(muscle: Muscle, load: Load, s) -> np.ndarray:
    """Eq. (22): F -> ki C / (B s^2) as s -> inf, N*s per impulse.

    Holds for a load with mass or damping (M > 0 or D > 0); a pure elastic
    load has F = G, which follows Eq. (17) instead, and an isometric one
    F = G of the isometric limit.

    Raises
    ------
    ParameterError
        For a pure elastic or an isometric load.
    """
    if not (_check_load(load).M > 0.0 or load.D > 0.0):
        raise ParameterError(f"M = {load.M:g} kg, D = {load.D:g} N*s/m: Eq. (22) needs a load "
                             "with mass or damping (M > 0 kg or D > 0 N*s/m); a pure elastic "
                             "load's F = G follows Eq. (17)")
    return muscle.ki * muscle.C / (muscle.B * np.asarray(s, dtype=complex) ** 2)


# --------------------------------------------------------------------------- engine network

def network_tf(muscle: Muscle, load: Load, m1: float, m2: float,
               signal: str) -> tuple[np.ndarray, np.ndarray]:
    """Exact transfer function of the network with node masses (what MuJoCo simulates).

    Node equations (Eqs. 1-2 with a mass m1 at the inner node, m2 replacing M):

        m1 x1'' + B x1' + kp x1 + A = ki (x - x1),   A(s) = C/(s + beta)
        m2 x''  + D x'  + ke x + ki (x - x1) = 0

    so X = -ki A / [(m1 s^2 + B s + kp + ki)(m2 s^2 + D s + ke + ki) - ki^2],
    G = -ke X (Eq. 6), F = ki (X - X1) = -(m2 s^2 + D s + ke) X (Eq. 20).
    Isometric: X1 = -A/(m1 s^2 + B s + kp + ki), G = F = -ki X1, X = 0.
    With m1 = 0, m2 = M this is Eqs. (5), (7), (21) exactly.

    Parameters
    ----------
    m1, m2 : float
        Node masses, kg (>= 0); m2 replaces ``load.M``.
    signal : {"g", "f", "x"}
        Transducer force (N*s per impulse), muscle force, or length (m*s per impulse).
    """
    m1 = check_range("m1", m1, "kg", low=0.0, low_inclusive=True)
    m2 = check_range("m2", m2, "kg", low=0.0, low_inclusive=True)
    _check_signal(signal)
    ki, C = muscle.ki, muscle.C
    q1 = np.array([m1, muscle.B, muscle.kp + ki])
    if load.is_isometric:
        den = _trim(np.polymul(_s_plus_beta(muscle), q1))
        return (np.array([0.0]) if signal == "x" else np.array([ki * C])), den
    q2 = np.array([m2, load.D, load.ke + ki])
    den = _trim(np.polymul(_s_plus_beta(muscle), np.polysub(np.polymul(q1, q2), [ki * ki])))
    if signal == "x":
        return np.array([-ki * C]), den
    if signal == "g":
        return _trim([load.ke * ki * C]), den
    return _trim(ki * C * np.array([m2, load.D, load.ke])), den


# --------------------------------------------------------------------------- time domain

def impulse_response(tf: tuple, t) -> np.ndarray:
    """Response of a strictly proper ``(num, den)`` to a unit impulse at t = 0.

    Exact to round-off: a controllable canonical state-space realisation
    (A, b, c) with y(t) = c expm(A t) b, stepped by the matrix exponential
    Phi = expm(A dt), so repeated poles (alpha == beta) need no special case.

    Convention: the value at t = 0 is the right limit y(0+) = c b, i.e.
    num[0]/den[0] for relative degree 1 and 0 for relative degree >= 2.

    Parameters
    ----------
    tf : (num, den)
        Strictly proper; a transfer function in units U*s per impulse gives a
        response in units U per impulse.
    t : 1-D array, s
        Uniformly spaced sample times with ``t[0] = 0``.
    """
    num, den = _trim(tf[0]), _trim(tf[1])
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0 or t[0] != 0.0:
        raise ParameterError("t must be a non-empty 1-D array of times in s with t[0] = 0")
    n = den.size - 1
    if num.size > n or den[0] == 0.0:
        raise ParameterError(f"transfer function must be strictly proper: numerator degree "
                             f"{num.size - 1} must be < denominator degree {n}")
    if not np.any(num) or n == 0:
        return np.zeros_like(t)
    if t.size > 1:
        dt = t[1] - t[0]
        if dt <= 0 or not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0):
            raise ParameterError("t must be uniformly spaced and increasing (s)")
    a = den[1:] / den[0]
    c = np.concatenate([np.zeros(n - num.size), num / den[0]])
    A = np.zeros((n, n))
    A[0, :] = -a
    A[1:, :-1] = np.eye(n - 1)
    state = np.zeros(n)
    state[0] = 1.0                       # the impulse puts b = e1 into the state
    y = np.empty_like(t)
    y[0] = c @ state
    if t.size > 1:
        phi = scipy.linalg.expm(A * dt)
        for k in range(1, t.size):
            state = phi @ state
            y[k] = c @ state
    return y


def twitch(muscle: Muscle, load: Load, t, signal: str = "g",
           node_masses: tuple | None = None) -> np.ndarray:
    """Closed-form twitch (one stimulus at t = 0) sampled at times t (s).

    ``signal`` "g": transducer force, N (Eq. 7); "f": muscle force, N (Eq. 21);
    "x": muscle length, m (Eq. 5). ``node_masses = (m1, m2)`` in kg uses
    :func:`network_tf` (the engine's network) instead of the paper's.
    """
    _check_signal(signal)
    if node_masses is not None:
        tf = network_tf(muscle, load, node_masses[0], node_masses[1], signal)
    else:
        tf = {"g": tf_G, "f": tf_F, "x": tf_X}[signal](muscle, load)
    return impulse_response(tf, t)


def poles(muscle: Muscle, load: Load) -> np.ndarray:
    """Poles of G (roots of (s + beta) P(s), -beta included), 1/s, sorted by real part."""
    return np.sort_complex(np.roots(tf_G(muscle, load)[1]))


def oscillation_period_s(muscle: Muscle, load: Load) -> float | None:
    """Period 2 pi/|Im p| of G's complex pole pair, s (Fig. 5); None if all poles are real."""
    p = poles(muscle, load)
    cplx = p[np.abs(p.imag) > 1e-9 * np.abs(p)]
    if cplx.size == 0:
        return None
    return float(2.0 * math.pi / np.max(np.abs(cplx.imag)))


def resonance_peak_hz(muscle: Muscle, load: Load, f_max_hz: float = 1000.0) -> float | None:
    """Frequency of the highest local maximum of |G(2j pi f)| for 0 < f < f_max_hz, Hz.

    A log-spaced grid (plus f = 0) locates the maximum; bounded scalar
    minimisation between the neighbouring grid points refines it. Returns None
    when |G| falls monotonically from f = 0 (no peak).
    """
    tf = tf_G(muscle, load)
    f = np.concatenate([[0.0], np.logspace(-3, math.log10(f_max_hz), 20001)])
    mag = np.abs(evaluate(tf, 2j * math.pi * f))
    i = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1
    if i.size == 0:
        return None
    k = i[np.argmax(mag[i])]
    res = scipy.optimize.minimize_scalar(
        lambda x: -abs(evaluate(tf, 2j * math.pi * x)), bounds=(f[k - 1], f[k + 1]),
        method="bounded", options={"xatol": 1e-9 * f[k]})
    return float(res.x)


# --------------------------------------------------------------------------- trace features

# Features measured on a sampled twitch (peak, time to peak, oscillation period)
# live in rig.features; kept importable from here.
from rig.analysis.features import twitch_features  # noqa: E402,F401

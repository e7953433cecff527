"""An independent solution of the rig's muscle, nonlinear variants included.

This is the paper's massless-node model (Fig. 1, Eqs. 1-2) written out by
hand, with each element's force law generalised as in
:mod:`rig.model.nonlinearity`, and integrated by scipy's ``solve_ivp``
(LSODA by default, or Radau; rtol 1e-10). It shares nothing with the engines' code (no MuJoCo, no
node masses, no timestep): it is the yardstick the MuJoCo model of each
variant is checked against (tests/theory/test_reference.py), and a library
function for long periodic trains. Keep it independent; do not merge it with
the engines.

Equations (SI; x1 the parallel group's length change, x the muscle's,
x2 = x - x1 the series spring's; shortening negative):

    Fs(x2) = ki x2 + ki2 x2^2 + ki3 x2^3                 (series spring)
    Fp(x1) = kp x1 + kp2 x1^2 + kp3 x1^3                 (parallel spring)
    Fd(v)  = B v + B2 v|v| + B3 v^3,  v = x1'            (dashpot)
    Fa     = C a max(0, 1 - u/vmax),  u = -x1'           (active state, force-velocity)

    (1')  Fp(x1) + Fd(x1') + Fa = Fs(x2)                 (massless contractile node)
    (2')  Fs(x2) + ke x + D x' + M x'' = 0               (load node)

a is the active state in impulses: a' = -beta a between stimuli and
a <- min(a + n, N) at a stimulus of n impulses (N = act_max, inf when off),
so a is known in closed form on each interval between stimuli, which is
integrated on its own (the massless node's velocity jumps at a stimulus).
(1') gives x1' by solving Fd(v) + Fa(v) = Fs - Fp for v, a monotone equation
when the dashpot's force rises with v. Isometric (ke = inf): x = 0 and
x2 = -x1. Elastic (M = D = 0): (2') is algebraic, ke x + Fs(x - x1) = 0.
With the linear laws this is the paper's Eq. (4) system and its twitch is
Eq. (7) (checked in the tests).

Imposed length (the lever's length mode, :func:`solve_imposed_length`): x(t)
is given and (2') is dropped; (1') with x2 = x(t) - x1 moves x1, and the
force on the lever is Fs(x2). Linear, this is rig.theory.lever's
F = Hx X + Hu U (tests/theory/test_reference_lever.py).

:func:`linear_ranges` gives, before a run, the range of each element's
extension and of the dashpot's velocity that the linear model reaches for a
stimulus train (Eqs. 5, 21 superposed), for the variants' sign checks.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from rig.errors import ParameterError
from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Load, Muscle
from rig.theory import closed_form as cf

#: Relative tolerance of solve_ivp.
RTOL = 1e-10
#: Absolute tolerance on lengths, m (real ones are ~1e-3 m; 1e-9 of that), and velocities.
ATOL_M = 1e-13
#: Grid of the linear-range superposition, s.
RANGE_GRID_S = 2.5e-4


@dataclass(frozen=True, eq=False)
class ReferenceSolution:
    """The independent solution at the requested times (SI).

    Attributes
    ----------
    time_s : numpy.ndarray
        Times, s.
    x1_m, x_m, x2_m : numpy.ndarray
        Length changes of the parallel group, the muscle and the series spring, m.
    v1_m_per_s : numpy.ndarray
        Lengthening velocity of the contractile node x1', m/s (right limit at a stimulus).
    a : numpy.ndarray
        Active state, impulses (right limit at a stimulus).
    active_N, f_N, g_N : numpy.ndarray
        Active force Fa, muscle force f = Fs(x2) (Eq. 20) and transducer force
        g = -ke x (Eq. 6; f when isometric), N.
    """

    time_s: np.ndarray
    x1_m: np.ndarray
    x_m: np.ndarray
    x2_m: np.ndarray
    v1_m_per_s: np.ndarray
    a: np.ndarray
    active_N: np.ndarray
    f_N: np.ndarray
    g_N: np.ndarray


class _Model:
    """Right-hand side of (1')-(2') for one muscle, load and variant set."""

    def __init__(self, muscle: Muscle, load: Load, nl: Nonlinearity, length=None) -> None:
        self.m, self.load, self.nl, self.length = muscle, load, nl, length
        if nl.friction:
            raise ParameterError("friction is not a smooth variant: the reference solves "
                                 "the smooth ones only (ki2 ki3 kp2 kp3 B2 B3 fv_vmax act_max)")
        if nl.B3 < 0 or (nl.B2 < 0 and nl.B2 ** 2 >= 3.0 * muscle.B * nl.B3):
            raise ParameterError(
                f"B2 = {nl.B2:g} N*s^2/m^2, B3 = {nl.B3:g} N*s^3/m^3: the dashpot's force must "
                "rise with v (B3 >= 0 and B2 >= 0 or B2^2 < 3 B B3) for the massless node's "
                "velocity to be unique")
        self.imposed = length is not None            # x(t) given (the lever's length mode)
        self.iso = load.is_isometric and not self.imposed
        self.algebraic_x = not self.iso and load.M == 0.0 and load.D == 0.0
        self.n = 1 if (self.iso or self.algebraic_x or self.imposed) else \
            (2 if load.M == 0.0 else 3)
        self._v = 0.0

    # element laws, written out (scalars)
    def Fs(self, x2: float) -> float:
        return self.m.ki * x2 + self.nl.ki2 * x2 * x2 + self.nl.ki3 * x2 ** 3

    def Fp(self, x1: float) -> float:
        return self.m.kp * x1 + self.nl.kp2 * x1 * x1 + self.nl.kp3 * x1 ** 3

    def Fa(self, a: float, v: float) -> float:
        vmax = self.nl.fv_vmax
        return self.m.C * a * (1.0 if math.isinf(vmax) else max(0.0, 1.0 + v / vmax))

    def node_velocity(self, resultant: float, a: float) -> float:
        """x1' from Fd(v) + Fa(a, v) = resultant (the massless node's balance)."""
        m, nl = self.m, self.nl
        if nl.B2 == 0.0 and nl.B3 == 0.0:
            ca = m.C * a
            if math.isinf(nl.fv_vmax):
                return (resultant - ca) / m.B
            v = (resultant - ca) / (m.B + ca / nl.fv_vmax)
            return v if v >= -nl.fv_vmax else resultant / m.B   # beyond vmax: no active force

        def h(v: float) -> float:
            return m.B * v + nl.B2 * v * abs(v) + nl.B3 * v ** 3 + self.Fa(a, v) - resultant

        def dh(v: float) -> float:
            fv = 0.0 if math.isinf(nl.fv_vmax) or v < -nl.fv_vmax else m.C * a / nl.fv_vmax
            return m.B + 2.0 * nl.B2 * abs(v) + 3.0 * nl.B3 * v * v + fv

        v = self._v                       # Newton from the last solution; brentq if it stalls
        for _ in range(30):
            step = h(v) / dh(v)
            v -= step
            if abs(step) <= 4e-16 * abs(v) + 1e-300:
                self._v = v
                return v
        lo = hi = self._v
        step = max(1e-6, abs(self._v), abs(resultant) / m.B)
        while h(lo) > 0.0:
            lo -= step
            step *= 2.0
        step = max(1e-6, abs(self._v), abs(resultant) / m.B)
        while h(hi) < 0.0:
            hi += step
            step *= 2.0
        self._v = brentq(h, lo, hi, xtol=1e-20, rtol=4 * np.finfo(float).eps, maxiter=200)
        return self._v

    def load_length(self, x1: float) -> float:
        """x from ke x + Fs(x - x1) = 0 (elastic load, massless load node)."""
        ki, ke = self.m.ki, self.load.ke
        x = ki * x1 / (ki + ke)
        if self.nl.ki2 == 0.0 and self.nl.ki3 == 0.0:
            return x
        if x1 == 0.0:
            return 0.0
        # x lies between x1 and 0 (the springs pull opposite ways): Newton, brentq if it stalls
        nl = self.nl
        for _ in range(30):
            x2 = x - x1
            step = (ke * x + self.Fs(x2)) / (ke + ki + 2.0 * nl.ki2 * x2 + 3.0 * nl.ki3 * x2 * x2)
            x -= step
            if abs(step) <= 4e-16 * abs(x):
                return x
        return brentq(lambda z: ke * z + self.Fs(z - x1), min(x1, 0.0), max(x1, 0.0),
                      xtol=1e-22, rtol=4 * np.finfo(float).eps, maxiter=200)

    def unpack(self, y, t: float = 0.0):
        x1 = y[0]
        if self.imposed:
            return x1, float(self.length(t)), 0.0
        if self.iso:
            return x1, 0.0, 0.0
        if self.algebraic_x:
            return x1, self.load_length(x1), 0.0
        return x1, y[1], (y[2] if self.n == 3 else 0.0)

    def rhs(self, a: float, y, t: float = 0.0) -> tuple[list, float]:
        x1, x, xd = self.unpack(y, t)
        fs = self.Fs(x - x1)
        v1 = self.node_velocity(fs - self.Fp(x1), a)
        if self.iso or self.algebraic_x or self.imposed:
            return [v1], v1
        ld = self.load
        if self.n == 2:                                  # M = 0, D > 0
            return [v1, -(ld.ke * x + fs) / ld.D], v1
        return [v1, xd, -(ld.ke * x + ld.D * xd + fs) / ld.M], v1


def solve_reference(muscle: Muscle, load: Load, stimulus_times_s, t_eval,
                    nonlinearity: Nonlinearity | None = None, *, rtol: float = RTOL,
                    method: str = "LSODA") -> ReferenceSolution:
    """Integrate (1')-(2') for a stimulus train and sample the solution.

    Parameters
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    stimulus_times_s : array_like
        Stimulus times, s (repeats are several stimuli at once). To compare with
        an engine, pass the recording's (step-quantized) ``stimulus_times_s``.
    t_eval : array_like
        Output times, s, increasing, >= 0.
    nonlinearity : Nonlinearity, optional
        The smooth variants (default: the linear model; friction is refused).
    rtol : float
        solve_ivp's relative tolerance (<= 1e-9).
    method : {"Radau", "LSODA"}
        solve_ivp's method.

    Returns
    -------
    ReferenceSolution
        At ``t_eval``; a stimulus at exactly an output time is included in it
        (right limits), as the rig logs it.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.model.params import Load, preset
    >>> from rig.theory import closed_form as cf
    >>> m, ld = preset("plantaris"), Load.from_paper_units(ke=66.0)
    >>> t = np.linspace(0.0, 0.2, 201)
    >>> ref = solve_reference(m, ld, [0.0], t)
    >>> bool(np.max(np.abs(ref.g_N - cf.twitch(m, ld, t))) < 1e-8 * np.max(ref.g_N))
    True
    """
    nl = Nonlinearity() if nonlinearity is None else nonlinearity
    _check_rtol(rtol)
    return _solve(_Model(muscle, load, nl), stimulus_times_s, t_eval, rtol, method)


def solve_imposed_length(muscle: Muscle, length_m, stimulus_times_s, t_eval,
                         nonlinearity: Nonlinearity | None = None, *, rtol: float = RTOL,
                         method: str = "LSODA") -> ReferenceSolution:
    """Integrate (1') with the muscle's length x(t) imposed (the lever's length mode).

    (2') is replaced by the program: x2 = x(t) - x1 and (1') alone moves x1,
    as rig.theory.lever's Eq. (1) with x given; with the linear laws its force
    is F = Hx X + Hu U (rig.theory.lever, checked in the tests). The muscle
    rests at x1 = 0 at t = 0 (a nonzero x(0) is a step there).

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    length_m : callable or (array_like, array_like)
        x(t), m (lengthening positive): a callable of a scalar t in s, or the
        pair ``(time_s, x_m)`` of samples, taken as linear between them (a
        first-order hold, as rig.theory.lever.force_imposed takes them; each
        kink costs the integrator a few steps, so prefer a callable).
    stimulus_times_s, t_eval, rtol, method
        As :func:`solve_reference`.
    nonlinearity : Nonlinearity, optional
        The muscle's smooth variants (ki2 ki3 kp2 kp3 B2 B3 fv_vmax act_max);
        ``friction`` is the load pulley's and is refused (the lever has none).

    Returns
    -------
    ReferenceSolution
        ``x_m`` is the program, ``f_N`` = ``g_N`` the series spring's force
        Fs(x2), what the lever's transducer reads, N.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.model.params import preset
    >>> from rig.theory import lever
    >>> m, t = preset("plantaris"), np.linspace(0.0, 0.1, 101)
    >>> ref = solve_imposed_length(m, lambda s: 1e-3 * np.sin(60.0 * s), [0.02], t)
    >>> want = lever.force_sine(m, 1e-3, 60.0 / (2 * np.pi), t) + lever.force_impulses(m, [0.02], t)
    >>> bool(np.max(np.abs(ref.f_N - want)) < 1e-8 * np.max(np.abs(want)))
    True
    """
    nl = Nonlinearity() if nonlinearity is None else nonlinearity
    if nl.friction:
        raise ParameterError(f"friction = {nl.friction:g} N is the load pulley's Coulomb "
                             "friction; under an imposed length there is no pulley; allowed: 0",
                             arguments=("friction",))
    _check_rtol(rtol)
    if callable(length_m):
        length = length_m
    else:
        ts, xs = (np.asarray(v, dtype=float) for v in length_m)
        if ts.ndim != 1 or xs.shape != ts.shape or ts.size < 2 or np.any(np.diff(ts) <= 0) \
                or not np.all(np.isfinite(xs)):
            raise ParameterError("length_m = (time_s, x_m) must be two 1-D arrays of one "
                                 "length (>= 2), time_s increasing (s), x_m finite (m)",
                                 arguments=("length_m",))
        def length(t, _ts=ts, _xs=xs):
            return np.interp(t, _ts, _xs)
    return _solve(_Model(muscle, Load.isometric(), nl, length), stimulus_times_s, t_eval,
                  rtol, method)


def _check_rtol(rtol: float) -> None:
    if not rtol <= 1e-9:
        raise ParameterError(f"rtol = {rtol:g} is out of range; allowed: <= 1e-9",
                             arguments=("rtol",))


def _solve(model: _Model, stimulus_times_s, t_eval, rtol: float,
           method: str) -> ReferenceSolution:
    """Integrate the model between stimuli (the active state in closed form on each)."""
    muscle, nl = model.m, model.nl
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size == 0 or t_eval[0] < 0 or np.any(np.diff(t_eval) <= 0):
        raise ParameterError("t_eval must be increasing times >= 0 s")
    stim, counts = np.unique(np.asarray(stimulus_times_s, dtype=float), return_counts=True)
    if stim.size and stim[0] < 0:
        raise ParameterError("stimulus times must be >= 0 s")
    stim, counts = stim[stim <= t_eval[-1]], counts[stim <= t_eval[-1]]
    edges = np.concatenate([[0.0], stim[stim > 0.0], [t_eval[-1]]])
    jumps = dict(zip(stim.tolist(), counts.tolist()))
    beta = muscle.beta
    y = np.zeros(model.n)
    a = 0.0
    out = np.zeros((model.n, t_eval.size))
    a_out = np.zeros(t_eval.size)
    last = len(edges) - 2
    for i, (t0, t1) in enumerate(itertools.pairwise(edges)):
        a0 = float(nl.saturate(a + jumps.get(float(t0), 0)))
        sel = (t_eval >= t0) & ((t_eval < t1) | (i == last))
        a_out[sel] = a0 * np.exp(-beta * (t_eval[sel] - t0))
        if t1 > t0:
            def f(t, yy, _a0=a0, _t0=t0):
                return model.rhs(_a0 * math.exp(-beta * (t - _t0)), yy, t)[0]
            times = np.append(t_eval[sel], t1) if not (sel.any() and t_eval[sel][-1] == t1) \
                else t_eval[sel]
            sol = solve_ivp(f, (t0, t1), y, method=method, rtol=rtol, atol=ATOL_M,
                            t_eval=times)
            if not sol.success:
                raise ParameterError(f"the reference integration failed after t = {t0:g} s: "
                                     f"{sol.message}")
            out[:, sel] = sol.y[:, :int(sel.sum())]
            y = sol.y[:, -1]
        else:
            out[:, sel] = y[:, None]
        a = a0 * math.exp(-beta * (t1 - t0))
    return _assemble(model, t_eval, out, a_out)


def _assemble(model: _Model, t, out, a_out) -> ReferenceSolution:
    n = t.size
    x1, x, v1, act = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        xk1, xk, _ = model.unpack(out[:, k], t[k])
        x1[k], x[k] = xk1, xk
        v1[k] = model.rhs(a_out[k], out[:, k], t[k])[1]
        act[k] = model.Fa(a_out[k], v1[k])
    x2 = (x - x1) if not model.iso else -x1
    f = np.array([model.Fs(z) for z in x2])
    g = f.copy() if (model.iso or model.imposed) else -model.load.ke * x
    return ReferenceSolution(time_s=t, x1_m=x1, x_m=x, x2_m=x2, v1_m_per_s=v1, a=a_out,
                             active_N=act, f_N=f, g_N=g)


def linear_ranges(muscle: Muscle, load: Load, stimulus_times_s, duration_s: float,
                  grid_s: float = RANGE_GRID_S) -> dict:
    """Ranges the linear model reaches for a stimulus train, for the variants' sign checks.

    Each signal is the superposition of its one-stimulus response (x = Eq. 5,
    x2 = F/ki with F of Eq. 21, x1 = x - x2, x1' = s X1) over the train,
    binned on a ``grid_s`` grid (FFT convolution).

    Returns
    -------
    dict
        ``{"x1": (lo, hi), "x2": (lo, hi), "v1": (lo, hi)}`` in m and m/s.
    """
    from rig.theory.predict import fast_impulse_response
    num_f, den = cf.tf_F(muscle, load)
    num_x = cf.tf_X(muscle, load)[0]
    num_x2 = np.asarray(num_f, dtype=float) / muscle.ki
    num_x1 = np.polysub(np.asarray(num_x, dtype=float), num_x2)
    n = max(2, math.ceil(duration_s / grid_s) + 1)
    t = np.asarray(stimulus_times_s, dtype=float)
    counts = np.bincount(np.clip(np.round(t / grid_s).astype(int), 0, n - 1),
                         minlength=n).astype(float)
    out = {}
    for key, num in (("x1", num_x1), ("x2", num_x2), ("v1", np.polymul(num_x1, [1.0, 0.0]))):
        kernel = fast_impulse_response((num, den), grid_s, n)
        y = _convolve(counts, kernel, n) if t.size else np.zeros(n)
        out[key] = (float(min(0.0, y.min())), float(max(0.0, y.max())))
    return out


def _convolve(counts: np.ndarray, kernel: np.ndarray, n: int) -> np.ndarray:
    """First n samples of counts * kernel (linear convolution by FFT)."""
    nfft = 1 << int(2 * n - 1).bit_length()
    return np.fft.irfft(np.fft.rfft(counts, nfft) * np.fft.rfft(kernel, nfft), nfft)[:n]

"""Isometric protocols: the tetanus and its timing table, and the force-frequency curve.

Both run on the existing isometric model (``Load.isometric()``: the load
slider deleted, x = 0 exactly; rig.simulate), which is what the lever holding
x constant gives (docs/lever.md). A record is a baseline of ``delay_s``, the
train (:func:`rig.protocols.trains.train_times`: floor(f T) pulses at
delay + k/f), and a relaxation tail.

Definitions
-----------
* Timing table: :func:`rig.protocols.timing.isometric_timing` (workloopR's
  ``isometric_timing``; relaxing set points kept for a tetanus).
* Peak force: the largest force of the record, N.
* Plateau force: the mean force over the train's last whole interpulse period,
  from its second-to-last pulse to its last, N (trapezoids on the samples).
  In the steady state of a regular train this is the mean force, which for the
  linear muscle is rate * G0 with G0 = Hu(0) = ki C/(beta (ki + kp)) the
  isometric twitch's integral; it needs at least 2 pulses.
* The sigmoid of the curve (plateau force against rate) where it saturates:
  :mod:`rig.protocols.sigmoid`.

Examples
--------
>>> import rig
>>> res = tetanus(rig.preset("plantaris"), rate_hz=100.0, train_duration_s=0.05, tail_s=0.1)
>>> res.pulses, res.timing.time_stim_s
(5, 0.01)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError, check_range
from rig.io.recording import Recording
from rig.model.builder import DEFAULT_DT, check_dt
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Load, Muscle
from rig.model.stimulus import StimulusTrain
from rig.protocols.lab_units import mN
from rig.protocols.sigmoid import Sigmoid, fit_sigmoid
from rig.protocols.timing import (
    RELAXING_DEFAULT,
    RISING_DEFAULT,
    IsometricTiming,
    check_set_points,
    isometric_timing,
)
from rig.protocols.trains import check_rate, pulse_count, train_times
from rig.theory.closed_form import alpha_isometric

__all__ = ["DELAY_S", "TetanusResult", "ForceFrequencyResult", "tetanus", "force_frequency",
           "default_tail_s", "plateau_force"]

#: Baseline before the first pulse, s (the lab's records start before the stimulus).
DELAY_S = 0.01
#: The default tail holds this many time constants of the slowest decay (1/min(alpha, beta)).
TAIL_TIME_CONSTANTS = 5.0


def default_tail_s(muscle: Muscle) -> float:
    """Relaxation after the train, s: 5 / min(alpha_iso, beta) (e^-5 = 0.7 % left)."""
    return TAIL_TIME_CONSTANTS / min(alpha_isometric(muscle), muscle.beta)


@dataclass(frozen=True, eq=False)
class TetanusResult:
    """One isometric train: the record and its timing table (SI; JSON in mN).

    Attributes
    ----------
    time_s, force_N : numpy.ndarray
        Samples (s) and the muscle's force (N).
    stimulus_times_s : numpy.ndarray
        The pulses as simulated (on the step grid), s.
    rate_hz, train_duration_s : float
        The train's rate (Hz) and duration (s).
    pulses : int
        floor(rate * duration).
    timing : IsometricTiming
    plateau_force_N : float or None
        See the module docstring (None for a single pulse).
    recording : Recording
    nonlinearity : Nonlinearity
    """

    time_s: np.ndarray
    force_N: np.ndarray
    stimulus_times_s: np.ndarray
    rate_hz: float
    train_duration_s: float
    pulses: int
    timing: IsometricTiming
    plateau_force_N: float | None
    recording: Recording
    nonlinearity: Nonlinearity

    def to_dict(self) -> dict:
        """JSON-ready: the train, ``isometric_timing`` and the plateau (mN)."""
        return {"protocol": "tetanus", "rate_hz": self.rate_hz,
                "train_duration_s": self.train_duration_s, "pulses": self.pulses,
                "dt_s": self.recording.meta["dt_s"],
                "isometric_timing": self.timing.to_dict(),
                "plateau_force_mN": (None if self.plateau_force_N is None
                                     else mN(self.plateau_force_N)),
                "nonlinearity": self.nonlinearity.to_dict()}

    def __repr__(self) -> str:
        tm = self.timing
        return (f"<TetanusResult {self.pulses} pulses at {self.rate_hz:g} Hz for "
                f"{self.train_duration_s:g} s (isometric)\n peak {1e3 * tm.force_peak_N:.5g} mN "
                f"at {tm.time_peak_s:.4g} s, plateau {1e3 * self.plateau_force_N:.5g} mN>")

    def plot(self, ax=None):
        """Force against time with the timing table's points; returns the axes."""
        from rig.protocols.drawing import draw_tetanus
        return draw_tetanus(self, ax)


@dataclass(frozen=True, eq=False)
class ForceFrequencyResult:
    """Peak and plateau force against rate, and the sigmoid where the curve saturates.

    Attributes
    ----------
    rates_hz, peak_force_N, plateau_force_N : numpy.ndarray
        One entry per rate (Hz, N, N).
    train_duration_s : float
    sigmoid : Sigmoid or None
        Fitted to the plateau force (:mod:`rig.protocols.sigmoid`).
    sigmoid_reason : str or None
        Why there is no sigmoid (None when there is one).
    tetani : tuple of TetanusResult
        Each rate's run (``recordings``: their Recordings, one per rate).
    nonlinearity : Nonlinearity
    """

    rates_hz: np.ndarray
    peak_force_N: np.ndarray
    plateau_force_N: np.ndarray
    train_duration_s: float
    sigmoid: Sigmoid | None
    sigmoid_reason: str | None
    tetani: tuple
    nonlinearity: Nonlinearity

    @property
    def recordings(self) -> tuple:
        """Each rate's :class:`rig.io.recording.Recording` (its tetanus's ``recording``)."""
        return tuple(t.recording for t in self.tetani)

    def to_dict(self) -> dict:
        """JSON-ready: ``rows`` of ``{rate_hz, peak_force_mN, plateau_force_mN}``, ``sigmoid``."""
        return {"protocol": "force-frequency", "train_duration_s": self.train_duration_s,
                "rows": [{"rate_hz": float(r), "peak_force_mN": mN(p),
                          "plateau_force_mN": mN(q)}
                         for r, p, q in zip(self.rates_hz, self.peak_force_N,
                                            self.plateau_force_N)],
                "sigmoid": None if self.sigmoid is None else self.sigmoid.to_dict(),
                "sigmoid_fitted_to": "plateau_force",
                "sigmoid_reason": self.sigmoid_reason,
                "nonlinearity": self.nonlinearity.to_dict()}

    def __repr__(self) -> str:
        r = np.asarray(self.rates_hz, dtype=float)
        p = np.asarray(self.plateau_force_N, dtype=float)
        sig = (f"sigmoid f50 {self.sigmoid.f50_hz:.4g} Hz, Fmax {1e3 * self.sigmoid.Fmax_N:.5g} mN"
               if self.sigmoid is not None else f"no sigmoid: {self.sigmoid_reason}")
        return (f"<ForceFrequencyResult {r.size} rates, {r.min():g}-{r.max():g} Hz, trains of "
                f"{self.train_duration_s:g} s\n plateau {1e3 * p.min():.5g}-{1e3 * p.max():.5g} "
                f"mN; {sig}>")

    def plot(self, ax=None):
        """Peak and plateau against rate with the sigmoid; returns the axes."""
        from rig.protocols.drawing import draw_force_frequency
        return draw_force_frequency(self, ax)


def plateau_force(time_s, force_N, stimulus_times_s) -> float | None:
    """Mean force from the second-to-last pulse to the last, N (None for < 2 pulses).

    Trapezoids on the samples between the two pulses' samples (nearest ones).
    """
    stim = np.sort(np.asarray(stimulus_times_s, dtype=float))
    if stim.size < 2:
        return None
    t = np.asarray(time_s, dtype=float)
    a, b = (int(np.argmin(np.abs(t - s))) for s in stim[-2:])
    if b <= a:
        return None
    seg_t, seg_F = t[a:b + 1], np.asarray(force_N, dtype=float)[a:b + 1]
    return float(np.sum(0.5 * (seg_F[1:] + seg_F[:-1]) * np.diff(seg_t)) / (seg_t[-1] - seg_t[0]))


def _condition(muscle, rate, T, delay, tail, dt, integrator, nl, name):
    from rig.engines import Condition
    times = train_times(rate, T, delay)
    duration = delay + T + tail
    return Condition(muscle, Load.isometric(),
                     StimulusTrain(times, duration, kind="regular", rate_hz=rate), dt=dt,
                     integrator=integrator, name=name, nonlinearity=nl), times


def _checked(muscle, train_duration_s, delay_s, tail_s, dt, nonlinearity):
    if not isinstance(muscle, Muscle):
        raise TypeError(f"muscle = {muscle!r} is not a Muscle (rig.preset(...) or rig.Muscle(...))")
    dt = check_dt(dt)
    T = check_range("train_duration_s", train_duration_s, "s")
    delay = check_range("delay_s", delay_s, "s", low_inclusive=True)
    tail = default_tail_s(muscle) if tail_s is None else check_range("tail_s", tail_s, "s")
    nl = LINEAR if nonlinearity is None else nonlinearity
    if not isinstance(nl, Nonlinearity):
        raise ParameterError(f"nonlinearity = {nonlinearity!r} is not a Nonlinearity; allowed: "
                             "rig.model.nonlinearity.Nonlinearity(...) or None",
                             arguments=("nonlinearity",))
    return dt, T, delay, tail, nl


def _tetanus_result(rec, rate, T, times, rising, relaxing, nl) -> TetanusResult:
    timing = isometric_timing(rec.time_s, rec.g_N, rec.stimulus_counts, rising=rising,
                              relaxing=relaxing)
    return TetanusResult(time_s=rec.time_s, force_N=rec.g_N,
                         stimulus_times_s=rec.stimulus_times_s, rate_hz=rate,
                         train_duration_s=T, pulses=int(times.size), timing=timing,
                         plateau_force_N=plateau_force(rec.time_s, rec.g_N,
                                                       rec.stimulus_times_s),
                         recording=rec, nonlinearity=nl)


def tetanus(muscle: Muscle, *, rate_hz: float, train_duration_s: float,
            rising=RISING_DEFAULT, relaxing=RELAXING_DEFAULT, delay_s: float = DELAY_S,
            tail_s: float | None = None, dt: float = DEFAULT_DT, integrator: str = "implicitfast",
            engine: str = "mujoco", nthread: int | None = None,
            nonlinearity: Nonlinearity | None = None) -> TetanusResult:
    """An isometric train and its timing table.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    rate_hz : float
        Pulse rate, Hz (> 0, <= 1/dt); floor(rate * train_duration_s) >= 1 pulses.
    train_duration_s : float
        Train duration T, s.
    rising, relaxing : sequence of float, %
        Set points (rig.protocols.timing).
    delay_s : float
        Baseline before the first pulse, s (default 0.01).
    tail_s : float, optional
        Relaxation after the train, s (default :func:`default_tail_s`).
    dt, integrator, engine, nthread, nonlinearity
        As :func:`rig.simulate` and rig.engines.Condition.

    Returns
    -------
    TetanusResult
    """
    from rig.engines import simulate
    dt, T, delay, tail, nl = _checked(muscle, train_duration_s, delay_s, tail_s, dt,
                                      nonlinearity)
    rate = check_rate("rate_hz", rate_hz, dt)
    up = check_set_points("rising", rising, increasing=True)
    down = check_set_points("relaxing", relaxing, increasing=False)
    if pulse_count(rate, T) < 1:
        raise ParameterError(f"rate_hz = {rate:g} Hz for train_duration_s = {T:g} s gives "
                             f"floor({rate * T:.6g}) = 0 pulses; allowed: rate_hz * "
                             "train_duration_s >= 1", arguments=("rate_hz", "train_duration_s"))
    cond, times = _condition(muscle, rate, T, delay, tail, dt, integrator, nl, "tetanus")
    rec = simulate(cond, engine=engine, nthread=nthread)
    return _tetanus_result(rec, rate, T, times, up, down, nl)


def force_frequency(muscle: Muscle, *, rates_hz, train_duration_s: float,
                    delay_s: float = DELAY_S, tail_s: float | None = None,
                    dt: float = DEFAULT_DT, integrator: str = "implicitfast",
                    engine: str = "mujoco", nthread: int | None = None,
                    nonlinearity: Nonlinearity | None = None) -> ForceFrequencyResult:
    """Peak and plateau isometric force against stimulus rate, with the sigmoid.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    rates_hz : sequence of float
        Rates, Hz: non-empty, strictly increasing, each > 0 and <= 1/dt, each
        giving >= 2 pulses in the train (the plateau needs a whole period).
    train_duration_s : float
        Train duration, s.
    delay_s, tail_s, dt, integrator, engine, nthread, nonlinearity
        As :func:`tetanus` (``tail_s`` default: :func:`default_tail_s`).

    Returns
    -------
    ForceFrequencyResult
        The sigmoid only where the curve saturates (:mod:`rig.protocols.sigmoid`).
    """
    from rig.engines import simulate
    dt, T, delay, tail, nl = _checked(muscle, train_duration_s, delay_s, tail_s, dt,
                                      nonlinearity)
    rates = _rates(rates_hz, T, dt)
    made = [_condition(muscle, r, T, delay, tail, dt, integrator, nl, f"{r:g} Hz")
            for r in rates]
    recs = simulate([c for c, _ in made], engine=engine, nthread=nthread)
    tet = tuple(_tetanus_result(rec, r, T, times, RISING_DEFAULT, RELAXING_DEFAULT, nl)
                for rec, r, (_, times) in zip(recs, rates, made))
    peak = np.array([t.timing.force_peak_N for t in tet])
    plateau = np.array([t.plateau_force_N for t in tet], dtype=float)
    sig, reason = fit_sigmoid(rates, plateau)
    return ForceFrequencyResult(rates_hz=rates, peak_force_N=peak, plateau_force_N=plateau,
                                train_duration_s=T, sigmoid=sig, sigmoid_reason=reason,
                                tetani=tet, nonlinearity=nl)


def _rates(rates_hz, T: float, dt: float) -> np.ndarray:
    try:
        r = np.atleast_1d(np.asarray(rates_hz, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(f"rates_hz = {rates_hz!r} is not a list of rates in Hz",
                             arguments=("rates_hz",)) from None
    if r.ndim != 1 or r.size == 0:
        raise ParameterError(f"rates_hz = {rates_hz!r} is empty; allowed: one or more rates "
                             "in Hz, strictly increasing", arguments=("rates_hz",))
    for v in r:
        check_rate("rates_hz", v, dt)
    if np.any(np.diff(r) <= 0):
        raise ParameterError(f"rates_hz = {r.tolist()} Hz is not strictly increasing; allowed: "
                             "strictly increasing rates", arguments=("rates_hz",))
    few = [float(v) for v in r if pulse_count(v, T) < 2]
    if few:
        raise ParameterError(f"rates_hz = {few[0]:g} Hz gives {pulse_count(few[0], T)} pulse(s) "
                             f"in train_duration_s = {T:g} s; allowed: rates with rate * "
                             f"train_duration_s >= 2 (>= {2 / T:g} Hz "
                             "here; the plateau needs a whole period)",
                             arguments=("rates_hz", "train_duration_s"))
    return r

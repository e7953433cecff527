"""Stimulus trains: Poisson (random), regular, and a single stimulus.

Each stimulus adds exactly C to the active state, which then decays as
exp(-beta*t) (the paper's Fig. 1). Trains are kept in continuous time; the
simulation puts them on its step grid.

Discretisation and timing convention
------------------------------------
A stimulus at time t falls on step ``k = floor(t/dt + 1/2)`` (the nearest step
time ``k*dt``; several stimuli on one step add). The active state *at* t_k
already contains it: the force during the step from t_k to t_{k+1} is C, so
every logged signal sampled at t_k is the state before that step's motion,
exactly like the continuous response, which is 0 at the stimulus instant.
Stimuli that round to ``k >= n_steps`` lie outside the record and are dropped.

Poisson trains draw exponential intervals from ``np.random.default_rng(seed)``
in continuous time, so the same seed gives the same train at any dt (up to
the rounding above).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError, check_range


@dataclass(frozen=True, eq=False)
class StimulusTrain:
    """A train of stimuli in continuous time.

    Attributes
    ----------
    times_s : numpy.ndarray
        Stimulus times, s, sorted, in [0, duration_s).
    duration_s : float
        Length of the record, s.
    kind : str
        ``"poisson"``, ``"regular"``, ``"single"`` or ``"custom"``.
    rate_hz : float or None
        Mean rate, impulses/s (None for a single stimulus).
    seed : int or None
        Seed of a Poisson train.
    """

    times_s: np.ndarray
    duration_s: float
    kind: str = "custom"
    rate_hz: float | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        check_range("duration", self.duration_s, "s", low=0.0)
        t = np.asarray(self.times_s, dtype=float)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ParameterError("stimulus times must be a 1-D array of finite seconds")
        if t.size and (t.min() < 0 or t.max() >= self.duration_s):
            raise ParameterError(
                f"stimulus times must lie in [0, {self.duration_s:g}) s; got "
                f"{t.min():g} .. {t.max():g} s")
        object.__setattr__(self, "times_s", np.sort(t))

    def n_steps(self, dt: float) -> int:
        """Number of simulation steps for the record, ``round(duration/dt)``."""
        return max(1, int(round(self.duration_s / dt)))

    def step_indices(self, dt: float) -> np.ndarray:
        """Step index of each stimulus (nearest step, see the module docstring)."""
        k = np.floor(self.times_s / dt + 0.5).astype(np.int64)
        return k[k < self.n_steps(dt)]

    def counts(self, dt: float) -> np.ndarray:
        """Stimuli per step, int array of length ``n_steps(dt)``."""
        return stimulus_counts(self.step_indices(dt), 0, self.n_steps(dt))

    def quantized_times(self, dt: float) -> np.ndarray:
        """The stimulus times the simulation uses, ``k*dt``, s."""
        return self.step_indices(dt) * dt

    def describe(self) -> str:
        """One line for logs and video captions."""
        if self.kind == "single":
            return f"single stimulus at {self.times_s[0]:g} s"
        rate = f" {self.rate_hz:g}/s" if self.rate_hz else ""
        seed = f" seed {self.seed}" if self.seed is not None else ""
        return f"{self.kind}{rate} train, {self.times_s.size} stimuli in {self.duration_s:g} s{seed}"


def stimulus_counts(step_indices: np.ndarray, start: int, n: int, block: int = 1) -> np.ndarray:
    """Stimuli per block of steps: the one count every engine and recording uses.

    Parameters
    ----------
    step_indices : numpy.ndarray
        Sorted step index of each stimulus (:meth:`StimulusTrain.step_indices`;
        repeats are several stimuli on one step).
    start : int
        First step counted.
    n : int
        Number of blocks.
    block : int
        Steps per block (1: per step; ``average_steps``: per logged sample).

    Returns
    -------
    numpy.ndarray
        int64, length ``n``: entry j counts the stimuli on steps
        ``start + j*block .. start + (j+1)*block - 1``; stimuli outside those
        steps are left out.

    Examples
    --------
    >>> stimulus_counts(np.array([0, 3, 3, 7, 9]), 2, 3, block=2)
    array([2, 0, 1])
    """
    lo, hi = np.searchsorted(step_indices, [start, start + n * block])
    return np.bincount((step_indices[lo:hi] - start) // block, minlength=n).astype(np.int64)


def _check_rate(rate_hz: float) -> float:
    rate = check_range("rate", rate_hz, "impulses/s", low=0.0)
    if rate > 1000.0:
        raise ParameterError(f"rate = {rate:g} impulses/s is out of range; allowed: > 0 and "
                             "<= 1000 impulses/s")
    return rate


def poisson_train(rate_hz: float, duration_s: float, seed: int = 0,
                  tail_s: float = 0.0) -> StimulusTrain:
    """A Poisson (random) train, as in the paper's experiments.

    Parameters
    ----------
    rate_hz : float
        Mean rate, impulses/s (0 < rate <= 1000).
    duration_s : float
        Record length, s.
    seed : int
        Seed for ``np.random.default_rng``; same seed, same train.
    tail_s : float
        Silent time after the train, s: the record lasts ``duration_s +
        tail_s`` so that the responses to the last stimuli are complete.

    Examples
    --------
    >>> tr = poisson_train(20.0, 10.0, seed=1)
    >>> tr.kind, tr.times_s.size > 100
    ('poisson', True)
    """
    rate = _check_rate(rate_hz)
    duration = check_range("duration", duration_s, "s", low=0.0)
    tail = check_range("tail", tail_s, "s", low=0.0, low_inclusive=True)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed = {seed!r} is out of range; allowed: an integer >= 0")
    rng = np.random.default_rng(int(seed))
    # Draw enough intervals in one go (mean + 10 sd), then top up if needed.
    n = int(rate * duration + 10.0 * np.sqrt(rate * duration) + 10)
    t = np.cumsum(rng.exponential(1.0 / rate, size=n))
    while t[-1] < duration:
        t = np.concatenate([t, t[-1] + np.cumsum(rng.exponential(1.0 / rate, size=n))])
    return StimulusTrain(times_s=t[t < duration], duration_s=duration + tail, kind="poisson",
                         rate_hz=rate, seed=int(seed))


def regular_train(rate_hz: float, duration_s: float, start_s: float = 0.0) -> StimulusTrain:
    """A regular train at ``rate_hz`` starting at ``start_s`` (s).

    Parameters
    ----------
    rate_hz : float
        Stimuli per second, Hz.
    duration_s : float
        Record length, s (stimuli at or after it are left out).
    start_s : float
        First stimulus, s.

    Returns
    -------
    StimulusTrain

    Examples
    --------
    >>> regular_train(4.0, 1.0).times_s
    array([0.  , 0.25, 0.5 , 0.75])
    """
    rate = _check_rate(rate_hz)
    duration = check_range("duration", duration_s, "s", low=0.0)
    start = check_range("start", start_s, "s", low=0.0, low_inclusive=True)
    t = start + np.arange(int(np.ceil((duration - start) * rate)) + 1) / rate
    return StimulusTrain(times_s=t[t < duration], duration_s=duration, kind="regular",
                         rate_hz=rate)


def single_stimulus(duration_s: float, at_s: float = 0.0) -> StimulusTrain:
    """One stimulus at ``at_s`` (s): a twitch record of ``duration_s`` (s).

    Parameters
    ----------
    duration_s : float
        Record length, s.
    at_s : float
        The stimulus, s (0 <= at_s < duration_s).

    Returns
    -------
    StimulusTrain

    Examples
    --------
    >>> tr = single_stimulus(0.5, at_s=0.1)
    >>> tr.times_s, tr.duration_s
    (array([0.1]), 0.5)
    """
    duration = check_range("duration", duration_s, "s", low=0.0)
    at = check_range("at", at_s, "s", low=0.0, low_inclusive=True)
    if at >= duration:
        raise ParameterError(f"at = {at:g} s is out of range; allowed: 0 <= at < duration "
                             f"({duration:g} s)")
    return StimulusTrain(times_s=np.array([at]), duration_s=duration, kind="single")

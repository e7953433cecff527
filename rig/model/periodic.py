"""Periodic Poisson designs: M independent trains of period T, each played P times.

The best linear approximation (BLA) of a system that may be nonlinear is
measured with periodic excitation (Pintelon & Schoukens, *System
Identification: A Frequency Domain Approach*, 2nd ed. 2012, Ch. 3-4;
Schoukens, Vaes & Pintelon, IEEE Control Syst. 36(3), 2016): repeating one
train P times separates the noise (it changes from period to period) from the
response to the train (it does not), and M independent trains separate the
nonlinear distortion (it changes from realisation to realisation) from the BLA
(it does not). The estimator is :mod:`rig.analysis.bla`.

Layout of one record
--------------------
Realisations follow one another in one record. Realisation m (0-based)
occupies ``P + 1`` consecutive periods: one leading period that is discarded
as the transient (it carries the tail of the previous realisation, or the
start from rest), then its P measured periods. With N samples per period,
realisation m, period p (p = 0 the transient, 1..P measured) is the samples
``[(m*(P + 1) + p)*N, (m*(P + 1) + p + 1)*N)``. There is no silent tail: the
periodic steady state is the point, and T must be long enough for the
slowest mode to die out within one period (the CLI asks for T at least the
default tail of rig.workflows.experiments).

Stimuli are put on the step grid *before* they are repeated (step
``floor(t/dt + 1/2)`` of the period, a stimulus that rounds to the period's
end wraps to its start), so every period holds exactly the same steps and the
steady state is exactly periodic.

Seeds: realisation m draws from ``np.random.default_rng(SeedSequence(seed,
spawn_key=(m,)))``, so realisations are independent and one seed gives the
same design at any dt (up to the rounding above).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError, check_range
from rig.model.stimulus import StimulusTrain

__all__ = ["PeriodicDesign", "PeriodicLayout", "periodic_poisson_design"]

#: Leading periods discarded as the transient, per realisation.
TRANSIENT_PERIODS = 1
#: A period must be a whole number of steps and samples to this relative tolerance.
GRID_TOLERANCE = 1e-9


def _count(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ParameterError(f"{name} = {value!r} is out of range; allowed: an integer >= {low}")
    return int(value)


@dataclass(frozen=True)
class PeriodicLayout:
    """Which samples of a record belong to which realisation and period.

    Attributes
    ----------
    period_s : float
        Period T, s.
    periods : int
        Measured periods per realisation, P (>= 1; the estimator needs >= 2).
    realisations : int
        Independent trains, M (>= 1; the estimator needs >= 2).
    samples_per_period : int
        Samples in one period, N = T / sample interval.
    transient_periods : int
        Leading periods of each realisation that are discarded (1).

    Examples
    --------
    >>> lay = PeriodicLayout(2.0, periods=2, realisations=2, samples_per_period=4)
    >>> lay.n_samples, lay.segment(1, 1)
    (24, slice(16, 20, None))
    """

    period_s: float
    periods: int
    realisations: int
    samples_per_period: int
    transient_periods: int = TRANSIENT_PERIODS

    def __post_init__(self) -> None:
        check_range("period_s", self.period_s, "s")
        _count("periods", self.periods, 1)
        _count("realisations", self.realisations, 1)
        _count("samples_per_period", self.samples_per_period, 1)
        _count("transient_periods", self.transient_periods, 0)

    @property
    def periods_per_realisation(self) -> int:
        """Periods played per realisation, transient included (P + 1)."""
        return self.periods + self.transient_periods

    @property
    def n_samples(self) -> int:
        """Samples in the whole record, M*(P + 1)*N."""
        return self.realisations * self.periods_per_realisation * self.samples_per_period

    def segment(self, realisation: int, period: int) -> slice:
        """Samples of one period (``period`` 0 .. transient_periods-1: the transient)."""
        n = self.samples_per_period
        start = (realisation * self.periods_per_realisation + period) * n
        return slice(start, start + n)

    def split(self, y) -> np.ndarray:
        """The measured periods of a record, shape (M, P, N) (transients left out).

        Raises
        ------
        ParameterError
            If ``y`` does not have :attr:`n_samples` samples.
        """
        y = np.asarray(y, dtype=float)
        if y.ndim != 1 or y.size != self.n_samples:
            raise ParameterError(
                f"the record has {y.size} samples; the periodic layout needs "
                f"{self.n_samples} (M {self.realisations} x (P {self.periods} + "
                f"{self.transient_periods}) x N {self.samples_per_period})")
        y = y.reshape(self.realisations, self.periods_per_realisation, self.samples_per_period)
        return y[:, self.transient_periods:, :]

    def to_meta(self) -> dict:
        """JSON-ready description, with the sample range of every period."""
        segs = []
        for m in range(self.realisations):
            for p in range(self.periods_per_realisation):
                s = self.segment(m, p)
                segs.append({"realisation": m, "period": p - self.transient_periods + 1,
                             "transient": p < self.transient_periods,
                             "first_sample": s.start, "stop_sample": s.stop})
        return {"period_s": float(self.period_s), "periods": self.periods,
                "realisations": self.realisations,
                "samples_per_period": self.samples_per_period,
                "transient_periods": self.transient_periods,
                "segments": segs}

    @classmethod
    def from_meta(cls, d: dict) -> "PeriodicLayout":
        """Inverse of :meth:`to_meta` (the ``segments`` list is implied)."""
        return cls(period_s=float(d["period_s"]), periods=int(d["periods"]),
                   realisations=int(d["realisations"]),
                   samples_per_period=int(d["samples_per_period"]),
                   transient_periods=int(d.get("transient_periods", TRANSIENT_PERIODS)))


@dataclass(frozen=True, eq=False)
class PeriodicDesign:
    """A periodic Poisson experiment: the whole train and its layout.

    Attributes
    ----------
    train : StimulusTrain
        Every stimulus of the record (kind ``"periodic-poisson"``), on the
        step grid, duration M*(P + 1)*T.
    layout : PeriodicLayout
        Sample ranges of the realisations and periods.
    period_times_s : tuple of numpy.ndarray
        Per realisation, the stimulus times within one period, s, from the
        period's start (the same in every period of that realisation).
    dt : float
        Step the stimuli were put on, s.
    """

    train: StimulusTrain
    layout: PeriodicLayout
    period_times_s: tuple
    dt: float


def periodic_poisson_design(rate_hz: float, period_s: float, periods: int,
                            realisations: int, *, seed: int = 0, dt: float,
                            average_steps: int = 1) -> PeriodicDesign:
    """M independent Poisson trains of period T, each played P times after a transient period.

    Parameters
    ----------
    rate_hz : float
        Mean rate of each train, impulses/s (0 < rate <= 1000).
    period_s : float
        Period T, s: a whole number of samples (``dt * average_steps``).
    periods : int
        Measured periods per realisation, P (>= 1).
    realisations : int
        Independent trains, M (>= 1).
    seed : int
        Seed of the design (>= 0); realisation m uses spawn key (m,).
    dt : float
        Simulation step, s.
    average_steps : int
        Steps per logged sample (the sample interval is ``dt*average_steps``).

    Returns
    -------
    PeriodicDesign

    Raises
    ------
    ParameterError
        For a period that is not a whole number of samples, or counts out of range.

    Examples
    --------
    >>> d = periodic_poisson_design(20.0, 2.0, 2, 3, seed=1, dt=1e-4, average_steps=10)
    >>> d.layout.n_samples, d.train.duration_s
    (18000, 18.0)
    >>> t0 = d.period_times_s[0]
    >>> bool(np.allclose(d.train.times_s[:t0.size], t0))
    True
    """
    rate = check_range("rate", rate_hz, "impulses/s")
    if rate > 1000.0:
        raise ParameterError(f"rate = {rate:g} impulses/s is out of range; allowed: > 0 and "
                             "<= 1000 impulses/s")
    T = check_range("period_s", period_s, "s")
    dt = check_range("dt", dt, "s")
    P = _count("periods", periods, 1)
    M = _count("realisations", realisations, 1)
    avg = _count("average_steps", average_steps, 1)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed = {seed!r} is out of range; allowed: an integer >= 0")
    interval = dt * avg
    n_samples = int(round(T / interval))
    if n_samples < 1 or abs(n_samples * interval - T) > GRID_TOLERANCE * T:
        raise ParameterError(
            f"period (--duration) = {T:g} s is not a whole number of samples of "
            f"{interval:g} s; allowed: a multiple of {interval:g} s, e.g. "
            f"{max(1, n_samples) * interval:g} s")
    n_steps = n_samples * avg
    per = P + TRANSIENT_PERIODS
    steps_all, period_times = [], []
    for m in range(M):
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(m,)))
        n = int(rate * T + 10.0 * np.sqrt(rate * T) + 10)
        t = np.cumsum(rng.exponential(1.0 / rate, size=n))
        while t[-1] < T:
            t = np.concatenate([t, t[-1] + np.cumsum(rng.exponential(1.0 / rate, size=n))])
        k = np.floor(t[t < T] / dt + 0.5).astype(np.int64) % n_steps   # wrap: periodic
        k.sort()
        period_times.append(k * dt)
        base = (m * per + np.arange(per, dtype=np.int64)) * n_steps
        steps_all.append((base[:, None] + k[None, :]).ravel())
    steps = np.concatenate(steps_all) if steps_all else np.zeros(0, dtype=np.int64)
    duration = M * per * n_steps * dt
    train = StimulusTrain(times_s=steps * dt, duration_s=duration, kind="periodic-poisson",
                          rate_hz=rate, seed=int(seed))
    layout = PeriodicLayout(period_s=n_steps * dt, periods=P, realisations=M,
                            samples_per_period=n_samples)
    return PeriodicDesign(train=train, layout=layout, period_times_s=tuple(period_times), dt=dt)

"""``rig.twitch`` and ``rig.response``: the two commands' experiments from Python.

Each is two steps, so that a command can refuse bad input before any work
and lock its outputs before the run: :func:`prepare_twitch` /
:func:`prepare_response` check every argument, choose ``dt`` (``"auto"``) and
predict its twitch error (rig.theory.predict.resolve_dt), build the Condition
and run the preflight (rig.engines.check_condition); :meth:`Prepared.run`
simulates and analyses. ``twitch(**kw)`` is ``prepare_twitch(**kw).run()``,
and its ``to_dict()`` is ``rig twitch --json`` without ``format_version`` and
``files`` (the same for ``response``).

A twitch's result carries the lab's timing table
(:class:`~rig.workflows.twitch_timing.TimedTwitchResult`, ``isometric_timing`` in its JSON;
rig.protocols.timing, workloopR's definition) for the isometric load only, and ``None`` for
any other: the definition times the muscle's own isometric force (rise from the stimulus to
the peak, relaxation back), while under a load the transducer reads the load spring's
force, which an inertial load makes ring and cross its set points many times (the last
crossing is then a ring, not the relaxation).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace

import numpy as np

from rig.engines import Condition, ProgressFn, check_condition, check_engine, simulate
from rig.engines.base import check_muscle_load
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.limits import check_engine_limits, check_run_size
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Load, Muscle
from rig.theory import closed_form as cf
from rig.theory.predict import DEFAULT_MAX_ERROR, Prediction, resolve_dt
from rig.workflows.twitch_timing import TimedTwitchResult, twitch_timing
from rig.workflows.experiments import (
    RESPONSE_BINS_PER_BAND,
    TWITCH_DURATION_S,
    ResponseResult,
    TwitchResult,
    analyse_response,
    load_label,
    twitch_condition,
    twitch_result,
)
from rig.workflows.periodic_checks import check_periodic_size, periodic_design
from rig.workflows.trains import (
    RESPONSE_DURATION_S,
    RESPONSE_RATE_HZ,
    analysis_average_steps,
    response_condition,
)

__all__ = ["Prepared", "TimedTwitchResult", "prepare_response", "prepare_twitch", "response",
           "twitch", "twitch_timing"]



@dataclass(frozen=True, eq=False)
class Prepared:
    """An experiment checked and ready to run (:func:`prepare_twitch`, :func:`prepare_response`).

    Attributes
    ----------
    kind : {"twitch", "response", "periodic"}
        What :meth:`run` does with the recording.
    condition : rig.engines.Condition
        What is simulated (its ``dt`` the resolved step).
    prediction : rig.theory.predict.Prediction
        The step, its predicted twitch error and the bound it met.
    engine : str
    nthread : int or None
    progress : callable or None
        ``progress(steps_done, steps_total)``.
    analysis : dict
        The analysis' own arguments (noise, seeds, bands, the periodic design).
    """

    kind: str
    condition: Condition
    prediction: Prediction
    engine: str = "mujoco"
    nthread: int | None = None
    progress: ProgressFn | None = None
    analysis: dict | None = None

    def run(self) -> TwitchResult | ResponseResult:
        """Simulate and analyse: the result with its prediction (``to_dict()``: the command's JSON)."""
        rec = simulate(self.condition, nthread=self.nthread, progress=self.progress,
                       engine=self.engine)
        a = self.analysis or {}
        if self.kind == "twitch":
            res = twitch_result(rec)
            res = TimedTwitchResult(**{f: getattr(res, f) for f in res.__dataclass_fields__},
                                    isometric_timing=twitch_timing(res))
        elif self.kind == "periodic":
            from rig.workflows.linearity import analyse_periodic
            res = analyse_periodic(rec, a["design"], noise_fraction=a["noise_fraction"],
                                   seed=a["seed"], noise_seed=a["noise_seed"],
                                   bins_per_band=a["bins_per_band"])
        else:
            res = analyse_response(rec, noise_fraction=a["noise_fraction"], seed=a["seed"],
                                   noise_seed=a["noise_seed"], bins_per_band=a["bins_per_band"])
        return replace(res, prediction=self.prediction)


def _check_run_options(engine, nthread, nonlinearity) -> Nonlinearity:
    check_engine(engine, nthread)
    if nonlinearity is None:
        return LINEAR
    if not isinstance(nonlinearity, Nonlinearity):
        raise TypeError(f"nonlinearity={nonlinearity!r} is not a Nonlinearity; allowed: "
                        "rig.model.nonlinearity.Nonlinearity (e.g. Nonlinearity.from_paper_units"
                        "(kp3=100)), or None")
    return nonlinearity


def _check_seed(name: str, value, *, optional: bool = False):
    if optional and value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
            or not 0 <= value <= 2 ** 63 - 1:
        raise ParameterError(f"{name}={value!r} is out of range; allowed: an integer >= 0 and "
                             f"<= {2 ** 63 - 1}" + (", or None" if optional else ""),
                             arguments=(name,))
    return int(value)


#: A twitch record must reach past the closed form's time to peak (its features, the peak
#: and its time, need the turn inside the record; one that ends on the rise would report
#: its last sample as the peak).
TWITCH_MIN_PEAKS = 1.0


def _check_twitch_duration(muscle: Muscle, load: Load, duration_s) -> None:
    """Refuse a record that ends before the twitch turns (Eq. 7's time to peak)."""
    try:
        T = float(duration_s)
    except (TypeError, ValueError):
        return                                   # the Condition names a bad type itself
    if not math.isfinite(T) or T <= 0.0:
        return

    def peak_time(t_end: float, n: int) -> float | None:
        t = np.linspace(0.0, t_end, n)
        with np.errstate(all="ignore"):     # a wild load overflows; its own check names it
            g = np.abs(cf.twitch(muscle, load, t, "g"))
        return float(t[int(np.argmax(g))]) if np.all(np.isfinite(g)) else None

    # cheap on the record itself (the peak inside it is all that matters); the peak's time
    # is looked for further only for the message
    inside = peak_time(T, 2001)
    if inside is None or inside < T * (1.0 - 1e-3):
        return
    t_peak = peak_time(max(5.0, 2.0 * T), 100001)
    if t_peak is None:
        return
    if T <= TWITCH_MIN_PEAKS * t_peak:
        raise ParameterError(
            f"duration_s = {T:g} s ends before the twitch has turned: the closed form (Eq. 7) "
            f"peaks at {t_peak * 1e3:.4g} ms; allowed: duration_s > {t_peak:.4g} s (past the "
            "time to peak; a second or so shows the whole twitch)",
            arguments=("duration_s",))


def prepare_twitch(muscle: Muscle, load: Load, *, duration_s: float = TWITCH_DURATION_S,
                   dt: float | str = DEFAULT_DT, integrator: str = "implicitfast",
                   engine: str = "mujoco", nthread: int | None = None,
                   nonlinearity: Nonlinearity | None = None,
                   max_error: float = DEFAULT_MAX_ERROR, progress: ProgressFn | None = None,
                   name: str | None = None) -> Prepared:
    """Check a twitch's arguments and predict its error, before any work (see :func:`twitch`).

    Raises
    ------
    ParameterError
        Naming the argument (``dt``, ``max_error``, ``engine`` ...) and what is allowed.
    TypeError
        For a muscle or load of the wrong type.
    """
    check_muscle_load(muscle, load)
    nl = _check_run_options(engine, nthread, nonlinearity)
    _check_twitch_duration(muscle, load, duration_s)
    pred = resolve_dt(muscle, load, dt, integrator, max_error=max_error, duration_s=duration_s,
                      nonlinearity=nl)
    cond = twitch_condition(muscle, load, dt=pred.dt_s, duration_s=duration_s,
                            integrator=integrator, nonlinearity=nl,
                            name=load_label(load) if name is None else name)
    check_condition(cond, engine)
    return Prepared("twitch", cond, pred, engine=engine, nthread=nthread, progress=progress)


def twitch(muscle: Muscle, load: Load, *, duration_s: float = TWITCH_DURATION_S,
           dt: float | str = DEFAULT_DT, integrator: str = "implicitfast",
           engine: str = "mujoco", nthread: int | None = None,
           nonlinearity: Nonlinearity | None = None, max_error: float = DEFAULT_MAX_ERROR,
           progress: ProgressFn | None = None, name: str | None = None) -> TimedTwitchResult:
    """Simulate one twitch and compare it with the closed form (``rig twitch``).

    Parameters
    ----------
    muscle : Muscle
        The muscle (SI).
    load : Load
        The load (SI; :meth:`Load.from_paper_units` for g/mm, grams).
    duration_s : float
        Record length, s (default :data:`rig.workflows.experiments.TWITCH_DURATION_S`).
    dt : float or "auto"
        Timestep, s; ``"auto"``: the largest step on the grid 1e-3/n s whose
        predicted twitch error is within ``max_error`` (rig.theory.predict).
    integrator : {"implicitfast", "implicit", ...}
        MuJoCo's integrator (rig.model.builder.INTEGRATORS).
    engine : {"mujoco", "lti", "mjx"}
        See :func:`rig.simulate`.
    nthread : int, optional
        Threads of the MuJoCo engine (default: one per core).
    nonlinearity : Nonlinearity, optional
        The variants (rig.model.nonlinearity); default none, the linear model.
    max_error : float
        Bound on the predicted twitch error, a fraction of the peak (0.005 =
        ``--max-error 0.5%``); a ``dt`` beyond it is refused.
    progress : callable, optional
        ``progress(steps_done, steps_total)``.
    name : str, optional
        Label of the recording (default: the load's, ``ke=66 g/mm M=300 g``).

    Returns
    -------
    TimedTwitchResult
        The recording, Eq. (7) at its times, peak, time to peak, period,
        the timing table (isometric load only) and the prediction;
        ``to_dict(every=N)`` is ``rig twitch --json --every N`` without
        ``format_version`` and ``files``.

    Examples
    --------
    >>> import rig
    >>> tw = rig.twitch(rig.preset("plantaris"), rig.Load.from_paper_units(ke=66, M=300),
    ...                 duration_s=0.5)
    >>> tw.max_rel_error < 1e-3                # MuJoCo against Eq. (7), of the peak
    True
    """
    return prepare_twitch(muscle, load, duration_s=duration_s, dt=dt, integrator=integrator,
                          engine=engine, nthread=nthread, nonlinearity=nonlinearity,
                          max_error=max_error, progress=progress, name=name).run()


def prepare_response(muscle: Muscle, load: Load, *, duration_s: float = RESPONSE_DURATION_S,
                     rate_hz: float = RESPONSE_RATE_HZ, seed: int = 0,
                     tail_s: float | None = None, periods: int | None = None,
                     realisations: int | None = None, noise_fraction: float = 0.0,
                     noise_seed: int | None = None, dt: float | str = DEFAULT_DT,
                     integrator: str = "implicitfast", engine: str = "mujoco",
                     nthread: int | None = None, nonlinearity: Nonlinearity | None = None,
                     max_error: float = DEFAULT_MAX_ERROR, progress: ProgressFn | None = None,
                     bins_per_band: int = RESPONSE_BINS_PER_BAND,
                     name: str | None = None) -> Prepared:
    """Check a response's arguments and predict its error, before any work (see :func:`response`).

    Raises
    ------
    ParameterError
        Naming the argument (``dt``, ``periods``, ``tail_s``, ``noise_fraction`` ...).
    TypeError
        For a muscle or load of the wrong type.
    """
    check_muscle_load(muscle, load)
    nl = _check_run_options(engine, nthread, nonlinearity)
    seed = _check_seed("seed", seed)
    noise_seed = _check_seed("noise_seed", noise_seed, optional=True)
    if isinstance(noise_fraction, bool) or not isinstance(noise_fraction, numbers.Real) \
            or not 0.0 <= noise_fraction <= 1.0:
        raise ParameterError(f"noise_fraction={noise_fraction!r} is out of range; allowed: a "
                             "fraction >= 0 and <= 1 (0.05 = 5 % of the force's std)",
                             arguments=("noise_fraction",))
    pred = resolve_dt(muscle, load, dt, integrator, max_error=max_error, nonlinearity=nl)
    dt = pred.dt_s
    check_engine_limits(muscle, load, dt, integrator=integrator)
    design = periodic_design(periods, realisations, tail_s)
    label = load_label(load) if name is None else name
    analysis = {"noise_fraction": float(noise_fraction), "seed": seed, "noise_seed": noise_seed,
                "bins_per_band": bins_per_band}
    if design is not None:
        from rig.workflows.linearity import periodic_condition
        check_periodic_size(*design, duration_s, dt, rate_hz)
        cond, plan = periodic_condition(muscle, load, periods=design[0], realisations=design[1],
                                        duration_s=duration_s, dt=dt, rate_hz=rate_hz,
                                        seed=seed, integrator=integrator, name=label,
                                        nonlinearity=nl)
        check_condition(cond, engine)
        return Prepared("periodic", cond, pred, engine=engine, nthread=nthread,
                        progress=progress, analysis={**analysis, "design": plan})
    check_run_size(duration_s + (tail_s or 0.0), dt, average_steps=analysis_average_steps(dt),
                   rate_hz=rate_hz)
    cond = response_condition(muscle, load, dt=dt, duration_s=duration_s, rate_hz=rate_hz,
                              seed=seed, tail_s=tail_s, integrator=integrator, name=label,
                              nonlinearity=nl)
    check_condition(cond, engine)
    return Prepared("response", cond, pred, engine=engine, nthread=nthread, progress=progress,
                    analysis=analysis)


def response(muscle: Muscle, load: Load, *, duration_s: float = RESPONSE_DURATION_S,
             rate_hz: float = RESPONSE_RATE_HZ, seed: int = 0, tail_s: float | None = None,
             periods: int | None = None, realisations: int | None = None,
             noise_fraction: float = 0.0, noise_seed: int | None = None,
             dt: float | str = DEFAULT_DT, integrator: str = "implicitfast",
             engine: str = "mujoco", nthread: int | None = None,
             nonlinearity: Nonlinearity | None = None, max_error: float = DEFAULT_MAX_ERROR,
             progress: ProgressFn | None = None, bins_per_band: int = RESPONSE_BINS_PER_BAND,
             name: str | None = None) -> ResponseResult:
    """The frequency response to a Poisson train beside Eq. (7), fitted with Eq. (8) (``rig response``).

    Parameters
    ----------
    muscle, load : Muscle, Load
        SI (:meth:`Load.from_paper_units` for g/mm, grams).
    duration_s : float
        Length of the train, s; with ``periods`` the period T of the design.
    rate_hz : float
        Mean rate of the Poisson train, impulses/s.
    seed : int
        Seed of the train (and, with the load, of the noise).
    tail_s : float, optional
        Silence after the train, s (default: 10 time constants of the slowest
        mode, at least 2 s); not with ``periods``.
    periods, realisations : int, optional
        The periodic design (both or neither, each >= 2): ``realisations``
        independent trains each played ``periods`` times after one transient
        period; the result is then a PeriodicResponseResult (the best linear
        approximation with its noise and distortion levels).
    noise_fraction : float
        White noise on the force, a fraction of the noise-free force's std
        over the train (0.05 = ``--noise 5%``; rig.io.noise.add_noise).
    noise_seed : int, optional
        Seed of the noise stream instead of the one derived from ``seed`` and the load.
    dt, integrator, engine, nthread, nonlinearity, max_error, progress, name
        As :func:`twitch` (``dt="auto"`` included).
    bins_per_band : int
        Adjacent DFT lines averaged per estimate.

    Returns
    -------
    ResponseResult or rig.workflows.linearity.PeriodicResponseResult
        ``to_dict()`` is ``rig response --json`` without ``format_version`` and ``files``.

    Examples
    --------
    >>> import rig
    >>> res = rig.response(rig.preset("plantaris"), rig.Load(ke=647.2), duration_s=4.0,
    ...                    engine="lti")
    >>> res.errors()["max_gain_rel_error"] < 0.01      # the estimate against Eq. (7)
    True
    """
    return prepare_response(
        muscle, load, duration_s=duration_s, rate_hz=rate_hz, seed=seed, tail_s=tail_s,
        periods=periods, realisations=realisations, noise_fraction=noise_fraction,
        noise_seed=noise_seed, dt=dt, integrator=integrator, engine=engine, nthread=nthread,
        nonlinearity=nonlinearity, max_error=max_error, progress=progress,
        bins_per_band=bins_per_band, name=name).run()

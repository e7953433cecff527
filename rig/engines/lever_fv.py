"""Force-velocity on the lever: the isotonic quick release and the isovelocity ramp.

Isotonic quick release (:func:`run_isotonic`): an isometric tetanus (the length
held at x = 0 by the length-mode lever), then at ``release_time_s`` the force
is clamped at ``clamp_force_N`` by the force-mode lever. One run, two models:
the rollout is split at the release step r = round(t_r/dt). The length mode
runs steps 0 .. r-1 (its last control holds the stimuli of step r), and its
state at t_r (x1, x1', the activation) starts the force mode, with x = the
held length and x' = 0 (the command's velocity), so that row r of the force
run is the state the length mode would have logged there. The motor's command
ramps from F_r to the clamp over ``release_steps`` steps from step r on.

Variants (``nonlinearity=``, :func:`check_isotonic_variants`): ``fv_vmax`` and
``act_max`` act on the activation's actuator (affine gain, actrange), so the series
spring and the transducer ki*x2 stay exact; both levers are built from their specs
with :func:`rig.model.builder.apply_nonlinearity` and the ranges reached are checked
after the run (DivergenceError). The polynomials (the force-mode lever runs the
linear springs and dashpot) and ``friction`` are refused.

The velocity after the series spring's recoil (:func:`recoil_velocity`): at
the release the series spring shortens at once by (F_r - F_c)/ki (the recoil).
On the rig the ideal lever node (m2 = ki*dt**2) has its own mode at
ki*dt**2/m2 = 1, where semi-implicit Euler's eigenvalues are e^(+-i pi/3): a
ringing of period ``RINGING_PERIOD_STEPS`` = 6 steps, decaying at ~27/s, which
a bare command step would start at the full step's amplitude. So the command
goes from F_r to F_c linearly over ``release_steps`` = 6 steps (a 6-step boxcar
has its zero at that frequency). The velocity is the mean dx/dt over the window
[t_r + w0, t_r + w1], by default w0 = ``VELOCITY_WINDOW_START_S`` = 1 ms and
w1 = w0 + one stimulus period (the tetanus's ripple averages out), taken as the
difference of x averaged over the 6 steps ending at each edge (removing what
ringing is left), divided by w1 - w0. For the linear model the muscle then
obeys B x1' + kp x1 = F_c - C a(t), x = x1 + F_c/ki: the release changes x1'
by (F_c - F_r)/B at once, and the velocity then decays at kp/B (docs/lever.md).

Isovelocity (:func:`run_isovelocity`): during a tetanus, the length program
x = v (t - t_c) (held at its start value before the ramp starts and at its end
value after), through L0 (x = 0) at t_c; a length program, so it runs on
:func:`rig.engines.lever.run_length_program`. The force at the crossing is
the transducer at the step nearest t_c (t_c should lie on a step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from rig.engines.lever import (
    LengthProgramResult,
    step_count,
    program_steps,
    run_length_program,
    run_length_steps,
)
from rig.engines.base import logged_ranges
from rig.engines.lever_force import ForceProgramResult, run_force_steps
from rig.engines.mujoco import mujoco_warnings_captured
from rig.errors import ParameterError, check_range
from rig.model.builder import DEFAULT_DT, check_dt
from rig.model.lever import (
    LEVER_RANGE_M,
    ForceLeverModel,
    LeverModel,
    build_force_lever,
    build_lever,
    check_lever_inertia,
)
from rig.model.nonlinearity import Nonlinearity, variants_or_none
from rig.model.params import Muscle
from rig.model.stimulus import StimulusTrain

#: The ideal force-mode lever's ringing period, steps (module docstring).
RINGING_PERIOD_STEPS = 6
#: Start of the isotonic velocity's default window, s after the release; the window
#: is one stimulus period long (module docstring).
VELOCITY_WINDOW_START_S = 1e-3


def tetanus_times(rate_hz: float, train_duration_s: float, start_s: float = 0.0) -> np.ndarray:
    """A tetanus: floor(f*T) stimuli at start + k/f, k = 0 .. floor(f*T) - 1, s.

    As the lab's DMC counts them (275 Hz for 0.081 s is 22 pulses). f*T within
    1e-9 of an integer counts as that integer (0.29 s at 100 Hz is 29 pulses).

    Examples
    --------
    >>> tetanus_times(275.0, 0.081).size, tetanus_times(100.0, 0.29).size
    (22, 29)
    """
    f = check_range("rate_hz", rate_hz, "Hz")
    T = check_range("train_duration_s", train_duration_s, "s")
    t0 = check_range("train_start_s", start_s, "s", low_inclusive=True)
    n = int(math.floor(f * T + 1e-9))
    return t0 + np.arange(n) / f


@dataclass(frozen=True, eq=False)
class IsotonicResult:
    """An isotonic quick release, one row per step (t_k = k*dt) over the whole run.

    Attributes
    ----------
    time_s, x_m, x1_m, force_N, active_N : numpy.ndarray
        As the lever results (force_N the transducer ki*x2), joined at the release.
    force_command_N : numpy.ndarray
        nan before the release (length mode), the clamp after, N.
    release_step : int
        r: rows < r are the length mode, rows >= r the force mode.
    force_at_release_N : float
        The transducer at t_r (row r), N.
    clamp_force_N : float
        The clamp, N.
    velocity_m_per_s : float
        The velocity after the recoil (:func:`recoil_velocity`), m/s (shortening < 0).
    velocity_window_s : (float, float)
        Its window, s after the release.
    isometric, isotonic : LengthProgramResult, ForceProgramResult
        The two parts as run.
    """

    time_s: np.ndarray
    x_m: np.ndarray
    x1_m: np.ndarray
    force_N: np.ndarray
    active_N: np.ndarray
    force_command_N: np.ndarray
    release_step: int
    force_at_release_N: float
    clamp_force_N: float
    velocity_m_per_s: float
    velocity_window_s: tuple[float, float]
    isometric: LengthProgramResult
    isotonic: ForceProgramResult


def recoil_velocity(x_m, dt: float, release_step: int,
                    window_s: tuple[float, float]) -> float:
    """Mean dx/dt over [t_r + w0, t_r + w1], each edge's x the mean of the 6 steps ending there, m/s.

    Parameters
    ----------
    x_m : 1-D array
        Lengths, m, one per step over the whole run.
    dt : float
        Timestep, s.
    release_step : int
        r, the release's row.
    window_s : (float, float)
        (w0, w1), s after the release, w0 >= 6 dt, w1 > w0.
    """
    w0, w1 = _window(window_s, dt)
    x = np.asarray(x_m, dtype=float)
    a, b = release_step + int(round(w0 / dt)), release_step + int(round(w1 / dt))
    if b >= x.size:
        raise ParameterError(f"window_s = {window_s!r} s ends after the record "
                             f"({(x.size - 1 - release_step) * dt:g} s after the release)",
                             arguments=("window_s",))
    p = RINGING_PERIOD_STEPS
    return float((np.mean(x[b - p + 1:b + 1]) - np.mean(x[a - p + 1:a + 1])) / ((b - a) * dt))


def _window(window_s, dt: float) -> tuple[float, float]:
    try:
        w0, w1 = (float(w) for w in window_s)
    except (TypeError, ValueError):
        raise ParameterError(f"velocity_window_s = {window_s!r} is not two times in s",
                             arguments=("velocity_window_s",)) from None
    if not (math.isfinite(w0) and math.isfinite(w1)) or w0 < RINGING_PERIOD_STEPS * dt \
            or w1 <= w0:
        raise ParameterError(f"velocity_window_s = ({w0:g}, {w1:g}) s is out of range; allowed: "
                             f"{RINGING_PERIOD_STEPS * dt:g} s <= w0 < w1",
                             arguments=("velocity_window_s",))
    return w0, w1


def run_isotonic(muscle: Muscle, *, rate_hz: float, train_duration_s: float,
                 release_time_s: float, clamp_force_N: float | None = None,
                 clamp_fraction: float | None = None, duration_s: float | None = None,
                 train_start_s: float = 0.0, hold_length_m: float = 0.0,
                 dt: float = DEFAULT_DT, lever_inertia_kg: float | None = None,
                 velocity_window_s: tuple[float, float] | None = None,
                 release_steps: int = RINGING_PERIOD_STEPS,
                 integrator: str = "implicitfast",
                 nonlinearity: Nonlinearity | None = None) -> IsotonicResult:
    """An isometric tetanus, then a quick release to a force clamp (module docstring).

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    rate_hz, train_duration_s, train_start_s : float
        The tetanus (:func:`tetanus_times`): Hz, s, s.
    release_time_s : float
        t_r, s (> 0, on the step grid to the nearest step).
    clamp_force_N : float, optional
        The clamp, N (>= 0: the lever cannot push a muscle to a negative force).
    clamp_fraction : float, optional
        Or the clamp as a fraction of the force at the release (>= 0); exactly
        one of the two.
    duration_s : float, optional
        Record length, s (default the release + the window's end + 1 ms).
    hold_length_m : float
        The held length before the release, m (|x| <= LEVER_RANGE_M).
    dt : float
        Timestep, s.
    lever_inertia_kg : float, optional
        The force-mode lever's inertia, kg (None: ideal).
    velocity_window_s : (float, float), optional
        Where the velocity is read, s after the release (default 1 ms to
        1 ms + 1/rate_hz: one stimulus period).
    release_steps : int
        Steps over which the command goes from F_r to the clamp (default 6, the
        ideal lever node's ringing period; 1: a bare step).
    integrator : {"implicitfast", "implicit"}
        MuJoCo integrator.
    nonlinearity : Nonlinearity, optional
        The muscle's variants: ``fv_vmax`` and ``act_max`` only
        (:func:`check_isotonic_variants`; module docstring). None or a linear one:
        the linear levers.

    Returns
    -------
    IsotonicResult

    Raises
    ------
    ParameterError
        Bad arguments or variants the clamp cannot run, before any work.
    DivergenceError
        A variant's range left during the run (a shortening speed past vmax).
    """
    variants = check_isotonic_variants(nonlinearity)
    dt = check_dt(dt)
    tr = check_range("release_time_s", release_time_s, "s")
    r = int(round(tr / dt))
    if r < 1:
        raise ParameterError(f"release_time_s = {tr:g} s is out of range; allowed: >= dt = {dt:g} s",
                             arguments=("release_time_s",))
    if isinstance(release_steps, bool) or not isinstance(release_steps, (int, np.integer)) \
            or release_steps < 1:
        raise ParameterError(f"release_steps = {release_steps!r} is out of range; allowed: an "
                             "integer >= 1 (steps)", arguments=("release_steps",))
    f = _check_rate(rate_hz, dt)
    w0, w1 = _window((VELOCITY_WINDOW_START_S, VELOCITY_WINDOW_START_S + 1.0 / f)
                     if velocity_window_s is None else velocity_window_s, dt)
    total = tr + w1 + 1e-3 if duration_s is None else duration_s
    n = step_count(total, dt)
    if r + int(round(w1 / dt)) >= n:
        raise ParameterError(f"duration_s = {total:g} s ends before the velocity window "
                             f"(release_time_s = {tr:g} s + {w1:g} s); allowed: > {tr + w1:g} s",
                             arguments=("duration_s", "release_time_s", "velocity_window_s"))
    if (clamp_force_N is None) == (clamp_fraction is None):
        raise ParameterError("give exactly one of clamp_force_N (N) and clamp_fraction "
                             "(of the force at release)",
                             arguments=("clamp_force_N", "clamp_fraction"))
    if clamp_force_N is not None:
        check_range("clamp_force_N", clamp_force_N, "N", low_inclusive=True)
    else:
        check_range("clamp_fraction", clamp_fraction, "(of the force at release)",
                    low_inclusive=True)
    hold = program_steps(np.full(r, float(hold_length_m)), dt, None) if r else None
    times = tetanus_times(rate_hz, train_duration_s, train_start_s)
    train = StimulusTrain(times[times < n * dt], n * dt)      # a train past the record is cut
    idx = train.step_indices(dt)
    if variants is None:
        lever = build_lever(muscle, dt, integrator)
        force_lever = build_force_lever(muscle, dt, integrator, lever_inertia_kg)
    else:
        lever, force_lever = _variant_levers(muscle, variants, dt, integrator,
                                             check_lever_inertia(lever_inertia_kg))
    with mujoco_warnings_captured():
        iso = run_length_steps(lever, hold, idx)
        start = replace(iso.final_state, x_m=float(hold_length_m), v_m_per_s=0.0)
        F_r = muscle.ki * (start.x_m - start.x1_m)
        clamp = float(clamp_force_N) if clamp_force_N is not None else float(clamp_fraction) * F_r
        after = idx[idx > r] - r                # step r's own stimuli are in the state
        ramp = np.minimum(np.arange(1, n - r + 1), release_steps) / release_steps
        ton = run_force_steps(force_lever, F_r + (clamp - F_r) * ramp, after, start,
                              first_step=r)
    x = np.concatenate([iso.x_command_m, ton.x_m])
    x1 = np.concatenate([iso.x1_m, ton.x1_m])
    if variants is not None:
        variants.check_ranges(muscle, logged_ranges(x1, x, dt, False), before_run=False)
    return IsotonicResult(
        time_s=np.arange(n) * dt, x_m=x, x1_m=x1,
        force_N=np.concatenate([iso.force_N, ton.force_N]),
        active_N=np.concatenate([iso.active_N, ton.active_N]),
        force_command_N=np.concatenate([np.full(r, np.nan), ton.force_command_N]),
        release_step=r, force_at_release_N=float(F_r), clamp_force_N=clamp,
        velocity_m_per_s=recoil_velocity(x, dt, r, (w0, w1)), velocity_window_s=(w0, w1),
        isometric=iso, isotonic=ton)


def check_isotonic_variants(nonlinearity: Nonlinearity | None) -> Nonlinearity | None:
    """The variants the force clamp runs (fv_vmax, act_max), or None for the linear muscle.

    Raises
    ------
    ParameterError
        Not a Nonlinearity, or a polynomial spring/dashpot or friction (named).
    """
    nonlinearity = variants_or_none(nonlinearity)
    if nonlinearity is None:
        return None
    others = list(nonlinearity.polynomial) + (["friction"] if nonlinearity.friction else [])
    if others:
        raise ParameterError(f"{', '.join(others)} under the isotonic clamp: not supported (the "
                             "force-mode lever runs the linear springs and dashpot); allowed: "
                             "fv_vmax and act_max", arguments=tuple(others))
    return nonlinearity


def _variant_levers(muscle: Muscle, nl: Nonlinearity, dt: float, integrator: str,
                    inertia: float) -> tuple[LeverModel, ForceLeverModel]:
    """The length- and force-mode levers with ``nl`` written in (module docstring)."""
    length = build_lever(muscle, dt, integrator, nonlinearity=nl)
    force = build_force_lever(muscle, dt, integrator, inertia, nonlinearity=nl)
    return length, force


def _check_rate(rate_hz, dt: float) -> float:
    """A tetanus rate in Hz: > 0 and at most the step rate 1/dt (one stimulus per step)."""
    f = check_range("rate_hz", rate_hz, "Hz")
    if f > 1.0 / dt:
        raise ParameterError(f"rate_hz = {f:g} Hz is out of range; allowed: > 0 and <= 1/dt = "
                             f"{1.0 / dt:g} Hz (one stimulus per step)", arguments=("rate_hz",))
    return f


def isovelocity_program(velocity_m_per_s: float, crossing_time_s: float, ramp_start_s: float,
                        ramp_end_s: float):
    """x(t) = v (t - t_c) on [ramp_start, ramp_end], held at its end values outside, m.

    Refused where the ramp leaves +-LEVER_RANGE_M (the lever's range).
    """
    v = float(velocity_m_per_s)
    if not math.isfinite(v):
        raise ParameterError(f"velocity_m_per_s = {velocity_m_per_s!r} m/s is not finite",
                             arguments=("velocity_m_per_s",))
    tc = check_range("crossing_time_s", crossing_time_s, "s")
    ta = check_range("ramp_start_s", ramp_start_s, "s", low_inclusive=True)
    tb = check_range("ramp_end_s", ramp_end_s, "s")
    if not ta < tc < tb:
        raise ParameterError(f"ramp_start_s = {ta:g} s, crossing_time_s = {tc:g} s, ramp_end_s = "
                             f"{tb:g} s; allowed: ramp_start_s < crossing_time_s < ramp_end_s",
                             arguments=("ramp_start_s", "crossing_time_s", "ramp_end_s"))
    reach = max(abs(v) * (tc - ta), abs(v) * (tb - tc))
    if reach > LEVER_RANGE_M:
        raise ParameterError(f"velocity_m_per_s = {v:g} m/s over the ramp ({ta:g} to {tb:g} s) "
                             f"reaches |x| = {reach:g} m; allowed: |x| <= {LEVER_RANGE_M:g} m",
                             arguments=("velocity_m_per_s",))
    return lambda t: v * (np.clip(t, ta, tb) - tc)


def run_isovelocity(muscle: Muscle, *, velocity_m_per_s: float, crossing_time_s: float,
                    ramp_start_s: float, rate_hz: float, train_duration_s: float,
                    train_start_s: float = 0.0, ramp_end_s: float | None = None,
                    duration_s: float | None = None, dt: float = DEFAULT_DT,
                    integrator: str = "implicitfast") -> tuple[float, LengthProgramResult]:
    """A ramp through L0 (x = 0) at ``crossing_time_s`` during a tetanus: (force there in N, run).

    ``ramp_end_s`` defaults to the record's end, ``duration_s`` to the crossing
    + 10 ms; times in s, the velocity in m/s (shortening < 0).
    """
    dt = check_dt(dt)
    _check_rate(rate_hz, dt)
    tc = check_range("crossing_time_s", crossing_time_s, "s")
    if abs(tc / dt - round(tc / dt)) > 1e-6:
        raise ParameterError(f"crossing_time_s = {tc:g} s is not on the step grid (dt = {dt:g} s); "
                             "allowed: a whole number of steps, where the force at L0 is sampled",
                             arguments=("crossing_time_s", "dt"))
    total = tc + 0.01 if duration_s is None else check_range("duration_s", duration_s, "s")
    if total <= tc:
        raise ParameterError(f"duration_s = {total:g} s ends before crossing_time_s = {tc:g} s",
                             arguments=("duration_s", "crossing_time_s"))
    prog = isovelocity_program(velocity_m_per_s, tc, ramp_start_s,
                               total if ramp_end_s is None else ramp_end_s)
    times = tetanus_times(rate_hz, train_duration_s, train_start_s)
    res = run_length_program(muscle, prog, times[times < step_count(total, dt) * dt], dt, total,
                             integrator)
    return float(res.force_N[int(round(tc / dt))]), res

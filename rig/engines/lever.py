"""Length control on MuJoCo: a commanded length program and a stimulus train, force out.

:func:`run_length_program` steps the lever model (:mod:`rig.model.lever`) with
MuJoCo's C rollout; no Python per-step loop. Each step's control vector is
``[ctrl, mocap_pos]`` (``control_spec = mjSTATE_CTRL | mjSTATE_MOCAP_POS``):

* ``ctrl`` carries the stimuli exactly as :mod:`rig.engines.mujoco` applies them:
  the control of step k is ``impulse_control`` times the stimuli of step k+1, so
  that the active state at t_{k+1} holds them; the stimuli of step 0 are the
  initial activation;
* ``mocap_pos`` puts the lever at ``LEVER_X0_M + x(t_k)``. Rollout writes it
  into ``MjData`` before ``mj_step``, so step k's kinematics, forces and sensors
  all see the commanded x(t_k) (the lever is not integrated: no servo error).

Time alignment as in the mujoco engine: rollout's sensors of step k are
computed from the state at t_k, so row k of every output is t_k = k*dt, before
that step's motion, aligned with the command x(t_k) and the stimuli of step k.
The muscle starts at rest (x1 = 0, x1' = 0) whatever x(0) is.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from rig.engines.base import logged_ranges
from rig.engines.mujoco import CHUNK_STEPS, mujoco_warnings_captured
from rig.errors import DivergenceError, ParameterError
from rig.model.builder import DEFAULT_DT, NodeMasses, check_dt
from rig.model.lever import (
    CONTROL_SPEC,
    LEVER_POSITION_SENSOR,
    LEVER_RANGE_M,
    LEVER_X0_M,
    SERIES_LENGTH_SENSOR,
    LeverModel,
    build_lever,
)
from rig.model.params import Muscle
from rig.model.stimulus import StimulusTrain, stimulus_counts


#: MuJoCo warnings that end a run: the same four as rig.engines.mujoco's private list
#: (one list when that engine makes its own public).
FATAL_WARNINGS = {
    int(mujoco.mjtWarning.mjWARN_BADQACC): "acceleration",
    int(mujoco.mjtWarning.mjWARN_BADQVEL): "velocity",
    int(mujoco.mjtWarning.mjWARN_BADQPOS): "position",
    int(mujoco.mjtWarning.mjWARN_BADCTRL): "control",
}


@dataclass(frozen=True)
class LeverState:
    """The muscle's mechanical state at one instant (SI), carried across a rollout split.

    Attributes
    ----------
    x_m, v_m_per_s : float
        Whole-muscle length change and its rate (the lever's position and velocity).
    x1_m, v1_m_per_s : float
        The contractile node's length change and rate.
    activation : float
        The active state a (impulses; the force is C*a).
    """

    x_m: float = 0.0
    v_m_per_s: float = 0.0
    x1_m: float = 0.0
    v1_m_per_s: float = 0.0
    activation: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x_m", "v_m_per_s", "x1_m", "v1_m_per_s", "activation"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) \
                    or not math.isfinite(v):
                raise ParameterError(f"initial_state.{name} = {v!r} is not a finite number",
                                     arguments=("initial_state",))


@dataclass(frozen=True, eq=False)
class LengthProgramResult:
    """What one length-controlled run logged, one row per step (t_k = k*dt).

    Attributes
    ----------
    time_s : numpy.ndarray
        t_k, s.
    x_m : numpy.ndarray
        Whole-muscle length change the lever actually imposed (its site's world
        position minus ``LEVER_X0_M``), m; lengthening positive.
    x_command_m : numpy.ndarray
        The commanded program at t_k, m.
    x1_m : numpy.ndarray
        Length change of the parallel group (contractile node), m.
    x2_m : numpy.ndarray
        Length change of the series spring (its length minus its rest length), m.
    force_N : numpy.ndarray
        The transducer: tension of the series spring ki*x2 (Eq. 20), N; positive
        when the muscle pulls on the lever.
    active_N : numpy.ndarray
        Active-state force C*a, N.
    stimulus_counts : numpy.ndarray
        Stimuli on each step, int.
    stimulus_times_s : numpy.ndarray
        The stimulus times the run used (each on its nearest step), s.
    muscle : Muscle
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : str
        MuJoCo integrator.
    masses : NodeMasses
        Node masses simulated (m1 = (ki + kp)*dt**2; m2 nan: the lever is a mocap body).
    final_state : LeverState or None
        The state at t_n = n*dt, after the last step: x1, v1 and the activation
        MuJoCo left there; x_m and v_m_per_s are the program's last value and
        last slope (the lever is data, not state).
    """

    time_s: np.ndarray
    x_m: np.ndarray
    x_command_m: np.ndarray
    x1_m: np.ndarray
    x2_m: np.ndarray
    force_N: np.ndarray
    active_N: np.ndarray
    stimulus_counts: np.ndarray
    stimulus_times_s: np.ndarray
    muscle: Muscle
    dt: float
    integrator: str
    masses: NodeMasses
    final_state: LeverState | None = None

    @property
    def max_tracking_error_m(self) -> float:
        """Largest |x - x_command| over the run, m."""
        return float(np.max(np.abs(self.x_m - self.x_command_m))) if self.x_m.size else 0.0


def program_steps(x_m, dt: float, duration_s: float | None) -> np.ndarray:
    """The commanded length at each step t_k = k*dt, m, checked.

    Parameters
    ----------
    x_m : array_like or callable
        One value per step (then ``duration_s`` may be None: len(x_m)*dt), or a
        vectorised callable of t (s, a numpy array) returning metres.
    dt : float
        Timestep, s.
    duration_s : float or None
        Record length, s; ``round(duration_s/dt)`` steps, as a StimulusTrain counts them.

    Raises
    ------
    ParameterError
        A length of the wrong size, non-finite, or beyond +-``LEVER_RANGE_M``; a
        callable without duration_s.
    """
    x = per_step(x_m, "x_m", "length (m)", dt, duration_s)
    bad = ~np.isfinite(x) | (np.abs(x) > LEVER_RANGE_M)
    if bad.any():
        k = int(np.argmax(bad))
        raise ParameterError(f"x_m = {float(x[k])!r} m at t = {k * dt:g} s is out of range; allowed: "
                             f"finite, |x| <= {LEVER_RANGE_M:g} m ({1e3 * LEVER_RANGE_M:g} mm)",
                             arguments=("x_m",))
    return x


def per_step(program, name: str, what: str, dt: float, duration_s: float | None) -> np.ndarray:
    """A program as one value per step: an array, or a vectorised callable of t.

    ``name`` is the argument's name and ``what`` its quantity with its unit, for the
    messages; ``duration_s`` is needed with a callable and, with an array, must match it.
    """
    if callable(program):
        if duration_s is None:
            raise ParameterError(f"{name} is a callable of t but duration_s is None; allowed: "
                                 "duration_s > 0 s", arguments=("duration_s",))
        n = step_count(duration_s, dt)
        return np.broadcast_to(np.asarray(program(np.arange(n) * dt), dtype=float),
                               (n,)).copy()
    v = np.asarray(program, dtype=float)
    if v.ndim != 1 or v.size == 0:
        raise ParameterError(f"{name} has shape {v.shape}; allowed: a 1-D array, one {what} "
                             "per step, or a callable of t", arguments=(name,))
    n = v.size if duration_s is None else step_count(duration_s, dt)
    if v.size != n:
        raise ParameterError(f"{name} has {v.size} values but duration_s = {duration_s:g} s at "
                             f"dt = {dt:g} s is {n} steps; allowed: one value per step",
                             arguments=(name, "duration_s"))
    return v


def step_count(duration_s: float, dt: float) -> int:
    if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float, np.floating)) \
            or not math.isfinite(duration_s) or duration_s <= 0:
        raise ParameterError(f"duration_s = {duration_s!r} is out of range; allowed: > 0 s",
                             arguments=("duration_s",))
    return max(1, int(round(duration_s / dt)))


def run_length_program(muscle: Muscle, x_m: np.ndarray | Callable[[np.ndarray], np.ndarray],
                       stimulus_times_s=(), dt: float = DEFAULT_DT,
                       duration_s: float | None = None,
                       integrator: str = "implicitfast", *,
                       chunk_steps: int = CHUNK_STEPS,
                       nonlinearity=None) -> LengthProgramResult:
    """Impose a length program on the muscle, stimulate it, and record the force.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    x_m : array_like or callable
        Whole-muscle length change x(t), m (lengthening positive): one value per
        step t_k = k*dt, or a vectorised callable of t in s.
    stimulus_times_s : array_like
        Stimulus times, s, in [0, duration); each falls on its nearest step
        (:mod:`rig.model.stimulus`).
    dt : float
        Timestep, s.
    duration_s : float, optional
        Record length, s (default len(x_m)*dt; required for a callable).
    integrator : {"implicitfast", "implicit"}
        MuJoCo integrator.
    chunk_steps : int
        Steps per rollout call (bounds memory).
    nonlinearity : rig.model.nonlinearity.Nonlinearity, optional
        Variants written into the lever (checked by the caller for the lever:
        :func:`rig.protocols.lever_run.check_variants`); the force of a ki2/ki3
        series spring is its own law (``Nonlinearity.series_force``), and the
        ranges reached are checked after the run. None: linear.

    Returns
    -------
    LengthProgramResult
        One row per step.

    Raises
    ------
    ParameterError
        Bad arguments (before any work).
    DivergenceError
        MuJoCo flagged a bad acceleration/velocity/position/control, or a state
        became non-finite.

    Examples
    --------
    >>> import numpy as np, rig
    >>> res = run_length_program(rig.preset("plantaris"), lambda t: 1e-3 * np.sin(20 * t),
    ...                          [0.01], duration_s=0.02)
    >>> res.force_N.size, res.max_tracking_error_m < 1e-15
    (1000, True)
    """
    dt = check_dt(dt)
    x = program_steps(x_m, dt, duration_s)
    n = x.size
    train = StimulusTrain(np.asarray(stimulus_times_s, dtype=float).ravel(), n * dt)
    nl = None if nonlinearity is None or nonlinearity.is_linear else nonlinearity
    lever = build_lever(muscle, dt, integrator, nonlinearity=nl)
    with mujoco_warnings_captured():
        res = run_length_steps(lever, x, train.step_indices(dt), int(chunk_steps))
    if nl is None:
        return res
    if nl.ki2 or nl.ki3:
        res = replace(res, force_N=nl.series_force(muscle.ki, res.x2_m))
    nl.check_ranges(muscle, logged_ranges(res.x1_m, res.x_m, dt, False), before_run=False)
    return res


def run_length_steps(lever: LeverModel, x: np.ndarray, idx: np.ndarray,
                     chunk: int = CHUNK_STEPS) -> LengthProgramResult:
    """Run checked inputs on a built lever (the engine's core, for :mod:`rig.engines.lever_fv`).

    ``idx`` are the stimuli's step indices; one at step len(x) goes into the last
    step's control, so that ``final_state`` holds it (a rollout split there).
    """
    return _run(lever, x, idx, chunk)


def _run(lever: LeverModel, x: np.ndarray, idx: np.ndarray, chunk: int) -> LengthProgramResult:
    model, dt, n = lever.model, lever.dt, x.size
    data = mujoco.MjData(model)
    data.act[0] = lever.initial_activation(int(np.count_nonzero(idx == 0)))
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, data, state0, full)
    state0 = state0[None, :]
    ncontrol = mujoco.mj_stateSize(model, CONTROL_SPEC)
    mocap = 1 + 3 * lever.mocap_index                   # after the one ctrl, x of the lever
    s1, sa, sp, sl = (lever.sensor_slice(k) for k in ("length_x1", "active_force",
                                                         LEVER_POSITION_SENSOR,
                                                         SERIES_LENGTH_SENSOR))
    out = {k: np.empty(n) for k in ("x", "x1", "L", "act")}
    pool = mj_rollout.Rollout(nthread=0)
    try:
        for start in range(0, n, max(1, chunk)):
            m = min(chunk, n - start)
            control = np.zeros((1, m, ncontrol))
            control[0, :, 0] = stimulus_counts(idx, start + 1, m) * lever.impulse_control
            control[0, :, mocap] = LEVER_X0_M + x[start:start + m]
            state, sens = pool.rollout(model, [data], state0, control, control_spec=CONTROL_SPEC)
            check_health(data, start, dt)
            for key, sl_ in (("x", sp), ("x1", s1), ("L", sl), ("act", sa)):
                out[key][start:start + m] = sens[0, :, sl_.start]
            state0 = np.ascontiguousarray(state[:, -1, :])
    finally:
        pool.close()
    x_followed = out["x"] - LEVER_X0_M
    x2 = out["L"] - lever.rest_length_m
    bad = ~(np.isfinite(out["x1"]) & np.isfinite(x2))
    if bad.any():
        k = int(np.argmax(bad))
        raise DivergenceError(f"the lever run diverged at t = {k * dt:.6g} s (non-finite state) "
                              f"with dt = {dt:g} s and integrator {lever.integrator}; "
                              "check the parameters or try a smaller dt")
    final = state0[0]                    # full physics state: time, qpos, qvel, act, ...
    oq = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)
    ov, oa = oq + model.nq, oq + model.nq + model.nv
    slope = float(x[-1] - x[-2]) / dt if n > 1 else 0.0
    return LengthProgramResult(
        time_s=np.arange(n) * dt, x_m=x_followed, x_command_m=x.copy(), x1_m=out["x1"],
        x2_m=x2, force_N=lever.series_force(out["L"]), active_N=out["act"],
        stimulus_counts=stimulus_counts(idx, 0, n), stimulus_times_s=idx[idx < n] * dt,
        muscle=lever.muscle, dt=dt, integrator=lever.integrator, masses=lever.masses,
        final_state=LeverState(x_m=float(x[-1]), v_m_per_s=slope, x1_m=float(final[oq]),
                               v1_m_per_s=float(final[ov]), activation=float(final[oa])))


def check_health(data, start: int, dt: float) -> None:
    """MuJoCo's own instability flags (:data:`FATAL_WARNINGS`) after a chunk."""
    for i, name in FATAL_WARNINGS.items():
        w = data.warning[i]
        if w.number > 0:
            raise DivergenceError(
                f"the lever run: MuJoCo flagged a bad {name} (DOF {w.lastinfo}) in the chunk "
                f"starting at t = {start * dt:.6g} s with dt = {dt:g} s; check the parameters "
                "or try a smaller dt")

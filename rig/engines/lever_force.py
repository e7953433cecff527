"""Force control on MuJoCo: a commanded force program and a stimulus train, length out.

:func:`run_force_program` steps the force-mode lever (:func:`rig.model.lever.build_force_lever`:
the load slider x with a ``motor`` on it, ke = D = 0) with MuJoCo's C rollout; no
Python per-step loop. Each step's control vector is ``[active_state, lever_motor]``
(``control_spec = mjSTATE_CTRL``):

* ``active_state`` carries the stimuli exactly as :mod:`rig.engines.lever` does
  (the control of step k is ``impulse_control`` times the stimuli of step k+1);
* ``lever_motor`` is the commanded force of step k, F_cmd(t_k) in N (positive
  stretches the muscle). The motor's force is the command exactly; the
  transducer reads the muscle's tension ki*x2 at the lever, which is the command
  minus the lever node's inertial force m2*x'' (m2 = max(lever inertia, ki*dt**2)).

Row k of every output is t_k = k*dt, before that step's motion (as the other
engines). The run starts at rest at x = 0, or from a :class:`LeverState`
(the isotonic release, :mod:`rig.engines.lever_fv`, carries the length mode's
state over).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from rig.engines.lever import LeverState, check_health, per_step
from rig.engines.mujoco import CHUNK_STEPS, mujoco_warnings_captured
from rig.errors import DivergenceError, ParameterError
from rig.model.builder import DEFAULT_DT, NodeMasses, check_dt
from rig.model.lever import FORCE_CONTROL_SPEC, ForceLeverModel, build_force_lever
from rig.model.params import Muscle
from rig.model.stimulus import StimulusTrain, stimulus_counts

#: The full physics state's components, in MuJoCo's bit order.
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True, eq=False)
class ForceProgramResult:
    """What one force-controlled run logged, one row per step (t_k = k*dt).

    Attributes
    ----------
    time_s : numpy.ndarray
        t_k, s.
    x_m, v_m_per_s : numpy.ndarray
        The lever's position x (whole-muscle length change, lengthening positive), m,
        and velocity, m/s.
    x1_m : numpy.ndarray
        Length change of the contractile node, m.
    force_N : numpy.ndarray
        The transducer: the muscle's tension at the lever ki*x2 (Eq. 20), N.
    force_command_N : numpy.ndarray
        The commanded force of each step (the motor's force), N.
    active_N : numpy.ndarray
        Active-state force C*a, N.
    stimulus_counts : numpy.ndarray
        Stimuli on each step, int.
    stimulus_times_s : numpy.ndarray
        The stimulus times the run used (each on its nearest step), s.
    final_state : LeverState
        The state at t_n = n*dt, after the last step.
    muscle : Muscle
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : str
        MuJoCo integrator.
    masses : NodeMasses
        Node masses simulated (m2 = max(lever inertia, ki*dt**2)).
    lever_inertia_kg : float
        The lever inertia asked for, kg (0: ideal).
    """

    time_s: np.ndarray
    x_m: np.ndarray
    v_m_per_s: np.ndarray
    x1_m: np.ndarray
    force_N: np.ndarray
    force_command_N: np.ndarray
    active_N: np.ndarray
    stimulus_counts: np.ndarray
    stimulus_times_s: np.ndarray
    final_state: LeverState
    muscle: Muscle
    dt: float
    integrator: str
    masses: NodeMasses
    lever_inertia_kg: float

    @property
    def inertial_force_N(self) -> np.ndarray:
        """Command minus transducer, N: the lever node's m2*x'' (0 for a massless lever)."""
        return self.force_command_N - self.force_N


def force_steps(F_N, dt: float, duration_s: float | None) -> np.ndarray:
    """The commanded force at each step t_k = k*dt, N, checked.

    Parameters
    ----------
    F_N : array_like or callable
        One value per step (then ``duration_s`` may be None), or a vectorised
        callable of t (s) returning newtons.
    dt : float
        Timestep, s.
    duration_s : float or None
        Record length, s.

    Raises
    ------
    ParameterError
        A force of the wrong size or non-finite; a callable without duration_s.
    """
    F = per_step(F_N, "F_N", "force (N)", dt, duration_s)
    bad = ~np.isfinite(F)
    if bad.any():
        k = int(np.argmax(bad))
        raise ParameterError(f"F_N = {float(F[k])!r} N at t = {k * dt:g} s is out of range; "
                             "allowed: finite", arguments=("F_N",))
    return F


def run_force_program(muscle: Muscle, F_N: np.ndarray | Callable[[np.ndarray], np.ndarray],
                      stimulus_times_s=(), dt: float = DEFAULT_DT,
                      duration_s: float | None = None, lever_inertia_kg: float | None = None,
                      integrator: str = "implicitfast", *,
                      initial_state: LeverState | None = None,
                      chunk_steps: int = CHUNK_STEPS) -> ForceProgramResult:
    """Command the force on the muscle, stimulate it, and record its length.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    F_N : array_like or callable
        Commanded force, N (positive stretches the muscle): one value per step
        t_k = k*dt, or a vectorised callable of t in s.
    stimulus_times_s : array_like
        Stimulus times, s, in [0, duration); each on its nearest step.
    dt : float
        Timestep, s.
    duration_s : float, optional
        Record length, s (default len(F_N)*dt; required for a callable).
    lever_inertia_kg : float, optional
        The lever's inertia as a mass on x, kg (>= 0; None: the ideal lever, only
        the node mass ki*dt**2).
    integrator : {"implicitfast", "implicit"}
        MuJoCo integrator.
    initial_state : LeverState, optional
        State at t = 0 (default: at rest at x = 0 with a_0 = the stimuli of step 0).
        Given, the stimuli of step 0 add to its activation, so that a run split
        at t_s (the second part from the first's ``final_state``, its stimuli
        shifted by t_s) is the whole run, a stimulus at t_s included.
    chunk_steps : int
        Steps per rollout call (bounds memory).

    Returns
    -------
    ForceProgramResult

    Raises
    ------
    ParameterError
        Bad arguments (before any work).
    DivergenceError
        MuJoCo flagged a bad state, or a state became non-finite.

    Examples
    --------
    >>> import rig
    >>> res = run_force_program(rig.preset("plantaris"), lambda t: 0.0 * t + 0.5,
    ...                         duration_s=0.01)
    >>> res.x_m.size, bool(res.x_m[-1] > 0)
    (500, True)
    """
    dt = check_dt(dt)
    F = force_steps(F_N, dt, duration_s)
    if initial_state is not None and not isinstance(initial_state, LeverState):
        raise ParameterError(f"initial_state = {initial_state!r} is not a LeverState or None",
                             arguments=("initial_state",))
    train = StimulusTrain(np.asarray(stimulus_times_s, dtype=float).ravel(), F.size * dt)
    lever = build_force_lever(muscle, dt, integrator, lever_inertia_kg)
    with mujoco_warnings_captured():
        return run_force_steps(lever, F, train.step_indices(dt), initial_state,
                               int(chunk_steps))


def _state_offsets(model) -> tuple[int, int, int]:
    """Offsets of qpos, qvel and act in the full physics state vector."""
    size = mujoco.mj_stateSize
    t = size(model, mujoco.mjtState.mjSTATE_TIME)
    q = size(model, mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS)
    v = size(model, mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS
             | mujoco.mjtState.mjSTATE_QVEL)
    return t, q, v


def run_force_steps(lever: ForceLeverModel, F: np.ndarray, idx: np.ndarray,
                    initial_state: LeverState | None, chunk: int = CHUNK_STEPS,
                    first_step: int = 0) -> ForceProgramResult:
    """Run checked inputs on a built lever (the engine's core, for :mod:`rig.engines.lever_fv`).

    ``idx`` are the stimuli's step indices on the run's own clock (those on step 0
    join the activation, with or without ``initial_state``); ``first_step``
    numbers row 0 (the time column starts at first_step*dt).
    """
    model, dt, n = lever.model, lever.dt, F.size
    data = mujoco.MjData(model)
    (q1, v1), (qx, vx) = lever.joint_address("x1"), lever.joint_address("x")
    if initial_state is None:
        data.act[0] = lever.initial_activation(int(np.count_nonzero(idx == 0)))
    else:
        data.qpos[q1], data.qpos[qx] = initial_state.x1_m, initial_state.x_m
        data.qvel[v1], data.qvel[vx] = initial_state.v1_m_per_s, initial_state.v_m_per_s
        data.act[0] = initial_state.activation + np.count_nonzero(idx == 0)
    data.time = first_step * dt
    state0 = np.empty(mujoco.mj_stateSize(model, _FULL))
    mujoco.mj_getState(model, data, state0, _FULL)
    oq, ov, oa = _state_offsets(model)
    Z = np.empty((n + 1, 5))                   # x1, x, v1, v, act at t_0 .. t_n
    Z[0] = [state0[oq + q1], state0[oq + qx], state0[ov + v1], state0[ov + vx], state0[oa]]
    state0 = state0[None, :]
    motor = lever.motor_index
    pool = mj_rollout.Rollout(nthread=0)
    try:
        for start in range(0, n, max(1, chunk)):
            m = min(chunk, n - start)
            control = np.zeros((1, m, model.nu))
            control[0, :, 0] = stimulus_counts(idx, start + 1, m) * lever.impulse_control
            control[0, :, motor] = F[start:start + m]
            state, _ = pool.rollout(model, [data], state0, control,
                                    control_spec=FORCE_CONTROL_SPEC)
            check_health(data, start, dt)
            s = state[0]
            Z[start + 1:start + m + 1] = np.column_stack(
                [s[:, oq + q1], s[:, oq + qx], s[:, ov + v1], s[:, ov + vx], s[:, oa]])
            state0 = np.ascontiguousarray(state[:, -1, :])
    finally:
        pool.close()
    if not np.all(np.isfinite(Z)):
        k = int(np.argmax(~np.all(np.isfinite(Z), axis=1)))
        raise DivergenceError(f"the force-mode lever diverged at t = {(first_step + k) * dt:.6g} s "
                              f"(non-finite state) with dt = {dt:g} s and integrator "
                              f"{lever.integrator}; check the parameters or try a smaller dt")
    ki, C = lever.muscle.ki, lever.muscle.C
    x1, x = Z[:n, 0], Z[:n, 1]
    return ForceProgramResult(
        time_s=(first_step + np.arange(n)) * dt, x_m=x.copy(), v_m_per_s=Z[:n, 3].copy(),
        x1_m=x1.copy(), force_N=ki * (x - x1), force_command_N=F.copy(),
        active_N=C * Z[:n, 4], stimulus_counts=stimulus_counts(idx, 0, n),
        stimulus_times_s=(first_step + idx) * dt,
        final_state=LeverState(x_m=float(Z[n, 1]), v_m_per_s=float(Z[n, 3]),
                               x1_m=float(Z[n, 0]), v1_m_per_s=float(Z[n, 2]),
                               activation=float(Z[n, 4])),
        muscle=lever.muscle, dt=dt, integrator=lever.integrator, masses=lever.masses,
        lever_inertia_kg=lever.lever_inertia_kg)

"""The MuJoCo engine: stimulus trains through the model with MuJoCo's C rollout.

All conditions are stepped by ``mujoco.rollout`` (C++, no Python per-step
loop), in chunks so that memory stays bounded and progress can be shown;
independent conditions run on parallel threads of one rollout pool.

Time alignment. ``rollout`` returns, for step n, the state *after* the step
(t_{n+1}) and the sensor values computed *during* it, from the state at t_n:
sensors lag the returned state by one step. The rig logs the sensors, so row n
is the state at t_n, aligned with the stimulus counts of step n (see
:mod:`rig.model.stimulus` for the stimulus convention).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
import threading
from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from rig.engines.base import (
    DIVERGENCE_LIMIT_M,
    Condition,
    ProgressFn,
    build_condition,
    recording_from_logs,
)
from rig.errors import DivergenceError, ParameterError
from rig.io.recording import Recording
from rig.model.builder import RigModel
from rig.model.stimulus import stimulus_counts

#: Steps per rollout call: bounds memory (state + sensors ~ 80 bytes a step)
#: and sets how often progress is reported.
CHUNK_STEPS = 100_000

# MuJoCo's user-warning callback is one per process. The rig installs its own
# (which keeps the text and so stops MuJoCo writing MUJOCO_LOG.TXT into the
# working folder) only while at least one run is in progress, and puts back the
# callback it found when the last run ends: runs of several threads (Dask
# workers, a thread pool) share one installation, counted under a lock.
_WARNINGS: list[str] = []
_WARNINGS_LOCK = threading.Lock()
_CALLBACK_LOCK = threading.Lock()
_CALLBACK_USERS = 0
_CALLBACK_SAVED = None


def _on_mujoco_warning(message: str) -> None:
    """MuJoCo's user-warning callback: keep the text, write no MUJOCO_LOG.TXT."""
    with _WARNINGS_LOCK:
        _WARNINGS.append(message)
        del _WARNINGS[:-100]


@contextlib.contextmanager
def mujoco_warnings_captured():
    """Install the rig's MuJoCo warning callback for the block, then restore the user's.

    MuJoCo's warnings (``mju_warning``: bad qacc, too many contacts ...) then go
    to the rig instead of stderr and ``MUJOCO_LOG.TXT``; the instability checks
    themselves read ``MjData.warning`` and do not depend on the callback. Nested
    and concurrent blocks (threads) share one installation: the callback found
    before the first block is put back when the last one ends.

    Examples
    --------
    >>> import mujoco
    >>> before = mujoco.get_mju_user_warning()
    >>> with mujoco_warnings_captured():
    ...     mujoco.get_mju_user_warning() is _on_mujoco_warning
    True
    >>> mujoco.get_mju_user_warning() is before
    True
    """
    global _CALLBACK_USERS, _CALLBACK_SAVED
    with _CALLBACK_LOCK:
        if _CALLBACK_USERS == 0:
            _CALLBACK_SAVED = mujoco.get_mju_user_warning()
            mujoco.set_mju_user_warning(_on_mujoco_warning)
        _CALLBACK_USERS += 1
    try:
        yield
    finally:
        with _CALLBACK_LOCK:
            _CALLBACK_USERS -= 1
            if _CALLBACK_USERS == 0:
                mujoco.set_mju_user_warning(_CALLBACK_SAVED)
                _CALLBACK_SAVED = None


#: MuJoCo warnings that mean the integration of a condition is no longer valid.
_FATAL_WARNINGS = {
    int(mujoco.mjtWarning.mjWARN_BADQACC): "acceleration",
    int(mujoco.mjtWarning.mjWARN_BADQVEL): "velocity",
    int(mujoco.mjtWarning.mjWARN_BADQPOS): "position",
    int(mujoco.mjtWarning.mjWARN_BADCTRL): "control",
}


def default_threads() -> int:
    """Threads for parallel conditions: the machine's cores."""
    return max(1, os.cpu_count() or 1)


def simulate_mujoco(conditions: Sequence[Condition], *, nthread: int | None = None,
                    progress: ProgressFn | None = None,
                    chunk_steps: int = CHUNK_STEPS) -> list[Recording]:
    """Simulate conditions with MuJoCo's rollout, in parallel threads (one MjData each).

    Parameters
    ----------
    conditions : sequence of Condition
        The experiments.
    nthread : int, optional
        Threads (default: number of cores, at most one per condition).
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` after each chunk.
    chunk_steps : int
        Steps per rollout call (memory bound and progress granularity).

    Returns
    -------
    list of Recording
        One per condition, in order.

    Raises
    ------
    DivergenceError
        If MuJoCo flags a condition as unstable (its warning counters, checked
        per condition after every chunk), a state becomes non-finite, or |x|
        exceeds ``DIVERGENCE_LIMIT_M``.

    Notes
    -----
    MuJoCo's warning callback is the rig's only during the call (see
    :func:`mujoco_warnings_captured`); the user's is restored after.
    """
    with mujoco_warnings_captured():
        return _simulate_all(list(conditions), nthread, progress, chunk_steps)


def _simulate_all(conditions: list[Condition], nthread: int | None, progress: ProgressFn | None,
                  chunk_steps: int) -> list[Recording]:
    if not conditions:
        return []
    nthread = default_threads() if nthread is None else int(nthread)
    if nthread < 1:
        raise ParameterError(f"threads = {nthread} is out of range; allowed: >= 1")
    rigs = [build_condition(c) for c in conditions]
    steps = [c.stimulus.n_steps(c.dt) for c in conditions]
    total = sum(steps)
    done = [0] * len(conditions)
    lock = threading.Lock()
    cancel = threading.Event()

    def report(i: int, n: int) -> None:
        with lock:
            done[i] = n
            k = sum(done)
        if progress is not None and threading.current_thread() is threading.main_thread():
            progress(k, total)

    def task(i: int) -> Recording:
        return _simulate_condition(conditions[i], rigs[i], chunk_steps, report, i, cancel)

    if nthread == 1 or len(conditions) == 1:
        return [task(i) for i in range(len(conditions))]
    out: list[Recording | None] = [None] * len(conditions)
    with concurrent.futures.ThreadPoolExecutor(min(nthread, len(conditions))) as pool:
        futures = {pool.submit(task, i): i for i in range(len(conditions))}
        try:
            pending = set(futures)
            while pending:
                finished, pending = concurrent.futures.wait(
                    pending, timeout=0.2, return_when=concurrent.futures.FIRST_EXCEPTION)
                for f in finished:
                    out[futures[f]] = f.result()
                if progress is not None:
                    with lock:
                        k = sum(done)
                    progress(k, total)
        except BaseException:
            cancel.set()
            for f in futures:
                f.cancel()
            raise
    return out  # type: ignore[return-value]


def _initial_state(rig: RigModel, act0: float) -> np.ndarray:
    data = mujoco.MjData(rig.model)
    data.act[0] = act0
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(rig.model, spec))
    mujoco.mj_getState(rig.model, data, state, spec)
    return state


def _simulate_condition(cond: Condition, rig: RigModel, chunk_steps: int, report, index: int,
                        cancel: threading.Event) -> Recording:
    """Step one condition through chunked rollouts with its own MjData."""
    model, avg, dt = rig.model, cond.average_steps, cond.dt
    nstep = cond.stimulus.n_steps(dt)
    idx = cond.stimulus.step_indices(dt)
    chunk = max(avg, (chunk_steps // avg) * avg)
    data = mujoco.MjData(model)
    state0 = _initial_state(rig, rig.initial_activation(np.count_nonzero(idx == 0)))[None, :]
    s1, sx, sa = (rig.sensor_slice("length_x1"), rig.sensor_slice("length_x"),
                  rig.sensor_slice("active_force"))
    nout = nstep // avg
    logs = {k: np.empty(nout) for k in ("x1", "x", "act")}
    binned = np.zeros(nout, dtype=np.int64)
    pool = mj_rollout.Rollout(nthread=0)
    try:
        start = 0
        while start < nstep:
            if cancel.is_set():
                raise KeyboardInterrupt
            n = min(chunk, nstep - start)
            # ctrl of step k adds the stimuli of step k+1 (so that act(t_{k+1}) holds them)
            ctrl = stimulus_counts(idx, start + 1, n).astype(float)[None, :, None] \
                * rig.impulse_control
            state, sens = pool.rollout(model, [data], state0, ctrl)
            _check_health(cond, rig, data, start, n)
            x1 = sens[0, :, s1.start]
            x = sens[0, :, sx.start] if sx is not None else np.zeros(n)
            _check_finite(cond, x1, x, start, dt)
            o, m = start // avg, n // avg
            for key, v in (("x1", x1), ("x", x), ("act", sens[0, :, sa.start])):
                logs[key][o:o + m] = v[:m * avg].reshape(m, avg).mean(axis=1)
            binned[o:o + m] = stimulus_counts(idx, start, m, avg)
            state0 = np.ascontiguousarray(state[:, -1, :])
            start += n
            report(index, start)
    finally:
        pool.close()
    return recording_from_logs(cond, rig.masses, binned, logs["x1"], logs["x"], logs["act"])


def _check_health(cond: Condition, rig: RigModel, data, start: int, n: int) -> None:
    """MuJoCo's own instability flags for this condition's last chunk."""
    bad = [(name, data.warning[i]) for i, name in _FATAL_WARNINGS.items()
           if data.warning[i].number > 0]
    if not bad:
        return
    name, w = bad[0]
    t = start * cond.dt
    qacc = cond.muscle.C / rig.masses.m1
    advice = (f"the contractile node's mass (ki+kp)*dt^2 = {rig.masses.m1:.3g} kg is too light "
              f"for the stimulus force C = {cond.muscle.C:.4g} N (acceleration ~ {qacc:.3g} "
              "m/s^2 against MuJoCo's 1e10): increase dt or reduce C"
              if qacc > 1e9 else
              "the settings are outside what the integrator carries: check the parameters "
              "(a stiffness or load far outside the muscle's own) and try a smaller dt")
    raise DivergenceError(
        f"condition {cond.name or '(unnamed)'}: MuJoCo flagged a bad {name} (DOF "
        f"{w.lastinfo}) in the chunk starting at t = {t:.6g} s with dt = {cond.dt:g} s and "
        f"integrator {cond.integrator}; {advice}")


def _check_finite(cond: Condition, x1: np.ndarray, x: np.ndarray, start: int, dt: float) -> None:
    bad = ~(np.isfinite(x1) & np.isfinite(x)) | (np.abs(x1) > DIVERGENCE_LIMIT_M) \
        | (np.abs(x) > DIVERGENCE_LIMIT_M)
    if bad.any():
        k = start + int(np.argmax(bad))
        raise DivergenceError(
            f"condition {cond.name or '(unnamed)'}: the simulation diverged at t = {k * dt:.6g} s "
            f"(non-finite or |x| > {DIVERGENCE_LIMIT_M:g} m) with dt = {dt:g} s and integrator "
            f"{cond.integrator}; the state ran away: check the parameters, or try a smaller dt")



"""Run stimulus trains through the MuJoCo model at engine speed.

All conditions are stepped by ``mujoco.rollout`` (C++, no Python per-step
loop), in chunks so that memory stays bounded and progress can be shown;
independent conditions run on parallel threads of one rollout pool.

Time alignment. ``rollout`` returns, for step n, the state *after* the step
(t_{n+1}) and the sensor values computed *during* it, from the state at t_n:
sensors lag the returned state by one step. The rig logs the sensors, so row n
is the state at t_n, aligned with the stimulus counts of step n (see
:mod:`rig.stimulus` for the stimulus convention).
"""

from __future__ import annotations

import concurrent.futures
import os
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from . import __version__
from .errors import DivergenceError, ParameterError
from .model import DEFAULT_DT, RigModel, build
from .params import Load, Muscle
from .recording import RECORDING_FORMAT_VERSION, Recording
from .stimulus import StimulusTrain

#: Steps per rollout call: bounds memory (state + sensors ~ 80 bytes a step)
#: and sets how often progress is reported.
CHUNK_STEPS = 100_000
#: A muscle length change beyond this is taken as divergence, m (real ones are mm).
DIVERGENCE_LIMIT_M = 1.0

ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class Condition:
    """One simulated experiment: a muscle, a load and a stimulus train.

    Attributes
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    stimulus : StimulusTrain
        The stimuli.
    dt : float
        Timestep, s.
    integrator : str
        ``"implicitfast"`` or ``"implicit"``.
    name : str
        Label used in messages and files.
    average_steps : int
        Log the mean of each block of this many steps (1: every step). The
        stimulus counts are summed over the same blocks, so a frequency
        response of the averaged signals is unbiased (rig.spectra).
    """

    muscle: Muscle
    load: Load
    stimulus: StimulusTrain
    dt: float = DEFAULT_DT
    integrator: str = "implicitfast"
    name: str = ""
    average_steps: int = 1


#: Engines :func:`simulate` can dispatch to: module, function, install hint.
ENGINES = {
    "mujoco": None,
    "lti": ("rig.lti", "simulate_lti", None),
    "mjx": ("rig.mjx_engine", "simulate_mjx", "pip install 'virtual-muscle-rig[mjx]'"),
}

_WARNINGS: list[str] = []
_WARNINGS_LOCK = threading.Lock()


def _on_mujoco_warning(message: str) -> None:
    """MuJoCo's user-warning callback: keep the text, write no MUJOCO_LOG.TXT."""
    with _WARNINGS_LOCK:
        _WARNINGS.append(message)
        del _WARNINGS[:-100]


mujoco.set_mju_user_warning(_on_mujoco_warning)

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


def simulate(conditions: Sequence[Condition], *, nthread: int | None = None,
             progress: ProgressFn | None = None, chunk_steps: int = CHUNK_STEPS,
             engine: str = "mujoco") -> list[Recording]:
    """Simulate conditions, in parallel on threads (one MjData per condition).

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
    engine : {"mujoco", "lti", "mjx"}
        ``mujoco``: MuJoCo's C rollout (the physics engine). ``lti``: the exact
        discrete map of the same update (rig.lti), a verified shortcut for this
        linear model. ``mjx``: MuJoCo XLA (extra ``[mjx]``).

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
    """
    conditions = list(conditions)
    if engine not in ENGINES:
        raise ParameterError(f"engine = {engine!r} is not known; allowed: {', '.join(ENGINES)}")
    if ENGINES[engine] is not None:
        return _other_engine(engine, conditions, progress)
    if not conditions:
        return []
    for c in conditions:
        if isinstance(c.average_steps, bool) or int(c.average_steps) != c.average_steps \
                or c.average_steps < 1:
            raise ParameterError(f"average_steps = {c.average_steps!r} is out of range; "
                                 "allowed: an integer >= 1")
    nthread = default_threads() if nthread is None else int(nthread)
    if nthread < 1:
        raise ParameterError(f"threads = {nthread} is out of range; allowed: >= 1")
    rigs = [build(c.muscle, c.load, c.dt, c.integrator) for c in conditions]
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


def _other_engine(engine: str, conditions: list, progress) -> list[Recording]:
    import importlib
    mod_name, fn_name, hint = ENGINES[engine]
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ParameterError(f"engine = {engine!r} is not available ({exc}); "
                             + (f"install it with {hint}" if hint else "")) from None
    return getattr(mod, fn_name)(conditions, progress=progress)


def simulate_one(condition: Condition, **kwargs) -> Recording:
    """Simulate a single condition (see :func:`simulate`)."""
    return simulate([condition], **kwargs)[0]


def _initial_state(rig: RigModel, act0: float) -> np.ndarray:
    data = mujoco.MjData(rig.model)
    data.act[0] = act0
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(rig.model, spec))
    mujoco.mj_getState(rig.model, data, state, spec)
    return state


def chunk_counts(step_indices: np.ndarray, start: int, n: int) -> np.ndarray:
    """Stimuli per step for steps ``start .. start+n-1`` from sorted step indices."""
    lo, hi = np.searchsorted(step_indices, [start, start + n])
    return np.bincount(step_indices[lo:hi] - start, minlength=n).astype(np.int64)


def _simulate_condition(cond: Condition, rig: RigModel, chunk_steps: int, report, index: int,
                        cancel: threading.Event) -> Recording:
    """Step one condition through chunked rollouts with its own MjData."""
    model, avg, dt = rig.model, cond.average_steps, cond.dt
    nstep = cond.stimulus.n_steps(dt)
    idx = cond.stimulus.step_indices(dt)
    chunk = max(avg, (chunk_steps // avg) * avg)
    data = mujoco.MjData(model)
    state0 = _initial_state(rig, float(np.count_nonzero(idx == 0)))[None, :]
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
            ctrl = chunk_counts(idx, start + 1, n).astype(float)[None, :, None] \
                * rig.impulse_control
            state, sens = pool.rollout(model, [data], state0, ctrl)
            _check_health(cond, rig, data, start, n)
            x1 = sens[0, :, s1.start]
            x = sens[0, :, sx.start] if sx is not None else np.zeros(n)
            _check_finite(cond, x1, x, start, dt)
            o, m = start // avg, n // avg
            for key, v in (("x1", x1), ("x", x), ("act", sens[0, :, sa.start])):
                logs[key][o:o + m] = v[:m * avg].reshape(m, avg).mean(axis=1)
            binned[o:o + m] = chunk_counts(idx, start, m * avg).reshape(m, avg).sum(axis=1)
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


def binned_counts(step_indices: np.ndarray, nout: int, avg: int) -> np.ndarray:
    """Stimuli per logged block of ``avg`` steps, for ``nout`` blocks (int)."""
    k = step_indices[step_indices < nout * avg]
    return np.bincount(k // avg, minlength=nout).astype(np.int64)


def recording_from_logs(cond: Condition, masses, binned: np.ndarray, x1, x, act, *,
                        engine: str = "mujoco") -> Recording:
    """The Recording of one condition from its logged x1, x and active force.

    One builder for every engine (mujoco, lti, mjx), so that fields and meta
    keys agree; ``masses`` is the rig.model.NodeMasses simulated.
    """
    muscle, load = cond.muscle, cond.load
    f = muscle.ki * (x - x1)                      # Eq. (20): f = ki*x2
    g = f.copy() if load.is_isometric else -load.ke * x   # Eq. (6)
    avg = cond.average_steps
    m = binned.size
    meta = {
        "format_version": RECORDING_FORMAT_VERSION, "engine": engine,
        "name": cond.name, "dt_s": cond.dt, "integrator": cond.integrator,
        "mujoco_version": mujoco.__version__, "rig_version": __version__,
        "seed": cond.stimulus.seed, "stimulus": cond.stimulus.describe(),
        "stimulus_kind": cond.stimulus.kind, "rate_hz": cond.stimulus.rate_hz,
        "node_mass_m1_kg": masses.m1,
        "node_mass_m2_kg": None if load.is_isometric else masses.m2,
        "average_steps": avg, "sample_interval_s": cond.dt * avg,
    }
    return Recording(time_s=np.arange(m) * cond.dt * avg, g_N=g, f_N=f, x_m=x, x1_m=x1,
                     active_N=act, stimulus_counts=binned,
                     stimulus_times_s=cond.stimulus.quantized_times(cond.dt),
                     muscle=muscle, load=load, meta=meta)

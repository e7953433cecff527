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

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from . import __version__
from .errors import DivergenceError, ParameterError
from .model import DEFAULT_DT, RigModel, build
from .params import Load, Muscle
from .recording import Recording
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


def default_threads() -> int:
    """Threads for parallel conditions: the machine's cores."""
    return max(1, os.cpu_count() or 1)


def simulate(conditions: Sequence[Condition], *, nthread: int | None = None,
             progress: ProgressFn | None = None, chunk_steps: int = CHUNK_STEPS) -> list[Recording]:
    """Simulate conditions, in parallel where they share a model layout.

    Parameters
    ----------
    conditions : sequence of Condition
        The experiments.
    nthread : int, optional
        Rollout threads (default: number of cores, at most one per condition).
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` after each chunk.
    chunk_steps : int
        Steps per rollout call.

    Returns
    -------
    list of Recording
        One per condition, in order.

    Raises
    ------
    DivergenceError
        If a state becomes non-finite or |x| exceeds ``DIVERGENCE_LIMIT_M``.
    """
    conditions = list(conditions)
    if not conditions:
        return []
    for c in conditions:
        if isinstance(c.average_steps, bool) or int(c.average_steps) != c.average_steps \
                or c.average_steps < 1:
            raise ParameterError(f"average_steps = {c.average_steps!r} is out of range; "
                                 "allowed: an integer >= 1")
    rigs = [build(c.muscle, c.load, c.dt, c.integrator) for c in conditions]
    counts = [c.stimulus.counts(c.dt) for c in conditions]
    # Group by model layout and length: one rollout call steps a whole group.
    groups: dict[tuple, list[int]] = {}
    for i, (r, n) in enumerate(zip(rigs, counts)):
        groups.setdefault((r.model.nq, n.size, conditions[i].average_steps), []).append(i)
    total = sum(n.size for n in counts)
    done = 0
    out: list[Recording | None] = [None] * len(conditions)
    nthread = default_threads() if nthread is None else int(nthread)
    if nthread < 1:
        raise ParameterError(f"threads = {nthread} is out of range; allowed: >= 1")
    for idx in groups.values():
        def step_progress(k: int, _done: int = done, _idx=idx) -> None:
            if progress is not None:
                progress(_done + k * len(_idx), total)
        recs = _simulate_group([conditions[i] for i in idx], [rigs[i] for i in idx],
                               [counts[i] for i in idx], min(nthread, len(idx)),
                               chunk_steps, step_progress)
        for i, rec in zip(idx, recs):
            out[i] = rec
        done += sum(counts[i].size for i in idx)
    return out  # type: ignore[return-value]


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


def _simulate_group(conds, rigs, counts, nthread, chunk_steps, progress) -> list[Recording]:
    nb, nstep, avg = len(conds), counts[0].size, conds[0].average_steps
    models = [r.model for r in rigs]
    chunk = max(avg, (chunk_steps // avg) * avg)
    datas = [mujoco.MjData(models[0]) for _ in range(max(1, nthread))]
    state0 = np.stack([_initial_state(r, float(n[0])) for r, n in zip(rigs, counts)])
    impulse = np.array([r.impulse_control for r in rigs])
    sl = [(r.sensor_slice("length_x1"), r.sensor_slice("length_x"), r.sensor_slice("active_force"))
          for r in rigs]
    nout = nstep // avg
    logs = {k: np.empty((nb, nout)) for k in ("x1", "x", "act")}
    nsens = models[0].nsensordata
    nstate = state0.shape[1]
    pool = mj_rollout.Rollout(nthread=nthread if nthread > 1 else 0)
    try:
        start = 0
        while start < nstep:
            n = min(chunk, nstep - start)
            # ctrl of step k adds the stimuli of step k+1 (so that act(t_{k+1}) holds them)
            ctrl = np.zeros((nb, n, 1))
            for b in range(nb):
                nxt = counts[b][start + 1:start + n + 1]
                ctrl[b, :nxt.size, 0] = nxt * impulse[b]
            state = np.empty((nb, n, nstate))
            sens = np.empty((nb, n, nsens))
            pool.rollout(models, datas, state0, ctrl, state=state, sensordata=sens)
            for b in range(nb):
                s1, sx, sa = sl[b]
                x1 = sens[b, :, s1.start]
                x = sens[b, :, sx.start] if sx is not None else np.zeros(n)
                _check_finite(conds[b], x1, x, start, rigs[b].dt)
                o, m = start // avg, n // avg
                for key, v in (("x1", x1), ("x", x), ("act", sens[b, :, sa.start])):
                    logs[key][b, o:o + m] = v[:m * avg].reshape(m, avg).mean(axis=1)
            state0 = np.ascontiguousarray(state[:, -1, :])
            start += n
            progress(start)
    finally:
        pool.close()
    return [_recording(c, r, n, logs["x1"][b], logs["x"][b], logs["act"][b])
            for b, (c, r, n) in enumerate(zip(conds, rigs, counts))]


def _check_finite(cond: Condition, x1: np.ndarray, x: np.ndarray, start: int, dt: float) -> None:
    bad = ~(np.isfinite(x1) & np.isfinite(x)) | (np.abs(x1) > DIVERGENCE_LIMIT_M) \
        | (np.abs(x) > DIVERGENCE_LIMIT_M)
    if bad.any():
        k = start + int(np.argmax(bad))
        raise DivergenceError(
            f"condition {cond.name or '(unnamed)'}: the simulation diverged at t = {k * dt:.6g} s "
            f"(non-finite or |x| > {DIVERGENCE_LIMIT_M:g} m) with dt = {dt:g} s and integrator "
            f"{cond.integrator}; reduce dt")


def _recording(cond: Condition, rig: RigModel, counts: np.ndarray, x1, x, act) -> Recording:
    muscle, load = cond.muscle, cond.load
    f = muscle.ki * (x - x1)                      # Eq. (20): f = ki*x2
    g = f.copy() if load.is_isometric else -load.ke * x   # Eq. (6)
    avg = cond.average_steps
    m = counts.size // avg
    binned = counts[:m * avg].reshape(m, avg).sum(axis=1)
    meta = {
        "name": cond.name, "dt_s": cond.dt, "integrator": cond.integrator,
        "mujoco_version": mujoco.__version__, "rig_version": __version__,
        "seed": cond.stimulus.seed, "stimulus": cond.stimulus.describe(),
        "stimulus_kind": cond.stimulus.kind, "rate_hz": cond.stimulus.rate_hz,
        "node_mass_m1_kg": rig.masses.m1,
        "node_mass_m2_kg": None if load.is_isometric else rig.masses.m2,
        "average_steps": avg, "sample_interval_s": cond.dt * avg,
    }
    return Recording(time_s=np.arange(m) * cond.dt * avg, g_N=g, f_N=f, x_m=x, x1_m=x1,
                     active_N=act, stimulus_counts=binned,
                     stimulus_times_s=cond.stimulus.quantized_times(cond.dt),
                     muscle=muscle, load=load, meta=meta)

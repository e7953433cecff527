#!/usr/bin/env python3
"""Wall time of two lab protocols on one core, against the plain rollout of the same steps.

Measures, in one run (the machines are shared and noisy, so the ratio to the
rollout measured beside it is what carries over):

* a work loop: 6 cycles at 28 Hz, 1 mm amplitude, 4 pulses at 300 Hz from each
  cycle's start (:func:`rig.protocols.workloop`, the lever's length mode; the
  work per cycle and its closed-form reference included), against one
  ``mujoco.rollout`` of the lever model over the same steps with the same
  controls (the lever's x and the stimuli);
* a force-frequency curve: 8 rates (10-200 Hz), 0.5 s trains, the default
  tail (:func:`rig.protocols.force_frequency`, isometric; rows and the sigmoid's
  verdict included), against one rollout of the 8 isometric models over the
  same steps with the same stimuli.

Each figure is the median of ``--repeats`` runs (the work loop's: at least 21) after one warm-up; the process
is pinned to one CPU (``os.sched_setaffinity``) and the library and rollouts
run on one thread. The issue's goals: < 2 s and < 10 s. Plotting is not timed.

Usage: python scripts/bench_protocols.py [--repeats 5] [--out docs/data/bench_protocols.json]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import rig
from rig.engines.lever import CONTROL_SPEC
from rig.model.builder import DEFAULT_DT, build
from rig.model.lever import LEVER_X0_M, build_lever
from rig.model.params import Load
from rig.model.stimulus import StimulusTrain
from rig.protocols import force_frequency, workloop
from rig.protocols.isometric import DELAY_S, default_tail_s
from rig.protocols.trains import train_times

WORKLOOP = {"cycle_frequency_hz": 28.0, "amplitude_m": 1e-3, "cycles": 6,
            "stim_offset_s": 0.0, "stim_rate_hz": 300.0, "pulses": 4}
RATES_HZ = (10.0, 20.0, 30.0, 50.0, 75.0, 100.0, 150.0, 200.0)
TRAIN_S = 0.5
#: The work loop's runs (it takes ~25 ms, so its median needs more of them).
WORKLOOP_REPEATS = 21
GOALS_S = {"workloop": 2.0, "force_frequency": 10.0}


def timed(fn, repeats: int) -> tuple[list[float], object]:
    fn()                                                   # warm-up: imports, first compile
    walls, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return walls, out


def stats(walls: list[float]) -> dict:
    return {"median_s": statistics.median(walls), "min_s": min(walls), "max_s": max(walls)}


def lever_rollout(muscle, res) -> float:
    """One rollout of the lever model over the work loop's steps and controls, s."""
    lever = build_lever(muscle, res.dt)
    model, n = lever.model, res.time_s.size
    data = mujoco.MjData(model)
    counts = res.recording.stimulus_counts
    data.act[0] = lever.initial_activation(int(counts[0]))
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, data, state0, full)
    control = np.zeros((1, n, mujoco.mj_stateSize(model, CONTROL_SPEC)))
    control[0, :-1, 0] = counts[1:] * lever.impulse_control
    control[0, :, 1 + 3 * lever.mocap_index] = LEVER_X0_M + res.x_m
    t0 = time.perf_counter()
    with rollout.Rollout(nthread=0) as pool:
        pool.rollout(model, [data], state0[None, :], control, control_spec=CONTROL_SPEC)
    return time.perf_counter() - t0


def isometric_rollout(muscle, dt: float) -> tuple[float, int]:
    """One rollout of the 8 isometric models over the curve's steps and stimuli: (s, steps)."""
    duration = DELAY_S + TRAIN_S + default_tail_s(muscle)
    rigs, state0, ctrls = [], [], []
    for r in RATES_HZ:
        counts = StimulusTrain(train_times(r, TRAIN_S, DELAY_S), duration).counts(dt)
        rg = build(muscle, Load.isometric(), dt)
        d = mujoco.MjData(rg.model)
        d.act[0] = counts[0]
        s = np.empty(mujoco.mj_stateSize(rg.model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(rg.model, d, s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        c = np.zeros((counts.size, rg.model.nu))
        c[:-1, 0] = counts[1:] * rg.impulse_control
        rigs.append(rg)
        state0.append(s)
        ctrls.append(c)
    nstep = min(c.shape[0] for c in ctrls)
    models = [rg.model for rg in rigs]
    t0 = time.perf_counter()
    with rollout.Rollout(nthread=0) as pool:
        pool.rollout(models, [mujoco.MjData(models[0])], np.stack(state0),
                     np.stack([c[:nstep] for c in ctrls]))
    return time.perf_counter() - t0, nstep * len(RATES_HZ)


def table(res: dict) -> dict:
    """The docs' table (docs/_ext's generic renderer: columns, rows, caption)."""
    rows = []
    for key, label in (("workloop", "work loop: 6 cycles at 28 Hz, 1 mm, 4 pulses at 300 Hz"),
                       ("force_frequency", "force-frequency: 8 rates 10-200 Hz, 0.5 s trains")):
        r = res[key]
        rows.append([label, r["steps"], r["median_s"], r["rollout"]["median_s"],
                     r["ratio_to_rollout"], f"< {r['goal_s']:g} s: "
                     + ("met" if r["meets_goal"] else "missed")])
    return {"columns": ["protocol (plantaris, dt 2e-5 s, one core)", "steps", "wall s (median)",
                        "plain rollout s (median)", "ratio", "goal"],
            "rows": rows,
            "caption": "Wall time of the library call (run and analysis, no figure) against one "
                       "mujoco.rollout of the same steps and controls, measured in the same run; "
                       "the ratio is what carries over between machines."}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed runs after one warm-up")
    ap.add_argument("--out", default="docs/data/bench_protocols.json")
    a = ap.parse_args()
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    m, dt = rig.preset("plantaris"), DEFAULT_DT

    n_wl = max(a.repeats, WORKLOOP_REPEATS)             # 20-30 ms each: more runs, same cost
    wl_walls, wl = timed(lambda: workloop(m, **WORKLOOP, dt=dt), n_wl)
    wl_raw = [lever_rollout(m, wl) for _ in range(n_wl)]
    ff_walls, ff = timed(lambda: force_frequency(m, rates_hz=RATES_HZ, train_duration_s=TRAIN_S,
                                                 dt=dt, nthread=1), a.repeats)
    ff_raw_runs = [isometric_rollout(m, dt) for _ in range(a.repeats)]
    ff_raw = [w for w, _ in ff_raw_runs]
    res = {
        "source": {"command": f"python scripts/bench_protocols.py --repeats {a.repeats}",
                   "date": datetime.date.today().isoformat(),
                   "machine": f"{platform.machine()}, {os.cpu_count()} cores, pinned to CPU "
                              f"{cpu}; Python {platform.python_version()}, MuJoCo "
                              f"{mujoco.__version__}; load average {os.getloadavg()[0]:.2f} "
                              "at the end"},
        "dt_s": dt, "muscle": "plantaris", "repeats": a.repeats, "threads": 1,
        "workloop": {"settings": WORKLOOP, "steps": int(wl.time_s.size), "repeats": n_wl,
                     **stats(wl_walls), "rollout": stats(wl_raw),
                     "ratio_to_rollout": statistics.median(wl_walls) / statistics.median(wl_raw),
                     "goal_s": GOALS_S["workloop"],
                     "meets_goal": statistics.median(wl_walls) < GOALS_S["workloop"]},
        "force_frequency": {"rates_hz": list(RATES_HZ), "train_duration_s": TRAIN_S,
                            "tail_s": default_tail_s(m), "steps": ff_raw_runs[0][1],
                            "sigmoid_fitted": ff.to_dict()["sigmoid"] is not None,
                            "sigmoid_reason": ff.to_dict()["sigmoid_reason"],
                            **stats(ff_walls), "rollout": stats(ff_raw),
                            "ratio_to_rollout": (statistics.median(ff_walls)
                                                 / statistics.median(ff_raw)),
                            "goal_s": GOALS_S["force_frequency"],
                            "meets_goal": statistics.median(ff_walls) < GOALS_S["force_frequency"]},
    }
    res["table"] = table(res)
    for k in ("workloop", "force_frequency"):
        r = res[k]
        print(f"{k:16s} {r['steps']:>8d} steps  median {r['median_s']:.3f} s "
              f"(min {r['min_s']:.3f}, max {r['max_s']:.3f})  rollout "
              f"{r['rollout']['median_s']:.3f} s  ratio {r['ratio_to_rollout']:.2f}  "
              f"goal < {r['goal_s']:g} s: {'met' if r['meets_goal'] else 'MISSED'}")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

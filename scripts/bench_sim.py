#!/usr/bin/env python3
"""Simulation speed of the rig's driver against raw mujoco.rollout and a Python loop.

Measures, in one run (the machines are shared and noisy, so only ratios
measured together mean anything):

* steps/s of ``rig.engines.mujoco.simulate`` (the driver: chunked rollout, sensor
  extraction, block averaging, recordings) on 1 and 2 threads;
* steps/s of one raw ``mujoco.rollout`` call on the same models and controls,
  on 1 and 2 threads;
* steps/s of a plain Python ``mj_step`` loop (1 thread);
* the wall time of ``rig verify`` at its defaults (``--no-verify`` skips it).

Usage: python scripts/bench_sim.py [--conditions 4] [--seconds 10] [--repeats 3]
       [--out bench-results/sim.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rig.model.builder import build
from rig.model.params import Load, preset
from rig.engines import Condition, simulate
from rig.model.stimulus import poisson_train


def conditions(n: int, seconds: float) -> list[Condition]:
    mu = preset("plantaris")
    kes = np.geomspace(10.0, 1000.0, n)
    return [Condition(mu, Load.from_paper_units(ke=float(ke)), poisson_train(20.0, seconds, seed=i),
                      name=f"ke={ke:.0f}", average_steps=50) for i, ke in enumerate(kes)]


def raw_rollout(conds, nthread: int) -> float:
    rigs = [build(c.muscle, c.load, c.dt) for c in conds]
    models = [r.model for r in rigs]
    counts = [c.stimulus.counts(c.dt) for c in conds]
    nstep = counts[0].size
    ctrl = np.zeros((len(conds), nstep, 1))
    state0 = []
    for b, (r, n) in enumerate(zip(rigs, counts)):
        ctrl[b, :-1, 0] = n[1:] * r.impulse_control
        d = mujoco.MjData(r.model)
        d.act[0] = n[0]
        s = np.empty(mujoco.mj_stateSize(r.model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(r.model, d, s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        state0.append(s)
    datas = [mujoco.MjData(models[0]) for _ in range(max(1, nthread))]
    t0 = time.perf_counter()
    with rollout.Rollout(nthread=nthread if nthread > 1 else 0) as pool:
        pool.rollout(models, datas, np.stack(state0), ctrl)
    return time.perf_counter() - t0


def driver(conds, nthread: int) -> float:
    t0 = time.perf_counter()
    simulate(conds, nthread=nthread)
    return time.perf_counter() - t0


def python_loop(cond, nsteps: int) -> float:
    r = build(cond.muscle, cond.load, cond.dt)
    d = mujoco.MjData(r.model)
    counts = cond.stimulus.counts(cond.dt)[:nsteps + 1]
    t0 = time.perf_counter()
    for n in range(nsteps):
        d.ctrl[0] = counts[n + 1] * r.impulse_control
        mujoco.mj_step(r.model, d)
    return time.perf_counter() - t0


def best(fn, repeats: int) -> float:
    return min(fn() for _ in range(repeats))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--conditions", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per condition")
    ap.add_argument("--repeats", type=int, default=3, help="best of N (noisy shared machine)")
    ap.add_argument("--no-verify", action="store_true")
    ap.add_argument("--out", default="bench-results/sim.json")
    a = ap.parse_args()
    conds = conditions(a.conditions, a.seconds)
    steps = sum(c.stimulus.n_steps(c.dt) for c in conds)
    res = {"conditions": a.conditions, "simulated_s_per_condition": a.seconds,
           "dt_s": conds[0].dt, "total_steps": steps, "cpu_count": os.cpu_count(),
           "mujoco_version": mujoco.__version__}
    for nt in (1, 2):
        res[f"raw_rollout_{nt}thread_steps_per_s"] = steps / best(lambda nt=nt: raw_rollout(conds, nt),
                                                                  a.repeats)
        res[f"driver_{nt}thread_steps_per_s"] = steps / best(lambda nt=nt: driver(conds, nt), a.repeats)
    nloop = 100_000
    res["python_loop_steps_per_s"] = nloop / best(lambda: python_loop(conds[0], nloop), a.repeats)
    for nt in (1, 2):
        res[f"driver_over_raw_{nt}thread"] = (res[f"driver_{nt}thread_steps_per_s"]
                                             / res[f"raw_rollout_{nt}thread_steps_per_s"])
    res["driver_2thread_over_1thread"] = (res["driver_2thread_steps_per_s"]
                                          / res["driver_1thread_steps_per_s"])
    res["raw_2thread_over_1thread"] = (res["raw_rollout_2thread_steps_per_s"]
                                       / res["raw_rollout_1thread_steps_per_s"])
    res["driver_1thread_over_python_loop"] = (res["driver_1thread_steps_per_s"]
                                              / res["python_loop_steps_per_s"])
    if not a.no_verify:
        from rig.workflows.verify import run_verify
        t0 = time.perf_counter()
        rep = run_verify()
        res["verify_wall_s"] = time.perf_counter() - t0
        res["verify_passed"] = rep.passed
        res["verify_cases"] = len(rep.cases)
    for k, v in res.items():
        print(f"{k:38s} {v:.4g}" if isinstance(v, float) else f"{k:38s} {v}")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

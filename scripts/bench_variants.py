"""Cost of the nonlinear variants per MuJoCo step, against the linear model, in one run.

Every variant rolls the same condition (plantaris, ke = 66 g/mm, M = 300 g so that
friction has a mass, a Poisson train at 20/s, dt = 2e-5 s, one thread), interleaved
round-robin with the linear model so that machine load drifts hit them alike; the
time of a condition is its fastest repeat, in process CPU time (on a shared machine
the waits for a core are left out; wall time is reported beside it). The issue's bounds: the smooth variants
at most 1.05x the linear step, friction at most 1.6x (it adds a constraint row).

    .venv/bin/python scripts/bench_variants.py --out docs/data/bench_variants.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from rig.engines import Condition
from rig.engines.base import build_condition
from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Load, preset
from rig.model.stimulus import poisson_train

#: One value per variant (paper units), as in tests/theory/test_reference.py.
VARIANTS = {"linear": {}, "ki2": {"ki2": 200.0}, "ki3": {"ki3": 500.0},
            "kp2": {"kp2": -50.0}, "kp3": {"kp3": 100.0}, "B2": {"B2": 0.05},
            "B3": {"B3": 1e-3}, "fv_vmax": {"fv_vmax": 40.0}, "act_max": {"act_max": 3.0},
            "friction": {"friction": 2.0}}
SMOOTH_BOUND, FRICTION_BOUND = 1.05, 1.6


def _prepared(cond):
    """A function that rolls the condition's compiled model over its whole train."""
    rig = build_condition(cond)
    dt = cond.dt
    idx = cond.stimulus.step_indices(dt)
    n = cond.stimulus.n_steps(dt)
    ctrl = (np.bincount(idx[idx > 0] - 1, minlength=n)[:n].astype(float)
            * rig.impulse_control)[None, :, None]
    data = mujoco.MjData(rig.model)
    data.act[0] = rig.initial_activation(np.count_nonzero(idx == 0))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(rig.model, spec))
    mujoco.mj_getState(rig.model, data, state0, spec)
    pool = mj_rollout.Rollout(nthread=0)

    def run():
        pool.rollout(rig.model, [data], state0[None, :], ctrl)
    return run


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=10.0, help="train length, s (default 10)")
    p.add_argument("--repeats", type=int, default=5, help="repeats of each (default 5)")
    p.add_argument("--out", help="write the JSON here (default: stdout only)")
    args = p.parse_args(argv)
    muscle, load = preset("plantaris"), Load.from_paper_units(ke=66.0, M=300.0)
    train = poisson_train(20.0, args.duration, seed=0, tail_s=0.0)
    conds = {k: Condition(muscle, load, train, nonlinearity=Nonlinearity.from_paper_units(**v),
                          name=k) for k, v in VARIANTS.items()}
    steps = train.n_steps(2e-5)
    runs = {k: _prepared(c) for k, c in conds.items()}
    best = {k: float("inf") for k in conds}
    wall = {k: float("inf") for k in conds}
    for run in runs.values():                                     # warm up
        run()
    for _ in range(args.repeats):
        for k, run in runs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            run()
            best[k] = min(best[k], time.process_time() - c0)
            wall[k] = min(wall[k], time.perf_counter() - t0)
    lin = best["linear"]
    rows = {k: {"cpu_seconds": s, "wall_seconds": wall[k], "ns_per_step": 1e9 * s / steps,
                "ratio_to_linear": s / lin, "wall_ratio_to_linear": wall[k] / wall["linear"],
                "bound": None if k == "linear" else
                (FRICTION_BOUND if k == "friction" else SMOOTH_BOUND),
                "within_bound": None if k == "linear" else
                s / lin <= (FRICTION_BOUND if k == "friction" else SMOOTH_BOUND)}
            for k, s in best.items()}
    out = {"command": "python scripts/bench_variants.py " + " ".join(argv or sys.argv[1:]),
           "condition": {"muscle": "plantaris", "ke_g_per_mm": 66.0, "M_g": 300.0,
                         "train": train.describe(), "dt_s": 2e-5, "steps": steps,
                         "threads": 1, "repeats": args.repeats, "timing": "fastest repeat of "
                         "mujoco.rollout over the whole train on the compiled model (the "
                         "step alone: no build, checks or recording); ratios of process CPU "
                         "time (a shared machine's waits left out), wall time beside it"},
           "variants": {k: v for k, v in VARIANTS.items()},
           "results": rows,
           "machine": {"platform": platform.platform(), "processor": platform.processor(),
                       "cpu_count": os.cpu_count(), "python": platform.python_version(),
                       "mujoco": mujoco.__version__}}
    text = json.dumps(out, indent=2)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as fh:
            fh.write(text + "\n")
    print(text)
    return 0 if all(r["within_bound"] in (None, True) for r in rows.values()) else 1


if __name__ == "__main__":
    sys.exit(main())

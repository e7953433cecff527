"""Benchmark the mjx engine against MuJoCo's C rollout on the same work.

Usage (needs the extra ``[mjx]``)::

    python scripts/bench_mjx.py [--conditions 1,64,256] [--duration 1.0] [--devices N] [--json]

Each size runs N conditions of a Poisson train (20/s, seeds 0..N-1, elastic
and inertial loads cycling through a few ke and M values) at the default dt,
first with ``rig.engines.mujoco.simulate`` (C rollout, one thread per core), then
twice with ``rig.engines.mjx.simulate_mjx``: the first call includes XLA's
compilation, the second is the run alone. ``--devices N`` sets
``XLA_FLAGS=--xla_force_host_platform_device_count=N`` before JAX starts,
so that the conditions are sharded over N CPU devices. Reported: wall time,
steps/s (condition-steps per second) and the ratio to the C rollout, the
process CPU time of each (on a shared machine wall time depends on the
load; the load average is reported too), plus the worst |mjx - C| / peak
over the transducer forces (round-off).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", default="1,64,256", help="comma list of batch sizes")
    ap.add_argument("--duration", type=float, default=1.0, help="train length, s")
    ap.add_argument("--devices", type=int, default=None, help="XLA CPU devices")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.devices:
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                                   + f" --xla_force_host_platform_device_count={args.devices}")
    import numpy as np

    from rig import Load, preset
    from rig.engines.mjx import _import_mjx, simulate_mjx
    from rig.model.builder import DEFAULT_DT
    from rig.engines import Condition, simulate
    from rig.model.stimulus import poisson_train

    jax = _import_mjx()[0]
    muscle = preset("plantaris")
    loads = [Load.from_paper_units(ke=ke, M=m) for ke in (20.0, 66.0, 220.0, 1000.0)
             for m in (0.0, 300.0)]
    rows = []
    for n in (int(v) for v in args.conditions.split(",")):
        conds = [Condition(muscle, loads[i % len(loads)], poisson_train(20.0, args.duration, seed=i),
                           name=f"c{i}") for i in range(n)]
        steps = n * conds[0].stimulus.n_steps(DEFAULT_DT)
        t, c = time.perf_counter(), time.process_time()
        ref = simulate(conds)
        t_c, cpu_c = time.perf_counter() - t, time.process_time() - c
        t = time.perf_counter()
        simulate_mjx(conds)
        t_first = time.perf_counter() - t
        t, c = time.perf_counter(), time.process_time()
        rec = simulate_mjx(conds)
        t_mjx, cpu_mjx = time.perf_counter() - t, time.process_time() - c
        err = max(float(np.max(np.abs(a.g_N - b.g_N)) / np.max(np.abs(a.g_N)))
                  for a, b in zip(ref, rec))
        row = {"conditions": n, "steps": steps, "devices": len(jax.devices()),
               "c_rollout_s": t_c, "mjx_first_call_s": t_first, "mjx_s": t_mjx,
               "c_rollout_cpu_s": cpu_c, "mjx_cpu_s": cpu_mjx, "load_average": os.getloadavg()[0],
               "c_steps_per_s": steps / t_c, "mjx_steps_per_s": steps / t_mjx,
               "mjx_speed_ratio": t_c / t_mjx, "max_rel_error": err}
        rows.append(row)
        if not args.json:
            print(f"{n:4d} conditions x {steps // n} steps, {row['devices']} XLA device(s): "
                  f"C rollout {t_c:7.2f} s ({row['c_steps_per_s']:.3g} steps/s), mjx "
                  f"{t_mjx:7.2f} s ({row['mjx_steps_per_s']:.3g} steps/s, first call "
                  f"{t_first:.1f} s): mjx/C speed {row['mjx_speed_ratio']:.2f}x; CPU time "
                  f"C {cpu_c:.2f} s, mjx {cpu_mjx:.2f} s; load {row['load_average']:.1f}; "
                  f"max |mjx - C|/peak {err:.1e}", flush=True)
    if args.json:
        json.dump({"cpu_count": os.cpu_count(), "rows": rows}, sys.stdout, indent=1)
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())

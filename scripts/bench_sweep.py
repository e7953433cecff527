"""Benchmark of ``rig sweep`` (issue 16): speed-up, per-cell overhead, a separate cluster.

Usage::

    python scripts/bench_sweep.py [--cells 64] [--cell-s 2] [--work bench-sweep]
                                  [--json docs/data/bench_sweep.json] [--no-cluster]

A study of ``--cells`` MuJoCo responses (``rig response``, the record length
calibrated at the start so that a cell takes about ``--cell-s`` = 2 s of one
core) is run five ways, in one run so that they share the machine's state:

1. one plain process running every cell (the cells' own code, no Dask);
2. two plain processes running half the cells each, at once: the machine's
   own ceiling for two processes (a shared 2-core machine gives far from 2x);
3. ``rig sweep --workers 1`` and 4. ``rig sweep --workers 2`` (the local cluster);
5. ``rig sweep --scheduler tcp://...`` on a ``dask scheduler`` and two
   ``dask worker --nthreads 1`` processes started here.

Work time of a run: from the first cell's start to the last cell's end (the
workers' start-up is left out, the same for every way). Checks: the speed-up
of 2 workers over 1 is >= 0.9x the plain processes' speed-up; the overhead per
cell with one worker (work time minus the cells' own time, per cell) is under
5 % of a cell; the cluster's table is identical to the local one (every column
but wall time and host) and its rate within 10 % of the local 2-worker rate
(the mean of the local runs just before and just after it).
Every process started here is killed at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
BIN = Path(sys.executable).parent
#: What Dask's nanny sets in its workers; the plain processes get the same.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def spec_text(cells: int, duration: str) -> str:
    return (f'title = "bench: {cells} MuJoCo responses of {duration} s"\n'
            f'task = "response"\nseeds = {cells // 2}\n[fixed]\nduration = "{duration}"\n'
            'engine = "mujoco"\n[axes]\nke = ["20", "66"]\n')


def calibrate(target_s: float) -> str:
    """The --duration whose cell takes about ``target_s`` of one core now (cost ~ a + b d)."""
    from rig.cli.sweep_tasks import library_call
    from rig.workflows.sweep.calls import run_cell

    def cell(d: float) -> float:
        argv = ["response", "--duration", repr(d), "--seed", "0", "--threads", "1", "--quiet",
                "--json"]
        job = library_call(argv)            # a cell's library call, as the sweep makes it
        return min(run_cell(job)["wall_s"] for _ in range(2))
    cell(1.0)                                         # imports, first compile
    d1, d2 = 2.0, 8.0
    t1, t2 = cell(d1), cell(d2)
    b = max((t2 - t1) / (d2 - d1), 1e-6)
    d = max(0.5, round(2 * (d1 + (target_s - t1) / b)) / 2)
    return f"{d:g}"


def env() -> dict:
    e = {**os.environ, **ONE_THREAD}
    e.setdefault("MUJOCO_GL", "osmesa")
    e["PYTHONPATH"] = str(ROOT)
    return e


# --------------------------------------------------------------------------- plain processes

def plain_worker(spec_path: str, start: int, stop: int, out: str) -> None:
    """Run cells start..stop-1 in this process with the cells' own code (no Dask)."""
    from rig.cli.sweep_tasks import task_for
    from rig.workflows.sweep import make_cell, read_spec
    spec = read_spec(spec_path)
    task = task_for(spec)
    rows = []
    for i in range(start, stop):
        fn, payload = task.job(make_cell(spec, i, task.n_streams))
        t0 = time.time()
        r = fn(payload)
        rows.append({"cell": i, "start": t0, "end": time.time(), "wall_s": r["wall_s"],
                     "status": r["status"], "result": r["result"]})
    Path(out).write_text(json.dumps(rows))


def run_plain(spec: Path, parts: list[tuple[int, int]], work: Path, tag: str) -> dict:
    procs, outs = [], []
    for k, (a, b) in enumerate(parts):
        o = work / f"plain-{tag}-{k}.json"
        outs.append(o)
        procs.append(subprocess.Popen([sys.executable, __file__, "--plain-worker", str(spec),
                                       str(a), str(b), str(o)], env=env()))
    try:
        for p in procs:
            if p.wait(timeout=3600) != 0:
                raise SystemExit(f"a plain process failed (rc {p.returncode})")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    rows = [r for o in outs for r in json.loads(o.read_text())]
    return {"processes": len(parts), "cells": len(rows),
            "load_average_1min_after": os.getloadavg()[0],
            "work_s": max(r["end"] for r in rows) - min(r["start"] for r in rows),
            "cell_s_mean": sum(r["wall_s"] for r in rows) / len(rows), "rows": rows}


# --------------------------------------------------------------------------- rig sweep

def run_sweep(spec: Path, out: Path, *extra: str) -> dict:
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    p = subprocess.run([str(BIN / "rig"), "sweep", str(spec), "--out", str(out), "--json",
                        "--quiet", *extra], env=env(), capture_output=True, text=True,
                       timeout=3600)
    total = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"rig sweep {' '.join(extra)} failed (rc {p.returncode}): "
                         f"{p.stderr[-2000:]}")
    info = json.loads(p.stdout)
    recs = [json.loads(f.read_text()) for f in sorted((out / "cells").glob("[0-9]*.json"))]
    ends = {r["cell"]: (out / "cells" / f"{r['cell']:07d}.json").stat().st_mtime for r in recs}
    starts = [ends[r["cell"]] - r["wall_s"] for r in recs]
    work = max(ends.values()) - min(starts)
    cell_sum = sum(r["wall_s"] for r in recs)
    return {"args": list(extra), "cells": len(recs), "work_s": work, "total_s": total,
            "cell_s_mean": cell_sum / len(recs), "cell_s_sum": cell_sum,
            "hosts": sorted({r["host"] for r in recs}), "info_wall_s": info["wall_s"],
            "load_average_1min_before_after": [load0, os.getloadavg()[0]]}


def table(out: Path):
    import pandas as pd
    return pd.read_parquet(out / "results.parquet").drop(columns=["wall_s", "host"])


def start_cluster(work: Path) -> tuple[str, list]:
    sched_file = work / "scheduler.json"
    sched_file.unlink(missing_ok=True)
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port",
                               "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                              env=env(), start_new_session=True, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    t0 = time.monotonic()
    while not sched_file.exists():
        if time.monotonic() - t0 > 120:
            raise SystemExit("dask scheduler did not start in 120 s")
        time.sleep(0.1)
    address = json.loads(sched_file.read_text())["address"]
    for _ in range(2):
        procs.append(subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1",
                                       "--no-dashboard", "--host", "127.0.0.1"], env=env(),
                                      start_new_session=True, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
    from distributed import Client
    with Client(address, timeout=60) as c:
        c.wait_for_workers(2, timeout=300)
    return address, procs


def stop(procs) -> None:
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass


def machine() -> dict:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count()
    return {"host": socket.gethostname(), "platform": platform.platform(),
            "python": platform.python_version(), "cpu_count": os.cpu_count(),
            "cores_available": cores, "load_average_1_5_15": list(os.getloadavg())}


RUNS = {"plain_one_process": 1, "plain_two_processes": 2, "sweep_one_worker": 1,
        "sweep_two_workers": 2, "sweep_two_workers_again": 2, "sweep_cluster": 2}


def busy_fractions(doc: dict) -> dict:
    """Per run, the cells' own time over (processes x work time): how busy each process was.

    Near 1 means the scheduling kept every process running cells; a speed-up short of
    the plain processes' with busy fractions near 1 comes from slower cells (the
    machine's other load), not from the sweep.
    """
    out = {}
    for k, n in RUNS.items():
        r = doc.get(k)
        if r:
            out[k] = r["cell_s_mean"] * r["cells"] / (n * r["work_s"])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=64)
    ap.add_argument("--cell-s", type=float, default=2.0,
                    help="seconds of one core a cell should take (default 2): the record length "
                         "is calibrated to it at the start")
    ap.add_argument("--duration", default=None,
                    help="rig response --duration, s (default: calibrated to --cell-s)")
    ap.add_argument("--work", default="bench-sweep", help="scratch folder (kept)")
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "bench_sweep.json"))
    ap.add_argument("--no-cluster", action="store_true")
    ap.add_argument("--plain-worker", nargs=4, metavar=("SPEC", "START", "STOP", "OUT"),
                    help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.plain_worker:
        s, start, stop_, out = a.plain_worker
        plain_worker(s, int(start), int(stop_), out)
        return 0
    import shutil
    work = Path(a.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    os.environ.update(ONE_THREAD)
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    duration = a.duration or calibrate(a.cell_s)
    spec = work / "bench.toml"
    spec.write_text(spec_text(a.cells, duration))
    n, half = a.cells, a.cells // 2
    from datetime import date
    import shlex
    m0 = machine()
    source = {"command": shlex.join(["python", "scripts/bench_sweep.py", *sys.argv[1:]]),
              "date": date.today().isoformat(),
              "machine": (f"{m0['cores_available']} cores ({m0['platform']}), Python "
                          f"{m0['python']}, load average {m0['load_average_1_5_15'][0]:.1f} "
                          "at the start")}
    doc = {"source": source, "command": [Path(sys.executable).name, *sys.argv],
           "cwd": os.getcwd(),
           "machine_at_start": m0, "cells": n, "duration": duration,
           "duration_calibrated_to_cell_s": None if a.duration else a.cell_s,
           "spec": spec.read_text()}
    t_all = time.perf_counter()
    plain1 = run_plain(spec, [(0, n)], work, "one")
    plain2 = run_plain(spec, [(0, half), (half, n)], work, "two")
    sweep1 = run_sweep(spec, work / "sweep-1", "--workers", "1")
    sweep2 = run_sweep(spec, work / "sweep-2", "--workers", "2")
    ref = table(work / "sweep-2")
    same_12 = bool(ref.equals(table(work / "sweep-1")))
    plain_rows = sorted(plain1["rows"], key=lambda r: r["cell"])
    from rig.workflows.sweep.table import flatten
    import pandas as pd
    plain_same = all(all((v is None and pd.isna(ref.loc[r["cell"], k])) or v == ref.loc[r["cell"], k]
                         for k, v in flatten(r["result"]).items()) for r in plain_rows)
    s_plain = plain1["work_s"] / plain2["work_s"]
    s_sweep = sweep1["work_s"] / sweep2["work_s"]
    overhead = (sweep1["work_s"] - sweep1["cell_s_sum"]) / sweep1["cells"]
    doc.update({
        "plain_one_process": {k: v for k, v in plain1.items() if k != "rows"},
        "plain_two_processes": {k: v for k, v in plain2.items() if k != "rows"},
        "sweep_one_worker": sweep1, "sweep_two_workers": sweep2,
        "speedup_plain": s_plain, "speedup_sweep": s_sweep,
        "speedup_ratio": s_sweep / s_plain,
        # the same two runs as rates: what 2 workers do against the machine's own ceiling
        # (the speed-up above also credits a slow 1-worker run)
        "throughput_2_workers_over_2_plain": plain2["work_s"] / sweep2["work_s"],
        "overhead_per_cell_s": overhead,
        "overhead_fraction_of_cell": overhead / sweep1["cell_s_mean"],
        "tables_identical_1_vs_2_workers": same_12,
        "plain_numbers_equal_table": bool(plain_same)})
    checks = {"speedup_ratio_ge_0.9": doc["speedup_ratio"] >= 0.9,
              "overhead_lt_5pct": doc["overhead_fraction_of_cell"] < 0.05,
              "tables_identical": same_12 and bool(plain_same)}
    if not a.no_cluster:
        address, procs = start_cluster(work)
        try:
            cl = run_sweep(spec, work / "sweep-cluster", "--scheduler", address)
        finally:
            stop(procs)
        # the local run again, right after: the machine is shared and its load drifts, so
        # the cluster is compared with the local runs on either side of it
        again = run_sweep(spec, work / "sweep-2-again", "--workers", "2")
        local_work = (sweep2["work_s"] + again["work_s"]) / 2
        rate_local, rate_cluster = n / local_work, n / cl["work_s"]
        doc["sweep_two_workers_again"] = again
        doc["sweep_cluster"] = cl
        doc["rate_local_2_workers_cells_per_s"] = rate_local
        doc["rate_cluster_cells_per_s"] = rate_cluster
        doc["rate_cluster_over_local"] = rate_cluster / rate_local
        doc["tables_identical_cluster_vs_local"] = bool(ref.equals(table(work / "sweep-cluster")))
        checks["cluster_table_identical"] = doc["tables_identical_cluster_vs_local"]
        checks["cluster_rate_within_10pct"] = abs(rate_cluster / rate_local - 1) <= 0.10
    doc["busy_fraction"] = busy_fractions(doc)
    doc["max_rss_of_any_process_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    doc["wall_s_benchmark"] = time.perf_counter() - t_all
    doc["machine_at_end"] = machine()
    doc["checks"] = checks
    doc["passed"] = all(checks.values())
    out = Path(a.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps({k: doc[k] for k in doc if k not in ("spec",)}, indent=1))
    return 0 if doc["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env python3
"""Engines on the same work: MuJoCo's C rollout (1 and 2 threads), lti, mjx.

Measures, in one run (the machines are shared and noisy, so only ratios
measured together mean anything), for Poisson trains at 20/s, dt 2e-5 s,
average_steps 50 (the frequency-response setting):

* the goal case: one 64 s train (goal: lti >= 20x the C rollout);
* 1, 64 and 256 conditions of 10 s (plantaris on springs of 10-1000 g/mm,
  every fourth with a 300 g mass). The 256-condition case runs 2 s per
  condition by default (``--seconds-256``) so that the MuJoCo baseline stays
  within a minute or two on 2 cores; the output says so.

For every engine: wall time, steps/s, speed relative to the 1-thread rollout
and the worst |difference| from it relative to each condition's peak
(transducer force g, and all logged signals). MuJoCo runs once per case (it
is the slow baseline), lti and mjx best of ``--repeats``; mjx also reports
its first (compiling) call. Writes bench-results/engines.json (git-ignored)
and prints a Markdown table.

Usage: python scripts/bench_engines.py [--seconds 10] [--seconds-256 2]
       [--train-seconds 64] [--repeats 3] [--quick] [--out bench-results/engines.json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import scipy

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rig.engines.lti.rollout import simulate_lti
from rig.model.params import Load, preset
from rig.engines import Condition, simulate
from rig.model.stimulus import poisson_train

DT = 2e-5
AVERAGE_STEPS = 50
RATE_HZ = 20.0
SIGNALS = ("g_N", "f_N", "x_m", "x1_m", "active_N")


def conditions(n: int, seconds: float) -> list[Condition]:
    """n plantaris conditions on springs of 10-1000 g/mm, every fourth with 300 g."""
    mu = preset("plantaris")
    kes = np.geomspace(10.0, 1000.0, n) if n > 1 else np.array([66.0])
    out = []
    for i, ke in enumerate(kes):
        M = 300.0 if i % 4 == 3 else 0.0
        out.append(Condition(mu, Load.from_paper_units(ke=float(ke), M=M),
                             poisson_train(RATE_HZ, seconds, seed=i), dt=DT,
                             average_steps=AVERAGE_STEPS, name=f"ke={ke:.0f} M={M:g}"))
    return out


# ----------------------------------------------------------------------------- mjx hook
def load_mjx():
    """The mjx engine (rig/mjx_engine.py, extra [mjx]) or the reason it cannot run.

    HOOK: when rig.engines.mjx.simulate_mjx(conditions, progress=None) exists and
    its dependencies (mujoco-mjx, JAX) are installed, its rows are measured like
    the others; otherwise they are skipped with the printed reason. (Set
    XLA_FLAGS=--xla_force_host_platform_device_count=2 before running to give
    it both cores as XLA devices.)
    """
    try:
        from rig.engines.mjx import simulate_mjx
    except ImportError as exc:
        return None, f"rig.engines.mjx is not importable ({exc})"
    for dep in ("jax", "mujoco.mjx"):
        try:
            found = importlib.util.find_spec(dep) is not None
        except ImportError:
            found = False
        if not found:
            return None, (f"{dep} is not installed (pip install "
                          "'virtual-muscle-rig[mjx]')")
    return simulate_mjx, None


# ---------------------------------------------------------------------------------------


def timed(fn, repeats: int):
    """(best wall time, result of the last call) over `repeats` calls."""
    best, res = float("inf"), None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        res = fn()
        best = min(best, time.perf_counter() - t0)
    return best, res


def worst_rel(ref, got) -> tuple[float, float]:
    """Worst |difference| relative to each condition's peak: (g only, all signals)."""
    wg = wall = 0.0
    for a, b in zip(ref, got):
        for key in SIGNALS:
            x, y = getattr(a, key), getattr(b, key)
            peak = float(np.max(np.abs(x)))
            if peak == 0.0:
                continue
            e = float(np.max(np.abs(x - y))) / peak
            wall = max(wall, e)
            if key == "g_N":
                wg = max(wg, e)
    return wg, wall


def run_case(label: str, conds: list[Condition], repeats: int, mjx, threads2: bool,
             note: str = "") -> list[dict]:
    steps = sum(c.stimulus.n_steps(c.dt) for c in conds)
    base = {"work": label, "conditions": len(conds),
            "seconds_per_condition": conds[0].stimulus.duration_s, "dt_s": DT,
            "average_steps": AVERAGE_STEPS, "total_steps": steps, "note": note}
    rows = []
    print(f"[{label}] mujoco, 1 thread ({steps:,} steps) ...", file=sys.stderr, flush=True)
    t_ref, ref = timed(lambda: simulate(conds, nthread=1), 1)
    rows.append({**base, "engine": "mujoco", "threads": 1, "wall_s": t_ref, "repeats": 1,
                 "worst_rel_diff_g": 0.0, "worst_rel_diff_all": 0.0})
    if threads2:
        print(f"[{label}] mujoco, 2 threads ...", file=sys.stderr, flush=True)
        t, got = timed(lambda: simulate(conds, nthread=2), 1)
        wg, wa = worst_rel(ref, got)
        rows.append({**base, "engine": "mujoco", "threads": 2, "wall_s": t, "repeats": 1,
                     "worst_rel_diff_g": wg, "worst_rel_diff_all": wa})
    print(f"[{label}] lti ...", file=sys.stderr, flush=True)
    t, got = timed(lambda: simulate_lti(conds), repeats)
    wg, wa = worst_rel(ref, got)
    rows.append({**base, "engine": "lti", "threads": 1, "wall_s": t, "repeats": repeats,
                 "worst_rel_diff_g": wg, "worst_rel_diff_all": wa})
    fn, reason = mjx
    if fn is not None:
        print(f"[{label}] mjx ...", file=sys.stderr, flush=True)
        try:
            t_cold, _ = timed(lambda: fn(conds), 1)
            t, got = timed(lambda: fn(conds), repeats)
        except Exception as exc:  # noqa: BLE001 - an optional engine: report, do not abort
            rows.append({**base, "engine": "mjx", "skipped": f"{type(exc).__name__}: {exc}"})
        else:
            wg, wa = worst_rel(ref, got)
            rows.append({**base, "engine": "mjx", "threads": None, "wall_s": t,
                         "first_call_wall_s": t_cold, "repeats": repeats,
                         "worst_rel_diff_g": wg, "worst_rel_diff_all": wa})
    for r in rows:
        if "wall_s" in r:
            r["steps_per_s"] = steps / r["wall_s"]
            r["speed_vs_mujoco_1thread"] = t_ref / r["wall_s"]
    return rows


def markdown(rows: list[dict]) -> str:
    head = ("| work | engine | threads | conditions x s | steps | wall s | steps/s "
            "| x mujoco 1 thread | worst abs diff / peak (g; all signals) |")
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        work = f"{r['conditions']} x {r['seconds_per_condition']:g} s"
        if "wall_s" not in r:
            lines.append(f"| {r['work']} | {r['engine']} | | {work} | {r['total_steps']:,} "
                         f"| skipped: {r['skipped']} | | | |")
            continue
        thr = "" if r["threads"] is None else str(r["threads"])
        cold = f" (first call {r['first_call_wall_s']:.2f})" if "first_call_wall_s" in r else ""
        lines.append(f"| {r['work']} | {r['engine']} | {thr} | {work} | {r['total_steps']:,} "
                     f"| {r['wall_s']:.3g}{cold} | {r['steps_per_s']:.3g} "
                     f"| {r['speed_vs_mujoco_1thread']:.3g} "
                     f"| {r['worst_rel_diff_g']:.1e}; {r['worst_rel_diff_all']:.1e} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0,
                    help="simulated seconds per condition for 1 and 64 conditions")
    ap.add_argument("--seconds-256", type=float, default=2.0,
                    help="simulated seconds per condition for 256 conditions (shortened so "
                         "that the MuJoCo baseline stays affordable on 2 cores)")
    ap.add_argument("--train-seconds", type=float, default=64.0,
                    help="length of the single-train goal case, s")
    ap.add_argument("--repeats", type=int, default=3, help="best of N for lti and mjx")
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run: 1 s per condition, 0.5 s for 256, a 16 s train")
    ap.add_argument("--out", default="bench-results/engines.json")
    a = ap.parse_args()
    if a.quick:
        a.seconds, a.seconds_256, a.train_seconds = 1.0, 0.5, 16.0
    mjx = load_mjx()
    if mjx[0] is None:
        print(f"mjx rows skipped: {mjx[1]}", file=sys.stderr)
    short = (f"shortened to {a.seconds_256:g} s per condition (from {a.seconds:g} s) to keep "
             "the MuJoCo baseline affordable on 2 cores" if a.seconds_256 != a.seconds else "")
    rows = []
    rows += run_case(f"one {a.train_seconds:g} s train (goal)", conditions(1, a.train_seconds),
                     a.repeats, mjx, threads2=False,
                     note="one condition: MuJoCo steps it on one thread")
    rows += run_case("1 condition", conditions(1, a.seconds), a.repeats, mjx, threads2=False,
                     note="one condition: MuJoCo steps it on one thread")
    rows += run_case("64 conditions", conditions(64, a.seconds), a.repeats, mjx, threads2=True)
    rows += run_case("256 conditions", conditions(256, a.seconds_256), a.repeats, mjx,
                     threads2=True, note=short)
    goal = next(r for r in rows if r["engine"] == "lti")
    res = {
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version(), "mujoco_version": mujoco.__version__,
                    "numpy": np.__version__, "scipy": scipy.__version__},
        "settings": {"dt_s": DT, "average_steps": AVERAGE_STEPS, "rate_hz": RATE_HZ,
                     "seconds": a.seconds, "seconds_256": a.seconds_256,
                     "train_seconds": a.train_seconds, "repeats": a.repeats,
                     "mujoco_repeats": 1},
        "mjx_skipped": mjx[1],
        "goal_lti_over_mujoco_train": {"measured": goal["speed_vs_mujoco_1thread"],
                                       "goal": 20.0,
                                       "met": goal["speed_vs_mujoco_1thread"] >= 20.0},
        "rows": rows,
    }
    print(markdown(rows))
    if short:
        print(f"\n256 conditions: {short}.")
    if mjx[1]:
        print(f"mjx: skipped ({mjx[1]}).")
    print(f"lti on one {a.train_seconds:g} s train: {goal['speed_vs_mujoco_1thread']:.3g}x the "
          f"1-thread C rollout (goal >= 20x).")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

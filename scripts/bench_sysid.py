"""The sysid method (MuJoCo in the loop) on a few seeds: accuracy, intervals, conditioning, speed.

Usage::

    python scripts/bench_sysid.py [--seeds N] [--first S] [--seconds T] [--noise F]
                                  [--dt DT] [--plain] [--no-correct] [--loads 50,200,inf]
                                  [--out DIR]

Each trial makes lab-like records with rig.identify.synthetic_recording (the
exact continuous model, not MuJoCo: an independent path) of the stiff fast
muscle (ki 500, kp 200 g/mm, B 9 g*s/mm, C 1000 g, beta 40 1/s) under the
given loads (g/mm; ``inf`` isometric), T seconds each at 1 kHz, a 20/s
Poisson train running from before the record, a DC offset, white noise at
F of the force's standard deviation; then runs
:func:`rig.identify.sysid.identify_sysid`. Reports, per parameter, the mean
and RMS relative error, the mean 95 % half-width, the coverage (with its
Clopper-Pearson 95 % interval) and RMS error over half-width/1.96 (1 for
honest intervals); and cond(J^T J), evaluations and wall time per fit.
Also one noise-free fit under the first load alone (cond(J^T J) of one spring).

Writes ``DIR/sysid.json`` and ``DIR/sysid.md`` (default ``bench-results``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rig import Load, Muscle
from rig.theory import closed_form as cf
from rig.identify import synthetic_recording
from rig.identify.sysid import identify_sysid

MUSCLE = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
TRUTH = {**MUSCLE.to_si(), "k": cf.k_effective(MUSCLE)}


def loads_from(text: str) -> list[Load]:
    return [Load.isometric() if v.strip() == "inf" else Load.from_paper_units(ke=float(v))
            for v in text.split(",")]


def records(loads, seconds, noise, seed):
    return [synthetic_recording(MUSCLE, ld, duration_s=seconds, seed=100 * seed + i,
                                noise_fraction=noise, offset_N=0.02, name=f"load{i}")
            for i, ld in enumerate(loads)]


def trial(args, loads, seed) -> dict:
    t = time.perf_counter()
    out = identify_sysid(records(loads, args.seconds, args.noise, seed), dt=args.dt,
                         extrapolate=not args.plain, correct_bias=not args.no_correct)
    row = {"seed": seed, "ok": out.ok, "wall_s": time.perf_counter() - t,
           "cond_JtJ": out.diagnostics["cond_JtJ"],
           "evaluations": out.diagnostics["evaluations"], "params": {}}
    for name, e in out.parameters.items():
        if e.value is None:
            row["params"][name] = None
            continue
        lo, hi = e.ci95
        row["params"][name] = {"err": e.value / TRUTH[name] - 1.0,
                               "half": math.log(hi / lo) / 2,
                               "covered": bool(lo <= TRUTH[name] <= hi)}
    return row


def summary(rows) -> dict:
    out = {}
    for name in TRUTH:
        got = [r["params"][name] for r in rows if r["params"].get(name)]
        if not got:
            continue
        err = np.array([g["err"] for g in got])
        half = np.array([g["half"] for g in got])
        k, n = sum(g["covered"] for g in got), len(got)
        lo = stats.beta.ppf(0.025, k, n - k + 1) if k > 0 else 0.0
        hi = stats.beta.ppf(0.975, k + 1, n - k) if k < n else 1.0
        out[name] = {"n": n, "mean_err": float(err.mean()),
                     "rms_err": float(np.sqrt(np.mean(err ** 2))),
                     "mean_half_width": float(half.mean()), "coverage": k / n,
                     "coverage_ci95": [float(lo), float(hi)],
                     "rms_over_se": float(np.sqrt(np.mean(err ** 2)) / (half.mean() / 1.96))}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--plain", action="store_true", help="no extrapolation in dt")
    ap.add_argument("--no-correct", action="store_true", help="do not subtract the dt bias")
    ap.add_argument("--loads", default="50,200,inf")
    ap.add_argument("--out", default="bench-results")
    args = ap.parse_args(argv)
    loads = loads_from(args.loads)
    rows = []
    for seed in range(args.first, args.first + args.seeds):
        rows.append(trial(args, loads, seed))
        print(json.dumps({k: v for k, v in rows[-1].items() if k != "params"}), flush=True)
    one = identify_sysid(records(loads[:1], args.seconds, 0.0, 0), dt=args.dt,
                         extrapolate=not args.plain)
    result = {"args": vars(args), "summary": summary(rows),
              "wall_s_mean": float(np.mean([r["wall_s"] for r in rows])),
              "evaluations_mean": float(np.mean([r["evaluations"] for r in rows])),
              "cond_JtJ_median": float(np.median([r["cond_JtJ"] for r in rows])),
              "one_load_cond_JtJ": one.diagnostics["cond_JtJ"],
              "one_load_nulls": {n: e.reason for n, e in one.parameters.items()
                                 if e.value is None},
              "trials": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sysid.json").write_text(json.dumps(result, indent=1))
    lines = [f"# sysid: {args.seeds} seeds, loads {args.loads} g/mm, {args.seconds:g} s each, "
             f"noise {100 * args.noise:g} %, {'plain' if args.plain else 'extrapolated'}, "
             f"{'uncorrected' if args.no_correct else 'bias-corrected'}", "",
             "| parameter | mean error | RMS error | mean 95 % half-width | coverage "
             "(95 % CI) | RMS / (hw/1.96) |", "|---|---|---|---|---|---|"]
    for name, s in result["summary"].items():
        lines.append(f"| {name} | {100 * s['mean_err']:+.3f} % | {100 * s['rms_err']:.3f} % | "
                     f"{100 * s['mean_half_width']:.3f} % | {100 * s['coverage']:.1f} % "
                     f"({100 * s['coverage_ci95'][0]:.1f}-{100 * s['coverage_ci95'][1]:.1f}) | "
                     f"{s['rms_over_se']:.2f} |")
    lines += ["", f"wall time per fit {result['wall_s_mean']:.1f} s, "
              f"{result['evaluations_mean']:.0f} evaluations; median cond(J^T J) "
              f"{result['cond_JtJ_median']:.3g}; one load alone: cond(J^T J) "
              f"{result['one_load_cond_JtJ']:.3g}, null: {sorted(result['one_load_nulls'])}"]
    (out / "sysid.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

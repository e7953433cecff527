"""The variant comparison on the rig's own recordings: picked model, strength, coverage.

    python scripts/variant_comparison_table.py --out docs/data/variant_comparison.json

For each muscle (two beyond plantaris), each generating model (linear, kp3,
fv-vmax, act-max) and each seed, three recordings (ke 30, 150 g/mm and
isometric; DURATION s of a 20/s Poisson train and the rig's tail, 2 % noise,
MuJoCo at its default step) are made with the variant at a strength set as
a dimensionless z of the truth's linear reach (rig.identify.variants.strengths:
kp3 z 0.1, fv-vmax z 0.5, act-max z 0.3), and
rig.identify.variants.compare_models(recs, ["kp3", "fv-vmax", "act-max"]) is
run on them. The JSON lists every cell (the picked model, each model's
lack-of-fit p, refusal and likelihood-ratio p, the generating variant's
recovered strength with its 95 % interval against the truth, whether the
picked model's intervals hold each true linear parameter) and the summary:
correct picks, strength coverage and the run's wall time. Cells run in
--workers processes (one simulation thread each).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

MUSCLES = {
    "A (ki 500, kp 200, B 9, C 1000, beta 40)": dict(ki=500, kp=200, B=9, C=1000, beta=40),
    "B (ki 300, kp 80, B 4, C 600, beta 25)": dict(ki=300, kp=80, B=4, C=600, beta=25),
}
TRUE_Z = {"kp3": 0.1, "fv-vmax": 0.5, "act-max": 0.3}
CANDIDATES = ("kp3", "fv-vmax", "act-max")
LOADS_G_PER_MM = (30.0, 150.0, math.inf)
DURATION_S = 4.0
NOISE = 0.02
SEED0 = 20261224
LINEAR_KEYS = {"ki": "ki_g_per_mm", "kp": "kp_g_per_mm", "B": "B_g_s_per_mm", "C": "C_g",
               "beta": "beta_per_s"}


def cell(job):
    """One cell: recordings of (muscle, generating model, seed), then the comparison."""
    import rig
    from rig.identify.variants import compare_models
    from rig.identify.variants.scales import reach
    from rig.identify.variants.strengths import VARIANTS
    from rig.model.nonlinearity import LINEAR, Nonlinearity
    mname, model, seed = job
    m = rig.Muscle.from_paper_units(**MUSCLES[mname])
    loads = [rig.Load.from_paper_units(ke=ke) for ke in LOADS_G_PER_MM]

    def record(nl):
        return [rig.response(m, ld, duration_s=DURATION_S, seed=seed * 10 + i,
                             noise_fraction=NOISE, nonlinearity=nl, nthread=1).recording
                for i, ld in enumerate(loads)]

    truth = None
    nl = LINEAR
    if model != "linear":
        v = VARIANTS[model]
        lin_recs = record(LINEAR)           # the reach of the truth's linear model
        sc = reach(m, [rig.identify.as_input(r) for r in lin_recs])
        truth_si = v.value_si(TRUE_Z[model], v.unit_si(m, sc))
        nl = Nonlinearity(**{v.field: truth_si})
        truth = v.to_paper(truth_si)
    recs = record(nl)
    t0 = time.perf_counter()
    c = compare_models(recs, CANDIDATES, nthread=1)
    wall = time.perf_counter() - t0
    d = c.to_dict()
    out = {"muscle": mname, "model": model, "seed": seed, "picked": d["picked"],
           "correct": d["picked"] == model, "ok": d["ok"], "wall_s": wall,
           "models": {r["model"]: {"lack_of_fit_p": r["lack_of_fit_p"],
                                   "refused_reason": r["refused_reason"], "lr_p": r["lr_p"],
                                   "bic": r["bic"]} for r in d["models"]}}
    if truth is not None:
        row = next(r for r in d["models"] if r["model"] == model)
        key = next(k for k in row["parameters"] if k.startswith(VARIANTS[model].field))
        est = row["parameters"][key]
        lo, hi = est["ci95"]
        lo = -math.inf if lo is None else lo
        hi = math.inf if hi is None else hi
        out["strength"] = {"name": key, "truth": truth, "value": est["value"],
                           "ci95": est["ci95"], "covered": bool(lo <= truth <= hi)}
    prow = next(r for r in d["models"] if r["model"] == d["picked"])
    cover = {}
    for n, k in LINEAR_KEYS.items():
        e = prow["parameters"].get(k) or {}
        ci = e.get("ci95")
        tv = MUSCLES[mname][n]
        cover[n] = None if not ci or None in ci else bool(ci[0] <= tv <= ci[1])
    out["picked_linear_covered"] = cover
    return out


def summary(cells) -> dict:
    """Correct picks and strength coverage, per generating model."""
    out = {}
    for model in ("linear",) + CANDIDATES:
        cs = [c for c in cells if c["model"] == model]
        if not cs:
            continue
        s = {"cells": len(cs), "correct_picks": sum(c["correct"] for c in cs)}
        st = [c["strength"] for c in cs if "strength" in c]
        if st:
            s["strength_covered"] = sum(x["covered"] for x in st)
            s["strength_rel_error_max"] = max(abs(x["value"] / x["truth"] - 1.0) for x in st)
        cov = [v for c in cs for v in c["picked_linear_covered"].values() if v is not None]
        s["linear_parameters_covered"] = f"{sum(cov)}/{len(cov)}"
        out[model] = s
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/data/variant_comparison.json")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    jobs = [(mn, model, SEED0 + s) for mn in MUSCLES for model in ("linear",) + CANDIDATES
            for s in range(a.seeds)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        cells = list(ex.map(cell, jobs))
    wall = time.perf_counter() - t0
    doc = {"command": "python scripts/variant_comparison_table.py --out " + a.out
           + (f" --seeds {a.seeds}" if a.seeds != 2 else ""),
           "design": {"muscles": MUSCLES, "true_z": TRUE_Z, "candidates": list(CANDIDATES),
                      "loads_g_per_mm": ["inf" if math.isinf(k) else k for k in LOADS_G_PER_MM],
                      "duration_s": DURATION_S, "noise_fraction": NOISE, "seeds": a.seeds,
                      "engine": "mujoco, dt 2e-5 s"},
           "wall_s": wall, "workers": a.workers, "cpu_count": os.cpu_count(),
           "summary": summary(cells), "cells": cells}
    with open(a.out, "w") as fh:
        json.dump(doc, fh, indent=1, default=str)
        fh.write("\n")
    json.dump(doc["summary"], sys.stdout, indent=1)
    print(f"\n{len(cells)} cells in {wall:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

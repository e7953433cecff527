"""docs/data/lever_variant_coverage.json: the variant comparison on lever recordings, over seeds.

Usage::

    python scripts/lever_variant_coverage.py --seeds 20 [--jobs 2] \
        [--json docs/data/lever_variant_coverage.json]

Each seed is one rig lever recording (``rig.protocols.impedance.impedance`` with a
10 Hz Poisson train: rms 0.2 mm multisine over 2-50 Hz, period 0.5 s, 1 s analysed,
MuJoCo at dt 1e-4 s, train and multisine from the seed), as ``rig protocol impedance
--rate 10`` writes it (rig.output.protocol_recordings), with 2 % white noise
(``Recording.with_noise(0.02, noise_seed=seed)``), of the muscle ki 500, kp 200 g/mm,
B 9 g s/mm, C 1000 g, beta 40 1/s under each case: linear, and the force-velocity law
at vmax 300 and 1000 mm/s. ``rig.identify.variants.compare_models([rec], ["fv-vmax"])``
compares the linear model with fv-vmax on it.

Per case: how often each model was picked and the comparison answered (exit 0), and,
under the generating model, each parameter's coverage of its 95 % interval with the
Clopper-Pearson interval of that coverage (rig.workflows.sweep.summary.clopper_pearson;
"honest" when it holds 0.95), its bias and RMS (estimate / truth - 1).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import rig
from rig.workflows.sweep.summary import clopper_pearson

MUSCLE = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
CASES = {"linear": None, "fv-vmax 300": 300.0, "fv-vmax 1000": 1000.0}
KEYS = {"ki": "ki_g_per_mm", "kp": "kp_g_per_mm", "B": "B_g_s_per_mm", "C": "C_g",
        "beta": "beta_per_s", "vmax": "fv_vmax_mm_per_s"}
NOISE = 0.02
COMMAND = "python scripts/lever_variant_coverage.py --seeds {seeds}"


def recording(vmax, seed: int):
    """The rig's lever run of the module doc, with its noise."""
    from rig.identify.api import as_input
    from rig.model.nonlinearity import Nonlinearity
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    nl = None if vmax is None else Nonlinearity.from_paper_units(fv_vmax=vmax)
    run = impedance(MUSCLE, rms_m=2e-4, band_hz=(2.0, 50.0), duration_s=1.0, seed=seed,
                    rate_hz=10.0, dt=1e-4, nonlinearity=nl, period_s=0.5)
    rec = lever_recordings("impedance", run, MUSCLE, "npz")["protocol.npz"]
    return as_input(rec.with_noise(NOISE, noise_seed=seed))


def one(job) -> dict:
    case, seed = job
    vmax = CASES[case]
    from rig.identify.variants import compare_models
    c = compare_models([recording(vmax, seed)], ["fv-vmax"])
    truth = {**MUSCLE.to_paper_units(), "vmax": vmax}
    row = {"case": case, "seed": seed, "picked": c.picked, "ok": bool(c.ok)}
    made = "linear" if vmax is None else "fv-vmax"
    params = c.row(made).parameters
    for n, key in KEYS.items():
        est = params.get(key)
        if truth.get(n) is None or est is None or est.get("value") is None:
            continue
        lo, hi = est["ci95"]
        row[n] = {"rel": est["value"] / truth[n] - 1.0,
                  "covered": bool(lo is not None and hi is not None and lo <= truth[n] <= hi)}
    return row


def summarise(rows) -> dict:
    picks = {}
    for r in rows:
        picks[str(r["picked"])] = picks.get(str(r["picked"]), 0) + 1
    out = {"n": len(rows), "answered": sum(r["ok"] for r in rows), "picked": picks,
           "parameters": {}}
    for n in KEYS:
        got = [r[n] for r in rows if n in r]
        if not got:
            continue
        k, m = sum(g["covered"] for g in got), len(got)
        rel = np.array([g["rel"] for g in got])
        lo, hi = clopper_pearson(k, m)
        out["parameters"][n] = {"n": m, "covered": k, "coverage_ci95": [lo, hi],
                                "honest": bool(lo <= 0.95 <= hi),
                                "bias_pct": 100 * float(rel.mean()),
                                "rms_pct": 100 * float(np.sqrt(np.mean(rel ** 2)))}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "lever_variant_coverage.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    jobs = [(case, s) for case in CASES for s in range(args.seeds)]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(one, jobs))
    table = {}
    for case in CASES:
        table[case] = summarise([r for r in rows if r["case"] == case])
        print(case, table[case]["picked"], {n: (v["covered"], v["n"]) for n, v in
                                            table[case]["parameters"].items()}, flush=True)
    doc = {"what": __doc__.splitlines()[0], "command": COMMAND.format(seeds=args.seeds),
           "noise_fraction": NOISE, "seeds": args.seeds,
           "muscle_paper_units": MUSCLE.to_paper_units(), "table": table, "rows": rows,
           "rig_version": rig.__version__, "python": platform.python_version(),
           "wall_s_note": f"{time.perf_counter() - t0:.0f} s wall with {args.jobs} jobs on "
                          "the machine that wrote it"}
    Path(args.json).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print("wrote", args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

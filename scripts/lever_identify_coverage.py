"""docs/data/lever_identify_coverage.json: coverage of rig.identify's intervals on lever recordings.

Usage::

    python scripts/lever_identify_coverage.py --seeds 40 \
        [--json docs/data/lever_identify_coverage.json]

Two generators, each muscle, each seed, 2 % white noise (sd 2 % of the
noise-free force's sd):

* ``rig``: the rig's own lever run, ``rig.protocols.impedance.impedance`` with a
  Poisson train (rms 0.1 mm multisine over 1-50 Hz, period 1 s, 2 s analysed
  after its settling periods, 10 Hz Poisson train, dt 1e-4 s, seed = the seed),
  as ``rig protocol impedance --rate 10`` writes it
  (rig.output.protocol_recordings), noise by ``Recording.with_noise(0.02,
  noise_seed=seed)``; identify fits it with MuJoCo's lever map (stepped);
* ``independent``: a generator written here, not the rig's: a random-phase
  multisine of its own (rms 0.2 mm, bins 0.5-50 Hz of a 4 s record, phases from
  default_rng((seed, 7))), a Poisson train (10 Hz), through
  rig.theory.lever.force_imposed at 2 kHz, plus noise and a 0.05 N offset.

Per generator, muscle and parameter: the bias and RMS of estimate / truth - 1,
the coverage of the 95 % intervals with its Clopper-Pearson 95 % interval
(rig.workflows.sweep.summary.clopper_pearson; "honest" when it holds 0.95), the
median relative half-width, and how often the answer was refused (lack of fit).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import rig
from rig.workflows.sweep.summary import clopper_pearson

NAMES = ("ki", "kp", "B", "C", "beta", "k")
MUSCLES = {"plantaris": rig.preset("plantaris"),
           "ki500_kp200_B9_C1000_beta40": rig.Muscle.from_paper_units(ki=500, kp=200, B=9,
                                                                      C=1000, beta=40)}
NOISE = 0.02
COMMAND = "python scripts/lever_identify_coverage.py --seeds {seeds}"


def rig_recording(muscle, seed: int):
    """The rig's lever run with a Poisson train, 2 % noise (module doc)."""
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    run = impedance(muscle, rms_m=1e-4, band_hz=(1.0, 50.0), duration_s=2.0, seed=seed,
                    rate_hz=10.0, dt=1e-4)
    rec = lever_recordings("impedance", run, muscle, "npz")["protocol.npz"]
    return rec.with_noise(NOISE, noise_seed=seed)


def independent_recording(muscle, seed: int):
    """force_imposed of an own multisine and Poisson train, 2 % noise (module doc)."""
    from rig.theory.lever import force_imposed
    rng = np.random.default_rng((seed, 7))
    fs, T = 2000.0, 4.0
    t = np.arange(int(fs * T)) / fs
    f = np.arange(2, int(50 * T) + 1) / T
    x = np.sum(np.sin(2 * np.pi * f[:, None] * t[None, :]
                      + rng.uniform(0, 2 * np.pi, f.size)[:, None]), axis=0)
    x *= 2e-4 / np.std(x)
    stim = np.sort(rng.uniform(0, T, rng.poisson(10.0 * T)))
    clean = force_imposed(muscle, t, x, stim)
    force = clean + NOISE * np.std(clean) * rng.standard_normal(t.size) + 0.05
    return rig.InputRecording.from_arrays(force, fs, stim, rig.Load.isometric(),
                                          name=f"independent-{seed}", length_m=x)


def one(generator: str, muscle, seed: int) -> dict:
    rec = (rig_recording if generator == "rig" else independent_recording)(muscle, seed)
    res = rig.identify([rec])
    truth = {**muscle.to_si(), "k": muscle.ki * muscle.kp / (muscle.ki + muscle.kp)}
    row = {"seed": seed, "ok": bool(res.ok),
           "lack_of_fit_p": res.diagnostics["lack_of_fit"]["p"]}
    for n in NAMES:
        e = res.parameters[n]
        row[n] = (None if e.value is None else
                  {"rel": e.value / truth[n] - 1.0,
                   "covered": bool(e.ci95[0] <= truth[n] <= e.ci95[1]),
                   "half_width_rel": (e.ci95[1] - e.ci95[0]) / (2 * e.value)})
    return row


def summarise(rows) -> dict:
    out = {"n": len(rows), "answered": sum(r["ok"] for r in rows),
           "lack_of_fit_refused": sum(not r["ok"] for r in rows), "parameters": {}}
    for n in NAMES:
        got = [r[n] for r in rows if r[n] is not None]
        k, m = sum(g["covered"] for g in got), len(got)
        rel = np.array([g["rel"] for g in got])
        lo, hi = clopper_pearson(k, m)
        out["parameters"][n] = {
            "n": m, "covered": k, "coverage": k / m if m else None,
            "coverage_ci95": [lo, hi], "honest": bool(m and lo <= 0.95 <= hi),
            "bias_pct": 100 * float(rel.mean()) if m else None,
            "rms_pct": 100 * float(np.sqrt(np.mean(rel**2))) if m else None,
            "median_half_width_pct": 100 * float(np.median([g["half_width_rel"]
                                                            for g in got])) if m else None}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--json", default=str(ROOT / "docs" / "data"
                                          / "lever_identify_coverage.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    table = {}
    for gen in ("rig", "independent"):
        for name, muscle in MUSCLES.items():
            rows = [one(gen, muscle, s) for s in range(args.seeds)]
            table[f"{gen}/{name}"] = summarise(rows)
            print(gen, name, {n: (v["covered"], v["n"]) for n, v in
                              table[f"{gen}/{name}"]["parameters"].items()}, flush=True)
    doc = {"what": __doc__.splitlines()[0],
           "command": COMMAND.format(seeds=args.seeds), "noise_fraction": NOISE,
           "seeds": args.seeds, "muscles_paper_units": {k: m.to_paper_units()
                                                        for k, m in MUSCLES.items()},
           "table": table, "rig_version": rig.__version__,
           "python": platform.python_version(),
           "wall_s_note": f"{time.perf_counter() - t0:.0f} s on the machine that wrote it"}
    Path(args.json).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print("wrote", args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""docs/data/lever_freq_coverage.json: coverage of the lever frequency method's intervals.

Usage::

    python scripts/lever_freq_coverage.py --seeds 40 [--json docs/data/lever_freq_coverage.json]

rig.identify.lever.freq.fit_lever_freq (the local polynomial method with two
inputs, rig.analysis.lpm2, then the five parameters and a delay by weighted
least squares on the lines' covariances), on two generators, each muscle,
each seed, 2 % white noise (sd 2 % of the noise-free force's sd):

* ``rig``: the rig's own lever run, rig.protocols.impedance.impedance with a
  Poisson train (rms 0.1 mm multisine over 1-50 Hz, period 1 s, 2 s analysed
  after its settling periods, 10 Hz Poisson train, dt 1e-4 s, seed = the seed)
  as ``rig protocol impedance --rate 10`` writes it, noise by
  ``Recording.with_noise(0.02, noise_seed=seed)`` (the time method's
  scripts/lever_identify_coverage.py draws the same recordings); fitted with
  MuJoCo's lever map (stepped), no delay;
* ``independent``: a generator written here: a random-phase multisine (rms
  0.2 mm, every bin of 0.5-50 Hz of an 8 s record, phases from
  default_rng((seed, 7))), a 10 Hz Poisson train on the 2 kHz sample clock,
  acting 3 ms late (an electromechanical delay, fitted), through
  rig.theory.lever.force_imposed, plus noise and a 0.05 N offset.

Per generator, muscle and parameter: the bias and RMS of estimate / truth - 1,
the coverage of the 95 % intervals with its Clopper-Pearson 95 % interval
("honest" when it holds 0.95), the median relative half-width; per cell, how
often the answer was refused (lack of fit) and the fraction of lack-of-fit
p below 0.05 (0.05 expected).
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
from rig.identify.door import as_inputs
from rig.identify.lever.freq import fit_lever_freq
from rig.workflows.sweep.summary import clopper_pearson

NAMES = ("ki", "kp", "B", "C", "beta", "k")
MUSCLES = {"plantaris": rig.preset("plantaris"),
           "ki500_kp200_B9_C1000_beta40": rig.Muscle.from_paper_units(ki=500, kp=200, B=9,
                                                                      C=1000, beta=40)}
NOISE = 0.02
DELAY_S = 0.003
COMMAND = "python scripts/lever_freq_coverage.py --seeds {seeds}"


def rig_recording(muscle, seed: int):
    """The rig's lever run with a Poisson train, 2 % noise (module doc)."""
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    run = impedance(muscle, rms_m=1e-4, band_hz=(1.0, 50.0), duration_s=2.0, seed=seed,
                    rate_hz=10.0, dt=1e-4)
    rec = lever_recordings("impedance", run, muscle, "npz")["protocol.npz"]
    return as_inputs([rec.with_noise(NOISE, noise_seed=seed)])[0]


def independent_recording(muscle, seed: int, *, fs=2000.0, T=8.0):
    """force_imposed of an own multisine and an on-clock Poisson train, 2 % noise (module doc)."""
    from rig.theory.lever import force_imposed
    rng = np.random.default_rng((seed, 7))
    t = np.arange(int(fs * T)) / fs
    f = np.arange(int(0.5 * T), int(50 * T) + 1) / T
    x = np.sum(np.sin(2 * np.pi * f[:, None] * t[None, :]
                      + rng.uniform(0, 2 * np.pi, f.size)[:, None]), axis=0)
    x *= 2e-4 / np.std(x)
    stim = np.sort(rng.integers(0, t.size, rng.poisson(10.0 * T))) / fs
    clean = force_imposed(muscle, t, x, stim + DELAY_S)
    force = clean + NOISE * np.std(clean) * rng.standard_normal(t.size) + 0.05
    return rig.InputRecording.from_arrays(force, fs, stim, rig.Load.isometric(),
                                          name=f"independent-{seed}", length_m=x)


def one(generator: str, muscle, seed: int) -> dict:
    rec = (rig_recording if generator == "rig" else independent_recording)(muscle, seed)
    res = fit_lever_freq([rec])
    truth = {**muscle.to_si(), "k": muscle.ki * muscle.kp / (muscle.ki + muscle.kp)}
    row = {"seed": seed, "ok": bool(res.ok), "lack_of_fit_p": res.lack_of_fit_p,
           "lines": res.n_lines}
    for n in NAMES:
        v, ci = res.values[n], res.ci95[n]
        row[n] = (None if v is None else
                  {"rel": v / truth[n] - 1.0, "covered": bool(ci[0] <= truth[n] <= ci[1]),
                   "half_width_rel": (ci[1] - ci[0]) / (2 * v)})
    return row


def summarise(rows) -> dict:
    ps = np.array([r["lack_of_fit_p"] for r in rows])
    out = {"n": len(rows), "answered": sum(r["ok"] for r in rows),
           "lack_of_fit_refused": sum(not r["ok"] for r in rows),
           "lack_of_fit_p_below_0.05": float(np.mean(ps < 0.05)),
           "median_lines": float(np.median([r["lines"] for r in rows])), "parameters": {}}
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
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "lever_freq_coverage.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    table = {}
    for gen in ("rig", "independent"):
        for name, muscle in MUSCLES.items():
            rows = [one(gen, muscle, s) for s in range(args.seeds)]
            table[f"{gen}/{name}"] = summarise(rows)
            print(gen, name, {n: (v["covered"], v["n"], round(v["median_half_width_pct"], 2))
                              for n, v in table[f"{gen}/{name}"]["parameters"].items()},
                  "p<0.05:", table[f"{gen}/{name}"]["lack_of_fit_p_below_0.05"], flush=True)
    from rig.analysis import lpm2
    from rig.identify.lever import freq
    settings = {"half_width_bins": lpm2.HALF_WIDTH, "noise_windows": lpm2.NOISE_WINDOWS,
                "degree": lpm2.DEGREE, "transient_degree": freq.TRANSIENT_DEGREE,
                "trim": freq.TRIM, "conservative": True,
                "band": "default of fit_lever_freq (above the first window, to the length's "
                        "band)", "delay": "auto"}
    doc = {"what": __doc__.splitlines()[0], "settings": settings,
           "command": COMMAND.format(seeds=args.seeds), "noise_fraction": NOISE,
           "delay_s_independent": DELAY_S, "seeds": args.seeds,
           "muscles_paper_units": {k: m.to_paper_units() for k, m in MUSCLES.items()},
           "table": table, "rig_version": rig.__version__,
           "python": platform.python_version(),
           "wall_s_note": f"{time.perf_counter() - t0:.0f} s on the machine that wrote it"}
    Path(args.json).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print("wrote", args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

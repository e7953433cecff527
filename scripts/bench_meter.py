#!/usr/bin/env python3
"""The linearity meter's false-alarm rate and detection power (issue 15).

Two measurements, one run (about 10 minutes on the project's 2 cores):

* **False alarms.** The linear rig (plantaris, ke = 66 g/mm, lti engine, dt
  2e-5 s), design T 8 s, P 2, M 4 at 20 impulses/s, 1 % noise; for each seed
  s = 0 .. N-1 a new design (``seed = s``) and new noise (``--noise-seed s``):
  the fraction of seeds where ``nonlinear_distortion.detected`` (the
  family-wise rule at 5 % over the bands in 0.5-50 Hz) with its Clopper-Pearson
  95 % interval, and the per-band rate of p <= 0.05 (the rule's ingredient).
* **Power.** Each variant of rig.model.nonlinearity at four strengths (MuJoCo
  engine, dt 1e-4 s, design T 2 s, P 2, M 4; friction on a 300 g load), three
  design seeds x four noise seeds each (noise 1 %): the fraction detected
  and the median distortion level (one realisation's distortion std relative
  to the BLA gain, 0.5-50 Hz, noise-free).
* **One beta for all loads** (``diagnostics.shared_beta`` of ``rig identify``):
  two lab-like recordings (rig.identify.synthetic_recording: the exact sampled
  model, no step error; ke 30 g/mm and isometric, 8 s each at 1 kHz, 5 %
  noise, independent across recordings) of one muscle, seeds 0 .. N-1: the
  p-values' Kolmogorov-Smirnov distance from uniform; and with beta 10 %
  higher under the isometric load, the fraction rejected at 5 %.

Usage: python scripts/bench_meter.py [--seeds 150] [--beta-seeds 100]
       [--out docs/data/bench_meter.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rig.analysis import bla
from rig.identify import identify, synthetic_recording
from rig.engines import simulate
from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Load, Muscle, preset
from rig.workflows.experiments import add_noise
from rig.theory.aliasing import stepped_gain
from rig.workflows.linearity import periodic_condition, periodic_response_result

KE66 = 66 * 9.80665e-3 / 1e-3
MUSCLE = preset("plantaris")
FA = {"T_s": 8.0, "P": 2, "M": 4, "dt_s": 2e-5, "rate_hz": 20.0, "noise": 0.01,
      "engine": "lti", "load": "ke=66 g/mm"}
POWER = {"T_s": 2.0, "P": 2, "M": 4, "dt_s": 1e-4, "rate_hz": 20.0, "noise": 0.01,
         "engine": "mujoco", "design_seeds": [0, 1, 2], "noise_seeds": [0, 1, 2, 3]}
#: Strengths in the paper's units: the tests' moderate one times 1/30, 1/10, 1/3 and 1
#: (vmax and N move the other way: their strengths are 1/vmax and 1/N).
STRENGTHS = {
    "ki2": [7 / 30, 0.7, 7 / 3, 7.0], "ki3": [7 / 30, 0.7, 7 / 3, 7.0],
    "kp2": [-2.2 / 30, -0.22, -2.2 / 3, -2.2], "kp3": [0.56 / 30, 0.056, 0.56 / 3, 0.56],
    "B2": [0.012 / 30, 0.0012, 0.004, 0.012], "B3": [3.3e-4 / 30, 3.3e-5, 1.1e-4, 3.3e-4],
    "fv_vmax": [21000.0, 7000.0, 2100.0, 700.0], "act_max": [8.0, 6.0, 4.5, 3.5],
    "friction": [0.1, 0.3, 1.0, 3.0],
}
UNITS = {"ki2": "g/mm^2", "ki3": "g/mm^3", "kp2": "g/mm^2", "kp3": "g/mm^3",
         "B2": "g*s^2/mm^2", "B3": "g*s^3/mm^3", "fv_vmax": "mm/s", "act_max": "impulses",
         "friction": "g"}


def clopper_pearson(k: int, n: int) -> list[float]:
    lo = 0.0 if k == 0 else float(stats.beta.ppf(0.025, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(0.975, k + 1, n - k))
    return [lo, hi]


def false_alarms(n_seeds: int) -> dict:
    load = Load(ke=KE66)
    gain = stepped_gain(MUSCLE, load, dt=FA["dt_s"], integrator="implicitfast",
                        period_s=FA["T_s"])              # the same for every seed: once
    detected, band_p, min_p = [], [], []
    for s in range(n_seeds):
        cond, design = periodic_condition(MUSCLE, load, periods=FA["P"], realisations=FA["M"],
                                          duration_s=FA["T_s"], dt=FA["dt_s"], seed=s)
        rec = add_noise(simulate(cond, engine="lti"), FA["noise"], s, noise_seed=s)
        sp = bla.periodic_spectra(rec.g_N, design.layout, design.period_times_s, 1000.0,
                                  average_steps=cond.average_steps, step_s=FA["dt_s"])
        floor = bla.aliasing_floor(sp.frequency_hz, gain, sample_interval_s=1e-3,
                                   step_s=FA["dt_s"], average_steps=cond.average_steps)
        est = bla.best_linear_approximation(sp, floor_gain=floor)
        nd = bla.detect_nonlinear_distortion(est)
        detected.append(nd["detected"])
        sel = (est.frequency_hz >= 0.5) & (est.frequency_hz <= 50.0)
        band_p.append(est.p_value[sel])
        min_p.append(float(est.p_value[sel].min()))
    k = int(np.sum(detected))
    p = np.concatenate(band_p)
    return {"seeds": list(range(n_seeds)), "n": n_seeds, "detected": k,
            "false_alarm_rate": k / n_seeds, "false_alarm_ci95": clopper_pearson(k, n_seeds),
            "bands_tested": int(band_p[0].size),
            "per_band_rate_p_le_0.05": float(np.mean(p <= 0.05)),
            "ks_uniform_p_value_of_band_p": float(stats.kstest(p, "uniform").pvalue),
            "detected_seeds": [s for s, d in enumerate(detected) if d]}


def power() -> dict:
    out = {}
    for name, strengths in STRENGTHS.items():
        load = Load(ke=KE66, M=0.3) if name == "friction" else Load(ke=KE66)
        rows = []
        for strength in strengths:
            nl = Nonlinearity.from_paper_units(**{name: strength})
            pairs = [periodic_condition(MUSCLE, load, periods=POWER["P"], realisations=POWER["M"],
                                        duration_s=POWER["T_s"], dt=POWER["dt_s"], seed=s,
                                        nonlinearity=nl) for s in POWER["design_seeds"]]
            recs = simulate([c for c, _ in pairs], engine="mujoco", nthread=2)
            hits, levels = 0, []
            for rec, (_, design) in zip(recs, pairs):
                rec = replace(rec, meta={**rec.meta, "periodic": design.layout.to_meta()})
                res = periodic_response_result(rec)
                b = res.bla
                sel = (b.frequency_hz >= 0.5) & (b.frequency_hz <= 50.0)
                levels.append(float(np.median(np.sqrt(b.distortion_var[sel]) / b.gain[sel])))
                for ns in POWER["noise_seeds"]:
                    noisy = add_noise(rec, POWER["noise"], 0, noise_seed=ns)
                    hits += bool(periodic_response_result(noisy).nonlinear_distortion["detected"])
            n = len(POWER["design_seeds"]) * len(POWER["noise_seeds"])
            rows.append({"strength": strength, "strength_unit": UNITS[name], "trials": n,
                         "detected": hits, "power": hits / n,
                         "power_ci95": clopper_pearson(hits, n),
                         "distortion_rel_median": float(np.median(levels))})
            print(f"  {name} {strength:g} {UNITS[name]}: power {hits}/{n}, level "
                  f"{np.median(levels):.3g}", file=sys.stderr, flush=True)
        out[name] = {"load": "ke=66 g/mm M=300 g" if name == "friction" else "ke=66 g/mm",
                     "rows": rows}
    return out


BETA = {"muscle_paper_units": {"ki": 500.0, "kp": 200.0, "B": 9.0, "C": 1000.0,
                               "beta": 40.0},
        "loads": ["ke=30 g/mm", "isometric"], "duration_s": 8.0, "fs_hz": 1000.0,
        "noise": 0.05, "beta_step_isometric": 1.10, "power_seeds": 20}


def shared_beta(n_seeds: int) -> dict:
    mu = Muscle.from_paper_units(**BETA["muscle_paper_units"])
    loads = [Load.from_paper_units(ke=30.0), Load.isometric()]

    def p_value(seed, step):
        recs = [synthetic_recording(mu.replace(beta=mu.beta * (step if ld.is_isometric else 1)),
                                    ld, duration_s=BETA["duration_s"], seed=1000 * seed + i,
                                    noise_fraction=BETA["noise"])
                for i, ld in enumerate(loads)]
        return identify(recs, seed=seed, nthread=1).to_dict()["diagnostics"]["shared_beta"][
            "p_value"]

    ps = [p_value(s, 1.0) for s in range(n_seeds)]
    ok = [p for p in ps if p is not None]
    ks = stats.kstest(ok, "uniform")
    pw = [p_value(10_000 + s, BETA["beta_step_isometric"]) for s in range(BETA["power_seeds"])]
    hits = sum(1 for p in pw if p is not None and p < 0.05)
    return {"settings": BETA, "seeds": list(range(n_seeds)), "n": n_seeds,
            "not_tested": n_seeds - len(ok), "ks_statistic": float(ks.statistic),
            "ks_p_value": float(ks.pvalue), "rejected_at_0.05": int(sum(p < 0.05 for p in ok)),
            "rejection_rate": float(np.mean(np.array(ok) < 0.05)),
            "rejection_ci95": clopper_pearson(int(sum(p < 0.05 for p in ok)), len(ok)),
            "power_beta_step": {"seeds": [10_000 + s for s in range(BETA["power_seeds"])],
                                "rejected": hits, "n": len(pw),
                                "power_ci95": clopper_pearson(hits, len(pw))}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=150, help="false-alarm seeds (>= 100)")
    ap.add_argument("--beta-seeds", type=int, default=100, help="shared-beta seeds (>= 100)")
    ap.add_argument("--out", default="docs/data/bench_meter.json")
    args = ap.parse_args()
    t0 = time.time()
    load0 = os.getloadavg()[0]
    fa = false_alarms(args.seeds)
    t_fa = time.time() - t0
    print(f"false alarms: {fa['detected']}/{fa['n']} in {t_fa:.0f} s", file=sys.stderr)
    pw = power()
    t_pw = time.time() - t0 - t_fa
    sb = shared_beta(args.beta_seeds)
    print(f"shared beta: KS p {sb['ks_p_value']:.3g}", file=sys.stderr)
    wall = time.time() - t0
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = None
    d = {"source": {"command": "python scripts/bench_meter.py " + " ".join(sys.argv[1:]),
                    "date": time.strftime("%Y-%m-%d"), "commit": commit,
                    "machine": f"{platform.machine()}, {os.cpu_count()} cores "
                               f"({platform.platform()}), load average {load0:.1f} at the "
                               "start (shared with other work)"},
         "false_alarm": {"settings": FA, **fa},
         "power": {"settings": POWER, "variants": pw},
         "shared_beta": sb,
         "rule": "Holm step-down over the bands centred in 0.5-50 Hz, family-wise alpha "
                 "0.05, per band F test of the realisation-to-realisation variance against "
                 "the period-to-period one plus the aliasing floor (rig.analysis.bla)",
         "wall_s": {"false_alarm": t_fa, "power": t_pw, "total": wall}}
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(d, indent=1) + "\n")
    os.replace(tmp, path)
    print(f"wrote {path} in {wall:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

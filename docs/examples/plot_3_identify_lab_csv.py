"""
Identifying a muscle from a lab CSV
===================================

A lab records the transducer force and the stimulus times; ``rig identify``
(and ``rig.identify``) estimates ki, kp, B, C and β from them. Here the "lab"
is the exact continuous model of a muscle that is not a preset, sampled at
1 kHz with 5 % noise (an independent path, not MuJoCo), under two loads: a
30 g/mm spring and the isometric clamp. Each recording is written as a lab CSV
(``time_s,force_g,stimulus``) and read back exactly as the command line reads
it.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import rig
from rig.identify import synthetic_recording
from rig.io.inputs import read_lab_csv

truth = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
G_WEIGHT_N = 9.80665e-3

folder = Path(tempfile.mkdtemp())
inputs = []
for i, ke in enumerate((30.0, float("inf"))):
    load = rig.Load.isometric() if ke == float("inf") else rig.Load.from_paper_units(ke=ke)
    lab = synthetic_recording(truth, load, duration_s=16, seed=i, noise_fraction=0.05)
    # A lab CSV: one row per sample, the force in grams weight, the stimuli at that sample.
    n = lab.n_samples
    stimulus = np.bincount(np.round(lab.stimulus_times_s / lab.interval_s).astype(int),
                           minlength=n)[:n]
    path = folder / f"ke{ke:g}.csv"
    np.savetxt(path, np.column_stack([np.arange(n) * lab.interval_s, lab.force_N / G_WEIGHT_N,
                                      stimulus]),
               delimiter=",", header="time_s,force_g,stimulus", comments="", fmt="%.9g")
    inputs.append(read_lab_csv(path, ke=load.ke))   # the load is given, in SI
    print(f"{path.name}: {n} samples, {int(stimulus.sum())} stimuli")

result = rig.identify(inputs)
params = result.to_dict()["parameters"]
true = truth.to_paper_units()
rows = [("ki_g_per_mm", "ki"), ("kp_g_per_mm", "kp"), ("B_g_s_per_mm", "B"), ("C_g", "C"),
        ("beta_per_s", "beta")]
for key, name in rows:
    p = params[key]
    print(f"{name:5s} {p['value']:9.4g}  95 % [{p['ci95'][0]:.4g}, {p['ci95'][1]:.4g}]  "
          f"truth {true[name]:.4g}")

fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
for k, (key, name) in enumerate(rows):
    p, t = params[key], true[name]
    est = (p["value"] / t - 1) * 100
    lo, hi = (np.array(p["ci95"]) / t - 1) * 100
    ax.errorbar(k, est, yerr=[[est - lo], [hi - est]], fmt="o", color="#1b9e77", capsize=4)
ax.axhline(0, color="0.6", lw=0.8)
ax.set_xticks(range(len(rows)), [n for _, n in rows])
ax.set_ylabel("estimate / truth − 1 (%)")
ax.set_title("Two 16 s lab CSVs, 5 % noise: estimates with 95 % intervals")
plt.show()

"""
Identifying a muscle from a lab CSV
===================================

A lab records the transducer force and the stimulus times; ``rig identify``
(and ``rig.identify``) estimates ki, kp, B, C and β from them. Here the "lab"
is the exact continuous model of a muscle that is not a preset, sampled at
1 kHz with 5 % noise (an independent path, not MuJoCo), under two loads: a
30 g/mm spring and the isometric clamp. Each recording is written as a lab CSV
(``time_s,force_N,stimulus``) and read back exactly as the command line reads
it (:func:`rig.identify.load_inputs`).
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import rig

truth = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)

folder = Path(tempfile.mkdtemp())
paths, loads = [], []
for i, load in enumerate((rig.Load.from_paper_units(ke=30), rig.Load.isometric())):
    lab = rig.identify.synthetic_recording(truth, load, duration_s=16, seed=i,
                                           noise_fraction=0.05)
    # A lab CSV: one row per sample, the force in newtons, the stimuli at that sample.
    n = lab.n_samples
    stimulus = np.bincount(np.round(lab.stimulus_times_s / lab.interval_s).astype(int),
                           minlength=n)[:n]
    path = folder / f"ke{load.to_paper_units()['ke']:g}.csv"
    np.savetxt(path, np.column_stack([np.arange(n) * lab.interval_s, lab.force_N, stimulus]),
               delimiter=",", header="time_s,force_N,stimulus", comments="", fmt="%.9g")
    paths.append(path)
    loads.append(load)
    print(f"{path.name}: {n} samples, {int(stimulus.sum())} stimuli")

# the load of a lab CSV is given (in SI), as ``rig identify FILE --ke ...`` gives it
inputs = [rig.identify.load_inputs([p], ke=ld.ke)[0] for p, ld in zip(paths, loads)]
result = rig.identify(inputs)
print(result)

# The answer's attributes are SI (``result.parameters[name]``: value, 95 % interval):
# each against the truth, relative.
names = ["ki", "kp", "B", "C", "beta"]
for name in names:
    est, t = result.parameters[name], getattr(truth, name)
    lo, hi = est.ci95
    print(f"{name:5s} {est.value / t - 1:+.2%}  95 % [{lo / t - 1:+.2%}, {hi / t - 1:+.2%}] "
          "of the truth")

fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 3.5), layout="constrained")
for k, name in enumerate(names):
    est, t = result.parameters[name], getattr(truth, name)
    mid = (est.value / t - 1) * 100
    lo, hi = (np.array(est.ci95) / t - 1) * 100
    ax.errorbar(k, mid, yerr=[[mid - lo], [hi - mid]], fmt="o", color="#1b9e77", capsize=4)
ax.axhline(0, color="0.6", lw=0.8)
ax.set_xticks(range(len(names)), names)
ax.set_ylabel("estimate / truth − 1 (%)")
ax.set_title("Two 16 s lab CSVs, 5 % noise: 95 % intervals", fontsize=9)
result.plot(ax2)            # the report's Fig. 2: alpha against ke, the joint fit's Eq. (9)
plt.show()

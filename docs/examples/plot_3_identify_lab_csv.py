"""
Identifying a muscle from a lab CSV
===================================

A lab records the transducer force and the stimulus times; ``rig identify``
(and ``rig.identify``) estimates ki, kp, B, C and β from them. Here the "lab"
is the exact continuous model of a muscle that is not a preset, sampled at
1 kHz with 5 % noise (an independent path, not MuJoCo), under two loads: a
30 g/mm spring and the isometric clamp. Each recording is written as a lab CSV
with the stimuli's exact times (``time_s,force_N,stimulus_time_s``) and read back
exactly as the command line reads it (:func:`rig.identify.load_inputs`).

The stimuli here are delivered on the 1 kHz sample clock, so counting them on
samples (a ``stimulus`` column) would be exact too, but identify cannot know
that and warns that a counted stimulus may sit up to 0.5 ms off; exact times
need no such warning, and a train delivered between samples needs them.

One realisation's intervals are one draw: in this one B's and β's (and nearly
C's) lie just above the truth together, their lower ends +0.12 % and +0.01 %
(half-widths 0.47 % and 0.53 %). Their estimates are correlated, so one
unlucky record moves the three at once. Over 300 pairs of records of this
design (this pair among them) the 95 % intervals covered ki 288, kp 291, B 281,
C 281 and β 284 of 300 (B and C: 93.7 %, Clopper-Pearson [90.3, 96.1] %, every
row's interval holding 95 %), with standardised errors spreading 0.92-1.01
about means within 0.09 of zero
(``python scripts/bench_lof_independent.py --example-coverage 300``,
``example_coverage`` in ``docs/data/identify_lof_independent.json``). An
earlier run of the first 40 alone gave C 33 of 40 and spreads near 1.15, read
then as intervals 15 % too narrow: over 300 the spreads are 1.0 and the
coverage is the intervals' own.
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
    # A lab CSV: one row per sample, the force in newtons; the stimulus times, s, one
    # per cell of the stimulus_time_s column (here in the first rows, the rest empty).
    n, times = lab.n_samples, lab.stimulus_times_s
    path = folder / f"ke{load.to_paper_units()['ke']:g}.csv"
    rows = [f"{k * lab.interval_s:.9g},{f:.9g}," + (f"{times[k]:.9g}" if k < times.size else "")
            for k, f in enumerate(lab.force_N)]
    path.write_text("time_s,force_N,stimulus_time_s\n" + "\n".join(rows) + "\n")
    paths.append(path)
    loads.append(load)
    print(f"{path.name}: {n} samples, {times.size} stimuli")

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
ax.set_title("Two 16 s lab CSVs, 5 % noise: one realisation's 95 % intervals\n"
             "(B, C and β err together; over 300 realisations 94-97 % cover)", fontsize=9)
result.plot(ax2)            # the report's Fig. 2: alpha against ke, the joint fit's Eq. (9)
plt.show()

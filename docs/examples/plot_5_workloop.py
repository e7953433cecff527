"""
A work loop and its phase
=========================

Josephson's work loop on the plantaris preset: the lever imposes a 1 mm sine at
10 Hz (lengthening first) and three pulses at 250 Hz start at a phase of each
cycle. ``rig.protocols.workloop`` runs it on the lever's length mode (MuJoCo)
and measures the work of each cycle, W = -closed integral of F dx (positive when
the muscle works on the lever). The phase scan on the right puts the last
cycle's work beside the linear muscle's steady-state closed form
(``rig.theory.lever.cycle_work``: -pi A^2 Im Hx plus the train's fundamental
through Hu).
"""

import matplotlib.pyplot as plt
import numpy as np

import rig
from rig.protocols import workloop
from rig.theory.lever import cycle_work

muscle = rig.preset("plantaris")
loop = dict(cycle_frequency_hz=10.0, amplitude_m=1e-3, stim_rate_hz=250.0, pulses=3)

fig, (ax_loop, ax_phase) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
res = workloop(muscle, cycles=4, phase_pct=15.0, **loop)
res.plot(ax=ax_loop)             # one Axes: the loops only (the power trace needs a second)
for c in res.to_dict()["cycles"]:
    print(f"cycle {c['cycle']}: {c['work_J'] * 1e3:+.4f} mJ, net power {c['net_power_W']:+.4f} W")

phases = np.arange(0.0, 90.0, 7.5)
measured, closed = [], []
for p in phases:
    r = workloop(muscle, cycles=20, phase_pct=p, **loop)   # 2 s: steady by the last cycle
    measured.append(r.work_J[-1])
    closed.append(cycle_work(muscle, 1e-3, 10.0, r.offsets_s))
ax_phase.plot(phases, 1e3 * np.array(closed), lw=4, alpha=0.35, label="closed form")
ax_phase.plot(phases, 1e3 * np.array(measured), "o", ms=4, label="MuJoCo lever, cycle 20")
ax_phase.axhline(0.0, color="0.6", lw=0.5)
ax_phase.set_xlabel("stimulus phase (% of the cycle)")
ax_phase.set_ylabel("work per cycle (mJ)")
ax_phase.legend(frameon=False)
rel = np.max(np.abs(np.array(measured) - closed)) / np.max(np.abs(closed))
print(f"largest difference from the closed form: {rel:.2e} of the largest |W|")
plt.show()

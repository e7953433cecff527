"""
A lab's chain on the rig's own files
====================================

The whole chain a lab runs, on files the rig writes in the lab's own format
(Aurora DMC ``.ddf``): a protocol on the lever, its trial saved as ``.ddf``,
the classic analysis (``rig.analyze``: workloopR's cycles and work per cycle),
then ``rig.identify`` on a lever trial: the length perturbation answers the
passive part (ki against kp and B), the stimuli the active state (C, beta),
so one preparation gives all five parameters (Hx, Hu with x imposed; Eq. 1);
last, the same trial against a nonlinear variant (the model comparison).

The muscle is not the plantaris preset: ki 500, kp 200 g/mm, B 9 g*s/mm,
C 1000 g, beta 40 1/s. The identification trial is a 6 s multisine length
perturbation (50 um rms) with a 10/s Poisson train, 2 % noise on the force.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import rig
from rig.identify.variants import compare_models
from rig.protocols import impedance, workloop

truth = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
folder = Path(tempfile.mkdtemp())

# a work loop: 1 mm at 10 Hz, three pulses at 250 Hz a cycle; the trial as a .ddf
loop = workloop(truth, cycle_frequency_hz=10.0, amplitude_m=1e-3, cycles=4, phase_pct=15.0,
                stim_rate_hz=250.0, pulses=3)
loop_file = loop.recording.save(folder / "workloop.ddf")
analysis = rig.analyze([loop_file], keep_cycles=[2, 3])
for c in analysis.to_dict()["trials"][0]["cycles"]:
    print(f"work loop cycle {c['cycle']}: {c['work_J'] * 1e3:+.4f} mJ, "
          f"{c['net_power_W'] * 1e3:+.3f} mW")

# the identification trial: length perturbation and stimuli together, saved and read back
run = impedance(truth, rms_m=5e-5, duration_s=6.0, seed=3, rate_hz=10.0)
trial = run.recording.with_noise(0.02, noise_seed=3)      # the run as a Recording
trial_file = trial.save(folder / "impedance.ddf")
res = rig.identify(rig.identify.load_inputs([trial_file]))   # the file, read back
p = res.to_dict()["parameters"]
for name, true in truth.to_paper_units().items():
    key = next(k for k in p if k.split("_")[0] == name)
    v, (lo, hi) = p[key]["value"], p[key]["ci95"]
    print(f"{name:5s} {v:10.4g}  95 % [{lo:.4g}, {hi:.4g}]  truth {true:.4g}")

fig, axes = plt.subplots(2, 2, figsize=(11, 7), layout="constrained")
analysis.plot(ax=axes[:, 0])          # the work loop's kept cycles and their work
res.plot(ax=axes[:, 1], figure=0)     # the identified model over the trial's force
plt.show()

# %%
# Is the muscle linear? A trial against a nonlinear variant (``rig identify FILE
# --variants fv-vmax``): each model, its force-velocity law's vmax fitted with the five
# linear parameters, runs on the rig's lever with the trial's own length and stimuli,
# about a hundred times a fit, so this trial is a short one (1 s, a 0.1 ms step, a
# larger 0.2 mm perturbation). This muscle is linear: the comparison should keep the
# linear model.
short = impedance(truth, rms_m=2e-4, band_hz=(2.0, 50.0), duration_s=1.0, seed=4,
                  rate_hz=10.0, dt=1e-4, period_s=0.5)
short_file = short.recording.with_noise(0.02, noise_seed=4).save(folder / "short.ddf")
comparison = compare_models(rig.identify.load_inputs([short_file]), ["fv-vmax"])
print(comparison.verdict)
comparison.plot(seconds=1.0)          # each model's force over the trial's first second
plt.show()

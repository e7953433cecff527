"""
A frequency response and its Eq. (8) fit
========================================

A 16 s Poisson train at 20 impulses/s into plantaris on a 20 g/mm spring,
simulated with the ``lti`` engine (the exact discrete map of MuJoCo's update:
a verified shortcut for this linear model, fast enough for a docs build).
``rig.frequency_response`` estimates the gain and phase (here from the full
record, which ends at rest), and ``rig.fit_eq8`` fits the paper's
second-order Eq. (8); its two rates are α (Eq. 9) and β.
"""

import matplotlib.pyplot as plt
import numpy as np

import rig

muscle = rig.preset("plantaris")
load = rig.Load.from_paper_units(ke=20)
train = rig.poisson_train(20.0, 16.0, seed=1, tail_s=2.0)   # 2 s of silence: ends at rest
rec = rig.simulate(rig.Condition(muscle, load, train, average_steps=50), engine="lti")

resp = rig.frequency_response(rec)          # method="auto": this record is at rest at both ends
fit = rig.fit_eq8(resp)
print(f"estimator: {resp.method}, {resp.frequency_hz.size} frequencies")

cf = rig.closed_form
alpha, G0 = cf.alpha(muscle, load), cf.G0(muscle, load)
print(f"alpha {fit.alpha_per_s:.3f} 1/s (Eq. 9: {alpha:.3f}), beta {fit.beta_per_s:.3f} 1/s "
      f"(preset: {muscle.beta:.3f}), G0 {fit.G0:.4g} N*s/impulse (Eq. 13: {G0:.4g})")

band = (resp.frequency_hz >= 0.5) & (resp.frequency_hz <= 50)
f = resp.frequency_hz[band]
H_fit = fit.response(f)
H_eq7 = cf.G(muscle, load, 2j * np.pi * f)

fig, (ax_g, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 5), layout="constrained")
ax_g.loglog(f, resp.gain[band], ".", ms=3, color="0.4", label="estimated (simulation)")
ax_g.loglog(f, np.abs(H_fit), color="#d95f02", label="Eq. (8) fit")
ax_g.loglog(f, np.abs(H_eq7), ":", color="k", label="Eq. (7), closed form")
ax_g.set_ylabel("gain (N·s per impulse)")
ax_g.legend(frameon=False)
ax_p.semilogx(f, resp.phase_deg[band], ".", ms=3, color="0.4")
ax_p.semilogx(f, np.degrees(np.angle(H_fit)), color="#d95f02")
ax_p.semilogx(f, np.degrees(np.angle(H_eq7)), ":", color="k")
ax_p.set_ylabel("phase (deg)")
ax_p.set_xlabel("frequency (Hz)")
fig.suptitle("Plantaris on 20 g/mm: 16 s Poisson train, lti engine")
plt.show()

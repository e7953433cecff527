"""
A twitch against Eq. (7)
========================

One stimulus at t = 0 into the plantaris preset, pulling three masses on a
66 g/mm spring (the paper's Figs. 4-5). ``rig.twitch`` simulates it with MuJoCo
and returns the trace beside the paper's closed form, Eq. (7), with the error
and the oscillation period measured on the simulated trace. The error is known
before simulating: ``rig.theory.predict.predicted_max_rel_error`` iterates the
exact discrete map of MuJoCo's update with the rig's node masses, and the
measured error equals it to round-off.
"""

import matplotlib.pyplot as plt

import rig
from rig.theory.predict import predicted_max_rel_error

muscle = rig.preset("plantaris")  # SI inside: muscle.ki is in N/m
G_WEIGHT_N = 9.80665e-3           # the paper's forces are grams weight

fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
for mass_g, colour in ((40, "#d95f02"), (300, "#1b9e77"), (1500, "#7570b3")):
    load = rig.Load.from_paper_units(ke=66, M=mass_g)  # g/mm, grams
    tw = rig.twitch(muscle, load, duration_s=1.0)
    t_ms = 1e3 * tw.recording.time_s
    ax.plot(t_ms, tw.force_closed_form_N / G_WEIGHT_N, color=colour, lw=4, alpha=0.35)
    ax.plot(t_ms, tw.recording.g_N / G_WEIGHT_N, color=colour, lw=1,
            label=f"{mass_g} g: error {100 * tw.max_rel_error:.3f} % of peak")
    print(f"M = {mass_g:4d} g: peak {tw.peak_force_N / G_WEIGHT_N:6.2f} g at "
          f"{1e3 * tw.time_to_peak_s:5.1f} ms, period {1e3 * tw.oscillation_period_s:6.2f} ms "
          f"(closed form {1e3 * tw.oscillation_period_closed_form_s:6.2f} ms), "
          f"max error {100 * tw.max_rel_error:.4f} % of the peak (predicted "
          f"{100 * predicted_max_rel_error(muscle, load, tw.recording.meta['dt_s']):.4f} %)")

cf = rig.closed_form  # the paper's Eqs. 4-22; for the elastic load alone (M = 0):
spring = rig.Load.from_paper_units(ke=66)
print(f"Eq. (9) alpha {cf.alpha(muscle, spring):.2f} 1/s, "
      f"Eq. (13) G0 {cf.G0(muscle, spring):.4g} N*s per impulse, "
      f"Eq. (16) k {cf.k_effective(muscle):.4g} N/m")

ax.set_xlabel("time (ms)")
ax.set_ylabel("transducer force (g)")
ax.set_title("MuJoCo (thin) against Eq. (7) (wide), ke = 66 g/mm")
ax.legend(frameon=False)
plt.show()

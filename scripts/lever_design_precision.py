"""How precise is one `rig protocol impedance --rate 10` recording (CLI defaults otherwise)?

Usage::

    python scripts/lever_design_precision.py [--seeds 8]

The CLI's defaults (rms 0.05 mm multisine over 1-100 Hz, period 1 s, 4 s analysed
after the settling periods, dt 2e-5 s) with a 10 Hz Poisson train, 2 % white
noise (``Recording.with_noise(0.02, noise_seed=seed)``), identified by
``rig.identify``: the median and largest 95 % half-width of each parameter
(percent of its value) and how many intervals covered the truth, for plantaris,
ki 500 kp 200 B 9 C 1000 beta 40, and a stiff fast muscle (ki 2000, kp 600 g/mm,
B 2 g*s/mm, C 800 g, beta 150 1/s). Printed, not written (docs/identify.md quotes it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import rig

MUSCLES = {"plantaris": rig.preset("plantaris"),
           "ki500": rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40),
           "stiff_fast": rig.Muscle.from_paper_units(ki=2000, kp=600, B=2, C=800, beta=150)}
NAMES = ("ki", "kp", "B", "C", "beta")


def main(argv=None) -> int:
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args(argv)
    for name, m in MUSCLES.items():
        hw = {n: [] for n in NAMES}
        cov = dict.fromkeys(NAMES, 0)
        refused = 0
        for seed in range(args.seeds):
            run = impedance(m, rms_m=5e-5, seed=seed, rate_hz=10.0)
            rec = lever_recordings("impedance", run, m, "npz")["protocol.npz"]
            res = rig.identify([rec.with_noise(0.02, noise_seed=seed)])
            if not res.ok:
                refused += 1
                continue
            for n in NAMES:
                e = res.parameters[n]
                hw[n].append(50 * (e.ci95[1] - e.ci95[0]) / e.value)
                cov[n] += e.ci95[0] <= getattr(m, n) <= e.ci95[1]
        seconds = rec.time_s.size * rec.sample_interval_s
        print(f"{name}: record {seconds:.2f} s, refused {refused} of {args.seeds}")
        for n in NAMES:
            print(f"  {n:5s} half-width median {np.median(hw[n]):.3f} % max "
                  f"{np.max(hw[n]):.3f} %, covered {cov[n]} of {len(hw[n])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

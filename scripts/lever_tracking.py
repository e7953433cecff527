"""The lever's tracking error, measured: the length the muscle sees against the command.

Writes docs/data/lever_tracking.json (docs/lever.md, "Tracking"). Reproduce:

    python scripts/lever_tracking.py --workloopr-ddf /tmp/workloopR/inst/extdata/workloop.ddf

For each lever (None: the ideal lever; 2 kHz, 500 Hz, 200 Hz: the critically
damped servo of rig.protocols.lever_servo) and each sine (1 mm at 1, 10, 28,
50, 100 Hz) the lever engine runs the passive plantaris muscle
(rig.protocols.lever_run.run_lever) and the script fits, over two whole cycles
after 20 ms (the servo's transient, ~e^(-w0 t), is below 1e-17 there at
200 Hz), the seen length's and the command's component at f: the gain error
|X_seen|/|X_cmd| - 1, the lag (phase lag / (2 pi f), s) and the largest
|x_seen - x_cmd| over the amplitude. Beside each, the servo's closed form
|L(i w)| - 1 and 2 atan(w/w0)/w.

Then the work loop of workloopR's workloop.ddf program on plantaris (28 Hz,
1 mm, trains of 4 pulses at 300 Hz from 2 ms into each cycle, 6 cycles) on
each lever and on the one whose lag at 28 Hz is 1.7 ms (and, with
``--workloopr-ddf``, the lag measured in that file: AI0 against AO0, fitted at
28 Hz over its sine): the work per cycle and its change from the ideal lever.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import rig
from rig.protocols.lever_run import run_lever
from rig.protocols.lever_servo import bandwidth_for_lag, servo_lag_s, servo_response
from rig.protocols.workloop import workloop

DT = 2e-5
BANDWIDTHS = (None, 2000.0, 500.0, 200.0)
FREQUENCIES = (1.0, 10.0, 28.0, 50.0, 100.0)
AMPLITUDE_M = 1e-3
SETTLE_S = 0.02
WORKLOOP = dict(cycle_frequency_hz=28.0, amplitude_m=1e-3, cycles=6, stim_offset_s=0.002,
                stim_rate_hz=300.0, pulses=4)


def sine_fit(t, y, f):
    """(amplitude, phase rad) of y's component at f (least squares with an offset)."""
    w = 2.0 * math.pi * f
    M = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(M, y, rcond=None)[0]
    return math.hypot(a, b), math.atan2(b, a)


def tracking_row(muscle, bandwidth, f):
    n_settle, n_fit = int(round(SETTLE_S / DT)), int(round(2.0 / f / DT))
    t = np.arange(n_settle + n_fit + 1) * DT
    res = run_lever(muscle, AMPLITUDE_M * np.sin(2 * math.pi * f * t), (), dt=DT,
                    lever_bandwidth_hz=bandwidth)
    keep = slice(n_settle, n_settle + n_fit)
    a_s, p_s = sine_fit(t[keep], res.x_m[keep], f)
    a_c, p_c = sine_fit(t[keep], res.x_command_m[keep], f)
    lag = (p_c - p_s) / (2 * math.pi * f)
    row = {"bandwidth_hz": bandwidth, "frequency_hz": f,
           "gain_error": a_s / a_c - 1.0, "lag_s": lag,
           "max_error_of_amplitude": float(np.max(np.abs(res.x_m[keep] - res.x_command_m[keep]))
                                           / AMPLITUDE_M)}
    if bandwidth is not None:
        L = servo_response(2j * math.pi * f, bandwidth)
        row["closed_gain_error"] = float(abs(L) - 1.0)
        row["closed_lag_s"] = float(servo_lag_s(f, bandwidth))
    return row


def file_lag_s(path, f=28.0):
    """The lag of AI0 behind AO0 in a lab's .ddf, fitted at f over its sine (from 20 ms, 5 cycles)."""
    from rig.io.ddf import read_ddf
    d = read_ddf(path)
    t = np.arange(d.n_samples) / d.sample_frequency_hz
    m = (t > 0.02) & (t < 0.02 + 5.0 / f)
    a_s, p_s = sine_fit(t[m], d.length_m[m], f)
    a_c, p_c = sine_fit(t[m], d.commanded_length_m[m], f)
    return (p_c - p_s) / (2 * math.pi * f), a_s / a_c - 1.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/data/lever_tracking.json")
    ap.add_argument("--workloopr-ddf", default=None,
                    help="workloopR's inst/extdata/workloop.ddf, to measure its lag")
    a = ap.parse_args(argv)
    muscle = rig.preset("plantaris")
    rows = [tracking_row(muscle, bw, f) for bw in BANDWIDTHS for f in FREQUENCIES]
    lag_bw = bandwidth_for_lag(1.7e-3, 28.0)
    levers = [*BANDWIDTHS, lag_bw]
    measured = None
    if a.workloopr_ddf:
        lag, gain = file_lag_s(a.workloopr_ddf)
        measured = {"file": Path(a.workloopr_ddf).name, "lag_s": lag, "gain_error": gain,
                    "bandwidth_hz_for_this_lag": bandwidth_for_lag(lag, 28.0),
                    "closed_gain_error_there": float(abs(servo_response(
                        2j * math.pi * 28.0, bandwidth_for_lag(lag, 28.0))) - 1.0)}
        levers.append(measured["bandwidth_hz_for_this_lag"])
    ideal = None
    loops = []
    for bw in levers:
        res = workloop(muscle, lever_bandwidth_hz=bw, dt=DT, **WORKLOOP)
        w = [float(x) for x in res.work_J]
        ideal = w if bw is None else ideal
        loops.append({"bandwidth_hz": bw, "work_J": w,
                      "change_of_last_cycle": None if bw is None else w[-1] / ideal[-1] - 1.0,
                      "reference_max_rel_difference": res.max_rel_difference})
    out = {"what": "the lever's tracking of a 1 mm sine (passive plantaris, dt 2e-5 s, "
                   "implicitfast) and the work loop's change, per lever bandwidth (None: "
                   "the ideal lever); rig.protocols.lever_servo's critically damped servo",
           "command": "python scripts/lever_tracking.py --workloopr-ddf "
                      "/tmp/workloopR/inst/extdata/workloop.ddf",
           "dt_s": DT, "amplitude_m": AMPLITUDE_M, "tracking": rows,
           "bandwidth_hz_for_1_7_ms_lag_at_28_hz": lag_bw,
           "workloopR_file": measured,
           "workloop": {"program": {k: v for k, v in WORKLOOP.items()}, "muscle": "plantaris",
                        "levers": loops}}
    p = Path(a.out)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(out, indent=1) + "\n")
    for r in rows:
        print(f"{str(r['bandwidth_hz']):>7} Hz lever, {r['frequency_hz']:>5g} Hz sine: gain "
              f"{r['gain_error']:+.3e}, lag {1e3 * r['lag_s']:.4f} ms, max err "
              f"{r['max_error_of_amplitude']:.3e} of A")
    print(f"1.7 ms at 28 Hz: f_c = {lag_bw:.1f} Hz; file: {measured}")
    for r in loops:
        print(f"workloop {r['bandwidth_hz']}: last cycle {r['work_J'][-1]:.5e} J, change "
              f"{r['change_of_last_cycle']}")
    print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""What the rig concludes on workloopR's real Aurora files (issue 24, "A real muscle").

Usage::

    python scripts/lever_real_files.py [--data /tmp/workloopR/inst/extdata]
                                       [--figure docs/images/lever_workloopr.png]

workloopR's example files (R package workloopR, GPL-3; read where they lie,
never copied into the project): twitch.ddf, tetanus.ddf and workloop.ddf of
one Aurora rig, 10 kHz, force in mN, length in mm. Each file's last row is
DMC's Stop sample with every channel at 0 V (a 6 mm length step and a
force drop to 0 in one sample); the script leaves it out (:func:`trial`) and
says so. Then ``rig.identify`` on each file alone, on twitch + workloop and
on twitch + tetanus (each set one preparation, one joint fit), the default
``delay="auto"``; where the lack-of-fit test refuses, again with
``allow_misfit=True``, printed as MISFIT. Printed: each fit's verdict, its
lack-of-fit numbers, delays, parameters or combinations with 95 % intervals;
the tetanus against the twitch above baseline and the twitch model's
tetanus (the linear model sums twitches). ``--trials``: each of
wl_duration_trials/*.ddf alone too. ``--figure``: each recording with
the model drawn over it (docs/identify.md, "workloopR's Aurora files").
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import rig
from rig.identify import load_inputs
from rig.identify.lever.design import as_lever_data
from rig.identify.lever.model import force_isometric
from rig.io.ddf import read_ddf

SETS = (("twitch",), ("tetanus",), ("workloop",), ("twitch", "workloop"),
        ("twitch", "tetanus"))


def trial(path: Path):
    """The file as rig.identify reads it, less a last row of all-zero channels (DMC's Stop)."""
    rec = load_inputs([str(path)])[0]
    if not np.all(read_ddf(path).volts[-1] == 0.0):
        return rec, False
    n = rec.n_samples - 1
    keep = rec.stimulus_times_s < n * rec.sample_interval_s
    return dataclasses.replace(rec, g_N=rec.g_N[:n], length_m=rec.length_m[:n],
                               stimulus_times_s=rec.stimulus_times_s[keep]), True


def baseline(rec) -> tuple:
    """Mean and sd of the force before the first stimulus, N."""
    k = int(round(rec.stimulus_times_s[0] / rec.sample_interval_s))
    f = rec.g_N[:k]
    return float(np.mean(f)), float(np.std(f))


def show(names, res, misfit, first) -> None:
    d = res.to_dict()
    dg = d["diagnostics"]
    print(f"== {' + '.join(names)}: regime {dg['lever']['regime']}: "
          + ("answer" if not misfit else f"REFUSED ({first.reason[:90]}...); MISFIT answer:"))
    for r in dg["recordings"]:
        lf, de = r["lack_of_fit"], r["delay"]
        ci = de["ci95_s"]
        print(f"   {Path(r['file']).name}: held {r['length_held']}, residual sd "
              f"{r['residual_sd_N'] * 1e3:.3g} mN, noise (2nd diff.) {r['noise_sd_N'] * 1e3:.3g}"
              f" mN, variance ratio {lf['variance_ratio']:.3g}, p {lf['p']:.2g}, lag-1 "
              f"{lf['residual_lag1_correlation']:.3f}; delay {de['value_s'] * 1e3:.2f} ms"
              + (f" [{ci[0] * 1e3:.2f}, {ci[1] * 1e3:.2f}]" if ci else f" ({de['how']})"))
    for k, v in d["parameters"].items():
        if v.get("value") is not None:
            print(f"   {k} {v['value']:.4g} {_ci(v['ci95'])}")
    comb = dg["lever"].get("combinations") or {}
    for r in comb.get("rates_per_s_unordered", []):
        print(f"   rate {r['value']:.4g} 1/s {_ci(r['ci95'])}")
    if comb:
        g = comb["ki_C_over_B_g_per_s"]
        print(f"   ki C/B {g['value']:.4g} g/s {_ci(g['ci95'])}")


def _ci(ci) -> str:
    return "(no interval)" if ci is None else f"[{ci[0]:.4g}, {ci[1]:.4g}]"


def draw(path: Path, panels) -> None:
    from rig.analysis.drawing import subplots
    fig, axes = subplots(len(panels), 1, figsize=(8, 2.6 * len(panels)), layout="constrained")
    for ax, (title, data, lines) in zip(axes, panels):
        t = data.t_s * 1e3
        ax.plot(t, data.force_N * 1e3, color="0.55", lw=1.4, label="measured")
        for label, y, style in lines:
            ax.plot(t, y * 1e3, style, lw=0.9, label=label)
        ax.set_title(title, fontsize="medium")
        ax.set_ylabel("force (mN)")
        ax.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time from the file's first sample (ms)")
    fig.savefig(path, dpi=80)
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("/tmp/workloopR/inst/extdata"))
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--trials", action="store_true",
                    help="also each of wl_duration_trials/*.ddf alone")
    args = ap.parse_args(argv)
    recs = {}
    for name in ("twitch", "tetanus", "workloop"):
        recs[name], dropped = trial(args.data / f"{name}.ddf")
        print(f"{name}.ddf: {recs[name].n_samples} samples"
              + (" (its last row, all channels 0 V, left out)" if dropped else ""))
    results = {}
    for names in SETS:
        first = rig.identify([recs[n] for n in names])
        res, misfit = (first, False) if first.ok else \
            (rig.identify([recs[n] for n in names], allow_misfit=True), True)
        results[names] = res
        show(names, res, misfit, first)
    tw, te = recs["twitch"], recs["tetanus"]
    (b_tw, s_tw), (b_te, s_te) = baseline(tw), baseline(te)
    peak_tw, peak_te = float(tw.g_N.max()) - b_tw, float(te.g_N.max()) - b_te
    print(f"baselines: twitch {b_tw * 1e3:.1f} mN (sd {s_tw * 1e3:.2f}), tetanus "
          f"{b_te * 1e3:.1f} mN (sd {s_te * 1e3:.2f}); peaks above them: twitch "
          f"{peak_tw * 1e3:.1f} mN, tetanus {peak_te * 1e3:.1f} mN ({peak_te / peak_tw:.1f}x)")
    ft = results[("twitch",)].lever_fit
    v, delay = ft.values, ft.delays_s[0]
    dte = as_lever_data(te)
    summed = force_isometric(v["G"], v["r1"], v["r2"], dte, delay)
    print(f"the twitch's model summing the tetanus's {te.stimulus_times_s.size} stimuli: peak "
          f"{summed.max() * 1e3:.0f} mN above baseline ({summed.max() / peak_tw:.1f}x the "
          f"twitch), {summed.max() / peak_te:.2f} of the measured {peak_te * 1e3:.0f} mN")
    t = np.arange(te.n_samples) * te.sample_interval_s
    last = te.stimulus_times_s[-1]
    k_last = int(round(last / te.sample_interval_s))
    print(f"tetanus: stimuli {te.stimulus_times_s[0] * 1e3:.1f} to {last * 1e3:.1f} ms; the "
          f"measured force peaks at {t[np.argmax(te.g_N)] * 1e3:.1f} ms and is "
          f"{(te.g_N[k_last] - b_te) * 1e3:.0f} mN above baseline at the last stimulus; the "
          f"twitch model's sum there: {summed[k_last] * 1e3:.0f} mN")
    if args.trials:
        for p in sorted((args.data / "wl_duration_trials").glob("*.ddf")):
            rec, _ = trial(p)
            first = rig.identify([rec])
            res = first if first.ok else rig.identify([rec], allow_misfit=True)
            show((p.name,), res, not first.ok, first)
    if args.figure is not None:
        own_te = results[("tetanus",)].lever_fit
        joint = results[("twitch", "workloop")]
        panels = [
            ("twitch.ddf: the held-length model (rates, gain, delay; MISFIT, residual sd "
             f"{ft.residual_sd_N[0] * 1e3:.2g} mN)", as_lever_data(tw),
             [("model", ft.fitted_N[0], "C0-"),
              ("residual + baseline", tw.g_N - ft.fitted_N[0] + b_tw, "C3-")]),
            ("tetanus.ddf: the twitch's model summed over its stimuli, and its own MISFIT fit",
             dte, [("twitch model summed + baseline", summed + b_te, "C1--"),
                   ("own fit (MISFIT)", own_te.fitted_N[0], "C0-")]),
            ("workloop.ddf: twitch + workloop, one joint fit of all five (MISFIT)",
             joint.lever_data[1], [("model", joint.lever_fit.fitted_N[1], "C0-")]),
        ]
        draw(args.figure, panels)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

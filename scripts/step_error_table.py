"""docs/data/identify_step_error.json from a run of ``rig sweep studies/identify-step-error.toml``.

Usage::

    rig sweep studies/identify-step-error.toml --out /tmp/se --workers 1
    python scripts/step_error_table.py /tmp/se [--json docs/data/identify_step_error.json]
    python scripts/step_error_table.py /tmp/se7 --by muscle --json docs/data/identify_step_error_beyond.json

One row per noise level and parameter (ki, kp, B, C, beta and k = kp ki / (kp + ki)),
over the study's seeds: the bias and RMS of estimate / truth - 1 and the coverage of
rig identify's 95 % intervals with its Clopper-Pearson 95 % interval ("honest" when
that interval holds 0.95), with the rig's step error corrected (rig.identify.stepped),
beside the same for the uncorrected answer. The uncorrected value and interval are the
corrected ones times ``1 + diagnostics.step_error.relative_bias`` (k from ki and kp),
which is identify's uncorrected answer to within ``remaining_relative_change`` (~5e-7,
against intervals of ~1e-4). Every number comes from the sweep's own table
(results.parquet); nothing is simulated here.

``--by muscle`` (a study with a muscle axis, e.g. studies/identify-step-error-beyond.toml)
gives one row per muscle, noise level and parameter instead, and counts per muscle and
noise level every cell that was not answered with the correction (refused by identify's
adequacy rule, failed, or answered uncorrected) with its reason, so none is dropped
unseen; it also reports the standardised errors (log error over the interval's
half-width / 1.96: mean and spread) and the step error's size (mean ``relative_bias``).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from datetime import date
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))
from montecarlo_table import PARAMS, summary   # the Monte Carlo table's own definitions

BIAS = "diagnostics.step_error.relative_bias."


def _uncorrected_factor(g, name: str):
    """Per row, uncorrected / corrected for one parameter (module doc)."""
    if name != "k":
        return 1.0 + g[BIAS + ("beta" if name == "β" else name)]
    ki, kp = 1.0 + g[BIAS + "ki"], 1.0 + g[BIAS + "kp"]
    a = g["parameters.ki_g_per_mm.value"]
    b = g["parameters.kp_g_per_mm.value"]
    return (a * ki * b * kp / (a * ki + b * kp)) / (a * b / (a + b))


def main(argv=None) -> int:
    import pandas as pd
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="the sweep's DIR (results.parquet, spec.toml)")
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "identify_step_error.json"))
    ap.add_argument("--command", default="rig sweep studies/identify-step-error.toml "
                                          "--out /tmp/se --workers 1")
    ap.add_argument("--wall-s", type=float, default=None, help="the sweep's wall time, s")
    ap.add_argument("--commit", default=None, help="the commit the sweep ran (default HEAD)")
    ap.add_argument("--by", choices=("noise", "muscle"), default="noise",
                    help="rows per noise level (default) or per muscle and noise level")
    a = ap.parse_args(argv)
    d = Path(a.sweep)
    df = pd.read_parquet(d / "results.parquet")
    if a.by == "muscle":
        return by_muscle(df, d, a)
    good = df[(df["status"] == "ok") & (df["diagnostics.step_error.corrected"] == True)]  # noqa: E712
    rows, by_noise = [], {}
    for noise, g in good.groupby("noise", sort=False):
        by_noise[noise] = {}
        for name, key in PARAMS:
            s = summary(g, key)
            u = summary(g, key, _uncorrected_factor(g, name))
            by_noise[noise][key] = {"corrected": s, "uncorrected": u}
            rows.append([noise, name, s["n"], f"{s['bias_pct']:+.4f}", f"{s['rms_pct']:.4f}",
                         f"{s['covered']}/{s['n']} [{s['coverage_ci95'][0]:.3f}, "
                         f"{s['coverage_ci95'][1]:.3f}]",
                         "yes" if s["honest"] else "**no**",
                         f"{u['bias_pct']:+.4f}", f"{u['covered']}/{u['n']}"])
    import mujoco
    commit = a.commit or subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                        capture_output=True, text=True).stdout.strip()
    doc = {"command": a.command, "date": date.today().isoformat(), "commit": commit,
           "machine": (f"{platform.machine()}, 1 Dask worker (a shared 2-core machine), "
                       f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}"
                       + (f"; {a.wall_s:.0f} s wall" if a.wall_s else "")),
           "note": (f"{len(good)} of {len(df)} cells ok and corrected; each cell three 64 s "
                    "rig recordings of plantaris (--engine lti, dt 2e-5 s; ke 20, 150 g/mm "
                    "and isometric) and rig identify's frequency method."),
           "spec": (d / "spec.toml").read_text(), "by_noise": by_noise,
           "table": {"columns": ["noise", "parameter", "trials", "bias %", "RMS %",
                                 "covered [Clopper–Pearson 95 %]", "honest",
                                 "uncorrected bias %", "uncorrected covered"],
                     "rows": rows,
                     "caption": "Plantaris, the rig's step error corrected "
                                "(rig.identify.stepped); honest: the coverage's "
                                "interval holds 95 %. The uncorrected columns: the same "
                                "cells without the correction."}}
    Path(a.json).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    print(f"wrote {a.json} ({len(rows)} rows)")
    return 0


MUSCLE = ("ki", "kp", "B", "C", "beta")     # the sweep's muscle axis columns, paper units
STEP_KEYS = ("ki", "kp", "B", "C", "beta")


def _label(row) -> str:
    """A muscle's name in the table: its options as the study gave them (paper units)."""
    return ", ".join(f"{'β' if k == 'beta' else k} {float(row[k]):g}" for k in MUSCLE)


def _standardised(g, key: str) -> dict:
    """Mean and spread of log(value / truth) over the interval's half-width / 1.96."""
    import numpy as np
    v, t = g[f"parameters.{key}.value"], g[f"truth.{key}"]
    lo, hi = g[f"parameters.{key}.ci95.lo"], g[f"parameters.{key}.ci95.hi"]
    z = (np.log(v / t) / (np.log(hi / lo) / 2 / 1.96)).dropna().to_numpy()
    return {"mean": float(z.mean()), "std": float(z.std(ddof=1))} if len(z) > 1 else {}


def _not_answered(cells) -> dict:
    """Cells not answered with the correction, by what happened (none dropped unseen)."""
    out = {}
    for _, r in cells.iterrows():
        if r["status"] != "ok":
            what = f"{r['status']}: {str(r.get('error') or '')[:200]}"
        else:
            what = "ok, not corrected: " + str(r.get("diagnostics.step_error.reason") or "")
        out[what] = out.get(what, 0) + 1
    return out


def by_muscle(df, d: Path, a) -> int:
    """The table with one row per muscle, noise level and parameter (``--by muscle``)."""
    missing = [k for k in MUSCLE if k not in df.columns]
    if missing:
        print(f"--by muscle: {d / 'results.parquet'} has no muscle axis column "
              f"{', '.join(missing)}", file=sys.stderr)
        return 2
    df = df.assign(muscle=df.apply(_label, axis=1))
    corrected = (df["status"] == "ok") & (df["diagnostics.step_error.corrected"] == True)  # noqa: E712
    rows, groups = [], []
    for (muscle, noise), cells in df.groupby(["muscle", "noise"], sort=False):
        g = cells[corrected.loc[cells.index]]
        group = {"muscle": muscle, "noise": noise, "cells": len(cells),
                 "answered_corrected": len(g),
                 "not_answered_corrected": _not_answered(cells.drop(g.index)),
                 "step_error_mean_relative_bias_pct": {
                     k: 100 * float(g[BIAS + k].mean()) for k in STEP_KEYS},
                 "remaining_relative_change_max":
                     float(g["diagnostics.step_error.remaining_relative_change"].max()),
                 "parameters": {}}
        for name, key in PARAMS:
            s = summary(g, key)
            u = summary(g, key, _uncorrected_factor(g, name))
            group["parameters"][key] = {"corrected": s, "uncorrected": u,
                                        "standardised_error": _standardised(g, key)}
            rows.append([muscle, noise, name, f"{s['n']}/{len(cells)}",
                         f"{s['bias_pct']:+.4f}", f"{s['rms_pct']:.4f}",
                         f"{s['covered']}/{s['n']} [{s['coverage_ci95'][0]:.3f}, "
                         f"{s['coverage_ci95'][1]:.3f}]",
                         "yes" if s["honest"] else "**no**",
                         f"{u['bias_pct']:+.4f}", f"{u['covered']}/{u['n']}"])
        groups.append(group)
    pooled = {}                   # per noise level, the muscles together (a sharper test)
    for noise, g in df[corrected].groupby("noise", sort=False):
        pooled[noise] = {key: {"corrected": summary(g, key),
                               "uncorrected": summary(g, key, _uncorrected_factor(g, name))}
                         for name, key in PARAMS}
    import mujoco
    commit = a.commit or subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                        capture_output=True, text=True).stdout.strip()
    n_ok = int(corrected.sum())
    doc = {"command": a.command, "date": date.today().isoformat(), "commit": commit,
           "machine": (f"{platform.machine()}, 2 Dask workers (a shared 2-core machine), "
                       f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}"
                       + (f"; {a.wall_s:.0f} s wall" if a.wall_s else "")),
           "note": (f"{n_ok} of {len(df)} cells ok and corrected (the others are counted "
                    "per muscle in by_muscle[].not_answered_corrected); each cell three 64 s "
                    "rig recordings (--engine lti, dt 2e-5 s; ke 20, 150 g/mm and "
                    "isometric) and rig identify's frequency method."),
           "spec": (d / "spec.toml").read_text(), "by_muscle": groups,
           "pooled_over_muscles": pooled,
           "table": {"columns": ["muscle (g/mm, g·s/mm, g, 1/s)", "noise", "parameter",
                                 "answered / cells", "bias %", "RMS %",
                                 "covered [Clopper–Pearson 95 %]", "honest",
                                 "uncorrected bias %", "uncorrected covered"],
                     "rows": rows,
                     "caption": "Two muscles beyond plantaris, the rig's step error "
                                "corrected (rig.identify.stepped); honest: the coverage's "
                                "interval holds 95 %. Answered / cells: the cells answered "
                                "with the correction of those run. The uncorrected "
                                "columns: the same cells without the correction."}}
    Path(a.json).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    print(f"wrote {a.json} ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""docs/data/identify_montecarlo.json from a run of ``rig sweep studies/identify-montecarlo.toml``.

Usage::

    rig sweep studies/identify-montecarlo.toml --out /tmp/mc
    python scripts/montecarlo_table.py /tmp/mc [--json docs/data/identify_montecarlo.json]

One row per noise level and parameter (ki, kp, B, C, beta and k = kp ki / (kp + ki)),
pooled over the study's four muscles and its seeds: the bias and RMS of estimate /
truth - 1, and the coverage of rig identify's 95 % intervals with its Clopper-Pearson
95 % interval ("honest" when that interval holds 0.95). Every number comes from the
sweep's own table (results.parquet: the ``parameters.*`` and ``truth.*`` columns);
nothing is simulated here.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from datetime import date
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from rig.workflows.sweep.summary import clopper_pearson
PARAMS = (("ki", "ki_g_per_mm"), ("kp", "kp_g_per_mm"), ("B", "B_g_s_per_mm"), ("C", "C_g"),
          ("β", "beta_per_s"), ("k", "k_g_per_mm"))


def summary(g, key: str, factor=1.0) -> dict:
    """Bias, RMS (%), coverage and its interval of one parameter over the rows ``g``.

    ``factor`` scales the estimate and its interval first (per row or one number:
    scripts/step_error_table.py rebuilds the uncorrected answer with it).
    """
    v, t = g[f"parameters.{key}.value"] * factor, g[f"truth.{key}"]
    lo, hi = g[f"parameters.{key}.ci95.lo"] * factor, g[f"parameters.{key}.ci95.hi"] * factor
    ok = v.notna() & lo.notna() & hi.notna()
    rel = (v[ok] / t[ok] - 1.0).to_numpy()
    k = int(((lo[ok] <= t[ok]) & (t[ok] <= hi[ok])).sum())
    n = int(ok.sum())
    cp = clopper_pearson(k, n) if n else (None, None)
    return {"n": n, "covered": k, "bias_pct": 100 * float(rel.mean()) if n else None,
            "rms_pct": 100 * float(np.sqrt(np.mean(rel ** 2))) if n else None,
            "coverage": k / n if n else None, "coverage_ci95": list(cp),
            "honest": bool(n and cp[0] <= 0.95 <= cp[1])}


def main(argv=None) -> int:
    import pandas as pd
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="the sweep's DIR (results.parquet, spec.toml)")
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "identify_montecarlo.json"))
    ap.add_argument("--command",
                    default="rig sweep studies/identify-montecarlo.toml --out /tmp/mc")
    ap.add_argument("--wall-s", type=float, default=None, help="the sweep's wall time, s")
    a = ap.parse_args(argv)
    d = Path(a.sweep)
    df = pd.read_parquet(d / "results.parquet")
    good = df[df["status"] == "ok"]
    rows, by_noise = [], {}
    for noise, g in good.groupby("noise", sort=False):
        by_noise[noise] = {}
        for name, key in PARAMS:
            s = summary(g, key)
            by_noise[noise][key] = s
            lo, hi = s["coverage_ci95"]
            rows.append([noise, name, s["n"], f"{s['bias_pct']:+.3f}", f"{s['rms_pct']:.3f}",
                         f"{s['coverage']:.3f} [{lo:.3f}, {hi:.3f}]",
                         "yes" if s["honest"] else "**no**"])
    import mujoco
    doc = {"command": a.command, "date": date.today().isoformat(),
           "machine": (f"{platform.machine()}, 2 Dask workers, Python "
                       f"{platform.python_version()}, MuJoCo {mujoco.__version__}"
                       + (f"; {a.wall_s:.0f} s wall" if a.wall_s else "")),
           "note": (f"{len(good)} of {len(df)} cells ok; each cell six 64 s rig recordings "
                    "(--engine lti) and rig identify's frequency method."),
           "spec": (d / "spec.toml").read_text(), "by_noise": by_noise,
           "table": {"columns": ["noise", "parameter", "trials", "bias %", "RMS %",
                                 "coverage [Clopper–Pearson 95 %]", "honest"],
                     "rows": rows,
                     "caption": "Four muscles that are not presets pooled per noise level; "
                                "honest: the coverage's interval holds 95 %."}}
    Path(a.json).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    print(f"wrote {a.json} ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

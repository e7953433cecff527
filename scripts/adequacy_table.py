"""docs/data/adequacy_linear.json from a run of ``rig sweep studies/adequacy-linear.toml``.

Usage::

    rig sweep studies/adequacy-linear.toml --out /tmp/fa
    rig sweep studies/adequacy-linear-2.toml --out /tmp/fa2     # more seeds (optional)
    rig sweep studies/adequacy-linear-3.toml --out /tmp/fa3     # and more (optional)
    python scripts/adequacy_table.py /tmp/fa [/tmp/fa2 /tmp/fa3] [--json docs/data/adequacy_linear.json]

The adequacy rule's false alarms on linear muscles that are exactly the model (issue 21):
per muscle and noise level and in all, the cells rig identify refused (status not ok:
exit 1 whatever the reason) with the Clopper-Pearson 95 % interval of the rate, and the
reasons given. The issue's goal: the interval's upper end below 1 %. Every number comes
from the sweep's own table (results.parquet); nothing is simulated here.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from collections import Counter
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from rig.workflows.sweep.summary import clopper_pearson


def rate(g) -> dict:
    """Refused cells of ``g``, their rate and its Clopper-Pearson 95 % interval."""
    n = len(g)
    k = int((g["status"] != "ok").sum())
    lo, hi = clopper_pearson(k, n)
    return {"cells": n, "refused": k, "rate": k / n if n else None, "rate_ci95": [lo, hi],
            "upper_below_1pct": bool(hi < 0.01)}


def main(argv=None) -> int:
    import pandas as pd
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", nargs="+",
                    help="the sweeps' DIRs (results.parquet, spec.toml), their cells pooled")
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "adequacy_linear.json"))
    ap.add_argument("--command", default="rig sweep studies/adequacy-linear.toml --out /tmp/fa; "
                    "rig sweep studies/adequacy-linear-2.toml --out /tmp/fa2; "
                    "rig sweep studies/adequacy-linear-3.toml --out /tmp/fa3")
    ap.add_argument("--wall-s", type=float, default=None, help="the sweep's wall time, s")
    a = ap.parse_args(argv)
    dirs = [Path(x) for x in a.sweep]
    df = pd.concat([pd.read_parquet(d / "results.parquet") for d in dirs], ignore_index=True)
    import mujoco
    groups = []
    for (ki, beta, noise), g in df.groupby(["ki", "beta", "noise"], sort=True):
        groups.append({"muscle": f"ki {ki} g/mm, beta {beta} 1/s", "noise": noise, **rate(g)})
    reasons = Counter(str(e)[:200] for e in df.loc[df["status"] != "ok", "error"])
    # each test's p-values over the cells: at its level they are uniform (a share of 0.05
    # below 0.05), and the smallest against the rule's share of 1e-3
    tests = {}
    for name, col in (("lack_of_fit", "diagnostics.lack_of_fit.p_value"),
                      ("shared_beta", "diagnostics.shared_beta.p_value"),
                      ("joint_vs_free", "methods.freq.diagnostics.joint_vs_free.p_value"),
                      ("variants", "diagnostics.variant_score.p_value")):
        if col not in df:                 # a sweep from before the test
            continue
        p = df[col].dropna()
        tests[name] = {"cells": int(p.size), "min_p": float(p.min()),
                       "share_below_0.05": float((p < 0.05).mean()),
                       "median_p": float(p.median())}
    doc = {"command": a.command, "date": date.today().isoformat(),
           "machine": (f"{platform.machine()}, Python {platform.python_version()}, MuJoCo "
                       f"{mujoco.__version__}" + (f"; {a.wall_s:.0f} s wall" if a.wall_s
                                                  else "")),
           "note": ("Cells refused by rig identify (exit 1, any reason) on recordings of "
                    "linear muscles that are exactly the model (the rig's lti engine), with "
                    "the Clopper-Pearson 95 % interval of the rate; the adequacy rule's "
                    "family-wise level is 1e-3 (rig.identify.adequacy.rule.FAMILY_ALPHA)."),
           "spec": "\n".join((d / "spec.toml").read_text() for d in dirs),
           "total": rate(df), "groups": groups, "reasons": dict(reasons), "tests": tests}
    Path(a.json).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    t = doc["total"]
    print(f"wrote {a.json}: {t['refused']} of {t['cells']} refused, "
          f"95 % interval [{t['rate_ci95'][0]:.3g}, {t['rate_ci95'][1]:.3g}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

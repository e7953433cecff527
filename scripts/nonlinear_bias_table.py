"""docs/data/nonlinear_bias.json from a run of ``rig sweep studies/nonlinear-bias.toml``.

Usage::

    rig sweep studies/nonlinear-bias.toml --out /tmp/nl
    python scripts/nonlinear_bias_table.py /tmp/nl [--json docs/data/nonlinear_bias.json]

One row per point of the study (a variant at one strength, or the linear model): the
mean bias over its seeds of rig identify's ki, kp, B, C and beta and of the paper's
straight lines (ki, kp, B) against the linear muscle simulated (the ``truth.*``
columns), how many of identify's 95 % intervals (widened by the misfit, as
``--allow-misfit`` does) hold the truth, in how many of its cells rig identify would
exit 1 without ``--allow-misfit`` (its adequacy rule, ``diagnostics.misfit_rejected``:
docs/identify.md, "The adequacy rule"; or no answer), in how many it would answer
(exit 0) with an interval that misses the linear truth (the case the rule is for:
none is the goal), and how many reject one shared beta at the rule's level.
Every number is the sweep's own table (results.parquet); nothing is simulated here.
"""

from __future__ import annotations

import argparse
import json
import platform
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("ki2", "ki3", "kp2", "kp3", "B2", "B3", "fv-vmax", "act-max")
OFF = {"fv-vmax": "inf", "act-max": "inf"}
PARAMS = (("ki", "ki_g_per_mm"), ("kp", "kp_g_per_mm"), ("B", "B_g_s_per_mm"), ("C", "C_g"),
          ("beta", "beta_per_s"))
PAPER = (("ki", "ki_g_per_mm"), ("kp", "kp_g_per_mm"), ("B", "B_g_s_per_mm"))
#: the adequacy rule's share of its family-wise level 1e-3 for one test of eight (the study's
#: four loads: the joint lack of fit, four Eq. 8 fits, the nested test, shared beta, the
#: variants' score test; rig.identify.adequacy.rule)
SHARED_BETA_ALPHA = 1e-3 / 8


def _variant(row) -> tuple[str, str]:
    on = [(v, str(row[v])) for v in VARIANTS if str(row[v]) not in (OFF.get(v, "0"), "0.0")]
    return on[0] if on else ("linear", "–")


def _bias(g, col: str, truth: str) -> float | None:
    v = (g[col] / g[truth] - 1.0).dropna()
    return None if v.empty else round(100.0 * float(v.mean()), 1)


def rows(df) -> list[list]:
    out = []
    for _, g in df[df["status"] == "ok"].groupby("point", sort=True):
        name, value = _variant(g.iloc[0])
        p = g["diagnostics.lack_of_fit.p_value"]
        sb = g["diagnostics.shared_beta.p_value"]
        # identify's adequacy rule (diagnostics.misfit_rejected); no answer at all warns too
        rejected = g["diagnostics.misfit_rejected"].astype(bool)
        warned = rejected | ~g["diagnostics.ok"].astype(bool)
        missing = sum(~((g[f"parameters.{k}.ci95.lo"] <= g[f"truth.{k}"])
                        & (g[f"truth.{k}"] <= g[f"parameters.{k}.ci95.hi"]))
                      for _, k in PARAMS) > 0
        answered_missing = int((~warned & missing).sum())
        cover = sum(int(((g[f"parameters.{k}.ci95.lo"] <= g[f"truth.{k}"])
                         & (g[f"truth.{k}"] <= g[f"parameters.{k}.ci95.hi"])).sum())
                    for _, k in PARAMS)
        out.append([name, value]
                   + [_bias(g, f"parameters.{k}.value", f"truth.{k}") for _, k in PARAMS]
                   + [f"{cover} / {len(PARAMS) * len(g)}"]
                   + [_bias(g, f"paper_way.{k}.value", f"truth.{k}") for _, k in PAPER]
                   + [f"{int(warned.sum())} / {len(g)}", f"{answered_missing} / {len(g)}",
                      f"{float(p.median()):.2g}",
                      f"{int((sb < SHARED_BETA_ALPHA).sum())} / {int(sb.notna().sum())}"])
    return out


def main(argv=None) -> int:
    import pandas as pd
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="the sweep's DIR (results.parquet, spec.toml)")
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "nonlinear_bias.json"))
    ap.add_argument("--command", default="rig sweep studies/nonlinear-bias.toml --out /tmp/nl")
    ap.add_argument("--wall-s", type=float, default=None, help="the sweep's wall time, s")
    a = ap.parse_args(argv)
    d = Path(a.sweep)
    df = pd.read_parquet(d / "results.parquet")
    import mujoco
    n_ok = int((df["status"] == "ok").sum())
    doc = {"command": a.command, "date": date.today().isoformat(),
           "machine": (f"{platform.machine()}, 2 Dask workers, Python "
                       f"{platform.python_version()}, MuJoCo {mujoco.__version__}"
                       + (f"; {a.wall_s:.0f} s wall" if a.wall_s else "")),
           "note": (f"{n_ok} of {len(df)} cells ok. Bias: the mean over the point's seeds of "
                    "estimate / linear truth - 1 (plantaris), in %; identify refuses: cells "
                    "where rig identify without --allow-misfit exits 1 (its adequacy rule, "
                    "diagnostics.misfit_rejected, or no answer); answered, an interval "
                    "missing: cells it would answer (exit 0) with at least one of the five "
                    "95 % intervals excluding the linear truth; the joint model's median "
                    "lack-of-fit p; shared beta: cells where one beta for every load is "
                    f"rejected at the rule's share of its level ({SHARED_BETA_ALPHA:.3g})."),
           "spec": (d / "spec.toml").read_text(),
           "table": {"columns": ["variant", "value (paper units)"]
                     + [f"identify {n} %" for n, _ in PARAMS]
                     + ["intervals covering the truth"]
                     + [f"paper's way {n} %" for n, _ in PAPER]
                     + ["identify refuses (exit 1)", "answered, an interval missing",
                        "median joint p", "one beta rejected"],
                     "rows": rows(df),
                     "caption": "Each point: 4 seeds, four 16 s recordings (ke 10, 30, 100 "
                                "g/mm and isometric) at 1 % noise on MuJoCo; identify run "
                                "with --allow-misfit so that a misfit is a p-value, not an "
                                "exit 1."}}
    Path(a.json).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    print(f"wrote {a.json} ({len(doc['table']['rows'])} points)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

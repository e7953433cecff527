"""docs/data/open_questions.json from a run of ``rig reproduce --open-questions``.

Usage::

    rig reproduce --open-questions --out /tmp/oq
    python scripts/open_questions_table.py /tmp/oq/results.json [--json docs/data/open_questions.json]

The docs' table (docs/reproduce.md, ``{rig-table} open_questions``) is one row per
run: its ratios (measured / predicted low-frequency gain, with their 95 % intervals)
predicted from the exact Eq. (9) fit and from the paper's straight lines, the
measured gain over the simulated muscle's own linear gain, the exact fit's parameter
shift against the control, whether it reproduces the paper's pattern, and rig
identify's lack-of-fit p-value. Nothing is computed here but the text: every number
is the run's own (results.json's ``open_questions`` section, kept beside it without
the figure's curves).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from rig.output.reproduce.open_questions import lack_of_fit_text, ratio_text


def _shift(row: dict) -> str:
    sh = (row.get("parameter_bias_vs_truth") if row["variant"] is None
          else row.get("parameter_shift_vs_control")) or {}
    return ", ".join(f"{q} {100 * sh[q]:+.0f} %" for q in ("ki", "kp", "B", "C", "beta")
                     if sh.get(q) is not None) or "–"


def table(oq: dict) -> dict:
    """The generic docs table (``{"columns", "rows", "caption"}``) of one study."""
    runs = {}
    for r in oq["candidates"]:
        runs.setdefault(r["run"], {})[r["predicted_from"]] = r
    rows = []
    for ways in runs.values():
        ex, pw = ways["exact_fit"], ways["paper_way"]
        ml = ex.get("measured_over_linear_truth") or {}
        rows.append([ex["name"] + (" (control)" if ex["variant"] is None
                                   and "control" not in ex["name"] else ""),
                     "–" if ex["variant"] is None else f"`{ex['run']}`",
                     ratio_text(ex, "40", 3), ratio_text(ex, "1500", 3), ratio_text(pw, "40", 3),
                     ratio_text(pw, "1500", 3),
                     f"{ml['40']:.3f} / {ml['1500']:.3f}" if ml else "–", _shift(ex),
                     f"{'yes' if ex['reproduces_paper_pattern'] else 'no'} / "
                     f"{'yes' if pw['reproduces_paper_pattern'] else 'no'}", lack_of_fit_text(ex)])
    return {"columns": ["candidate", "option", "exact fit, 40 g", "exact fit, 1500 g",
                        "paper's way, 40 g", "paper's way, 1500 g",
                        "measured / linear gain, 40 g / 1500 g",
                        "exact fit's parameters vs control", "pattern (exact / paper)",
                        "lack-of-fit p"],
            "rows": rows,
            "caption": "The paper's pattern is 40 g below 1 and 1500 g above, each beyond "
                       "its interval. Lack-of-fit p: rig identify's test of the linear model "
                       "on the run's recordings with 1 % noise (the joint model's; where "
                       "the joint fit did not converge, the Eq. 8 fits'); bold where rig "
                       "identify exits 1 (any of its fits below p 0.001, or no joint fit): "
                       "the linear fit is not to be trusted."}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="results.json of rig reproduce --open-questions")
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "open_questions.json"))
    ap.add_argument("--command", default="rig reproduce --open-questions --out /tmp/oq",
                    help="the command that made RESULTS (for the table's source line)")
    ap.add_argument("--machine", default=None, help="the machine it ran on (default: this one)")
    ap.add_argument("--commit", default=None)
    a = ap.parse_args(argv)
    res = json.loads(Path(a.results).read_text())
    oq = res.get("open_questions")
    if oq is None:
        print(f"{a.results}: no open_questions section (was it run with --open-questions?)",
              file=sys.stderr)
        return 2
    import mujoco
    machine = a.machine or (f"{platform.machine()}, Python {platform.python_version()}, "
                            f"MuJoCo {mujoco.__version__}")
    doc = {"command": a.command, "date": date.today().isoformat(), "commit": a.commit,
           "machine": machine,
           "note": ("Ratios are measured / predicted low-frequency gain (0.5-2 Hz mean) with "
                    "the 95 % interval from the local polynomial estimate's per-bin "
                    "uncertainty; the control row's parameter column is its bias against the "
                    "simulated muscle, the others' the shift against the control's parameters "
                    "identified the same way (exact fit)."),
           "table": table(oq), **{k: v for k, v in oq.items() if k != "curves"}}
    Path(a.json).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    print(f"wrote {a.json} ({len(doc['table']['rows'])} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

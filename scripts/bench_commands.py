"""Wall time of whole commands, measured in one run (ratios are what counts here).

* ``rig reproduce`` (default protocol) with ``--dt auto`` against the fixed default
  dt: both must pass every check; the ratio of wall times is the speed-up.
* ``rig regress --quick`` and the full ``rig regress``.

Writes bench-results/commands.json and prints a Markdown table. Usage:

    python scripts/bench_commands.py [--quick-only]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(argv: list[str]) -> tuple[float, int, dict | None]:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "rig.cli", *argv, "--json", "--quiet"],
                           capture_output=True, text=True, cwd=d)
        wall = time.perf_counter() - t0
    try:
        out = json.loads(p.stdout)
    except json.JSONDecodeError:
        out = None
    return wall, p.returncode, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick-only", action="store_true",
                    help="the quick reproduce protocol and regress --quick only")
    a = ap.parse_args()
    q = ["--quick"] if a.quick_only else []
    rows, res = [], {"cpu_count": os.cpu_count()}
    with tempfile.TemporaryDirectory() as d:
        wf, cf, of = run(["reproduce", *q, "--out", f"{d}/fixed"])
        wa, ca, oa = run(["reproduce", *q, "--out", f"{d}/auto", "--dt", "auto"])
    res["reproduce"] = {"protocol": "quick" if a.quick_only else "default",
                        "fixed_wall_s": wf, "auto_wall_s": wa, "speedup": wf / wa,
                        "fixed_all_passed": bool(of and of["all_passed"]) and cf == 0,
                        "auto_all_passed": bool(oa and oa["all_passed"]) and ca == 0,
                        "auto_worst_predicted_error": oa and oa["predicted_max_rel_error"]["worst"],
                        "auto_dts_s": oa and sorted({c["dt_s"] for c in
                                                     oa["protocol"]["dt_s_per_condition"]})}
    rows.append(("rig reproduce, fixed dt 2e-5 s", f"{wf:.1f} s", "all checks passed"
                 if res["reproduce"]["fixed_all_passed"] else "FAILED"))
    rows.append(("rig reproduce --dt auto", f"{wa:.1f} s ({wf / wa:.2f}x faster)",
                 "all checks passed" if res["reproduce"]["auto_all_passed"] else "FAILED"))
    wq, cq, _ = run(["regress", "--quick"])
    res["regress_quick"] = {"wall_s": wq, "exit": cq}
    rows.append(("rig regress --quick", f"{wq:.1f} s", f"exit {cq}"))
    if not a.quick_only:
        wr, cr, _ = run(["regress"])
        res["regress_full"] = {"wall_s": wr, "exit": cr}
        rows.append(("rig regress (full matrix)", f"{wr:.1f} s", f"exit {cr}"))
    out = ROOT / "bench-results"
    out.mkdir(exist_ok=True)
    (out / "commands.json").write_text(json.dumps(res, indent=1) + "\n")
    print("| command | wall time | result |\n|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Write rig/analysis/lpm_null_table.py: null_spread's draws on every band size callers use.

Usage::

    python scripts/null_spread_table.py

For each size of :func:`rig.analysis.lpm_null.spread_bins`'s grid (16 to
4096 bins, four an octave), :func:`rig.analysis.lpm_null.draw_null_spread`
with the estimator's default windows and seed 0, written as a literal
(repr, every digit). tests/analysis/test_lpm_null.py holds the table to the
draws. Rerun it when the estimator's windows or the draws change.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rig.analysis.lpm_null import NULL_SPREAD_MAX_BINS, draw_null_spread, spread_bins

HEAD = '''"""The variance factor of :func:`rig.analysis.lpm_null.null_spread` on every band size
callers use (:func:`rig.analysis.lpm_null.spread_bins`'s grid), drawn once.

Written by ``python scripts/null_spread_table.py``
(:func:`rig.analysis.lpm_null.draw_null_spread`, the estimator's default windows, seed 0);
tests/analysis/test_lpm_null.py holds it to the draws. Do not edit by hand.
"""

#: Band size (bins) -> v (dimensionless).
NULL_SPREAD = {
'''


def sizes() -> list[int]:
    return sorted({spread_bins(n) for n in range(16, NULL_SPREAD_MAX_BINS + 1)})


def main() -> int:
    t0 = time.perf_counter()
    rows = [f"    {n}: {draw_null_spread(n)!r},\n" for n in sizes()]
    out = ROOT / "rig" / "analysis" / "lpm_null_table.py"
    out.write_text(HEAD + "".join(rows) + "}\n")
    print(f"wrote {out} ({len(rows)} sizes, {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

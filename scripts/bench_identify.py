"""Monte Carlo of rig identify: a thin wrapper over ``rig sweep studies/identify-montecarlo.toml``.

Usage::

    python scripts/bench_identify.py [--seeds N] [--quick] [--out bench-identify]
                                     [--workers N | --scheduler tcp://HOST:8786] [--resume]

The study (four muscles that are not presets x noise 1, 5, 20 % x seeds; each
cell six 64 s rig recordings, five springs and the isometric load, then
``rig identify --method both``) is ``studies/identify-montecarlo.toml``; this
script only changes its ``seeds`` (``--quick``: 1) and runs it. The bias, RMS
error and the coverage of every interval with its Clopper-Pearson interval are
in ``OUT/summary.md``; every trial is a row of ``OUT/results.parquet``. The
pool of processes this script used to run is now Dask's (``rig sweep``), so
the same study runs on a cluster with ``--scheduler``, and a run that was
stopped finishes with ``--resume``.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "identify-montecarlo.toml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None,
                    help="Monte Carlo repeats of every muscle and noise (default: the study's)")
    ap.add_argument("--quick", action="store_true", help="one seed (12 cells)")
    ap.add_argument("--out", default="bench-identify")
    ap.add_argument("--workers", default=None)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--resume", action="store_true")
    a = ap.parse_args(argv)
    seeds = 1 if a.quick else a.seeds
    text = STUDY.read_text()
    if seeds is not None:
        text, n = re.subn(r"(?m)^seeds = \d+$", f"seeds = {seeds}", text)
        assert n == 1, "the study has one 'seeds = N' line"
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    spec = out.parent / f".{out.name}.spec.toml"      # beside DIR: resume reads the same file
    spec.write_text(text)
    sys.path.insert(0, str(ROOT))
    from rig.cli import main as rig
    args = ["sweep", str(spec), "--out", str(out)]
    args += ["--workers", a.workers] if a.workers else []
    args += ["--scheduler", a.scheduler] if a.scheduler else []
    args += ["--resume"] if a.resume else []
    return rig(args)


if __name__ == "__main__":
    raise SystemExit(main())

"""docs/data/bench_sampled.json: the sampled model's time-domain recursion and the null table, timed.

Usage::

    python scripts/bench_sampled.py [--repeats 5] [--json docs/data/bench_sampled.json]

Ratios against a baseline in the same run (the machine's speed drifts; the ratio
does not):

* ``simulate``: :func:`rig.theory.sampled.simulate` of plantaris under each load
  (ke 20 g/mm, isometric, ke 66 g/mm with 300 g, ke 66 with D 3 g/s) over 16 s at
  the rig's 20 us step with 400 stimuli, its time-domain recursion
  (:mod:`rig.theory.modal`) against its DFT form (the recursion switched off);
  their largest difference relative to the force is reported beside it;
* ``identify``: :func:`rig.identify.identify` (freq) on three 16 s rig recordings
  (the drift muscle of tests/identify/test_identify_checks.py, ke 30, 150 g/mm and
  isometric, 5 % noise) with and without the recursion;
* ``null_spread``: :func:`rig.analysis.lpm_null.null_spread` read from its table
  against :func:`rig.analysis.lpm_null.draw_null_spread` (861 bins).

Each time is the best of ``--repeats`` runs (``time.perf_counter``).
"""

from __future__ import annotations

import argparse
import functools
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import rig
import rig.theory.sampled as sampled
from rig.theory.sampled import StimulusLayout, muscle_state_space

COMMAND = "python scripts/bench_sampled.py --repeats {repeats}"


def best(f, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return min(out)


def without_recursion(f):
    """Run ``f`` with simulate's time-domain recursion off (its DFT form)."""
    orig = sampled.modal_response
    sampled.modal_response = lambda *a, **k: None
    try:
        return f()
    finally:
        sampled.modal_response = orig


def bench_simulate(repeats: int) -> list:
    m = rig.preset("plantaris")
    n = 16 * 50000
    pos = np.sort(np.random.default_rng(1).integers(0, n, 400))
    lay = StimulusLayout(n, 2e-5, 1, pos)
    rows = []
    for name, load in (("ke 20", rig.Load.from_paper_units(ke=20)), ("isometric", rig.Load.isometric()),
                       ("ke 66, M 300 g", rig.Load.from_paper_units(ke=66, M=300)),
                       ("ke 66, D 3", rig.Load.from_paper_units(ke=66, D=3))):
        run = functools.partial(sampled.simulate, muscle_state_space(m, load), lay, 0.0)
        y, ref = run(), without_recursion(run)
        t_new = best(run, repeats)
        t_old = without_recursion(functools.partial(best, run, repeats))
        rows.append({"load": name, "recursion_s": t_new, "dft_s": t_old, "speedup": t_old / t_new,
                     "max_rel_difference": float(np.max(np.abs(y - ref)) / np.max(np.abs(ref)))})
    return rows


def bench_identify(repeats: int) -> dict:
    from rig.engines import simulate
    from rig.identify.api import as_input
    from rig.workflows.experiments import add_noise, response_condition
    m = rig.Muscle.from_paper_units(ki=260, kp=60, B=3, C=450, beta=12)
    loads = [rig.Load.from_paper_units(ke=30), rig.Load.from_paper_units(ke=150),
             rig.Load.isometric()]
    recs = []
    for i, ld in enumerate(loads):
        cond = response_condition(m, ld, duration_s=16.0, seed=11 + i, name=f"r{i}")
        recs.append(as_input(add_noise(simulate([cond], engine="lti")[0], 0.05, 11 + i)))
    a = rig.identify.identify(recs, nthread=1)
    b = without_recursion(lambda: rig.identify.identify(recs, nthread=1))
    same = all(a.parameters[n].value == b.parameters[n].value
               or abs(a.parameters[n].value / b.parameters[n].value - 1) < 1e-9
               for n in ("ki", "kp", "B", "C", "beta"))
    t_new = best(lambda: rig.identify.identify(recs, nthread=1), repeats)
    t_old = without_recursion(lambda: best(lambda: rig.identify.identify(recs, nthread=1),
                                           repeats))
    return {"recursion_s": t_new, "dft_s": t_old, "speedup": t_old / t_new,
            "same_answer_to_1e-9": bool(same)}


def bench_null(repeats: int) -> dict:
    from rig.analysis.lpm_null import draw_null_spread, null_spread
    null_spread(861)
    t_table = best(lambda: (null_spread.cache_clear(), null_spread(861)), repeats)
    t_draw = best(lambda: draw_null_spread(861), max(1, repeats // 2))
    return {"table_s": t_table, "draws_s": t_draw, "speedup": t_draw / t_table}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "bench_sampled.json"))
    args = ap.parse_args(argv)
    doc = {"what": __doc__.splitlines()[0], "command": COMMAND.format(repeats=args.repeats),
           "simulate": bench_simulate(args.repeats), "identify": bench_identify(args.repeats),
           "null_spread": bench_null(args.repeats), "rig_version": rig.__version__,
           "python": platform.python_version(), "machine": platform.machine()}
    for r in doc["simulate"]:
        print(f"simulate {r['load']}: {r['speedup']:.1f}x (difference {r['max_rel_difference']:.1e})")
    print(f"identify: {doc['identify']['speedup']:.2f}x; null_spread: the table read in "
          f"{doc['null_spread']['table_s'] * 1e6:.0f} us, the draws {doc['null_spread']['draws_s']:.2f} s")
    Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
    print("wrote", args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

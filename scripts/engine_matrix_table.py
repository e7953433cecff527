"""The MuJoCo version matrix: run one version's checks, then tabulate all of them.

Called by ``scripts/engine-matrix.sh``, once per MuJoCo version inside that
version's own virtual environment (``run``), then once to write the table
(``table``)::

    python scripts/engine_matrix_table.py run   --out DIR/results/VERSION
    python scripts/engine_matrix_table.py table --results DIR/results --out DIR

``run`` writes into its folder:

* ``regress.json``: the output of ``rig regress --quick --json`` (engine vs
  the exact discrete map, every cell). Where this checkout has no ``rig
  regress`` yet, a clearly labelled fallback takes its place: ``rig twitch
  --json`` on a fixed set of twitches per integrator (engine vs the paper's
  Eq. 7, which is *not* round-off: it holds the integration and node-mass
  error), with ``"source": "twitch-fallback"``.
* ``traces.npz`` and ``traces.json``: the transducer force of a fixed set of
  twitches (``TWITCHES`` x the integrators the rig builds), and the SHA-256 of
  each trace, to tell whether two MuJoCo versions give bit-identical results.

``table`` reads every version's folder and writes ``engine-matrix.md`` and
``engine-matrix.json``: version x integrator -> worst engine-vs-map error
(or the labelled fallback figure), failed cells, and whether the traces are
bit-identical to those of the other versions (versions with identical traces
share a group letter; otherwise the largest |difference| / peak against the
newest version).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

#: Twitches whose force traces are compared bit for bit across versions:
#: name -> (muscle in paper units or a preset name, load in paper units).
TWITCHES = {
    "plantaris isometric": ("plantaris", {"ke": "inf"}),
    "plantaris elastic ke=66": ("plantaris", {"ke": 66.0}),
    "plantaris damped ke=66 M=300g D=1": ("plantaris", {"ke": 66.0, "M": 300.0, "D": 1.0}),
    "stiff fast ke=3000 M=20g": ({"ki": 500.0, "kp": 200.0, "B": 9.0, "C": 1000.0,
                                  "beta": 40.0}, {"ke": 3000.0, "M": 20.0}),
}
#: Twitch record length, s.
TWITCH_S = 0.3


# --------------------------------------------------------------------------- run (one version)

def _rig_cli(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rig.cli", *args], capture_output=True,
                          text=True, env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL",
                                                                                      "osmesa")})


def _muscle_args(muscle) -> list[str]:
    if isinstance(muscle, str):
        return ["--muscle", muscle]
    return [a for k, v in muscle.items() for a in (f"--{k}", str(v))]


def _load_args(load: dict) -> list[str]:
    return [a for k, v in load.items() for a in (f"--{k}", str(v))]


def _integrators() -> list[str]:
    from rig.model import builder as model
    names = getattr(model, "ALL_INTEGRATORS", None) or model.INTEGRATORS
    return list(names)


def _regress_or_fallback() -> dict:
    proc = _rig_cli(["regress", "--quick", "--json", "--quiet"])
    if proc.returncode in (0, 1) and proc.stdout.strip().startswith("{"):
        out = json.loads(proc.stdout)
        out["source"] = "regress-quick"
        out["exit_status"] = proc.returncode
        return out
    # FALLBACK (until `rig regress` exists in this checkout): engine vs Eq. 7 on
    # a few twitches. These figures hold integration and node-mass error; they
    # are not the round-off check that regress makes.
    from rig.model import builder as model
    cells = []
    for integ in model.INTEGRATORS:          # those `rig twitch` accepts
        for name, (muscle, load) in TWITCHES.items():
            p = _rig_cli(["twitch", *_muscle_args(muscle), *_load_args(load), "--integrator", integ,
                          "--duration", str(TWITCH_S), "--json", "--quiet"])
            cell = {"case": name, "integrator": integ, "exit_status": p.returncode}
            if p.returncode == 0:
                cell["max_rel_error_eq7"] = json.loads(p.stdout)["max_rel_error"]
            else:
                cell["error"] = (p.stderr.strip().splitlines() or ["(no message)"])[-1]
            cells.append(cell)
    return {"source": "twitch-fallback", "regress_status": proc.returncode,
            "regress_stderr": proc.stderr.strip()[-500:], "cells": cells}


def _traces() -> tuple[dict, dict]:
    import numpy as np

    from rig.model.params import Load, Muscle, preset
    from rig.engines import Condition, simulate
    from rig.model.stimulus import single_stimulus

    def muscle_of(m):
        return preset(m) if isinstance(m, str) else Muscle.from_paper_units(**m)

    def load_of(d):
        return Load.isometric() if d.get("ke") == "inf" else Load.from_paper_units(**d)

    arrays, hashes = {}, {}
    for integ in _integrators():
        conds = [Condition(muscle_of(m), load_of(ld), single_stimulus(TWITCH_S), integrator=integ,
                           name=name) for name, (m, ld) in TWITCHES.items()]
        try:
            recs = simulate(conds)
        except Exception as exc:  # noqa: BLE001 - a version that cannot run this integrator
            hashes[integ] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        hashes[integ] = {}
        for name, rec in zip(TWITCHES, recs):
            g = np.ascontiguousarray(rec.g_N, dtype="<f8")
            arrays[f"{integ}/{name}"] = g
            hashes[integ][name] = hashlib.sha256(g.tobytes()).hexdigest()
    return arrays, hashes


def run(out: Path) -> int:
    import mujoco
    import numpy as np
    out.mkdir(parents=True, exist_ok=True)
    reg = _regress_or_fallback()
    reg["mujoco_version"] = mujoco.__version__
    (out / "regress.json").write_text(json.dumps(reg, indent=1))
    arrays, hashes = _traces()
    np.savez(out / "traces.npz", **arrays)
    (out / "traces.json").write_text(json.dumps({"mujoco_version": mujoco.__version__,
                                                 "twitch_s": TWITCH_S, "sha256": hashes},
                                                indent=1))
    print(f"engine-matrix: mujoco {mujoco.__version__}: {reg['source']}, "
          f"{sum(len(h) for h in hashes.values() if 'error' not in h)} traces", file=sys.stderr)
    return 0


# --------------------------------------------------------------------------- table (all versions)

def _vkey(v: str):
    return tuple(int(p) if p.isdigit() else p for p in v.replace("-", ".").split("."))


def _worst(reg: dict, integ: str) -> tuple[float | None, int, int]:
    """(worst figure, failed cells, cells run) of one integrator."""
    worst, failed, n = None, 0, 0
    key = "max_rel_error_discrete" if reg["source"] == "regress-quick" else "max_rel_error_eq7"
    for c in reg.get("cells", []):
        if c.get("integrator") != integ or c.get("skipped"):
            continue
        n += 1
        v = c.get(key)
        if reg["source"] == "regress-quick" and c.get("passed") is False:
            failed += 1
        if v is None:
            if reg["source"] != "regress-quick":
                failed += 1
            continue
        worst = v if worst is None else max(worst, v)
    return worst, failed, n


def table(results: Path, out: Path) -> int:
    import numpy as np
    versions = sorted((p.name for p in results.iterdir() if (p / "traces.json").exists()), key=_vkey)
    if not versions:
        print(f"engine-matrix: no results under {results}", file=sys.stderr)
        return 2
    regs = {v: json.loads((results / v / "regress.json").read_text()) for v in versions}
    hashes = {v: json.loads((results / v / "traces.json").read_text())["sha256"] for v in versions}
    traces = {v: dict(np.load(results / v / "traces.npz")) for v in versions}
    newest = versions[-1]
    integs = list(dict.fromkeys(i for v in versions for i in hashes[v]))
    rows = []
    for integ in integs:
        groups: dict[str, str] = {}
        for v in versions:
            h = hashes[v].get(integ, {})
            sig = "error" if "error" in h or not h else json.dumps(h, sort_keys=True)
            groups.setdefault(sig, chr(ord("A") + len(groups)))
        for v in versions:
            h = hashes[v].get(integ, {})
            sig = "error" if "error" in h or not h else json.dumps(h, sort_keys=True)
            diff = None
            if sig != "error":
                diffs = []
                for name in h:
                    a, b = traces[v].get(f"{integ}/{name}"), traces[newest].get(f"{integ}/{name}")
                    if a is not None and b is not None and a.shape == b.shape:
                        diffs.append(float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
                diff = max(diffs) if diffs else None
            worst, failed, n = _worst(regs[v], integ)
            rows.append({"mujoco_version": v, "integrator": integ, "source": regs[v]["source"],
                         "worst_error": worst, "cells": n, "failed_cells": failed,
                         "trace_group": groups[sig], "bit_identical_to_newest":
                             sig != "error" and h == hashes[newest].get(integ),
                         "max_rel_diff_vs_newest": diff,
                         "error": h.get("error") if isinstance(h, dict) else None})
    sources = sorted({r["source"] for r in rows})
    fig = ("worst engine-vs-map error (max_rel_error_discrete, fraction of the peak)"
           if sources == ["regress-quick"] else
           "worst figure: regress-quick = engine vs exact map; twitch-fallback = engine vs "
           "Eq. 7 (integration + node-mass error, NOT round-off)")
    doc = {"versions": versions, "newest": newest, "figure": fig, "twitches": list(TWITCHES),
           "twitch_s": TWITCH_S, "rows": rows}
    out.mkdir(parents=True, exist_ok=True)
    (out / "engine-matrix.json").write_text(json.dumps(doc, indent=1))
    md = [f"Figure: {fig}.", "",
          "Traces: transducer force of the twitches " + ", ".join(TWITCHES) +
          f" ({TWITCH_S:g} s each, default dt); versions with the same group letter give "
          f"bit-identical traces for that integrator; the last column is the largest "
          f"|difference| / peak against MuJoCo {newest}.", "",
          "| MuJoCo | integrator | source | worst error | cells (failed) | trace group | "
          f"max diff vs {newest} |", "|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["integrator"], _vkey(r["mujoco_version"]))):
        w = "n/a" if r["worst_error"] is None else f"{r['worst_error']:.1e}"
        d = "n/a" if r["max_rel_diff_vs_newest"] is None else (
            "0 (identical)" if r["bit_identical_to_newest"] else f"{r['max_rel_diff_vs_newest']:.1e}")
        md.append(f"| {r['mujoco_version']} | {r['integrator']} | {r['source']} | {w} | "
                  f"{r['cells']} ({r['failed_cells']}) | {r['trace_group']} | {d} |")
    (out / "engine-matrix.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("run", help="one version's checks (run inside its venv)")
    p.add_argument("--out", type=Path, required=True)
    p = sub.add_parser("table", help="the table over every version's results")
    p.add_argument("--results", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    if args.cmd == "run":
        return run(args.out)
    return table(args.results, args.out)


if __name__ == "__main__":
    sys.exit(main())

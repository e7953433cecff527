"""Clean rig recordings at low noise: does identify answer them, and why not (issue 21, s.2).

The grid of docs/studies.md ("Step-error correction beyond plantaris", the targeted
runs): for each row, three recordings made by ``rig response --engine lti`` (loads
ke 20 and 150 g/mm and the isometric clamp, one ``--seed``, the given duration, noise
and dt), then ``rig identify --json`` on the three. One line per row: the exit code,
the adequacy rule's tests (p-values; ``*`` rejected), the lack-of-fit p of the
continuous model where the rule ran on the stepped model's residual, and the first
reason (or the answer's largest |error| / half-width of its interval against the
truth the recordings were made with).

Usage::

    python scripts/step_error_adequacy_grid.py [--work /tmp/se-grid] [--rows NAME ...]

Recordings are kept under ``--work`` and reused (delete it to remake them).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

MUSCLES = {
    "plantaris": [],
    "stiff-fast": ["--ki", "500", "--kp", "200", "--B", "9", "--C", "1000", "--beta", "40"],
    "slow-soft": ["--ki", "100", "--kp", "30", "--B", "8", "--C", "200", "--beta", "5"],
}
#: (muscle, duration s, noise %, dt s): finding 1's runs and finding 2's noise-free ones.
ROWS = [
    ("stiff-fast", 64, "0.5", "2e-5"), ("stiff-fast", 16, "0.5", "2e-5"),
    ("stiff-fast", 16, "0.3", "2e-5"), ("stiff-fast", 16, "0.3", "1e-5"),
    ("stiff-fast", 16, "0.1", "2e-5"), ("stiff-fast", 16, "0.01", "2e-5"),
    ("stiff-fast", 16, "0", "2e-5"),
    ("plantaris", 16, "0.3", "2e-5"), ("plantaris", 16, "0.1", "2e-5"),
    ("plantaris", 16, "0.01", "2e-5"),
    ("slow-soft", 16, "0.1", "2e-5"), ("slow-soft", 16, "0.01", "2e-5"),
    ("slow-soft", 16, "0", "2e-5"), ("slow-soft", 16, "0", "1e-5"),
    ("slow-soft", 32, "0", "2e-5"), ("slow-soft", 64, "0", "2e-5"),
]
LOADS = ("20", "150", "inf")
NAMES = ("ki", "kp", "B", "C", "beta")


def _record(work: Path, muscle, dur, noise, dt, seed) -> list:
    d = work / f"{muscle}_{dur}s_{noise}pct_dt{dt}_s{seed}"
    files = []
    for ke in LOADS:
        out = d / f"ke{ke}"
        if not (out / "response.npz").exists():
            subprocess.run(["rig", "response", "--engine", "lti", *MUSCLES[muscle], "--ke", ke,
                            "--duration", str(dur), "--noise", f"{noise}%", "--seed", str(seed),
                            "--dt", dt, "--out", str(out), "--quiet"],
                           check=True, capture_output=True)
        files.append(str(out / "response.npz"))
    return files


def _line(files) -> str:
    p = subprocess.run(["rig", "identify", *files, "--json"], capture_output=True, text=True)
    try:
        d = json.loads(p.stdout)
    except json.JSONDecodeError:
        return f"rc {p.returncode}: {p.stderr.strip().splitlines()[-1]}"
    dg = d["diagnostics"]
    tests = " ".join(f"{t['name'].split(':')[0]}={t['p_value']:.2g}{'*' if t['rejected'] else ''}"
                     for t in dg["adequacy"]["tests"] if t["p_value"] is not None)
    se = dg.get("step_error") or {}
    cont = (se.get("continuous_adequacy") or {})
    cont_lof = next((t["p_value"] for t in cont.get("tests", []) if t["name"] == "lack_of_fit"),
                    None)
    bias = se.get("relative_bias") or {}
    head = (f"rc {p.returncode} | {tests}"
            + ("" if cont_lof is None else f" | continuous lof p {cont_lof:.2g}")
            + " | bias " + " ".join(f"{n} {100 * bias.get(n, 0.0):+.3f}%" for n in ("kp", "beta")))
    if p.returncode != 0:
        return head + " | " + (dg["adequacy"]["reasons"] or dg["messages"])[0][:110]
    truth = json.load(open(Path(files[0]).parent / "response.json"))
    worst = []
    for n in NAMES:
        est = next((v for k, v in d["parameters_si"].items() if k.split("_")[0] == n), None)
        t = _truth(truth, n)
        if est is None or t is None or not est.get("ci95"):
            continue
        lo, hi = est["ci95"]
        worst.append(abs(math.log(est["value"] / t)) / (math.log(hi / lo) / 2))
    return head + (f" | max |err|/half-width {max(worst):.2f}" if worst else "")


def _truth(meta, name):
    m = (meta.get("muscle_si") or meta.get("muscle") or {})
    return m.get(name)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/tmp/se-grid")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--rows", nargs="*", help="only rows whose muscle is named")
    args = ap.parse_args(argv)
    work = Path(args.work)
    for muscle, dur, noise, dt in ROWS:
        if args.rows and muscle not in args.rows:
            continue
        files = _record(work, muscle, dur, noise, dt, args.seed)
        print(f"{muscle:10s} {dur:3d} s {noise:>4s} % dt {dt}: {_line(files)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

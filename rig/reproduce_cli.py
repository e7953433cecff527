"""``rig reproduce``: the paper's Figs. 2-5, Table 1 and Partridge's experiment.

A thin layer over :func:`rig.reproduce.run_reproduction` and
:mod:`rig.reproduce_report`.
"""

from __future__ import annotations

import argparse

from .cli import (add_muscle_load_options, dumps, int_option, muscle_from_args, out_dir,
                  progress_for, sim_kwargs, write_json)
from .model import DEFAULT_DT


def cmd_reproduce(args) -> int:
    from . import reproduce as rp
    from .reproduce_report import write_figures, write_report
    muscle = muscle_from_args(args)
    kw = sim_kwargs(args)
    seed = int_option(args, "seed")
    d = out_dir(args)
    protocol = rp.QUICK if args.quick else rp.DEFAULT
    res = rp.run_reproduction(muscle, protocol, seed=seed, nthread=args.threads,
                              progress=progress_for(args, f"reproduce ({protocol.name})"), **kw)
    files = [write_json(d / "results.json", res), write_report(res, d)]
    files += write_figures(res, d)
    if args.json:
        print(dumps(res))
    else:
        f2, ex, f3 = res["fig2"], res["fig2_exact"], res["fig3"]
        print(f"reproduce ({protocol.name}): max alpha error "
              f"{100 * f2['max_abs_alpha_rel_error']:.3f} %; Eq. (9) fit B "
              f"{ex['B_g_s_per_mm']:.4g} g*s/mm, kp {ex['kp_g_per_mm']:.4g}, ki "
              f"{ex['ki_g_per_mm']:.4g} g/mm; paper's way B {f2['B_g_s_per_mm']:.4g}, kp "
              f"{f2['kp_g_per_mm']:.4g}, ki {f2['ki_g_per_mm']:.4g}; Fig. 3 k "
              f"{f3['k_g_per_mm']:.4g} g/mm, C {f3['C_g']:.4g} g; all checks passed: "
              f"{res['all_passed']}")
        for f in files:
            print(f"wrote {f}")
    return 0


def register(sub) -> None:
    """Add the ``reproduce`` sub-command to the ``rig`` parser."""
    p = sub.add_parser(
        "reproduce", help="reproduce the paper's Figs. 2-5, Table 1 and Partridge's experiment",
        description="Simulate the paper's experiments in one parallel run, estimate B, kp, ki, "
                    "C and k from the recordings (the paper's way and by an exact Eq. (9) fit), "
                    "and write results.json, report.md and one PNG per figure into --out.")
    add_muscle_load_options(p, load=False)
    g = p.add_argument_group("protocol and output")
    g.add_argument("--out", required=True, metavar="DIR",
                   help="folder for results.json, report.md and the PNGs (created if needed)")
    g.add_argument("--seed", default="0", metavar="N", help="seed of the trains (default 0)")
    g.add_argument("--quick", action="store_true",
                   help="shorter protocol (8 s trains, fewer springs and masses) for tests")
    g.add_argument("--dt", default=str(DEFAULT_DT), metavar="SECONDS",
                   help=f"timestep, s (default {DEFAULT_DT:g}; 0 < dt <= 0.001)")
    g.add_argument("--integrator", default="implicitfast", help=argparse.SUPPRESS)
    g.add_argument("--threads", type=int, default=None, metavar="N",
                   help="rollout threads (default: number of cores)")
    g.add_argument("--json", action="store_true", help="print the results as one JSON object")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_reproduce)

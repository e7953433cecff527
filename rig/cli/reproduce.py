"""``rig reproduce``: the paper's Figs. 2-5, Table 1 and Partridge's experiment.

A thin layer over :func:`rig.reproduce.run_reproduction` and its report.
"""

from __future__ import annotations

import argparse

from . import options as o
from .output import dumps, emit, output_set
from .run import OPTION_NAMES, check_size, progress_for


def register(sub) -> None:
    """Add the ``reproduce`` sub-command to the ``rig`` parser."""
    p = sub.add_parser(
        "reproduce", help="reproduce the paper's Figs. 2-5, Table 1 and Partridge's experiment",
        description="Simulate the paper's experiments in one parallel run, estimate B, kp, ki, "
                    "C and k from the recordings (the paper's way and by an exact Eq. (9) fit), "
                    "and write results.json, report.md and one PNG per figure into --out.")
    o.add_muscle_options(p)
    g = p.add_argument_group("protocol and output")
    g.add_argument("--seed", default="0", metavar="N", help="seed of the trains (default 0)")
    g.add_argument("--quick", action="store_true",
                   help="shorter protocol (8 s trains, fewer springs and masses) for tests")
    o.add_dt_option(g, auto=False)
    g.add_argument("--integrator", default="implicitfast", help=argparse.SUPPRESS)
    o.add_output_options(g, out_required=True,
                         out_help="folder for results.json, report.md and the PNGs (created "
                                  "if needed)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import reproduce as rp
    from ..experiments import analysis_average_steps
    from ..limits import check_engine_limits
    from ..reproduce_report import write_figures, write_report
    muscle = o.muscle_from_args(args)
    kw = o.sim_kwargs(args)
    engine = kw.pop("engine")
    if engine != "mujoco":
        kw["engine"] = engine
    if kw["integrator"] not in ("implicitfast", "implicit"):
        raise o.ParameterError(f"--integrator = {kw['integrator']!r} is not allowed; allowed: "
                               "implicitfast, implicit")
    seed = o.int_option(args, "--seed", low=0, high=2 ** 63 - 1)
    nthread = o.threads_option(args)
    protocol = rp.QUICK if args.quick else rp.DEFAULT
    loads = [ld for group in rp.protocol_loads(protocol).values() for ld in group]
    check_size(protocol.duration_s + 10.0, kw["dt"],
               average_steps=analysis_average_steps(kw["dt"]), rate_hz=protocol.rate_hz,
               n_conditions=len(loads))
    for ld in loads:
        check_engine_limits(muscle, ld, kw["dt"], names=OPTION_NAMES)
    with output_set(args.out, command="rig reproduce") as out:
        res = rp.run_reproduction(muscle, protocol, seed=seed, nthread=nthread,
                                  progress=progress_for(args, f"reproduce ({protocol.name})"),
                                  **kw)
        files = [out.write_json("results.json", res)]
        files += out.adopt([write_report(res, out.staging)])
        files += out.adopt(write_figures(res, out.staging))
        out.ready()
        if args.json:
            emit(dumps(res))
        else:
            f2, ex, f3 = res["fig2"], res["fig2_exact"], res["fig3"]
            lines = [f"reproduce ({protocol.name}): max alpha error "
                     f"{100 * f2['max_abs_alpha_rel_error']:.3f} %; Eq. (9) fit B "
                     f"{ex['B_g_s_per_mm']:.4g} g*s/mm, kp {ex['kp_g_per_mm']:.4g}, ki "
                     f"{ex['ki_g_per_mm']:.4g} g/mm; paper's way B {f2['B_g_s_per_mm']:.4g}, kp "
                     f"{f2['kp_g_per_mm']:.4g}, ki {f2['ki_g_per_mm']:.4g}; Fig. 3 k "
                     f"{f3['k_g_per_mm']:.4g} g/mm, C {f3['C_g']:.4g} g; all checks passed: "
                     f"{res['all_passed']}"]
            lines += [f"wrote {f}" for f in files]
            emit("\n".join(lines))
        out.commit()
    return 0

"""``rig regress``: the engine against the exact discrete map, to round-off (issue 8).

A thin layer over :func:`rig.workflows.regress.run_regress`: every cell is a twitch whose
engine trace must equal the exact map of the integrator's update within 1e-10
of the peak, and beside them the lever's cells (rig.workflows.regress_lever,
issue 22) to the same bound; baselines hold the error figures across MuJoCo
versions.
"""

from __future__ import annotations

from rig.errors import CheckFailed, ParameterError
from rig.cli import options as o
from rig.cli.output import OutputSet, dumps, emit, output_set, say
from rig.cli.run import progress_for

ENGINES = ("mujoco", "mjx", "lti")


def register(sub) -> None:
    p = sub.add_parser(
        "regress", help="regression-test the engine against the exact discrete map",
        description="Twitches over a matrix of muscles, loads, integrators and timesteps; each "
                    "cell's engine trace must equal the exact discrete map of the integrator's "
                    "update within 1e-10 of the peak (exit 1 otherwise). Reports the error vs "
                    "the paper's Eq. 7, the integration error alone and the observed order. "
                    "With the MuJoCo engine, the lever's cells too (a sine, a ramp and a random "
                    "length with a Poisson train, and force mode) against the lever's map.")
    p.add_argument("--quick", action="store_true",
                   help="a subset (4 cases x 4 integrators x 4 dts, 0.3 s twitches, and 20 "
                        "lever cells at the default step; < 1 min)")
    p.add_argument("--integrators", default=None, metavar="LIST",
                   help="comma list, lower case (default: implicitfast,implicit,euler,rk4)")
    p.add_argument("--engine", default="mujoco", choices=ENGINES,
                   help="engine under test (default mujoco; mjx needs the [mjx] extra)")
    p.add_argument("--save-baseline", metavar="FILE", default=None,
                   help="write every figure to FILE (JSON) for later --baseline runs")
    p.add_argument("--baseline", metavar="FILE", default=None,
                   help="compare with a saved baseline; exit 1 naming each cell that moved")
    o.add_output_options(p.add_argument_group("output"),
                         out_help="write regress.json, regress.md (tables) and convergence.png")
    p.set_defaults(func=run)


def integrators_option(args) -> list[str] | None:
    from rig.workflows.regress import REGRESS_INTEGRATORS
    if args.engine == "mjx":
        from rig.engines.mjx import MJX_INTEGRATORS
        REGRESS_INTEGRATORS = tuple(i for i in REGRESS_INTEGRATORS if i in MJX_INTEGRATORS)
        if args.integrators is None:
            return list(REGRESS_INTEGRATORS)
    if args.integrators is None:
        return None
    names = [n.strip() for n in str(args.integrators).split(",")]
    allowed = ", ".join(REGRESS_INTEGRATORS)
    if not names or any(n == "" for n in names):
        raise ParameterError(f"--integrators = {args.integrators!r} is not a comma list; "
                             f"allowed: names from {allowed}")
    for n in names:
        if n not in REGRESS_INTEGRATORS:
            raise ParameterError(f"--integrators = {args.integrators!r}: {n!r} is not an "
                                 f"integrator the exact map covers"
                                 + (" and MJX implements" if args.engine == "mjx" else "")
                                 + f"; allowed: {allowed} (lower case)")
    return list(dict.fromkeys(names))


def run(args) -> int:
    from rig.workflows.regress import run_regress
    from rig.output.regress_report import (
        baseline_notes,
        compare_baseline,
        load_baseline,
        markdown_table,
        plot_convergence,
    )
    integrators = integrators_option(args)
    nthread = o.threads_option(args)
    baseline = None
    if args.baseline is not None:
        try:
            baseline = load_baseline(args.baseline, engine=args.engine)
        except ParameterError as exc:
            raise ParameterError(f"--baseline: {exc}") from None
        except (OSError, ValueError) as exc:
            raise ParameterError(f"--baseline = {args.baseline!r} cannot be read ({exc})") from None
    saver = (OutputSet(args.save_baseline, option="--save-baseline", kind="file",
                       command="rig regress") if args.save_baseline else None)
    with output_set(args.out, command="rig regress") as out:
        if saver is not None:
            saver.open()
        try:
            rep = run_regress(quick=args.quick, integrators=integrators, engine=args.engine,
                              nthread=nthread, progress=progress_for(args, "regress"))
            problems = [] if baseline is None else compare_baseline(rep, baseline)
            notes = [] if baseline is None else baseline_notes(rep, baseline)
            d = rep.to_dict()
            d["baseline"] = None if baseline is None else {"file": args.baseline,
                                                           "problems": problems,
                                                           "notes": notes}
            if out.staging is not None:
                d["files"] = [str(out.final(n)) for n in ("regress.json", "regress.md",
                                                          "convergence.png")]
                out.write_json("regress.json", d)
                out.write_bytes("regress.md", markdown_table(rep).encode())
                out.write_with("convergence.png", lambda p: plot_convergence(rep, p))
            if saver is not None and rep.passed:
                from rig.output.regress_report import save_baseline
                saver.write_with(None, lambda p: save_baseline(rep, p))
            out.ready()
            if saver is not None and rep.passed:
                saver.ready()
            if args.json:
                emit(dumps(d))
            elif not args.quiet or not rep.passed or problems:
                emit(_summary(rep, problems, d.get("files", []), saver))
            if out.staging is not None:
                out.commit()
            if saver is not None and rep.passed:
                saver.commit()
        finally:
            if saver is not None:
                saver.discard()
    for c in rep.failed_cells:
        lever = "lever cell " if hasattr(c, "mode") else ""
        say(f"rig regress: FAILED {lever}{c.case} {c.integrator} dt={c.dt_s:g} s: "
            f"engine vs map {c.max_rel_error_discrete!r}" + (f" ({c.note})" if getattr(c, "note", None) else ""))
    for msg in problems:
        say(f"rig regress: baseline: {msg}")
    for msg in notes:
        say(f"rig regress: baseline: note: {msg}")
    if not rep.passed:
        raise CheckFailed(f"{len(rep.failed_cells)} cell(s) failed"
                          + ("; no baseline was written" if saver is not None else ""))
    if problems:
        raise CheckFailed(f"{len(problems)} figure(s) moved from the baseline {args.baseline!r}")
    return 0


def _summary(rep, problems, files, saver) -> str:
    worst = rep.worst_discrete()
    ran = sum(1 for c in rep.cells if c.skipped is None)
    lines = [f"regress ({rep.engine}, MuJoCo {rep.mujoco_version}): {ran} cells ran, "
             f"{len(rep.cells) - ran} skipped, {len(rep.failed_cells)} failed; worst engine vs "
             "map: " + ", ".join(f"{k} {v:.2g}" for k, v in worst.items())]
    for od in rep.orders:
        if od.observed_order is not None:
            lines.append(f"  order {od.case} {od.integrator}: {od.observed_order:.3f}")
    if rep.lever_cells:
        bad = sum(1 for c in rep.lever_cells if not c.passed)
        lines.append(f"lever: {len(rep.lever_cells)} cells ran, {bad} failed; worst engine vs "
                     "map: " + ", ".join(f"{k} {v:.2g}"
                                         for k, v in rep.worst_lever_discrete().items()))
    else:
        lines.append("lever: no cells ran (the lever runs on MuJoCo, implicitfast or implicit)")
    if problems:
        lines.append(f"baseline: {len(problems)} figure(s) moved")
    elif saver is None:
        pass
    lines.append("regress: " + ("PASSED" if rep.passed and not problems else "FAILED"))
    if saver is not None and rep.passed:
        lines.append(f"wrote {saver.final()}")
    lines += [f"wrote {f}" for f in files]
    return "\n".join(lines)

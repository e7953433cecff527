"""``rig reproduce``: the paper's Figs. 2-5, Table 1 and Partridge's experiment.

A thin layer over :func:`rig.workflows.reproduce.run_reproduction` and its report.
"""

from __future__ import annotations

import argparse

from rig.cli import options as o
from rig.errors import CheckFailed
from rig.cli.output import FORMAT_VERSION, dumps, emit, output_set
from rig.cli.run import progress_for
from rig.model.limits import check_run_size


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
    g.add_argument("--open-questions", action="store_true",
                   help="also put the paper's open question to the rig: Fig. 4's low-frequency "
                        "gains against the linear prediction, with each candidate cause "
                        "(pulley friction, series and parallel stiffening, nonlinear dashpot, "
                        "force-velocity, saturation) switched on at a few strengths; writes "
                        "open-questions.md and fig4-candidates.png (about 15 min; with --quick "
                        "one strength each)")
    o.add_dt_option(g)
    g.add_argument("--integrator", default="implicitfast", help=argparse.SUPPRESS)
    o.add_output_options(g, out_required=True,
                         out_help="folder for results.json, report.md and the PNGs (created "
                                  "if needed)")
    p.set_defaults(func=run)


def run(args) -> int:
    from rig.workflows import reproduce as rp
    from rig.workflows.experiments import load_label
    from rig.model.limits import check_engine_limits
    from rig.output.reproduce import write_figures, write_report
    muscle = o.muscle_from_args(args)
    nl = o.nonlinearity_from_args(args)
    kw = o.sim_kwargs(args)
    if kw["integrator"] not in ("implicitfast", "implicit"):
        raise o.ParameterError(f"--integrator = {kw['integrator']!r} is not allowed; allowed: "
                               "implicitfast, implicit")
    if args.open_questions:
        _check_open_questions(nl, kw)
    seed = o.int_option(args, "--seed", low=0, high=2 ** 63 - 1)
    nthread = o.threads_option(args)
    protocol = rp.QUICK if args.quick else rp.DEFAULT
    loads = [ld for group in rp.protocol_loads(protocol).values() for ld in group]
    check_run_size(protocol.duration_s + 10.0, 1e-3, rate_hz=protocol.rate_hz,
               n_conditions=len(loads))   # responses are logged at 1 ms whatever the step
    chosen = _chosen_dt(args, muscle, kw["dt"], kw["integrator"], nl)
    predicted = []
    for ld in loads:
        dt, err = chosen(ld)
        check_engine_limits(muscle, ld, dt, integrator=kw["integrator"])
        predicted.append({"load": load_label(ld), "dt_s": dt, "predicted_max_rel_error": err})
    if args.open_questions:
        oq_candidates = rp.QUICK_CANDIDATES if args.quick else rp.CANDIDATES
        oq_protocol = rp.open_questions_protocol(protocol)
        n_oq = sum(len(c.strengths) for c in oq_candidates) + 1
        check_run_size(oq_protocol.duration_s + 10.0, 1e-3, rate_hz=protocol.rate_hz,
                   n_conditions=n_oq * (len(rp.protocol_loads(protocol)["sweep"]) + 3))
    if kw["dt"] == "auto":
        kw["dt"] = lambda ld: chosen(ld)[0]
    with output_set(args.out, command="rig reproduce") as out:
        res = rp.run_reproduction(muscle, protocol, seed=seed, nthread=nthread,
                                  progress=progress_for(args, f"reproduce ({protocol.name})"),
                                  nonlinearity=nl, **kw)
        errs = [p["predicted_max_rel_error"] for p in predicted]
        res = {"format_version": FORMAT_VERSION, **res,
               "predicted_max_rel_error": {
                   "worst": None if None in errs else max(errs),
                   "per_condition": predicted},
               "max_error": o.percent_option(args, "--max-error")}
        if not nl.is_linear:
            res["nonlinearity"] = _variants_dict(nl, muscle, loads, chosen)
        if args.open_questions:
            res["open_questions"] = rp.run_open_questions(
                muscle, protocol, oq_candidates, seed=seed, nthread=nthread,
                progress=progress_for(args, f"open questions ({protocol.name})"), **kw)
        files = [out.write_json("results.json", res)]
        files += out.adopt([write_report(res, out.staging)])
        files += out.adopt(write_figures(res, out.staging))
        if args.open_questions:
            from rig.output.reproduce.open_questions import write_open_questions
            files += out.adopt(write_open_questions(res, out.staging))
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
            if args.open_questions:
                lines.append("open questions: " + res["open_questions"]["verdict"]["text"])
            lines += [f"wrote {f}" for f in files]
            emit("\n".join(lines))
        out.commit()
    if not res["all_passed"] and nl.is_linear:   # a variant's muscle is not the linear "truth"
        failed = [k for k, v in (res.get("checks") or {}).items()
                  if isinstance(v, dict) and v.get("passed") is False]
        raise CheckFailed("a reproduction check failed" + (f": {', '.join(failed)}" if failed else "")
                          + f" (the outputs are in {args.out!r}; see report.md)")
    return 0


def _check_open_questions(nl, kw) -> None:
    """Refuse, before any work, what --open-questions cannot run (exit 2)."""
    if not nl.is_linear:
        raise o.ParameterError(f"{nl.options()} cannot be given with --open-questions: the "
                               "study switches each candidate on itself; allowed: no variant "
                               "options with --open-questions")
    if kw["dt"] == "auto":
        raise o.ParameterError("--dt auto is not allowed with --open-questions: it chooses the "
                               "step by the linear model's error, which a variant does not "
                               "have; allowed: --dt in s (default 2e-05)")
    if kw["engine"] != "mujoco":
        raise o.ParameterError(f"--engine = {kw['engine']!r} is not allowed with "
                               "--open-questions: lti runs the linear model only and mjx "
                               "ignores the tendon polynomials; allowed: --engine mujoco")


def _chosen_dt(args, muscle, dt, integrator: str, nl=None):
    """``load -> (dt_s, predicted error)``: --dt auto per load, or the fixed --dt checked
    against --max-error (rig.theory.predict.resolve_dt), cached per load (None with a variant)."""
    from rig.theory.predict import resolve_dt
    cache: dict = {}
    max_error = o.percent_option(args, "--max-error")

    def chosen(load):
        key = (load.ke, load.M, load.D)
        if key not in cache:
            p = resolve_dt(muscle, load, dt, integrator, max_error=max_error,
                           nonlinearity=None if nl is None else nl.for_load(load))
            cache[key] = (p.dt_s, p.predicted_max_rel_error)
        return cache[key]
    return chosen


def _variants_dict(nl, muscle, loads, chosen) -> dict:
    """The variants of the run; friction's creep per load mass (friction acts on M > 0 only)."""
    from rig.model.builder import friction_creep
    from rig.theory.predict import nonlinear_reason
    d = {**nl.to_dict(), "predicted_max_rel_error_reason": nonlinear_reason(nl),
         "checks_note": "the checks compare the estimates with the linear muscle's parameters, "
                        "which a nonlinear muscle does not have: they are reported, and a "
                        "failed one does not make the command exit 1"}
    if nl.friction:
        seen, creep = set(), []
        for ld in loads:
            if ld.M > 0 and not ld.is_isometric and ld.M not in seen:
                seen.add(ld.M)
                creep.append(friction_creep(nl, muscle, ld, chosen(ld)[0]))
        d["friction_creep"] = creep
        d["friction_applies_to"] = "loads with a mass (M > 0): the pulley moves only with one"
    return d

"""``rig twitch``: one stimulus at t = 0 against the closed form (Eq. 7)."""

from __future__ import annotations

from rig.cli import options as o
from rig.cli.output import FORMAT_VERSION, dumps, emit, output_set
from rig.cli.provenance import stamped
from rig.cli.run import (
    add_format_option,
    check_condition,
    progress_for,
    recording_format,
    resolve_dt,
)


def register(sub) -> None:
    from rig.workflows.experiments import TWITCH_DURATION_S
    t = sub.add_parser("twitch", help="simulate one twitch and compare it with Eq. (7)",
                       description="Simulate the response to one stimulus at t = 0 and compare "
                                   "the transducer force with the closed form (Eq. 7).")
    o.add_muscle_load_options(t)
    o.add_sim_options(t, duration=TWITCH_DURATION_S)
    t.add_argument("--every", default="5", metavar="N",
                   help="JSON arrays keep every N-th step (default 5 = 0.1 ms at the default dt)")
    add_format_option(t)
    t.set_defaults(func=run)


def run(args) -> int:
    from rig.workflows.experiments import run_twitch, twitch_condition
    from rig.output.plots import plot_twitch
    from rig.theory.predict import nonlinear_reason
    muscle, load = o.muscle_from_args(args), o.load_from_args(args)
    nl = o.nonlinearity_from_args(args)
    kw = o.sim_kwargs(args)
    duration = o.time_option(args, "--duration")
    kw["dt"], predicted = resolve_dt(args, muscle, load, kw["dt"], kw["integrator"],
                                     duration_s=duration, nonlinearity=nl)
    kw["nonlinearity"] = nl
    engine = kw.pop("engine")
    every = o.int_option(args, "--every", low=1)
    nthread = o.threads_option(args)
    fmt = recording_format(args)
    check_condition(twitch_condition(muscle, load, duration_s=duration, **kw), args)
    with output_set(args.out, command="rig twitch") as out:
        res = run_twitch(muscle, load, duration_s=duration, nthread=nthread, engine=engine,
                         progress=progress_for(args, "twitch"), **kw)
        d = {"format_version": FORMAT_VERSION, **res.to_dict(every=every),
             "predicted_max_rel_error": predicted,
             "max_error": o.percent_option(args, "--max-error")}
        if nonlinear_reason(nl):
            d["predicted_max_rel_error_reason"] = nonlinear_reason(nl)
        if out.staging is not None:
            d["files"] = [str(out.final(n)) for n in ("twitch.json", "twitch.png", f"twitch.{fmt}")]
            out.write_json("twitch.json", d)
            out.write_with("twitch.png", lambda p: plot_twitch(res, p))
            out.write_with(f"twitch.{fmt}", lambda p: stamped(res.recording).save(p, format=fmt))
        out.ready()       # every target checked before the result is printed
        if args.json:
            emit(dumps(d))
        else:
            per = d["oscillation_period_s"]
            lines = [f"twitch, {d['load']}: peak {d['peak_force_N']:.5g} N at "
                     f"{1e3 * d['time_to_peak_s']:.2f} ms; oscillation period "
                     f"{'none' if per is None else f'{1e3 * per:.2f} ms'}; max error vs closed "
                     f"form {100 * d['max_rel_error']:.3f} % of peak (vs the node-mass network "
                     f"{100 * d['max_rel_error_network']:.3f} %)"]
            if not nl.is_linear:
                lines = [f"twitch, {d['load']}, {nl.options()} on: peak "
                         f"{d['peak_force_N']:.5g} N at {1e3 * d['time_to_peak_s']:.2f} ms; "
                         f"oscillation period {'none' if per is None else f'{1e3 * per:.2f} ms'}"
                         f"; differs from the linear closed form (Eq. 7) by "
                         f"{100 * d['max_rel_error']:.3f} % of its peak"]
            lines += [f"wrote {f}" for f in d.get("files", [])]
            emit("\n".join(lines))
        if out.staging is not None:
            out.commit()
    return 0

"""``rig verify``: the engine against the closed form over a matrix of loads."""

from __future__ import annotations

from rig.cli import options as o
from rig.cli.output import FORMAT_VERSION, dumps, emit, output_set
from rig.cli.run import progress_for


def register(sub) -> None:
    from rig.workflows.experiments import RESPONSE_DURATION_S
    v = sub.add_parser("verify", help="engine vs closed form over a matrix of loads",
                       description="Twitches and random-train responses for isometric, elastic, "
                                   "inertial and damped loads against the closed form; exits 1 "
                                   "when a case is out of tolerance.")
    o.add_muscle_options(v)
    o.add_sim_options(v, duration=RESPONSE_DURATION_S, auto_dt=False)
    o.add_train_options(v)
    v.set_defaults(func=run)


def run(args) -> int:
    from rig.errors import CheckFailed
    from rig.workflows.experiments import analysis_average_steps, default_tail_s
    from rig.model.limits import check_engine_limits, check_run_size
    from rig.workflows.verify import run_verify, verify_loads
    muscle = o.muscle_from_args(args)
    nl = o.nonlinearity_from_args(args)
    if not nl.is_linear:
        raise o.ParameterError(
            f"{nl.options()}: rig verify holds the engine to the closed form of the linear "
            "model, and a variant has none; allowed: no variant here (rig twitch, response, "
            "reproduce and render run them; tests/theory/test_reference.py checks them against "
            "an independent solution)")
    kw = {**o.sim_kwargs(args), **o.train_kwargs(args)}
    nthread = o.threads_option(args)
    loads = verify_loads()
    tail = max(kw["tail_s"] or default_tail_s(muscle, ld) for _, ld in loads)
    check_run_size(kw["duration_s"] + tail, kw["dt"], average_steps=analysis_average_steps(kw["dt"]),
               rate_hz=kw["rate_hz"], n_conditions=len(loads))
    for _, ld in loads:
        # a Poisson train at <= 1000/s puts at most a few stimuli on one step
        check_engine_limits(muscle, ld, kw["dt"], max_stimuli_per_step=1)
    with output_set(args.out, command="rig verify") as out:
        rep = run_verify(muscle, nthread=nthread, progress=progress_for(args, "verify"), **kw)
        d = {"format_version": FORMAT_VERSION, **rep.to_dict()}
        if out.staging is not None:
            d["files"] = [str(out.final("verify.json"))]
            out.write_json("verify.json", d)
        out.ready()
        emit(dumps(d) if args.json else "\n".join([rep.table()]
                                                  + [f"wrote {f}" for f in d.get("files", [])]))
        if out.staging is not None:
            out.commit()
    if not rep.passed:
        raise CheckFailed("a case is out of tolerance (see the table)")
    return 0

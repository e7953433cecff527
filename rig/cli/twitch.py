"""``rig twitch``: one stimulus at t = 0 against the closed form (Eq. 7)."""

from __future__ import annotations

from rig.cli import options as o
from rig.cli.run import add_format_option, progress_for, run_and_write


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


def library_kwargs(args) -> dict:
    """The parsed options as :func:`rig.twitch`'s keyword arguments (SI, validated)."""
    return {"muscle": o.muscle_from_args(args), "load": o.load_from_args(args),
            "nonlinearity": o.nonlinearity_from_args(args), **o.sim_kwargs(args),
            "duration_s": o.time_option(args, "--duration"),
            "nthread": o.threads_option(args),
            "max_error": o.percent_option(args, "--max-error"),
            "progress": progress_for(args, "twitch")}


def _line(d: dict, nl) -> str:
    per = d["oscillation_period_s"]
    period = "none" if per is None else f"{1e3 * per:.2f} ms"
    head = f"twitch, {d['load']}: peak {d['peak_force_N']:.5g} N at " \
           f"{1e3 * d['time_to_peak_s']:.2f} ms; oscillation period {period}"
    if not nl.is_linear:
        return (f"twitch, {d['load']}, {nl.options()} on: peak {d['peak_force_N']:.5g} N at "
                f"{1e3 * d['time_to_peak_s']:.2f} ms; oscillation period {period}; differs "
                f"from the linear closed form (Eq. 7) by {100 * d['max_rel_error']:.3f} % of "
                "its peak")
    return (f"{head}; max error vs closed form {100 * d['max_rel_error']:.3f} % of peak (vs the "
            f"node-mass network {100 * d['max_rel_error_network']:.3f} %)")


def run(args) -> int:
    from rig.output.plots import plot_twitch
    from rig.workflows.prepared import prepare_twitch
    kw = library_kwargs(args)
    every = o.int_option(args, "--every", low=1)
    prepared = prepare_twitch(**kw)
    nl = prepared.condition.nonlinearity
    return run_and_write(args, prepared, command="twitch",
                         document=lambda res: res.to_dict(every=every),
                         figures={"twitch.png": plot_twitch},
                         line=lambda d, res: _line(d, nl))

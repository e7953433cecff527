"""``rig response``: frequency response to a Poisson train, fitted with Eq. (8)."""

from __future__ import annotations

from rig.cli import options as o
from rig.cli.run import add_format_option, progress_for, run_and_write


def register(sub) -> None:
    from rig.workflows.experiments import RESPONSE_DURATION_S
    r = sub.add_parser("response", help="frequency response to a Poisson train vs Eq. (7)",
                       description="Drive the muscle with a Poisson train, estimate the frequency "
                                   "response (H1) of the transducer force, fit Eq. (8).")
    o.add_muscle_load_options(r)
    o.add_sim_options(r, duration=RESPONSE_DURATION_S)
    o.add_train_options(r)
    o.add_periodic_options(r)
    r.add_argument("--noise", default="0%", metavar="PERCENT",
                   help="white Gaussian noise on the transducer force, a percent of the std of "
                        "the noise-free force over the train (default 0%%; its stream is "
                        "derived from --seed and the load, so two loads never share noise)")
    r.add_argument("--noise-seed", default=None, metavar="N",
                   help="seed of the noise stream instead of the one derived from --seed and "
                        "the load (an integer >= 0)")
    add_format_option(r)
    r.set_defaults(func=run)


def library_kwargs(args) -> dict:
    """The parsed options as :func:`rig.response`'s keyword arguments (SI, validated)."""
    return {"muscle": o.muscle_from_args(args), "load": o.load_from_args(args),
            **o.sim_kwargs(args), **o.train_kwargs(args),
            "nthread": o.threads_option(args),
            "noise_fraction": o.percent_option(args, "--noise", allow_zero=True),
            "noise_seed": (None if args.noise_seed is None
                           else o.int_option(args, "--noise-seed", low=0, high=2 ** 63 - 1)),
            "nonlinearity": o.nonlinearity_from_args(args),
            "max_error": o.percent_option(args, "--max-error"),
            **o.periodic_option(args),
            "progress": progress_for(args, "response")}


def _line(d: dict, res) -> str:
    fit = ("no second-order fit (load has mass or damping)" if d["alpha_fit_per_s"] is None
           else f"fit: alpha {d['alpha_fit_per_s']:.3f} 1/s, beta "
                f"{d['beta_fit_per_s']:.3f} 1/s, G0 {d['G0_fit']:.5g} N*s/impulse")
    gain, phase = d["max_gain_rel_error"], d["max_phase_error_deg"]
    gain = "-" if gain is None else f"{100 * gain:.3f} %"
    phase = "-" if phase is None else f"{phase:.3f} deg"
    return (f"response, {d['load']}: {fit}; vs closed form 0.5-50 Hz: gain error {gain}, "
            f"phase error {phase}")


def _periodic_line(d: dict, res) -> str:
    nd, lay = d["nonlinear_distortion"], res.layout
    ratio = "-" if nd["max_ratio_db"] is None else f"{nd['max_ratio_db']:.1f} dB"
    verdict = (f"detected in {nd['band_hz'][0]:g}-{nd['band_hz'][1]:g} Hz"
               if nd["detected"] else "not detected")
    return (f"response, {d['load']}: periodic design T {lay.period_s:g} s, P {lay.periods}, "
            f"M {lay.realisations}; nonlinear distortion {verdict} (family-wise 5 % over "
            f"{nd['bands_tested']} bands; largest distortion/noise {ratio})")


def run(args) -> int:
    from rig.output.plots import plot_response
    from rig.workflows.prepared import prepare_response
    prepared = prepare_response(**library_kwargs(args))
    figures = {"response.png": plot_response}
    line = _line
    if prepared.kind == "periodic":     # rig response --periods P --realisations M: the BLA
        from rig.output.bla_figure import plot_bla
        figures["bla.png"], line = plot_bla, _periodic_line
    return run_and_write(args, prepared, command="response", document=lambda res: res.to_dict(),
                         figures=figures, line=line)

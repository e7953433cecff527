"""``rig response``: frequency response to a Poisson train, fitted with Eq. (8)."""

from __future__ import annotations

from rig.cli import options as o
from rig.cli.output import FORMAT_VERSION, dumps, emit, output_set
from rig.cli.provenance import stamped
from rig.cli.run import (
    add_format_option,
    check_condition,
    check_limits,
    check_size,
    progress_for,
    recording_format,
    resolve_dt,
)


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


def run(args) -> int:
    from rig.workflows.experiments import analysis_average_steps, response_condition, run_response
    from rig.output.plots import plot_response
    muscle, load = o.muscle_from_args(args), o.load_from_args(args)
    kw = {**o.sim_kwargs(args), **o.train_kwargs(args)}
    nthread = o.threads_option(args)
    noise = o.percent_option(args, "--noise", allow_zero=True)
    noise_seed = (None if args.noise_seed is None
                  else o.int_option(args, "--noise-seed", low=0, high=2 ** 63 - 1))
    fmt = recording_format(args)
    nl = o.nonlinearity_from_args(args)
    kw["dt"], predicted = resolve_dt(args, muscle, load, kw["dt"], kw["integrator"],
                                     nonlinearity=nl)
    engine = kw.pop("engine")
    check_limits(muscle, load, kw["dt"], kw["integrator"])
    design = o.periodic_option(args)
    if design is not None:
        kw["nonlinearity"] = nl               # the meter's point: variants welcome
        return run_periodic(args, muscle, load, kw, design, engine=engine, noise=noise,
                            noise_seed=noise_seed, nthread=nthread, predicted=predicted, fmt=fmt)
    check_size(kw["duration_s"] + (kw["tail_s"] or 0.0), kw["dt"],
               average_steps=analysis_average_steps(kw["dt"]), rate_hz=kw["rate_hz"])
    kw["nonlinearity"] = nl
    check_condition(response_condition(muscle, load, **kw), args)
    with output_set(args.out, command="rig response") as out:
        res = run_response(muscle, load, nthread=nthread, engine=engine, noise_fraction=noise,
                           noise_seed=noise_seed,
                           progress=progress_for(args, "response"), **kw)
        d = {"format_version": FORMAT_VERSION, **res.to_dict(),
             "predicted_max_rel_error": predicted,
             "max_error": o.percent_option(args, "--max-error")}
        if predicted is None:
            from rig.theory.predict import nonlinear_reason
            d["predicted_max_rel_error_reason"] = nonlinear_reason(nl)
        if out.staging is not None:
            d["files"] = [str(out.final(n)) for n in ("response.json", "response.png",
                                                      f"response.{fmt}")]
            out.write_json("response.json", d)
            out.write_with("response.png", lambda p: plot_response(res, p))
            out.write_with(f"response.{fmt}", lambda p: stamped(res.recording).save(p, format=fmt))
        out.ready()       # every target checked before the result is printed
        if args.json:
            emit(dumps(d))
        else:
            fit = ("no second-order fit (load has mass or damping)" if d["alpha_fit_per_s"] is None
                   else f"fit: alpha {d['alpha_fit_per_s']:.3f} 1/s, beta "
                        f"{d['beta_fit_per_s']:.3f} 1/s, G0 {d['G0_fit']:.5g} N*s/impulse")
            gain, phase = d["max_gain_rel_error"], d["max_phase_error_deg"]
            gain = "-" if gain is None else f"{100 * gain:.3f} %"
            phase = "-" if phase is None else f"{phase:.3f} deg"
            lines = [f"response, {d['load']}: {fit}; vs closed form 0.5-50 Hz: gain error "
                     f"{gain}, phase error {phase}"]
            lines += [f"wrote {f}" for f in d.get("files", [])]
            emit("\n".join(lines))
        if out.staging is not None:
            out.commit()
    return 0


def run_periodic(args, muscle, load, kw, design, *, engine, noise, noise_seed, nthread,
                 predicted, fmt) -> int:
    """``rig response --periods P --realisations M``: the BLA, noise and distortion levels."""
    from rig.output.bla_figure import plot_bla
    from rig.output.plots import plot_response
    from rig.workflows.linearity import periodic_condition, run_periodic_response
    P, M = design
    cond, _ = periodic_condition(muscle, load, periods=P, realisations=M, **kw)
    check_condition(cond, args)
    with output_set(args.out, command="rig response") as out:
        res = run_periodic_response(muscle, load, periods=P, realisations=M, nthread=nthread,
                                    engine=engine, noise_fraction=noise, noise_seed=noise_seed,
                                    progress=progress_for(args, "response"), **kw)
        d = {"format_version": FORMAT_VERSION, **res.to_dict(),
             "predicted_max_rel_error": predicted,
             "max_error": o.percent_option(args, "--max-error")}
        if predicted is None:
            from rig.theory.predict import nonlinear_reason
            d["predicted_max_rel_error_reason"] = nonlinear_reason(kw["nonlinearity"])
        names = ("response.json", "response.png", "bla.png", f"response.{fmt}")
        if out.staging is not None:
            d["files"] = [str(out.final(n)) for n in names]
            out.write_json("response.json", d)
            out.write_with("response.png", lambda p: plot_response(res, p))
            out.write_with("bla.png", lambda p: plot_bla(res, p))
            out.write_with(f"response.{fmt}", lambda p: stamped(res.recording).save(p, format=fmt))
        out.ready()       # every target checked before the result is printed
        if args.json:
            emit(dumps(d))
        else:
            nd = d["nonlinear_distortion"]
            ratio = "-" if nd["max_ratio_db"] is None else f"{nd['max_ratio_db']:.1f} dB"
            verdict = (f"detected in {nd['band_hz'][0]:g}-{nd['band_hz'][1]:g} Hz"
                       if nd["detected"] else "not detected")
            lines = [f"response, {d['load']}: periodic design T {res.layout.period_s:g} s, "
                     f"P {P}, M {M}; nonlinear distortion {verdict} (family-wise 5 % over "
                     f"{nd['bands_tested']} bands; largest distortion/noise {ratio})"]
            lines += [f"wrote {f}" for f in d.get("files", [])]
            emit("\n".join(lines))
        if out.staging is not None:
            out.commit()
    return 0

"""``rig identify``: a muscle's parameters from recordings, with 95 % intervals (issue 9).

A thin layer over :mod:`rig.identify`: the ``--out`` lock is taken first, then
inputs are read and validated before any work (exit 2 naming the file and the
problem; the readers' warnings go to stderr and ``diagnostics.messages``), the
fit's answer is printed and written through the shared output layer, and a fit
that cannot give an answer exits 1 with its diagnostics in the JSON.
"""

from __future__ import annotations

import math
import re

from rig.errors import CheckFailed, OutputError, ParameterError
from rig.cli import options as o
from rig.cli.output import Preflighted, dumps, emit, output_set, say
from rig.cli.run import progress_for

FIXABLE = ("ki", "kp", "B", "C", "beta")


def register(sub) -> None:
    p = sub.add_parser(
        "identify", help="identify ki, kp, B, C, beta from recordings, with 95 %% intervals",
        description="Estimate the muscle's parameters from one or more recordings (rig NPZ/CSV, "
                    "lab CSV with time_s,force_N|force_g,stimulus|stimulus_time_s, NWB, or a "
                    "TOML manifest): a "
                    "coherence-weighted fit of Eq. (8) per recording and a joint fit of the exact "
                    "model across loads, with the paper's straight lines beside it.")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="recordings or a TOML manifest ([[recording]] tables: file, ke, M, D, "
                        "stimulus_events_file)")
    g = p.add_argument_group("load of inputs that do not carry their own (lab CSV, foreign NWB)")
    g.add_argument("--ke", default=None, metavar="VALUE",
                   help="external spring (g/mm, or N/m; 'inf' = isometric)")
    g.add_argument("--M", default=None, metavar="VALUE", help="load mass (grams, or kg; default 0)")
    g.add_argument("--D", default=None, metavar="VALUE",
                   help="external damping (g*s/mm, or Ns/m; default 0)")
    g.add_argument("--force-series", default=None, metavar="NAME",
                   help="NWB: the force TimeSeries, where a file holds several")
    g.add_argument("--stimulus-events", default=None, metavar="NAME",
                   help="NWB: the stimulus events, where a file holds several")
    f = p.add_argument_group("fit")
    f.add_argument("--method", default="freq", choices=("freq", "time", "both", "sysid"),
                   help="freq (default): per-recording spectra and Eq. (8); time: the force "
                        "traces through the exact model; both: side by side; sysid: the rig's "
                        "MuJoCo model in the loop through mujoco.sysid (extra [sysid]; slow on "
                        "long records; needs a given --delay), started from the freq answer")
    f.add_argument("--delay", default="auto", metavar="auto|SECONDS",
                   help="pure delay (conduction, transducer): 'auto' fits it, or give it "
                        "('0', '2ms', '0.002s')")
    f.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a known parameter (ki, kp, B, C or beta; paper units or an SI "
                        "suffix), e.g. --fix beta=13.05; repeatable")
    f.add_argument("--seed", default="0", metavar="N",
                   help="seed of the resampling behind the intervals (default 0)")
    f.add_argument("--allow-misfit", action="store_true",
                   help="when the model does not fit the recordings within their noise (the "
                        "lack-of-fit test, p < 0.001) or a force is clipped, give the fit "
                        "anyway with every interval widened by the residual scale (default: "
                        "no answer, exit 1)")
    f.add_argument("--linear-band", default="full", choices=("full", "auto"),
                   help="full (default): fit the whole band; auto: where a periodic-design "
                        "recording shows nonlinear distortion, fit it only on the longest "
                        "run of bands where the distortion is below the noise")
    f.add_argument("--variants", default=None, metavar="LIST",
                   help="compare the linear model with nonlinear variants fitted to the same "
                        "recordings (comma-separated: ki2, ki3, kp2, kp3, B2, B3, fv-vmax, "
                        "act-max; MuJoCo in the loop, slow: 20-70 s a variant on three 8 s "
                        "recordings); the JSON gains model_comparison and the exit code "
                        "follows the model picked (docs/nonlinear-variants.md)")
    o.add_output_options(p.add_argument_group("output"),
                         out_help="write identify.json, report.md and the figures here")
    p.set_defaults(func=run)


def load_options(args) -> dict:
    """--ke --M --D in SI (None where not given)."""
    out = {}
    for k in ("ke", "M", "D"):
        text = getattr(args, k)
        out[k] = None if text is None else o.LOAD[k].parse(text)
    if out["ke"] == 0.0:
        raise ParameterError(f"--ke = {args.ke!r} is out of range: with no external spring the "
                             f"transducer reads no force; allowed: {o.LOAD['ke'].allowed()}")
    if out["ke"] is not None and math.isinf(out["ke"]):
        for k in ("M", "D"):
            if out[k]:
                raise ParameterError(f"--{k} = {getattr(args, k)!r} is not allowed with --ke inf: "
                                     f"the isometric load is clamped; allowed: --{k} 0")
    return out


def delay_option(args):
    """--delay: "auto" or seconds (>= 0 and < 1 s; 's' or 'ms' suffix, bare = s)."""
    text = str(args.delay).strip()
    if text.lower() == "auto":
        return "auto"
    m = re.fullmatch(r"([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(ms|s)?", text)
    if not m:
        raise ParameterError(f"--delay = {args.delay!r} is not 'auto' or a time; allowed: auto, "
                             "or >= 0 and < 1 s ('2ms', '0.002s', '0')")
    v = float(m.group(1)) * (1e-3 if m.group(2) == "ms" else 1.0)
    if not (math.isfinite(v) and 0.0 <= v < 1.0):
        raise ParameterError(f"--delay = {args.delay!r} is out of range; allowed: auto, or "
                             ">= 0 and < 1 s")
    return v


def fix_options(args) -> dict:
    """--fix NAME=VALUE ... -> {name: SI value}."""
    fixed = {}
    for item in args.fix:
        name, sep, value = str(item).partition("=")
        name = name.strip()
        if not sep or name not in FIXABLE:
            raise ParameterError(f"--fix = {item!r} is not NAME=VALUE with NAME one of "
                                 f"{', '.join(FIXABLE)}; e.g. --fix beta=13.05")
        if name in fixed:
            raise ParameterError(f"--fix = {item!r}: {name} is fixed twice")
        q = o.MUSCLE[name]
        fixed[name] = o.Quantity(f"--fix {name}", q.kind, q.text, low=q.low,
                                 low_inclusive=q.low_inclusive).parse(value.strip())
    return fixed


def variants_option(args) -> tuple | None:
    """--variants: the variant names (None when not given), checked (exit 2)."""
    text = getattr(args, "variants", None)
    if text is None:
        return None
    from rig.identify.variants import parse_variants
    return parse_variants(str(text), option="--variants")


def library_kwargs(args, allow_variants: bool = False) -> dict:
    """The parsed options as :func:`rig.identify`'s keyword arguments, checked (exit 2).

    ``--variants`` is ``rig identify``'s own (:func:`variants_option`); a sweep's
    identify cell refuses it (``allow_variants`` False) rather than drop it.

    ``rig identify`` and ``rig sweep``'s identify cells call
    ``rig.identify(inputs, **library_kwargs(args))``; the library's own check of
    them (:func:`rig.identify.api.check_options`) runs here, before any input is
    read, with its messages in the command's words.
    """
    from rig.identify.api import check_options
    if getattr(args, "variants", None) is not None:
        if not allow_variants:
            raise ParameterError("--variants is rig identify's own (the model comparison); "
                                 "a sweep's identify cell cannot take it; allowed: no "
                                 "--variants here")
        if args.method not in ("freq", "time"):
            raise ParameterError(f"--method {args.method} is not allowed with --variants; "
                                 "allowed: freq, time")
    kwargs = {"method": args.method, "delay": delay_option(args), "fix": fix_options(args),
              "seed": o.int_option(args, "--seed", low=0, high=2 ** 63 - 1),
              "nthread": o.threads_option(args), "progress": progress_for(args, "identify"),
              "linear_band": args.linear_band, "allow_misfit": args.allow_misfit}
    try:
        check_options(**kwargs)
    except ParameterError as exc:
        raise ParameterError(_in_flags(str(exc))) from None
    return kwargs


def _in_flags(message: str) -> str:
    """A library message in the command's words (its flags for the Python arguments)."""
    from rig.identify.api import SYSID_NEEDS_DELAY
    if message == SYSID_NEEDS_DELAY:
        return ("--method sysid needs a given --delay (e.g. --delay 0 or --delay 1.5ms); "
                "allowed with auto: freq, time, both")
    return message


def run(args) -> int:
    from rig.identify import identify, load_inputs
    loads = load_options(args)
    variants = variants_option(args)
    kwargs = library_kwargs(args, allow_variants=True)

    def read():
        return load_inputs(args.inputs, **loads, force_series=args.force_series,
                           stimulus_events=args.stimulus_events)

    try:
        outputs = output_set(args.out, command="rig identify")
    except Preflighted:
        read()                      # rig sweep's check of a cell reads its inputs too
        raise
    with outputs as out:            # the --out lock before the inputs are read
        inputs = read()
        for w in (w for r in inputs for w in r.warnings):
            say(f"warning: {w}")
        if variants is not None:
            return _run_variants(inputs, variants, kwargs, out, args)
        res = identify(inputs, **kwargs)
        d = res.to_dict()
        files = out.adopt(_write(res, out.staging, args.out)) if out.staging is not None else []
        out.ready()
        emit(dumps(d) if args.json else _summary(d, files))
        out.commit()
    if not res.ok:
        raise CheckFailed(f"the fit could not give an answer ({res.reason}); see "
                          "diagnostics in the JSON")
    return 0


def _run_variants(inputs, variants, kwargs, out, args) -> int:
    """``--variants``: one call of compare_models; the exit code follows the model picked."""
    from rig.identify.variants import compare_models
    kw = {k: kwargs[k] for k in ("method", "delay", "fix", "seed", "nthread", "allow_misfit")}
    comp = compare_models(inputs, variants, **kw)
    d = comp.document()
    files = []
    if out.staging is not None:
        files = out.adopt(_write(comp, out.staging, args.out, comparison=True))
    out.ready()
    emit(dumps(d) if args.json else _summary(d, files))
    out.commit()
    if not comp.ok:
        raise CheckFailed(f"every model is refused ({comp.verdict}); see model_comparison "
                          "in the JSON")
    return 0


def _write(res, staging, out, comparison: bool = False):
    """The report and figures into the staging folder; a full disk is exit 1, not a trace."""
    from rig.output.identify_report import write_comparison, write_outputs
    try:
        return (write_comparison if comparison else write_outputs)(res, staging)
    except OSError as exc:             # PIL's ENOSPC while saving a figure, among others
        raise OutputError(f"cannot write the identify outputs into {str(out)!r}: "
                          f"{exc.strerror or exc}; nothing was written") from None


def _fmt(e) -> str:
    if not isinstance(e, dict) or e.get("value") is None:
        return "-" if not isinstance(e, dict) else f"- ({e.get('reason', 'not identifiable')})"
    ci = e.get("ci95")

    def b(v):                  # JSON has no infinity: an unbounded end is null
        return "inf" if v is None else f"{v:.4g}"
    return f"{e['value']:.4g}" + ("" if not ci else f" [{b(ci[0])}, {b(ci[1])}]")


def _verdict_text(diag: dict) -> str:
    reasons = (diag.get("adequacy") or {}).get("reasons") or []
    if diag.get("ok"):
        if (diag.get("step_error") or {}).get("answered"):
            return ("answer from the stepped model: no measurement noise, the residual is the "
                    "engine's step error, and the stepped model at these values reproduces "
                    "every recording (no intervals; see diagnostics.step_error)")
        if diag.get("misfit_rejected"):
            return ("answer with the misfit allowed (--allow-misfit): the model does not fit, "
                    "the intervals are widened and not 95 % intervals"
                    + (f"; {reasons[0]}" if reasons else ""))
        return "answer"
    return "NO ANSWER" + (f": {reasons[0]}" if reasons else " (see diagnostics)")


def _summary(d: dict, files) -> str:
    p = d["parameters"]
    # a lever result has no per-load fits: its recordings are the diagnostics' own
    n = len(d["per_recording"]) or len(d["diagnostics"].get("recordings") or ())
    lines = [f"identify ({d['method']}, {n} recording(s)): " + _verdict_text(d["diagnostics"])]
    for key, label in (("ki_g_per_mm", "ki g/mm"), ("kp_g_per_mm", "kp g/mm"),
                       ("B_g_s_per_mm", "B g*s/mm"), ("C_g", "C g"), ("beta_per_s", "beta 1/s"),
                       ("k_g_per_mm", "k g/mm")):
        lines.append(f"  {label:<9} {_fmt(p.get(key))}")
    for r in d["per_recording"]:
        rates = ", ".join(_fmt(x) for x in r.get("rates_per_s") or [])
        lines.append(f"  {r['file']}: rates {rates} 1/s; G0 {_fmt(r.get('G0_g_s_per_impulse'))}"
                     f" g*s/impulse; sign {r.get('sign')}")
    mc = d.get("model_comparison")
    if mc:
        lines.append(f"model comparison: picked {mc['picked']}: {mc['verdict']}")
        for r in mc["models"]:
            why = f"refused: {r['refused_reason']}" if r["refused_reason"] else "accepted"
            lr = "" if r["lr_p"] is None else f", LR p {r['lr_p']:.3g}"
            strength = [f"{k} {_fmt(v)}" for k, v in r["parameters"].items()
                        if k.split("_")[0] in ("ki2", "ki3", "kp2", "kp3", "B2", "B3", "fv",
                                               "act")]
            lines.append(f"  {r['model']:<8} {why}; BIC {r['bic']:.6g}{lr}"
                         + (f"; {strength[0]}" if strength else "") if r["bic"] is not None
                         else f"  {r['model']:<8} {why}")
    lines += [f"wrote {f}" for f in files]
    return "\n".join(lines)

"""``rig protocol NAME``: the lab's protocols on the rig's lever (issue 22).

``rig protocol NAME [muscle and variant options] [protocol options] --out DIR
[--json] [--quiet]`` parses its options (:mod:`rig.cli.protocol_options`:
the rig's units with suffixes, comma lists), makes one library call
(``rig.protocols.workloop``, ``tetanus``, ``force_frequency``) and writes, all
or nothing (:mod:`rig.cli.output`):

* ``protocol.json``: ``format_version``, the result's ``to_dict()`` (mm, mN,
  J, W), the muscle's parameters, ``files`` and the command line's provenance;
* ``protocol.png``: the result's standard figure (its ``.plot()``);
* the recording, ``protocol.<format>`` (NPZ by default; CSV, NWB): length
  ``x_m``, force and stimulus channels, the program in its metadata; one per
  run where a protocol has several: ``protocol-<rate>Hz`` (force-frequency),
  ``protocol-ramp<n>`` (isovelocity), ``protocol-clamp<n>`` (isotonic).

``--json`` prints the same document on one line. The command computes
nothing itself. A library refusal (:class:`rig.errors.ParameterError` with its
``arguments``) is written with the flags typed (exit 2); divergence is exit 3.
``isovelocity``, ``isotonic`` and ``impedance``: :mod:`rig.cli.protocol_fv`.

``rig protocol --from FILE.ddf [muscle and variant options] [--dt] [--integrator]
--out DIR [--json] [--quiet]`` (no NAME: the file's program is the protocol)
calls :func:`rig.protocols.replay.replay` and writes ``replay.ddf`` (the
model's run, the file's protocol array), ``protocol.json`` (the replay's
``to_dict()``, ``analysis: {lab, model}`` from ``rig.protocols.analyze`` on the
lab's file and on replay.ddf, ``files``) and ``protocol.png`` (the lab's trace
and the model's). NAME with ``--from`` is refused (exit 2), as is a NAME's
option typed before NAME.
"""

from __future__ import annotations

import argparse
import re
from types import SimpleNamespace

from rig.cli import options as o
from rig.cli import protocol_fv as fv
from rig.cli import protocol_options as po
from rig.errors import ParameterError

#: NAME -> the function of rig.protocols it calls.
FUNCTIONS = {"workloop": "workloop", "tetanus": "tetanus", "force-frequency": "force_frequency",
             "isovelocity": "isovelocity", "isotonic": "isotonic", "impedance": "impedance"}
#: Defaults of the work loop: the gallery example's 1 mm sine at 10 Hz.
WORKLOOP_DEFAULTS = {"cycle_frequency": "10", "amplitude": "1", "cycles": "4", "pulses": "0"}
#: Defaults of the isometric protocols.
TETANUS_RATE, TRAIN_DURATION = "100", "0.3"
FORCE_FREQUENCY_RATES = "10,20,30,50,80,100,150,200"


def register(sub) -> None:
    p = sub.add_parser("protocol", help="run a lab protocol on the lever: workloop, tetanus, "
                                        "force-frequency",
                       description="Run one of the lab's protocols (issue 22) and write its "
                                   "recording, protocol.json and its standard figure.")
    po.add_from(p)
    p.set_defaults(func=run_from, protocol=None, protocol_parser=p)
    names = p.add_subparsers(dest="protocol", required=False, metavar="NAME",
                             parser_class=o.Parser)
    helps = {"workloop": "Josephson's work loop: sinusoidal length change, phased train",
             "tetanus": "isometric train and workloopR's timing table",
             "force-frequency": "isometric peak and plateau force against rate",
             "isovelocity": "force-velocity by constant-velocity ramps through L0",
             "isotonic": "force-velocity by quick releases to a force clamp",
             "impedance": "dynamic stiffness by a small length perturbation"}
    for name, text in helps.items():
        q = names.add_parser(name, help=text, description=f"rig protocol {name}: {text}.")
        o.add_muscle_options(q)
        _ADD[name](q)
        _add_output(q, isometric=name in ("tetanus", "force-frequency"))
        po.add_lever_bandwidth(q)       # on every NAME: refused, with why, where it cannot act
        q.add_argument("--from", dest="from_after_name", default=None, help=argparse.SUPPRESS)
        q.set_defaults(func=run, protocol_parser=q)


def _add_output(q, *, isometric: bool) -> None:
    from rig.cli.run import add_format_option
    from rig.model.builder import DEFAULT_DT, INTEGRATORS
    g = q.add_argument_group("simulation and output")
    if isometric:
        o.add_dt_option(g, auto=False)
        g.add_argument("--integrator", default="implicitfast", choices=list(INTEGRATORS),
                       help="MuJoCo integrator (default implicitfast)")
        o.add_output_options(g)
    else:
        g.add_argument("--dt", default=repr(DEFAULT_DT), metavar="SECONDS",
                       help=f"timestep, s (default {DEFAULT_DT:g}; allowed > 0 and <= "
                            f"{o.DT_MAX_S:g}; the lever runs on MuJoCo's rollout)")
        g.add_argument("--integrator", default="implicitfast",
                       choices=["implicitfast", "implicit"],
                       help="MuJoCo integrator of the lever (default implicitfast)")
        g.add_argument("--json", action="store_true", help="print one JSON object on stdout")
        g.add_argument("--out", metavar="DIR",
                       help="write protocol.json, protocol.png and the recording here")
        g.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_format_option(q)


def _add_workloop(q) -> None:
    g = q.add_argument_group("work loop: x = A sin(2 pi f (t - t0)), lengthening first")
    d = WORKLOOP_DEFAULTS
    g.add_argument("--cycle-frequency", default=d["cycle_frequency"], metavar="HZ",
                   help=f"cycle frequency f, Hz (default {d['cycle_frequency']})")
    g.add_argument("--amplitude", default=d["amplitude"], metavar="MM",
                   help="A, half the peak-to-peak length change, mm (or SI 'm'; default "
                        f"{d['amplitude']} mm; <= the lever's 20 mm)")
    g.add_argument("--cycles", default=d["cycles"], metavar="N",
                   help=f"whole cycles, numbered from 1 (default {d['cycles']})")
    g.add_argument("--stim-offset", default=None, metavar="SECONDS",
                   help="the train's start from each cycle's start, s (or --phase)")
    g.add_argument("--phase", default=None, metavar="PERCENT",
                   help="the train's start in %% of the cycle (e.g. 10%%; or --stim-offset)")
    g.add_argument("--stim-rate", default=None, metavar="HZ",
                   help="pulse rate of each cycle's train, Hz (<= 1/dt)")
    g.add_argument("--pulses", default=d["pulses"], metavar="N",
                   help="pulses per cycle (default 0: the passive muscle, no stimulation)")


def _add_isometric(q, *, rates: bool) -> None:
    g = q.add_argument_group("isometric train: floor(f T) pulses at k/f (the lab's rule)")
    if rates:
        g.add_argument("--rates", default=FORCE_FREQUENCY_RATES, metavar="HZ,HZ,...",
                       help="stimulus rates, Hz, comma-separated and increasing (default "
                            f"{FORCE_FREQUENCY_RATES})")
    else:
        g.add_argument("--rate", default=TETANUS_RATE, metavar="HZ",
                       help=f"stimulus rate, Hz (default {TETANUS_RATE}; <= 1/dt)")
    g.add_argument("--train-duration", default=TRAIN_DURATION, metavar="SECONDS",
                   help=f"train duration T, s (default {TRAIN_DURATION})")
    g.add_argument("--tail", default=None, metavar="SECONDS",
                   help="relaxation recorded after the train, s (default 5 time constants of "
                        "the slowest decay)")
    if not rates:
        g.add_argument("--rising", default="10%,90%", metavar="PERCENTS",
                       help="rising set points, %% of the rise from the force at the stimulus "
                            "to the peak, increasing (default 10%%,90%%)")
        g.add_argument("--relaxing", default="90%,50%", metavar="PERCENTS",
                       help="relaxing set points, %% of the peak, decreasing (default 90%%,50%%)")


_ADD = {"workloop": _add_workloop,
        "tetanus": lambda q: _add_isometric(q, rates=False),
        "force-frequency": lambda q: _add_isometric(q, rates=True),
        "isovelocity": fv.add_isovelocity, "isotonic": fv.add_isotonic,
        "impedance": fv.add_impedance}


# --------------------------------------------------------------------------- options -> call

def _workloop_kwargs(args) -> dict:
    offset = None if args.stim_offset is None else po.quantity("--stim-offset", args.stim_offset,
                                                               "time", zero=True)
    phase = None if args.phase is None else po.percent("--phase", args.phase)
    rate = None if args.stim_rate is None else po.quantity("--stim-rate", args.stim_rate, "rate")
    from rig.model.lever import LEVER_RANGE_M
    amplitude = po.length_m("--amplitude", args.amplitude)
    if amplitude > LEVER_RANGE_M:                 # the library refuses it too, in m
        raise ParameterError(f"--amplitude = {args.amplitude!r} is out of range; allowed: > 0 "
                             f"and <= {1e3 * LEVER_RANGE_M:g} mm (the lever's range)")
    return {"cycle_frequency_hz": po.quantity("--cycle-frequency", args.cycle_frequency, "rate"),
            "amplitude_m": amplitude,
            "cycles": po.integer("--cycles", args.cycles, low=1),
            "stim_offset_s": offset, "phase_pct": phase, "stim_rate_hz": rate,
            "pulses": po.integer("--pulses", args.pulses, low=0),
            "dt": o.DT.parse(args.dt), "integrator": args.integrator}


def _isometric_kwargs(args, *, rates: bool) -> dict:
    kw = {"train_duration_s": po.quantity("--train-duration", args.train_duration, "time"),
          "tail_s": None if args.tail is None else po.quantity("--tail", args.tail, "time"),
          **{k: v for k, v in o.sim_kwargs(args).items()}, "nthread": o.threads_option(args)}
    if rates:
        return {"rates_hz": po.rates_list("--rates", args.rates), **kw}
    return {"rate_hz": po.quantity("--rate", args.rate, "rate"),
            "rising": tuple(po.percent_list("--rising", args.rising)),
            "relaxing": tuple(po.percent_list("--relaxing", args.relaxing)), **kw}


def library_kwargs(args) -> dict:
    """The parsed options as ``rig.protocols.<NAME>``'s keyword arguments (SI, validated).

    The muscle and its variants (``muscle``, ``nonlinearity``) and the
    protocol's own options; ranges that depend on the program are the
    library's to check.
    """
    name = args.protocol
    library_function(name)                    # refused at once where it is not built
    nl = o.nonlinearity_from_args(args)
    kw = {"muscle": o.muscle_from_args(args), "nonlinearity": None if nl.is_linear else nl}
    bandwidth = po.lever_bandwidth_hz(args, name)
    if bandwidth is not None:
        kw["lever_bandwidth_hz"] = bandwidth
    own = {"workloop": _workloop_kwargs,
           "tetanus": lambda a: _isometric_kwargs(a, rates=False),
           "force-frequency": lambda a: _isometric_kwargs(a, rates=True),
           "isovelocity": fv.isovelocity_kwargs, "isotonic": fv.isotonic_kwargs,
           "impedance": fv.impedance_kwargs}[name]
    return {**kw, **own(args)}


def library_function(name: str):
    """``rig.protocols.<function>`` for ``rig protocol NAME`` (refused where not built yet)."""
    import rig.protocols as protocols
    call = getattr(protocols, FUNCTIONS[name], None)
    if call is None:
        raise ParameterError(f"rig protocol {name} is not yet built (rig.protocols has no "
                             f"{FUNCTIONS[name]}); allowed NAME: "
                             + ", ".join(n for n in FUNCTIONS if hasattr(protocols, FUNCTIONS[n])))
    return call


def in_flags(exc: ParameterError, args) -> str:
    """A library message with its Python arguments written as the flags of ``rig protocol NAME``."""
    from rig.cli.messages import PYTHON_TO_DEST, option_strings, translate
    parser = getattr(args, "protocol_parser", None)
    own = set(option_strings(parser).values()) if parser is not None else set()
    flags, typed = dict(option_strings(parser)) if parser is not None else {}, {}
    for py, candidates in po.PYTHON_FLAGS.items():
        flag = next((f for f in candidates if f in own), None)
        if flag is not None:
            dest = PYTHON_TO_DEST.get(py, py)
            flags[dest] = flag
            typed[dest] = po.typed(args, flag)
    text = str(exc)
    named = [py for py in po.PYTHON_FLAGS if re.search(rf"(?<![\w.\-/]){py} = ", text)]
    return translate(text, (*getattr(exc, "arguments", ()), *named), flags=flags,
                     typed=SimpleNamespace(**{**vars(args), **typed}))


# --------------------------------------------------------------------------- run and write

def _recordings(name: str, res, muscle, fmt: str) -> dict:
    """File name -> Recording (the isometric ones gain their program in the metadata)."""
    from dataclasses import replace
    if name not in ("tetanus", "force-frequency"):
        rec = getattr(res, "recording", None)           # the work loop's: the library's own
        if rec is not None:
            return {f"protocol.{fmt}": rec}
        from rig.output.protocol_recordings import lever_recordings
        return lever_recordings(name, res, muscle, fmt)

    def with_program(t):
        program = {"protocol": name, "rate_hz": t.rate_hz, "train_duration_s":
                   t.train_duration_s, "pulses": t.pulses, "mode": "isometric"}
        return replace(t.recording, meta={**t.recording.meta, "program": program})

    if name == "tetanus":
        return {f"protocol.{fmt}": with_program(res)}
    return {f"protocol-{t.rate_hz:g}Hz.{fmt}": with_program(t) for t in res.tetani}


def document(res, muscle) -> dict:
    """protocol.json without ``files``: format_version, the result's to_dict(), the muscle."""
    from rig.cli.output import FORMAT_VERSION
    return {"format_version": FORMAT_VERSION, **res.to_dict(),
            "muscle_si": muscle.to_si(), "muscle_paper_units": muscle.to_paper_units()}


def run(args) -> int:
    if getattr(args, "from_after_name", None) is not None or getattr(args, "from_file", None):
        raise ParameterError(f"rig protocol {args.protocol} and --from together: --from FILE.ddf "
                             "replays the file's own program; allowed: NAME or --from, not both")
    typed = getattr(args, "parent_typed", None)
    if typed:
        raise ParameterError(f"{', '.join(typed)} typed before NAME {args.protocol!r}; allowed: "
                             f"rig protocol {args.protocol} [options] (a NAME's options follow it)")
    try:
        return _run(args)
    except ParameterError as exc:
        raise ParameterError(in_flags(exc, args)) from None


def _run(args) -> int:
    from rig.cli.output import dumps, emit, output_set
    from rig.cli.provenance import stamped
    from rig.cli.run import recording_format
    from rig.output.protocol_report import plot_protocol, protocol_line
    name = args.protocol
    kwargs = library_kwargs(args)
    call = library_function(name)
    fmt = recording_format(args)
    with output_set(args.out, command=f"rig protocol {name}") as out:
        res = call(**kwargs)
        d = document(res, kwargs["muscle"])
        if out.staging is not None:
            recs = _recordings(name, res, kwargs["muscle"], fmt)
            names = ["protocol.json", "protocol.png", *recs]
            d["files"] = [str(out.final(n)) for n in names]
            out.write_json("protocol.json", d)
            out.write_with("protocol.png", lambda p: plot_protocol(res, p))
            for file, rec in recs.items():
                out.write_with(file, lambda p, rec=rec: stamped(rec).save(p, format=fmt))
        out.ready()
        if args.json:
            emit(dumps(d))
        else:
            emit("\n".join([protocol_line(d), *(f"wrote {f}" for f in d.get("files", []))]))
        if out.staging is not None:
            out.commit()
    return 0


# --------------------------------------------------------------------------- --from FILE.ddf

def _source(text: str):
    from pathlib import Path
    p = Path(text)
    if p.suffix.lower() != ".ddf":
        raise ParameterError(f"--from = {text!r} is not a .ddf file; allowed: a DMC trial "
                             "FILE.ddf (rig analyze reads the rig's recordings and lab CSVs)")
    from rig.io.ddf import read_ddf
    return read_ddf(p)


def analyses(lab_path, model_path, model_name=None) -> dict:
    """``{"lab": ..., "model": ...}``: ``rig.protocols.analyze.analyze`` on both files.

    ``model_name``: the name the model's file is reported under (its final
    path, where it is analysed in staging or a temporary folder). The hook
    for the analyses of ``rig analyze``: where that module is not built, both
    are None and ``note`` says so.
    """
    try:
        from rig.protocols.analyze import analyze
    except ImportError:
        return {"lab": None, "model": None,
                "note": "rig.protocols.analyze is not built yet: no analyses"}
    model = analyze([model_path]).to_dict()
    if model_name is not None:
        model = _renamed(model, str(model_path), str(model_name))
    return {"lab": analyze([lab_path]).to_dict(), "model": model}


def _renamed(obj, old: str, new: str):
    """``obj`` with every string equal to ``old`` replaced by ``new`` (dicts and lists)."""
    if isinstance(obj, dict):
        return {k: _renamed(v, old, new) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_renamed(v, old, new) for v in obj]
    return new if obj == old else obj


def run_from(args) -> int:
    """``rig protocol --from FILE.ddf``: replay, analyse both files, write all or nothing."""
    if args.from_file is None:
        raise ParameterError("rig protocol needs NAME (" + ", ".join(FUNCTIONS) + ") or "
                             "--from FILE.ddf")
    try:
        return _run_from(args)
    except ParameterError as exc:
        raise ParameterError(in_flags(exc, args)) from None


def _run_from(args) -> int:
    import tempfile
    from pathlib import Path

    from rig.cli.output import FORMAT_VERSION, dumps, emit, output_set
    from rig.output.protocol_report import plot_protocol, protocol_line
    from rig.protocols.replay import replay
    kwargs = po.replay_kwargs(args)
    ddf = _source(args.from_file)
    with output_set(args.out, command="rig protocol") as out:
        res = replay(ddf, **kwargs)
        d = {"format_version": FORMAT_VERSION, **res.to_dict(),
             "muscle_paper_units": kwargs["muscle"].to_paper_units()}
        if out.staging is not None:
            names = ["replay.ddf", "protocol.json", "protocol.png"]
            d["files"] = [str(out.final(n)) for n in names]
            out.write_with("replay.ddf", res.to_ddf)
            d["analysis"] = analyses(ddf.path, out.path("replay.ddf"), out.final("replay.ddf"))
            out.write_json("protocol.json", d)
            out.write_with("protocol.png", lambda p: plot_protocol(res, p))
        else:
            with tempfile.TemporaryDirectory() as tmp:
                d["analysis"] = analyses(ddf.path, res.to_ddf(Path(tmp) / "replay.ddf"),
                                         "replay.ddf (not written: no --out)")
        out.ready()
        emit(dumps(d) if args.json else "\n".join(
            [protocol_line(d), *(f"wrote {f}" for f in d.get("files", []))]))
        if out.staging is not None:
            out.commit()
    return 0

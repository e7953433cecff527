"""``rig analyze FILE...``: the classic analyses on a lab's trials (issue 23).

``rig analyze FILE... [--type twitch|tetanus|workloop] [--cycle-definition
lo|p2p|t2t] [--keep-cycles 2:4] [--cycle-frequency HZ] [--gear-ratio GR]
[--rising 10,90] [--relaxing 90,50] [--json] [--out DIR] [--quiet]`` parses
its options, makes one library call (``rig.protocols.analyze.analyze``) and
writes, all or nothing (:mod:`rig.cli.output`):

* ``analyze.json``: ``format_version``, the result's ``to_dict()`` (one
  trial's ``cycles`` or ``isometric_timing`` at the top level, the keys of
  ``rig protocol workloop``/``tetanus``; ``trials``; ``time_correct``),
  ``files`` and the command line's provenance;
* ``analyze.csv``: one row per cycle per work-loop trial, or the timing table;
  ``timing.csv`` beside it when some trials are isometric;
  ``time_correct.csv`` for two or more work-loop trials with different mtimes;
* ``analyze.png``: the result's figure (its ``.plot()``).

``--json`` prints the same document on one line. A bad option or file is
refused before any output (exit 2), naming the option as typed or the file and
its line.
"""

from __future__ import annotations

import re
from types import SimpleNamespace

from rig.errors import ParameterError

#: Python argument -> the flag of rig analyze.
FLAGS = {"type": "--type", "cycle_definition": "--cycle-definition",
         "keep_cycles": "--keep-cycles", "cycle_frequency_hz": "--cycle-frequency",
         "gear_ratio": "--gear-ratio", "rising": "--rising", "relaxing": "--relaxing",
         "paths": "FILE", "keep": "--keep-cycles", "definition": "--cycle-definition"}


def register(sub) -> None:
    p = sub.add_parser("analyze", help="the classic analyses (work loops, twitch and tetanus "
                                       "timing) on a lab's .ddf files and the rig's recordings",
                       description="Analyse trials as workloopR does: work and net power per "
                                   "work-loop cycle, the isometric timing table, the session's "
                                   "time correction.")
    p.add_argument("files", nargs="+", metavar="FILE",
                   help=".ddf (Aurora DMC), .npz/.nwb/.csv (rig recordings), .csv (lab table: "
                        "time_s, length_mm, force_mN, stimulus)")
    p.add_argument("--type", choices=["twitch", "tetanus", "workloop"], default=None,
                   help="the analysis (default: from each file's protocol)")
    p.add_argument("--cycle-definition", choices=["lo", "p2p", "t2t"], default="lo",
                   help="work-loop cycles: L0 to L0 (default), peak to peak, trough to trough")
    p.add_argument("--keep-cycles", default=None, metavar="CYCLES",
                   help="cycles kept, by number from 1: '2:4' (2 to 4), '3' or '2,4' "
                        "(default all)")
    p.add_argument("--cycle-frequency", default=None, metavar="HZ",
                   help="cycle frequency, Hz (default: the file's Sine Wave or program)")
    p.add_argument("--gear-ratio", default="1", metavar="GR",
                   help="lever arm correction: length / GR, force * GR (default 1)")
    p.add_argument("--rising", default="10,90", metavar="PERCENTS",
                   help="rising set points, %% of the rise, increasing (default 10,90)")
    p.add_argument("--relaxing", default="90,50", metavar="PERCENTS",
                   help="relaxing set points, %% of the rise, decreasing (default 90,50)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--out", metavar="DIR",
                   help="write analyze.json, analyze.csv, analyze.png (and time_correct.csv)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def _number(flag: str, text: str, what: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ParameterError(f"{flag} = {text!r} is not a number; allowed: {what}") from None


def _gear_ratio(text: str) -> float:
    import math
    gr = _number("--gear-ratio", text, "a gear ratio > 0")
    if not (math.isfinite(gr) and gr > 0):
        raise ParameterError(f"--gear-ratio = {text!r} is out of range; allowed: > 0 (finite; "
                             "1 leaves length and force as recorded)")
    return gr


def keep_cycles(text: str | None) -> list[int] | None:
    """``--keep-cycles``: '2:4' (inclusive), '3', '2,4' or '1:2,5' as cycle numbers."""
    if text is None:
        return None
    out: list[int] = []
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?::\s*(\d+)\s*)?", part)
        if m is None or int(m.group(1)) < 1 or (m.group(2) and int(m.group(2)) < int(m.group(1))):
            raise ParameterError(f"--keep-cycles = {text!r} is not a list of cycles; allowed: "
                                 "whole numbers >= 1 and ranges A:B with A <= B, comma-separated "
                                 "(e.g. 2:4 or 2,3,5)")
        a = int(m.group(1))
        out += list(range(a, int(m.group(2) or a) + 1))
    return out


def percents(flag: str, text: str) -> list[float]:
    """A comma list of percents, with or without the % sign (``10,90`` or ``10%,90%``)."""
    out = []
    for part in str(text).split(","):
        p = part.strip()
        out.append(_number(flag, p[:-1] if p.endswith("%") else p,
                           "percents strictly between 0 and 100, comma-separated (e.g. 10,90)"))
    return out


def library_kwargs(args) -> dict:
    """The options as ``analyze``'s keyword arguments (SI)."""
    f = None
    if args.cycle_frequency is not None:
        from rig.cli.protocol_options import quantity
        f = quantity("--cycle-frequency", args.cycle_frequency, "rate")
    return {"type": args.type, "cycle_definition": args.cycle_definition,
            "keep_cycles": keep_cycles(args.keep_cycles), "cycle_frequency_hz": f,
            "gear_ratio": _gear_ratio(args.gear_ratio),
            "rising": percents("--rising", args.rising),
            "relaxing": percents("--relaxing", args.relaxing)}


def in_flags(exc: ParameterError, args) -> str:
    """A library message with its Python arguments as rig analyze's flags, as typed."""
    from rig.cli.messages import translate
    typed = SimpleNamespace(type=args.type, cycle_definition=args.cycle_definition,
                            keep_cycles=args.keep_cycles, cycle_frequency_hz=args.cycle_frequency,
                            gear_ratio=args.gear_ratio, rising=args.rising,
                            relaxing=args.relaxing, keep=args.keep_cycles,
                            definition=args.cycle_definition)
    return translate(str(exc), getattr(exc, "arguments", ()), flags=FLAGS, typed=typed)


def _line(d: dict) -> str:
    if d["type"] == "workloop":
        return (f"{d['file']}: work loop, {d['cycle_frequency_hz']:g} Hz, {len(d['cycles'])} of "
                f"{d['total_cycles']} {d['cycle_definition']} cycles: mean work "
                f"{d['mean_work_J']:.6g} J, mean net power {d['mean_net_power_W']:.6g} W")
    tm = d["isometric_timing"]
    return (f"{d['file']}: {d['type']}, stimulus at {tm['time_stim_s']:.6g} s, peak "
            f"{tm['force_peak_mN']:.6g} mN at {tm['time_peak_s']:.6g} s")


def run(args) -> int:
    try:
        return _run(args)
    except ParameterError as exc:
        raise ParameterError(in_flags(exc, args)) from None


def _run(args) -> int:
    from rig.cli.output import FORMAT_VERSION, dumps, emit, output_set
    from rig.output.protocol_report import plot_protocol
    from rig.protocols.analyze import analyze
    kwargs = library_kwargs(args)
    with output_set(args.out, command="rig analyze") as out:
        res = analyze(list(args.files), **kwargs)
        d = {"format_version": FORMAT_VERSION, **res.to_dict()}
        if out.staging is not None:
            tables = res.tables()
            names = ["analyze.json", *tables, "analyze.png"]
            d["files"] = [str(out.final(n)) for n in names]
            out.write_json("analyze.json", d)
            for name, text in tables.items():
                out.write_bytes(name, text.encode("utf-8"))
            out.write_with("analyze.png", lambda p: plot_protocol(res, p))
        out.ready()
        if args.json:
            emit(dumps(d))
        else:
            lines = [_line(t) for t in d["trials"]]
            tc = d.get("time_correct")
            if tc is not None and tc.get("rows"):
                lines.append(f"time_correct: power {tc['power_difference_W']:.6g} W over "
                             f"{tc['time_difference_s']:.6g} s, rate "
                             f"{tc['time_correction_rate_W_per_s']:.6g} W/s")
            elif tc is not None:
                lines.append(f"time_correct: none ({tc['reason']})")
            emit("\n".join([*lines, *(f"wrote {f}" for f in d.get("files", []))]))
        if out.staging is not None:
            out.commit()
    return 0

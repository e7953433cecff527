"""What the experiment commands share around their one library call: progress and outputs."""

from __future__ import annotations

from collections.abc import Callable

from rig.cli.progress import Progress

#: The formats ``--format`` offers: rig.io.recording.FORMATS (not imported here, to keep
#: the parser cheap; tests/cli/test_format_ddf.py holds the two equal).
RECORDING_FORMATS = ("npz", "csv", "nwb", "ddf")


def progress_for(args, label: str) -> Progress:
    """Progress on stderr unless --quiet (dropped silently if stderr is unusable)."""
    return Progress(label, enabled=not getattr(args, "quiet", False))


def add_format_option(p) -> None:
    p.add_argument("--format", default="npz", choices=RECORDING_FORMATS,
                   help="format of the recording that --out writes (default npz; nwb needs "
                        "the extra [nwb]; ddf: the lab's Aurora DMC trial file, docs/files.md)")


def recording_format(args) -> str:
    return getattr(args, "format", "npz") or "npz"


def run_and_write(args, prepared, *, command: str, document: Callable[[object], dict],
                  figures: dict[str, Callable], line: Callable[[dict, object], str]) -> int:
    """Run a prepared experiment and write what ``rig <command>`` writes: one helper for all.

    The output folder is checked and locked before the run (:func:`rig.cli.output.output_set`);
    the run is the library's (:meth:`rig.workflows.prepared.Prepared.run`); then
    ``<command>.json`` (``format_version``, the result's ``document``, ``files``),
    the ``figures`` (file name -> ``draw(result, path)``) and the recording
    ``<command>.<format>`` (stamped with the command line) are staged, the JSON
    or the text ``line(document, result)`` is printed, and the outputs appear.
    """
    from rig.cli.output import FORMAT_VERSION, dumps, emit, output_set
    from rig.cli.provenance import stamped
    fmt = recording_format(args)
    with output_set(args.out, command=f"rig {command}") as out:
        res = prepared.run()
        d = {"format_version": FORMAT_VERSION, **document(res)}
        if out.staging is not None:
            names = [f"{command}.json", *figures, f"{command}.{fmt}"]
            d["files"] = [str(out.final(n)) for n in names]
            out.write_json(f"{command}.json", d)
            for name, draw in figures.items():
                out.write_with(name, lambda p, draw=draw: draw(res, p))
            out.write_with(f"{command}.{fmt}",
                           lambda p: stamped(res.recording).save(p, format=fmt))
        out.ready()       # every target checked before the result is printed
        if args.json:
            emit(dumps(d))
        else:
            emit("\n".join([line(d, res), *(f"wrote {f}" for f in d.get("files", []))]))
        if out.staging is not None:
            out.commit()
    return 0

"""``rig sweep``: grids and Monte Carlo studies of a rig command on Dask (issue 16).

``rig sweep SPEC.toml --out DIR [--scheduler local|ADDRESS] [--workers N]
[--resume] [--json] [--quiet]``. The SPEC's values are parsed once, by the
task's own options, before any work (exit 2; :mod:`rig.cli.sweep_tasks`);
each cell is a library call (:mod:`rig.workflows.sweep.calls`) run on a local
SubprocessCluster (default) or a running Dask cluster; each finished cell is committed into DIR/cells/ as
it completes; the table (results.parquet, results.csv), spec.toml, summary.md
(its numbers in summary.json) and the figures appear all at once at the end. Exit 0: every cell ok; 1: any
cell failed (summary.md lists them); 2: SPEC refused; 130/143: interrupted,
the committed cells kept for ``--resume``.

:func:`sweep` (``rig.sweep``) is the same for a notebook and returns the table; it
also sweeps a Python function (:func:`rig.workflows.sweep.function.sweep`).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

from rig.errors import CheckFailed, ParameterError
from rig.cli import options as o
from rig.cli.output import FORMAT_VERSION, OutputSet, dumps, emit, say


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="a grid or Monte Carlo study of a rig command, on Dask",
        description="Run a study (SPEC, TOML: task, [fixed], [axes], [[zip]], seeds) as cells "
                    "on Dask: this machine (a local cluster) or a cluster by address. Each "
                    "finished cell is committed into DIR/cells/; --resume runs only the rest.")
    p.add_argument("spec", metavar="SPEC", help="the study, a TOML file (see docs/studies.md)")
    p.add_argument("--out", metavar="DIR", required=True,
                   help="results.parquet, results.csv, spec.toml, summary.md, figures and "
                        "cells/ go here")
    p.add_argument("--scheduler", default=None, metavar="local|ADDRESS",
                   help="'local' (default: a local cluster of --workers processes) or the "
                        "address of a running Dask scheduler (tcp://host:8786; default from "
                        "DASK_SCHEDULER_ADDRESS)")
    p.add_argument("--workers", default=None, metavar="N",
                   help="worker processes of the local cluster, one thread each (default: the "
                        "cores available)")
    p.add_argument("--resume", action="store_true",
                   help="finish a sweep in DIR: run only the cells not committed (the SPEC must "
                        "be the same)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


class SweepProgress:
    """cells done / total, failures, rate and ETA on stderr (in place on a terminal)."""

    def __init__(self, enabled: bool = True, stream=None) -> None:
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, OSError, ValueError):
            self.tty = False
        self.last = -1e9
        self.last_pct = -1
        self.first: tuple[float, int] | None = None

    def line(self, p) -> str:
        # the rate since the first cell of this run finished: start-up (the workers'
        # imports) is not a cell's cost and would spoil the ETA
        now = time.perf_counter()
        if p.ran and self.first is None:
            self.first = (now, p.ran)
        rate = 0.0
        if self.first is not None and p.ran > self.first[1] and now > self.first[0]:
            rate = (p.ran - self.first[1]) / (now - self.first[0])
        left = p.todo - p.ran
        eta = f", ETA {left / rate:.0f} s" if rate > 0 and left else ""
        return (f"sweep: {p.committed}/{p.total} cells, {p.failed} failed, "
                f"{rate:.3g} cells/s{eta}")

    def __call__(self, p) -> None:
        if not self.enabled or self.stream is None:
            return
        now = time.perf_counter()
        text = self.line(p)
        pct = int(100 * p.committed / max(1, p.total))
        finished = p.committed >= p.total
        if not (self.tty or finished or pct >= self.last_pct + 10 or now - self.last >= 30):
            return
        self.last, self.last_pct = now, pct
        try:
            end = "\n" if (finished or not self.tty) else ""
            self.stream.write(("\r" if self.tty else "") + text + end)
            self.stream.flush()
        except (OSError, ValueError):
            self.enabled = False

    def note(self, text: str) -> None:
        if self.enabled and self.stream is not None:
            say(text)


def _workers(value) -> int | None:
    """--workers: None (the cores available) or an integer >= 1."""
    if value is None:
        return None
    from types import SimpleNamespace
    return o.int_option(SimpleNamespace(workers=value), "--workers", low=1, high=4096)


def _load_spec(spec):
    from rig.workflows.sweep.spec import parse_spec, read_spec, to_toml
    if isinstance(spec, dict):
        return parse_spec(spec, source_text=to_toml(spec), source_name="SPEC")
    return read_spec(spec)


def execute(spec, out_dir, *, scheduler=None, workers=None, resume=False, progress=None,
            deliver=None, words=("--out", "--resume")):
    """Check, run and write one sweep; returns (table, info).

    ``deliver(info)`` is called once every output is staged and checked, before
    they are moved into place (the command prints its result there). ``words``:
    the folder and the resume switch as messages name them (flags; Python's
    ``out``/``resume=True`` from :func:`sweep`).
    """
    from rig.cli.sweep_tasks import task_for
    from rig.workflows.sweep import CellStore, frame, run_sweep, summarise
    from rig.workflows.sweep.runner import scheduler_address
    from rig.workflows.sweep.table import write_csv, write_parquet
    from rig.output.sweep_report import figures, markdown
    task = task_for(spec)
    task.check(spec)                              # every value, before any work (exit 2)
    scheduler_address(scheduler)
    progress = progress or SweepProgress(enabled=False)

    def connected(conn):
        if conn.cluster is None:
            progress.note(f"rig sweep: on {conn.address} ({conn.threads()} worker threads "
                          f"now); dashboard {conn.dashboard or '(none)'}")

    with OutputSet(out_dir, command="rig sweep") as out:   # the lock holds DIR throughout
        outcome = run_sweep(spec, out.folder, task, scheduler=scheduler, workers=workers,
                            resume=resume, progress=progress, on_connect=connected,
                            words=words)
        df = frame(list(CellStore(out.folder, spec).records()), spec.axis_options)
        summary = summarise(df, spec, list(task.headline))
        out.write_with("results.parquet", lambda p: write_parquet(df, p))
        out.write_with("results.csv", lambda p: write_csv(df, p))
        out.write_bytes("spec.toml", spec.source_text.encode())
        names = []
        for name, writer in figures(summary):
            out.write_with(name, writer)
            names.append(name)
        out.write_bytes("summary.md", markdown(summary, names).encode())
        out.write_json("summary.json", summary)       # summary.md's numbers, for scripts
        out.ready()
        c = summary["counts"]
        info = {"format_version": FORMAT_VERSION, "task": spec.task, "cells": spec.n_cells,
                **c, "resumed": outcome.resumed, "ran": outcome.ran,
                "wall_s": outcome.wall_s,
                "rate_cells_per_s": outcome.ran / outcome.wall_s if outcome.ran else None,
                "scheduler": outcome.address or "local", "out": str(out.folder),
                "not_ok_cells": [f["cell"] for f in summary["failed"][:1000]],
                "files": out.finals()}
        if deliver is not None:
            deliver(info)
        out.commit()
    return df, info


def run(args) -> int:
    from rig.workflows.sweep.spec import read_spec
    spec = read_spec(args.spec)
    workers = _workers(args.workers)
    progress = SweepProgress(enabled=not args.quiet)

    def deliver(info):
        if args.json:
            emit(dumps(info))
            return
        rate = info["rate_cells_per_s"]
        lines = [f"sweep ({info['task']}): {info['cells']} cells, {info['ok']} ok, "
                 f"{info['failed']} failed, {info['refused']} refused; ran {info['ran']} "
                 f"({info['resumed']} committed before) in {info['wall_s']:.1f} s"
                 + ("" if rate is None else f", {rate:.3g} cells/s")]
        lines += [f"wrote {f}" for f in info["files"]]
        emit("\n".join(lines))

    _, info = execute(spec, args.out, scheduler=args.scheduler, workers=workers,
                      resume=args.resume, progress=progress, deliver=deliver)
    bad = info["failed"] + info["refused"]
    if bad:
        raise CheckFailed(f"{bad} of {info['cells']} cells did not end ok (cells "
                          f"{', '.join(map(str, info['not_ok_cells'][:10]))}"
                          f"{', ...' if bad > 10 else ''}); see {info['out']}/summary.md")
    return 0


def sweep(study, *, out=None, scheduler=None, workers=None, resume=False, progress=False,
          axes=None, fixed=None, seeds=1, seed=0):
    """Run a study and return its table (a pandas DataFrame, one row per cell).

    ``rig.sweep`` takes either a Python function or a SPEC:

    * ``rig.sweep(func, axes={...}, fixed={...}, seeds=N, seed=0)``: the
      library's :func:`rig.workflows.sweep.function.sweep` (``func(**fixed,
      **point, seed=s)`` returning a dict of numbers);
    * ``rig.sweep(spec)``: a SPEC (TOML file or dict), whose option words are
      a command's: they are parsed here, once, by the command's own parser
      (:mod:`rig.cli.sweep_tasks`), and every output ``rig sweep`` writes
      (table, summary.md, figures) goes to ``out``. This is why ``rig.sweep``
      lives beside the command line: the words of a SPEC are the command
      line's, while everything a cell computes is the library's.

    Both run on a local SubprocessCluster by default, which works from a plain
    script without an ``if __name__ == "__main__":`` guard (its workers are
    fresh interpreters that never import the script; a function defined in
    the script reaches them by value, through cloudpickle).

    Parameters
    ----------
    study : callable, str, Path or dict
        A function, or a SPEC file (TOML) or the same structure as a dict (see
        docs/studies.md).
    out : str or Path, optional
        Where the outputs and the committed cells go (default: a temporary
        folder, removed afterwards).
    scheduler : str, optional
        ``"local"`` (a SubprocessCluster of ``workers`` processes; the default
        unless DASK_SCHEDULER_ADDRESS is set) or a scheduler's address.
    workers : int, optional
        Processes of the local cluster (default: the cores available).
    resume : bool
        Run only the cells not yet committed in ``out``.
    progress : bool
        Progress on stderr.
    axes, fixed, seeds, seed
        A function's grid (see :func:`rig.workflows.sweep.function.sweep`); a
        SPEC has its own.

    Returns
    -------
    pandas.DataFrame
        Failed cells are rows with ``status`` and ``error``; a SPEC or a grid
        that is refused raises :class:`rig.errors.ParameterError`.

    Examples
    --------
    >>> import rig
    >>> df = rig.sweep({"task": "response", "seeds": 2,
    ...                 "fixed": {"duration": "4", "engine": "lti"},
    ...                 "axes": {"ke": ["20", "66"]}}, workers=2)   # doctest: +SKIP
    >>> def f(a, seed):
    ...     return {"twice": 2 * a}
    >>> rig.sweep(f, axes={"a": [1, 2]}, workers=1)["twice"].tolist()   # doctest: +SKIP
    [2, 4]
    """
    if not (callable(study) or isinstance(study, (dict, str, os.PathLike))):
        raise TypeError(f"study={study!r} has type {type(study).__name__}; allowed: a function, a "
                        "SPEC file's path (TOML) or a SPEC as a dict")
    prog = SweepProgress(enabled=bool(progress))
    if callable(study):
        from rig.workflows.sweep.function import sweep as sweep_function
        return sweep_function(study, axes=axes, fixed=fixed, seeds=seeds, seed=seed,
                              scheduler=scheduler, workers=workers, out=out, resume=resume,
                              progress=prog if progress else None)
    if axes is not None or fixed is not None or seeds != 1 or seed != 0:
        raise ParameterError("axes=, fixed=, seeds= and seed= are a function's grid; a SPEC "
                             "has its own ([axes], [fixed], seeds, seed)",
                             arguments=("axes", "fixed", "seeds", "seed"))
    s = _load_spec(study)
    w = _workers(workers)
    if out is None:
        with tempfile.TemporaryDirectory(prefix="rig-sweep-") as tmp:
            df, _ = execute(s, os.path.join(tmp, "sweep"), scheduler=scheduler, workers=w,
                            resume=resume, progress=prog, words=("out", "resume=True"))
            return df
    df, _ = execute(s, out, scheduler=scheduler, workers=w, resume=resume, progress=prog,
                    words=("out", "resume=True"))
    return df

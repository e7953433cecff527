"""Run a sweep's cells that are not committed yet, committing each as it completes.

The task (what a cell runs) comes from the caller as a :class:`Task`: a SPEC's
task is made by the command line, which knows the commands' words
(:mod:`rig.cli.sweep_tasks`), a Python function's by :mod:`.function`; this
layer knows cells, seeds, Dask and the committed store. ``run_sweep`` returns when every
cell is committed; a signal or a lost scheduler propagates after the cells in
flight are cancelled, and every cell committed before stays in DIR/cells/. A
signal is held off Dask's blocking calls and raised between them
(:class:`rig.workflows.sweep.runner.SignalsHeld`).
"""

from __future__ import annotations

import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from rig.workflows.sweep.cells import Cell, make_cell
from rig.workflows.sweep.runner import connect, run_cells, signals_held
from rig.workflows.sweep.spec import Spec
from rig.workflows.sweep.store import CellStore


class Task(Protocol):
    """What a sweep needs to know about the task its cells run."""

    #: Seeds per cell (a response 1, a twitch 0, an identify cell one per recording + 1).
    n_streams: int
    #: Result columns (or prefixes ending in '.') the summary draws by default.
    headline: tuple[str, ...]

    def check(self, spec: Spec) -> None:
        """Refuse (ParameterError) any value of the SPEC the task's options do not allow."""

    def job(self, cell: Cell) -> tuple[Callable, object]:
        """The worker function (module level) and its picklable payload for one cell."""

    def seed_columns(self, cell: Cell) -> dict:
        """The cell's seeds as the table names them (``seed``, ``seed.0``, ...)."""

    def command(self, cell: Cell) -> str:
        """The shell command line that reruns the cell alone."""

    def columns(self, cell: Cell) -> dict:
        """The sweep's own columns of a cell (``truth.*``)."""

    # optional: ``message(cell, text, arguments) -> str``, a library error of the cell in
    # the task's words (a SPEC's: the command's flags for the Python arguments it names)


@dataclass(frozen=True)
class Progress:
    """Where a running sweep stands (handed to the progress callback)."""

    committed: int          # cells committed, this run and earlier ones
    total: int
    ran: int                # cells finished in this run
    todo: int               # cells this run set out to do
    failed: int             # cells of this run that did not end ok
    elapsed_s: float


@dataclass(frozen=True)
class Outcome:
    """What one call of :func:`run_sweep` did."""

    total: int
    resumed: int            # cells found committed at the start
    ran: int
    failed: int
    wall_s: float
    address: str | None


def record(task: Task, cell: Cell, outcome: dict | None, error: BaseException | None) -> dict:
    """The committed record of one finished cell."""
    rec = {"cell": cell.index, "point": cell.point, "rep": cell.rep, "options": cell.options,
           "seeds": task.seed_columns(cell), "command": task.command(cell),
           "columns": task.columns(cell)}
    if error is not None or not isinstance(outcome, dict):
        msg = f"{type(error).__name__}: {error}" if error is not None else "no result"
        return {**rec, "status": "failed", "error": f"the cell could not run ({msg})",
                "result": None, "wall_s": None, "host": None}
    error = outcome.get("error")
    if error and outcome.get("arguments") and hasattr(task, "message"):
        error = task.message(cell, error, outcome["arguments"])   # in the task's own words
    return {**rec, "status": outcome.get("status", "failed"), "error": error,
            "result": outcome.get("result"), "wall_s": outcome.get("wall_s"),
            "host": outcome.get("host")}


def run_sweep(spec: Spec, folder, task: Task, *, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False,
              progress: Callable[[Progress], None] | None = None,
              on_connect: Callable[[object], None] | None = None,
              words: tuple[str, str] = ("out", "resume=True")) -> Outcome:
    """Run every cell of ``spec`` not yet committed in ``folder/cells`` (the caller holds
    ``folder``'s lock) and commit each as its future completes. ``words``: the folder
    and the resume switch as the caller's messages name them (the command line:
    ``("--out", "--resume")``)."""
    t0 = time.perf_counter()
    store = CellStore(folder, spec)
    done = store.start(resume=resume, option=words[0], resume_word=words[1])
    todo = [i for i in range(spec.n_cells) if i not in done]
    counts = {"ran": 0, "failed": 0}
    address = None

    def report() -> None:
        if progress is not None:
            progress(Progress(len(done) + counts["ran"], spec.n_cells, counts["ran"],
                              len(todo), counts["failed"], time.perf_counter() - t0))

    def submit_args(idx: int):
        return task.job(make_cell(spec, idx, task.n_streams))

    def on_done(idx: int, outcome, error) -> None:
        rec = record(task, make_cell(spec, idx, task.n_streams), outcome, error)
        store.commit(rec)
        counts["ran"] += 1
        counts["failed"] += rec["status"] != "ok"
        report()

    report()
    if todo:
        # SIGINT/SIGTERM are raised only between Dask's calls: one landing inside them
        # leaves distributed's event loop a failing callback, logged on stderr
        with signals_held() as held:
            conn = None
            try:
                conn = connect(scheduler, workers, cells=len(todo))
                held.deliver()            # a signal during the cluster's start
            except BaseException:
                if conn is not None:
                    conn.close()
                store.discard()           # refused or stopped before any cell: leave nothing
                raise
            address = conn.address
            try:
                if on_connect is not None:
                    on_connect(conn)
                # a fresh token per run: a killed client's keys may linger on a shared scheduler
                key = f"rig-cell-{spec.digest()[:10]}-{secrets.token_hex(3)}"
                run_cells(conn, todo, submit_args, on_done, key_prefix=key,
                          checkpoint=held.deliver)
            finally:
                conn.close()
    return Outcome(spec.n_cells, len(done), counts["ran"], counts["failed"],
                   time.perf_counter() - t0, address)

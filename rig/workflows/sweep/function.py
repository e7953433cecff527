"""A sweep of a plain Python function: its grid, its cells and its table.

``sweep(func, axes={...}, fixed={...}, seeds=N)`` runs ``func(**fixed,
**point, seed=s)`` for every point of the product of the axes (the first axis
slowest) times ``seeds`` repeats, on the same machinery as a SPEC
(:mod:`.run`: Dask, the committed store, resume): the same seeding rule
(:func:`rig.workflows.sweep.cells.cell_seeds`: a cell's seed depends only on
``seed``, its point and its repeat), the same resume rule (``out=`` holds
``cells/``; ``resume=True`` runs only the cells not committed, and refuses
another grid naming what changed) and the same table (:func:`.table.frame`:
the returned dict flattened as a SPEC's rows are).
"""

from __future__ import annotations

import inspect
import math
import numbers
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

from rig.errors import OutputError, ParameterError
from rig.workflows.sweep.calls import run_cell
from rig.workflows.sweep.spec import MAX_CELLS, MAX_SEEDS, Axis, Spec


def _name(func) -> str:
    mod = getattr(func, "__module__", None) or "?"
    return f"{mod}.{getattr(func, '__qualname__', type(func).__name__)}"


def _value(v, where: str):
    """A grid value as the table and the committed cells keep it (JSON scalars)."""
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        v = v.item()                     # numpy scalars
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real) and math.isfinite(float(v)):
        return float(v)
    raise ParameterError(f"{where} = {v!r}; allowed: numbers (finite), strings, True/False "
                         "or None (what a table cell and a committed cell can hold)",
                         arguments=(where.split("[")[0],))


def grid(func, axes: dict | None, fixed: dict | None, seeds: int, seed: int) -> Spec:
    """The sweep of ``func`` as a :class:`Spec` (its digest names it in ``out/cells``)."""
    if not callable(func):
        raise ParameterError(f"func={func!r} is not callable", arguments=("func",))
    for name, v, low, high in (("seeds", seeds, 1, MAX_SEEDS), ("seed", seed, 0, 2 ** 63 - 1)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not low <= v <= high:
            raise ParameterError(f"{name}={v!r}; allowed: an integer >= {low} and <= {high:,}",
                                 arguments=(name,))
    for name, table in (("axes", axes), ("fixed", fixed)):
        if table is not None and not isinstance(table, Mapping):
            raise TypeError(f"{name}={table!r} has type {type(table).__name__}; allowed: a dict of "
                            "argument name -> " + ("list of values" if name == "axes"
                                                   else "value"))
    axes, fixed = dict(axes or {}), dict(fixed or {})
    for name, table in (("axes", axes), ("fixed", fixed)):
        for k in table:
            if not isinstance(k, str) or not k.isidentifier():
                raise ParameterError(f"{name} key {k!r} is not a keyword argument name",
                                     arguments=(name,))
            if k == "seed":
                raise ParameterError(f"{name}['seed']: the sweep passes seed= itself (from "
                                     "seed= and the cell); allowed: any other argument",
                                     arguments=(name,))
    both = sorted(set(axes) & set(fixed))
    if both:
        raise ParameterError(f"{', '.join(both)} in both axes= and fixed=; each argument is "
                             "in one of them", arguments=("axes", "fixed"))
    out = []
    for k, vals in axes.items():
        if isinstance(vals, (str, bytes, dict)) or not hasattr(vals, "__iter__"):
            raise ParameterError(f"axes[{k!r}] = {vals!r} is not a list of values",
                                 arguments=("axes",))
        vals = [_value(v, f"axes[{k!r}]") for v in vals]
        if not vals:
            raise ParameterError(f"axes[{k!r}] is empty; allowed: one or more values",
                                 arguments=("axes",))
        out.append(Axis((k,), tuple((v,) for v in vals), f"axes[{k!r}]"))
    fixed = {k: _value(v, f"fixed[{k!r}]") for k, v in fixed.items()}
    spec = Spec(task=f"function {_name(func)}", fixed=fixed, axes=tuple(out), seeds=int(seeds),
                seed=int(seed), source_name="rig.sweep")
    if spec.n_cells > MAX_CELLS:
        raise ParameterError(f"the sweep has {spec.n_cells:,} cells; allowed: at most "
                             f"{MAX_CELLS:,}", arguments=("axes", "seeds"))
    return spec


class FunctionTask:
    """The :class:`rig.workflows.sweep.Task` of a Python function: one seed per cell."""

    n_streams = 1
    headline: tuple[str, ...] = ()

    def __init__(self, func, spec: Spec) -> None:
        self.func = func
        self.spec = spec

    def kwargs(self, cell) -> dict:
        return {**cell.options, **self.spec.fixed, "seed": cell.seeds[0]}

    def check(self, spec: Spec) -> None:
        """The function takes every argument of the grid and ``seed`` (no call yet)."""
        first = {o: v for a in spec.axes for o, v in zip(a.options, a.values[0])}
        try:
            sig = inspect.signature(self.func)
        except (TypeError, ValueError):
            return                      # a builtin without a signature: its call will tell
        try:
            sig.bind(**spec.fixed, **first, seed=0)
        except TypeError as exc:
            raise ParameterError(f"{_name(self.func)} cannot be called as func(**fixed, "
                                 f"**point, seed=...): {exc}", arguments=("func",)) from None

    def job(self, cell):
        return run_cell, {"kind": "function", "func": self.func, "kwargs": self.kwargs(cell)}

    def seed_columns(self, cell) -> dict:
        return {"seed": cell.seeds[0]}

    def command(self, cell) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.kwargs(cell).items())
        return f"{getattr(self.func, '__qualname__', 'func')}({args})"

    def columns(self, cell) -> dict:
        return {}


def sweep(func, *, axes: dict | None = None, fixed: dict | None = None, seeds: int = 1,
          seed: int = 0, scheduler: str | None = None, workers: int | None = None,
          out=None, resume: bool = False, progress=None):
    """Run ``func(**fixed, **point, seed=s)`` over a grid; one table row per cell.

    Parameters
    ----------
    func : callable
        Returns a dict of numbers (nested dicts are flattened with dots, a
        ``ci95`` pair as ``….ci95.lo``/``….ci95.hi``, as a SPEC's rows are).
        Defined in a script, it reaches the workers by value (cloudpickle);
        defined in a module, the workers import that module.
    axes : dict
        Argument name -> list of values (numbers, strings, bools); the grid is
        their product, the first axis slowest.
    fixed : dict
        Arguments every cell gets.
    seeds : int
        Repeats of every point (each its own ``seed``).
    seed : int
        The sweep's entropy: cell ``i`` gets
        ``SeedSequence(seed, spawn_key=(point, repeat))``'s first 63 bits, so a
        cell's seed never depends on the worker or the order (the rule of a
        SPEC's ``seed``).
    scheduler : str, optional
        ``"local"`` (default unless DASK_SCHEDULER_ADDRESS is set: a
        SubprocessCluster of ``workers`` processes, which works from a plain
        script without a ``__main__`` guard) or a Dask scheduler's address.
    workers : int, optional
        Processes of the local cluster (default: the cores available).
    out : str or Path, optional
        Keep the committed cells (``out/cells``) and write ``results.parquet``
        and ``results.csv`` there; default: a temporary folder, removed.
    resume : bool
        With ``out``: run only the cells not committed there (the grid must be
        the same; another is refused naming what changed).
    progress : callable, optional
        Called with a :class:`rig.workflows.sweep.Progress` as cells finish.

    Returns
    -------
    pandas.DataFrame
        Columns ``cell``, ``point``, ``rep``, one per axis, ``seed``,
        ``status`` (``ok``/``failed``/``refused``), ``error``, ``command``
        (the call that reruns the cell), the function's numbers, ``wall_s``,
        ``host``. A cell whose call raised is a row with its ``error``.

    Examples
    --------
    >>> import rig
    >>> def f(a, b, seed):
    ...     return {"sum": a + b, "seed_even": seed % 2 == 0}
    >>> df = rig.sweep(f, axes={"a": [1, 2]}, fixed={"b": 10}, seeds=2,
    ...                workers=1)                                   # doctest: +SKIP
    >>> list(df["sum"])                                             # doctest: +SKIP
    [11, 11, 12, 12]
    """
    from rig.workflows.sweep.run import run_sweep
    from rig.workflows.sweep.store import CellStore
    from rig.workflows.sweep.table import frame, write_csv, write_parquet
    spec = grid(func, axes, fixed, seeds, seed)
    task = FunctionTask(func, spec)
    task.check(spec)
    if workers is not None and (isinstance(workers, bool) or not isinstance(
            workers, numbers.Integral) or workers < 1):
        raise ParameterError(f"workers={workers!r}; allowed: an integer >= 1",
                             arguments=("workers",))
    if resume and out is None:
        raise ParameterError("resume=True needs out= (the folder that holds the cells)",
                             arguments=("resume", "out"))

    def run(folder):
        run_sweep(spec, folder, task, scheduler=scheduler, workers=workers, resume=resume,
                  progress=progress, words=("out", "resume=True"))
        return frame(list(CellStore(folder, spec).records()), spec.axis_options,
                     axis_text=False)

    if out is None:
        with tempfile.TemporaryDirectory(prefix="rig-sweep-") as tmp:
            return run(os.path.join(tmp, "sweep"))
    folder = Path(out)
    df = run(folder)
    for name, write in (("results.parquet", write_parquet), ("results.csv", write_csv)):
        tmp = folder / f".tmp-{os.getpid()}.{name}"          # all of it or nothing
        try:
            write(df, tmp)
            os.replace(tmp, folder / name)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise OutputError(f"cannot write {str(folder / name)!r}: "
                              f"{exc.strerror or exc}") from None
    return df

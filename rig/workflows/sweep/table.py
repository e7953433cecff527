"""The sweep's table: one row per committed cell (pandas; written as Parquet and CSV).

Columns, in order: ``cell``, ``point``, ``rep``, one column per axis option
(named after it, e.g. ``ke``), the cell's seeds (``seed``; an identify cell
also ``seed.0``, ``seed.1``, ... and ``identify_seed``), ``status`` (``ok`` /
``failed`` / ``refused``), ``error``, ``command`` (the command line that
reruns the cell alone), then the task's ``--json`` numbers (nested keys
joined with a dot, a ``ci95`` pair as ``….ci95.lo`` / ``….ci95.hi``, lists of
objects by position, booleans and strings kept; arrays stay in the cell's own
file under DIR/cells/), the sweep's own columns (``truth.*`` where the task
has a truth), and last ``wall_s`` and ``host``, the only two that differ
between two runs of the same SPEC.
"""

from __future__ import annotations

import json
import math
import numbers

#: Lists of objects longer than this stay in the cell's file only.
MAX_LIST_ROWS = 32
ID_COLUMNS = ("cell", "point", "rep")
TAIL_COLUMNS = ("wall_s", "host")


def _scalar(v) -> bool:
    return v is None or isinstance(v, (bool, str, numbers.Real))


def flatten(obj: dict, prefix: str = "") -> dict:
    """A task's JSON as flat columns (see the module docstring); arrays are left out."""
    out: dict = {}
    for k, v in obj.items():
        name = f"{prefix}.{k}" if prefix else str(k)
        if k == "ci95" and (v is None or (isinstance(v, list) and len(v) == 2
                                          and all(_scalar(x) for x in v))):
            lo, hi = (None, None) if v is None else v
            out[f"{name}.lo"], out[f"{name}.hi"] = lo, hi
        elif isinstance(v, dict):
            out.update(flatten(v, name))
        elif isinstance(v, list):
            if v and len(v) <= MAX_LIST_ROWS and all(isinstance(x, dict) for x in v):
                for j, x in enumerate(v):
                    out.update(flatten(x, f"{name}.{j}"))
            # other arrays (spectra, traces, lists of names) stay in the cell's file
        elif _scalar(v):
            out[name] = v
    return out


def axis_column(values) -> list:
    """An axis's texts as numbers where every value is a plain number, else as text."""
    def num(v):
        if isinstance(v, (bool, list)):
            raise ValueError
        x = float(v)
        if math.isnan(x):
            raise ValueError
        return x
    try:
        return [num(v) for v in values]
    except (TypeError, ValueError):
        # a list (an option given several times) as the SPEC writes it, not Python's repr
        return [json.dumps(v) if isinstance(v, list) else
                v if isinstance(v, (bool, str)) or v is None else str(v) for v in values]


def rows(records, axis_options: list[str]) -> tuple[list[dict], list[str]]:
    """Flat rows of committed records, and the column order."""
    reserved = set(ID_COLUMNS) | set(TAIL_COLUMNS) | set(axis_options) | {"status", "error",
                                                                          "command"}
    head = [*ID_COLUMNS, *axis_options]
    seed_cols: list[str] = []
    result_cols: dict[str, None] = {}
    extra_cols: dict[str, None] = {}
    out = []
    for rec in records:
        row = {k: rec[k] for k in ID_COLUMNS}
        row.update({k: rec["options"].get(k) for k in axis_options})
        for k, v in rec.get("seeds", {}).items():
            row[k] = v
            if k not in seed_cols:
                seed_cols.append(k)
        row.update(status=rec["status"], error=rec.get("error"), command=rec.get("command"))
        for k, v in flatten(rec.get("result") or {}).items():
            k = f"result.{k}" if k in reserved or k in seed_cols else k
            row[k] = v
            result_cols.setdefault(k)
        for k, v in (rec.get("columns") or {}).items():
            row[k] = v
            extra_cols.setdefault(k)
        row["wall_s"], row["host"] = rec.get("wall_s"), rec.get("host")
        out.append(row)
    order = [*head, *seed_cols, "status", "error", "command", *result_cols,
             *[c for c in extra_cols if c not in result_cols], *TAIL_COLUMNS]
    return out, order


def frame(records, axis_options: list[str], *, axis_text: bool = True):
    """The table as a pandas DataFrame, rows in cell order.

    ``axis_text``: the axis values are a SPEC's texts, turned into numbers
    where every value is one (:func:`axis_column`); False: Python values, kept
    as given (a sweep of a function).
    """
    import pandas as pd
    recs = sorted(records, key=lambda r: r["cell"])
    data, order = rows(recs, axis_options)
    cols = {c: [r.get(c) for r in data] for c in order}
    for c in axis_options if axis_text else ():
        cols[c] = axis_column(cols[c])
    for c, vals in cols.items():
        kinds = {type(v) for v in vals if v is not None}
        if str in kinds and len(kinds) > 1 or (bool in kinds and kinds - {bool}):
            cols[c] = [None if v is None else str(v) for v in vals]   # one type per column
    df = pd.DataFrame(cols, columns=order)
    for c in order:
        if df[c].dtype == object and all(isinstance(v, bool) or v is None for v in cols[c]) \
                and any(v is not None for v in cols[c]):
            df[c] = df[c].astype("boolean")
    return df


def write_parquet(df, path) -> None:
    df.to_parquet(path, index=False, engine="pyarrow")


def write_csv(df, path) -> None:
    df.to_csv(path, index=False)

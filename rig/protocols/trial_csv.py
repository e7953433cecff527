"""A lab's CSV trial for ``rig analyze``: time, length, force and stimulus columns.

The table (UTF-8 or UTF-16 with a byte-order mark; ``#`` lines and blank lines
skipped; any column order; other columns ignored)::

    time_s,length_mm,force_mN,stimulus
    0.0000,0.000,12.5,0
    0.0001,0.003,12.6,1

* ``time_s``: s, uniformly sampled (the rig's one time-uniformity rule,
  :func:`rig.io.checks.grid_break`);
* ``length_mm`` or ``length_m``: the length change, lengthening positive;
* ``force_mN`` or ``force_N``: the force;
* ``stimulus``: the stimulus channel per sample (0/1, or counts >= 0).

A column in another unit (``length_cm``, ``force_g``) or a missing one is
refused naming the file and line 1 of the table (its header); a value that is
not a number, a row of the wrong width or a break in the time grid names its line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rig.io.checks import decode_text, grid_break, input_error, regular_file

__all__ = ["COLUMNS", "read_trial_csv"]

#: Column -> (quantity, factor to SI).
COLUMNS = {"time_s": ("time", 1.0), "length_mm": ("length", 1e-3), "length_m": ("length", 1.0),
           "force_mN": ("force", 1e-3), "force_N": ("force", 1.0), "stimulus": ("stimulus", 1.0)}
_NEEDED = ("time", "length", "force", "stimulus")


def _header(p, names: list[str], line: int) -> dict:
    found: dict[str, tuple[int, float, str]] = {}
    for k, name in enumerate(names):
        base = name.split("_")[0]
        if name in COLUMNS:
            what, factor = COLUMNS[name]
            if what in found:
                raise input_error(p, f"line {line}: two {what} columns ({found[what][2]!r} and "
                                     f"{name!r}); allowed: one")
            found[what] = (k, factor, name)
        elif base in ("time", "length", "force", "stimulus"):
            allowed = ", ".join(c for c in COLUMNS if c.startswith(base))
            raise input_error(p, f"line {line}: column {name!r} is in a unit the rig does not "
                                 f"read; allowed: {allowed}")
    missing = [w for w in _NEEDED if w not in found]
    if missing:
        raise input_error(p, f"line {line}: no {', '.join(missing)} column; the header needs "
                             "time_s, length_mm (or length_m), force_mN (or force_N) and "
                             f"stimulus, got {','.join(names)!r}")
    return found


def read_trial_csv(path):
    """Read a lab CSV trial into SI.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    time_s, length_m, force_N, stimulus : ndarray
        s, m, N and the stimulus channel (float).

    Raises
    ------
    ParameterError
        Naming the file and the line: see the module docstring.
    """
    p = Path(path)
    regular_file(p, p)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise input_error(p, f"cannot be read ({exc.strerror})") from None
    lines = decode_text(p, raw).splitlines()
    rows = [(n + 1, s) for n, s in enumerate(lines) if s.strip() and not s.lstrip().startswith("#")]
    if not rows:
        raise input_error(p, "has no header and no samples (expected time_s, length_mm, "
                             "force_mN, stimulus columns)")
    head_line, head = rows[0]
    names = [c.strip() for c in head.split(",")]
    cols = _header(p, names, head_line)
    if len(rows) < 4:
        raise input_error(p, f"line {head_line}: {len(rows) - 1} sample row(s); allowed: >= 3")
    table = np.empty((len(rows) - 1, len(names)))
    for i, (n, text) in enumerate(rows[1:]):
        cells = text.split(",")
        if len(cells) != len(names):
            raise input_error(p, f"line {n}: {len(cells)} values, the header has {len(names)}")
        for k in (c[0] for c in cols.values()):
            try:
                table[i, k] = float(cells[k])
            except ValueError:
                raise input_error(p, f"line {n}: {names[k]} = {cells[k].strip()!r} is not a "
                                     "number") from None
            if not np.isfinite(table[i, k]):
                raise input_error(p, f"line {n}: {names[k]} = {cells[k].strip()!r}; allowed: "
                                     "finite numbers")
    line_of = [n for n, _ in rows[1:]]
    out = {w: table[:, k] * f for w, (k, f, _) in cols.items()}
    t = out["time"]
    k = grid_break(t)
    if k is not None or not t[-1] > t[0]:
        k = 1 if k is None else k
        raise input_error(p, f"line {line_of[k]}: time_s = {t[k]:.10g} s breaks the uniform "
                             "sampling of the rows before it (a repeated, missing or "
                             "out-of-order row?)")
    s = out["stimulus"]
    if np.any(s < 0):
        j = int(np.argmax(s < 0))
        raise input_error(p, f"line {line_of[j]}: stimulus = {s[j]:g}; allowed: >= 0")
    return t, out["length"], out["force"], s

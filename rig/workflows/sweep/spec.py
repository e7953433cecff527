"""A study as a file: read and check a sweep's SPEC (TOML) before any work.

A SPEC names a task (a ``rig`` command), the options every cell shares
(``[fixed]``), the options that vary (``[axes]``: one list or one range per
option; ``[[zip]]``: lists that move together) and the number of Monte Carlo
repeats of every point (``seeds``)::

    task = "response"
    seeds = 20                 # repeats of every point (default 1)
    seed = 0                   # entropy of the cells' seeds (default 0)
    [fixed]
    duration = "32"
    noise = "5%"
    [axes]
    C = { start = 200, stop = 400, num = 3 }          # or scale = "log", unit = "%"
    beta = ["10", "13.05"]
    [[zip]]
    ke = ["20", "66", "66"]
    M = ["0", "0", "300"]

``task = "identify"`` adds ``[[recording]]`` tables (the options of each
recording its cells simulate with ``rig response``, e.g. its load) and an
``[identify]`` table (identify's own options). ``[report] results = [...]``
names the result columns the summary draws (default: the task's headline).

This module checks the structure only (tables, names, lists, ranges, the
number of cells) and turns every value into the text a command line would
carry; whether a value is allowed is for the command's own option parser
(:mod:`rig.cli.options`), which the sweep runs on every value before any cell.
Everything here raises :class:`rig.errors.ParameterError` (exit 2).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from rig.errors import ParameterError

#: More cells than this in one sweep are refused (a typo such as num = 1e9, before any work).
MAX_CELLS = 1_000_000
#: Most Monte Carlo repeats of one point.
MAX_SEEDS = 100_000
TOP_KEYS = ("task", "title", "seeds", "seed", "fixed", "axes", "zip", "recording", "identify",
            "report")
RANGE_KEYS = ("start", "stop", "num", "scale", "unit")


@dataclass(frozen=True)
class Axis:
    """One dimension of the grid: one option, or the options of a zip, and their values.

    ``values[j]`` holds one value per option of ``options`` (in that order);
    each value is the text a command line carries, a list of texts (an option
    given several times, such as identify's ``--fix``) or a bool (a flag).
    """

    options: tuple[str, ...]
    values: tuple[tuple, ...]
    source: str                       # "[axes] C" or "[[zip]] 1" (for messages)

    def __len__(self) -> int:
        return len(self.values)

    def label(self, j: int) -> str:
        return ", ".join(f"{o}={_text(v)}" for o, v in zip(self.options, self.values[j]))


@dataclass(frozen=True)
class Spec:
    """A checked SPEC: the task, its fixed options, axes, seeds and (identify) recordings."""

    task: str
    fixed: dict
    axes: tuple[Axis, ...]
    seeds: int = 1
    seed: int = 0
    recordings: tuple[dict, ...] = ()
    identify: dict = field(default_factory=dict)
    report: dict = field(default_factory=dict)
    title: str = ""
    source_text: str = ""             # the SPEC as written (copied to DIR/spec.toml)
    source_name: str = "SPEC"

    def __repr__(self) -> str:
        axes = ", ".join(f"{'+'.join(a.options)} ({len(a)})" for a in self.axes) or "no axes"
        recs = f", {len(self.recordings)} recording(s)" if self.recordings else ""
        return (f"<Spec {self.title or self.task!r}: {self.n_points} point(s) x {self.seeds} "
                f"seed(s) = {self.n_cells} cell(s); axes {axes}{recs}>")

    @property
    def n_points(self) -> int:
        return math.prod(len(a) for a in self.axes)

    @property
    def n_cells(self) -> int:
        return self.n_points * self.seeds

    @property
    def axis_options(self) -> list[str]:
        return [o for a in self.axes for o in a.options]

    def canonical(self) -> dict:
        """What the cells depend on, as plain JSON (resume compares it, the hash names it)."""
        return {"task": self.task, "seeds": self.seeds, "seed": self.seed,
                "fixed": dict(sorted(self.fixed.items())),
                "axes": [{"options": list(a.options), "values": [list(v) for v in a.values]}
                         for a in self.axes],
                "recordings": [dict(sorted(r.items())) for r in self.recordings],
                "identify": dict(sorted(self.identify.items()))}

    def digest(self) -> str:
        """SHA-256 of :meth:`canonical` (hex): the sweep's identity in DIR/cells/."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def _text(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(map(str, v)) + "]"
    return str(v).lower() if isinstance(v, bool) else str(v)


def number_text(x: float) -> str:
    """A number as a command line carries it: ``200`` for 200.0, else Python's shortest repr."""
    x = float(x)
    if math.isfinite(x) and x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def value_text(v, where: str):
    """A SPEC value as option text: strings as written, numbers as text, bools as flags."""
    if isinstance(v, bool):
        return v
    if isinstance(v, str):
        return v
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return number_text(v)
    if isinstance(v, list):
        if not v:
            raise ParameterError(f"{where} = [] is an empty list; allowed: one or more values")
        for x in v:
            if isinstance(x, (list, dict, bool)):
                raise ParameterError(f"{where} holds {x!r}; allowed in a repeated option: "
                                     "strings or numbers")
        return [value_text(x, where) for x in v]
    raise ParameterError(f"{where} = {v!r} is not a value; allowed: a string, a number, "
                         "true/false or a list of them")


def range_values(rng: dict, where: str) -> list[str]:
    """``{start, stop, num, scale = "linear"|"log", unit = ""}`` as option texts."""
    bad = sorted(set(rng) - set(RANGE_KEYS))
    if bad:
        raise ParameterError(f"{where} has unknown key(s) {', '.join(bad)}; allowed: "
                             f"{', '.join(RANGE_KEYS)}")
    for k in ("start", "stop", "num"):
        if k not in rng:
            raise ParameterError(f"{where} needs {k}; a range is {{start, stop, num}} "
                                 "(scale = 'log' and unit are optional)")
    num = rng["num"]
    if isinstance(num, bool) or not isinstance(num, int):
        raise ParameterError(f"{where}: num = {num!r} is not an integer; allowed: an integer "
                             f">= 1 and <= {MAX_CELLS}")
    if num < 1:
        raise ParameterError(f"{where}: num = {num} makes an empty axis; allowed: an integer "
                             f">= 1 and <= {MAX_CELLS}")
    if num > MAX_CELLS:
        raise ParameterError(f"{where}: num = {num} gives more cells than a sweep may have; "
                             f"allowed: an integer >= 1 and <= {MAX_CELLS}")
    ends = []
    for k in ("start", "stop"):
        v = rng[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f"{where}: {k} = {v!r} is not a finite number; allowed: a "
                                 "number (the unit goes in unit = '...')")
        ends.append(float(v))
    scale = rng.get("scale", "linear")
    unit = rng.get("unit", "")
    if not isinstance(unit, str):
        raise ParameterError(f"{where}: unit = {unit!r} is not text; allowed: e.g. '%', 'g'")
    import numpy as np
    if scale == "linear":
        xs = np.linspace(ends[0], ends[1], num)
    elif scale == "log":
        if min(ends) <= 0:
            raise ParameterError(f"{where}: scale = 'log' needs start and stop > 0; got "
                                 f"start = {rng['start']!r}, stop = {rng['stop']!r}")
        xs = np.geomspace(ends[0], ends[1], num)
    else:
        raise ParameterError(f"{where}: scale = {scale!r}; allowed: 'linear' or 'log'")
    return [number_text(x) + unit for x in xs]


def axis_values(raw, where: str) -> list:
    """An axis's values: a non-empty list, or a range table."""
    if isinstance(raw, dict):
        return range_values(raw, where)
    if not isinstance(raw, list):
        raise ParameterError(f"{where} = {raw!r} is not a list or a range; allowed: "
                             "['a', 'b', ...] or {start, stop, num}")
    if not raw:
        raise ParameterError(f"{where} = [] is an empty axis; allowed: a list of one or more "
                             "values, or a range {start, stop, num}")
    return [value_text(v, where) for v in raw]


def _table(raw: dict, key: str, name: str) -> dict:
    t = raw.get(key, {})
    if not isinstance(t, dict):
        raise ParameterError(f"{name}: {key} is not a table; write it as [{key}]")
    return t


def parse_spec(raw: dict, *, source_text: str = "", source_name: str = "SPEC") -> Spec:
    """Check a SPEC's structure (already read from TOML) and return a :class:`Spec`."""
    if not isinstance(raw, dict):
        raise ParameterError(f"{source_name} is not a TOML table")
    bad = sorted(set(raw) - set(TOP_KEYS))
    if bad:
        raise ParameterError(f"{source_name}: unknown key(s) {', '.join(bad)}; allowed: "
                             f"{', '.join(TOP_KEYS)}")
    task = raw.get("task")
    if not isinstance(task, str) or not task:
        raise ParameterError(f"{source_name}: task = {task!r}; allowed: the name of a rig "
                             "command, e.g. task = \"response\"")
    seeds = _integer(raw.get("seeds", 1), f"{source_name}: seeds", 1, MAX_SEEDS)
    seed = _integer(raw.get("seed", 0), f"{source_name}: seed", 0, 2 ** 63 - 1)
    fixed_raw = _table(raw, "fixed", source_name)
    fixed = {k: value_text(v, f"[fixed] {k}") for k, v in fixed_raw.items()}
    seen = {k: "[fixed]" for k in fixed}
    axes = []
    for k, v in _table(raw, "axes", source_name).items():
        where = f"[axes] {k}"
        _once(k, where, seen)
        axes.append(Axis((k,), tuple((x,) for x in axis_values(v, where)), where))
    zips = raw.get("zip", [])
    if isinstance(zips, dict):
        zips = [zips]
    if not isinstance(zips, list):
        raise ParameterError(f"{source_name}: zip is not a list of tables; write [[zip]]")
    for n, z in enumerate(zips, 1):
        where = f"[[zip]] {n}"
        if not isinstance(z, dict) or not z:
            raise ParameterError(f"{where} is empty; allowed: two or more options with lists "
                                 "of the same length")
        cols = {}
        for k, v in z.items():
            _once(k, f"{where} {k}", seen)
            cols[k] = axis_values(v, f"{where} {k}")
        lengths = {k: len(v) for k, v in cols.items()}
        if len(set(lengths.values())) != 1:
            raise ParameterError(f"{where}: the lists move together and need one length; got "
                                 + ", ".join(f"{k} {n_}" for k, n_ in lengths.items()))
        axes.append(Axis(tuple(cols), tuple(zip(*cols.values())), where))
    n_cells = math.prod(len(a) for a in axes) * seeds
    if n_cells > MAX_CELLS:
        sizes = " x ".join(f"{len(a)} ({a.source})" for a in axes)
        raise ParameterError(f"{source_name} has {n_cells:,} cells ({sizes} x {seeds} seeds); "
                             f"allowed: at most {MAX_CELLS:,} cells in one sweep")
    recordings = _recordings(raw, task, source_name, seen)
    ident = _table(raw, "identify", source_name)
    if ident and task != "identify":
        raise ParameterError(f"{source_name}: [identify] is only for task = \"identify\"")
    ident = {k: value_text(v, f"[identify] {k}") for k, v in ident.items()}
    report = _table(raw, "report", source_name)
    results = report.get("results", [])
    if not isinstance(results, list) or not all(isinstance(r, str) for r in results):
        raise ParameterError(f"[report] results = {results!r}; allowed: a list of result "
                             "column names (or prefixes ending in '.')")
    bad = sorted(set(report) - {"results"})
    if bad:
        raise ParameterError(f"[report] has unknown key(s) {', '.join(bad)}; allowed: results")
    title = raw.get("title", "")
    if not isinstance(title, str):
        raise ParameterError(f"{source_name}: title = {title!r} is not text")
    return Spec(task=task, fixed=fixed, axes=tuple(axes), seeds=seeds, seed=seed,
                recordings=recordings, identify=ident, report={"results": results},
                title=title, source_text=source_text, source_name=source_name)


def _once(key: str, where: str, seen: dict) -> None:
    if key in seen:
        raise ParameterError(f"{where}: option {key!r} is already in {seen[key]}; each option "
                             "appears in exactly one of [fixed], [axes] or one [[zip]]")
    seen[key] = where.rsplit(" ", 1)[0] if where.startswith("[[zip]]") else where.split(" ")[0]


def _integer(v, where: str, low: int, high: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not (low <= v <= high):
        shown = json.dumps(v) if isinstance(v, (bool, str)) else repr(v)     # as TOML writes it
        raise ParameterError(f"{where} = {shown}; allowed: an integer >= {low} and <= {high:,}")
    return v


def _recordings(raw: dict, task: str, name: str, seen: dict) -> tuple[dict, ...]:
    recs = raw.get("recording", [])
    if isinstance(recs, dict):
        recs = [recs]
    if not isinstance(recs, list):
        raise ParameterError(f"{name}: recording is not a list of tables; write [[recording]]")
    if task != "identify":
        if recs:
            raise ParameterError(f"{name}: [[recording]] is only for task = \"identify\"")
        return ()
    if not recs:
        raise ParameterError(f"{name}: task = \"identify\" needs one or more [[recording]] "
                             "tables (the options of each recording, e.g. ke = \"20\")")
    out = []
    for n, r in enumerate(recs, 1):
        if not isinstance(r, dict):
            raise ParameterError(f"[[recording]] {n} is not a table")
        for k in r:
            if k in seen:
                raise ParameterError(f"[[recording]] {n} {k}: option {k!r} is already in "
                                     f"{seen[k]}; an option is shared by all recordings or "
                                     "set per recording, not both")
        out.append({k: value_text(v, f"[[recording]] {n} {k}") for k, v in r.items()})
    return tuple(out)


def read_spec(path) -> Spec:
    """Read a SPEC file (TOML); a missing or malformed file is a ParameterError naming it."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ParameterError(f"SPEC {str(path)!r} cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ParameterError(f"SPEC {str(path)!r} is not UTF-8 text") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"SPEC {str(path)!r} is not valid TOML ({exc})") from None
    return parse_spec(raw, source_text=text, source_name=f"SPEC {str(path)!r}")


def spec_changes(old: dict, new: dict) -> list[str]:
    """What differs between two canonical SPECs, one line per key (for --resume)."""
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            for kk in sorted(set(a) | set(b)):
                if a.get(kk) != b.get(kk):
                    out.append(f"{k}.{kk}: {_short(a.get(kk))} -> {_short(b.get(kk))}")
        else:
            out.append(f"{k}: {_short(a)} -> {_short(b)}")
    return out


def _short(v) -> str:
    s = "absent" if v is None else json.dumps(v)
    return s if len(s) <= 80 else s[:77] + "..."


def _toml_key(k: str) -> str:
    import re
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise ParameterError(f"SPEC value {v!r} cannot be written as TOML")


def to_toml(raw: dict) -> str:
    """A SPEC given as a dict (``rig.sweep``), written as the TOML file it stands for."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in raw.items()
             if not isinstance(v, (dict, list)) or (isinstance(v, list) and not
                                                    any(isinstance(x, dict) for x in v))]
    for k, v in raw.items():
        if isinstance(v, dict):
            lines += ["", f"[{_toml_key(k)}]"]
            lines += [f"{_toml_key(kk)} = {_toml_value(x)}" for kk, x in v.items()]
        elif isinstance(v, list) and any(isinstance(x, dict) for x in v):
            for t in v:
                lines += ["", f"[[{_toml_key(k)}]]"]
                lines += [f"{_toml_key(kk)} = {_toml_value(x)}" for kk, x in t.items()]
    return "\n".join(lines) + "\n"

"""The rig's own recording files, NPZ and CSV, and the all-or-nothing write they share.

Codecs of plain arrays and a meta dict (the :class:`~rig.io.recording.Recording`
and its checks are :mod:`rig.io.recording`'s):

* ``.npz``: the columns plus a JSON ``meta`` entry;
* ``.csv``: a ``# meta: {json}`` first line, the header, one row per sample.

Every file is written through a temporary file in the target's folder and
renamed (:func:`atomic_file`), so a failed write leaves no file (and an old
file of that name untouched).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from rig.errors import OutputError, ParameterError
from rig.io.checks import decode_text, input_error

__all__ = ["atomic_file", "atomic_write", "csv_bytes", "npz_bytes", "parse_meta", "read_csv",
           "read_npz"]


@contextmanager
def atomic_file(path, mode: str = "wb", **open_kwargs):
    """Open a temporary file beside ``path``; on success it replaces ``path``, else it is removed.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    mode : str
        ``"wb"`` or a text mode (``"w"``, with ``encoding`` and ``newline`` in
        ``open_kwargs``).

    Yields
    ------
    file object
        The open temporary file.

    Raises
    ------
    ParameterError
        The folder does not exist.
    OutputError
        The temporary file cannot be created.
    """
    path = Path(path)
    if not path.parent.exists():
        raise ParameterError(f"output file = {str(path)!r}: folder {str(path.parent)!r} "
                             "does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"output file = {str(path)!r} cannot be written: "
                          f"{exc.strerror}") from None
    try:
        with os.fdopen(fd, mode, **open_kwargs) as fh:
            yield fh
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)      # mkstemp's 0600 is not a normal file mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write(path: Path, data: bytes) -> None:
    """Write bytes to ``path`` through a temporary file in the same folder."""
    with atomic_file(path) as fh:
        fh.write(data)


def npz_bytes(meta_json: str, columns: dict) -> bytes:
    """A compressed NPZ of ``columns`` with the JSON ``meta`` entry."""
    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(meta_json), **columns)
    return buf.getvalue()


def csv_bytes(meta_json: str, columns: dict) -> bytes:
    """The rig CSV: ``# meta: {json}``, the header, rows (the last column an integer count)."""
    names = list(columns)
    buf = io.StringIO()
    buf.write("# meta: " + meta_json + "\n")
    table = np.column_stack([columns[c] for c in names])
    np.savetxt(buf, table, delimiter=",", header=",".join(names), comments="",
               fmt=["%.17g"] * (len(names) - 1) + ["%d"])
    return buf.getvalue().encode()


def parse_meta(name: str, text: str) -> dict:
    """A file's meta JSON as a dict; errors name the file."""
    try:
        meta = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        why = exc.msg if hasattr(exc, "msg") else exc
        raise input_error(name, f"its meta is not valid JSON ({why})") from None
    if not isinstance(meta, dict):
        raise input_error(name, "its meta is not a JSON object")
    return meta


def read_npz(path: Path, name: str, columns) -> tuple[dict, dict]:
    """(meta, columns) of a rig NPZ file; errors name the file."""
    import zipfile
    try:
        with np.load(path, allow_pickle=False) as z:
            keys = set(z.files)
            if "meta" not in keys:
                raise input_error(name, "is not a rig recording (no 'meta' entry)")
            missing = [c for c in columns if c not in keys]
            if missing:
                raise input_error(name, f"lacks the column(s) {', '.join(missing)}")
            meta = parse_meta(name, str(z["meta"]))
            cols = {c: np.asarray(z[c]) for c in columns}
    except ParameterError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise input_error(name, f"is not a readable NPZ file ({type(exc).__name__}: "
                                f"{exc})") from None
    return meta, cols


def read_csv(path: Path, name: str, columns) -> tuple[dict, dict]:
    """(meta, columns) of a rig CSV file; errors name the file and the row."""
    columns = tuple(columns)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise input_error(name, f"cannot be read ({exc.strerror})") from None
    # UTF-8 (a mark allowed) or UTF-16 by its mark; else the line and byte named
    lines = decode_text(name, data).splitlines()
    first = lines[0] if lines else ""
    if not first.startswith("# meta: "):
        raise input_error(name, "is not a rig CSV (no '# meta:' first line); a lab "
                                "recording goes to rig identify")
    meta = parse_meta(name, first[len("# meta: "):])
    header = lines[1].strip() if len(lines) > 1 else ""
    if header != ",".join(columns):
        raise input_error(name, f"has the header {header!r}; expected "
                                f"{','.join(columns)!r}")
    rows = [line for line in lines[2:] if line.strip()]
    if not rows:
        raise input_error(name, "has a header but no samples")
    table = np.empty((len(rows), len(columns)))
    for i, line in enumerate(rows):
        parts = line.split(",")
        if len(parts) != len(columns):
            raise input_error(name, f"row {i + 3} has {len(parts)} fields; expected {len(columns)}")
        try:
            table[i] = [float(p) for p in parts]
        except ValueError:
            raise input_error(name, f"row {i + 3} holds a value that is not a number") from None
    return meta, {c: table[:, i] for i, c in enumerate(columns)}

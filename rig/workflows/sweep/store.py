"""Committed cells: DIR/cells/, one JSON file per finished cell, each written atomically.

The sweep's one stated exception to the output layer's all-or-nothing rule:
every finished cell is committed as it completes (write a temporary file,
``fsync``, ``os.replace``), so a sweep killed at any moment loses at most the
cells in flight. Only the client writes here (workers on other machines never
touch DIR). ``cells/sweep.json`` holds the canonical SPEC the cells belong to;
``--resume`` refuses a different SPEC, naming what changed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from rig.errors import OutputError, ParameterError
from rig.workflows.sweep.spec import Spec, spec_changes

CELLS_DIR = "cells"
SWEEP_FILE = "sweep.json"
TMP_PREFIX = ".tmp-"
#: Version of the committed cell records.
CELL_FORMAT = 1


def cell_name(index: int) -> str:
    return f"{index:07d}.json"


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` all at once: temporary file, fsync, os.replace."""
    tmp = path.parent / f"{TMP_PREFIX}{os.getpid()}.{path.name}"
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise OutputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


class CellStore:
    """The committed cells of one sweep in ``folder/cells``.

    Parameters
    ----------
    folder : Path
        The sweep's --out folder (already locked by the caller).
    spec : Spec
    """

    def __init__(self, folder, spec: Spec) -> None:
        self.folder = Path(folder)
        self.dir = self.folder / CELLS_DIR
        self.spec = spec
        self._created = False

    def start(self, *, resume: bool, option: str = "out",
              resume_word: str = "resume=True") -> set[int]:
        """Create or reopen the store; returns the indexes already committed.

        A folder holding another sweep's cells is refused (exit 2) unless
        ``resume``; with ``resume`` a different SPEC is refused naming what changed.
        ``option`` and ``resume_word`` name the folder and the resume switch in
        the caller's words (``--out``/``--resume``; ``out``/``resume=True``).
        """
        meta = self.dir / SWEEP_FILE
        mine = {"format": CELL_FORMAT, "digest": self.spec.digest(),
                "spec": self.spec.canonical()}
        if meta.is_file():
            try:
                old = json.loads(meta.read_text())
            except (OSError, ValueError) as exc:
                raise ParameterError(f"{option} {str(self.folder)!r}: {str(meta)!r} cannot be "
                                     f"read ({exc}); remove the folder or choose another") from None
            n = len(self._committed_names())
            if n == 0:                 # a sweep stopped before its first cell: nothing to keep
                atomic_write(meta, (json.dumps(mine, indent=1) + "\n").encode())
                return set()
            if not resume:
                raise ParameterError(
                    f"{option} {str(self.folder)!r} already holds a sweep ({n} committed "
                    f"cell(s)); add {resume_word} to finish it, or choose another folder")
            if old.get("digest") != mine["digest"]:
                changes = spec_changes(old.get("spec") or {}, mine["spec"])
                raise ParameterError(
                    f"{resume_word}: the SPEC differs from the one the cells in {str(self.dir)!r} "
                    "were made with: " + "; ".join(changes or ["(format changed)"])
                    + "; run the old SPEC, or choose another folder")
        else:
            try:
                self._created = not self.dir.exists()
                self.dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise ParameterError(f"{option} {str(self.folder)!r}: cannot create "
                                     f"{str(self.dir)!r} ({exc.strerror})") from None
            atomic_write(meta, (json.dumps(mine, indent=1) + "\n").encode())
        for p in self.dir.glob(TMP_PREFIX + "*"):       # a killed client's half commit
            try:
                p.unlink()
            except OSError:
                pass
        return self.committed()

    def discard(self) -> None:
        """Remove the store :meth:`start` created if no cell was committed (a refused run)."""
        if not self._created or self._committed_names():
            return
        for p in (self.dir / SWEEP_FILE, *self.dir.glob(TMP_PREFIX + "*")):
            try:
                p.unlink()
            except OSError:
                pass
        try:
            self.dir.rmdir()
        except OSError:
            pass
        self._created = False

    def _committed_names(self) -> list[Path]:
        return sorted(p for p in self.dir.glob("[0-9]*.json"))

    def committed(self) -> set[int]:
        """Indexes of the cells committed (complete files only: os.replace is atomic)."""
        out = set()
        for p in self._committed_names():
            try:
                idx = int(p.stem)
            except ValueError:
                continue
            if 0 <= idx < self.spec.n_cells:
                out.add(idx)
        return out

    def commit(self, record: dict) -> None:
        """Commit one finished cell (its record, as the client assembled it)."""
        data = json.dumps({"format": CELL_FORMAT, **record}, separators=(",", ":")).encode()
        atomic_write(self.dir / cell_name(int(record["cell"])), data)

    def records(self):
        """Every committed record, in cell order."""
        for idx in sorted(self.committed()):
            p = self.dir / cell_name(idx)
            try:
                yield json.loads(p.read_text())
            except (OSError, ValueError) as exc:
                raise OutputError(f"committed cell {str(p)!r} cannot be read ({exc}); remove it "
                                  "and run again with resume=True (rig sweep: --resume)") from None

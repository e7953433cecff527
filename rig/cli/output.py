"""All-or-nothing outputs, one lock per output folder, and safe streams.

Every command that writes files goes through :class:`OutputSet`:

1. Before any work, the target is checked (``--out ''``, a file where a folder
   is wanted, a folder that cannot be created or written: bad input, exit 2)
   and locked: ``.rig.lock`` in the folder is held with ``flock`` for the whole
   run, so a second run into the same folder is refused at once naming the run
   that holds it; the lock of a dead process is free again by construction.
2. Files are written into a staging folder ``.rig-staging.<pid>.<random>``
   inside the target (same file system, normal file modes).
3. Only when all of them are complete, and the result has reached stdout, are
   they moved into place, with SIGINT and SIGTERM blocked during the moves.
   On any failure or signal the staging folder is removed: nothing new is left.

A SIGKILL cannot be caught: it can leave a staging folder (never a half file
in place of a result); the next run into the same folder removes staging
folders of processes that are no longer alive.
"""

from __future__ import annotations

import contextvars
import errno
import io
import fcntl
import json
import os
import secrets
import shutil
import signal
import sys
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from rig.errors import OutputError, ParameterError
from rig.io.jsonable import jsonable
from rig.cli.provenance import provenance, with_provenance

LOCK_NAME = ".rig.lock"
STAGING_PREFIX = ".rig-staging."
#: Version of every JSON document and recording the rig writes.
FORMAT_VERSION = 1


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class OutputSet:
    """A set of output files that appears all at once, or not at all.

    Parameters
    ----------
    target : str
        The ``--out`` value as typed: a folder (``kind="dir"``) or a file path
        whose folder is locked and staged (``kind="file"``).
    option : str
        The option name for messages (``"--out"``).
    kind : {"dir", "file"}
    command : str
        Shown to a second run that finds the folder locked.
    """

    def __init__(self, target: str, *, option: str = "--out", kind: str = "dir",
                 command: str = "rig") -> None:
        if target is None or str(target).strip() == "":
            raise ParameterError(f"{option} = {target!r} is empty; allowed: a "
                                 f"{'folder' if kind == 'dir' else 'file'} path")
        self.option, self.kind, self.command = option, kind, command
        self.typed = str(target)
        try:
            self.typed.encode("utf-8")
        except UnicodeEncodeError:
            # the name reaches JSON, Parquet and stdout, which carry UTF-8 text only
            raise ParameterError(f"{option} = {self.typed!r} is not UTF-8 (its bytes: "
                                 f"{os.fsencode(self.typed)!r}); allowed: a path whose name is "
                                 "UTF-8 text") from None
        path = Path(target)
        if kind == "file":
            if path.exists() and path.is_dir():
                raise ParameterError(f"{option} = {self.typed!r} is a folder; allowed: a file path")
            if path.name in ("", ".", ".."):
                raise ParameterError(f"{option} = {self.typed!r} has no file name")
            self.folder, self.file_name = path.parent, path.name
        else:
            if path.exists() and not path.is_dir():
                raise ParameterError(f"{option} = {self.typed!r} exists and is not a folder; "
                                     "allowed: a folder (created if needed)")
            self.folder, self.file_name = path, None
        self.staging: Path | None = None
        self._lock_fd: int | None = None
        self._lock_path: Path | None = None
        self._names: list[str] = []
        self._stamped: set[str] = set()      # JSON documents that carry the command line
        self._created_folder = False

    # ------------------------------------------------------------------ life cycle
    def open(self) -> "OutputSet":
        """Create the folder if needed, take the lock, clean stale staging, make staging."""
        folder = self.folder
        try:
            if not folder.exists():
                folder.mkdir(parents=True)
                self._created_folder = True
        except OSError as exc:
            raise ParameterError(f"{self.option} = {self.typed!r}: folder {str(folder)!r} cannot "
                                 f"be created ({exc.strerror})") from None
        if not folder.is_dir():
            raise ParameterError(f"{self.option} = {self.typed!r}: {str(folder)!r} is not a folder")
        lock_name = LOCK_NAME if self.file_name is None else f".{self.file_name}{LOCK_NAME}"
        self._lock_path = folder / lock_name
        self._take_lock()
        self._clean_stale()
        name = f"{STAGING_PREFIX}{os.getpid()}.{secrets.token_hex(4)}"
        try:
            (folder / name).mkdir()
        except OSError as exc:
            self.close()
            raise ParameterError(f"{self.option} = {self.typed!r}: cannot write into "
                                 f"{str(folder)!r} ({exc.strerror})") from None
        self.staging = folder / name
        return self

    def _take_lock(self) -> None:
        path = self._lock_path
        for _ in range(20):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise ParameterError(f"{self.option} = {self.typed!r}: cannot write into "
                                     f"{str(path.parent)!r} ({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                try:
                    holder = os.pread(fd, 4096, 0).decode(errors="replace").strip()
                finally:
                    os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES):
                    raise ParameterError(
                        f"{self.option} = {self.typed!r} is in use by another run "
                        f"({holder or 'unknown'}); wait for it or choose another folder") from None
                raise
            # The file may have been removed by the run that held it: retry on the new one.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(path))
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                info = (f"pid {os.getpid()}, {self.command}, started "
                        f"{time.strftime('%Y-%m-%d %H:%M:%S')}")
                os.pwrite(fd, info.encode(), 0)
                self._lock_fd = fd
                return
            os.close(fd)
        raise ParameterError(f"{self.option} = {self.typed!r}: could not take the lock "
                             f"{str(path)!r}")

    def _clean_stale(self) -> None:
        for p in self.folder.glob(STAGING_PREFIX + "*"):
            try:
                pid = int(p.name[len(STAGING_PREFIX):].split(".")[0])
            except ValueError:
                continue
            if pid != os.getpid() and not _pid_alive(pid):
                shutil.rmtree(p, ignore_errors=True)

    def path(self, name: str | None = None) -> Path:
        """Where to write ``name`` now (inside staging); the file's name in a file set."""
        if self.staging is None:
            raise RuntimeError("OutputSet.open() first")
        name = self.file_name if name is None else name
        if name not in self._names:
            self._names.append(name)
        return self.staging / name

    def final(self, name: str | None = None) -> Path:
        """Where ``name`` will be once committed."""
        return self.folder / (self.file_name if name is None else name)

    def finals(self) -> list[str]:
        return [str(self.final(n)) for n in self._names]

    def write_bytes(self, name: str, data: bytes) -> Path:
        p = self.path(name)
        try:
            with open(p, "wb") as fh:
                fh.write(data)
        except OSError as exc:
            raise OutputError(f"cannot write {str(self.final(name))!r}: {exc.strerror}") from None
        return self.final(name)

    def _stamp_json(self) -> None:
        """Add the command line to JSON documents other writers staged (identify.json)."""
        if provenance() is None:
            return
        for n in self._names:
            p = self.staging / n
            if not n.endswith(".json") or n in self._stamped:
                continue
            try:
                doc = json.loads(p.read_text())
            except (OSError, ValueError):
                continue                  # not a JSON document of ours: left as written
            if isinstance(doc, dict):
                self.write_bytes(n, (json.dumps(with_provenance(doc), indent=1) + "\n").encode())
            self._stamped.add(n)

    def write_json(self, name: str, obj) -> Path:
        """Write a JSON document (with the command line in its provenance)."""
        self._stamped.add(name)
        return self.write_bytes(name, (json.dumps(jsonable(with_provenance(obj)), indent=1,
                                                  allow_nan=False)
                                       + "\n").encode())

    def write_with(self, name: str, writer: Callable[[Path], object]) -> Path:
        """Call ``writer(staging_path)`` (a plot, a recording, a video)."""
        p = self.path(name)
        try:
            writer(p)
        except OSError as exc:
            raise OutputError(f"cannot write {str(self.final(name))!r}: "
                              f"{exc.strerror or exc}") from None
        if not p.is_file():
            raise OutputError(f"{str(self.final(name))!r} was not written")
        return self.final(name)

    def adopt(self, paths) -> list[Path]:
        """Register files a writer has already put into staging (returns final paths)."""
        finals = []
        for p in paths:
            p = Path(p)
            if p.parent.resolve() != self.staging.resolve() or not p.is_file():
                raise OutputError(f"{str(p)!r} was not written into the output folder")
            self.path(p.name)
            finals.append(self.final(p.name))
        return finals

    def ready(self) -> None:
        """Check, before the result is printed, that every staged file can be moved into place."""
        missing = [n for n in self._names if not (self.staging / n).is_file()]
        if missing:
            raise OutputError(f"outputs not written: {', '.join(missing)}")
        self._stamp_json()
        # Check every target before moving any, so a set is never half replaced.
        for n in self._names:
            target = self.folder / n
            if target.is_dir() or (target.exists() and not target.is_file()):
                raise OutputError(f"cannot write {str(target)!r}: a folder or special file "
                                  "of that name is in the way")

    def commit(self) -> list[str]:
        """Move every staged file into place (signals blocked), then release the lock."""
        self.ready()
        block = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, block)
        try:
            for n in self._names:
                try:
                    os.replace(self.staging / n, self.folder / n)
                except OSError as exc:
                    raise OutputError(f"cannot move {n!r} into {str(self.folder)!r}: "
                                      f"{exc.strerror}") from None
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        self.close()
        return [str(self.folder / n) for n in self._names]

    def discard(self) -> None:
        """Remove the staging folder (and a folder this run created, if empty)."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        self.close()
        if self._created_folder:
            try:
                self.folder.rmdir()
            except OSError:
                pass

    def close(self) -> None:
        """Release and remove the lock."""
        if self._lock_fd is not None:
            try:
                os.unlink(self._lock_path)
            except OSError:
                pass
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> "OutputSet":
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None or self.staging is not None:
            self.discard()


class NullOutput:
    """Stands in for an OutputSet when no --out was given."""

    staging = None

    def ready(self) -> None:
        return None

    def commit(self) -> list[str]:
        return []

    def __enter__(self) -> "NullOutput":
        return self

    def __exit__(self, *exc) -> None:
        return None


class Preflighted(Exception):
    """Raised by :func:`output_set` under :func:`preflight`: the options passed, no work done."""


_PREFLIGHT: contextvars.ContextVar = contextvars.ContextVar("rig_preflight", default=False)
_CAPTURE: contextvars.ContextVar = contextvars.ContextVar("rig_capture", default=None)


@contextmanager
def preflight():
    """Run a command's own checks only (``rig sweep`` checks every cell before any work).

    Every command reads and validates all its options before it opens its
    outputs; inside this block :func:`output_set` raises :class:`Preflighted`
    instead, so the command stops exactly where its work would begin.
    """
    token = _PREFLIGHT.set(True)
    try:
        yield
    finally:
        _PREFLIGHT.reset(token)


@contextmanager
def captured():
    """Collect what :func:`emit` would print (a list of strings) instead of printing it.

    ``rig sweep`` runs a cell's command in-process and reads its ``--json``
    line from here: the numbers are the very ones the command prints.
    """
    lines: list[str] = []
    token = _CAPTURE.set(lines)
    try:
        yield lines
    finally:
        _CAPTURE.reset(token)


def output_set(target, **kwargs):
    """An OutputSet for ``--out``, or a NullOutput when the option was not given."""
    if _PREFLIGHT.get():
        raise Preflighted()
    return NullOutput() if target is None else OutputSet(target, **kwargs)


# --------------------------------------------------------------------------- JSON and stdout

def dumps(obj) -> str:
    """One-line JSON (non-finite values as null), with the command line in its provenance."""
    return json.dumps(jsonable(with_provenance(obj)), allow_nan=False)


class StdoutClosed(OutputError):
    """stdout is closed: the result cannot be delivered (exit 1)."""


def emit(text: str) -> None:
    """Write the result to stdout and flush; a closed stdout raises StdoutClosed.

    Inside :func:`captured` the text is collected instead (rig sweep's cells).

    A broken pipe propagates as BrokenPipeError (the CLI exits 141).
    """
    sink = _CAPTURE.get()
    if sink is not None:
        sink.append(text)
        return
    out = sys.stdout
    if out is None:
        raise StdoutClosed("stdout is closed: the result could not be written")
    text = text if text.endswith("\n") else text + "\n"
    try:
        out.flush()
        try:
            fd = out.fileno()
        except (AttributeError, io.UnsupportedOperation):
            fd = None                    # an in-memory stream (tests, embedding)
        if fd is None:
            out.write(text)
            out.flush()
        else:
            # os.write in a loop: a reader that leaves mid-way is an EPIPE here, where
            # one big buffered write may report a partial write as success.
            view = memoryview(text.encode(out.encoding or "utf-8"))
            while view:
                view = view[os.write(fd, view):]
    except BrokenPipeError:
        raise
    except (OSError, ValueError) as exc:
        raise StdoutClosed(f"the result could not be written to stdout ({exc})") from None


from rig.cli.app import say  # noqa: E402,F401  (one definition, shared)

"""The command line that made an output, recorded in every JSON the rig writes.

:func:`rig.cli.app.main` runs each command inside :func:`command_line`; the
shared writer (:mod:`rig.cli.output`) then adds ``"provenance": {"argv": [...],
"rig_version": ...}`` to every JSON document, so that any output (a cell of a
sweep included) can be rerun alone with ``shlex.join(argv)``. A context
variable, not a global: a sweep's worker runs cells one after another in the
same process, each with its own command line.
"""

from __future__ import annotations

import contextvars
from contextlib import contextmanager

_COMMAND_LINE: contextvars.ContextVar = contextvars.ContextVar("rig_command_line", default=None)


@contextmanager
def command_line(argv):
    """Record ``argv`` (``["rig", "response", "--ke", "20", ...]``) while the block runs."""
    token = _COMMAND_LINE.set([str(a) for a in argv])
    try:
        yield
    finally:
        _COMMAND_LINE.reset(token)


def provenance() -> dict | None:
    """``{"argv": [...], "rig_version": ...}`` of the command now running, or None."""
    argv = _COMMAND_LINE.get()
    if argv is None:
        return None
    from rig.version import __version__
    return {"argv": list(argv), "rig_version": __version__}


def stamped(recording):
    """The recording with the command line in its meta's ``provenance`` (for its file).

    A recording file (NPZ, CSV, NWB) is an output too: its meta gains
    ``provenance = {"argv": [...], "rig_version": ...}`` like every JSON, so
    that the file alone says how to make it again. No command running: the
    recording as it is.
    """
    prov = provenance()
    if prov is None:
        return recording
    from dataclasses import replace
    own = recording.meta.get("provenance")
    merged = {**own, **prov} if isinstance(own, dict) else prov
    return replace(recording, meta={**recording.meta, "provenance": merged})


def with_provenance(obj):
    """A shallow copy of a JSON document with the command line added to its provenance.

    A document that has its own ``provenance`` object (twitch, response: the
    engine, dt, versions) keeps it and gains ``argv``; others gain a
    ``provenance`` object. Anything but a dict, or no command running, is
    returned as it is.
    """
    prov = provenance()
    if prov is None or not isinstance(obj, dict):
        return obj
    own = obj.get("provenance")
    merged = {**own, **prov} if isinstance(own, dict) else prov
    return {**obj, "provenance": merged}

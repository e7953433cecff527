"""What a cell runs in a worker: one call of a library function with Python values.

A cell's job is a plain dict made on the client (the SPEC's option words are
parsed there, once, by the command's own parser: :mod:`rig.cli.sweep_tasks`);
the worker only calls the library with the values it holds and returns the
result as a JSON-ready dict, with its status, wall time and host:

* ``{"kind": "function", "func": f, "kwargs": {...}}``: ``f(**kwargs)``, a
  dict of numbers (:func:`rig.workflows.sweep.sweep` of a Python function);
* ``{"kind": "twitch" | "response", "kwargs": {...}, "head": {...},
  "tail": {...}, "provenance": {...}}``: :func:`rig.twitch` or
  :func:`rig.response`, its ``to_dict()`` between ``head`` and ``tail`` (the
  command's JSON keys), the command line added to its ``provenance``;
* ``{"kind": "identify", "recordings": [response jobs], "names": [...],
  "labels": [...], "kwargs": {...}, "provenance": {...}}``: each recording
  simulated in memory, named as ``rig identify`` names its file
  (``rec0/response.npz``), then :func:`rig.identify` on them.

A cell's own failure is part of its result (``status`` ``failed`` or
``refused``, ``error``): one bad cell never stops the others. No working
directory, no standard output, no argument parser is touched here.
"""

from __future__ import annotations

import json
import socket
import time

from rig.errors import CheckFailed, DivergenceError, OutputError, RigError

#: Cell kinds and where their library function lives (module, name).
EXPERIMENTS = {"twitch": ("rig.workflows.prepared", "twitch"),
               "response": ("rig.workflows.prepared", "response")}


def json_ready(obj):
    """A JSON document as the commands print it (:func:`rig.io.jsonable.jsonable`).

    The result goes through ``json`` once, so that a row holds exactly the
    numbers a command's ``--json`` line carries (floats round-trip exactly);
    a value JSON cannot hold (a function's odd return) fails the cell.
    """
    from rig.io.jsonable import jsonable
    return json.loads(json.dumps(jsonable(obj), allow_nan=False))


def classify(exc: BaseException) -> tuple[str, str]:
    """(status, error) of a cell that raised: as ``rig <command>`` would end.

    A library error's message names Python arguments (``dt=``); the task that
    made the cell may put it in its own words (``Task.message``), with the
    names the error lists (:func:`run_cell` returns them as ``arguments``).
    """
    if isinstance(exc, DivergenceError):
        return "failed", f"engine instability: {exc}"
    if isinstance(exc, (CheckFailed, OutputError)):
        return "failed", str(exc)
    if isinstance(exc, RigError):
        return "refused", str(exc)
    if isinstance(exc, MemoryError):
        return "failed", "out of memory"
    return "failed", f"{type(exc).__name__}: {exc}"


def _library(kind: str):
    import importlib
    module, name = EXPERIMENTS[kind]
    return getattr(importlib.import_module(module), name)


def _with_provenance(doc: dict, extra: dict | None) -> dict:
    """``doc`` with ``extra`` (the command line) merged into its own ``provenance``."""
    if not extra:
        return doc
    from rig.version import __version__
    extra = {**extra, "rig_version": __version__}
    own = doc.get("provenance")
    return {**doc, "provenance": {**own, **extra} if isinstance(own, dict) else extra}


def experiment(job: dict):
    """One twitch or response: (the library's result, its JSON document)."""
    res = _library(job["kind"])(**job["kwargs"])
    doc = {**job.get("head", {}), **res.to_dict(**job.get("to_dict", {})), **job.get("tail", {})}
    return res, _with_provenance(doc, job.get("provenance"))


def identify_cell(job: dict) -> dict:
    """The recordings, simulated in memory, then :func:`rig.identify` on them."""
    from rig.identify import identify
    from rig.io.input_recording import from_rig_recording
    inputs = []
    for j, rec_job in enumerate(job["recordings"]):
        try:
            res, _ = experiment(rec_job)
        except Exception as exc:   # named by its recording, classified in call()
            raise _Recording(j, job["labels"][j], exc) from exc
        inputs.append(from_rig_recording(res.recording, job["names"][j]))
    res = identify(inputs, **job["kwargs"])
    doc = _with_provenance(res.to_dict(), job.get("provenance"))
    if not res.ok:
        return doc, CheckFailed(f"the fit could not give an answer ({res.reason}); see "
                                "diagnostics in the JSON")
    return doc, None


class _Recording(Exception):
    """A recording of an identify cell did not end ok (its index, label and reason)."""

    def __init__(self, index: int, label: str, exc: BaseException) -> None:
        super().__init__(str(exc))
        self.index, self.label, self.exc = index, label, exc


def call(job: dict) -> tuple[str, str | None, dict | None]:
    """Run one job: (status, error, JSON-ready result or None).

    A library error's argument names (:attr:`rig.errors.ParameterError.arguments`)
    ride on the error text's side: :func:`run_cell` returns them as ``arguments``.
    """
    kind = job["kind"]
    try:
        if kind == "function":
            out = job["func"](**job["kwargs"])
            if not isinstance(out, dict):
                return ("failed", f"{_name(job['func'])} returned a {type(out).__name__}; "
                        "allowed: a dict of numbers (nested dicts are flattened)", None)
            return "ok", None, json_ready(out)
        if kind == "identify":
            doc, failure = identify_cell(job)
            if failure is not None:
                status, error = classify(failure)
                return status, error, json_ready(doc)
            return "ok", None, json_ready(doc)
        if kind == "refused":
            return "refused", job["error"], None
        _, doc = experiment(job)
        return "ok", None, json_ready(doc)
    except _Recording as exc:
        status, error = classify(exc.exc)
        return (status, _Text(f"recording {exc.index} ({exc.label}): {error}",
                              getattr(exc.exc, "arguments", ())), None)
    except Exception as exc:   # noqa: BLE001 - a bug in one cell must not stop the others
        status, error = classify(exc)
        return status, _Text(error, getattr(exc, "arguments", ())), None


class _Text(str):
    """An error's text with the Python argument names it mentions (``arguments``)."""

    def __new__(cls, text: str, arguments=()):
        obj = super().__new__(cls, text)
        obj.arguments = tuple(arguments)
        return obj


def _name(func) -> str:
    return getattr(func, "__qualname__", None) or repr(func)


def run_cell(job: dict) -> dict:
    """The worker side of one cell: run its job, time it, name the host."""
    t0 = time.perf_counter()
    status, error, result = call(job)
    return {"status": status, "error": None if error is None else str(error),
            "arguments": list(getattr(error, "arguments", ())), "result": result,
            "wall_s": time.perf_counter() - t0, "host": socket.gethostname()}

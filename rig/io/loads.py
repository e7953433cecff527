"""The load of each input: from the file, a manifest table, or the options for every input.

A load is given in at most one place per quantity, and never against a file:

* a rig-written file (NPZ, CSV, NWB with rig meta) carries its own load; a
  value given for it (``ke = "66"`` in its manifest table, or ``--ke``) that
  differs from the file's is refused, naming both;
* a manifest table that gives ``ke`` fixes the whole load (M and D 0 unless
  it gives them); an option for every input (``--ke``, ``--M``, ``--D``)
  fills in only what a table leaves out, and one that contradicts a table is
  refused, naming both;
* a file that carries no load (a lab CSV, a foreign NWB file) takes what the
  table and the options give (:func:`rig.io.checks.load_for`).

A value agrees with another when they are equal to 1e-9 (a typed value
converted to SI, against the same value stored in SI).

Examples
--------
>>> given_load({"ke": 647.24}, None)["ke"]
(647.24, '--ke (given for every input)')
"""

from __future__ import annotations

import math

from rig.errors import ParameterError
from rig.io.checks import input_error, load_for, usable_load
from rig.model import units
from rig.model.params import Load

__all__ = ["describe", "given_load", "resolve_load"]

_KEYS = ("ke", "M", "D")


def describe(key: str, value: float) -> str:
    """``ke = 66 g/mm (647.24 N/m)`` and the like: a load value in both unit systems."""
    if key == "ke":
        if math.isinf(value):
            return "ke = inf (isometric)"
        return f"ke = {units.stiffness_from_si(value):.6g} g/mm ({value:.6g} N/m)"
    if key == "M":
        return f"M = {units.mass_from_si(value):.6g} g ({value:.6g} kg)"
    return f"D = {units.viscosity_from_si(value):.6g} g*s/mm ({value:.6g} N*s/m)"


def _same(a: float, b: float) -> bool:
    return a == b or abs(a - b) <= 1e-9 * max(abs(a), abs(b))


def given_load(options: dict, entry) -> dict:
    """The load values given for one input, each with where it was given.

    Parameters
    ----------
    options : dict
        ``ke``, ``M``, ``D`` given for every input (SI or None).
    entry : rig.io.manifest.ManifestEntry or None
        The input's manifest table (None: a path on the command line).

    Returns
    -------
    dict
        ``{key: (value SI, where)}`` for each value given.

    Raises
    ------
    ParameterError
        An option that contradicts the table, naming both.
    """
    out = {}
    if entry is not None:
        for k in _KEYS:
            v = getattr(entry, k)
            if v is not None:
                dflt = " (a table with ke has 0 unless it says otherwise)" if (
                    k != "ke" and v == 0.0 and entry.ke is not None) else ""
                out[k] = (v, f"{entry.where}{dflt}")
    for k in _KEYS:
        v = options.get(k)
        if v is None:
            continue
        if k in out:
            if not _same(out[k][0], v):
                raise ParameterError(f"{entry.where} ({entry.file}): {describe(k, out[k][0])} "
                                     f"in the table{out[k][1][len(entry.where):]} conflicts "
                                     f"with --{k}: {describe(k, v)}, given for every input; "
                                     "give the load in one place")
            continue
        out[k] = (v, f"--{k} (given for every input)")
    return out


def resolve_load(p, own: Load | None, given: dict) -> Load:
    """The load of input ``p``: its own (checked against ``given``) or the given one.

    Parameters
    ----------
    p : str or os.PathLike
        The input, first in every message.
    own : Load or None
        The load a rig-written file carries (None: it carries none).
    given : dict
        :func:`given_load`'s ``{key: (value SI, where)}``.

    Returns
    -------
    Load

    Raises
    ------
    ParameterError
        A given value that contradicts the file's own load (naming both), no
        ke for a file without a load, a bad or unusable load.
    """
    if own is not None:
        for k, (v, where) in given.items():
            mine = getattr(own, k)
            if not _same(mine, v):
                raise input_error(p, f"is a rig recording with its own load "
                                     f"({describe(k, mine)} in its meta); {describe(k, v)} from "
                                     f"{where} contradicts it; leave the load out for rig files")
        return usable_load(p, own)
    vals = {k: given[k][0] for k in given}
    return load_for(p, vals.get("ke"), vals.get("M"), vals.get("D"))

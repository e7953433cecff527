"""TOML manifests of recordings to identify from: the codec, no file read but the TOML.

A manifest holds one ``[[recording]]`` table per recording::

    [[recording]]
    file = "data/ke66.csv"       # relative to the manifest
    ke = "647.24N/m"             # a number: the paper's unit (g/mm); a string may carry
    M = 300                      # an SI suffix; "inf" is isometric (M, D default 0)

    [[recording]]
    file = "data/session.nwb"
    force_series = "force"       # NWB files with several candidates
    stimulus_events = "stim"

    [[recording]]
    file = "data/ke20.csv"       # a lab CSV without a stimulus column ...
    ke = 20
    stimulus_events_file = "data/ke20_events.csv"   # ... and its exact stimulus times
    average_steps = 50           # each sample the mean of 50 sub-samples (default 1)

    [[recording]]
    file = "data/lever.ddf"      # a lever's recording (a .ddf trial, a lab CSV with a
                                 # length_mm column, a rig lever run): no load

:func:`read_manifest` returns the tables as :class:`ManifestEntry` objects
(values in SI); :func:`rig.io.inputs.load_inputs` reads the files they name.
A table that gives ``ke`` fixes the whole load (M and D default to 0); a
load option given for every input (``--ke``, ``--M``, ``--D``) fills in what
a table leaves out and must not contradict what it gives. A lever's recording
(its length imposed, rig.io.inputs) carries no load: a ke given for it, by its
table or for every input, must be ``"inf"`` (the lever's clamp) or is refused;
in a manifest that mixes it with a load's recordings, give each load its table's
``ke``. Such a mix is one preparation, fitted jointly (rig.identify.lever).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from rig.errors import ParameterError
from rig.io.checks import decode_text, input_error, regular_file
from rig.model import units

__all__ = ["TABLE_KEYS", "ManifestEntry", "read_manifest"]

#: The kind of quantity of each load key (rig.model.units.parse_quantity).
LOAD_KINDS = {"ke": "stiffness", "M": "mass", "D": "viscosity"}
#: Keys a ``[[recording]]`` table may hold.
TABLE_KEYS = frozenset({"file", "ke", "M", "D", "force_series", "stimulus_events",
                        "stimulus_events_file", "period_s", "periods", "realisation",
                        "experiment", "average_steps"})


@dataclass(frozen=True)
class ManifestEntry:
    """One ``[[recording]]`` table.

    Attributes
    ----------
    file : pathlib.Path
        The recording, relative to the manifest's folder.
    ke, M, D : float or None
        The load the table gives, SI (N/m, kg, N*s/m); None where it gives
        none (a table with ``ke`` has M and D 0 where it leaves them out).
    force_series, stimulus_events : str or None
        NWB names, from the table or the defaults.
    stimulus_events_file : pathlib.Path or None
        A lab CSV's exact stimulus times (rig.io.labcsv), relative to the
        manifest's folder.
    where : str
        The table in messages (``"m.toml: [[recording]] 2"``).
    period_s, periods : float or None, int or None
        The periodic design (rig.model.periodic): a file holds one leading
        transient period of ``period_s`` seconds, then ``periods`` periods of
        the same train (the meter of rig.identify.adequacy.linearity).
    realisation : int or None
        Which realisation the file is (1, 2, ...), where a lab stores them
        one per file.
    experiment : str or None
        Files with the same load and ``period_s`` form one experiment unless
        this says otherwise.
    average_steps : int or None
        Each sample of a lab CSV or foreign NWB file is the mean of this many
        equally spaced sub-samples (an acquisition that block-averages, or a
        rig recording written out as a lab's file); None: point samples, or a
        rig file's own.
    """

    file: Path
    ke: float | None
    M: float | None
    D: float | None
    force_series: str | None
    stimulus_events: str | None
    stimulus_events_file: Path | None = None
    where: str = ""
    period_s: float | None = None
    periods: int | None = None
    realisation: int | None = None
    experiment: str | None = None
    average_steps: int | None = None


def read_manifest(path, defaults: dict | None = None) -> list[ManifestEntry]:
    """The ``[[recording]]`` tables of a TOML manifest.

    Parameters
    ----------
    path : str or os.PathLike
        The manifest.
    defaults : dict, optional
        ``force_series``, ``stimulus_events`` for the tables without them
        (the load is not merged here: rig.io.inputs.load_inputs compares the
        tables' loads with the one given for every input).

    Returns
    -------
    list of ManifestEntry

    Raises
    ------
    ParameterError
        Naming the manifest (and the table): missing, not UTF-8 (or UTF-16
        with its mark; the line named, rig.io.checks.decode_text), not TOML, unknown keys,
        no tables, no ``file``, a load value that is not a quantity.
    """
    p = Path(path)
    defaults = defaults or {}
    regular_file(p, p)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise input_error(p, f"cannot be read ({exc.strerror})") from None
    try:
        doc = tomllib.loads(decode_text(p, data))
    except tomllib.TOMLDecodeError as exc:
        raise input_error(p, f"is not valid TOML ({exc})") from None
    tables = doc.get("recording")
    extra = set(doc) - {"recording"}
    if extra:
        raise input_error(p, f"has unknown top-level keys {sorted(extra)}; expected "
                             "[[recording]] tables")
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise input_error(p, "has no [[recording]] tables")
    out = []
    for i, tab in enumerate(tables, 1):
        where = f"{p}: [[recording]] {i}"
        unknown = set(tab) - TABLE_KEYS
        if unknown:
            raise ParameterError(f"{where} has unknown keys {sorted(unknown)}; allowed: "
                                 f"{sorted(TABLE_KEYS)}")
        if not isinstance(tab.get("file"), str) or not tab["file"]:
            raise ParameterError(f"{where} needs file = \"...\" (a path relative to the manifest)")
        vals = {}
        for key, kind in LOAD_KINDS.items():
            if key in tab:
                v = tab[key]
                if isinstance(v, bool) or not isinstance(v, (int, float, str)):
                    raise ParameterError(f"{where}: {key} = {v!r} must be a number or a string")
                try:
                    vals[key] = units.parse_quantity(str(v), kind, name=key)
                except ParameterError as exc:
                    raise ParameterError(f"{where}: {exc}") from None
            else:
                vals[key] = 0.0 if "ke" in tab else None
        ev = tab.get("stimulus_events_file")
        if ev is not None and (not isinstance(ev, str) or not ev):
            raise ParameterError(f"{where}: stimulus_events_file = {ev!r} must be a path "
                                 "relative to the manifest")
        design = _design(where, tab)
        out.append(ManifestEntry(
            **design,
            file=p.parent / tab["file"], ke=vals["ke"], M=vals["M"], D=vals["D"],
            force_series=tab.get("force_series", defaults.get("force_series")),
            stimulus_events=tab.get("stimulus_events", defaults.get("stimulus_events")),
            stimulus_events_file=None if ev is None else p.parent / ev, where=where))
    return out


def _design(where: str, tab: dict) -> dict:
    """The periodic-design keys and average_steps of one table, typed.

    Ranges: rig.io.input_recording.periodic_design and block_averaging.
    """
    out = {}
    if "period_s" in tab:
        v = tab["period_s"]
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise ParameterError(f"{where}: period_s = {v!r} must be a number of seconds")
        try:
            out["period_s"] = units.parse_quantity(str(v), "time", name="period_s")
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
    for key in ("periods", "realisation", "average_steps"):
        if key in tab:
            v = tab[key]
            if isinstance(v, bool) or not isinstance(v, int):
                raise ParameterError(f"{where}: {key} = {v!r} must be a whole number")
            out[key] = v
    if "experiment" in tab:
        v = tab["experiment"]
        if not isinstance(v, str) or not v:
            raise ParameterError(f"{where}: experiment = {v!r} must be a name (a string)")
        out["experiment"] = v
    return out

"""Recordings for identification: rig files, a lab's CSV, TOML manifests, NWB.

Every reader returns :class:`InputRecording` (SI units) and raises
:class:`rig.errors.ParameterError` with one line naming the file and the
problem for any malformed input.

Formats
-------
* **Rig NPZ/CSV** (written by ``rig twitch/response --out``): read with
  :meth:`rig.io.recording.Recording.load`; the load comes from the file. The
  transducer force ``g_N`` and the stimulus times are used; the stored
  muscle (the truth of a simulation) is kept in ``truth`` for reports and is
  never read by a fit.
* **Lab CSV**: a header ``time_s,force_N,stimulus`` (or ``force_g``, grams
  weight; any column order; ``#`` comment lines before it are skipped), one
  row per sample, uniformly sampled (every interval within a relative
  :data:`TIME_UNIFORMITY` of the median), ``stimulus`` the number of stimuli
  delivered at that sample's time. The load must be given (``ke``, and
  ``M``, ``D``, default 0).
* **TOML manifest** (``.toml``): one ``[[recording]]`` table per recording
  with ``file`` (relative to the manifest) and, for files that carry no
  load, ``ke``, ``M``, ``D`` as numbers or strings in the paper's units or
  with an SI suffix (``"20"``, ``"196N/m"``, ``"inf"``), optionally
  ``force_series`` and ``stimulus_events`` for NWB files.
* **NWB** (``.nwb``, optional extra ``[nwb]``): see :mod:`rig.io.lab_nwb`.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rig.model import units
from rig.errors import ParameterError
from rig.model.params import Load, Muscle
from rig.io.recording import Recording
from rig.theory.sampled import StimulusLayout

__all__ = ["InputRecording", "TIME_UNIFORMITY", "load_inputs", "read_lab_csv"]

#: Sample intervals must agree to this fraction of the median interval.
TIME_UNIFORMITY = 1e-6
#: Sub-grid for stimulus times that fall between samples (NWB event times): an
#: event is placed to within interval/(2*ARBITRARY_SUB) (+-8 us at 1 kHz).
ARBITRARY_SUB = 64
#: Fewest samples a recording may have.
MIN_SAMPLES = 64


@dataclass(frozen=True, eq=False)
class InputRecording:
    """One recording to identify from, in SI units.

    Attributes
    ----------
    file : str
        Where it came from (for messages and the output).
    force_N : numpy.ndarray
        Transducer force per sample, N (sign as recorded).
    interval_s : float
        Sample interval, s.
    stimulus_times_s : numpy.ndarray
        Stimulus times from the first sample, s (repeats: several stimuli).
    load : Load
        The load the recording was made under.
    average_steps : int
        Simulation steps averaged into each sample (rig recordings; 1: point
        samples).
    step_s : float or None
        Simulation step of a rig recording, s (the stimuli's grid).
    source : str
        ``"rig"``, ``"lab-csv"`` or ``"nwb"``.
    truth : Muscle or None
        A rig recording's stored muscle: for comparison only, never used by
        a fit.
    meta : dict
        Whatever else the file said (provenance, ``noise_fraction``).
    """

    file: str
    force_N: np.ndarray
    interval_s: float
    stimulus_times_s: np.ndarray
    load: Load
    average_steps: int = 1
    step_s: float | None = None
    source: str = "lab-csv"
    truth: Muscle | None = None
    meta: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.force_N.size)

    @property
    def duration_s(self) -> float:
        """Record length, s (samples times the interval)."""
        return self.n_samples * self.interval_s

    def layout(self, skip: int = 0) -> tuple[StimulusLayout, float]:
        """The stimuli relative to the samples, and the largest placement error (s).

        ``skip`` leaves out the first samples (sample ``skip`` becomes sample
        0; earlier stimuli stay, at negative positions). A rig sample that is a block mean over ``average_steps`` steps is
        represented by the block's centre (its offset ``(W - 1) dt / 2``),
        and the model applies the boxcar's gain (rig.theory.sampled.boxcar_gain,
        0.4 % at 50 Hz for a 1 ms block).
        """
        t = np.asarray(self.stimulus_times_s, dtype=float)
        block = 1
        if self.average_steps > 1 and self.step_s:
            sub, step = int(self.average_steps), float(self.step_s)
            offset = (sub - 1) * step / 2.0
            block = sub
        else:
            x = t / self.interval_s
            if np.all(np.abs(x - np.round(x)) <= 1e-6):
                sub, step = 1, self.interval_s
            else:
                sub, step = ARBITRARY_SUB, self.interval_s / ARBITRARY_SUB
            offset = 0.0
        pos = np.round(t / step).astype(np.int64)
        err = float(np.max(np.abs(pos * step - t))) if t.size else 0.0
        return StimulusLayout(self.n_samples - skip, self.interval_s, sub,
                              pos - skip * sub, offset, block_steps=block), err


def _bad(path, what: str) -> ParameterError:
    return ParameterError(f"{path}: {what}")


def _load_from(path, ke, M, D) -> Load:
    if ke is None:
        raise _bad(path, "a lab recording carries no load; give ke (--ke, or 'ke' in the "
                         "manifest table; 'inf' for isometric)")
    M = 0.0 if M is None else M
    D = 0.0 if D is None else D
    try:
        load = Load(ke=ke, M=M, D=D)
    except ParameterError as exc:
        raise _bad(path, f"bad load: {exc}") from None
    if load.ke == 0.0:
        raise _bad(path, "bad load: ke = 0 N/m gives no transducer force (g = -ke x, Eq. 6); "
                         "allowed: ke > 0 N/m or inf")
    return load


def read_lab_csv(path, *, ke=None, M=None, D=None) -> InputRecording:
    """Read a lab CSV (``time_s,force_N|force_g,stimulus``); the load is given in SI.

    Raises
    ------
    ParameterError
        Naming the file: missing, empty, header only, wrong columns, values
        that are not numbers, NaN samples, non-uniform time, stimulus counts
        that are not whole numbers >= 0, no stimuli, no load.
    """
    p = Path(path)
    try:
        with open(p, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except FileNotFoundError:
        raise _bad(p, "does not exist") from None
    except IsADirectoryError:
        raise _bad(p, "is a folder, not a file") from None
    except UnicodeDecodeError:
        raise _bad(p, "is not a text file") from None
    except OSError as exc:
        raise _bad(p, f"cannot be read ({exc.strerror})") from None
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
        i += 1
    if i == len(lines):
        raise _bad(p, "is empty (no header 'time_s,force_N,stimulus')")
    header = [h.strip() for h in lines[i].split(",")]
    force_col = [h for h in header if h in ("force_N", "force_g")]
    if sorted(header) not in (sorted(["time_s", "force_N", "stimulus"]),
                              sorted(["time_s", "force_g", "stimulus"])):
        raise _bad(p, f"has the columns {','.join(header)!r}; expected time_s, force_N (or "
                      "force_g) and stimulus")
    rows = [ln for ln in lines[i + 1:] if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise _bad(p, "has a header but no samples")
    if len(rows) < MIN_SAMPLES:
        raise _bad(p, f"has {len(rows)} samples; at least {MIN_SAMPLES} are needed")
    try:
        table = np.array([[float(v) for v in r.split(",")] for r in rows])
    except ValueError:
        for k, r in enumerate(rows):
            try:
                [float(v) for v in r.split(",")]
            except ValueError:
                raise _bad(p, f"row {k + 1} ({r.strip()!r}) holds a value that is not a "
                              "number") from None
        raise
    if table.ndim != 2 or table.shape[1] != 3:
        widths = {len(r.split(",")) for r in rows}
        raise _bad(p, f"has rows with {sorted(widths)} fields; every row needs 3")
    cols = {h: table[:, j] for j, h in enumerate(header)}
    for h in header:
        bad = ~np.isfinite(cols[h])
        if bad.any():
            raise _bad(p, f"column {h} has a NaN or infinite sample "
                          f"(row {int(np.argmax(bad)) + 1})")
    t = cols["time_s"]
    d = np.diff(t)
    med = float(np.median(d))
    if not med > 0:
        raise _bad(p, "time_s does not increase")
    dev = np.abs(d - med)
    if np.max(dev) > TIME_UNIFORMITY * med:
        k = int(np.argmax(dev))
        raise _bad(p, f"time_s is not uniformly sampled: the interval after row {k + 1} is "
                      f"{d[k]:.9g} s, the median {med:.9g} s (allowed: within a relative "
                      f"{TIME_UNIFORMITY:g}; a gap or jitter is an error)")
    interval = (t[-1] - t[0]) / (t.size - 1)
    stim = cols["stimulus"]
    if np.any(stim < 0) or np.any(stim != np.round(stim)):
        raise _bad(p, "column stimulus must hold whole numbers of stimuli >= 0")
    if stim.sum() == 0:
        raise _bad(p, "has no stimuli (the stimulus column is all 0)")
    force = cols[force_col[0]]
    if force_col[0] == "force_g":
        force = units.force_to_si(force)
    times = np.repeat(np.arange(t.size) * interval, stim.astype(np.int64))
    return InputRecording(file=str(p), force_N=np.ascontiguousarray(force, dtype=float),
                          interval_s=float(interval), stimulus_times_s=times,
                          load=_load_from(p, ke, M, D), source="lab-csv",
                          meta={"time_origin_s": float(t[0]), "force_column": force_col[0]})


def _from_rig(p: Path, rec: Recording, ke, M, D) -> InputRecording:
    if ke is not None:
        given = _load_from(p, ke, M, D)
        if given.to_si() != rec.load.to_si():
            raise _bad(p, f"is a rig recording with its own load ({rec.load.to_paper_units()} "
                          "in g/mm, g, g*s/mm); a different load was given for it")
    if rec.load.ke == 0.0:
        raise _bad(p, "was recorded with ke = 0 N/m: no transducer force to identify from")
    if rec.stimulus_times_s.size == 0:
        raise _bad(p, "has no stimuli")
    meta = dict(rec.meta)
    return InputRecording(file=str(p), force_N=np.asarray(rec.g_N, dtype=float),
                          interval_s=float(rec.sample_interval_s),
                          stimulus_times_s=np.asarray(rec.stimulus_times_s, dtype=float),
                          load=rec.load, average_steps=int(meta.get("average_steps", 1)),
                          step_s=float(meta.get("dt_s", rec.sample_interval_s)), source="rig",
                          truth=rec.muscle, meta=meta)


def _is_rig_csv(p: Path) -> bool:
    try:
        with open(p, encoding="utf-8") as fh:
            return fh.readline().startswith("# meta: ")
    except (OSError, UnicodeDecodeError):
        return False


def _read_one(p: Path, *, ke, M, D, force_series, stimulus_events) -> InputRecording:
    if not p.exists():
        raise _bad(p, "does not exist")
    if p.is_dir():
        raise _bad(p, "is a folder, not a file")
    suffix = p.suffix.lower()
    if suffix == ".npz" or (suffix == ".csv" and _is_rig_csv(p)):
        return _from_rig(p, Recording.load(p), ke, M, D)
    if suffix == ".csv":
        return read_lab_csv(p, ke=ke, M=M, D=D)
    if suffix == ".nwb":
        from rig.io.lab_nwb import read_nwb
        return read_nwb(p, ke, M, D, force_series, stimulus_events)
    raise _bad(p, f"unknown format {p.suffix!r}; allowed: .csv, .npz, .nwb, .toml (manifest)")


_KINDS = {"ke": "stiffness", "M": "mass", "D": "viscosity"}
_TABLE_KEYS = {"file", "ke", "M", "D", "force_series", "stimulus_events"}


def _manifest(p: Path, defaults: dict) -> list[InputRecording]:
    try:
        with open(p, "rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise _bad(p, "does not exist") from None
    except IsADirectoryError:
        raise _bad(p, "is a folder, not a file") from None
    except tomllib.TOMLDecodeError as exc:
        raise _bad(p, f"is not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise _bad(p, "is not a text file") from None
    tables = doc.get("recording")
    extra = set(doc) - {"recording"}
    if extra:
        raise _bad(p, f"has unknown top-level keys {sorted(extra)}; expected [[recording]] tables")
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise _bad(p, "has no [[recording]] tables")
    out = []
    for i, tab in enumerate(tables, 1):
        where = f"{p}: [[recording]] {i}"
        unknown = set(tab) - _TABLE_KEYS
        if unknown:
            raise ParameterError(f"{where} has unknown keys {sorted(unknown)}; allowed: "
                                 f"{sorted(_TABLE_KEYS)}")
        if not isinstance(tab.get("file"), str) or not tab["file"]:
            raise ParameterError(f"{where} needs file = \"...\" (a path relative to the manifest)")
        vals = {}
        for key, kind in _KINDS.items():
            if key in tab:
                v = tab[key]
                if isinstance(v, bool) or not isinstance(v, (int, float, str)):
                    raise ParameterError(f"{where}: {key} = {v!r} must be a number or a string")
                try:
                    vals[key] = units.parse_quantity(str(v), kind, name=key)
                except ParameterError as exc:
                    raise ParameterError(f"{where}: {exc}") from None
            else:
                vals[key] = defaults[key] if "ke" not in tab else None
        target = (p.parent / tab["file"])
        out.append(_read_one(target, ke=vals["ke"], M=vals["M"], D=vals["D"],
                             force_series=tab.get("force_series", defaults["force_series"]),
                             stimulus_events=tab.get("stimulus_events",
                                                     defaults["stimulus_events"])))
    return out


def load_inputs(paths, *, ke: float | None = None, M: float | None = None,
                D: float | None = None, force_series: str | None = None,
                stimulus_events: str | None = None) -> list[InputRecording]:
    """Read recordings for :func:`rig.identify.identify`.

    Parameters
    ----------
    paths : sequence of str or os.PathLike
        Rig NPZ/CSV, lab CSV, NWB files and TOML manifests (expanded in place).
    ke, M, D : float, optional
        The load, SI (N/m, kg, N*s/m; ``math.inf`` isometric), for every
        input that carries none of its own (a lab CSV, a foreign NWB file,
        a manifest table without ``ke``). A rig file's own load must agree.
    force_series, stimulus_events : str, optional
        Names of the NWB force TimeSeries and stimulus events, where a file
        holds more than one candidate.

    Returns
    -------
    list of InputRecording

    Raises
    ------
    ParameterError
        One line naming the file and the problem.
    """
    paths = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
    if not paths:
        raise ParameterError("no input given; give at least one recording or manifest")
    defaults = {"ke": ke, "M": M, "D": D, "force_series": force_series,
                "stimulus_events": stimulus_events}
    out: list[InputRecording] = []
    for path in paths:
        p = Path(path)
        if p.suffix.lower() == ".toml":
            out.extend(_manifest(p, defaults))
        else:
            out.append(_read_one(p, ke=ke, M=M, D=D, force_series=force_series,
                                 stimulus_events=stimulus_events))
    return out

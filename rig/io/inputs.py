"""Recordings for identification: arrays, rig files, a lab's CSV, TOML manifests, NWB.

Every reader returns :class:`InputRecording` (SI units) and raises
:class:`rig.errors.ParameterError` with one line naming the file (or the
argument) and the problem for any malformed input. Arrays
(:meth:`InputRecording.from_arrays`) pass the same checks as a file.

Formats
-------
* **Rig NPZ/CSV** (written by ``rig twitch/response --out``): read with
  :meth:`rig.io.recording.Recording.load`; the load comes from the file. The
  transducer force ``g_N`` and the stimulus times are used; the stored
  muscle (the truth of a simulation) is kept in ``truth`` for reports and is
  never read by a fit.
* **Lab CSV**: a header ``time_s,force_N,stimulus`` (or ``force_g``, grams
  weight; any column order; ``#`` comment lines before it are skipped), one
  row per sample, uniformly sampled (every time within
  rig.io.checks.TIME_UNIFORMITY of an interval of the grid through the first
  and the last sample), ``stimulus`` the number of stimuli
  delivered at that sample's time. The load must be given (``ke``, and
  ``M``, ``D``, default 0).
* **TOML manifest** (``.toml``): one ``[[recording]]`` table per recording
  with ``file`` (relative to the manifest) and, for files that carry no
  load, ``ke``, ``M``, ``D`` as numbers or strings in the paper's units or
  with an SI suffix (``"20"``, ``"196N/m"``, ``"inf"``), optionally
  ``force_series`` and ``stimulus_events`` for NWB files.
* **NWB** (``.nwb``, optional extra ``[nwb]``): the layout read is in
  :mod:`rig.io.nwb`. A rig-written file (``rig twitch/response --format
  nwb``) carries its load, muscle, ``dt_s`` and ``average_steps`` in its rig
  meta; a foreign file needs the load given.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rig.errors import ParameterError, check_range
from rig.io.checks import (
    MIN_SAMPLES,
    TIME_UNIFORMITY,
    checked_samples,
    first_off_grid,
    input_error,
    load_for,
    sample_grid,
    usable_load,
)
from rig.io.manifest import read_manifest
from rig.io.nwb import read_force_and_stimuli
from rig.io.recording import Recording
from rig.model import units
from rig.model.params import Load, Muscle
from rig.theory.sampled import StimulusLayout

__all__ = ["MIN_SAMPLES", "InputRecording", "load_inputs", "read_lab_csv", "read_nwb_input"]

#: Sub-grid for stimulus times that fall between samples (NWB event times): an
#: event is placed to within interval/(2*ARBITRARY_SUB) (+-8 us at 1 kHz).
ARBITRARY_SUB = 64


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
        ``"rig"``, ``"lab-csv"``, ``"nwb"`` or ``"arrays"``.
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

    @classmethod
    def from_arrays(cls, force_N, fs_hz: float, stimulus_times_s, load: Load, *,
                    name: str = "arrays", meta: dict | None = None) -> "InputRecording":
        """A recording to identify from, given as arrays: checked exactly as a file is.

        Parameters
        ----------
        force_N : array_like
            Transducer force per sample, N (sign as recorded), uniformly
            sampled; at least :data:`MIN_SAMPLES` samples, all finite.
        fs_hz : float
            Sampling rate, Hz (> 0): the sample interval is ``1 / fs_hz``.
        stimulus_times_s : array_like
            Stimulus times from the first sample, s (finite, at least one;
            a repeated time is several stimuli at once).
        load : Load
            The load the recording was made under; ``ke`` > 0 N/m or
            ``math.inf`` (isometric): with ke = 0 the transducer reads no
            force (g = -ke x, Eq. 6).
        name : str
            The recording in messages and in the output (its ``file``).
        meta : dict, optional
            Anything else to keep with it (provenance).

        Returns
        -------
        InputRecording
            ``source = "arrays"``, point samples (``average_steps`` 1).

        Raises
        ------
        ParameterError
            One line, ``{name}: ...``, naming the argument, its value and
            what is allowed: the checks of a lab CSV or NWB file.

        Examples
        --------
        >>> import math
        >>> import numpy as np
        >>> from rig import Load
        >>> force = np.zeros(4000)                    # 4 s at 1 kHz, N
        >>> rec = InputRecording.from_arrays(force, 1000.0, [0.5, 1.0, 1.0], Load(ke=math.inf))
        >>> rec.n_samples, rec.interval_s, rec.duration_s, rec.stimulus_times_s.size
        (4000, 0.001, 4.0, 3)
        >>> InputRecording.from_arrays(force[:10], 1000.0, [0.5], Load(ke=math.inf))
        Traceback (most recent call last):
        ...
        rig.errors.ParameterError: arrays: force_N has 10 samples; at least 64 are needed
        """
        where = str(name)
        try:
            interval = 1.0 / check_range("fs_hz", fs_hz, "Hz", low=0.0)
        except ParameterError as exc:
            raise input_error(where, str(exc)) from None
        if isinstance(fs_hz, bool) or interval == 0.0:
            raise input_error(where, f"fs_hz = {fs_hz!r} Hz is out of range; allowed: > 0 and "
                                     "finite Hz")
        if not isinstance(load, Load):
            raise input_error(where, f"load = {load!r} must be a rig.Load (e.g. "
                                     "rig.Load.from_paper_units(ke=66), or rig.Load.isometric())")
        force, times = checked_samples(where, force_N, stimulus_times_s, force_label="force_N",
                                       stimuli_label="stimulus_times_s", at="index", base=0)
        return cls(file=where, force_N=force, interval_s=float(interval),
                   stimulus_times_s=times, load=usable_load(where, load), source="arrays",
                   meta=dict(meta or {}))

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
        0; earlier stimuli stay, at negative positions). A rig sample that is
        a block mean over ``average_steps`` steps is represented by the
        block's centre (its offset ``(W - 1) dt / 2``), and the model applies
        the boxcar's gain (rig.theory.sampled.boxcar_gain, 0.4 % at 50 Hz for
        a 1 ms block). Stimuli within rig.io.checks.TIME_UNIFORMITY of an
        interval of a sample time sit on the samples.
        """
        t = np.asarray(self.stimulus_times_s, dtype=float)
        block = 1
        if self.average_steps > 1 and self.step_s:
            sub, step = int(self.average_steps), float(self.step_s)
            offset = (sub - 1) * step / 2.0
            block = sub
        else:
            x = t / self.interval_s
            if np.all(np.abs(x - np.round(x)) <= TIME_UNIFORMITY):   # on the samples
                sub, step = 1, self.interval_s
            else:
                sub, step = ARBITRARY_SUB, self.interval_s / ARBITRARY_SUB
            offset = 0.0
        pos = np.round(t / step).astype(np.int64)
        err = float(np.max(np.abs(pos * step - t))) if t.size else 0.0
        return StimulusLayout(self.n_samples - skip, self.interval_s, sub,
                              pos - skip * sub, offset, block_steps=block), err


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
        raise input_error(p, "does not exist") from None
    except IsADirectoryError:
        raise input_error(p, "is a folder, not a file") from None
    except UnicodeDecodeError:
        raise input_error(p, "is not a text file") from None
    except OSError as exc:
        raise input_error(p, f"cannot be read ({exc.strerror})") from None
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
        i += 1
    if i == len(lines):
        raise input_error(p, "is empty (no header 'time_s,force_N,stimulus')")
    header = [h.strip() for h in lines[i].split(",")]
    force_col = [h for h in header if h in ("force_N", "force_g")]
    if sorted(header) not in (sorted(["time_s", "force_N", "stimulus"]),
                              sorted(["time_s", "force_g", "stimulus"])):
        raise input_error(p, f"has the columns {','.join(header)!r}; expected time_s, force_N "
                             "(or force_g) and stimulus")
    rows = [ln for ln in lines[i + 1:] if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise input_error(p, "has a header but no samples")
    if len(rows) < MIN_SAMPLES:
        raise input_error(p, f"has {len(rows)} samples; at least {MIN_SAMPLES} are needed")
    try:
        table = np.array([[float(v) for v in r.split(",")] for r in rows])
    except ValueError:
        for k, r in enumerate(rows):
            try:
                [float(v) for v in r.split(",")]
            except ValueError:
                raise input_error(p, f"row {k + 1} ({r.strip()!r}) holds a value that is not "
                                     "a number") from None
        raise
    if table.ndim != 2 or table.shape[1] != 3:
        widths = {len(r.split(",")) for r in rows}
        raise input_error(p, f"has rows with {sorted(widths)} fields; every row needs 3")
    cols = {h: table[:, j] for j, h in enumerate(header)}
    for h in header:
        bad = ~np.isfinite(cols[h])
        if bad.any():
            raise input_error(p, f"column {h} has a NaN or infinite sample "
                                 f"(row {int(np.argmax(bad)) + 1})")
    t = cols["time_s"]
    t0, interval = sample_grid(t)
    if not interval > 0:
        raise input_error(p, "time_s does not increase")
    k = first_off_grid(t, t0, interval)
    if k is not None:
        raise input_error(p, f"time_s is not uniformly sampled: row {k + 1} is at {t[k]:.9g} "
                             f"s, {abs(t[k] - t0 - k * interval):.3g} s off the grid of "
                             f"{interval:.9g} s steps from {t0:.9g} s (allowed: within "
                             f"{TIME_UNIFORMITY:g} of a step; a gap or jitter is an error)")
    stim = cols["stimulus"]
    if np.any(stim < 0) or np.any(stim != np.round(stim)):
        raise input_error(p, "column stimulus must hold whole numbers of stimuli >= 0")
    if stim.sum() == 0:
        raise input_error(p, "has no stimuli (the stimulus column is all 0)")
    force = cols[force_col[0]]
    if force_col[0] == "force_g":
        force = units.force_to_si(force)
    times = np.repeat(np.arange(t.size) * interval, stim.astype(np.int64))
    force, times = checked_samples(p, force, times, force_label=f"column {force_col[0]}",
                                   stimuli_label="column stimulus")
    return InputRecording(file=str(p), force_N=force, interval_s=float(interval),
                          stimulus_times_s=times, load=load_for(p, ke, M, D), source="lab-csv",
                          meta={"time_origin_s": float(t[0]), "force_column": force_col[0]})


def read_nwb_input(path, *, ke=None, M=None, D=None, force_series=None,
                   stimulus_events=None) -> InputRecording:
    """Read one NWB file (layout: rig.io.nwb); the load in SI, or from a rig meta note.

    A rig-written file's load, muscle (``truth``), ``dt_s`` and
    ``average_steps`` come from its rig meta; a load given (``ke`` not None)
    replaces its load. A foreign file needs ``ke``.

    Raises
    ------
    ParameterError
        Naming the file: pynwb missing, unreadable, no or several candidate
        series or events, a bad unit, non-uniform time, NaN samples, no
        stimuli, no load.
    """
    p = Path(path)
    got = read_force_and_stimuli(p, force_series=force_series, stimulus_events=stimulus_events)
    force, st = checked_samples(p, got.force_N, got.stimulus_times_s, force_label="force series",
                                stimuli_label="stimulus events")
    meta, truth, avg, step, load = got.meta or {}, None, 1, None, None
    if got.meta is not None:
        try:
            load = Load.from_dict(meta["load_si"])
            truth = Muscle(**meta["muscle_si"]) if "muscle_si" in meta else None
            avg = int(meta.get("average_steps", 1))
            step = float(meta["dt_s"]) if "dt_s" in meta else None
        except (ValueError, KeyError, TypeError, ParameterError) as exc:
            raise input_error(p, f"has a bad rig-meta note ({exc})") from None
    if load is None or ke is not None:
        load = load_for(p, ke, M, D)
    return InputRecording(file=str(p), force_N=force, interval_s=got.interval_s,
                          stimulus_times_s=st - got.start_s, load=usable_load(p, load),
                          average_steps=avg, step_s=step, source="nwb", truth=truth, meta=meta)


def _from_rig(p: Path, rec: Recording, ke, M, D) -> InputRecording:
    if ke is not None:
        given = load_for(p, ke, M, D)
        if given.to_si() != rec.load.to_si():
            raise input_error(p, f"is a rig recording with its own load "
                                 f"({rec.load.to_paper_units()} in g/mm, g, g*s/mm); a "
                                 "different load was given for it")
    if rec.load.ke == 0.0:
        raise input_error(p, "was recorded with ke = 0 N/m: no transducer force to identify "
                             "from")
    if rec.stimulus_times_s.size == 0:
        raise input_error(p, "has no stimuli")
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
        raise input_error(p, "does not exist")
    if p.is_dir():
        raise input_error(p, "is a folder, not a file")
    suffix = p.suffix.lower()
    if suffix == ".npz" or (suffix == ".csv" and _is_rig_csv(p)):
        return _from_rig(p, Recording.load(p), ke, M, D)
    if suffix == ".csv":
        return read_lab_csv(p, ke=ke, M=M, D=D)
    if suffix == ".nwb":
        return read_nwb_input(p, ke=ke, M=M, D=D, force_series=force_series,
                              stimulus_events=stimulus_events)
    raise input_error(p, f"unknown format {p.suffix!r}; allowed: .csv, .npz, .nwb, .toml "
                         "(manifest)")


def load_inputs(paths, *, ke: float | None = None, M: float | None = None,
                D: float | None = None, force_series: str | None = None,
                stimulus_events: str | None = None) -> list[InputRecording]:
    """Read recordings for :func:`rig.identify.identify`.

    Parameters
    ----------
    paths : sequence of str or os.PathLike
        Rig NPZ/CSV, lab CSV, NWB files and TOML manifests (expanded in
        place; rig.io.manifest).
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
            out.extend(_read_one(e.file, ke=e.ke, M=e.M, D=e.D, force_series=e.force_series,
                                 stimulus_events=e.stimulus_events)
                       for e in read_manifest(p, defaults))
        else:
            out.append(_read_one(p, ke=ke, M=M, D=D, force_series=force_series,
                                 stimulus_events=stimulus_events))
    return out

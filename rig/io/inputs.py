"""Recordings for identification: arrays, rig files, a lab's CSV, TOML manifests, NWB.

Every reader returns an :class:`~rig.io.input_recording.InputRecording` (SI
units) and raises :class:`rig.errors.ParameterError` with one line naming the
file (or the argument) and the problem for any malformed input. Arrays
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
  and the last sample; at most 10 ms apart), ``stimulus`` the number of
  stimuli delivered at that sample's time, or exact stimulus times instead
  (a ``stimulus_time_s`` column, or an events file): the rules are in
  :mod:`rig.io.labcsv`. The load must be given (``ke``, and ``M``, ``D``,
  default 0).
* **TOML manifest** (``.toml``): one ``[[recording]]`` table per recording
  with ``file`` (relative to the manifest) and, for files that carry no
  load, ``ke``, ``M``, ``D`` as numbers or strings in the paper's units or
  with an SI suffix (``"20"``, ``"196N/m"``, ``"inf"``), optionally
  ``force_series`` and ``stimulus_events`` for NWB files and
  ``stimulus_events_file`` for a lab CSV, ``average_steps`` for a lab's
  file whose samples are block means (rig.io.manifest). Where each
  input's load comes from, and which contradictions are refused:
  :mod:`rig.io.loads`.
* **Lever recordings** (length imposed, :attr:`InputRecording.is_lever`): a rig
  file whose meta says ``lever: {mode: "length"}`` (``rig protocol impedance``,
  ``workloop``: ``x_m`` is the imposed length); a lab CSV with a ``length_m``
  or ``length_mm`` column (rig.io.labcsv); an Aurora ``.ddf`` trial
  (:func:`read_ddf_input`). Their load is ``Load.isometric()`` (the lever
  clamps the muscle where it puts it); a load given for them must be
  isometric or absent. A manifest may mix them with a load's recordings.
* **NWB** (``.nwb``, optional extra ``[nwb]``): the layout read is in
  :mod:`rig.io.nwb`. A rig-written file (``rig twitch/response --format
  nwb``) carries its load, muscle, ``dt_s`` and ``average_steps`` in its rig
  meta; a foreign file needs the load given.

Every input is a regular file (a FIFO or a device is refused before it is
opened). What cannot be identified from is refused by
:func:`check_for_identify` (rig.io.identifiable), which
:func:`rig.identify.identify` runs first: a constant force, too few stimuli,
an implausible stimulus rate, and the same data given twice.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from rig.errors import ParameterError
from rig.io.checks import (
    MIN_SAMPLES,
    check_interval,
    check_overlap,
    checked_samples,
    input_error,
    regular_file,
)
from rig.io.ddf import read_ddf
from rig.io.identifiable import check_for_identify
from rig.io.input_recording import (
    InputRecording,
    block_averaging,
    from_rig_recording,
    periodic_design,
)
from rig.io.labcsv import read_lab_table
from rig.io.loads import given_load, resolve_load
from rig.io.manifest import read_manifest
from rig.io.nwb import read_force_and_stimuli
from rig.io.recording import Recording
from rig.model.params import Load, Muscle

__all__ = ["MIN_SAMPLES", "InputRecording", "check_for_identify", "from_rig_recording",
           "load_inputs", "periodic_design", "read_ddf_input", "read_lab_csv",
           "read_nwb_input"]

def _given(ke, M, D) -> dict:
    return {k: (v, f"the {k} given") for k, v in (("ke", ke), ("M", M), ("D", D))
            if v is not None}


def read_lab_csv(path, *, ke=None, M=None, D=None, stimulus_events_file=None,
                 given: dict | None = None, average_steps: int = 1) -> InputRecording:
    """Read a lab CSV (format: rig.io.labcsv); the load is given in SI.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV.
    ke, M, D : float, optional
        The load, SI (N/m, kg, N*s/m; ke ``math.inf``: isometric).
    stimulus_events_file : str or os.PathLike, optional
        The exact stimulus times, where the CSV has no stimulus column.
    given : dict, optional
        Instead of ``ke``, ``M``, ``D``: rig.io.loads.given_load's values
        with where each was given (``load_inputs``).
    average_steps : int
        Each sample is the mean of this many equally spaced sub-samples (a
        rig recording written out as a lab's CSV, or an acquisition that
        block-averages; manifest key ``average_steps``): the convention of
        :func:`rig.io.input_recording.block_averaging`, as for a rig file.
        1: point samples.

    Raises
    ------
    ParameterError
        Naming the file: rig.io.labcsv.read_lab_table's refusals, no load, a
        bad ``average_steps``.
    """
    p = Path(path)
    tab = read_lab_table(p, events_file=stimulus_events_file)
    given = _given(ke, M, D) if given is None else given
    meta = {"time_origin_s": tab.time_origin_s, "force_column": tab.force_column,
            "stimulus_times": "exact" if tab.exact_times else "on samples"}
    if tab.length_m is not None:
        load = lever_load(p, given)
        meta["length_origin_m"] = tab.length_origin_m
    else:
        load = resolve_load(p, None, given)
    return InputRecording(file=str(p), force_N=tab.force_N, interval_s=tab.interval_s,
                          stimulus_times_s=tab.stimulus_times_s, load=load, source="lab-csv",
                          meta=meta, warnings=tab.warnings, length_m=tab.length_m,
                          **block_averaging(p, average_steps, tab.interval_s))


def lever_load(p, given: dict) -> Load:
    """A lever recording's load, ``Load.isometric()``; a given load must agree (or be absent).

    Raises
    ------
    ParameterError
        Naming the file: a given ke, M or D other than the clamp (ke inf,
        M = D = 0): a spring or mass and a length imposed contradict.
    """
    iso = Load.isometric()
    for k, (v, where) in given.items():
        if v != getattr(iso, k):
            raise input_error(p, f"is a lever recording (its length imposed); {k} = {v:g} "
                                 f"(SI) from {where} contradicts it: leave the load out for a "
                                 "lever's files (or give ke = inf)")
    return iso


def read_ddf_input(path, *, given: dict | None = None) -> InputRecording:
    """An Aurora ``.ddf`` trial (rig.io.ddf.read_ddf) as a lever recording to identify from.

    The force is the measured mN channel and the length the measured mm
    channel (both in SI), the length from its first sample's (kept as
    ``meta["length_origin_m"]``: the muscle's rest); the stimuli are the
    ``Stim`` column's rising edges, onset k at ``k / fs`` (a pulse several
    samples wide is one stimulus). DMC's last row, every channel at 0 V (the
    Stop sample, :attr:`rig.io.ddf.DdfFile.stop_row`), is left out
    (``meta["stop_row_dropped"]``): read as data it is a step of the whole
    length to 0 mm and of the force to 0 mN. ``meta["force_baseline_N"]``: the mean force
    before the first stimulus (the whole record when there is none); identify
    fits the force's offset itself.

    Raises
    ------
    ParameterError
        Naming the file: rig.io.ddf.read_ddf's refusals, a given load that is
        not the lever's clamp.
    """
    p = Path(path)
    d = read_ddf(p)
    load = lever_load(p, {} if given is None else given)
    keep = d.n_samples - 1 if d.stop_row else d.n_samples     # DMC's all-zero Stop row out
    stim = np.asarray(d.stimulus[:keep], dtype=int)
    onsets = np.flatnonzero((stim == 1) & (np.concatenate([[0], stim[:-1]]) == 0))
    interval = 1.0 / float(d.sample_frequency_hz)
    check_interval(p, interval, "Sample Frequency")
    force, _ = checked_samples(p, d.force_N[:keep], [0.0], force_label="force channel (mN)",
                               stimuli_label="Stim column")
    length = np.asarray(d.length_m[:keep], dtype=float)
    before = force[:onsets[0]] if onsets.size and onsets[0] > 0 else force
    meta = {"format": f"ddf {d.version}", "length_origin_m": float(length[0]),
            "force_baseline_N": float(np.mean(before)), "stimulus_times": "rising edges",
            "comments": d.comments, "stop_row_dropped": bool(d.stop_row)}
    return InputRecording(file=str(p), g_N=force, sample_interval_s=interval,
                          stimulus_times_s=onsets * interval, load=load, source="ddf",
                          meta=meta, length_m=length - length[0])


def read_nwb_input(path, *, ke=None, M=None, D=None, force_series=None,
                   stimulus_events=None, given: dict | None = None) -> InputRecording:
    """Read one NWB file (layout: rig.io.nwb); the load in SI, or from a rig meta note.

    A rig-written file's load, muscle (``truth``), ``dt_s`` and
    ``average_steps`` come from its rig meta, and a load given for it must
    agree (rig.io.loads). A foreign file needs ``ke``.

    Raises
    ------
    ParameterError
        Naming the file: pynwb missing, unreadable, no or several candidate
        series or events, a bad unit or shape, non-uniform time, a sample
        interval above 10 ms, NaN samples, no stimuli, stimuli that do not
        overlap the force, no load, a load that contradicts the file's.
    """
    p = Path(path)
    regular_file(p, p)
    got = read_force_and_stimuli(p, force_series=force_series, stimulus_events=stimulus_events)
    force, st = checked_samples(p, got.force_N, got.stimulus_times_s, force_label="force series",
                                stimuli_label="stimulus events")
    meta, truth, avg, step, own = got.meta or {}, None, 1, None, None
    if got.meta is not None:
        try:
            own = Load.from_dict(meta["load_si"])
            truth = Muscle(**meta["muscle_si"]) if "muscle_si" in meta else None
            avg = int(meta.get("average_steps", 1))
            step = float(meta["dt_s"]) if "dt_s" in meta else None
        except (ValueError, KeyError, TypeError, ParameterError) as exc:
            raise input_error(p, f"has a bad rig-meta note ({exc})") from None
    else:
        check_interval(p, got.interval_s, f"force series {got.series!r}")
    st = st - got.start_s
    check_overlap(p, st, force.size * got.interval_s, f"stimulus events {got.events!r}",
                  f"force series {got.series!r} (from {got.start_s:.9g} s)")
    load = resolve_load(p, own, _given(ke, M, D) if given is None else given)
    return InputRecording(file=str(p), force_N=force, interval_s=got.interval_s,
                          stimulus_times_s=st, load=load, average_steps=avg, step_s=step,
                          source="nwb", truth=truth, meta=meta)


def _from_rig(p: Path, rec: Recording, given: dict) -> InputRecording:
    if isinstance(rec.meta.get("lever"), dict):                 # a lever's protocol run
        return from_rig_recording(rec, str(p), lever_load(p, given))
    return from_rig_recording(rec, str(p), resolve_load(p, rec.load, given))


def _is_rig_csv(p: Path) -> bool:
    try:
        with open(p, encoding="utf-8-sig") as fh:
            return fh.readline().startswith("# meta: ")
    except (OSError, UnicodeDecodeError):
        return False


def _is_rig_ddf(p: Path) -> bool:
    """Whether a ``.ddf``'s Test Comments hold the rig's ``rig-meta:`` line (a rig-written run).

    Such a file is read as the rig Recording it holds (rig.io.recording_ddf), so
    identify fits the rig's stepped model of it (the engine's own step error
    out, rig.identify.stepped and the lever's exact map) instead of the lab's
    continuous one, which the step error would bias beyond the intervals.
    """
    from rig.io.recording_ddf import META_PREFIX
    try:
        with open(p, encoding="utf-8-sig", errors="replace") as fh:
            for line in fh:
                if line.startswith(META_PREFIX):
                    return True
                if line.strip() == "Protocol Array:":
                    return False
    except OSError:
        return False
    return False


def _read_one(p: Path, *, given, force_series, stimulus_events,
              events_file=None) -> InputRecording:
    regular_file(p, p)
    suffix = p.suffix.lower()
    if events_file is not None and (suffix != ".csv" or _is_rig_csv(p)):
        raise input_error(p, "stimulus_events_file is for a lab CSV without a stimulus column; "
                             "this file carries its own stimuli")
    if suffix == ".npz" or (suffix == ".csv" and _is_rig_csv(p)):
        return _from_rig(p, Recording.load(p), given)
    if suffix == ".csv":
        return read_lab_csv(p, stimulus_events_file=events_file, given=given)
    if suffix == ".nwb":
        return read_nwb_input(p, force_series=force_series, stimulus_events=stimulus_events,
                              given=given)
    if suffix == ".ddf":
        if _is_rig_ddf(p):          # the rig's own run: its stepped model, not the lab's
            return _from_rig(p, Recording.load(p), given)
        return read_ddf_input(p, given=given)
    raise input_error(p, f"unknown format {p.suffix!r}; allowed: .csv, .npz, .nwb, .ddf, "
                         ".toml (manifest)")


def _with_averaging(rec: InputRecording, e) -> InputRecording:
    """A manifest table's ``average_steps`` on the lab's file it names (checked)."""
    if e.average_steps is None:
        return rec
    if rec.step_s is not None:          # a rig file (NPZ, CSV or NWB) says its own
        if e.average_steps == rec.average_steps:
            return rec
        raise input_error(e.where, f"average_steps = {e.average_steps!r}, but {rec.file} is "
                                   f"a rig recording with its own average_steps = "
                                   f"{rec.average_steps}; give average_steps only for a lab's "
                                   "files")
    return replace(rec, **block_averaging(e.where, e.average_steps, rec.sample_interval_s))


def _with_design(rec: InputRecording, e) -> InputRecording:
    """A manifest table's periodic design on the input it names (checked)."""
    keys = ("period_s", "periods", "realisation", "experiment")
    if all(getattr(e, k) is None for k in keys):
        return rec
    if rec.period_s is not None:
        raise input_error(e.where, "is a rig recording with its own periodic design; give "
                                   "period_s, periods, realisation, experiment only for a "
                                   "lab's files")
    design = periodic_design(e.where, rec.interval_s, rec.n_samples, warnings=rec.warnings,
                             **{k: getattr(e, k) for k in keys})
    return replace(rec, **design)


def load_inputs(paths, *, ke: float | None = None, M: float | None = None,
                D: float | None = None, force_series: str | None = None,
                stimulus_events: str | None = None) -> list[InputRecording]:
    """Read recordings for :func:`rig.identify.identify`.

    Parameters
    ----------
    paths : sequence of str or os.PathLike
        Rig NPZ/CSV, lab CSV, NWB files, Aurora ``.ddf`` trials and TOML
        manifests (expanded in place; rig.io.manifest).
    ke, M, D : float, optional
        The load, SI (N/m, kg, N*s/m; ``math.inf`` isometric), for every
        input that carries none of its own (a lab CSV, a foreign NWB file,
        a manifest table without ``ke``). A rig file's own load, and a
        manifest table's, must agree (rig.io.loads).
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

    Notes
    -----
    A well-formed file is read even where there is nothing to identify from
    (a twitch, a flat force) or it is given twice: :func:`rig.identify.identify`
    refuses those (:func:`check_for_identify`).
    """
    paths = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
    if not paths:
        raise ParameterError("no input given; give at least one recording or manifest")
    options = {"ke": ke, "M": M, "D": D}
    names = {"force_series": force_series, "stimulus_events": stimulus_events}
    out: list[InputRecording] = []
    for path in paths:
        p = Path(path)
        if p.suffix.lower() == ".toml":
            out.extend(_with_design(_with_averaging(_read_one(
                e.file, given=given_load(options, e), force_series=e.force_series,
                stimulus_events=e.stimulus_events, events_file=e.stimulus_events_file), e), e)
                for e in read_manifest(p, names))
        else:
            out.append(_read_one(p, given=given_load(options, None), **names))
    return out

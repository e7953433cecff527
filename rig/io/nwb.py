"""NWB files, the one codec for writing and reading (optional extra ``[nwb]``).

This module knows the NWB layout and nothing of the rig's recording types: it
writes and reads plain arrays and a meta dict. :mod:`rig.io.recording` (the
lossless round trip of a :class:`~rig.io.recording.Recording`) and
:mod:`rig.io.inputs` (``rig identify file.nwb``, a lab's file or the rig's)
build their types from what it returns, and validate them.

Layout written by :func:`write_nwb`:

* ``acquisition/transducer_force``: TimeSeries of g (N), ``rate`` = 1/sample
  interval, ``starting_time`` 0 - the one force series a reader finds;
* ``acquisition/stimuli``: EventsTable (pynwb >= 4) with a ``timestamp``
  column, the stimulus times as simulated (s);
* ``processing/rig``: every per-sample column of the recording as a
  TimeSeries of its own, for a lossless round trip;
* ``notes``: ``rig-meta: {json}`` (:data:`NWB_META_PREFIX`), the NPZ meta
  (``load_si`` with ``ke`` null when isometric, ``muscle_si``, ``dt_s``,
  ``average_steps``, ...).

The file's identifier and dates are derived from its content, so the same
recording gives the same content (HDF5 itself may still differ in bytes).

Layout read by :func:`read_force_and_stimuli` (any NWB file):

* the force: a ``TimeSeries`` in ``acquisition``, unit ``N`` (or ``g``,
  grams weight), uniformly sampled (``rate``, or uniform ``timestamps``:
  rig.io.checks.first_off_grid); where several are there, ``force_series``
  names one; a rig-written file's ``g_N`` or ``transducer_force`` is picked
  without it;
* the stimuli: an ``EventsTable`` (pynwb >= 4, or ndx-events), ndx-events
  ``Events``, or an ``AnnotationSeries`` in ``acquisition``, their
  timestamps in the file's clock; ``stimulus_events`` names one of several,
  a rig-written file's ``stimuli`` are picked without it.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rig.errors import ParameterError
from rig.io.checks import first_off_grid, grid_break, input_error, sample_grid
from rig.model import units

__all__ = ["FORCE_SERIES", "NWB_META_PREFIX", "NWBForce", "RIG_FORCE_SERIES",
           "STIMULUS_EVENTS", "read_force_and_stimuli", "read_rig_nwb", "write_nwb"]

#: Prefix of the rig meta in a rig-written file's ``notes``.
NWB_META_PREFIX = "rig-meta: "
#: Name of the transducer force series the rig writes.
FORCE_SERIES = "transducer_force"
#: Force series a rig-written file may hold (first found wins; ``g_N`` is a column).
RIG_FORCE_SERIES = ("g_N", FORCE_SERIES)
#: Name of the rig's stimulus events.
STIMULUS_EVENTS = "stimuli"
#: Name of the processing module that holds every column.
RIG_MODULE = "rig"
#: What the readers say without pynwb.
_NEEDS_EXTRA = ("reading NWB needs the optional extra [nwb] (pip install "
                "'virtual-muscle-rig[nwb]': pynwb, ndx-events)")
_EVENT_TYPES = ("Events", "EventsTable", "AnnotationSeries", "TimestampVectorData")
_GRAMS = ("g", "gram", "grams", "g-weight", "gram-force")
_NEWTONS = ("n", "newton", "newtons")


def write_nwb(path, *, meta: dict, columns: dict, column_units: dict, force: str,
              interval_s: float, stimulus_times_s) -> Path:
    """Write one recording's arrays as an NWB file at ``path`` (see the module doc).

    Parameters
    ----------
    path : str or os.PathLike
        The file; removed again if the write fails.
    meta : dict
        JSON-ready meta, written as ``rig-meta: {json}`` in ``notes``
        (``format_version`` 1 added when absent).
    columns : dict of numpy.ndarray
        The per-sample columns, each a series of ``processing/rig``.
    column_units : dict of str
        Unit of each column (``"N"``, ``"m"``, ...).
    force : str
        The column written as ``acquisition/transducer_force`` (unit N).
    interval_s : float
        Sample interval, s.
    stimulus_times_s : array_like
        Stimulus times, s.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ParameterError
        Without the extra ``[nwb]``.
    """
    pynwb = _pynwb(None)
    from pynwb.event import EventsTable, TimestampVectorData
    path = Path(path)
    meta = dict(meta)
    meta.setdefault("format_version", 1)
    meta_json = json.dumps(meta)
    digest = hashlib.sha256(meta_json.encode() + np.asarray(columns[force]).tobytes()).hexdigest()
    when = _dt.datetime(2000, 1, 1, tzinfo=_dt.timezone.utc)   # no wall clock: same content
    rate = 1.0 / interval_s
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nwb = pynwb.NWBFile(session_description=f"virtual muscle rig: {meta.get('stimulus', '')}",
                            identifier=digest[:32], session_start_time=when,
                            file_create_date=when, notes=NWB_META_PREFIX + meta_json,
                            source_script="rig (virtual-muscle-rig)")
        nwb.add_acquisition(pynwb.TimeSeries(
            name=FORCE_SERIES, data=columns[force], unit="N", rate=rate, starting_time=0.0,
            description="transducer force g = -ke*x (Eq. 6); isometric: ki*x2"))
        stim = EventsTable(name=STIMULUS_EVENTS, description="stimulus times as simulated",
                           columns=[TimestampVectorData(name="timestamp",
                                                        description="stimulus time, s",
                                                        data=np.asarray(stimulus_times_s,
                                                                        dtype=float))])
        nwb.add_acquisition(stim)
        mod = nwb.create_processing_module(name=RIG_MODULE, description="every logged signal")
        for c, v in columns.items():
            mod.add(pynwb.TimeSeries(name=c, data=np.asarray(v), unit=column_units[c],
                                     rate=rate, starting_time=0.0, description=c))
        try:
            with pynwb.NWBHDF5IO(str(path), "w") as io:
                io.write(nwb)
        except BaseException:
            path.unlink(missing_ok=True)
            raise
    return path


def read_rig_nwb(path, columns, *, name=None) -> tuple[dict, dict]:
    """The meta and the columns of a rig-written NWB file, unvalidated.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    columns : sequence of str
        The columns to read from ``processing/rig``.
    name : str, optional
        The file as messages name it (default: the path).

    Returns
    -------
    meta, columns : dict, dict of numpy.ndarray

    Raises
    ------
    ParameterError
        Naming the file: pynwb missing, not readable, not rig-written (no
        rig meta), a bad rig meta, a column missing.
    """
    name = str(path) if name is None else name
    with _opened(path, name) as nwb:
        meta = _rig_meta(nwb, name)
        if meta is None or RIG_MODULE not in nwb.processing:
            raise input_error(name, "is not a rig-written NWB file (no rig meta); a foreign "
                                    "NWB file goes to rig identify")
        mod = nwb.processing[RIG_MODULE]
        missing = [c for c in columns if c not in mod.data_interfaces]
        if missing:
            raise input_error(name, f"lacks the column(s) {', '.join(missing)}")
        return meta, {c: np.asarray(mod[c].data[:]) for c in columns}


@dataclass(frozen=True, eq=False)
class NWBForce:
    """The force and the stimuli of an NWB file, in the file's own clock.

    Attributes
    ----------
    force_N : numpy.ndarray
        Force per sample, N (``conversion`` applied, grams weight converted).
    interval_s : float
        Sample interval, s.
    start_s : float
        Time of the first sample, s.
    stimulus_times_s : numpy.ndarray
        Stimulus times, s (same clock as ``start_s``).
    series, events : str
        Names of the force series and the stimulus events read.
    meta : dict or None
        The rig meta of a rig-written file (None: a foreign file).
    """

    force_N: np.ndarray
    interval_s: float
    start_s: float
    stimulus_times_s: np.ndarray
    series: str
    events: str
    meta: dict | None


def read_force_and_stimuli(path, *, force_series: str | None = None,
                           stimulus_events: str | None = None) -> NWBForce:
    """The force series and stimulus events of any NWB file (see the module doc).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    force_series, stimulus_events : str, optional
        Names in ``acquisition``, where there are several candidates.

    Returns
    -------
    NWBForce

    Raises
    ------
    ParameterError
        Naming the file: pynwb missing, not readable, no or several candidate
        series or events, a bad unit, non-uniform timestamps, events without
        timestamps, a bad rig meta.
    """
    p = path
    with _opened(path, str(path)) as nwb:
        meta = _rig_meta(nwb, p)
        acq = dict(nwb.acquisition)
        events = {k: v for k, v in acq.items() if type(v).__name__ in _EVENT_TYPES}
        series = {k: v for k, v in acq.items() if k not in events and hasattr(v, "data")
                  and type(v).__name__ == "TimeSeries"}
        if meta is not None and force_series is None:       # a rig file names its series
            force_series = next((n for n in RIG_FORCE_SERIES if n in series), None)
        if meta is not None and stimulus_events is None and STIMULUS_EVENTS in events:
            stimulus_events = STIMULUS_EVENTS
        fs_name = _pick(p, series, force_series, "force series", "force_series")
        ev_name = _pick(p, events, stimulus_events, "stimulus events", "stimulus_events")
        ts = series[fs_name]
        raw = np.asarray(ts.data[:])
        if raw.ndim == 2 and raw.shape[1] == 1:             # one channel as a column
            raw = raw[:, 0]
        if raw.ndim != 1:
            raise input_error(p, f"force series {fs_name!r} has shape {raw.shape}; expected one "
                                 "channel, shape (n,): store each channel as its own "
                                 "TimeSeries and choose one with force_series",
                              arguments=("force_series",))
        if np.iscomplexobj(raw):
            raise input_error(p, f"force series {fs_name!r} holds complex values ({raw.dtype}); "
                                 "expected real forces")
        data = raw.astype(float)
        unit = str(getattr(ts, "unit", "N")).strip().lower()
        data = data * float(getattr(ts, "conversion", 1.0) or 1.0)
        if unit in _GRAMS:
            data = units.force_to_si(data)
        elif unit not in _NEWTONS:
            raise input_error(p, f"force series {fs_name!r} has the unit {ts.unit!r}; "
                                 "expected N or g")
        if ts.rate is not None:
            interval, t0 = 1.0 / float(ts.rate), float(ts.starting_time or 0.0)
        else:
            tt = np.asarray(ts.timestamps[:], dtype=float)
            if tt.shape != data.shape:
                raise input_error(p, f"force series {fs_name!r} has {data.size} samples but "
                                     f"{tt.size} timestamps")
            t0, interval = sample_grid(tt) if tt.size > 1 else (0.0, 0.0)
            k = first_off_grid(tt, t0, interval)
            if not interval > 0 or k is not None:
                # the steps say where the grid breaks (a fitted grid tilts: a dropped
                # timestamp at 3000 would be named near the start)
                b = grid_break(tt) if tt.size > 2 else None
                where = (f": timestamp {b} breaks the steps of the timestamps before it "
                         f"(step {tt[b] - tt[b - 1]:.9g} s where the others are "
                         f"{float(np.median(np.diff(tt))):.9g} s)" if b is not None else
                         "" if k is None else
                         f": timestamp {k} is off the grid of {interval:.9g} s steps from "
                         f"{t0:.9g} s")
                raise input_error(p, f"force series {fs_name!r} is not uniformly sampled"
                                  + where)
        ev = events[ev_name]
        if hasattr(ev, "timestamps") and ev.timestamps is not None:
            st = np.asarray(ev.timestamps[:], dtype=float)
        elif hasattr(ev, "columns") and "timestamp" in ev.colnames:
            st = np.asarray(ev["timestamp"][:], dtype=float)
        else:
            raise input_error(p, f"stimulus events {ev_name!r} hold no timestamps")
    return NWBForce(force_N=data, interval_s=float(interval), start_s=t0,
                    stimulus_times_s=st, series=fs_name, events=ev_name, meta=meta)


def _pynwb(name):
    """pynwb, or the error naming the extra (``name`` None: writing)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import pynwb
            from pynwb.event import EventsTable, TimestampVectorData  # noqa: F401
    except ImportError as exc:
        if name is not None:
            raise input_error(name, _NEEDS_EXTRA) from None
        raise ParameterError(f'format="nwb" needs the optional extra [nwb] ({exc}); install it '
                             "with pip install 'virtual-muscle-rig[nwb]'") from None
    if not hasattr(pynwb, "event"):         # pynwb < 4: events come from ndx-events
        with contextlib.suppress(ImportError):
            import ndx_events  # noqa: F401  (registers the Events types)
    return pynwb


@contextlib.contextmanager
def _opened(path, name):
    """The NWBFile of ``path``, open for reading; pynwb/h5py errors name the file."""
    pynwb = _pynwb(name)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")     # namespace notices of cached extensions
            io = pynwb.NWBHDF5IO(str(path), "r", load_namespaces=True)
            nwb = io.read()
    except Exception as exc:  # noqa: BLE001 - pynwb/h5py raise many kinds
        raise input_error(name, f"is not a readable NWB file ({type(exc).__name__}: "
                                f"{exc})") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield nwb
    except ParameterError:
        raise
    except Exception as exc:  # noqa: BLE001 - lazily read datasets fail here
        raise input_error(name, f"is not a readable NWB file ({type(exc).__name__}: "
                                f"{exc})") from None
    finally:
        io.close()


def _rig_meta(nwb, name) -> dict | None:
    """The rig meta in ``notes``, or None for a foreign file."""
    notes = str(getattr(nwb, "notes", "") or "")
    if not notes.startswith(NWB_META_PREFIX):
        return None
    try:
        meta = json.loads(notes[len(NWB_META_PREFIX):])
    except ValueError as exc:
        raise input_error(name, f"has a bad rig-meta note ({exc})") from None
    if not isinstance(meta, dict):
        raise input_error(name, "has a bad rig-meta note (not a JSON object)")
    return meta


def _pick(p, cands: dict, name, what, option):
    if name is not None:
        if name not in cands:
            raise input_error(p, f"has no {what} named {name!r}; it has: "
                                 f"{', '.join(sorted(cands)) or 'none'}")
        return name
    if not cands:
        raise input_error(p, f"holds no {what}")
    if len(cands) > 1:
        raise input_error(p, f"holds several {what} ({', '.join(sorted(cands))}); choose one "
                             f"with {option}", arguments=(option,))
    return next(iter(cands))

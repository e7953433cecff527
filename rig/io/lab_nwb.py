"""NWB recordings for identification (optional extra ``[nwb]``: pynwb, ndx-events).

Layout read:

* the force: a ``TimeSeries`` in ``acquisition``, unit ``N`` (or ``g``,
  grams weight), uniformly sampled (``rate``, or uniform ``timestamps``);
  where several are there, ``force_series`` names one;
* the stimuli: an ``EventsTable`` (pynwb >= 4, or ndx-events), ndx-events
  ``Events``, or an ``AnnotationSeries`` in ``acquisition``, their
  timestamps in the file's clock; ``stimulus_events`` names one of several;
* a rig-written file (``rig twitch/response --format nwb``) carries its meta
  as ``rig-meta: {json}`` in ``notes``, with the NPZ meta's keys
  (``load_si`` with ``ke`` null when isometric, ``muscle_si``, ``dt_s``,
  ``average_steps``, ...): its load comes from there, and its transducer
  force series named ``g_N`` (or ``transducer_force``) and events named
  ``stimuli`` are picked without options. A foreign file needs the load given.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from rig.model import units
from rig.errors import ParameterError
from rig.model.params import Load, Muscle
from rig.io.inputs import MIN_SAMPLES, TIME_UNIFORMITY, InputRecording, _bad, _load_from

__all__ = ["NWB_META_PREFIX", "read_nwb"]

#: Prefix of the rig meta in a rig-written NWB file's ``notes``.
NWB_META_PREFIX = "rig-meta: "
#: Names of the transducer force series a rig-written file may use (first found wins).
RIG_FORCE_SERIES = ("g_N", "transducer_force")
#: Name of a rig-written file's stimulus events.
RIG_STIMULUS_EVENTS = "stimuli"


def read_nwb(p: Path, ke, M, D, force_series, stimulus_events) -> InputRecording:
    """Read one NWB file (see module doc); the load in SI, or from a rig meta note.

    Raises
    ------
    ParameterError
        Naming the file: pynwb missing, unreadable, no or several candidate
        series or events, a bad unit, non-uniform time, NaN samples, no
        stimuli, no load.
    """
    try:
        import pynwb
    except ImportError:
        raise _bad(p, "reading NWB needs the optional extra [nwb] (pip install "
                      "'virtual-muscle-rig[nwb]': pynwb, ndx-events)") from None
    import warnings
    if not hasattr(pynwb, "event"):         # pynwb < 4: events come from ndx-events
        try:
            import ndx_events  # noqa: F401  (registers the Events types)
        except ImportError:
            pass
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")     # namespace notices of cached extensions
            io = pynwb.NWBHDF5IO(str(p), "r", load_namespaces=True)
            nwb = io.read()
    except Exception as exc:  # pynwb/h5py raise many kinds
        raise _bad(p, f"is not a readable NWB file ({type(exc).__name__}: {exc})") from None
    try:
        acq = dict(nwb.acquisition)
        ev_types = ("Events", "EventsTable", "AnnotationSeries", "TimestampVectorData")
        events = {k: v for k, v in acq.items() if type(v).__name__ in ev_types}
        series = {k: v for k, v in acq.items() if k not in events and hasattr(v, "data")
                  and type(v).__name__ == "TimeSeries"}
        rig_file = str(getattr(nwb, "notes", "") or "").startswith(NWB_META_PREFIX)
        if rig_file and force_series is None:            # a rig file names its series
            force_series = next((n for n in RIG_FORCE_SERIES if n in series), None)
        if rig_file and stimulus_events is None and RIG_STIMULUS_EVENTS in events:
            stimulus_events = RIG_STIMULUS_EVENTS
        fs_name = _pick(p, series, force_series, "force series", "--force-series")
        ev_name = _pick(p, events, stimulus_events, "stimulus events", "--stimulus-events")
        ts = series[fs_name]
        data = np.asarray(ts.data[:], dtype=float).ravel()
        unit = str(getattr(ts, "unit", "N")).strip().lower()
        conv = float(getattr(ts, "conversion", 1.0) or 1.0)
        data = data * conv
        if unit in ("g", "gram", "grams", "g-weight", "gram-force"):
            data = units.force_to_si(data)
        elif unit not in ("n", "newton", "newtons"):
            raise _bad(p, f"force series {fs_name!r} has the unit {ts.unit!r}; expected N or g")
        if ts.rate is not None:
            interval = 1.0 / float(ts.rate)
            t0 = float(ts.starting_time or 0.0)
        else:
            tt = np.asarray(ts.timestamps[:], dtype=float)
            d = np.diff(tt)
            med = float(np.median(d))
            if not med > 0 or np.max(np.abs(d - med)) > TIME_UNIFORMITY * med:
                raise _bad(p, f"force series {fs_name!r} is not uniformly sampled")
            interval, t0 = (tt[-1] - tt[0]) / (tt.size - 1), float(tt[0])
        ev = events[ev_name]
        if hasattr(ev, "timestamps") and ev.timestamps is not None:
            st = np.asarray(ev.timestamps[:], dtype=float)
        elif hasattr(ev, "columns") and "timestamp" in ev.colnames:
            st = np.asarray(ev["timestamp"][:], dtype=float)
        else:
            raise _bad(p, f"stimulus events {ev_name!r} hold no timestamps")
        notes = str(getattr(nwb, "notes", "") or "")
    finally:
        io.close()
    if data.size < MIN_SAMPLES:
        raise _bad(p, f"force series has {data.size} samples; at least {MIN_SAMPLES} are needed")
    if not np.all(np.isfinite(data)):
        raise _bad(p, f"force series has a NaN or infinite sample (row "
                      f"{int(np.argmax(~np.isfinite(data))) + 1})")
    if st.size == 0 or not np.all(np.isfinite(st)):
        raise _bad(p, "has no stimuli (or non-finite stimulus times)")
    meta, truth, avg, step = {}, None, 1, None
    load = None
    if notes.startswith(NWB_META_PREFIX):
        try:
            meta = json.loads(notes[len(NWB_META_PREFIX):])
            ld = meta["load_si"]
            load = Load(**{k: (math.inf if v is None else v) for k, v in ld.items()})
            truth = Muscle(**meta["muscle_si"]) if "muscle_si" in meta else None
            avg = int(meta.get("average_steps", 1))
            step = float(meta["dt_s"]) if "dt_s" in meta else None
        except (ValueError, KeyError, TypeError, ParameterError) as exc:
            raise _bad(p, f"has a bad rig-meta note ({exc})") from None
    if load is None or ke is not None:
        load = _load_from(p, ke, M, D)
    return InputRecording(file=str(p), force_N=data, interval_s=float(interval),
                          stimulus_times_s=st - t0, load=load, average_steps=avg, step_s=step,
                          source="nwb", truth=truth, meta=meta)


def _pick(p, cands: dict, name, what, option):
    if name is not None:
        if name not in cands:
            raise _bad(p, f"has no {what} named {name!r}; it has: "
                          f"{', '.join(sorted(cands)) or 'none'}")
        return name
    if not cands:
        raise _bad(p, f"holds no {what}")
    if len(cands) > 1:
        raise _bad(p, f"holds several {what} ({', '.join(sorted(cands))}); choose one with "
                      f"{option}")
    return next(iter(cands))

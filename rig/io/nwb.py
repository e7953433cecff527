"""Recordings as NWB files (optional extra ``[nwb]``: pynwb, ndx-events).

Layout written by :func:`write_nwb` (read back by :func:`read_nwb` and by
``rig identify file.nwb``, rig.io.lab_nwb):

* ``acquisition/transducer_force``: TimeSeries of g (N), ``rate`` = 1/sample
  interval, ``starting_time`` 0 — the one force series a reader finds;
* ``acquisition/stimuli``: EventsTable (pynwb >= 4) with a ``timestamp``
  column, the stimulus times as simulated (s);
* ``processing/rig``: every per-sample column of the Recording (rig.io.recording
  .COLUMNS) as a TimeSeries of its own, for a lossless round trip;
* ``notes``: ``rig-meta: {json}``, the NPZ meta (load, muscle, provenance).

The file's identifier and dates are derived from the recording, so the same
recording gives the same content (HDF5 itself may still differ in bytes).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import warnings
from pathlib import Path

import numpy as np

from rig.errors import ParameterError

#: Prefix of the rig meta in ``notes`` (shared with rig.identify.nwb).
NWB_META_PREFIX = "rig-meta: "
FORCE_SERIES = "transducer_force"
STIMULUS_EVENTS = "stimuli"
UNITS = {"time_s": "s", "g_N": "N", "f_N": "N", "x_m": "m", "x1_m": "m", "active_N": "N",
         "stimulus_counts": "stimuli"}


def _pynwb():
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import pynwb
            from pynwb.event import EventsTable, TimestampVectorData  # noqa: F401
    except ImportError as exc:
        raise ParameterError(f"--format nwb needs the optional extra [nwb] ({exc}); install it "
                             "with pip install 'virtual-muscle-rig[nwb]'") from None
    return pynwb


def write_nwb(rec, path) -> Path:
    """Write a Recording as an NWB file at ``path`` (see the module doc)."""
    pynwb = _pynwb()
    from pynwb.event import EventsTable, TimestampVectorData
    path = Path(path)
    meta = rec.full_meta()
    meta.setdefault("format_version", 1)
    meta_json = json.dumps(meta)
    digest = hashlib.sha256(meta_json.encode() + rec.g_N.tobytes()).hexdigest()
    when = _dt.datetime(2000, 1, 1, tzinfo=_dt.timezone.utc)   # no wall clock: same content
    rate = 1.0 / rec.sample_interval_s
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nwb = pynwb.NWBFile(session_description=f"virtual muscle rig: {meta.get('stimulus', '')}",
                            identifier=digest[:32], session_start_time=when,
                            file_create_date=when, notes=NWB_META_PREFIX + meta_json,
                            source_script="rig (virtual-muscle-rig)")
        nwb.add_acquisition(pynwb.TimeSeries(
            name=FORCE_SERIES, data=rec.g_N, unit="N", rate=rate, starting_time=0.0,
            description="transducer force g = -ke*x (Eq. 6); isometric: ki*x2"))
        stim = EventsTable(name=STIMULUS_EVENTS, description="stimulus times as simulated",
                           columns=[TimestampVectorData(name="timestamp",
                                                        description="stimulus time, s",
                                                        data=np.asarray(rec.stimulus_times_s,
                                                                        dtype=float))])
        nwb.add_acquisition(stim)
        mod = nwb.create_processing_module(name="rig", description="every logged signal")
        for c, v in rec.columns().items():
            mod.add(pynwb.TimeSeries(name=c, data=np.asarray(v), unit=UNITS[c], rate=rate,
                                     starting_time=0.0, description=c))
        try:
            with pynwb.NWBHDF5IO(str(path), "w") as io:
                io.write(nwb)
        except BaseException:
            path.unlink(missing_ok=True)
            raise
    return path


def read_nwb(path):
    """Read a rig-written NWB file back as a Recording (validated as every recording)."""
    from rig.io.recording import COLUMNS, Recording, _bad, _validated
    pynwb = _pynwb()
    name = f"recording file {str(path)!r}"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with pynwb.NWBHDF5IO(str(path), "r") as io:
                nwb = io.read()
                notes = str(nwb.notes or "")
                if not notes.startswith(NWB_META_PREFIX) or "rig" not in nwb.processing:
                    raise _bad(name, "is not a rig-written NWB file (no rig meta); a foreign "
                               "NWB file goes to rig identify")
                meta = json.loads(notes[len(NWB_META_PREFIX):])
                mod = nwb.processing["rig"]
                cols = {c: np.asarray(mod[c].data[:]) for c in COLUMNS}
    except ParameterError:
        raise
    except Exception as exc:   # noqa: BLE001 - h5py/pynwb raise many kinds
        raise _bad(name, f"is not a readable NWB file ({type(exc).__name__}: {exc})") from None
    return _validated(Recording, name, meta, cols)

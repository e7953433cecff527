"""One trial for ``rig analyze``: a lab's file or the rig's own recording, in SI.

:func:`load_trial` reads, by the file's name:

* ``.ddf``: an Aurora DMC trial (:func:`rig.io.ddf.read_ddf`): the measured
  length (AI, mm) and force (AI, mN), the ``Stim`` column, the protocol array;
* ``.npz``, ``.nwb``, and a ``.csv`` whose first line is ``# meta:``: a rig
  recording (:meth:`rig.io.recording.Recording.load`): ``x_m`` (the lever's
  length), ``g_N`` (the transducer's force; the lever's force in a lever
  run), ``stimulus_counts``, and the program in its metadata;
* any other ``.csv``: a lab table (:mod:`rig.protocols.trial_csv`).

The type a trial declares (:meth:`Trial.declared_type`): from a protocol
array, ``Sine Wave`` -> workloop (with its frequency), else
``Stimulus-Tetanus`` -> tetanus, else ``Stimulus-Twitch`` -> twitch, else
``Stimulus-Train`` -> workloop (workloopR reads a train as a work loop); from
a rig recording's program, its ``protocol`` (workloop, tetanus, force-frequency
-> tetanus; ``rig twitch``'s recordings carry no program: ``type="twitch"``).
Anything else declares none, and the caller needs ``type=``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rig.errors import ParameterError
from rig.io.checks import input_error, regular_file
from rig.io.ddf_format import OtherAction, SineWave, Stop, Tetanus, Train, Twitch

__all__ = ["TYPES", "Trial", "load_trial"]

#: The analyses' types.
TYPES = ("twitch", "tetanus", "workloop")
_PROGRAM_TYPES = {"workloop": "workloop", "tetanus": "tetanus", "force-frequency": "tetanus",
                  "twitch": "twitch"}


@dataclass(frozen=True, eq=False)
class Trial:
    """A trial's samples (SI) and what its file says about its program.

    Attributes
    ----------
    path : pathlib.Path
    mtime : float
        The file's modification time, s since the epoch (workloopR's ``mtime``).
    time_s, length_m, force_N : ndarray
        s, m (lengthening positive), N.
    stimulus : ndarray
        The stimulus channel per sample (0/1 or counts).
    sample_frequency_hz : float
        fs, Hz.
    actions : tuple or None
        A ``.ddf`` file's protocol array (None for other files).
    program : dict or None
        A rig recording's program (its metadata's ``lever.program`` or
        ``program``; None for other files).
    source : str
        ``ddf``, ``recording`` or ``csv``.
    """

    path: Path
    mtime: float
    time_s: np.ndarray
    length_m: np.ndarray
    force_N: np.ndarray
    stimulus: np.ndarray
    sample_frequency_hz: float
    actions: tuple | None
    program: dict | None
    source: str

    def __repr__(self) -> str:
        return (f"<Trial {self.path.name!r} ({self.source}): {self.time_s.size} samples at "
                f"{self.sample_frequency_hz:g} Hz, declares {self.declared_type()}>")

    def declared_type(self) -> str | None:
        """The type the file declares (module docstring), or None."""
        if self.actions is not None:
            kinds = [type(a) for a in self.actions]
            for cls, name in ((SineWave, "workloop"), (Tetanus, "tetanus"), (Twitch, "twitch"),
                              (Train, "workloop")):
                if cls in kinds:
                    return name
            return None
        if self.program is not None:
            return _PROGRAM_TYPES.get(str(self.program.get("protocol")))
        return None

    def no_type_reason(self) -> str:
        """Why :meth:`declared_type` is None, naming the file and the line."""
        if self.actions is not None:
            other = [a for a in self.actions if isinstance(a, OtherAction)]
            first = other[0] if other else next((a for a in self.actions
                                                 if not isinstance(a, Stop)), self.actions[0])
            name = first.name if isinstance(first, OtherAction) else type(first).__name__
            return (f"{self.path}: line {first.line}: the protocol array's {name!r} gives no "
                    "type (only Sine Wave, Stimulus-Train, Stimulus-Tetanus or "
                    "Stimulus-Twitch do)")
        if self.source == "recording":
            return f"{self.path}: the recording's metadata names no lever or isometric program"
        return f"{self.path}: a CSV table names no protocol"

    def cycle_frequency_hz(self) -> float | None:
        """The work loop's frequency the file states (a ``.ddf`` sine, a rig program), Hz."""
        if self.actions is not None:
            sines = [a for a in self.actions if isinstance(a, SineWave)]
            if sines:
                return float(sines[0].frequency_hz)
            trains = [a for a in self.actions if isinstance(a, Train) and a.train_rate_hz > 0]
            return float(trains[0].train_rate_hz) if trains else None
        if self.program is not None and self.program.get("cycle_frequency_hz") is not None:
            return float(self.program["cycle_frequency_hz"])
        return None


def _mtime(p: Path) -> float:
    try:
        return float(os.stat(p).st_mtime)
    except OSError as exc:
        raise input_error(p, f"cannot be read ({exc.strerror})") from None


def _from_ddf(p: Path) -> Trial:
    from rig.io.ddf import read_ddf
    d = read_ddf(p)
    return Trial(p, _mtime(p), d.time_s, d.length_m, d.force_N, d.stimulus.astype(float),
                 d.sample_frequency_hz, d.protocol, None, "ddf")


def _from_recording(p: Path) -> Trial:
    from rig.io.recording import Recording
    rec = Recording.load(p)
    meta = rec.meta
    program = (meta.get("lever") or {}).get("program") or meta.get("program")
    return Trial(p, _mtime(p), rec.time_s, rec.x_m, rec.g_N, rec.stimulus_counts.astype(float),
                 rec.sample_rate_hz, None, dict(program) if isinstance(program, dict) else None,
                 "recording")


def _from_csv(p: Path) -> Trial:
    from rig.protocols.trial_csv import read_trial_csv
    t, x, F, s = read_trial_csv(p)
    fs = (t.size - 1) / (t[-1] - t[0])
    return Trial(p, _mtime(p), t - t[0], x, F, s, fs, None, None, "csv")


def _is_rig_csv(p: Path) -> bool:
    with open(p, "rb") as fh:
        head = fh.read(16)
    for mark in (b"\xef\xbb\xbf",):
        if head.startswith(mark):
            head = head[len(mark):]
    return head.startswith(b"# meta: ")


def load_trial(path) -> Trial:
    """Read one trial (module docstring) into SI.

    Raises
    ------
    ParameterError
        Not a regular file, a suffix the rig does not read (allowed: .ddf,
        .npz, .nwb, .csv), or the reader's own refusal, naming the file and line.
    """
    p = Path(path)
    regular_file(p, p)
    suffix = p.suffix.lower()
    if suffix == ".ddf":
        return _from_ddf(p)
    if suffix in (".npz", ".nwb"):
        return _from_recording(p)
    if suffix == ".csv":
        return _from_recording(p) if _is_rig_csv(p) else _from_csv(p)
    raise ParameterError(f"{p}: unknown file type {p.suffix!r}; allowed: .ddf (Aurora DMC), "
                         ".npz, .nwb, .csv (a rig recording or a lab table)")

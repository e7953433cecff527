"""The Recording: what one simulated experiment logged, with its provenance.

Signals are time-aligned with the stimuli (see :mod:`rig.stimulus`): sample k
is the state at t_k = k * sample_interval_s, before the motion of that step.
With ``average_steps`` > 1 each sample is the mean over the steps
[k*B, (k+1)*B) and ``stimulus_counts`` the number of stimuli in those steps.

Files: ``.npz`` (arrays plus a JSON ``meta`` entry) and ``.csv`` (a
``# meta: {json}`` first line, then one row per sample). Both are written to a
temporary file and renamed, so a failed write leaves no partial file.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ParameterError
from .params import Load, Muscle

#: Per-sample columns, in file order, with their units in the name.
COLUMNS = ("time_s", "g_N", "f_N", "x_m", "x1_m", "active_N", "stimulus_counts")


@dataclass(frozen=True, eq=False)
class Recording:
    """One simulated experiment.

    Attributes
    ----------
    time_s : numpy.ndarray
        Sample times, s (t_k = k * sample_interval_s).
    g_N : numpy.ndarray
        Transducer force g = -ke*x (Eq. 6), N; for the isometric (clamped)
        load the transducer reads the muscle force ki*x2.
    f_N : numpy.ndarray
        The muscle's own force f = ki*x2 (Eq. 20), N.
    x_m : numpy.ndarray
        Muscle length change x = x1 + x2, m (0 when isometric).
    x1_m : numpy.ndarray
        Length change of the parallel group, m.
    active_N : numpy.ndarray
        Active-state force C * sum exp(-beta*(t - t_i)), N.
    stimulus_counts : numpy.ndarray
        Stimuli per sample (int).
    stimulus_times_s : numpy.ndarray
        Stimulus times as simulated (on the step grid), s.
    muscle, load : Muscle, Load
        Parameters (SI).
    meta : dict
        Provenance: ``dt_s``, ``integrator``, ``mujoco_version``,
        ``rig_version``, ``seed``, ``stimulus``, ``node_mass_m1_kg``,
        ``node_mass_m2_kg``, ``average_steps``, ``sample_interval_s``, ``name``.
    """

    time_s: np.ndarray
    g_N: np.ndarray
    f_N: np.ndarray
    x_m: np.ndarray
    x1_m: np.ndarray
    active_N: np.ndarray
    stimulus_counts: np.ndarray
    stimulus_times_s: np.ndarray
    muscle: Muscle
    load: Load
    meta: dict = field(default_factory=dict)

    @property
    def sample_interval_s(self) -> float:
        """Time between samples, s."""
        return float(self.meta["sample_interval_s"])

    @property
    def sample_rate_hz(self) -> float:
        """Samples per second, Hz."""
        return 1.0 / self.sample_interval_s

    @property
    def stimulus_rate_signal(self) -> np.ndarray:
        """Stimuli per second per sample (the input of a frequency response), 1/s."""
        return self.stimulus_counts / self.sample_interval_s

    def columns(self) -> dict:
        """The per-sample columns as a dict of arrays."""
        return {c: getattr(self, c) for c in COLUMNS}

    def full_meta(self) -> dict:
        """Provenance plus the parameters (SI) and the stimulus times."""
        out = dict(self.meta)
        out["muscle_si"] = self.muscle.to_si()
        out["load_si"] = {k: (None if v == float("inf") else v) for k, v in self.load.to_si().items()}
        out["stimulus_times_s"] = self.stimulus_times_s.tolist()
        return out

    def save(self, path: str | os.PathLike) -> Path:
        """Save as ``.npz`` or ``.csv`` (chosen by the suffix).

        Raises
        ------
        ParameterError
            For another suffix.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".npz", ".csv"):
            raise ParameterError(f"recording file = {str(path)!r}: unknown format "
                                 f"{path.suffix!r}; allowed: .npz, .csv")
        meta = json.dumps(self.full_meta())
        if suffix == ".npz":
            buf = io.BytesIO()
            np.savez_compressed(buf, meta=np.array(meta), **self.columns())
            data = buf.getvalue()
        else:
            buf = io.StringIO()
            buf.write("# meta: " + meta + "\n")
            table = np.column_stack([self.columns()[c] for c in COLUMNS])
            np.savetxt(buf, table, delimiter=",", header=",".join(COLUMNS), comments="",
                       fmt=["%.17g"] * (len(COLUMNS) - 1) + ["%d"])
            data = buf.getvalue().encode()
        atomic_write(path, data)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Recording":
        """Load a recording saved by :meth:`save`."""
        path = Path(path)
        if not path.exists():
            raise ParameterError(f"recording file = {str(path)!r} does not exist")
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                cols = {c: z[c] for c in COLUMNS}
        elif path.suffix.lower() == ".csv":
            with open(path) as fh:
                first = fh.readline()
                if not first.startswith("# meta: "):
                    raise ParameterError(f"recording file = {str(path)!r} is not a rig CSV "
                                         "(no '# meta:' line)")
                meta = json.loads(first[len("# meta: "):])
                table = np.loadtxt(fh, delimiter=",", skiprows=1, ndmin=2)
            cols = {c: table[:, i] for i, c in enumerate(COLUMNS)}
            cols["stimulus_counts"] = cols["stimulus_counts"].astype(np.int64)
        else:
            raise ParameterError(f"recording file = {str(path)!r}: unknown format "
                                 f"{path.suffix!r}; allowed: .npz, .csv")
        muscle = Muscle(**meta.pop("muscle_si"))
        load = Load(**{k: (float("inf") if v is None else v) for k, v in meta.pop("load_si").items()})
        stim = np.asarray(meta.pop("stimulus_times_s"), dtype=float)
        return cls(stimulus_times_s=stim, muscle=muscle, load=load, meta=meta, **cols)


def atomic_write(path: Path, data: bytes) -> None:
    """Write bytes to ``path`` through a temporary file in the same folder."""
    path = Path(path)
    if not path.parent.exists():
        raise ParameterError(f"output file = {str(path)!r}: folder {str(path.parent)!r} "
                             "does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".", suffix=".tmp")
    except OSError as exc:
        raise ParameterError(f"output file = {str(path)!r} cannot be written: "
                             f"{exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise

"""The Recording: what one simulated experiment logged, with its provenance.

Signals are time-aligned with the stimuli (see :mod:`rig.model.stimulus`): sample k
is the state at t_k = k * sample_interval_s, before the motion of that step.
With ``average_steps`` > 1 each sample is the mean over the steps
[k*B, (k+1)*B) and ``stimulus_counts`` the number of stimuli in those steps.

Files: ``.npz`` (arrays plus a JSON ``meta`` entry) and ``.csv`` (a
``# meta: {json}`` first line, then one row per sample), both written to a
temporary file and renamed, so a failed write leaves no partial file
(:mod:`rig.io.recording_files`, which also holds :func:`atomic_write`);
``.nwb`` through the NWB codec, :mod:`rig.io.nwb`; ``.ddf``, the lab's DMC
trial file, through :mod:`rig.io.recording_ddf`. Every file read is held to
the checks of :func:`validated` (one time rule: rig.io.checks.first_off_grid).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rig.errors import ParameterError
from rig.io import nwb, recording_ddf
from rig.io import recording_files as files
from rig.io.checks import TIME_UNIFORMITY, first_off_grid, input_error
from rig.io.recording_files import atomic_write
from rig.model.params import Load, Muscle

#: Per-sample columns, in file order, with their units in the name.
COLUMNS = ("time_s", "g_N", "f_N", "x_m", "x1_m", "active_N", "stimulus_counts")
#: The unit of each column (the NWB series' ``unit``).
COLUMN_UNITS = {"time_s": "s", "g_N": "N", "f_N": "N", "x_m": "m", "x1_m": "m",
                "active_N": "N", "stimulus_counts": "stimuli"}
#: Version of the file layout. Files written before it existed (no
#: ``format_version`` in their meta) have the same layout and load as version 1.
RECORDING_FORMAT_VERSION = 1
#: Formats :meth:`Recording.save` writes (by suffix or ``format=``).
FORMATS = ("npz", "csv", "nwb", "ddf")
#: Meta keys every rig recording carries.
REQUIRED_META = ("dt_s", "sample_interval_s", "average_steps", "muscle_si", "load_si",
                 "stimulus_times_s")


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

    def __repr__(self) -> str:
        m, n = self.meta, self.time_s.size
        dt = m.get("sample_interval_s")
        span = f"{n} samples" + ("" if dt is None else f" every {dt:g} s ({n * dt:g} s)")
        g = (f", g {np.min(self.g_N) + 0.0:.4g}..{np.max(self.g_N) + 0.0:.4g} N"  # + 0: no -0
             if self.g_N.size else "")
        return (f"<Recording {m.get('name', '')!r}: {span}, {self.stimulus_times_s.size} "
                f"stimuli{g}; engine {m.get('engine', 'mujoco')}, dt {m.get('dt_s')} s\n "
                f"{self.muscle!r}\n {self.load!r}>")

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

    def with_noise(self, fraction: float, *, seed: int | None = None,
                   noise_seed: int | None = None) -> "Recording":
        """This recording with measurement noise on its force, as ``rig response --noise``.

        White Gaussian noise of standard deviation ``fraction`` times that of
        the noise-free force over the train; its stream comes from ``seed``
        (default: the train's own seed, ``meta["seed"]``) and the load, or
        from ``noise_seed`` (:func:`rig.io.noise.add_noise`, the command's
        own function).

        Parameters
        ----------
        fraction : float
            0.05 for ``--noise 5%``; in [0, 1].
        seed : int, optional
            The seed the noise stream is derived from with the load.
        noise_seed : int, optional
            ``--noise-seed``: the stream's own seed, whatever the load.

        Examples
        --------
        >>> import rig
        >>> rec = rig.simulate(rig.Condition(rig.preset("plantaris"), rig.Load(ke=647.2),
        ...                    rig.poisson_train(20.0, 2.0, seed=3), average_steps=50),
        ...                    engine="lti")
        >>> noisy = rec.with_noise(0.05)          # rig response --seed 3 --noise 5%
        >>> noisy.meta["noise_fraction"], noisy.g_N.shape == rec.g_N.shape
        (0.05, True)
        """
        from rig.io.noise import add_noise
        if seed is None:
            seed = self.meta.get("seed")
        if seed is None:
            if noise_seed is None:
                raise ParameterError("seed=None: the recording has no train seed (meta 'seed') "
                                     "to derive the noise stream from; allowed: seed= or "
                                     "noise_seed=, an integer >= 0", arguments=("seed",))
            seed = 0
        return add_noise(self, fraction, seed, noise_seed=noise_seed)

    def full_meta(self) -> dict:
        """Provenance plus the parameters (SI) and the stimulus times."""
        out = dict(self.meta)
        out["muscle_si"] = self.muscle.to_si()
        out["load_si"] = self.load.to_dict("si")
        out["stimulus_times_s"] = self.stimulus_times_s.tolist()
        return out

    def save(self, path: str | os.PathLike, format: str | None = None) -> Path:
        """Save as ``.npz``, ``.csv``, ``.nwb`` or ``.ddf`` (by ``format``, else by the suffix).

        ``.ddf`` is the lab's DMC trial file (:mod:`rig.io.recording_ddf`: the
        columns within the format's printed precision, the meta exact).

        Raises
        ------
        ParameterError
            For another suffix, or a recording the ``.ddf`` writer refuses.
        """
        path = Path(path)
        suffix = "." + format if format else path.suffix.lower()
        if suffix[1:] not in FORMATS:
            raise ParameterError(f"recording file = {str(path)!r}: unknown format "
                                 f"{suffix!r}; allowed: {', '.join('.' + f for f in FORMATS)}")
        if suffix == ".nwb":
            return nwb.write_nwb(path, meta=self.full_meta(), columns=self.columns(),
                                 column_units=COLUMN_UNITS, force="g_N",
                                 interval_s=self.sample_interval_s,
                                 stimulus_times_s=self.stimulus_times_s)
        meta_d = self.full_meta()
        meta_d.setdefault("format_version", RECORDING_FORMAT_VERSION)
        if suffix == ".ddf":
            return recording_ddf.write_recording_ddf(path, meta=meta_d, columns=self.columns())
        meta = json.dumps(meta_d)
        codec = files.npz_bytes if suffix == ".npz" else files.csv_bytes
        atomic_write(path, codec(meta, self.columns()))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Recording":
        """Load a recording saved by :meth:`save`, validating everything it reads.

        Raises
        ------
        ParameterError
            Naming the file and what is wrong: not a file, unknown suffix,
            not a rig file (a lab's ``.ddf`` included: :func:`rig.io.ddf.read_ddf`
            reads those), a missing key or column, arrays of different
            lengths, NaN or infinite samples, non-uniform time, bad meta or
            parameters, or a newer format version.
        """
        path = Path(path)
        name = f"recording file {str(path)!r}"
        if not path.exists():
            raise ParameterError(f"{name} does not exist")
        if not path.is_file():
            raise ParameterError(f"{name} is not a file")
        suffix = path.suffix.lower()
        if suffix == ".npz":
            meta, cols = files.read_npz(path, name, COLUMNS)
        elif suffix == ".csv":
            meta, cols = files.read_csv(path, name, COLUMNS)
        elif suffix == ".nwb":
            meta, cols = nwb.read_rig_nwb(path, COLUMNS, name=name)
        elif suffix == ".ddf":
            meta, cols = recording_ddf.read_recording_ddf(path, name)
        else:
            raise ParameterError(f"{name}: unknown format {path.suffix!r}; allowed: "
                                 f"{', '.join('.' + f for f in FORMATS)}")
        return validated(cls, name, meta, cols)


def validated(cls, name: str, meta: dict, cols: dict) -> "Recording":
    """A recording from a file's meta and columns, after every check :meth:`Recording.load` names.

    Parameters
    ----------
    cls : type
        :class:`Recording` (or a subclass).
    name : str
        The file as messages name it (``recording file 'r.npz'``).
    meta : dict
        The file's meta (``muscle_si``, ``load_si`` and ``stimulus_times_s``
        are taken out of it).
    cols : dict of numpy.ndarray
        The columns of :data:`COLUMNS`.

    Returns
    -------
    Recording

    Raises
    ------
    ParameterError
        Naming the file and what is wrong.
    """
    version = meta.get("format_version", RECORDING_FORMAT_VERSION)
    if not isinstance(version, int) or version > RECORDING_FORMAT_VERSION or version < 1:
        raise input_error(name, f"has format_version {version!r}; this rig reads 1 to "
                                f"{RECORDING_FORMAT_VERSION}")
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise input_error(name, f"its meta lacks {', '.join(missing)}")
    n = None
    for c in COLUMNS:
        a = cols[c]
        if a.ndim != 1 or not np.issubdtype(a.dtype, np.number):
            raise input_error(name, f"column {c} is not a 1-D numeric array")
        if np.iscomplexobj(a):
            raise input_error(name, f"column {c} holds complex values ({a.dtype}); a "
                                    "recording's columns are real numbers")
        if n is None:
            n = a.size
        elif a.size != n:
            raise input_error(name, f"column {c} has {a.size} samples; time_s has {n}")
        if not np.all(np.isfinite(a)):
            k = int(np.argmax(~np.isfinite(a)))
            raise input_error(name, f"column {c} has a NaN or infinite sample (row {k})")
    if n == 0:
        raise input_error(name, "has no samples")
    counts = cols["stimulus_counts"]
    if np.any(counts < 0) or np.any(counts != np.round(counts)):
        raise input_error(name, "stimulus_counts must be integers >= 0")
    cols["stimulus_counts"] = counts.astype(np.int64)
    try:
        interval = float(meta["sample_interval_s"])
        dt = float(meta["dt_s"])
        avg = int(meta["average_steps"])
    except (TypeError, ValueError):
        raise input_error(name, "sample_interval_s, dt_s and average_steps must be "
                                "numbers") from None
    if not (interval > 0 and np.isfinite(interval) and dt > 0 and avg >= 1
            and abs(avg * dt - interval) <= 1e-9 * interval):
        raise input_error(name, f"sample_interval_s = {interval!r} s must equal average_steps "
                                f"* dt_s ({avg!r} * {dt!r} s) and be > 0")
    t = cols["time_s"]
    k = first_off_grid(t, 0.0, interval)
    if k is not None:
        raise input_error(name, f"time_s is not uniform at row {k} ({float(t[k])!r} s; "
                                f"expected {k * interval!r} s for {interval!r} s steps from "
                                f"0, within {TIME_UNIFORMITY:g} of a step)")
    try:
        muscle = Muscle(**meta.pop("muscle_si"))
        load = Load.from_dict(meta.pop("load_si"))
    except (TypeError, AttributeError) as exc:
        raise input_error(name, f"its meta has bad muscle_si/load_si ({exc})") from None
    except ParameterError as exc:
        raise input_error(name, f"its meta has a bad parameter ({exc})") from None
    stim = np.asarray(meta.pop("stimulus_times_s"), dtype=float)
    if stim.ndim != 1 or not np.all(np.isfinite(stim)):
        raise input_error(name, "stimulus_times_s must be a list of finite times in s")
    if int(counts.sum()) != stim.size:
        raise input_error(name, f"stimulus_counts sum to {int(counts.sum())} but "
                                f"stimulus_times_s lists {stim.size} stimuli")
    _check_stimuli_on_samples(name, stim, cols["stimulus_counts"], dt, avg)
    return cls(stimulus_times_s=stim, muscle=muscle, load=load, meta=meta, **cols)


def _check_stimuli_on_samples(name: str, stim: np.ndarray, counts: np.ndarray, dt: float,
                              avg: int) -> None:
    """The stimulus times lie on the step grid and fall in the samples that count them.

    A rig recording's stimuli are simulated on steps of ``dt`` (the nearest
    step, rig.model.stimulus) and sample k counts those in steps
    ``[k*avg, (k+1)*avg)``: times shifted against the counts (an edited
    file, another clock) are refused rather than fitted.
    """
    if stim.size == 0:
        return
    steps = np.floor(stim / dt + 0.5)
    off = np.abs(steps * dt - stim) > TIME_UNIFORMITY * dt + 1e-12 * np.abs(stim)
    if off.any():
        i = int(np.argmax(off))
        raise input_error(name, f"stimulus_times_s[{i}] = {float(stim[i])!r} s is not on the "
                                f"simulation's step grid (dt_s = {dt!r} s)")
    sample = steps.astype(np.int64) // avg
    outside = (sample < 0) | (sample >= counts.size)
    if outside.any():
        i = int(np.argmax(outside))
        raise input_error(name, f"stimulus_times_s[{i}] = {float(stim[i])!r} s lies outside the "
                                f"record (0 to {counts.size * avg * dt!r} s): the times are "
                                "shifted against the samples")
    placed = np.bincount(sample, minlength=counts.size)
    if np.any(placed != counts):
        k = int(np.argmax(placed != counts))
        raise input_error(name, f"stimulus_times_s disagree with stimulus_counts at row {k} "
                                f"({int(placed[k])} stimuli in its time, {int(counts[k])} "
                                "counted): the times are shifted against the samples")

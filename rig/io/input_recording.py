"""The InputRecording: one recording to identify from, in SI, whatever it was read from.

Made by the readers of :mod:`rig.io.inputs` (rig files, a lab's CSV, NWB,
manifests, Aurora ``.ddf`` trials), by :meth:`InputRecording.from_arrays` (a
notebook's arrays, checked as a file is) and by :func:`from_rig_recording` (a
simulation, the lever's protocols included); :func:`periodic_design` checks a
periodic experiment's layout (period, periods, realisation) for any of them.
Units: SI (N, s, Hz, m).

A recording made on the lever in length mode carries its imposed length,
``length_m`` (lengthening positive): the length channel is itself the "length
imposed" flag (:attr:`InputRecording.is_lever`), and such a recording's
``load`` is ``Load.isometric()``, the lever being a clamp whose position is
programmed (x held at 0 is the isometric rig; rig.theory.lever). Its stimuli may
be none (a passive length perturbation); :func:`checked_length` checks the
channel.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from rig.errors import ParameterError, check_range
from rig.io.checks import (
    TIME_UNIFORMITY,
    check_interval,
    checked_samples,
    input_error,
    usable_load,
)
from rig.io.input_checks import block_averaging, checked_length, periodic_design
from rig.io.recording import Recording
from rig.model.params import Load, Muscle
from rig.theory.sampled import StimulusLayout

__all__ = ["ARBITRARY_SUB", "InputRecording", "block_averaging", "checked_length",
           "from_rig_recording", "periodic_design"]

#: The order of :meth:`InputRecording.from_arrays`'s arguments, told where one is misplaced.
ORDER = "the arguments are from_arrays(force_N, fs_hz, stimulus_times_s, load)"
#: Sub-grid for stimulus times that fall between samples (NWB event times): an
#: event is placed to within interval/(2*ARBITRARY_SUB) (+-8 us at 1 kHz).
ARBITRARY_SUB = 64


@dataclass(frozen=True, eq=False, init=False)
class InputRecording:
    """One recording to identify from, in SI units.

    Attributes
    ----------
    file : str
        Where it came from (for messages and the output).
    g_N : numpy.ndarray
        Transducer force g per sample (Eq. 6), N (sign as recorded): the name
        :class:`rig.Recording` gives it.
    sample_interval_s : float
        Sample interval, s (:attr:`rig.Recording.sample_interval_s`).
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
    warnings : tuple of str
        What the reader noticed but accepted (stimuli counted on a coarse
        clock); ``rig identify`` prints them and adds them to its
        ``diagnostics.messages``.
    period_s, periods : float or None, int or None
        The periodic design (rig.model.periodic): one leading transient
        period of ``period_s`` s, then ``periods`` periods of the same train
        (a rig recording's own from its meta ``periodic``, which also says
        where each of its realisations is); None: not periodic.
    realisation : int or None
        Which realisation a lab's file is (1, 2, ...; one per file).
    experiment : str or None
        The experiment a lab's file belongs to (default: files with the same
        load and ``period_s`` form one; rig.identify.adequacy.linearity).
    length_m : numpy.ndarray or None
        The whole-muscle length change imposed by a lever in length mode, m,
        one value per sample (lengthening positive), from the muscle's rest
        before the first sample (a lab's file: its first sample's length is
        subtracted, and kept as ``meta["length_origin_m"]``). Given, the
        recording is a lever recording (:attr:`is_lever`): ``load`` is then
        ``Load.isometric()``, and the stimuli may be none. None: a load's
        recording (the force answers the stimuli alone).
    force_N, interval_s
        The old names of ``g_N`` and ``sample_interval_s``, kept for one
        release (0.2.x): read as properties, and taken as keywords by the
        constructor (given, they win over the new names, so that
        ``dataclasses.replace(rec, force_N=...)`` still replaces the force).
    """

    file: str
    g_N: np.ndarray
    sample_interval_s: float
    stimulus_times_s: np.ndarray
    load: Load
    average_steps: int = 1
    step_s: float | None = None
    source: str = "lab-csv"
    truth: Muscle | None = None
    meta: dict = field(default_factory=dict)
    warnings: tuple = ()
    period_s: float | None = None
    periods: int | None = None
    realisation: int | None = None
    experiment: str | None = None
    length_m: np.ndarray | None = None

    def __init__(self, file: str, g_N=None, sample_interval_s: float | None = None,
                 stimulus_times_s=None, load: Load | None = None, average_steps: int = 1,
                 step_s: float | None = None, source: str = "lab-csv",
                 truth: Muscle | None = None, meta: dict | None = None, warnings: tuple = (),
                 period_s: float | None = None, periods: int | None = None,
                 realisation: int | None = None, experiment: str | None = None,
                 length_m=None, *, force_N=None, interval_s: float | None = None) -> None:
        g_N = g_N if force_N is None else force_N                  # the old names win
        sample_interval_s = sample_interval_s if interval_s is None else interval_s
        for name, value in (("g_N", g_N), ("sample_interval_s", sample_interval_s),
                            ("stimulus_times_s", stimulus_times_s), ("load", load)):
            if value is None:
                raise TypeError(f"InputRecording() needs {name}")
        values = {"file": file, "g_N": g_N, "sample_interval_s": sample_interval_s,
                  "stimulus_times_s": stimulus_times_s, "load": load,
                  "average_steps": average_steps, "step_s": step_s, "source": source,
                  "truth": truth, "meta": {} if meta is None else meta, "warnings": warnings,
                  "period_s": period_s, "periods": periods, "realisation": realisation,
                  "experiment": experiment, "length_m": length_m}
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @property
    def is_lever(self) -> bool:
        """True for a lever recording in length mode (a length channel, ``length_m``)."""
        return self.length_m is not None

    @property
    def force_N(self) -> np.ndarray:
        """The old name of :attr:`g_N` (transducer force, N), kept for one release."""
        return self.g_N

    @property
    def interval_s(self) -> float:
        """The old name of :attr:`sample_interval_s` (s), kept for one release."""
        return self.sample_interval_s

    def __repr__(self) -> str:
        n, dt = np.size(self.g_N), self.sample_interval_s
        design = ("" if self.period_s is None else
                  f", periodic T {self.period_s:g} s x {self.periods}"
                  + ("" if self.realisation is None else f" (realisation {self.realisation})"))
        warned = f", {len(self.warnings)} warning(s)" if self.warnings else ""
        where = (f"lever (length imposed, {np.ptp(self.length_m) * 1e3:.4g} mm peak to peak)"
                 if self.is_lever else repr(self.load))
        return (f"<InputRecording {self.file!r} ({self.source}): {n} samples every {dt:g} s "
                f"({n * dt:g} s), {np.size(self.stimulus_times_s)} stimuli, average_steps "
                f"{self.average_steps}{design}{warned}\n {where}>")

    @classmethod
    def from_arrays(cls, force_N, fs_hz: float, stimulus_times_s, load: Load, *,
                    name: str = "arrays", meta: dict | None = None,
                    period_s: float | None = None, periods: int | None = None,
                    realisation: int | None = None,
                    experiment: str | None = None,
                    average_steps: int = 1, length_m=None) -> "InputRecording":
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
        period_s, periods, realisation, experiment : optional
            The periodic design, as a manifest gives it (see the class's
            attributes; :func:`periodic_design` checks them).
        average_steps : int
            Each sample is the mean of this many equally spaced sub-samples
            (an acquisition that block-averages, or a rig recording's
            ``average_steps``; >= 1, 1: point samples). As for a rig
            recording (:func:`from_rig_recording`), a sample then stands for
            its block's centre, ``(average_steps - 1) * step_s / 2`` after the
            block's first sub-sample, with ``step_s = 1 / (fs_hz *
            average_steps)``, and the model takes the boxcar's gain: without
            it a block mean of 1 ms read as a point sample shifts the fitted
            delay by about -0.5 ms.
        length_m : array_like, optional
            The whole-muscle length change a lever imposed, m per sample
            (lengthening positive, from the muscle's rest before the first
            sample; :func:`checked_length`): a lever recording, whose ``load``
            must be ``Load.isometric()`` (the lever is a programmed clamp) and
            whose stimuli may be none (``[]``: a passive perturbation).

        Returns
        -------
        InputRecording
            ``source = "arrays"``; ``step_s`` None for point samples.

        Raises
        ------
        ParameterError
            One line, ``{name}: ...``, naming the argument, its value and
            what is allowed: the checks of a lab CSV or NWB file, and an
            argument of the wrong type (a swapped ``fs_hz`` or ``load`` says
            the arguments' order; ``name`` a string, ``meta`` a dict).

        Examples
        --------
        >>> import math
        >>> import numpy as np
        >>> from rig import Load
        >>> force = np.zeros(4000)                    # 4 s at 1 kHz, N
        >>> rec = InputRecording.from_arrays(force, 1000.0, [0.5, 1.0, 1.0], Load(ke=math.inf))
        >>> rec.n_samples, rec.sample_interval_s, rec.duration_s, rec.stimulus_times_s.size
        (4000, 0.001, 4.0, 3)
        >>> InputRecording.from_arrays(force[:10], 1000.0, [0.5], Load(ke=math.inf))
        Traceback (most recent call last):
        ...
        rig.errors.ParameterError: arrays: force_N has 10 samples; at least 64 are needed
        """
        if not isinstance(name, str):
            raise ParameterError(f"name = {name!r} must be a string (the recording in "
                                 "messages and the output)", arguments=("name",))
        where = name
        if meta is not None and not isinstance(meta, Mapping):
            raise input_error(where, f"meta = {meta!r:.60} is of type {type(meta).__name__}; "
                                     "allowed: None or a dict", arguments=("meta",))
        if np.ndim(fs_hz) != 0 or isinstance(fs_hz, Load):
            raise input_error(where, f"fs_hz is of type {type(fs_hz).__name__}, not one number; "
                                     f"allowed: a rate > 0 Hz ({ORDER})", arguments=("fs_hz",))
        try:
            interval = 1.0 / check_range("fs_hz", fs_hz, "Hz", low=0.0)
        except ParameterError as exc:
            raise input_error(where, str(exc)) from None
        if isinstance(fs_hz, bool) or interval == 0.0:
            raise input_error(where, f"fs_hz = {fs_hz!r} Hz is out of range; allowed: > 0 and "
                                     "finite Hz")
        check_interval(where, interval, f"fs_hz = {fs_hz!r} Hz")
        averaging = block_averaging(where, average_steps, float(interval))
        if not isinstance(load, Load):
            raise input_error(where, f"load = {load!r:.60} must be a rig.Load (e.g. "
                                     "rig.Load.from_paper_units(ke=66), or rig.Load.isometric"
                                     f"()) ({ORDER})", arguments=("load",))
        for label, value in (("force_N", force_N), ("stimulus_times_s", stimulus_times_s)):
            if isinstance(value, Load):
                raise input_error(where, f"{label} is a rig.Load; allowed: an array ({ORDER})",
                                  arguments=(label,))
        if length_m is not None and np.size(stimulus_times_s) == 0:     # a passive lever
            force, _ = checked_samples(where, force_N, [0.0], force_label="force_N",
                                       stimuli_label="stimulus_times_s", at="index", base=0)
            times = np.zeros(0)
        else:
            force, times = checked_samples(where, force_N, stimulus_times_s,
                                           force_label="force_N",
                                           stimuli_label="stimulus_times_s", at="index",
                                           base=0)
        length = None
        if length_m is not None:
            length = checked_length(where, length_m, force.size, "length_m", at="index",
                                    base=0)
            if not load.is_isometric:
                raise input_error(where, f"length_m is given with load = {load!r}: a length "
                                         "imposed by the lever and a spring or mass load "
                                         "contradict; allowed with length_m: "
                                         "rig.Load.isometric() (the lever in length mode)",
                                  arguments=("load", "length_m"))
        design = periodic_design(where, float(interval), force.size, period_s=period_s,
                                 periods=periods, realisation=realisation,
                                 experiment=experiment)
        return cls(file=where, g_N=force, sample_interval_s=float(interval),
                   stimulus_times_s=times,
                   load=load if length is not None else usable_load(where, load),
                   source="arrays", meta=dict(meta or {}), length_m=length, **averaging,
                   **design)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.g_N.size)

    @property
    def duration_s(self) -> float:
        """Record length, s (samples times the interval)."""
        return self.n_samples * self.sample_interval_s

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
            x = t / self.sample_interval_s
            if np.all(np.abs(x - np.round(x)) <= TIME_UNIFORMITY):   # on the samples
                sub, step = 1, self.sample_interval_s
            else:
                sub, step = ARBITRARY_SUB, self.sample_interval_s / ARBITRARY_SUB
            offset = 0.0
        pos = np.round(t / step).astype(np.int64)
        err = float(np.max(np.abs(pos * step - t))) if t.size else 0.0
        return StimulusLayout(self.n_samples - skip, self.sample_interval_s, sub,
                              pos - skip * sub, offset, block_steps=block), err


def from_rig_recording(rec: Recording, name: str, load: Load | None = None) -> InputRecording:
    """What ``rig identify`` makes of a rig Recording (a simulation, or its file).

    The transducer force ``g_N``, its stimuli, the block averaging of its
    samples (``average_steps``, ``dt_s``) and the periodic layout of its meta
    (``period_s``, ``periods``); the muscle is kept as ``truth`` and never read
    by a fit. ``load``: the load to use (default the recording's own; a file's
    is resolved against a manifest first). The one conversion behind both
    :func:`load_inputs` (rig files) and :func:`rig.identify.api.as_input`
    (objects). A lever recording in length mode (meta ``lever``, ``mode
    "length"``: ``rig protocol impedance/workloop``) keeps its imposed length
    ``x_m`` as ``length_m``; another lever mode (a release to force mode) is
    refused.
    """
    meta = dict(rec.meta)
    lay = meta.get("periodic") if isinstance(meta.get("periodic"), dict) else {}
    lever = meta.get("lever")
    length = None
    if isinstance(lever, dict):
        if lever.get("mode") != "length":
            raise input_error(name, f"is a lever recording in mode {lever.get('mode')!r}; "
                                    "identify takes the lever in length mode only (the "
                                    "length imposed all through)")
        length = checked_length(name, rec.x_m, np.size(rec.g_N), "x_m")
    return InputRecording(file=name, g_N=np.asarray(rec.g_N, dtype=float),
                          sample_interval_s=float(rec.sample_interval_s),
                          stimulus_times_s=np.asarray(rec.stimulus_times_s, dtype=float),
                          load=rec.load if load is None else load,
                          average_steps=int(meta.get("average_steps", 1)),
                          step_s=float(meta.get("dt_s", rec.sample_interval_s)), source="rig",
                          truth=rec.muscle, meta=meta, period_s=lay.get("period_s"),
                          periods=lay.get("periods"), length_m=length)

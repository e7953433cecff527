"""A lab's ``.ddf`` protocol replayed on the virtual muscle (issue 23).

:func:`replay` reads a DMC trial (:func:`rig.io.ddf.read_ddf`), lays its
protocol array on the lever's steps (:mod:`rig.protocols.replay_program`: the
sines as the commanded length, the pulses as impulses on their own samples,
the rest held at L0), runs it on the lever's length mode
(:mod:`rig.protocols.lever_run`, the muscle's variants included) and keeps
the model's length, force and stimulus on the file's own samples k / fs.

The result holds the lab's trace (the file) beside the model's, writes the
model's run as a ``.ddf`` with the same protocol array (:meth:`ReplayResult.to_ddf`)
and draws both (:meth:`ReplayResult.plot`). The model starts at rest at L0
with no force (Eq. 1 from x1 = 0); the lab's muscle has its own resting force
and length reading, which the figure and ``to_dict()`` subtract (the mean over
the samples before the first programmed event) and say so.

Examples
--------
>>> import rig
>>> from rig.io.ddf import read_ddf                          # doctest: +SKIP
>>> res = replay("trial.ddf", rig.preset("plantaris"))       # doctest: +SKIP
>>> res.to_ddf("replay.ddf")                                 # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rig.errors import ParameterError
from rig.io.ddf import DdfFile, read_ddf
from rig.io.ddf_format import OtherAction, SineWave
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Muscle
from rig.protocols.ddf_program import sine_command, stimulus_channel
from rig.protocols.lab_units import mm, mN
from rig.protocols.lever_run import check_variants, run_lever
from rig.protocols.lever_servo import check_bandwidth
from rig.protocols.replay_program import ReplayProgram, replay_program
from rig.theory.closed_form import alpha_isometric
from rig.version import __version__

__all__ = ["ReplayResult", "replay", "rising_edges"]

#: The muscle's SI units, for the written file's comments.
_SI_UNITS = {"ki": "N/m", "kp": "N/m", "B": "N*s/m", "C": "N", "beta": "1/s"}


def rising_edges(stim) -> np.ndarray:
    """The samples where a 0/1 stimulus column rises (a 1 on sample 0 counts)."""
    s = np.asarray(stim).astype(bool)
    return np.flatnonzero(s & ~np.concatenate(([False], s[:-1])))


def _action_dict(a) -> dict:
    d = {k: v for k, v in asdict(a).items() if k != "line"}
    if isinstance(a, SineWave):
        d["amplitude_mm"] = mm(d.pop("amplitude"))
    if "width_s" in d:
        d["width_ms"] = 1e3 * d.pop("width_s")
    name = a.name if isinstance(a, OtherAction) else type(a).__name__
    return {"line": a.line, "action": name, **d}


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """The lab's trial and the virtual muscle's run of its program, on the file's samples.

    Attributes
    ----------
    file : DdfFile
        The lab's trial (its trace: ``file.length_m``, ``file.force_N``, ``file.stimulus``).
    program : ReplayProgram
        The program as run (events in samples, dt, the length per step).
    time_s : numpy.ndarray
        k / fs, s: the file's samples.
    length_m : numpy.ndarray
        The model's length change from L0 at each sample, m (lengthening +).
    force_N : numpy.ndarray
        The model's tension at the lever (Eq. 20's F = ki x2), N.
    stimulus_counts : numpy.ndarray of int
        The model's impulses on each sample.
    muscle : Muscle
    nonlinearity : Nonlinearity
    integrator : str
        MuJoCo integrator.
    lever_bandwidth_hz : float or None
        The lever's servo bandwidth, Hz (None: the ideal lever, ``length_m`` the
        command itself; else the length the muscle saw, behind the command).
    """

    file: DdfFile
    program: ReplayProgram
    time_s: np.ndarray
    length_m: np.ndarray
    force_N: np.ndarray
    stimulus_counts: np.ndarray
    muscle: Muscle
    nonlinearity: Nonlinearity
    integrator: str
    lever_bandwidth_hz: float | None = None

    @property
    def dt(self) -> float:
        """The lever's timestep, s."""
        return self.program.dt

    @property
    def stimulus(self) -> np.ndarray:
        """The replay's ``Stim`` column (0/1 per sample, the program's pulse widths)."""
        return stimulus_channel(self.program.events, self.file.n_samples)

    @property
    def commanded_length_m(self) -> np.ndarray:
        """The program's length command per sample (the AO0 channel), m."""
        return sine_command(self.program.events, self.file.n_samples,
                            self.program.sample_frequency_hz)

    @property
    def rest_samples(self) -> int:
        """Samples before the file's first programmed event (pulse or sine start), >= 1."""
        ev = self.program.events
        first = [int(s) for s in ev.pulse_sample[:1]] + [int(s0) for _, s0, _ in ev.sines]
        return max(1, min(first, default=self.file.n_samples))

    @property
    def lab_resting_force_N(self) -> float:
        """The lab's mean force over :attr:`rest_samples`, N."""
        return float(np.mean(self.file.force_N[:self.rest_samples]))

    @property
    def lab_rest_length_m(self) -> float:
        """The lab's mean length reading over :attr:`rest_samples`, m (its L0 reading)."""
        return float(np.mean(self.file.length_m[:self.rest_samples]))

    @property
    def force_error_bound(self) -> float | None:
        """alpha_iso dt / 2 (Eq. 11): the lever's force error, of the peak (None: variants)."""
        if not self.nonlinearity.is_linear:
            return None
        return alpha_isometric(self.muscle) * self.dt / 2.0

    @property
    def stimulus_matches_file(self) -> bool:
        """Whether the model's impulses fall on the file's own Stim rising edges, one each."""
        model = np.repeat(np.arange(self.stimulus_counts.size), self.stimulus_counts)
        return bool(np.array_equal(model, rising_edges(self.file.stimulus)))

    def comments(self) -> str:
        """The test comments of :meth:`to_ddf`: what was replayed, on which muscle."""
        m = self.muscle.to_si()
        nl = self.nonlinearity
        return "\n".join([
            f"rig {__version__}: replay of {self.file.path.name}'s protocol array on the virtual "
            "muscle (Bawa, Mannard & Stein 1976; the rig's lever in length mode)",
            f"source: {self.file.path}",
            "muscle (SI): " + ", ".join(f"{k}={v:.6g} {_SI_UNITS.get(k, '')}".rstrip()
                                         for k, v in m.items() if isinstance(v, (int, float))),
            "variants: " + (", ".join(f"{k}={v}" for k, v in nl.to_si().items()
                                      if k in nl.active) if not nl.is_linear else "none (linear)"),
            f"dt={self.dt:.6g} s ({self.program.steps_per_sample} steps a sample), integrator "
            f"{self.integrator}; length: change from L0 (the model starts at rest at L0); force: "
            "the model's tension (no resting force)",
            *([] if self.lever_bandwidth_hz is None else [
                f"lever: a critically damped servo of bandwidth {self.lever_bandwidth_hz:g} Hz "
                "(-3 dB; a model): AI0 the length the muscle saw, AO0 the command"])])

    def to_ddf(self, path) -> Path:
        """Write the model's run as a ``.ddf`` with the file's own protocol array.

        Length (AI0) and force (AI1) are the model's, the Stim column and the
        TTL monitor the program's pulses, AO0 the commanded length; the
        calibration is the file's. Returns the path written.
        """
        from rig.io.ddf_write import write_ddf
        return write_ddf(path, sample_frequency_hz=self.program.sample_frequency_hz,
                         length_m=self.length_m, force_N=self.force_N, stimulus=self.stimulus,
                         commanded_length_m=self.commanded_length_m,
                         protocol=self.file.protocol, comments=self.comments(),
                         calibration=self.file.calibration)

    def to_dict(self) -> dict:
        """JSON-ready (mm, mN, s): the program, the muscle, the file, the peaks of both."""
        ev, prog = self.program.events, self.program
        rest = self.lab_resting_force_N
        return {
            "protocol": "replay",
            "source": str(self.file.path),
            "sample_frequency_hz": prog.sample_frequency_hz,
            "samples": self.file.n_samples,
            "dt_s": self.dt,
            "steps_per_sample": prog.steps_per_sample,
            "integrator": self.integrator,
            "program": [_action_dict(a) for a in self.file.protocol],
            "pulses": int(ev.pulse_sample.size),
            "pulse_samples": [int(s) for s in ev.pulse_sample],
            "sines": [{"line": a.line, "frequency_hz": a.frequency_hz,
                       "amplitude_mm": mm(a.amplitude), "cycles": a.cycles,
                       "start_sample": int(s0), "end_sample": int(s1)}
                      for a, s0, s1 in ev.sines],
            "stimulus_matches_file": self.stimulus_matches_file,
            "lab": {"peak_force_mN": mN(np.max(self.file.force_N)),
                    "resting_force_mN": mN(rest),
                    "peak_active_force_mN": mN(np.max(self.file.force_N) - rest),
                    "rest_samples": self.rest_samples},
            "model": {"peak_force_mN": mN(np.max(self.force_N)),
                      "force_error_bound_of_peak": self.force_error_bound},
            "muscle_si": self.muscle.to_si(),
            "nonlinearity": self.nonlinearity.to_dict(),
            **({} if self.lever_bandwidth_hz is None
               else {"lever_bandwidth_hz": self.lever_bandwidth_hz}),
        }

    def __repr__(self) -> str:
        return (f"<ReplayResult {self.file.path.name}: {self.file.n_samples} samples at "
                f"{self.program.sample_frequency_hz:g} Hz, {self.program.events.pulse_sample.size}"
                f" pulses, {len(self.program.events.sines)} sines; peak force lab "
                f"{mN(np.max(self.file.force_N)):.4g} mN (resting {mN(self.lab_resting_force_N):.4g}"
                f"), model {mN(np.max(self.force_N)):.4g} mN>")

    def plot(self, ax=None):
        """The lab's force and the model's on one panel, the lengths on a second.

        ``ax``: None (a new figure, two panels), one Axes (the forces) or two.
        """
        from rig.protocols.replay_drawing import draw_replay
        return draw_replay(self, ax)


def replay(source, muscle: Muscle, *, nonlinearity: Nonlinearity | None = None,
           dt: float | None = None, integrator: str = "implicitfast",
           lever_bandwidth_hz: float | None = None) -> ReplayResult:
    """Run a ``.ddf`` file's protocol on the virtual muscle, on the file's own samples.

    Parameters
    ----------
    source : str, os.PathLike or DdfFile
        The lab's trial.
    muscle : Muscle
        Parameters (SI).
    nonlinearity : Nonlinearity, optional
        The muscle's variants (friction refused: the lever has no pulley).
    dt : float, optional
        Timestep, s, dividing 1 / fs (default the largest 1 / (m fs) <= 2e-5 s).
    integrator : {"implicitfast", "implicit"}
        MuJoCo integrator of the lever.
    lever_bandwidth_hz : float, optional
        The lever's servo bandwidth f_c, Hz (0 < f_c <= 1/(10 dt);
        :mod:`rig.protocols.lever_servo`); default None, the ideal lever.

    Returns
    -------
    ReplayResult

    Raises
    ------
    ParameterError
        A file the reader refuses; an action the rig cannot run or a stimulus it
        cannot honour (naming the file and the line,
        :mod:`rig.protocols.replay_program`); a dt that does not divide 1 / fs;
        variants that would lose their sign. All before any work.
    DivergenceError
        The run diverged.
    """
    if not isinstance(muscle, Muscle):
        raise ParameterError(f"muscle = {muscle!r} is not a Muscle; allowed: rig.preset(...) or "
                             "rig.Muscle(...)", arguments=("muscle",))
    ddf = source if isinstance(source, DdfFile) else read_ddf(source)
    prog = replay_program(ddf, dt)
    bw = check_bandwidth(lever_bandwidth_hz, prog.dt)
    name = ddf.path.name
    nl = check_variants(muscle, nonlinearity, prog.x_m, prog.stimulus_times_s, prog.dt,
                        program=(("source",), f"the program of {name}"), lever_bandwidth_hz=bw)
    res = run_lever(muscle, prog.x_m, prog.stimulus_times_s, dt=prog.dt,
                    integrator=integrator, nonlinearity=nl, lever_bandwidth_hz=bw)
    m = prog.steps_per_sample
    counts = res.stimulus_counts[::m].astype(np.int64)
    if int(counts.sum()) != int(res.stimulus_counts.sum()):       # every pulse is on a sample
        raise ParameterError(f"{name}: a pulse fell between samples at dt = {prog.dt:g} s; "
                             "allowed: dt = 1/(m fs)", arguments=("dt",))
    return ReplayResult(file=ddf, program=prog,
                        time_s=np.arange(ddf.n_samples) / prog.sample_frequency_hz,
                        length_m=res.x_m[::m].copy(), force_N=res.force_N[::m].copy(),
                        stimulus_counts=counts, muscle=muscle,
                        nonlinearity=LINEAR if nl is None else nl, integrator=res.integrator,
                        lever_bandwidth_hz=bw)


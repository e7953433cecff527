"""The work loop (Josephson 1985): a sinusoidal length change with a phased train per cycle.

The lever imposes x = A sin(2 pi f (t - t0)) from t0 on (A > 0: lengthening
first, the lab's "sine wave length out"; x = 0 and the muscle at rest
before), and the same train of ``pulses`` at ``stim_rate_hz`` starts at an
offset from each cycle's start (:mod:`rig.protocols.trains`). It runs on the
lever's length mode (:mod:`rig.engines.lever`, MuJoCo rollout).

Definitions
-----------
* Cycle n (numbered from 1) spans [t0 + (n - 1)/f, t0 + n/f]: it starts where x
  rises through 0.
* Work of a cycle: W = -closed integral of F dx over it, J, positive when the
  muscle does work on the lever (F the muscle's tension, x lengthening
  positive: the muscle works while it shortens under tension). Trapezoids
  on the logged samples with the cycle's ends interpolated
  (:func:`rig.theory.lever.trace_cycle_works`).
* Net power of a cycle: W*f, W. Instantaneous power: -F dx/dt, W, with dx/dt the
  program's own derivative A w cos(w (t - t0)).
* Reference (the linear muscle): the exact force of Eq. (1) with x imposed
  for this sine and the commanded (not step-rounded) stimulus times
  (:func:`rig.theory.lever.force_sine`) on the same samples, integrated the
  same way; ``max_rel_difference`` = max over cycles |W - W_ref| / max over
  cycles |W_ref|. The lever's force error is below alpha_iso*dt/2 of the peak
  force (docs/lever.md), so |W - W_ref| <= 4 A alpha_iso dt/2 max|F| (x travels
  4A per cycle).

Examples
--------
>>> import rig
>>> res = workloop(rig.preset("plantaris"), cycle_frequency_hz=28.0, amplitude_m=5e-4,
...                cycles=2, phase_pct=10.0, stim_rate_hz=300.0, pulses=3)
>>> [c["cycle"] for c in res.to_dict()["cycles"]]
[1, 2]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from rig.errors import ParameterError, check_range
from rig.io.recording import RECORDING_FORMAT_VERSION, Recording
from rig.model.builder import DEFAULT_DT, check_dt
from rig.model.lever import LEVER_RANGE_M
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Load, Muscle
from rig.protocols.lab_units import mm, mN
from rig.protocols.lever_run import check_variants, run_lever
from rig.protocols.lever_servo import check_bandwidth
from rig.protocols.trains import cycle_offsets, cycle_train
from rig.theory.lever import force_imposed, force_sine, trace_cycle_works
from rig.version import __version__

__all__ = ["WorkLoopResult", "workloop"]


@dataclass(frozen=True, eq=False)
class WorkLoopResult:
    """A work loop's run and its work per cycle (SI; the JSON in mm and mN).

    Attributes
    ----------
    time_s, x_m, force_N : numpy.ndarray
        One row per step t_k = k*dt: s, the imposed length change (m,
        lengthening positive), the muscle's tension at the lever (N).
    stimulus_times_s : numpy.ndarray
        The commanded pulses, s (the run puts each on its nearest step).
    work_J : numpy.ndarray
        Work of cycle n at index n - 1, J (see the module docstring).
    reference_work_J : numpy.ndarray or None
        The linear muscle's exact work per cycle, J (None with variants).
    cycle_frequency_hz, amplitude_m, t0_s : float
        f (Hz), A (m), t0 (s) of x = A sin(2 pi f (t - t0)).
    offsets_s : numpy.ndarray
        The pulses' times from each cycle's start, s.
    stim_rate_hz : float or None
        Pulse rate in the train, Hz (None without stimulation).
    recording : Recording
        The run as a rig Recording: x_m, f_N = g_N (the force), stimulus_counts.
    muscle : Muscle
    nonlinearity : Nonlinearity
    dt : float
        Timestep, s.
    lever_bandwidth_hz : float or None
        The lever's servo bandwidth, Hz (None: the ideal lever; then ``x_m``
        is the command itself, else the length the muscle saw).
    """

    time_s: np.ndarray
    x_m: np.ndarray
    force_N: np.ndarray
    stimulus_times_s: np.ndarray
    work_J: np.ndarray
    reference_work_J: np.ndarray | None
    cycle_frequency_hz: float
    amplitude_m: float
    t0_s: float
    offsets_s: np.ndarray
    stim_rate_hz: float | None
    recording: Recording
    muscle: Muscle
    nonlinearity: Nonlinearity
    dt: float
    lever_bandwidth_hz: float | None = None

    @property
    def cycles(self) -> int:
        """Number of whole cycles."""
        return int(self.work_J.size)

    @property
    def net_power_W(self) -> np.ndarray:
        """Net power of each cycle, W*f, W."""
        return self.work_J * self.cycle_frequency_hz

    @property
    def velocity_m_per_s(self) -> np.ndarray:
        """dx/dt of the program at each step, m/s (0 before t0)."""
        w = 2.0 * math.pi * self.cycle_frequency_hz
        tau = self.time_s - self.t0_s
        return np.where(tau >= 0, self.amplitude_m * w * np.cos(w * tau), 0.0)

    @property
    def power_W(self) -> np.ndarray:
        """Instantaneous power the muscle delivers to the lever, -F dx/dt, W."""
        return -self.force_N * self.velocity_m_per_s

    def cycle_bounds_s(self) -> np.ndarray:
        """(start, end) of each cycle, s, one row per cycle."""
        n = np.arange(self.cycles)
        f = self.cycle_frequency_hz
        return np.column_stack([self.t0_s + n / f, self.t0_s + (n + 1) / f])

    @property
    def max_rel_difference(self) -> float | None:
        """max |W - W_ref| / max |W_ref| over the cycles (None without a reference)."""
        if self.reference_work_J is None:
            return None
        scale = float(np.max(np.abs(self.reference_work_J)))
        diff = float(np.max(np.abs(self.work_J - self.reference_work_J)))
        return diff / scale if scale > 0 else (0.0 if diff == 0 else math.inf)

    def to_dict(self) -> dict:
        """JSON-ready: the program (mm, Hz, s), ``cycles`` and, linear, ``reference``."""
        bounds = self.cycle_bounds_s()
        out = {
            "protocol": "workloop",
            "cycle_frequency_hz": self.cycle_frequency_hz,
            "amplitude_mm": mm(self.amplitude_m),
            "t0_s": self.t0_s,
            "stim_offsets_s": [float(o) for o in self.offsets_s],
            "phase_pct": (float(100.0 * self.offsets_s[0] * self.cycle_frequency_hz)
                          if self.offsets_s.size else None),
            "stim_rate_hz": self.stim_rate_hz,
            "pulses": int(self.offsets_s.size),
            "dt_s": self.dt,
            "peak_force_mN": mN(np.max(self.force_N)),
            "cycles": [{"cycle": n + 1, "start_s": float(bounds[n, 0]),
                        "end_s": float(bounds[n, 1]), "work_J": float(self.work_J[n]),
                        "net_power_W": float(self.net_power_W[n])}
                       for n in range(self.cycles)],
            "nonlinearity": self.nonlinearity.to_dict(),
            "reference": None,
        }
        if self.lever_bandwidth_hz is not None:
            out["lever_bandwidth_hz"] = self.lever_bandwidth_hz
        if self.reference_work_J is not None:
            out["reference"] = {
                "what": "the linear muscle's exact force for this sine and train "
                        "(rig.theory.lever.force_sine), integrated the same way"
                        if self.lever_bandwidth_hz is None else
                        "the linear muscle's exact force for the length the lever gave it "
                        "and this train (rig.theory.lever.force_imposed), integrated the "
                        "same way",
                "cycles": [{"cycle": n + 1, "work_J": float(w)}
                           for n, w in enumerate(self.reference_work_J)],
                "max_rel_difference": self.max_rel_difference}
        return out

    def __repr__(self) -> str:
        w = np.asarray(self.work_J, dtype=float)
        last = f"{w[-1]:.4g} J ({w[-1] * self.cycle_frequency_hz:.4g} W)" if w.size else "none"
        return (f"<WorkLoopResult {w.size} cycles of {self.cycle_frequency_hz:g} Hz, "
                f"amplitude {1e3 * self.amplitude_m:g} mm, {len(self.offsets_s)} pulses a "
                f"cycle\n work per cycle, last {last}; -closed integral F dx, positive when "
                "the muscle works on the lever>")

    def plot(self, ax=None):
        """Force against length by cycle (stimulated part marked) and the power trace.

        ``ax``: None (a new figure, two panels) or two Axes. Returns the axes.
        """
        from rig.protocols.drawing import draw_workloop
        return draw_workloop(self, ax)


def _check_cycles(cycles) -> int:
    if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or cycles < 1:
        raise ParameterError(f"cycles = {cycles!r} is out of range; allowed: an integer >= 1",
                             arguments=("cycles",))
    return int(cycles)


def _offsets(f, stim_offset_s, phase_pct, stim_rate_hz, pulses, dt) -> np.ndarray:
    """The pulses' offsets in each cycle, s (empty for pulses = 0)."""
    if isinstance(pulses, (int, np.integer)) and not isinstance(pulses, bool) and pulses == 0:
        given = [k for k, v in (("stim_offset_s", stim_offset_s), ("phase_pct", phase_pct),
                                ("stim_rate_hz", stim_rate_hz)) if v is not None]
        if given:
            raise ParameterError(f"{', '.join(given)} given with pulses = 0 (no stimulation); "
                                 "allowed: pulses >= 1 with them, or leave them out",
                                 arguments=("pulses", *given))
        return np.zeros(0)
    if stim_rate_hz is None:
        raise ParameterError(f"pulses = {pulses!r} needs stim_rate_hz (Hz); allowed: "
                             "stim_rate_hz > 0 Hz and <= 1/dt", arguments=("stim_rate_hz",))
    return cycle_offsets(f, stim_offset_s=stim_offset_s, phase_pct=phase_pct,
                         stim_rate_hz=stim_rate_hz, pulses=pulses, dt=dt)


def workloop(muscle: Muscle, *, cycle_frequency_hz: float, amplitude_m: float, cycles: int,
             stim_offset_s: float | None = None, phase_pct: float | None = None,
             stim_rate_hz: float | None = None, pulses: int = 0, t0_s: float = 0.0, dt: float = DEFAULT_DT,
             integrator: str = "implicitfast",
             nonlinearity: Nonlinearity | None = None,
             lever_bandwidth_hz: float | None = None) -> WorkLoopResult:
    """Run a work loop on the lever and measure the work of each cycle.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    cycle_frequency_hz : float
        f, Hz (> 0).
    amplitude_m : float
        A, half the peak-to-peak length change, m (> 0, <= the lever's 0.02 m).
    cycles : int
        Whole cycles to run (>= 1).
    stim_offset_s, phase_pct : float
        The train's start in each cycle: s from the cycle's start, or % of the
        cycle (exactly one, when ``pulses`` >= 1).
    stim_rate_hz : float
        Pulse rate of the train, Hz (> 0, <= 1/dt; when ``pulses`` >= 1).
    pulses : int
        Pulses per cycle, all inside the cycle (default 0: the passive muscle,
        no stimulation; then the offset, phase and rate must be left out).
    t0_s : float
        Start of the first cycle, s (>= 0; the muscle rests at x = 0 before).
    dt : float
        Timestep, s.
    integrator : {"implicitfast", "implicit"}
        MuJoCo integrator of the lever.
    nonlinearity : Nonlinearity, optional
        The muscle's variants (friction refused); then no reference.
    lever_bandwidth_hz : float, optional
        The lever's servo bandwidth f_c, Hz (0 < f_c <= 1/(10 dt);
        :mod:`rig.protocols.lever_servo`); default None, the ideal lever. The
        work is -sum F dx on the length the muscle saw (the lab's measured
        length); the reference is then :func:`rig.theory.lever.force_imposed`
        on that length.

    Returns
    -------
    WorkLoopResult

    Raises
    ------
    ParameterError
        Before work: any argument out of range, a train past its cycle, an
        amplitude that takes a variant's polynomial past its sign-preserving
        range.
    DivergenceError
        The run diverged, or a variant lost its sign in the run.
    """
    dt = check_dt(dt)
    bw = check_bandwidth(lever_bandwidth_hz, dt)
    f = check_range("cycle_frequency_hz", cycle_frequency_hz, "Hz")
    A = check_range("amplitude_m", amplitude_m, "m")
    if A > LEVER_RANGE_M:
        raise ParameterError(f"amplitude_m = {A:g} m is out of range; allowed: > 0 and <= "
                             f"{LEVER_RANGE_M:g} m (the lever's range)", arguments=("amplitude_m",))
    n_cycles = _check_cycles(cycles)
    t0 = check_range("t0_s", t0_s, "s", low_inclusive=True)
    if 2.0 * f > 0.5 / dt:
        raise ParameterError(f"cycle_frequency_hz = {f:g} Hz is out of range at dt = {dt:g} s; "
                             f"allowed: <= {0.25 / dt:g} Hz (a cycle needs >= 4 steps)",
                             arguments=("cycle_frequency_hz",))
    offsets = _offsets(f, stim_offset_s, phase_pct, stim_rate_hz, pulses, dt)
    stim = cycle_train(f, n_cycles, offsets, t0)
    rate = None if stim_rate_hz is None else float(stim_rate_hz)
    n_steps = int(math.floor((t0 + n_cycles / f) / dt + 1e-9)) + 2   # last boundary inside
    t = np.arange(n_steps) * dt
    w = 2.0 * math.pi * f
    x = np.where(t >= t0, A * np.sin(w * (t - t0)), 0.0)
    nl = check_variants(muscle, nonlinearity, x, stim, dt,
                        program=(("amplitude_m",), f"amplitude_m = {A:g} m"),
                        lever_bandwidth_hz=bw)
    res = run_lever(muscle, x, stim, dt=dt, integrator=integrator, nonlinearity=nl,
                    lever_bandwidth_hz=bw)
    works = trace_cycle_works(res.time_s, res.x_m, res.force_N, f, t0)
    ref = None
    if nl is None and bw is not None:
        exact = force_imposed(muscle, res.time_s, res.x_m, stim)
        ref = trace_cycle_works(res.time_s, res.x_m, exact, f, t0)
    elif nl is None:
        exact = force_sine(muscle, A, f, res.time_s, t0, stimulus_times_s=stim)
        ref = trace_cycle_works(res.time_s, res.x_m, exact, f, t0)
    rec = _recording(res, muscle, nl or LINEAR, {
        "protocol": "workloop", "cycle_frequency_hz": f, "amplitude_m": A, "t0_s": t0,
        "cycles": n_cycles, "stim_offsets_s": offsets.tolist(), "stim_rate_hz": rate,
        "pulses": int(offsets.size)}, bw)
    return WorkLoopResult(time_s=res.time_s, x_m=res.x_m, force_N=res.force_N,
                          stimulus_times_s=stim, work_J=works, reference_work_J=ref,
                          cycle_frequency_hz=f, amplitude_m=A, t0_s=t0, offsets_s=offsets,
                          stim_rate_hz=rate, recording=rec, muscle=muscle,
                          nonlinearity=nl or LINEAR, dt=dt, lever_bandwidth_hz=bw)


def _recording(res, muscle: Muscle, nl: Nonlinearity, program: dict,
               bandwidth_hz: float | None = None) -> Recording:
    """The lever run as a Recording (length, force, stimuli; the program in the metadata).

    ``x_m`` is the length the muscle saw; with a servo bandwidth (Hz) it goes to
    ``meta["lever"]["lever_bandwidth_hz"]`` (the command is the program).
    """
    lever = {"mode": "length", "program": program}
    if bandwidth_hz is not None:
        lever["lever_bandwidth_hz"] = bandwidth_hz
    meta = {"format_version": RECORDING_FORMAT_VERSION, "engine": "mujoco-lever",
            "name": program["protocol"], "dt_s": res.dt, "integrator": res.integrator,
            "mujoco_version": mujoco.__version__, "rig_version": __version__, "seed": None,
            "stimulus": f"{res.stimulus_times_s.size} pulses (protocol train)",
            "stimulus_kind": "custom", "rate_hz": None, "node_mass_m1_kg": res.masses.m1,
            "node_mass_m2_kg": None, "average_steps": 1, "sample_interval_s": res.dt,
            "nonlinearity": nl.to_dict(), "lever": lever}
    return Recording(time_s=res.time_s, g_N=res.force_N, f_N=res.force_N, x_m=res.x_m,
                     x1_m=res.x1_m, active_N=res.active_N, stimulus_counts=res.stimulus_counts,
                     stimulus_times_s=res.stimulus_times_s, muscle=muscle,
                     load=Load.isometric(), meta=meta)

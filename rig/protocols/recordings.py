"""The lever protocols' runs as rig Recordings (length, force, stimuli, program).

:func:`rig.protocols.workloop` builds its own :class:`rig.io.recording.Recording`;
the isovelocity ramps, the isotonic releases and the impedance run keep the
lever's raw runs (:class:`rig.engines.lever.LengthProgramResult`,
:class:`rig.engines.lever_fv.IsotonicResult`), and their results' properties
(``IsovelocityResult.recordings``, ``IsotonicResult.recordings``,
``ImpedanceResult.recording``) call the functions here. Each run becomes a
Recording with the work loop's layout: ``x_m`` the imposed (or, in force mode,
measured) length change, m; ``g_N = f_N`` the muscle's force at the lever, N;
``x1_m``, ``active_N``, ``stimulus_counts``; and the program in
``meta["lever"]`` (SI: m/s, N, s, Hz; the impedance's ``rms_mm`` as its JSON).
With a lever bandwidth (:mod:`rig.protocols.lever_servo`) ``x_m`` is the
length the muscle saw (the lab's measured length, AI0) and
``meta["lever"]["lever_bandwidth_hz"]`` says so; the command is the program.
Nothing is computed: the arrays are the run's own. ``rig protocol`` writes
them (rig.output.protocol_recordings names the files).
"""

from __future__ import annotations

import numpy as np

from rig.engines.lever_fv import tetanus_times
from rig.io.recording import RECORDING_FORMAT_VERSION, Recording
from rig.model.params import Load
from rig.model.stimulus import StimulusTrain

__all__ = ["lever_recording", "ramp_recordings", "clamp_recordings", "impedance_recording"]


def lever_recording(run, *, time_s, x_m, x1_m, force_N, active_N, counts, stimulus_times_s,
                    masses, muscle, nonlinearity, name: str, lever: dict) -> Recording:
    """One lever run as a Recording (``engine`` "mujoco-lever", the program in ``meta["lever"]``).

    Parameters
    ----------
    run : LengthProgramResult
        The length-mode run (its ``dt``, s, and ``integrator`` go to the metadata).
    time_s, x_m, x1_m, force_N, active_N : numpy.ndarray
        The rows (s, m, m, N, N), one per step.
    counts : numpy.ndarray
        Stimuli per step.
    stimulus_times_s : array_like
        The pulses, s.
    masses : NodeMasses
        The node masses (m1, kg, to the metadata).
    muscle : Muscle
    nonlinearity : Nonlinearity
    name : str
        The protocol's name.
    lever : dict
        The lever's mode and program (JSON-ready, SI).
    """
    import mujoco

    from rig.version import __version__
    stim = np.asarray(stimulus_times_s, dtype=float)
    meta = {"format_version": RECORDING_FORMAT_VERSION, "engine": "mujoco-lever", "name": name,
            "dt_s": run.dt, "integrator": run.integrator, "mujoco_version": mujoco.__version__,
            "rig_version": __version__, "seed": None,
            "stimulus": f"{stim.size} pulses (protocol train)",
            "stimulus_kind": "custom", "rate_hz": None, "node_mass_m1_kg": masses.m1,
            "node_mass_m2_kg": None, "average_steps": 1, "sample_interval_s": run.dt,
            "nonlinearity": nonlinearity.to_dict(), "lever": lever}
    return Recording(time_s=time_s, g_N=force_N, f_N=force_N, x_m=x_m, x1_m=x1_m,
                     active_N=active_N, stimulus_counts=counts, stimulus_times_s=stim,
                     muscle=muscle, load=Load.isometric(), meta=meta)


def _length_run(run, muscle, nl, name: str, program: dict, bandwidth_hz=None) -> Recording:
    lever = {"mode": "length", "program": program}
    if bandwidth_hz is not None:          # x_m is then the length the muscle saw
        lever["lever_bandwidth_hz"] = bandwidth_hz
    return lever_recording(run, time_s=run.time_s, x_m=run.x_m, x1_m=run.x1_m,
                           force_N=run.force_N, active_N=run.active_N,
                           counts=run.stimulus_counts, stimulus_times_s=run.stimulus_times_s,
                           masses=run.masses, muscle=muscle, nonlinearity=nl, name=name,
                           lever=lever)


def ramp_recordings(res) -> tuple:
    """An IsovelocityResult's ramps, one Recording each (program: velocity in m/s, times in s)."""
    out = []
    for v, run in zip(res.velocities_m_per_s, res.runs):
        program = {"protocol": "isovelocity", "velocity_m_per_s": float(v),
                   "rate_hz": res.rate_hz, "train_duration_s": res.train_duration_s,
                   "crossing_time_s": res.crossing_time_s, "ramp_start_s": res.ramp_start_s}
        out.append(_length_run(run, res.muscle, res.nonlinearity, "isovelocity", program,
                               res.lever_bandwidth_hz))
    return tuple(out)


def clamp_recordings(res) -> tuple:
    """An IsotonicResult's quick releases, one Recording each (both parts' rows).

    The pulse on the release step itself is in the length mode's final state,
    logged by neither part: the stimulus channel is the train the engine ran
    (rig.engines.lever_fv.run_isotonic: ``tetanus_times`` cut at the record's
    end, each pulse on its nearest step).
    """
    out = []
    for run in res.runs:
        program = {"protocol": "isotonic", "clamp_force_N": float(run.clamp_force_N),
                   "rate_hz": res.rate_hz, "train_duration_s": res.train_duration_s,
                   "release_time_s": res.release_time_s}
        iso, n = run.isometric, run.time_s.size
        times = tetanus_times(res.rate_hz, res.train_duration_s)
        train = StimulusTrain(times[times < n * iso.dt], n * iso.dt)
        steps = np.sort(train.step_indices(iso.dt))
        counts = np.bincount(steps, minlength=n)[:n]
        out.append(lever_recording(
            iso, time_s=run.time_s, x_m=run.x_m, x1_m=run.x1_m, force_N=run.force_N,
            active_N=run.active_N, counts=counts, stimulus_times_s=steps * iso.dt,
            masses=iso.masses, muscle=res.muscle, nonlinearity=res.nonlinearity,
            name="isotonic", lever={"mode": "length, then force from release_step",
                                    "release_step": int(run.release_step),
                                    "program": program}))
    return tuple(out)


def impedance_recording(res) -> Recording:
    """An ImpedanceResult's run (program: rms in mm, band in Hz, the stimulus and its seed)."""
    program = {"protocol": "impedance", "rms_mm": 1e3 * res.rms_m,
               "band_hz": [float(b) for b in res.band_hz], "period_s": res.period_s,
               "periods": res.periods, "seed": res.seed, "stimulus": res.stimulus,
               "rate_hz": res.rate_hz}
    return _length_run(res.run, res.muscle, res.nonlinearity, "impedance", program,
                       res.lever_bandwidth_hz)

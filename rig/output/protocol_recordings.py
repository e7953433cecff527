"""The lever's runs of ``rig protocol`` as rig Recordings (length, force, stimuli, program).

``rig.protocols.workloop`` returns its own :class:`rig.io.recording.Recording`;
the isovelocity ramps, the isotonic releases and the impedance run return the
lever's raw runs (:class:`rig.engines.lever.LengthProgramResult`,
:class:`rig.engines.lever_fv.IsotonicResult`). Here each run becomes a
Recording with the work loop's layout: ``x_m`` the imposed (or, in force mode,
measured) length change, m; ``g_N = f_N`` the muscle's force at the lever, N;
``x1_m``, ``active_N``, ``stimulus_counts``; and the program in
``meta["lever"]``. Nothing is computed: the arrays are the run's own.
"""

from __future__ import annotations

import numpy as np

__all__ = ["lever_recordings"]


def _recording(run, *, time_s, x_m, x1_m, force_N, active_N, counts, stim, masses,
               muscle, nl, name: str, lever: dict):
    import mujoco

    from rig.io.recording import RECORDING_FORMAT_VERSION, Recording
    from rig.model.params import Load
    from rig.version import __version__
    meta = {"format_version": RECORDING_FORMAT_VERSION, "engine": "mujoco-lever", "name": name,
            "dt_s": run.dt, "integrator": run.integrator, "mujoco_version": mujoco.__version__,
            "rig_version": __version__, "seed": None,
            "stimulus": f"{np.asarray(stim).size} pulses (protocol train)",
            "stimulus_kind": "custom", "rate_hz": None, "node_mass_m1_kg": masses.m1,
            "node_mass_m2_kg": None, "average_steps": 1, "sample_interval_s": run.dt,
            "nonlinearity": nl.to_dict(), "lever": lever}
    return Recording(time_s=time_s, g_N=force_N, f_N=force_N, x_m=x_m, x1_m=x1_m,
                     active_N=active_N, stimulus_counts=counts,
                     stimulus_times_s=np.asarray(stim, dtype=float), muscle=muscle,
                     load=Load.isometric(), meta=meta)


def _length_run(run, muscle, nl, name: str, program: dict):
    return _recording(run, time_s=run.time_s, x_m=run.x_m, x1_m=run.x1_m, force_N=run.force_N,
                      active_N=run.active_N, counts=run.stimulus_counts,
                      stim=run.stimulus_times_s, masses=run.masses, muscle=muscle, nl=nl,
                      name=name, lever={"mode": "length", "program": program})


def _release_run(run, muscle, nl, program: dict):
    """A quick release: both parts' rows; the stimuli as the engine put them on the grid.

    The pulse on the release step itself is in the length mode's final state,
    logged by neither part: the stimulus channel is the train the engine ran
    (rig.engines.lever_fv.run_isotonic: ``tetanus_times`` cut at the record's
    end, each pulse on its nearest step).
    """
    from rig.engines.lever_fv import tetanus_times
    from rig.model.stimulus import StimulusTrain
    iso, n = run.isometric, run.time_s.size
    times = tetanus_times(program["rate_hz"], program["train_duration_s"])
    train = StimulusTrain(times[times < n * iso.dt], n * iso.dt)
    steps = np.sort(train.step_indices(iso.dt))
    counts = np.bincount(steps, minlength=n)[:n]
    return _recording(iso, time_s=run.time_s, x_m=run.x_m, x1_m=run.x1_m, force_N=run.force_N,
                      active_N=run.active_N, counts=counts, stim=steps * iso.dt,
                      masses=iso.masses, muscle=muscle, nl=nl, name="isotonic",
                      lever={"mode": "length, then force from release_step",
                             "release_step": int(run.release_step), "program": program})


def lever_recordings(name: str, res, muscle, fmt: str) -> dict:
    """File name -> Recording for a lever protocol's result (``{}`` if it has no runs)."""
    d, nl = res.to_dict(), res.nonlinearity
    if name == "isovelocity":
        out = {}
        for v, run in zip(res.velocities_m_per_s, res.runs):
            program = {"protocol": name, "velocity_m_per_s": float(v), "rate_hz": d["rate_hz"],
                       "train_duration_s": d["train_duration_s"],
                       "crossing_time_s": d["crossing_time_s"], "ramp_start_s": d["ramp_start_s"]}
            out[f"protocol-ramp{len(out) + 1}.{fmt}"] = _length_run(run, muscle, nl, name,
                                                                     program)
        return out
    if name == "isotonic":
        out = {}
        for n, run in enumerate(res.runs, start=1):
            program = {"protocol": name, "clamp_force_N": float(run.clamp_force_N),
                       "rate_hz": d["rate_hz"], "train_duration_s": d["train_duration_s"],
                       "release_time_s": d["release_time_s"]}
            out[f"protocol-clamp{n}.{fmt}"] = _release_run(run, muscle, nl, program)
        return out
    if name == "impedance":
        program = {k: d[k] for k in ("protocol", "rms_mm", "band_hz", "period_s", "periods",
                                     "seed", "stimulus", "rate_hz")}
        return {f"protocol.{fmt}": _length_run(res.run, muscle, nl, name, program)}
    return {}

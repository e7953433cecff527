"""The isotonic quick release with the active-state variants (fv_vmax, act_max).

:func:`rig.engines.lever_fv.run_isotonic` builds the linear levers. This
module builds the same two models, the length-mode lever
(:func:`rig.model.lever.build_lever_spec`) and the force-mode lever
(:func:`rig.model.lever.build_force_spec`), with the variants written in by
:func:`rig.model.builder.apply_nonlinearity` (force-velocity as the active
actuator's affine gain, saturation as its actrange: both act on the
activation's actuator, so the series spring stays linear and the transducer
ki*x2 stays exact), and runs the release exactly as run_isotonic does: the
rollout split at r = round(t_r/dt), the force run started from the held
length's state at t_r, the command ramped from F_r to the clamp over 6 steps,
the velocity by :func:`rig.engines.lever_fv.recoil_velocity`. After the run
the variants' ranges are checked on what was reached (a shortening speed past
vmax is a DivergenceError, as everywhere else).
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from rig.engines.base import logged_ranges
from rig.engines.lever import program_steps, run_length_steps, step_count
from rig.engines.lever_force import run_force_steps
from rig.engines.lever_fv import (
    RINGING_PERIOD_STEPS,
    VELOCITY_WINDOW_START_S,
    IsotonicResult,
    recoil_velocity,
    tetanus_times,
)
from rig.engines.mujoco import mujoco_warnings_captured
from rig.errors import ParameterError
from rig.model.builder import apply_nonlinearity, node_masses
from rig.model.lever import (
    SERIES_TENDON,
    ForceLeverModel,
    LeverModel,
    build_force_spec,
    build_lever_spec,
    check_lever_inertia,
)
from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Load, Muscle
from rig.model.stimulus import StimulusTrain

__all__ = ["run_isotonic_variants"]


def _levers(muscle: Muscle, nl: Nonlinearity, dt: float, integrator: str, inertia: float):
    iso = Load.isometric()
    spec = build_lever_spec(muscle, dt, integrator)
    apply_nonlinearity(spec, muscle, iso, nl, dt)
    model = spec.compile()
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, SERIES_TENDON)
    length = LeverModel(model=model, muscle=muscle, load=iso, dt=dt, integrator=integrator,
                        masses=node_masses(muscle, iso, dt, integrator), nonlinearity=nl,
                        rest_length_m=float(model.tendon_lengthspring[tid][0]))
    load = Load(ke=0.0, M=inertia)
    fspec = build_force_spec(muscle, dt, integrator, inertia)
    apply_nonlinearity(fspec, muscle, load, nl, dt)
    force = ForceLeverModel(model=fspec.compile(), muscle=muscle, load=load, dt=dt,
                            integrator=integrator, masses=node_masses(muscle, load, dt,
                                                                      integrator),
                            nonlinearity=nl, lever_inertia_kg=inertia)
    return length, force


def run_isotonic_variants(muscle: Muscle, nl: Nonlinearity, *, rate_hz: float,
                          train_duration_s: float, release_time_s: float,
                          clamp_force_N: float | None = None, clamp_fraction: float | None = None,
                          dt: float, lever_inertia_kg: float | None = None,
                          velocity_window_s=None, integrator: str = "implicitfast"
                          ) -> IsotonicResult:
    """run_isotonic's release with ``nl`` (fv_vmax, act_max) in both levers; arguments checked.

    The caller (:func:`rig.protocols.forcevelocity.isotonic`) has checked the
    arguments; units as run_isotonic (Hz, s, N, kg).
    """
    if nl.polynomial or nl.friction:
        raise ParameterError("only fv_vmax and act_max run under the isotonic clamp",
                             arguments=("nonlinearity",))
    inertia = check_lever_inertia(lever_inertia_kg)
    r = int(round(release_time_s / dt))
    p = RINGING_PERIOD_STEPS
    window = ((VELOCITY_WINDOW_START_S, VELOCITY_WINDOW_START_S + 1.0 / rate_hz)
              if velocity_window_s is None else tuple(float(w) for w in velocity_window_s))
    n = step_count(release_time_s + window[1] + 1e-3, dt)
    hold = program_steps(np.zeros(r), dt, None)
    times = tetanus_times(rate_hz, train_duration_s)
    idx = StimulusTrain(times[times < n * dt], n * dt).step_indices(dt)
    lever, force_lever = _levers(muscle, nl, dt, integrator, inertia)
    with mujoco_warnings_captured():
        iso = run_length_steps(lever, hold, idx)
        start = replace(iso.final_state, x_m=0.0, v_m_per_s=0.0)
        F_r = muscle.ki * (start.x_m - start.x1_m)
        clamp = float(clamp_force_N) if clamp_force_N is not None else float(clamp_fraction) * F_r
        ramp = np.minimum(np.arange(1, n - r + 1), p) / p
        ton = run_force_steps(force_lever, F_r + (clamp - F_r) * ramp, idx[idx > r] - r, start,
                              first_step=r)
    x = np.concatenate([iso.x_command_m, ton.x_m])
    x1 = np.concatenate([iso.x1_m, ton.x1_m])
    nl.check_ranges(muscle, logged_ranges(x1, x, dt, False), before_run=False)
    return IsotonicResult(
        time_s=np.arange(n) * dt, x_m=x, x1_m=x1,
        force_N=np.concatenate([iso.force_N, ton.force_N]),
        active_N=np.concatenate([iso.active_N, ton.active_N]),
        force_command_N=np.concatenate([np.full(r, np.nan), ton.force_command_N]),
        release_step=r, force_at_release_N=float(F_r), clamp_force_N=clamp,
        velocity_m_per_s=recoil_velocity(x, dt, r, window), velocity_window_s=window,
        isometric=iso, isotonic=ton)

"""A length program on the lever, the muscle's nonlinear variants included.

The linear muscle runs through :func:`rig.engines.lever.run_length_program`
unchanged. With variants (:class:`rig.model.nonlinearity.Nonlinearity`) the
lever model is built as :func:`rig.model.lever.build_lever` builds it and the
variants written in by :func:`rig.model.builder.apply_nonlinearity` (the
series spring is the lever's spatial tendon ``ki_series``, so its polynomial
is the spring's), then stepped by the lever engine's core on a built lever
(:func:`rig.engines.lever.run_length_steps`). This module is the one place that
builds the lever with variants, until the engine takes ``nonlinearity=`` itself
(issue 22).

Checks before work: ``friction`` (the load pulley's) is refused under the
lever; a polynomial spring or dashpot must keep its sign (z f(z) >= 0) over
the range the *linear* model reaches for this program, from the exact
force of :func:`rig.theory.lever.force_imposed` (x2 = F/ki, x1 = x - x2,
x1' by differences), as the other commands check it with
rig.theory.reference.linear_ranges. After the run the same check on what was
reached (DivergenceError), as rig.engines.base does.

``lever_bandwidth_hz`` (None: the ideal lever, today's runs bit for bit) puts
the lever's servo (:mod:`rig.protocols.lever_servo`) between the command and
the muscle: the program is filtered on the step grid first, the muscle runs
on the filtered length, and the result's ``x_m`` is that length (the lab's
measured length) while ``x_command_m`` keeps the command. The variants'
ranges are checked on the filtered length too.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rig.engines.lever import LengthProgramResult, program_steps, run_length_program
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT, check_dt
from rig.model.nonlinearity import Nonlinearity, variants_or_none
from rig.model.params import Muscle
from rig.protocols.lever_servo import follow_command
from rig.theory.lever import force_imposed

__all__ = ["linear_lever_ranges", "check_variants", "run_lever"]


def linear_lever_ranges(muscle: Muscle, x_m: np.ndarray, stimulus_times_s, dt: float) -> dict:
    """Ranges of x2, x1 (m) and x1' (m/s) the linear muscle reaches under the program.

    ``x_m`` holds one length per step t_k = k*dt (m); the force is the exact
    first-order-hold solution of Eq. (1) with x imposed (rig.theory.lever).
    """
    t = np.arange(np.size(x_m)) * dt
    force = force_imposed(muscle, t, x_m, stimulus_times_s)
    x2 = force / muscle.ki
    x1 = np.asarray(x_m, dtype=float) - x2
    v1 = np.diff(x1) / dt if x1.size > 1 else np.zeros(1)
    return {k: (float(min(0.0, v.min())), float(max(0.0, v.max())))
            for k, v in (("x2", x2), ("x1", x1), ("v1", v1))}


def check_variants(muscle: Muscle, nonlinearity: Nonlinearity | None, x_m: np.ndarray,
                   stimulus_times_s, dt: float, *, program: tuple = (),
                   lever_bandwidth_hz: float | None = None) -> Nonlinearity | None:
    """Refuse variants the lever cannot run, before work (ParameterError).

    ``x_m`` is the commanded program; with ``lever_bandwidth_hz`` (Hz) the
    ranges are those of the length the servo gives the muscle. ``program``
    names the arguments that set the length (e.g. ``("amplitude_m",)``) and
    their text (``"amplitude_m = 0.002 m"``) as ``(names, text)``, so that a
    sign loss names what to change. Returns the variants (None when linear).
    """
    nonlinearity = variants_or_none(nonlinearity)
    if nonlinearity is None:
        return None
    if nonlinearity.friction:
        raise ParameterError("friction is the load pulley's Coulomb friction; the lever holds "
                             "the muscle's length itself and has no pulley; allowed: friction 0 "
                             "under the lever", arguments=("friction",))
    seen = follow_command(x_m, dt, lever_bandwidth_hz) if lever_bandwidth_hz else x_m
    ranges = linear_lever_ranges(muscle, seen, stimulus_times_s, dt)
    try:
        nonlinearity.check_ranges(muscle, ranges, before_run=True)
    except ParameterError as exc:
        names, text = program if program else ((), "this length program")
        raise ParameterError(f"{text}: {exc}; or a smaller program",
                             arguments=tuple(names) + exc.arguments) from None
    return nonlinearity


def run_lever(muscle: Muscle, x_m, stimulus_times_s=(), *, dt: float = DEFAULT_DT,
              duration_s: float | None = None, integrator: str = "implicitfast",
              nonlinearity: Nonlinearity | None = None,
              lever_bandwidth_hz: float | None = None) -> LengthProgramResult:
    """Run a length program, with the variants when there are any.

    Parameters and result as :func:`rig.engines.lever.run_length_program`;
    ``nonlinearity`` must have passed :func:`check_variants` (the caller names
    its own arguments in that check). The force of a ki2/ki3 series spring is
    its own law (Nonlinearity.series_force), not ki*x2. ``lever_bandwidth_hz``
    (Hz, 0 < f_c <= 1/(10 dt); None the ideal lever): the lever's servo,
    :func:`rig.protocols.lever_servo.follow_command`; then ``x_m`` is the
    length the muscle saw and ``x_command_m`` the command.
    """
    if lever_bandwidth_hz is not None:
        dt = check_dt(dt)
        cmd = program_steps(x_m, dt, duration_s)
        seen = follow_command(cmd, dt, lever_bandwidth_hz)
        res = run_lever(muscle, seen, stimulus_times_s, dt=dt, integrator=integrator,
                        nonlinearity=nonlinearity)
        return replace(res, x_command_m=cmd)
    return run_length_program(muscle, x_m, stimulus_times_s, dt, duration_s, integrator,
                              nonlinearity=nonlinearity)

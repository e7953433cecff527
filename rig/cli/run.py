"""What every command does before and around its work: preflight checks, progress."""

from __future__ import annotations

import numpy as np

from rig.model.limits import check_engine_limits, check_run_size
from rig.cli.progress import Progress

#: How the CLI names the quantities in preflight messages.
OPTION_NAMES = {"dt": "--dt", "C": "--C", "M": "--M", "duration": "--duration"}


def progress_for(args, label: str) -> Progress:
    """Progress on stderr unless --quiet (dropped silently if stderr is unusable)."""
    return Progress(label, enabled=not getattr(args, "quiet", False))


def check_size(duration_s: float, dt: float, *, average_steps: int = 1, rate_hz: float = 0.0,
               n_conditions: int = 1) -> float:
    """Refuse, before anything is allocated, a run the machine cannot hold (exit 2)."""
    return check_run_size(duration_s, dt, average_steps=average_steps, rate_hz=rate_hz,
                          n_conditions=n_conditions, names=OPTION_NAMES)


def check_condition(cond, args=None) -> None:
    """Preflight of one Condition: its variants, the engine's limits, then its size (exit 2)."""
    from rig.engines.base import check_variants
    check_variants(cond, getattr(args, "engine", "mujoco"))
    check_limits(cond.muscle, cond.load, cond.dt, cond.integrator)
    check_size(cond.stimulus.duration_s, cond.dt, average_steps=cond.average_steps,
               rate_hz=(cond.stimulus.times_s.size / cond.stimulus.duration_s))
    idx = cond.stimulus.step_indices(cond.dt)
    most = int(np.max(np.unique(idx, return_counts=True)[1])) if idx.size else 1
    check_engine_limits(cond.muscle, cond.load, cond.dt, max_stimuli_per_step=most,
                        names=OPTION_NAMES, integrator=cond.integrator)


def check_limits(muscle, load, dt: float, integrator: str = "implicitfast") -> None:
    """The engine's limits for one stimulus per step (before a train is even drawn)."""
    check_engine_limits(muscle, load, dt, names=OPTION_NAMES, integrator=integrator)


def resolve_dt(args, muscle, load, dt, integrator: str, *, duration_s: float = 1.0,
               nonlinearity=None):
    """The timestep of one condition and its predicted twitch error (rig.theory.predict).

    ``dt = "auto"``: the largest step on the grid 1e-3/n s whose predicted error
    (the exact map against the paper's massless Eq. 7) is within --max-error. A
    given dt whose predicted error exceeds --max-error is refused (exit 2),
    naming the largest step that would do. With a nonlinear variant there is no
    prediction: the error is None (rig.theory.predict.nonlinear_reason) and
    ``--dt auto`` is refused (exit 2).

    Returns
    -------
    (dt_s, predicted_max_rel_error)
    """
    from rig.errors import ParameterError
    from rig.theory.predict import (
        auto_dt,
        node_mass_alters_load,
        nonlinear_reason,
        predicted_max_rel_error,
    )
    from rig.cli.options import percent_option
    max_err = percent_option(args, "--max-error")
    if nonlinear_reason(nonlinearity):
        if dt == "auto":
            raise ParameterError(
                f"--dt = {args.dt!r} is not available with {nonlinearity.options()}: it chooses "
                "dt by the linear model's predicted twitch error, which a variant does not "
                "have; allowed: a fixed --dt (the default 2e-05 s keeps the variants within "
                "0.5 % of an independent solution, docs/nonlinear-variants.md)")
        check_limits(muscle, load, dt, integrator)
        return dt, None
    duration_s = min(duration_s, 1.0) if duration_s > 0 else 1.0

    def largest():
        try:
            return auto_dt(muscle, load, integrator, max_err, duration_s=duration_s)
        except ParameterError as exc:
            raise ParameterError(f"--max-error = {args.max_error!r} cannot be met: "
                                 + str(exc).split(": ", 1)[-1]) from None

    if dt == "auto":
        choice = largest()
        return choice.dt_s, choice.predicted_max_rel_error
    check_limits(muscle, load, dt, integrator)
    if node_mass_alters_load(muscle, load, dt, integrator):
        check_engine_limits(muscle, load, dt, names=OPTION_NAMES, integrator=integrator)
    err = predicted_max_rel_error(muscle, load, dt, integrator, duration_s)
    if err > max_err and max_err < 1.0:       # --max-error 100% accepts any error knowingly
        best = largest()
        raise ParameterError(
            f"--dt = {args.dt!r}: the predicted twitch error is {100 * err:.3g} % of the peak, "
            f"more than --max-error {args.max_error}; allowed: --dt <= {best.dt_s:g} s "
            f"(predicted {100 * best.predicted_max_rel_error:.3g} %), --dt auto, or a larger "
            "--max-error ('100%' accepts any error)")
    return dt, err


def add_format_option(p) -> None:
    p.add_argument("--format", default="npz", choices=("npz", "csv", "nwb"),
                   help="format of the recording that --out writes (default npz; nwb needs "
                        "the extra [nwb])")


def recording_format(args) -> str:
    return getattr(args, "format", "npz") or "npz"

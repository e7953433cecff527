"""What every command does before and around its work: preflight checks, progress."""

from __future__ import annotations

import numpy as np

from ..limits import check_engine_limits, check_run_size
from ..progress import Progress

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
    """Preflight of one Condition: the engine's limits, then its size (exit 2)."""
    check_limits(cond.muscle, cond.load, cond.dt)
    check_size(cond.stimulus.duration_s, cond.dt, average_steps=cond.average_steps,
               rate_hz=(cond.stimulus.times_s.size / cond.stimulus.duration_s))
    idx = cond.stimulus.step_indices(cond.dt)
    most = int(np.max(np.unique(idx, return_counts=True)[1])) if idx.size else 1
    check_engine_limits(cond.muscle, cond.load, cond.dt, max_stimuli_per_step=most,
                        names=OPTION_NAMES)


def check_limits(muscle, load, dt: float) -> None:
    """The engine's limits for one stimulus per step (before a train is even drawn)."""
    check_engine_limits(muscle, load, dt, names=OPTION_NAMES)


def add_format_option(p) -> None:
    p.add_argument("--format", default="npz", choices=("npz", "csv"),
                   help="format of the recording that --out writes (default npz)")


def recording_format(args) -> str:
    return getattr(args, "format", "npz") or "npz"

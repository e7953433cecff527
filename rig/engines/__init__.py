"""Engines: a :class:`Condition` in, a :class:`~rig.io.recording.Recording` out.

* :mod:`.base` - the Condition and the Recording builder every engine shares;
* :mod:`.mujoco` - MuJoCo's C rollout (the physics engine, the default);
* :mod:`.lti` - the exact discrete map of the same update (a verified shortcut
  for this linear model);
* :mod:`.mjx` - MuJoCo XLA (extra ``[mjx]``);
* :mod:`.lever` - length control: a length program and a stimulus train through rollout
  (mocap_pos), the force out;
* :mod:`.lever_force` - force control: a force program on the lever (a motor), the length out;
* :mod:`.lever_fv` - the force-velocity programs: the isotonic quick release (a rollout split
  from length to force control) and isovelocity ramps.

:func:`simulate` dispatches to them by name (:data:`ENGINES`).
"""

from __future__ import annotations

import importlib
import numbers
from collections.abc import Iterable, Sequence

from rig.engines.base import (
    DIVERGENCE_LIMIT_M,
    Condition,
    ProgressFn,
    check_condition,
    check_variants,
)
from rig.errors import DivergenceError, ParameterError
from rig.model.nonlinearity import VARIANTS
from rig.io.recording import Recording

#: Engines :func:`simulate` can dispatch to: module, function, install hint.
ENGINES = {
    "mujoco": ("rig.engines.mujoco", "simulate_mujoco", None),
    "lti": ("rig.engines.lti", "simulate_lti", None),
    "mjx": ("rig.engines.mjx", "simulate_mjx", "pip install 'virtual-muscle-rig[mjx]'"),
}

__all__ = ["DIVERGENCE_LIMIT_M", "ENGINES", "Condition", "ProgressFn", "check_condition",
           "check_engine", "simulate", "simulate_one"]


def check_engine(engine: str, nthread: int | None = None) -> None:
    """Refuse an unknown engine, or an ``nthread`` that is not None or an integer >= 1.

    Every engine refuses a bad ``nthread``, though only the mujoco engine runs
    threads (the others ignore a good one).
    """
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ParameterError(f"engine={engine!r} is not known; allowed: "
                             + ", ".join(f'engine="{e}"' for e in ENGINES), arguments=("engine",))
    if nthread is not None and (isinstance(nthread, bool)
                                or not isinstance(nthread, numbers.Integral)
                                or not 1 <= nthread <= 1024):
        raise ParameterError(f"nthread={nthread!r} is out of range (engine={engine!r}); "
                             "allowed: an integer >= 1 and <= 1024, or None (one per core)",
                             arguments=("nthread",))


def simulate(conditions: Sequence[Condition] | Condition, *, nthread: int | None = None,
             progress: ProgressFn | None = None, chunk_steps: int | None = None,
             engine: str = "mujoco") -> list[Recording] | Recording:
    """Simulate conditions with one of the engines.

    Parameters
    ----------
    conditions : Condition or sequence of Condition
        The experiments. One condition in gives one Recording out.
    nthread : int, optional
        Threads of the MuJoCo engine (default: number of cores, at most one
        per condition); the other engines ignore it.
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` after each chunk.
    chunk_steps : int, optional
        Steps per rollout call of the MuJoCo engine (memory bound and progress
        granularity).
    engine : {"mujoco", "lti", "mjx"}
        ``mujoco``: MuJoCo's C rollout (the physics engine). ``lti``: the exact
        discrete map of the same update (:mod:`rig.engines.lti`), a verified
        shortcut for this linear model. ``mjx``: MuJoCo XLA (extra ``[mjx]``).

    Returns
    -------
    Recording or list of Recording
        One per condition, in order (a single Recording for a single Condition).

    Raises
    ------
    DivergenceError
        If a condition is unstable (MuJoCo's warning counters, a non-finite
        state, or |x| beyond ``DIVERGENCE_LIMIT_M``).
    ParameterError
        For an unknown engine or an unusable condition.

    Examples
    --------
    >>> import rig
    >>> cond = rig.Condition(rig.preset("plantaris"), rig.Load(ke=66 * 9.80665e-3 / 1e-3),
    ...                      rig.single_stimulus(duration_s=0.2))
    >>> rec = rig.simulate(cond)
    >>> round(float(rec.g_N.max()), 3) > 0
    True
    """
    if isinstance(conditions, Condition):
        return simulate([conditions], nthread=nthread, progress=progress,
                        chunk_steps=chunk_steps, engine=engine)[0]
    if isinstance(conditions, (str, bytes)) or not isinstance(conditions, Iterable):
        raise TypeError(f"conditions={conditions!r} is not a Condition or a sequence of them")
    conditions = list(conditions)
    check_engine(engine, nthread)
    for c in conditions:
        if not isinstance(c, Condition):
            raise TypeError(f"conditions holds {c!r}, not a Condition; allowed: a Condition "
                            "or a sequence of them (rig.Condition(muscle, load, stimulus))")
        check_variants(c, engine)
    mod_name, fn_name, hint = ENGINES[engine]
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ParameterError(f"engine = {engine!r} is not available ({exc}); "
                             + (f"install it with {hint}" if hint else "")) from None
    kwargs = {}
    if engine == "mujoco":
        kwargs = {"nthread": nthread}
        if chunk_steps is not None:
            kwargs["chunk_steps"] = chunk_steps
    try:
        return getattr(mod, fn_name)(conditions, progress=progress, **kwargs)
    except DivergenceError as exc:
        variants = [v for v in VARIANTS if any(v in c.nonlinearity.active for c in conditions)]
        if not variants or any(v in exc.arguments for v in variants):
            raise                                    # none on, or named already
        opts = ", ".join(variants)
        lost = {k: v for c in conditions for k, v in c.nonlinearity.sign_limits(c.muscle).items()}
        why = "".join(f"; {k} loses its force's sign from {v}" for k, v in lost.items())
        raise DivergenceError(f"{exc} (variants on: {opts}{why}; a term that loses its sign "
                              "runs the state away, a stiff one raises the nodes' accelerations "
                              "and frequencies: a smaller variant, or a smaller dt)",
                              arguments=(*variants, "dt")) from None


def simulate_one(condition: Condition, **kwargs) -> Recording:
    """Simulate a single condition (see :func:`simulate`)."""
    return simulate([condition], **kwargs)[0]

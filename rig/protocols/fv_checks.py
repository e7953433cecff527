"""Argument checks shared by the force-velocity protocols (ParameterError before work)."""

from __future__ import annotations

import math

import numpy as np

from rig.errors import ParameterError, check_range
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Muscle
from rig.protocols.trains import check_rate, pulse_count

__all__ = ["increasing_list", "checked_muscle", "checked_tetanus"]


def increasing_list(name: str, values, unit: str, *, low: float | None = None,
                    low_inclusive: bool = True, high: float | None = None) -> np.ndarray:
    """A non-empty, finite, strictly increasing 1-D list (ParameterError naming ``name``)."""
    try:
        v = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {values!r} is not a list of numbers in {unit}",
                             arguments=(name,)) from None
    rng = (f"{'>=' if low_inclusive else '>'} {low:g} {unit}" if low is not None else "finite") \
        + (f" and <= {high:g} {unit}" if high is not None else "")
    if v.ndim != 1 or v.size == 0:
        raise ParameterError(f"{name} = {values!r} is empty; allowed: one or more values in "
                             f"{unit}, strictly increasing, each {rng}", arguments=(name,))
    bad = [float(e) for e in v if not math.isfinite(e)
           or (low is not None and (e < low or (e == low and not low_inclusive)))
           or (high is not None and e > high)]
    if bad:
        raise ParameterError(f"{name} = {bad[0]:g} {unit} is out of range; allowed: each {rng}",
                             arguments=(name,))
    if np.any(np.diff(v) <= 0):
        raise ParameterError(f"{name} = {v.tolist()} {unit} is not strictly increasing; "
                             "allowed: strictly increasing values", arguments=(name,))
    return v


def checked_muscle(muscle, nonlinearity) -> Nonlinearity:
    """The muscle (TypeError if not one) and its variants (LINEAR for None)."""
    if not isinstance(muscle, Muscle):
        raise TypeError(f"muscle = {muscle!r} is not a Muscle (rig.preset(...) or rig.Muscle(...))")
    nl = LINEAR if nonlinearity is None else nonlinearity
    if not isinstance(nl, Nonlinearity):
        raise ParameterError(f"nonlinearity = {nonlinearity!r} is not a Nonlinearity; allowed: "
                             "rig.model.nonlinearity.Nonlinearity(...) or None",
                             arguments=("nonlinearity",))
    return nl


def checked_tetanus(rate_hz, train_duration_s, dt) -> tuple[float, float]:
    """A tetanus's rate (Hz, > 0, <= 1/dt) and duration (s), with >= 1 pulse."""
    f = check_rate("rate_hz", rate_hz, dt)
    T = check_range("train_duration_s", train_duration_s, "s")
    if pulse_count(f, T) < 1:
        raise ParameterError(f"rate_hz = {f:g} Hz for train_duration_s = {T:g} s gives no "
                             "pulse; allowed: rate_hz * train_duration_s >= 1",
                             arguments=("rate_hz", "train_duration_s"))
    return f, T

"""The periodic design's arguments (periods, realisations) checked before any work.

:func:`periodic_design` checks that both or neither are given and their range;
:func:`check_periodic_size` refuses, from the options alone, a record that
would not fit in memory. Used by :func:`rig.workflows.prepared.prepare_response`.
"""

from __future__ import annotations

import numbers

from rig.errors import ParameterError
from rig.workflows.trains import analysis_average_steps

__all__ = ["PERIODIC_MAX", "check_periodic_size", "periodic_design"]

#: Largest count of periods or realisations of the periodic design.
PERIODIC_MAX = 10_000


def periodic_design(periods, realisations, tail_s):
    """(periods, realisations) as ints, or None for neither; ParameterError otherwise."""
    if periods is None and realisations is None:
        return None
    if periods is None or realisations is None:
        given, missing = (("periods", "realisations") if realisations is None
                          else ("realisations", "periods"))
        raise ParameterError(f"{given} needs {missing} too (the periodic design takes both); "
                             "allowed: both integers >= 2, or neither",
                             arguments=("periods", "realisations"))
    if tail_s is not None:
        raise ParameterError(f"tail_s={tail_s!r} does not apply to the periodic design "
                             "(periods, realisations): one period follows the next with no "
                             "silent tail; allowed: leave tail_s out",
                             arguments=("tail_s", "periods", "realisations"))
    for n, v in (("periods", periods), ("realisations", realisations)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) \
                or not 2 <= v <= PERIODIC_MAX:
            raise ParameterError(f"{n}={v!r} is out of range; allowed: an integer >= 2 and "
                                 f"<= {PERIODIC_MAX}", arguments=(n,))
    return int(periods), int(realisations)


def check_periodic_size(periods: int, realisations: int, duration_s, dt: float,
                         rate_hz) -> None:
    """Refuse a periodic design whose record would not fit in memory, from the options alone.

    The record is ``realisations x (periods + 1) x duration_s`` (one transient
    period per realisation, rig.model.periodic); checked before the design is
    built, which for 10^8 periods alone takes a minute.
    """
    from rig.model.limits import MEMORY_FRACTION, available_memory_bytes, estimate_memory_bytes
    from rig.model.periodic import TRANSIENT_PERIODS
    try:
        T, rate = float(duration_s), max(float(rate_hz), 0.0)
    except (TypeError, ValueError):
        return                                   # the design's own checks name it
    if not (T > 0 and dt > 0):
        return
    record = realisations * (periods + TRANSIENT_PERIODS) * T
    avg = analysis_average_steps(dt)
    need = estimate_memory_bytes(record, dt, average_steps=avg, rate_hz=rate)
    have = available_memory_bytes() * MEMORY_FRACTION
    if need > have:
        raise ParameterError(
            f"periods = {periods}, realisations = {realisations} and duration_s = {T:g} s "
            f"make a record of realisations x (periods + {TRANSIENT_PERIODS}) x duration_s = "
            f"{record:g} s, which needs about {need / 2**30:.3g} GiB of memory, more than the "
            f"{have / 2**30:.3g} GiB this machine can give a run; allowed: realisations x "
            f"(periods + {TRANSIENT_PERIODS}) x duration_s <= {record * have / need:.4g} s "
            f"at this step (dt = {dt:g} s)",
            arguments=("periods", "realisations", "duration_s", "dt"))

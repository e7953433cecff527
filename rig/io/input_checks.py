"""The checks of an input's optional channels and layout, shared by every reader.

* :func:`checked_length` - a lever's length channel (one finite length per sample);
* :func:`block_averaging` - ``average_steps``: samples that are block means;
* :func:`periodic_design` - the periodic design's ``period_s``, ``periods``,
  ``realisation`` and ``experiment``.

Used by :class:`rig.io.input_recording.InputRecording` and the readers of
:mod:`rig.io.inputs`; each message starts with the input (``where``).
"""

from __future__ import annotations

import numpy as np

from rig.errors import ParameterError, check_range
from rig.io.checks import input_error

__all__ = ["block_averaging", "checked_length", "periodic_design"]


def checked_length(where, length_m, n_samples: int, label: str = "length_m", *,
                   at: str = "row", base: int = 1) -> np.ndarray:
    """A lever's length channel, checked: one finite length per sample, m.

    Parameters
    ----------
    where : str or os.PathLike
        The input, first in every message.
    length_m : array_like
        Whole-muscle length change per sample, m (lengthening positive).
    n_samples : int
        The force's samples: the channel must have as many.
    label, at, base
        How messages name the channel and count its samples (as
        rig.io.checks.checked_samples).

    Returns
    -------
    numpy.ndarray
        A float64 copy.

    Raises
    ------
    ParameterError
        ``{where}: ...``: not 1-D numbers, a length that differs from the
        force's, a NaN or infinite sample.
    """
    try:
        x = np.array(length_m, dtype=float)
    except (TypeError, ValueError):
        raise input_error(where, f"{label} is not an array of lengths in m",
                          arguments=(label,)) from None
    if x.ndim != 1 or x.size != n_samples:
        raise input_error(where, f"{label} has shape {x.shape}; allowed: one length in m per "
                                 f"force sample ({n_samples})", arguments=(label,))
    bad = ~np.isfinite(x)
    if bad.any():
        raise input_error(where, f"{label} has a NaN or infinite sample ({at} "
                                 f"{int(np.argmax(bad)) + base})", arguments=(label,))
    return x


def block_averaging(where, average_steps, interval_s: float) -> dict:
    """``average_steps`` and ``step_s`` of an input whose samples are block means, checked.

    The one convention of every path (a rig file, :meth:`InputRecording.from_arrays`,
    a lab CSV or NWB file with ``average_steps`` in its manifest table): each
    sample is the mean of ``average_steps`` sub-samples ``step_s = interval_s /
    average_steps`` apart, and stands for its block's centre
    (:meth:`InputRecording.layout`).

    Returns
    -------
    dict
        ``average_steps`` (int) and ``step_s`` (s; None for point samples).

    Raises
    ------
    ParameterError
        ``{where}: average_steps = ... is out of range; allowed: an integer >= 1``.
    """
    if (isinstance(average_steps, bool) or not isinstance(average_steps, (int, np.integer))
            or average_steps < 1):
        raise input_error(where, f"average_steps = {average_steps!r} is out of range; "
                                 "allowed: an integer >= 1 (1: point samples)",
                          arguments=("average_steps",))
    steps = int(average_steps)
    return {"average_steps": steps, "step_s": float(interval_s) / steps if steps > 1 else None}


def periodic_design(where, interval_s: float, n_samples: int, *, period_s=None, periods=None,
                    realisation=None, experiment=None, warnings=()) -> dict:
    """The periodic-design fields of one input, checked (empty when none is given).

    ``period_s`` (s, a whole number of samples) and ``periods`` (>= 2) go
    together, and the record must hold ``periods + 1`` periods (the first is
    the transient); ``realisation`` (>= 1) and ``experiment`` (a name) need them.
    A record longer than that is taken with a note added to ``warnings`` (the
    input's own, returned with the fields): the meter (rig.analysis.bla) leaves
    the samples after the last period out while the fits use them all, and a
    wrong ``period_s`` or ``periods`` reads so too.

    Raises
    ------
    ParameterError
        ``{where}: ...`` naming the key, its value and what is allowed.
    """
    if period_s is None and periods is None:
        if realisation is not None or experiment is not None:
            raise input_error(where, "realisation and experiment belong to the periodic "
                                     "design; give period_s and periods too")
        return {}
    if period_s is None or periods is None:
        raise input_error(where, "period_s and periods go together (the periodic design: one "
                                 "transient period, then periods periods of one train)")
    try:
        T = check_range("period_s", period_s, "s")
    except ParameterError as exc:
        raise input_error(where, str(exc)) from None
    n = int(round(T / interval_s))
    if n < 1 or abs(n * interval_s - T) > 1e-9 * T:
        raise input_error(where, f"period_s = {T:g} s is not a whole number of samples of "
                                 f"{interval_s:g} s")
    if isinstance(periods, bool) or not isinstance(periods, (int, np.integer)) or periods < 2:
        raise input_error(where, f"periods = {periods!r} is out of range; allowed: an integer "
                                 ">= 2 (the noise is their spread)")
    if n_samples < (periods + 1) * n:
        raise input_error(where, f"has {n_samples} samples; one transient period and "
                                 f"{periods} periods of {T:g} s need {(periods + 1) * n}")
    if realisation is not None and (isinstance(realisation, bool) or not isinstance(
            realisation, (int, np.integer)) or realisation < 1):
        raise input_error(where, f"realisation = {realisation!r} is out of range; allowed: an "
                                 "integer >= 1")
    if experiment is not None and (not isinstance(experiment, str) or not experiment):
        raise input_error(where, f"experiment = {experiment!r} must be a name (a string)")
    need = (periods + 1) * n
    notes = tuple(warnings)
    if n_samples > need:
        notes += (f"{where}: has {n_samples} samples, {n_samples - need} "
                  f"({(n_samples - need) * interval_s:g} s) after one transient period and "
                  f"{periods} periods of {T:g} s: the nonlinear-distortion meter leaves them "
                  "out, the fits use them; check period_s and periods",)
    return {"period_s": n * interval_s, "periods": int(periods),
            "realisation": None if realisation is None else int(realisation),
            "experiment": experiment, "warnings": notes}

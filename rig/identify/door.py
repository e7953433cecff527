"""The door of :func:`rig.identify.identify`: its arguments and inputs, checked before any work.

:func:`check_options` checks the keyword arguments (a caller that reads its
inputs later, the command or a sweep, calls it first with the same ones);
:func:`as_input` turns one input into an :class:`~rig.io.input_recording.InputRecording`
(a rig Recording converted) and :func:`as_inputs` the list, refusing what
cannot be identified from (rig.io.identifiable) and realisations of a periodic
experiment that are not distinct (rig.identify.adequacy.linearity); lever
recordings (a length channel) pass :func:`check_lever_inputs` instead.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np

from rig.errors import ParameterError, check_range
from rig.identify.adequacy.linearity import LINEAR_BANDS, check_realisations
from rig.identify.fixed import check_fix
from rig.io.identifiable import check_for_identify
from rig.io.input_recording import InputRecording, from_rig_recording
from rig.io.recording import Recording

__all__ = ["ALLOWED_METHODS", "DEFAULT_F_MAX_HZ", "MAX_DELAY_S", "SYSID_NEEDS_DELAY", "as_input",
           "as_inputs", "check_lever_inputs", "check_options"]

#: Upper edge of the frequency method's band, Hz (and of the spectrum).
DEFAULT_F_MAX_HZ = 100.0
#: Largest delay accepted as given, s.
MAX_DELAY_S = 1.0
#: What ``method`` may be: "freq" or "time", "both" (the two) or "sysid" (freq's answer as
#: the start of mujoco.sysid's fit).
ALLOWED_METHODS = ("freq", "time", "both", "sysid")
#: The one refusal of sysid without a given delay (mujoco.sysid fits no delay).
SYSID_NEEDS_DELAY = ('method="sysid" needs a given delay= (e.g. delay=0 or delay=1.5e-3, in '
                     's); allowed with delay="auto": method="freq", "time" or "both"')


def as_input(item, index: int = 0) -> InputRecording:
    """An input to identify from: an InputRecording as it is, a rig Recording converted.

    A :class:`rig.Recording` (a simulation) becomes what ``rig identify`` makes
    of its file (:func:`rig.io.inputs.load_inputs`): the transducer force
    ``g_N``, its stimuli and load, the block averaging of its samples
    (``average_steps``, ``dt_s``) and its periodic layout, by the same
    :func:`rig.io.input_recording.from_rig_recording`; its muscle is kept as ``truth``
    and never read by a fit. It is named by its condition's name, else
    ``"recording <index>"``. A lever protocol's run (meta ``lever``) keeps its
    imposed length (a lever recording; no stimuli allowed).

    Raises
    ------
    ParameterError
        Anything else, or a recording under ke = 0 (no transducer force) or
        without stimuli.

    Examples
    --------
    >>> import rig
    >>> cond = rig.Condition(rig.preset("plantaris"), rig.Load.isometric(),
    ...                      rig.poisson_train(20.0, 1.0, seed=0), average_steps=50)
    >>> inp = as_input(rig.simulate(cond, engine="lti"))
    >>> inp.source, inp.sample_interval_s, inp.average_steps
    ('rig', 0.001, 50)
    """
    if isinstance(item, InputRecording):
        return item
    if not isinstance(item, Recording):
        raise ParameterError(f"inputs[{index}] is a {type(item).__name__}; allowed: "
                             "rig.InputRecording (rig.identify.load_inputs, "
                             "InputRecording.from_arrays) or rig.Recording")
    meta = dict(item.meta)
    name = str(meta.get("name") or f"recording {index}")
    if isinstance(meta.get("lever"), dict):          # a lever's run: stimuli may be none
        return from_rig_recording(item, name)
    if item.load.ke == 0.0:
        raise ParameterError(f"{name}: was recorded with ke = 0 N/m: no transducer force to "
                             "identify from")
    if item.stimulus_times_s.size == 0:
        raise ParameterError(f"{name}: has no stimuli")
    return from_rig_recording(item, name)


def check_options(*, method: str = "freq", delay="auto", fix: dict | None = None,
                  seed: int = 0, nthread: int | None = None, progress=None,
                  f_max_hz: float = DEFAULT_F_MAX_HZ, linear_band: str = "full",
                  allow_misfit: bool = False) -> dict:
    """Check :func:`identify`'s keyword arguments (all but the inputs) before any work.

    :func:`identify` calls it first; a caller that reads its inputs later (the
    command, a sweep checking its cells up front) may call it earlier with the
    same arguments.

    Returns
    -------
    dict
        The held parameters, name -> SI value (:func:`rig.identify.fixed.check_fix`).

    Raises
    ------
    ParameterError
        Naming the argument: an unknown ``method``, ``delay`` not ``"auto"`` nor
        0 <= delay < 1 s, ``method="sysid"`` with ``delay="auto"`` (mujoco.sysid
        does not fit a delay), a bad ``fix``, ``seed``, ``nthread``,
        ``f_max_hz``, ``progress`` or ``linear_band``, an ``allow_misfit`` that is not True or False.

    Examples
    --------
    >>> check_options(method="sysid", delay="auto")
    Traceback (most recent call last):
    ...
    rig.errors.ParameterError: method="sysid" needs a given delay= (e.g. delay=0 ...
    """
    if method not in ALLOWED_METHODS:
        raise ParameterError(f"method = {method!r} is not allowed; allowed: "
                             + ", ".join(repr(m) for m in ALLOWED_METHODS))
    if isinstance(delay, str):
        if delay != "auto":
            raise ParameterError(f"delay = {delay!r} is not allowed; allowed: 'auto' or a "
                                 "delay in s")
        if method == "sysid":
            raise ParameterError(SYSID_NEEDS_DELAY)
    else:
        try:
            d = float(delay)
        except (TypeError, ValueError):
            raise ParameterError(f"delay = {delay!r} is not a number; allowed: 'auto' or "
                                 "0 <= delay < 1 s") from None
        if not (0.0 <= d < MAX_DELAY_S):
            raise ParameterError(f"delay = {d:g} s is out of range; allowed: 0 <= delay < "
                                 f"{MAX_DELAY_S:g} s")
    fix = check_fix(fix)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed = {seed!r} is out of range; allowed: an integer >= 0")
    if nthread is not None and (isinstance(nthread, bool)
                                or not isinstance(nthread, (int, np.integer)) or nthread < 1):
        raise ParameterError(f"nthread = {nthread!r} is out of range; allowed: an integer "
                             ">= 1")
    if linear_band not in LINEAR_BANDS:
        raise ParameterError(f"linear_band = {linear_band!r} is not allowed; allowed: "
                             + ", ".join(repr(b) for b in LINEAR_BANDS))
    if isinstance(f_max_hz, bool):
        raise ParameterError(f"f_max_hz = {f_max_hz!r} is not a number; allowed: > 0 and "
                             "finite Hz", arguments=("f_max_hz",))
    check_range("f_max_hz", f_max_hz, "Hz")
    if progress is not None and not callable(progress):
        raise ParameterError(f"progress = {progress!r} is not callable; allowed: None or a "
                             "function progress(done, total)", arguments=("progress",))
    if not isinstance(allow_misfit, (bool, np.bool_)):   # "no" is truthy: never guess
        raise ParameterError(f"allow_misfit = {allow_misfit!r} is not allowed; allowed: True "
                             "or False", arguments=("allow_misfit",))
    return fix


def as_inputs(inputs) -> list:
    """:func:`identify`'s inputs as a checked list of InputRecording (:func:`as_input` each).

    Raises
    ------
    ParameterError
        ``inputs`` not a recording nor a list of them (a path: read it with
        :func:`rig.identify.load_inputs`), an empty list, or what
        :func:`rig.io.identifiable.check_for_identify` and
        :func:`rig.identify.adequacy.linearity.check_realisations` refuse.
    """
    if isinstance(inputs, (InputRecording, Recording)):
        inputs = [inputs]
    if isinstance(inputs, (str, os.PathLike)):
        raise ParameterError(f"inputs = {str(inputs)!r} is a path; read files with "
                             "rig.identify.load_inputs([...]) and pass what it returns",
                             arguments=("inputs",))
    if not isinstance(inputs, Iterable):
        raise ParameterError(f"inputs = {inputs!r} is of type {type(inputs).__name__}; allowed: a "
                             "list of InputRecording (rig.identify.load_inputs, "
                             "InputRecording.from_arrays) or Recording", arguments=("inputs",))
    inputs = [as_input(r, i) for i, r in enumerate(inputs)]
    if not inputs:
        raise ParameterError("inputs must be a non-empty list of InputRecording "
                             "(rig.identify.load_inputs) or Recording")
    if any(r.is_lever for r in inputs):
        check_lever_inputs(inputs)
        loads = [r for r in inputs if not r.is_lever]
        if loads:                   # a load's recordings beside them: their own checks
            check_for_identify(loads)
        return inputs
    check_for_identify(inputs)      # something to identify from, and each recording once
    check_realisations(inputs)      # and each realisation of a periodic experiment once
    return inputs


def check_lever_inputs(inputs) -> None:
    """Lever recordings (length imposed): a force that varies, each recording once.

    What they can identify is rig.identify.lever.design's (regime_of, refusing
    a held length without stimuli); here, before it, the checks of every
    input: a constant force (nothing answers the inputs), and one recording
    given twice (its noise counted twice would narrow the intervals by sqrt(2)).

    Raises
    ------
    ParameterError
        Naming the input.
    """
    seen = []
    for rec in inputs:
        f = np.asarray(rec.g_N, dtype=float)
        if not np.ptp(f) > 0:
            raise ParameterError(f"{rec.file}: the force is constant ({f[0]:g} N): nothing "
                                 "to identify from", arguments=("inputs",))
        for other, of in seen:
            if of.shape == f.shape and np.array_equal(of, f):
                raise ParameterError(f"{rec.file}: holds the same samples as {other.file}: "
                                     "the fit takes each recording as independent; give each "
                                     "recording once", arguments=("inputs",))
        seen.append((rec, f))

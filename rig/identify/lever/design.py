"""What a set of lever recordings can identify, and what is refused before any work.

With the length x imposed and stimuli u, F = Hx X + Hu U (rig.theory.lever):

* a length that varies, no stimuli anywhere: Hx = ki (B s + kp)/(B s + kp + ki)
  alone, so ki, kp and B (regime ``"passive"``); C and beta never enter the
  force (null, with that reason);
* stimuli, the length held in every recording: Hu = (ki C/B)/((s + alpha)(s + beta))
  alone (the isometric twitch, Eq. 8 as ke -> inf), symmetric in its rates:
  the unordered pair {alpha, beta} (alpha = (kp + ki)/B, Eq. 11) and the gain
  ki C/B only (regime ``"isometric"``); each of the five is null with that reason;
* a length that varies and stimuli (in one recording or across several of one
  preparation): Hx gives ki, kp, B, so alpha; Hu's two rates are then told
  apart and C follows from its gain: all five (regime ``"five"``).

A length is held when its peak-to-peak is below :data:`LENGTH_HELD_M`: a
real lever in length control yields a little to the force (workloopR's
tetanus.ddf: 0.084 mm under 2.5 N), and that yield, which follows the force,
is no input; a held recording is modelled at x = 0 (rig.identify.lever.model).

The delay (:func:`delays_of`): the stimuli act d after their times
(electromechanical delay). ``delay="auto"`` fits one d per recording with
stimuli and the closed-form model (a nuisance parameter with its interval);
a number holds it for those. A rig recording sampled every step keeps its
stepped model and d = 0 under "auto" (stimuli, length and force on the
engine's one clock); given a nonzero delay it is fitted by the closed form.
A load's recording beside lever ones takes no delay (below).

Lever and load recordings (a spring, a mass, the clamp: the force answers
the stimuli through Eq. 7) of one muscle are fitted jointly, sharing the five
parameters, where a lever recording's length varies (it gives ki, kp, B; the
loads' stimuli then give C and beta): regime ``"five"``. A load's recording is
taken from rest, with no delay and the transducer's sign +1 (the lever path
fits neither; a delay or an inverted transducer reads as a lack of fit).

Refused (ParameterError, the CLI's exit 2): nothing to identify from (no
length variation and no stimuli), a recording without 3 samples, lever and
load recordings mixed where no lever recording's length varies (the loads
alone are rig.identify's own case: give them without the lever recordings),
``fix`` or ``method="sysid"`` on lever recordings (not built).
"""

from __future__ import annotations

import numpy as np

from rig.errors import ParameterError
from rig.identify.lever.model import LeverData
from rig.identify.stepped import eligible

__all__ = ["LENGTH_HELD_M", "as_lever_data", "check_delay", "check_lever_options", "delays_of",
           "regime_of"]

#: A length channel whose peak-to-peak is below this is held, m (0.1 mm: above the yield of
#: workloopR's lever under its tetanus, 0.084 mm at 2.5 N, and its twitch's 0.024 mm; below
#: the project's smallest imposed perturbation, 0.05 mm rms, about 0.25 mm peak to peak).
LENGTH_HELD_M = 1e-4
#: Largest delay taken, s (rig.identify.door's).
MAX_DELAY_S = 1.0
#: Integrators whose lever update rig.theory.lever_map writes down.
_MAPPED = ("implicitfast", "implicit")


def _varies(rec) -> bool:
    return float(np.ptp(rec.length_m)) >= LENGTH_HELD_M


def regime_of(inputs) -> str:
    """``"five"``, ``"passive"`` or ``"isometric"`` for checked lever inputs (module doc).

    Raises
    ------
    ParameterError
        No recording's length varies and none has stimuli.
    """
    moves = any(r.is_lever and _varies(r) for r in inputs)
    stimulated = any(np.size(r.stimulus_times_s) for r in inputs)
    if moves and stimulated:
        return "five"
    if moves:
        return "passive"
    if stimulated:
        return "isometric"
    names = ", ".join(r.file for r in inputs)
    raise ParameterError(f"{names}: the length is held (peak to peak below "
                         f"{LENGTH_HELD_M:g} m) and there are no stimuli: nothing to identify "
                         "from; allowed: a length that varies (ki, kp, B), stimuli (the "
                         "isometric rates and gain), or both (all five)",
                         arguments=("inputs",))


def check_lever_options(inputs, *, method: str, fix: dict) -> None:
    """Refuse what the lever path does not do, before any work (module doc).

    Raises
    ------
    ParameterError
        A mix of lever and load recordings, ``method="sysid"``, a held
        parameter (``fix``).
    """
    lever = [r.file for r in inputs if r.is_lever]
    loads = [r.file for r in inputs if not r.is_lever]
    if loads and not any(_varies(r) for r in inputs if r.is_lever):
        raise ParameterError(f"{lever[0]} is a lever recording whose length is held and "
                             f"{loads[0]} a load's: their joint fit needs a lever recording "
                             "whose length varies (it gives ki, kp, B); give the load "
                             "recordings without the held lever ones", arguments=("inputs",))
    if method == "sysid":
        raise ParameterError('method="sysid" is not built for lever recordings; allowed: '
                             '"time" (the lever\'s time method; "freq" runs it too; "both" '
                             'adds the frequency method as a check)', arguments=("method",))
    if fix:
        raise ParameterError(f"fix = {sorted(fix)} is not built for lever recordings; the "
                             "lever's time method fits what the recordings identify",
                             arguments=("fix",))
    for r in inputs:
        if r.n_samples < 3:
            raise ParameterError(f"{r.file}: has {r.n_samples} samples; the lever's fit "
                                 "needs at least 3", arguments=("inputs",))


def check_delay(delay):
    """``"auto"`` or a delay in s (0 <= d < :data:`MAX_DELAY_S`), as a float.

    Raises
    ------
    ParameterError
        Naming ``delay``.
    """
    if isinstance(delay, str):
        if delay == "auto":
            return delay
        raise ParameterError(f"delay = {delay!r} is not allowed; allowed: 'auto' or a delay "
                             "in s", arguments=("delay",))
    try:
        d = float(delay)
    except (TypeError, ValueError):
        raise ParameterError(f"delay = {delay!r} is not a number; allowed: 'auto' or 0 <= "
                             f"delay < {MAX_DELAY_S:g} s", arguments=("delay",)) from None
    if not 0.0 <= d < MAX_DELAY_S:
        raise ParameterError(f"delay = {d:g} s is out of range; allowed: 'auto' or 0 <= delay "
                             f"< {MAX_DELAY_S:g} s", arguments=("delay",))
    return d


def delays_of(datas, delay) -> list:
    """Per recording: None (the delay fitted) or the delay held, s (module doc)."""
    out = []
    for d in datas:
        if d.sampling != "closed" or not d.stimulus_times_s.size:
            out.append(0.0)
        else:
            out.append(None if delay == "auto" else float(delay))
    return out


def as_lever_data(rec, delay="auto") -> LeverData:
    """The fit's view of one InputRecording: the stepped model for a rig lever recording.

    A rig lever recording sampled every step (``average_steps`` 1, ``dt_s`` the
    sample interval, an integrator rig.theory.lever_map covers) gets MuJoCo's
    lever map (``"stepped"``); every other lever recording the closed form; a
    load's recording Eq. (7) at its samples (``"load"``). A given nonzero
    ``delay`` takes a rig recording to the closed form (its stimuli off the
    step grid). ``held``: the length's peak-to-peak below :data:`LENGTH_HELD_M`.
    """
    t = np.arange(rec.n_samples) * rec.sample_interval_s
    if not rec.is_lever:
        return LeverData(name=rec.file, t_s=t, x_m=np.zeros(rec.n_samples),
                         force_N=np.asarray(rec.g_N, dtype=float),
                         stimulus_times_s=np.sort(np.asarray(rec.stimulus_times_s,
                                                             dtype=float)),
                         sampling="load", load=rec.load, layout=rec.layout()[0],
                         rig_recording=rec if eligible(rec) is None else None)
    meta = rec.meta or {}
    integrator = str(meta.get("integrator", "implicitfast"))
    stepped = (rec.source == "rig" and rec.average_steps == 1 and rec.step_s is not None
               and abs(rec.step_s - rec.sample_interval_s) <= 1e-9 * rec.sample_interval_s
               and integrator in _MAPPED and (delay == "auto" or float(delay) == 0.0))
    return LeverData(name=rec.file, t_s=t, x_m=np.asarray(rec.length_m, dtype=float),
                     force_N=np.asarray(rec.g_N, dtype=float),
                     stimulus_times_s=np.sort(np.asarray(rec.stimulus_times_s, dtype=float)),
                     sampling="stepped" if stepped else "closed",
                     step_s=float(rec.step_s) if stepped else None, integrator=integrator,
                     held=not _varies(rec))

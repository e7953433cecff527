"""The options of ``rig protocol NAME``: lengths, percents and comma lists, read before any work.

Each protocol's options take the rig's units with suffixes, as the other
commands' do (:mod:`rig.cli.options`): a bare frequency or rate is in Hz
(``28``, ``28Hz``, ``28/s``), a time in s, a length in mm (``0.5``,
``0.5mm``, or SI ``5e-4m``: the lab's unit, as its lever writes it), a
velocity in mm/s (or ``m/s``), and a percent needs its ``%`` sign (``10%``:
the rig's one rule, so that 0.5 cannot mean 50 %). Lists are comma-separated
(``--rates 10,20,50``), each item read as one value of the option.

Only the form of each value is checked here (a number, its unit, > 0 where
no other value makes sense); the ranges that depend on the program (a
stimulus offset past its cycle, a rate above the step rate, an amplitude past
a variant's sign-preserving range) are the library's
(:mod:`rig.protocols`), whose messages :data:`PYTHON_FLAGS` turns into the
flags typed, in the units typed (:data:`rig.cli.messages.LAB_UNITS`: a length
the library gives in m is said in mm).

``rig protocol --from FILE.ddf`` (no NAME) has its options on ``rig protocol``
itself (:func:`add_from`); each marks itself typed there, so that a NAME's
option typed before NAME is refused rather than silently replaced by the
NAME's default.
"""

from __future__ import annotations

import argparse
import math
import re

from rig.errors import ParameterError
from rig.model.units import parse_quantity

#: The library's argument -> the flags of ``rig protocol NAME`` it may be (the first one
#: the protocol has is used in its messages).
PYTHON_FLAGS = {
    "cycle_frequency_hz": ("--cycle-frequency",), "amplitude_m": ("--amplitude",),
    "cycles": ("--cycles",), "stim_offset_s": ("--stim-offset",), "phase_pct": ("--phase",),
    "stim_rate_hz": ("--stim-rate",), "pulses": ("--pulses",), "rate_hz": ("--rate",),
    "rates_hz": ("--rates",), "train_duration_s": ("--train-duration",),
    "rising": ("--rising",), "relaxing": ("--relaxing",), "tail_s": ("--tail",),
    "dt": ("--dt",), "integrator": ("--integrator",), "engine": ("--engine",),
    "nthread": ("--threads",), "duration_s": ("--train-duration", "--duration"),
    "velocities_m_per_s": ("--velocities",), "velocity_m_per_s": ("--velocities",),
    "crossing_time_s": ("--crossing-time",),
    "ramp_start_s": ("--ramp-start",), "forces_N": ("--forces",), "fractions": ("--forces",),
    "release_time_s": ("--release-time",), "lever_inertia_kg": ("--lever-inertia",),
    "rms_m": ("--rms",), "band_hz": ("--band",), "seed": ("--seed",), "active": ("--active",),
    "period_s": ("--period",), "lever_bandwidth_hz": ("--lever-bandwidth",),
}

#: The protocols where the lever's bandwidth has nothing to act on, and why.
NO_BANDWIDTH = {
    "tetanus": "it runs on the isometric model (x held at 0 exactly): a servo holding a "
               "constant length gives that length, so the option would change nothing",
    "force-frequency": "it runs on the isometric model (x held at 0 exactly): a servo holding "
                       "a constant length gives that length, so the option would change nothing",
    "isotonic": "it holds a constant length, then switches the lever to force control, whose "
                "own dynamics are its inertia (--lever-inertia), not a length servo's bandwidth",
}

#: A number and what follows it (the unit), as typed.
_NUMBER = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?inf(?:inity)?|"
                     r"[+-]?nan)\s*(.*?)\s*$", re.IGNORECASE)
#: Length suffixes -> metres per unit (a bare number is in mm).
_LENGTH = {"": 1e-3, "mm": 1e-3, "m": 1.0}


def typed(args, option: str) -> str:
    """The text typed for ``option`` (``--cycle-frequency`` -> ``args.cycle_frequency``)."""
    return getattr(args, option.lstrip("-").replace("-", "_"))


def _positive(option: str, text: str, value: float, unit: str, *, zero: bool = False) -> float:
    if not math.isfinite(value) or value < 0 or (value == 0 and not zero):
        raise ParameterError(f"{option} = {text!r} is out of range; allowed: "
                             f"{'>=' if zero else '>'} 0 {unit} (finite)")
    return value


def length_m(option: str, text: str) -> float:
    """A length in m from mm (bare or ``mm``) or SI ``m``; > 0 and finite.

    >>> length_m("--amplitude", "0.5"), length_m("--amplitude", "5e-4m")
    (0.0005, 0.0005)
    """
    m = _NUMBER.match(str(text))
    unit = m.group(2).lower() if m else None
    if not m or not str(text).strip() or unit not in _LENGTH:
        raise ParameterError(f"{option} = {str(text)!r} is not a length; give a bare number or "
                             "an 'mm' suffix in mm, or an SI suffix 'm'")
    return _positive(option, str(text), float(m.group(1)) * _LENGTH[unit], "mm")


def quantity(option: str, text: str, kind: str, *, zero: bool = False) -> float:
    """A value of a :mod:`rig.model.units` kind in SI (``rate``: Hz; ``time``: s); > 0, finite."""
    v = parse_quantity(text, kind, name=option)
    return _positive(option, str(text), v, {"rate": "Hz", "time": "s",
                                             "velocity": "mm/s"}.get(kind, kind), zero=zero)


def add_lever_bandwidth(g) -> None:
    """``--lever-bandwidth HZ`` on a group (length-mode protocols and ``--from``)."""
    g.add_argument("--lever-bandwidth", default=None, metavar="HZ",
                   help="the lever's servo bandwidth f_c (-3 dB) in length mode, Hz: a "
                        "critically damped follower of the commanded length (a model; "
                        "<= 1/(10 dt)); default: the ideal lever, exact tracking")


def lever_bandwidth_hz(args, name: str | None = None):
    """``--lever-bandwidth`` in Hz (None when left out), refused where it does not apply.

    ``name``: the protocol (``rig protocol NAME``; None for ``--from``). Its
    range against the step (<= 1/(10 dt)) is the library's
    (:func:`rig.protocols.lever_servo.check_bandwidth`).
    """
    text = getattr(args, "lever_bandwidth", None)
    if text is None:
        return None
    if name in NO_BANDWIDTH:
        raise ParameterError(f"--lever-bandwidth = {str(text)!r} (Hz) does not apply to rig "
                             f"protocol {name}: {NO_BANDWIDTH[name]}; allowed: leave it out, or "
                             "use it with workloop, isovelocity, impedance or --from")
    return quantity("--lever-bandwidth", text, "rate")


def percent(option: str, text: str) -> float:
    """A percent typed with its sign (``15%``) as the number of percent (15.0)."""
    t = str(text).strip()
    if not t.endswith("%"):
        raise ParameterError(f"{option} = {str(text)!r} needs a percent sign (e.g. '15%'); a "
                             "bare number is refused so that 0.5 cannot mean 50 %")
    try:
        v = float(t[:-1])
    except ValueError:
        raise ParameterError(f"{option} = {str(text)!r} is not a percent; give a number "
                             "followed by '%'") from None
    if not math.isfinite(v):
        raise ParameterError(f"{option} = {str(text)!r} is not a finite percent")
    return v


def integer(option: str, text: str, *, low: int) -> int:
    """An integer >= ``low``."""
    try:
        v = int(str(text).strip())
    except (TypeError, ValueError):
        raise ParameterError(f"{option} = {str(text)!r} is not an integer; allowed: an integer "
                             f">= {low}") from None
    if v < low:
        raise ParameterError(f"{option} = {str(text)!r} is out of range; allowed: an integer "
                             f">= {low}")
    return v


def items(option: str, text: str) -> list[str]:
    """The comma-separated items of a list option; an empty list or item is refused."""
    parts = [p.strip() for p in str(text).split(",")]
    if not str(text).strip() or any(p == "" for p in parts):
        raise ParameterError(f"{option} = {str(text)!r} is an empty list or has an empty item; "
                             "allowed: comma-separated values (e.g. 10,20,50)")
    return parts


def rates_list(option: str, text: str) -> list[float]:
    """A comma list of rates, Hz, each > 0 (the order and the step rate: the library's)."""
    return [quantity(option, p, "rate") for p in items(option, text)]


def velocity_list(option: str, text: str) -> list[float]:
    """A comma list of velocities, m/s, from mm/s (bare or ``mm/s``) or ``m/s``; any sign."""
    out = []
    for p in items(option, text):
        v = parse_quantity(p, "velocity", name=option)
        if not math.isfinite(v):
            raise ParameterError(f"{option} = {p!r} is not finite; allowed: finite velocities "
                                 "in mm/s (shortening negative)")
        out.append(v)
    return out


#: Force suffixes -> N per unit (a unit is needed: a bare number is refused).
_FORCE = {"mn": 1e-3, "n": 1.0, "g": 9.80665e-3}


def forces_list(option: str, text: str) -> tuple[str, list[float]]:
    """A comma list of forces: ``("forces_N", [N ...])`` or, all in %, ``("fractions", [...])``.

    Each item needs its unit (``500mN``, ``0.5N``, ``50g`` weight, or ``40%`` of the
    isometric force): a bare number is refused, since the rig's bare force is g
    weight and the lab's is mN. Mixing % with forces is refused.
    """
    forces, fractions = [], []
    for p in items(option, text):
        if p.endswith("%"):
            v = percent(option, p)
            if not 0.0 <= v <= 100.0:
                raise ParameterError(f"{option} = {p!r} is out of range; allowed: 0% to 100% "
                                     "of the isometric force at the release")
            fractions.append(v / 100.0)
            continue
        m = _NUMBER.match(p)
        unit = m.group(2).lower() if m else None
        if not m or unit not in _FORCE:
            raise ParameterError(f"{option} = {p!r} needs a unit; allowed: a force with 'mN', "
                                 "'N' or 'g' (weight), or a percent of the isometric force "
                                 "('40%')")
        forces.append(float(m.group(1)) * _FORCE[unit])
    if forces and fractions:
        raise ParameterError(f"{option} = {str(text)!r} mixes forces and percents; allowed: "
                             "all forces (mN, N, g) or all percents")
    return ("forces_N", forces) if forces else ("fractions", fractions)


def band(option: str, text: str) -> tuple[float, float]:
    """Two frequencies, Hz, ``LOW,HIGH`` (their range against the step: the library's)."""
    parts = items(option, text)
    if len(parts) != 2:
        raise ParameterError(f"{option} = {str(text)!r} is not two frequencies; allowed: "
                             "LOW,HIGH in Hz with 0 < LOW < HIGH (e.g. 1,100)")
    low, high = (quantity(option, p, "rate") for p in parts)
    if not low < high:
        raise ParameterError(f"{option} = {str(text)!r} is not increasing; allowed: LOW,HIGH "
                             "in Hz with 0 < LOW < HIGH")
    return low, high


def percent_list(option: str, text: str) -> list[float]:
    """A comma list of percents, each with its sign (``10%,90%``)."""
    return [percent(option, p) for p in items(option, text)]


# --------------------------------------------------------------------------- --from FILE.ddf

class _Typed(argparse.Action):
    """Marks an option typed on ``rig protocol`` itself (before any NAME), then stores it."""

    def __init__(self, *a, inner=None, **kw):
        super().__init__(*a, **kw)
        self.inner = inner

    def __call__(self, parser, namespace, values, option_string=None):
        namespace.parent_typed = [*(getattr(namespace, "parent_typed", None) or []), option_string]
        self.inner(parser, namespace, values, option_string)


def add_from(p) -> None:
    """``--from FILE.ddf`` and its options on ``rig protocol`` itself (no NAME)."""
    from rig.cli import options as o
    first = len(p._actions)
    g = p.add_argument_group("replay a lab's trial (no NAME): rig protocol --from FILE.ddf")
    g.add_argument("--from", dest="from_file", metavar="FILE.ddf", default=None,
                   help="run the file's protocol array (twitch, trains, tetanus, sine-wave "
                        "length) on the virtual muscle, on the file's own samples")
    o.add_muscle_options(p)
    h = p.add_argument_group("replay: simulation and output")
    h.add_argument("--dt", default=None, metavar="SECONDS",
                   help="timestep, s, dividing the file's 1/fs (default: the largest 1/(m fs) "
                        "<= 2e-5 s)")
    h.add_argument("--integrator", default="implicitfast", choices=["implicitfast", "implicit"],
                   help="MuJoCo integrator of the lever (default implicitfast)")
    h.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    h.add_argument("--out", metavar="DIR",
                   help="write replay.ddf, protocol.json and protocol.png here")
    h.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_lever_bandwidth(h)
    for a in p._actions[first:]:
        if a.option_strings and a.dest != "help":
            w = _Typed(a.option_strings, a.dest, nargs=0 if a.nargs == 0 else None,
                       inner=a, default=a.default, help=a.help, metavar=a.metavar,
                       choices=a.choices)
            for s in a.option_strings:
                p._option_string_actions[s] = w


def replay_kwargs(args) -> dict:
    """The parsed options of ``--from`` as :func:`rig.protocols.replay.replay`'s keywords."""
    from rig.cli import options as o
    nl = o.nonlinearity_from_args(args)
    return {"muscle": o.muscle_from_args(args), "nonlinearity": None if nl.is_linear else nl,
            "dt": None if args.dt is None else o.DT.parse(args.dt),
            "integrator": args.integrator, "lever_bandwidth_hz": lever_bandwidth_hz(args)}

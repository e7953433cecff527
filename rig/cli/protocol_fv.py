"""``rig protocol isovelocity | isotonic | impedance``: their options and library arguments.

The force-velocity protocols and the impedance (issue 22) on the lever:
``rig.protocols.isovelocity``, ``isotonic`` and ``impedance``. Options take the
rig's units with suffixes (:mod:`rig.cli.protocol_options`): velocities in
mm/s (shortening negative), forces with their unit (``500mN``, ``0.5N``,
``50g``) or in % of the isometric force at the release, the perturbation's
rms in mm, its band in Hz (``1,100``). The ranges that depend on the program
(a ramp past the lever's range, a clamp above the isometric force, a band
above the step rate) are the library's; its messages, in m, m/s and N, come
out in the units typed (the flag's value as typed, the rest in mm, mm/s, mN:
:data:`rig.cli.messages.LAB_UNITS`).
"""

from __future__ import annotations

from rig.cli import options as o
from rig.cli import protocol_options as po

#: Defaults: a 100 Hz tetanus of 0.3 s (the isometric protocols' own), ramps through L0.
RATE, TRAIN_DURATION = "100", "0.3"
VELOCITIES = "-20,-10,0,10"
FORCES, RELEASE_TIME = "20%,40%,60%,80%", "0.25"
RMS, BAND, DURATION, PERIOD = "0.05", "1,100", "4", "1"


def _tetanus_options(g) -> None:
    g.add_argument("--rate", default=RATE, metavar="HZ",
                   help=f"stimulus rate, Hz (<= 1/dt; default {RATE})")
    g.add_argument("--train-duration", default=TRAIN_DURATION, metavar="SECONDS",
                   help=f"the tetanus's duration T, s, from t = 0 (default {TRAIN_DURATION})")


def add_isovelocity(q) -> None:
    g = q.add_argument_group("isovelocity: ramps x = v (t - t_c) through L0 during a tetanus")
    g.add_argument("--velocities", default=VELOCITIES, metavar="MM_PER_S,...",
                   help="ramp velocities, mm/s (or 'm/s'), shortening negative, increasing "
                        f"(default {VELOCITIES})")
    _tetanus_options(g)
    g.add_argument("--crossing-time", default=None, metavar="SECONDS",
                   help="t_c, when each ramp crosses L0, s, on the step grid (default 0.9 T)")
    g.add_argument("--ramp-start", default=None, metavar="SECONDS",
                   help="t_a < t_c, the ramps' start, s (default t_c - 5/alpha_iso, >= 0)")


def add_isotonic(q) -> None:
    g = q.add_argument_group("isotonic: quick release from an isometric tetanus to a force clamp")
    g.add_argument("--forces", default=FORCES, metavar="FORCES",
                   help="clamps, increasing: each with its unit (500mN, 0.5N, 50g) or all in "
                        "%% of the isometric force at the release (default "
                        f"{FORCES.replace('%', '%%')})")
    _tetanus_options(g)
    g.add_argument("--release-time", default=RELEASE_TIME, metavar="SECONDS",
                   help=f"t_r, the release, s (default {RELEASE_TIME})")
    g.add_argument("--lever-inertia", default=None, metavar="MASS",
                   help="the lever's moving mass in force mode (grams, or kg; default: the "
                        "ideal lever, the node mass ki dt^2)")


def add_impedance(q) -> None:
    g = q.add_argument_group("impedance: a small random-phase multisine length perturbation")
    g.add_argument("--rms", default=RMS, metavar="MM",
                   help=f"the perturbation's rms, mm (or SI 'm'; default {RMS})")
    g.add_argument("--band", default=BAND, metavar="LOW,HIGH",
                   help=f"excited band, Hz (default {BAND})")
    g.add_argument("--duration", default=DURATION, metavar="SECONDS",
                   help=f"analysed record, s: a whole number >= 2 of periods (default {DURATION})")
    g.add_argument("--period", default=PERIOD, metavar="SECONDS",
                   help=f"the multisine's period, s: the frequency resolution (default {PERIOD})")
    g.add_argument("--active", action="store_true",
                   help="during a tetanus at --rate all through (default: at rest)")
    g.add_argument("--rate", default=None, metavar="HZ",
                   help="with --active the tetanus's rate, else a Poisson train's mean rate "
                        "(as rig response's), Hz (default: none, the muscle at rest)")
    g.add_argument("--seed", default="0", metavar="N",
                   help="the perturbation's phases and the Poisson train (separate streams; "
                        "default 0)")


def _sim(args) -> dict:
    return {"dt": o.DT.parse(args.dt), "integrator": args.integrator}


def _optional_time(args, option: str, *, zero: bool = False):
    text = po.typed(args, option)
    return None if text is None else po.quantity(option, text, "time", zero=zero)


def isovelocity_kwargs(args) -> dict:
    """``rig.protocols.isovelocity``'s arguments (SI) from the options."""
    return {"velocities_m_per_s": po.velocity_list("--velocities", args.velocities),
            "rate_hz": po.quantity("--rate", args.rate, "rate"),
            "train_duration_s": po.quantity("--train-duration", args.train_duration, "time"),
            "crossing_time_s": _optional_time(args, "--crossing-time"),
            "ramp_start_s": _optional_time(args, "--ramp-start", zero=True), **_sim(args)}


def isotonic_kwargs(args) -> dict:
    """``rig.protocols.isotonic``'s arguments (SI) from the options."""
    key, values = po.forces_list("--forces", args.forces)
    inertia = (None if args.lever_inertia is None else
               po.quantity("--lever-inertia", args.lever_inertia, "mass", zero=True))
    return {key: values, "rate_hz": po.quantity("--rate", args.rate, "rate"),
            "train_duration_s": po.quantity("--train-duration", args.train_duration, "time"),
            "release_time_s": po.quantity("--release-time", args.release_time, "time"),
            "lever_inertia_kg": inertia, **_sim(args)}


def impedance_kwargs(args) -> dict:
    """``rig.protocols.impedance``'s arguments (SI) from the options."""
    rate = None if args.rate is None else po.quantity("--rate", args.rate, "rate")
    return {"rms_m": po.length_m("--rms", args.rms), "band_hz": po.band("--band", args.band),
            "duration_s": po.quantity("--duration", args.duration, "time"),
            "period_s": po.quantity("--period", args.period, "time"),
            "active": bool(args.active), "rate_hz": rate,
            "seed": po.integer("--seed", args.seed, low=0), **_sim(args)}

"""Options shared by every ``rig`` command, parsed and validated before any work.

Every message names the option as typed (``--duration``), the value given, the
unit and the allowed range. A bare number is in the paper's units (g/mm,
g*s/mm, g weight for C, 1/s, grams of mass for M); the paper's unit may also be
written out (``66g/mm``, ``4.1g*s/mm``, ``300g``) and SI is given with its
suffix (``647N/m``, ``40Ns/m``, ``2.94N``, ``0.3kg``). ``--ke inf`` is the
isometric condition; ``-inf``, ``nan`` and overflowing numbers (``1e400``) are
bad input.
"""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass

from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import VARIANTS, Nonlinearity
from rig.model.params import PRESETS, Load, Muscle, preset
from rig.model.units import QUANTITIES, parse_quantity

#: Largest timestep, s (the dashpot node needs steps well below its time constants).
DT_MAX_S = 1e-3
#: Upper bound of rates a Poisson train may have, impulses/s.
RATE_MAX_HZ = 1000.0


@dataclass(frozen=True)
class Quantity:
    """A numeric option: its kind (units), range and help text.

    ``low``/``high`` are in SI; ``low_inclusive`` says whether ``low`` itself is
    allowed; ``allow_inf`` admits ``inf`` (the isometric spring).
    """

    option: str
    kind: str
    text: str
    low: float = 0.0
    low_inclusive: bool = False
    high: float = math.inf
    allow_inf: bool = False

    def allowed(self) -> str:
        paper_unit, si_unit, factor, _, _ = QUANTITIES[self.kind]
        op = ">=" if self.low_inclusive else ">"
        rng = f"{op} {self.low / factor:g}"
        if math.isfinite(self.high):
            rng += f" and <= {self.high / factor:g}"
        unit = paper_unit if paper_unit == si_unit else f"{paper_unit} (SI: {si_unit})"
        rng += f" {unit}"
        if self.allow_inf:
            rng += ", or inf"
        return rng

    def parse(self, text) -> float:
        """The value in SI; ParameterError naming the option, value, unit and range."""
        v = parse_quantity(text, self.kind, name=self.option)
        bad = (v < self.low or (v == self.low and not self.low_inclusive) or v > self.high
               or (math.isinf(v) and not (self.allow_inf and v > 0)))
        if bad:
            raise ParameterError(f"{self.option} = {str(text)!r} is out of range; "
                                 f"allowed: {self.allowed()}")
        return v


MUSCLE = {
    "ki": Quantity("--ki", "stiffness", "series stiffness ki"),
    "kp": Quantity("--kp", "stiffness", "parallel stiffness kp", low_inclusive=True),
    "B": Quantity("--B", "viscosity", "viscosity B"),
    "C": Quantity("--C", "force", "active-state force per stimulus C"),
    "beta": Quantity("--beta", "rate", "active-state decay rate beta"),
}
LOAD = {
    "ke": Quantity("--ke", "stiffness", "external spring ke ('inf' = isometric)", allow_inf=True),
    "M": Quantity("--M", "mass", "load mass M (0 = elastic load)", low_inclusive=True),
    "D": Quantity("--D", "viscosity", "external damping D", low_inclusive=True),
}
DT = Quantity("--dt", "time", "timestep", high=DT_MAX_S)
UNIT_HELP = {"stiffness": "g/mm, or N/m", "viscosity": "g*s/mm, or Ns/m",
             "force": "g weight, or N", "rate": "1/s", "mass": "grams, or kg", "time": "s",
             "stiffness2": "g/mm^2, or N/m^2", "stiffness3": "g/mm^3, or N/m^3",
             "viscosity2": "g*s^2/mm^2, or N*s^2/m^2", "viscosity3": "g*s^3/mm^3, or N*s^3/m^3",
             "velocity": "mm/s, or m/s", "count": "impulses"}


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump), exit status 2, no abbreviations."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        # '-inf', '-1e400' and '-nan' are values (to be refused with a message), not options.
        self._negative_number_matcher = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)

    def error(self, message: str) -> None:
        raise ParameterError(message)


# --------------------------------------------------------------------------- adding options

def add_muscle_options(p: argparse.ArgumentParser, *, variants: bool = True) -> None:
    """--muscle and --ki ... --beta, and (``variants``) the nonlinear variants --ki2 ... --friction."""
    g = p.add_argument_group("muscle (bare numbers in the paper's units)")
    g.add_argument("--muscle", default="plantaris", choices=sorted(PRESETS),
                   help="preset muscle (default: plantaris, the paper's Figs. 2-3)")
    for name, q in MUSCLE.items():
        g.add_argument(q.option, dest=name, metavar="VALUE",
                       help=f"{q.text} ({UNIT_HELP[q.kind]}); overrides the preset")
    if variants:
        add_variant_options(p)


def add_variant_options(p: argparse.ArgumentParser) -> None:
    """--ki2 --ki3 --kp2 --kp3 --B2 --B3 --fv-vmax --act-max --friction (rig.model.nonlinearity)."""
    g = p.add_argument_group(
        "nonlinear variants of the muscle and load (each off by default; bare numbers in the "
        "paper's units; MuJoCo's laws: docs/nonlinear-variants.md)")
    for name, (option, kind, off, text) in VARIANTS.items():
        default = "inf" if off == math.inf else "0"
        g.add_argument(option, dest=name, metavar="VALUE", default=None,
                       help=f"{text} ({UNIT_HELP[kind]}; default {default} = off)")


def add_load_options(p: argparse.ArgumentParser, ke_default: str = "66") -> None:
    """--ke --M --D."""
    g = p.add_argument_group("load (bare numbers in the paper's units)")
    g.add_argument("--ke", default=ke_default, metavar="VALUE",
                   help=f"external spring ({UNIT_HELP['stiffness']}; 'inf' = isometric; "
                        f"default {ke_default} g/mm)")
    g.add_argument("--M", default="0", metavar="VALUE",
                   help="load mass (grams, or kg; default 0 = elastic load)")
    g.add_argument("--D", default="0", metavar="VALUE",
                   help=f"external damping ({UNIT_HELP['viscosity']}; default 0)")


def add_muscle_load_options(p: argparse.ArgumentParser, *, load: bool = True,
                            ke_default: str = "66") -> None:
    """Add --muscle, --ki ... --beta, (optionally) --ke --M --D, and the variants to a parser."""
    add_muscle_options(p, variants=False)
    if load:
        add_load_options(p, ke_default)
    add_variant_options(p)


def add_dt_option(g, *, auto: bool = True) -> None:
    g.add_argument("--dt", default=repr(DEFAULT_DT), metavar="SECONDS",
                   help=f"timestep, s (default {DEFAULT_DT:g}; allowed > 0 and <= {DT_MAX_S:g}"
                        + ("; 'auto': per condition, the largest step on the grid 1e-3/n s "
                           "whose predicted twitch error is within --max-error)" if auto else ")"))
    if auto:
        g.add_argument("--max-error", default="0.5%", metavar="PERCENT",
                       help="bound on the predicted twitch error vs Eq. 7, a percent of the "
                            "peak (default 0.5%%; a bare number is refused; '100%%' accepts "
                            "any error knowingly)")
    g.add_argument("--engine", default="mujoco", choices=("mujoco", "lti", "mjx"),
                   help="mujoco (MuJoCo's C rollout, default), lti (the exact discrete map of "
                        "the same update: a verified shortcut for this linear model) or mjx "
                        "(MuJoCo XLA, extra [mjx])")


def add_output_options(g, *, out_help: str = "write figures (PNG), JSON and recordings here",
                       out_required: bool = False) -> None:
    g.add_argument("--threads", default=None, metavar="N",
                   help="rollout threads (default: number of cores)")
    g.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    g.add_argument("--out", metavar="DIR", required=out_required, help=out_help)
    g.add_argument("--quiet", action="store_true", help="no progress on stderr")


def add_sim_options(p: argparse.ArgumentParser, *, duration: float | None,
                    integrators=None, auto_dt: bool = True) -> None:
    """Add --dt (--max-error), --engine, --duration, --integrator, --threads, --json, --out, --quiet."""
    from rig.model.builder import INTEGRATORS
    integrators = tuple(INTEGRATORS) if integrators is None else integrators
    g = p.add_argument_group("simulation and output")
    add_dt_option(g, auto=auto_dt)
    if duration is not None:
        g.add_argument("--duration", default=repr(duration), metavar="SECONDS",
                       help=f"record length, s (default {duration:g})")
    g.add_argument("--integrator", default="implicitfast", choices=list(integrators),
                   help="MuJoCo integrator (default implicitfast)")
    add_output_options(g)


def add_train_options(p: argparse.ArgumentParser, *, tail: bool = True) -> None:
    """Add --rate, --seed and (optionally) --tail (Poisson trains)."""
    from rig.workflows.experiments import RESPONSE_RATE_HZ
    g = p.add_argument_group("stimulus train")
    if tail:
        g.add_argument("--tail", default=None, metavar="SECONDS",
                       help="silence after the train so that every response ends, s (default: "
                            "10 time constants of the slowest mode, at least 2 s; "
                            "record = duration + tail)")
    g.add_argument("--rate", default=repr(RESPONSE_RATE_HZ), metavar="PER_S",
                   help=f"mean rate of the Poisson train, impulses/s (default {RESPONSE_RATE_HZ:g};"
                        f" allowed > 0 and <= {RATE_MAX_HZ:g})")
    g.add_argument("--seed", default="0", metavar="N", help="seed of the train (default 0)")


def add_periodic_options(p: argparse.ArgumentParser) -> None:
    """Add --periods and --realisations (the periodic design of ``rig response``)."""
    g = p.add_argument_group("periodic design: how linear is it? (both, or neither)")
    g.add_argument("--periods", default=None, metavar="P",
                   help="play each train P times (an integer >= 2) after one leading "
                        "transient period, T = --duration each: the best linear "
                        "approximation with its noise and nonlinear distortion levels "
                        "(default off: one train with a silent tail)")
    g.add_argument("--realisations", default=None, metavar="M",
                   help="independent trains, each played --periods times (an integer >= 2)")


# --------------------------------------------------------------------------- reading options

def muscle_from_args(args) -> Muscle:
    """The preset with any --ki ... --beta overrides (SI)."""
    changes = {name: q.parse(getattr(args, name)) for name, q in MUSCLE.items()
               if getattr(args, name, None) is not None}
    m = preset(args.muscle)
    return m.replace(**changes) if changes else m


def nonlinearity_from_args(args) -> Nonlinearity:
    """The variants from --ki2 ... --friction (SI; all off when none is given)."""
    return Nonlinearity.parse({name: getattr(args, name, None) for name in VARIANTS})


def load_from_args(args) -> Load:
    """Load from --ke --M --D (SI); ke = 0 (no transducer force) is refused."""
    ke, M, D = (LOAD[k].parse(getattr(args, k)) for k in ("ke", "M", "D"))
    if ke == 0.0:
        raise ParameterError(f"--ke = {args.ke!r} is out of range: with no external spring the "
                             f"transducer reads no force; allowed: {LOAD['ke'].allowed()}")
    if math.isinf(ke):
        for k, v in (("M", M), ("D", D)):
            if v > 0:
                raise ParameterError(
                    f"--{k} = {getattr(args, k)!r} is not allowed with --ke {args.ke}: the "
                    f"isometric load is clamped and cannot move; allowed: --{k} 0")
    return Load(ke=ke, M=M, D=D)


def quantity_option(args, option: str, kind: str, *, low: float = 0.0,
                    low_inclusive: bool = False, high: float = math.inf, text: str = "") -> float:
    """Parse a plain option such as --duration (SI) with its range."""
    q = Quantity(option, kind, text, low=low, low_inclusive=low_inclusive, high=high)
    return q.parse(getattr(args, option.lstrip("-").replace("-", "_")))


def time_option(args, option: str, *, low: float = 0.0, low_inclusive: bool = False,
                high: float = math.inf) -> float:
    """A time option in s (--duration, --tail)."""
    return quantity_option(args, option, "time", low=low, low_inclusive=low_inclusive, high=high)


def int_option(args, option: str, low: int = 0, high: int | None = None) -> int:
    """An integer option (--seed, --threads, --every) with its range."""
    text = getattr(args, option.lstrip("-").replace("-", "_"))
    rng = f">= {low}" + ("" if high is None else f" and <= {high}")
    try:
        v = int(str(text).strip())
    except (TypeError, ValueError):
        raise ParameterError(f"{option} = {text!r} is not an integer; allowed: an integer "
                             f"{rng}") from None
    if v < low or (high is not None and v > high):
        raise ParameterError(f"{option} = {text!r} is out of range; allowed: an integer {rng}")
    return v


def threads_option(args) -> int | None:
    """--threads: None (all cores) or an integer >= 1."""
    if getattr(args, "threads", None) is None:
        return None
    return int_option(args, "--threads", low=1, high=1024)


def dt_option(args) -> float | str:
    """--dt in s, or "auto"."""
    if str(args.dt).strip().lower() == "auto":
        if not hasattr(args, "max_error"):
            raise ParameterError(f"--dt = {args.dt!r} is not allowed here (this command keeps "
                                 f"fixed steps); allowed: > 0 and <= {DT_MAX_S:g} s")
        return "auto"
    return DT.parse(args.dt)


def percent_option(args, option: str, *, allow_zero: bool = False) -> float:
    """A percent option (``0.5%``) as a fraction; a bare number is refused (0.5 vs 50 %).

    One rule for every percent option: a number followed by ``%``, in
    (0 %, 100 %], or [0 %, 100 %] where ``allow_zero`` (``0%`` and ``0.0%`` alike
    mean off); a bare number, ``0`` included, is refused.
    """
    text = str(getattr(args, option.lstrip("-").replace("-", "_")))
    t = text.strip()
    allowed = f"{'>=' if allow_zero else '>'} 0% and <= 100%"
    if not t.endswith("%"):
        raise ParameterError(f"{option} = {text!r} needs a percent sign (e.g. '0.5%'); a bare "
                             "number is refused so that 0.5 cannot mean 50 %; allowed: "
                             f"{allowed}")
    try:
        v = float(t[:-1])
    except ValueError:
        raise ParameterError(f"{option} = {text!r} is not a percent; allowed: {allowed}") from None
    if not ((0.0 <= v if allow_zero else 0.0 < v) and v <= 100.0):
        raise ParameterError(f"{option} = {text!r} is out of range; allowed: {allowed}")
    return v / 100.0


def sim_kwargs(args) -> dict:
    """dt ("auto" or s), integrator and engine from the options (validated)."""
    kw = {"dt": dt_option(args), "integrator": args.integrator,
          "engine": getattr(args, "engine", "mujoco")}
    if hasattr(args, "max_error"):
        percent_option(args, "--max-error")
    return kw


def train_kwargs(args) -> dict:
    """duration_s, rate_hz, seed and tail_s of a Poisson-train command (tail None = default)."""
    tail = None if getattr(args, "tail", None) is None else time_option(args, "--tail")
    return {"duration_s": time_option(args, "--duration"),
            "rate_hz": quantity_option(args, "--rate", "rate", high=RATE_MAX_HZ),
            "seed": int_option(args, "--seed", low=0, high=2 ** 63 - 1), "tail_s": tail}


def periodic_option(args) -> dict:
    """``periods`` and ``realisations`` from --periods --realisations (None where not given).

    Both or neither, and no --tail with them: rig.workflows.prepared checks
    that (the messages name the flags through rig.cli.messages).
    """
    return {name: (None if getattr(args, name, None) is None
                   else int_option(args, f"--{name}", low=2, high=10_000))
            for name in ("periods", "realisations")}

"""The ``rig`` command: a thin layer over the Python API.

Every muscle and load value is an option. A bare number is in the paper's
units (g/mm, g*s/mm, g weight for C, 1/s, grams of mass for M); SI is given
with a unit suffix (``647N/m``, ``40Ns/m``, ``2.94N``, ``0.3kg``);
``--ke inf`` is the isometric condition. ``--json`` prints one JSON object
on stdout (progress goes to stderr). Bad input exits with status 2 and a
one-line message naming the option.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from . import __version__
from .errors import DivergenceError, ParameterError, RigError
from .model import DEFAULT_DT, INTEGRATORS
from .params import PRESETS, Load, Muscle, preset
from .progress import Progress
from .units import parse_quantity

MUSCLE_OPTIONS = (("ki", "stiffness", "series stiffness ki"),
                  ("kp", "stiffness", "parallel stiffness kp"),
                  ("B", "viscosity", "viscosity B"),
                  ("C", "force", "active-state force per stimulus C"),
                  ("beta", "rate", "active-state decay rate beta"))
UNIT_HELP = {"stiffness": "g/mm, or N/m with suffix", "viscosity": "g*s/mm, or Ns/m",
             "force": "g weight, or N", "rate": "1/s", "mass": "grams, or kg",
             "time": "s"}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit status 2."""

    def error(self, message: str) -> None:  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message}\n")


# --------------------------------------------------------------------------- shared options

def add_muscle_load_options(p: argparse.ArgumentParser, *, load: bool = True,
                            ke_default: str = "66") -> None:
    """Add --muscle, --ki ... --beta and (optionally) --ke --M --D to a parser."""
    g = p.add_argument_group("muscle (bare numbers in the paper's units)")
    g.add_argument("--muscle", default="plantaris", choices=sorted(PRESETS),
                   help="preset muscle (default: plantaris, the paper's Figs. 2-3)")
    for name, kind, text in MUSCLE_OPTIONS:
        g.add_argument(f"--{name}", metavar="VALUE",
                       help=f"{text} ({UNIT_HELP[kind]}); overrides the preset")
    if load:
        g = p.add_argument_group("load (bare numbers in the paper's units)")
        g.add_argument("--ke", default=ke_default, metavar="VALUE",
                       help=f"external spring ({UNIT_HELP['stiffness']}; 'inf' = isometric; "
                            f"default {ke_default} g/mm)")
        g.add_argument("--M", default="0", metavar="VALUE",
                       help="load mass (grams, or kg with suffix; default 0 = elastic load)")
        g.add_argument("--D", default="0", metavar="VALUE",
                       help=f"external damping ({UNIT_HELP['viscosity']}; default 0)")


def add_sim_options(p: argparse.ArgumentParser, *, duration: float | None) -> None:
    """Add --dt, --duration, --integrator, --threads, --json, --out, --quiet."""
    g = p.add_argument_group("simulation and output")
    g.add_argument("--dt", default=str(DEFAULT_DT), metavar="SECONDS",
                   help=f"timestep, s (default {DEFAULT_DT:g}; 0 < dt <= 0.001)")
    if duration is not None:
        g.add_argument("--duration", default=str(duration), metavar="SECONDS",
                       help=f"record length, s (default {duration:g})")
    g.add_argument("--integrator", default="implicitfast", choices=list(INTEGRATORS),
                   help="MuJoCo integrator (default implicitfast)")
    g.add_argument("--threads", type=int, default=None, metavar="N",
                   help="rollout threads (default: number of cores)")
    g.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    g.add_argument("--out", metavar="DIR", help="write figures (PNG), JSON and recordings here")
    g.add_argument("--quiet", action="store_true", help="no progress bar")


def add_train_options(p: argparse.ArgumentParser) -> None:
    """Add --rate and --seed (Poisson trains)."""
    from .experiments import RESPONSE_RATE_HZ, RESPONSE_TAIL_S
    g = p.add_argument_group("stimulus train")
    g.add_argument("--tail", default=str(RESPONSE_TAIL_S), metavar="SECONDS",
                   help=f"silence after the train so that every response ends, s "
                        f"(default {RESPONSE_TAIL_S:g}; record = duration + tail)")
    g.add_argument("--rate", default=str(RESPONSE_RATE_HZ), metavar="PER_S",
                   help=f"mean rate of the Poisson train, impulses/s (default {RESPONSE_RATE_HZ:g})")
    g.add_argument("--seed", default="0", metavar="N", help="seed of the train (default 0)")


def _option_error(exc: ParameterError) -> ParameterError:
    """Prefix a parameter error with the option it came from (``--ki: ki = ...``)."""
    msg = str(exc)
    first = msg.split(" ", 1)[0]
    return ParameterError(msg if first.startswith("--") else f"--{first}: {msg}")


def muscle_from_args(args) -> Muscle:
    """The preset with any --ki ... --beta overrides (SI)."""
    m = preset(args.muscle)
    changes = {}
    for name, kind, _ in MUSCLE_OPTIONS:
        text = getattr(args, name, None)
        if text is not None:
            changes[name] = parse_quantity(text, kind, name=f"--{name}")
    try:
        return m.replace(**changes) if changes else m
    except ParameterError as exc:
        raise _option_error(exc) from None


def load_from_args(args) -> Load:
    """Load from --ke --M --D (SI)."""
    ke = parse_quantity(args.ke, "stiffness", name="--ke")
    M = parse_quantity(args.M, "mass", name="--M")
    D = parse_quantity(args.D, "viscosity", name="--D")
    try:
        return Load(ke=ke, M=M, D=D)
    except ParameterError as exc:
        raise _option_error(exc) from None


def float_option(args, name: str, kind: str = "time") -> float:
    """Parse a plain SI option such as --dt or --duration."""
    return parse_quantity(getattr(args, name), kind, name=f"--{name}")


def int_option(args, name: str, low: int = 0) -> int:
    text = getattr(args, name)
    try:
        v = int(text)
    except (TypeError, ValueError):
        raise ParameterError(f"--{name} = {text!r} is not an integer; allowed: >= {low}") from None
    if v < low:
        raise ParameterError(f"--{name} = {v} is out of range; allowed: >= {low}")
    return v


def sim_kwargs(args) -> dict:
    """dt and integrator from the options (validated)."""
    from .model import check_dt
    try:
        dt = check_dt(float_option(args, "dt"))
    except ParameterError as exc:
        raise _option_error(exc) from None
    if args.threads is not None and args.threads < 1:
        raise ParameterError(f"--threads = {args.threads} is out of range; allowed: >= 1")
    return {"dt": dt, "integrator": args.integrator}


def train_kwargs(args) -> dict:
    """duration_s, rate_hz, seed and tail_s of a Poisson-train command (validated later)."""
    return {"duration_s": float_option(args, "duration"),
            "rate_hz": float_option(args, "rate", "rate"),
            "seed": int_option(args, "seed"), "tail_s": float_option(args, "tail")}


def progress_for(args, label: str) -> Progress:
    return Progress(label, enabled=not args.quiet)


def out_dir(args) -> Path | None:
    """Create (if needed) and check the --out folder before any work is done."""
    if not getattr(args, "out", None):
        return None
    d = Path(args.out)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"--out = {args.out!r} cannot be created: {exc.strerror}") from None
    if not os.access(d, os.W_OK):
        raise ParameterError(f"--out = {args.out!r} is not writable")
    return d


def jsonable(obj):
    """Replace non-finite floats by None and numpy scalars by Python ones."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def dumps(obj) -> str:
    return json.dumps(jsonable(obj), allow_nan=False)


def write_json(path: Path, obj) -> Path:
    from .recording import atomic_write
    atomic_write(path, (json.dumps(jsonable(obj), indent=1, allow_nan=False) + "\n").encode())
    return path


# --------------------------------------------------------------------------- commands

def cmd_twitch(args) -> int:
    from .experiments import run_twitch
    from .plots import plot_twitch
    muscle, load = muscle_from_args(args), load_from_args(args)
    kw = sim_kwargs(args)
    duration = float_option(args, "duration")
    every = int_option(args, "every", low=1)
    d = out_dir(args)
    res = run_twitch(muscle, load, duration_s=duration, nthread=args.threads,
                     progress=progress_for(args, "twitch"), **kw)
    out = res.to_dict(every=every)
    if d is not None:
        out["files"] = [str(write_json(d / "twitch.json", out)), str(plot_twitch(res, d / "twitch.png")),
                        str(res.recording.save(d / "twitch.npz"))]
    if args.json:
        print(dumps(out))
    else:
        per = out["oscillation_period_s"]
        print(f"twitch, {out['load']}: peak {out['peak_force_N']:.5g} N at "
              f"{1e3 * out['time_to_peak_s']:.2f} ms; oscillation period "
              f"{'none' if per is None else f'{1e3 * per:.2f} ms'}; max error vs closed form "
              f"{100 * out['max_rel_error']:.3f} % of peak "
              f"(vs the node-mass network {100 * out['max_rel_error_network']:.3f} %)")
        for f in out.get("files", []):
            print(f"wrote {f}")
    return 0


def cmd_response(args) -> int:
    from .experiments import run_response
    from .plots import plot_response
    muscle, load = muscle_from_args(args), load_from_args(args)
    kw = {**sim_kwargs(args), **train_kwargs(args)}
    d = out_dir(args)
    res = run_response(muscle, load, nthread=args.threads,
                       progress=progress_for(args, "response"), **kw)
    out = res.to_dict()
    if d is not None:
        out["files"] = [str(write_json(d / "response.json", out)),
                        str(plot_response(res, d / "response.png")),
                        str(res.recording.save(d / "response.npz"))]
    if args.json:
        print(dumps(out))
    else:
        fit = ("no second-order fit (load has mass or damping)" if out["alpha_fit_per_s"] is None
               else f"fit: alpha {out['alpha_fit_per_s']:.3f} 1/s, beta {out['beta_fit_per_s']:.3f}"
                    f" 1/s, G0 {out['G0_fit']:.5g} N*s/impulse")
        gain, phase = out["max_gain_rel_error"], out["max_phase_error_deg"]
        gain = "-" if gain is None else f"{100 * gain:.3f} %"
        phase = "-" if phase is None else f"{phase:.3f} deg"
        print(f"response, {out['load']}: {fit}; vs closed form 0.5-50 Hz: gain error {gain}, "
              f"phase error {phase}")
        for f in out.get("files", []):
            print(f"wrote {f}")
    return 0


def cmd_verify(args) -> int:
    from .verify import run_verify
    muscle = muscle_from_args(args)
    kw = {**sim_kwargs(args), **train_kwargs(args)}
    d = out_dir(args)
    rep = run_verify(muscle, nthread=args.threads, progress=progress_for(args, "verify"), **kw)
    out = rep.to_dict()
    if d is not None:
        out["files"] = [str(write_json(d / "verify.json", out))]
    if args.json:
        print(dumps(out))
    else:
        print(rep.table())
        for f in out.get("files", []):
            print(f"wrote {f}")
    return 0 if rep.passed else 1


def build_parser() -> argparse.ArgumentParser:
    from .experiments import RESPONSE_DURATION_S, TWITCH_DURATION_S
    p = _Parser(prog="rig", description="The virtual muscle rig: Bawa, Mannard & Stein (1976) "
                "in MuJoCo, checked against the closed form.")
    p.add_argument("--version", action="version", version=f"rig {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    t = sub.add_parser("twitch", help="simulate one twitch and compare it with Eq. (7)",
                       description="Simulate the response to one stimulus at t = 0 and compare "
                                   "the transducer force with the closed form (Eq. 7).")
    add_muscle_load_options(t)
    add_sim_options(t, duration=TWITCH_DURATION_S)
    t.add_argument("--every", default="5", metavar="N",
                   help="JSON arrays keep every N-th step (default 5 = 0.1 ms at the default dt)")
    t.set_defaults(func=cmd_twitch)

    r = sub.add_parser("response", help="frequency response to a Poisson train vs Eq. (7)",
                       description="Drive the muscle with a Poisson train, estimate the frequency "
                                   "response (H1) of the transducer force, fit Eq. (8).")
    add_muscle_load_options(r)
    add_sim_options(r, duration=RESPONSE_DURATION_S)
    add_train_options(r)
    r.set_defaults(func=cmd_response)

    v = sub.add_parser("verify", help="engine vs closed form over a matrix of loads",
                       description="Twitches and random-train responses for isometric, elastic, "
                                   "inertial and damped loads against the closed form; exits 1 "
                                   "when a case is out of tolerance.")
    add_muscle_load_options(v, load=False)
    add_sim_options(v, duration=RESPONSE_DURATION_S)
    add_train_options(v)
    v.set_defaults(func=cmd_verify)

    for register in _extensions():
        register(sub)
    return p


def _extensions():
    """Sub-commands defined in other modules (reproduce, render), when present."""
    regs = []
    for mod in ("rig.reproduce_cli", "rig.render_cli"):
        try:
            m = __import__(mod, fromlist=["register"])
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
            continue
        regs.append(m.register)
    return regs


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rig`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    prog = f"rig {args.command}"
    try:
        return int(args.func(args) or 0)
    except DivergenceError as exc:
        print(f"{prog}: numerical divergence: {exc}", file=sys.stderr)
        return 3
    except RigError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # stdout closed early (e.g. piped into head): not an error of the rig.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``rig`` entry point: parser, signals and the exit-code contract.

Exit status (README, "Failure modes"):

====  ==============================================================
0     success: every promised output exists and is complete
1     a verification, regression or identification failed, or an
      output could not be written while writing (disk full, closed stdout)
2     bad input (options, files, sizes, an unusable or locked --out),
      refused before any work
3     numerical divergence or engine instability
130   interrupted by SIGINT (Ctrl-C); nothing new is left
143   terminated by SIGTERM; nothing new is left
141   stdout is a broken pipe (``| head``): quiet, as POSIX tools
====  ==============================================================
"""

from __future__ import annotations

import os
import signal
import sys

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 1, 2, 3
EXIT_SIGINT, EXIT_SIGTERM, EXIT_PIPE = 130, 143, 141

#: Sub-command modules of rig.cli, each with ``register(subparsers)``.
COMMANDS = ("twitch", "response", "verify", "reproduce", "render", "regress", "identify", "sweep",
            "protocol", "analyze")


#: What to change when a command runs out of memory (only options the command takes).
_MEMORY_ADVICE = {
    "rig identify": "give fewer or shorter recordings",
    "rig regress": "use --quick or fewer --integrators",
    "rig reproduce": "use --quick or a larger --dt",
    "rig verify": "use a larger --dt",
    "rig sweep": "use fewer --workers",
    "rig protocol": "use a larger --dt, or fewer cycles, rates, ramps or clamps",
}
_MEMORY_DEFAULT = "shorten --duration or use a larger --dt"


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM so that cleanup runs (exit 143)."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


def _commands(parser) -> set:
    """The subcommands' names of the top-level parser."""
    import argparse
    return {name for a in parser._actions if isinstance(a, argparse._SubParsersAction)
            for name in a.choices}


def build_parser():
    """The ``rig`` parser with every sub-command registered."""
    import importlib

    from rig.version import __version__
    from rig.cli.options import Parser
    p = Parser(prog="rig", description="The virtual muscle rig: Bawa, Mannard & Stein (1976) "
               "in MuJoCo, checked against the closed form.")
    p.add_argument("--version", action="version", version=f"rig {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"rig.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"rig.cli.{name}":
                raise
            continue
        mod.register(sub)
    _give_once(p)
    return p


class _GivenOnce:
    """An option that takes one value refuses a second (argparse alone keeps the last).

    Mixed into each such action of every command by :func:`_give_once`;
    ``append`` options (``rig identify --fix``), positionals and flags (a
    second ``--json`` loses nothing) keep argparse's own behaviour.
    """

    def __call__(self, parser, namespace, values, option_string=None):
        from rig.errors import ParameterError
        first = getattr(self, "_first", None)
        if first is not None and first[0] is namespace:      # one parser parses many lines
            raise ParameterError(f"{option_string} given twice ({_words(first[1])}, "
                                 f"{_words(values)}); give it once")
        self._first = (namespace, values)
        super().__call__(parser, namespace, values, option_string)


def _words(values) -> str:
    return " ".join(values) if isinstance(values, list) else str(values)


def _give_once(parser) -> None:
    """Make every value-taking option of ``parser`` and its sub-commands a :class:`_GivenOnce`."""
    import argparse
    kinds: dict[type, type] = {}
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in dict.fromkeys(a.choices.values()):
                _give_once(sub)
        elif a.option_strings and type(a) is argparse._StoreAction:
            cls = kinds.setdefault(type(a), type("GivenOnce", (_GivenOnce, type(a)), {}))
            a.__class__ = cls


def _check_environment() -> None:
    """Refuse a bad MUJOCO_GL or RIG_MODELS_DIR before mujoco is imported."""
    from rig.errors import ParameterError
    gl = os.environ.get("MUJOCO_GL")
    value = None if gl is None else gl.strip().lower()
    if value is not None and value not in ("", "egl", "osmesa", "glfw", "glx", "disable",
                                           "disabled", "off", "false", "0"):
        raise ParameterError(f"environment variable MUJOCO_GL = {gl!r} is not valid; allowed: "
                             "osmesa, egl, glfw (or unset)")
    if value == "osmesa":
        import ctypes.util
        if ctypes.util.find_library("OSMesa") is None:
            raise ParameterError("environment variable MUJOCO_GL = 'osmesa' but libOSMesa is not "
                                 "installed; install it (apt-get install -y libosmesa6) or unset "
                                 "MUJOCO_GL")
    models = os.environ.get("RIG_MODELS_DIR")
    if models is not None and not os.path.isfile(os.path.join(models, "muscle.xml")):
        raise ParameterError(f"environment variable RIG_MODELS_DIR = {models!r} has no "
                             "muscle.xml; allowed: a folder holding the rig's models "
                             "(or unset, for the installed ones)")


def _import_mujoco() -> None:
    """Import mujoco once; a broken GL setup is bad input (exit 2), not a traceback."""
    from rig.errors import ParameterError
    try:
        import mujoco  # noqa: F401
    except (KeyboardInterrupt, ImportError):
        raise
    except Exception as exc:   # noqa: BLE001 - mujoco's GL probing raises several kinds
        raise ParameterError(f"mujoco cannot be imported with MUJOCO_GL = "
                             f"{os.environ.get('MUJOCO_GL')!r} ({type(exc).__name__}: {exc}); "
                             "allowed: osmesa (apt-get install -y libosmesa6), egl, glfw, "
                             "or unset") from None


def _signal_in_chain(exc: BaseException):
    """KeyboardInterrupt or Terminated if one is in the exception's context chain."""
    seen = 0
    while exc is not None and seen < 20:
        for kind in (KeyboardInterrupt, Terminated):
            if isinstance(exc, kind):
                return kind
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return None


def _quiet_stdout() -> None:
    """After a broken pipe: send what is still buffered to /dev/null."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, AttributeError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rig`` console script; returns the exit status."""
    prog = "rig"
    previous = None
    try:
        try:
            previous = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
            if previous[0] in (signal.SIG_DFL, signal.SIG_IGN) or \
                    getattr(previous[0], "__name__", "") == "_exit_quietly":
                signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, _on_sigterm)
        except ValueError:          # not the main thread (an embedding application)
            previous = None
        from rig.errors import CheckFailed, DivergenceError, OutputError, RigError
        parser = args = None
        try:
            _check_environment()
            _import_mujoco()
            parser = build_parser()
            words = list(sys.argv[1:] if argv is None else argv)
            if words and words[0] in _commands(parser):     # its parse errors name it too
                prog = f"rig {words[0]}"
                if words[0] == "protocol" and len(words) > 1 and not words[1].startswith("-"):
                    prog += f" {words[1]}"                   # rig protocol workloop: ...
            args = parser.parse_args(argv)
            prog = " ".join(["rig", args.command] + ([args.protocol]
                                                    if getattr(args, "protocol", None) else []))
            from rig.cli.provenance import command_line
            with command_line(["rig", *(sys.argv[1:] if argv is None else argv)]):
                return int(args.func(args) or 0)
        except DivergenceError as exc:
            say(f"{prog}: engine instability: {_in_flags(exc, parser, args)}")
            return EXIT_DIVERGED
        except (OutputError, CheckFailed) as exc:
            say(f"{prog}: error: {_in_flags(exc, parser, args)}")
            return EXIT_FAILED
        except RigError as exc:
            say(f"{prog}: error: {_in_flags(exc, parser, args)}")
            return EXIT_BAD_INPUT
        except MemoryError:
            advice = _MEMORY_ADVICE.get(" ".join(prog.split()[:2]), _MEMORY_DEFAULT)
            say(f"{prog}: error: out of memory; {advice}")
            return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        say(f"{prog}: interrupted")
        return EXIT_SIGINT
    except Terminated:
        say(f"{prog}: terminated")
        return EXIT_SIGTERM
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_PIPE
    except ImportError as exc:
        # a signal inside an extension module's initialisation surfaces as ImportError
        cause = _signal_in_chain(exc)
        if cause is not None:
            say(f"{prog}: {'interrupted' if cause is KeyboardInterrupt else 'terminated'}")
            return EXIT_SIGINT if cause is KeyboardInterrupt else EXIT_SIGTERM
        raise
    except RuntimeError as exc:
        if "MUJOCO_GL" in str(exc):
            say(f"{prog}: error: {exc}; allowed: osmesa, egl, glfw (or unset)")
            return EXIT_BAD_INPUT
        raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous[0])
            signal.signal(signal.SIGTERM, previous[1])


def command_parser(parser, command: str | None):
    """The sub-command's own parser (``rig <command>``), or None."""
    for a in getattr(parser, "_actions", ()):
        if a.dest == "command" and command in getattr(a, "choices", {}):
            return a.choices[command]
    return None


def _in_flags(exc: BaseException, parser, args) -> str:
    """A library error's message with its Python arguments written as this command's flags."""
    from rig.cli.messages import option_strings, translate
    from rig.errors import ParameterError
    sub = command_parser(parser, getattr(args, "command", None))
    if sub is None or not (isinstance(exc, ParameterError) or getattr(exc, "arguments", ())):
        return str(exc)
    return translate(str(exc), getattr(exc, "arguments", ()), flags=option_strings(sub),
                     typed=args)


def say(text: str) -> None:
    """A line on stderr, dropped when stderr is unusable (see rig.cli.output.say)."""
    err = sys.stderr
    if err is not None:
        try:
            err.write(text + "\n")
            err.flush()
        except (OSError, ValueError):
            pass


def console() -> None:
    """The console script: ``sys.exit(main())``, flushing stdout safely."""
    try:
        code = main()
    except KeyboardInterrupt:
        code = EXIT_SIGINT
    except Terminated:
        code = EXIT_SIGTERM
    try:
        if sys.stdout is not None:
            sys.stdout.flush()
    except BrokenPipeError:
        _quiet_stdout()
        code = EXIT_PIPE
    except (OSError, ValueError):
        code = code or EXIT_FAILED
    sys.exit(code)

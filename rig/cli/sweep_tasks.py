"""A SPEC's cells as library calls: the option words parsed once, by the command's own parser.

A SPEC's values are a command's options (``ke = "20"``, ``noise = "5%"``).
Here, in the main process and before any work, each point's words go
through ``rig <task>``'s own argparse parser and its ``library_kwargs``
(:func:`rig.cli.twitch.library_kwargs`, :func:`rig.cli.response.library_kwargs`,
:func:`rig.cli.identify.library_kwargs`), then through the library's own
checks (:func:`rig.workflows.prepared.prepare_twitch`,
:func:`~rig.workflows.prepared.prepare_response`): a bad value anywhere is
exit 2 naming where it is in the SPEC, the value and what is allowed. A cell
then carries Python values only, and its worker calls the library
(:mod:`rig.workflows.sweep.calls`): ``rig.twitch``/``rig.response`` with the
cell's options and seed, or, for ``task = "identify"``, ``rig.response`` for
each ``[[recording]]`` in memory, then ``rig.identify`` on them. Each row
holds the numbers ``rig <task> ... --json`` prints with the cell's options
and seed, run alone (the ``command`` column).
"""

from __future__ import annotations

import functools
import shlex

from rig.errors import ParameterError

#: Options a sweep sets itself on every cell (never in a SPEC).
SWEEP_SET = ("seed", "threads", "json", "out", "quiet", "format")
#: Muscle options: shared by an identify cell's recordings, never set per recording.
MUSCLE_OPTIONS = ("muscle", "ki", "kp", "B", "C", "beta")
#: identify options a SPEC may set in [identify] (the loads come from the recordings).
IDENTIFY_EXCLUDED = ("inputs", "ke", "M", "D", "force_series", "stimulus_events")
#: Points checked one by one before any work (beyond: each value alone, then at run time).
CHECK_POINTS_MAX = 20_000
CELL_FLAGS = ("--threads", "1", "--quiet")


@functools.lru_cache(maxsize=1)
def _parser():
    from rig.cli.app import build_parser
    return build_parser()


def task_parser(task: str):
    """The command's own argparse parser (``rig <task>``)."""
    sub = next(a for a in _parser()._actions if a.dest == "command")
    return sub.choices[task]


def task_options(task: str) -> dict[str, object]:
    """Option name as a SPEC writes it (without the dashes) -> its argparse action."""
    out = {}
    for a in task_parser(task)._actions:
        for s in a.option_strings:
            if s.startswith("--"):
                out[s[2:]] = a
    return out


def option_argv(opts: dict) -> list[str]:
    """``{"ke": "20", "fix": ["beta=13"], "allow-misfit": True}`` as command-line words."""
    out: list[str] = []
    for k, v in opts.items():
        flag = f"--{k}"
        if v is True:
            out.append(flag)
        elif v is False:
            continue
        elif isinstance(v, list):
            for x in v:
                out += [flag, str(x)]
        else:
            out += [flag, str(v)]
    return out


def library_call(argv: list[str], *, check: bool = True) -> dict:
    """``rig <argv>`` as the library call it makes: the kind, its keyword arguments and more.

    The words are parsed by the command's own parser and turned into Python
    values by its ``library_kwargs``; with ``check`` the library's own
    preflight runs too (``prepare_*``: dt, the engine's limits, the size),
    its message in the command's words. No progress, no output.
    """
    from rig.cli import options as o
    task = argv[0]
    args = _parser().parse_args(argv)
    if task == "identify":
        from rig.cli.identify import library_kwargs
        return {"kind": "identify", "kwargs": {**library_kwargs(args), "progress": None}}
    if task == "twitch":
        from rig.cli.twitch import library_kwargs
        from rig.workflows.prepared import prepare_twitch as prepare
        extra = {"to_dict": {"every": o.int_option(args, "--every", low=1)}}
    else:
        from rig.cli.response import library_kwargs
        from rig.workflows.prepared import prepare_response as prepare
        extra = {}
    kwargs = {**library_kwargs(args), "progress": None}
    if check:
        try:
            prepare(**kwargs)
        except ParameterError as exc:
            raise ParameterError(in_flags(exc, task, args)) from None
    return {"kind": task, "kwargs": kwargs, **extra}


def in_flags(exc: ParameterError, task: str, args) -> str:
    """A library message in ``rig <task>``'s words (its flags for the Python arguments)."""
    return flags_text(str(exc), getattr(exc, "arguments", ()), [task], args)


def flags_text(text: str, arguments, tasks: list[str], args=None) -> str:
    """``text`` with the Python arguments it names written as the flags of ``rig <tasks>``."""
    from rig.cli.messages import option_strings, translate
    flags: dict[str, str] = {}
    for t in tasks:
        flags = {**option_strings(task_parser(t)), **flags}
    return translate(text, arguments, flags=flags, typed=args)


def _document(argv: list[str]) -> dict:
    """The parts of the command's JSON around the library's ``to_dict()``."""
    from rig.cli.output import FORMAT_VERSION
    return {"head": {"format_version": FORMAT_VERSION}, "provenance": {"argv": ["rig", *argv]}}


# --------------------------------------------------------------------------- tasks

class CommandTask:
    """A sweep over one rig command (twitch, response): see :class:`rig.workflows.sweep.Task`."""

    headlines = {
        "twitch": ("peak_force_N", "time_to_peak_s", "oscillation_period_s", "max_rel_error",
                   "max_rel_error_network"),
        "response": ("alpha_fit_per_s", "beta_fit_per_s", "G0_fit", "max_gain_rel_error",
                     "max_phase_error_deg"),
    }

    def __init__(self, spec) -> None:
        self.spec = spec
        self.name = spec.task
        self.seeded = "seed" in task_options(self.name)
        self.n_streams = 1 if self.seeded else 0
        self.headline = tuple(spec.report.get("results") or self.headlines.get(self.name, ()))
        self._last: tuple[int, dict] | None = None      # the cells of a point come together

    # one cell ----------------------------------------------------------------
    def argv(self, options: dict, seed: int | None) -> list[str]:
        words = [self.name, *option_argv({**self.spec.fixed, **options})]
        if seed is not None:
            words += ["--seed", str(seed)]
        return [*words, *CELL_FLAGS, "--json"]

    def _point(self, cell) -> dict:
        """The point's library call (parsed once per point; the seed is the cell's)."""
        if self._last is None or self._last[0] != cell.point:
            self._last = (cell.point, library_call(self.argv(cell.options, 0 if self.seeded
                                                             else None), check=False))
        return self._last[1]

    def job(self, cell):
        from rig.workflows.sweep.calls import run_cell
        seed = cell.seeds[0] if cell.seeds else None
        argv = self.argv(cell.options, seed)
        try:
            call = self._point(cell)
        except ParameterError as exc:        # past the points checked one by one
            return run_cell, {"kind": "refused", "error": str(exc)}
        kwargs = dict(call["kwargs"])
        if seed is not None:
            kwargs["seed"] = seed
        return run_cell, {**call, "kwargs": kwargs, **_document(argv)}

    def seed_columns(self, cell) -> dict:
        return {"seed": cell.seeds[0] if cell.seeds else None}

    def message(self, cell, text: str, arguments) -> str:
        """A library error of the cell in the command's words (as ``rig <task>`` prints it)."""
        argv = self.argv(cell.options, cell.seeds[0] if cell.seeds else None)
        return flags_text(text, arguments, [self.name], _parser().parse_args(argv))

    def command(self, cell) -> str:
        return shlex.join(["rig", *self.argv(cell.options, cell.seeds[0] if cell.seeds
                                             else None)])

    def columns(self, cell) -> dict:
        return {}

    # checks before any work --------------------------------------------------
    def check(self, spec) -> None:
        known = task_options(self.name)
        where_of = {k: "[fixed]" for k in spec.fixed}
        where_of.update({o: a.source for a in spec.axes for o in a.options})
        self._check_names(known, where_of, f"rig {self.name}")
        check_lists(spec, known)
        if not self.seeded and spec.seeds != 1:
            raise ParameterError(f"{spec.source_name}: seeds = {spec.seeds}, but rig {self.name} "
                                 "has no --seed (every repeat would be the same); allowed: "
                                 "seeds = 1")
        check_points(spec, lambda opts: library_call(self.argv(opts, 0 if self.seeded
                                                               else None)))

    def _check_names(self, known: dict, where_of: dict, cmd: str) -> None:
        for k, where in where_of.items():
            place = where if where.endswith(f" {k}") else f"{where} {k}"   # "[axes] C" names it
            if k in SWEEP_SET:
                raise ParameterError(f"{place}: the sweep sets --{k} itself on every cell "
                                     f"(allowed: any other option of {cmd})")
            if k not in known:
                bare = k.lstrip("-")
                near = [o for o in known if o.replace("-", "_") == bare.replace("-", "_")]
                if near and bare != k:
                    hint = f"; a SPEC names an option without its dashes: {near[0]!r}"
                elif near:
                    hint = f"; did you mean {near[0]!r}?"
                else:
                    hint = f"; see '{cmd} --help' for its options"
                flag = k if k.startswith("--") else f"--{k}"
                raise ParameterError(f"{place}: {cmd} has no option {flag}{hint}")


def check_lists(spec, known: dict) -> None:
    """Refuse a list for an option that takes one value (``C = [["200", "300"]]``), and
    true/false for one that takes a value (``duration = true`` was a bare ``--duration``).

    A list is an option given once per item (``--C 200 --C 300``), which only
    an option meant to repeat takes; the parser would refuse the second, but
    here the message names the place in the SPEC and the value as written.
    """
    import argparse
    import json
    places = [(f"[fixed] {k}", k, v) for k, v in spec.fixed.items()]
    places += [(a.source if a.source.startswith("[axes]") else f"{a.source} {o}", o, v)
               for a in spec.axes for vs in a.values for o, v in zip(a.options, vs)]
    places += [(f"[[recording]] {n} {k}", k, v) for n, r in enumerate(spec.recordings, 1)
               for k, v in r.items()]
    flags = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._StoreConstAction)
    for where, k, v in places:
        if isinstance(v, bool) and not isinstance(known[k], flags):
            raise ParameterError(f"{spec.source_name}: {where} = {json.dumps(v)}: --{k} takes "
                                 f"a value, not true/false; allowed: the value as text, "
                                 f"{k} = \"VALUE\"")
        if isinstance(v, list) and not isinstance(known[k], argparse._AppendAction):
            raise ParameterError(f"{spec.source_name}: {where} = {json.dumps(v)}: --{k} takes "
                                 "one value (a list would give it once per item); allowed: "
                                 f"one value in each place, e.g. {k} = {json.dumps(v[0])} or, "
                                 f"on an axis, {k} = {json.dumps(v)}")


def check_points(spec, check) -> None:
    """``check(options)`` for the first point, each axis value alone, then every point.

    A refusal names where it is: the fixed options, an axis and its value, or
    the combination of axis values that is not allowed.
    """
    first = {o: v for a in spec.axes for o, v in zip(a.options, a.values[0])}

    def run(opts, where):
        try:
            check(opts)
        except ParameterError as exc:
            raise ParameterError(f"{spec.source_name}: {where}: {exc}") from None

    fixed = ", ".join(f"{k} = {v!r}" for k, v in spec.fixed.items()) or "(none)"
    run(first, f"[fixed] {fixed} with every axis at its first value")
    for a in spec.axes:
        for j in range(1, len(a)):
            run({**first, **dict(zip(a.options, a.values[j]))},
                f"{a.source}: " + ", ".join(f"{o} = {v!r}" for o, v in
                                              zip(a.options, a.values[j])))
    if spec.n_points <= CHECK_POINTS_MAX and len(spec.axes) > 1:
        from rig.workflows.sweep.cells import point_options
        for p in range(spec.n_points):
            opts = point_options(spec, p)
            run(opts, "the combination " + ", ".join(f"{o} = {v!r}" for o, v in opts.items()))


def task_for(spec):
    """The task of a SPEC (exit 2 for one the sweep cannot run)."""
    import importlib
    # rig.cli.sweep_identify and sweep_protocol build on this module: found by name, as
    # rig.cli.app finds commands
    tasks = {"twitch": CommandTask, "response": CommandTask, "identify": ("rig.cli.sweep_identify", "IdentifyTask"),
             "protocol": ("rig.cli.sweep_protocol", "ProtocolTask")}
    if spec.task not in tasks:
        raise ParameterError(f"{spec.source_name}: task = {spec.task!r} is not a task a sweep "
                             f"runs; allowed: {', '.join(tasks)}")
    task = tasks[spec.task]
    if isinstance(task, tuple):
        task = getattr(importlib.import_module(task[0]), task[1])
    return task(spec)

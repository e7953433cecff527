"""``task = "protocol"`` in a sweep SPEC: each cell is ``rig protocol NAME`` with its options.

The SPEC names the protocol in ``[fixed]`` (``protocol = "workloop"``) and its
options as usual, fixed or on axes (``phase``, ``cycle-frequency``: the
work loop's power against stimulation phase and cycle frequency, the classic
optimum map; ``studies/workloop-phase.toml``). Before any work each point's
words go through ``rig protocol NAME``'s own parser and
:func:`rig.cli.protocol.library_kwargs` (the option forms; the ranges that
depend on the program are the library's, checked in each cell, where a
refusal is the cell's status ``refused`` in the flags' words). A cell calls
``rig.protocols.<NAME>`` in the worker (:func:`protocol_cell`) and holds the
document ``rig protocol NAME ... --json`` prints (less ``files``): the
``command`` column reruns it alone.

:func:`rig.cli.sweep_tasks.task_for` maps ``task = "protocol"`` to
:class:`ProtocolTask`.
"""

from __future__ import annotations

import shlex

from rig.cli.sweep_tasks import CommandTask, check_lists, check_points, option_argv
from rig.errors import ParameterError

#: The default headline of each protocol (``cycles.{last}`` is the last cycle's index).
HEADLINES = {
    "workloop": ("cycles.{last}.net_power_W", "cycles.{last}.work_J", "peak_force_mN"),
    "tetanus": ("isometric_timing.force_peak_mN", "isometric_timing.time_peak_s",
                "plateau_force_mN"),
    "force-frequency": ("rows.",),
    "isovelocity": ("fitted_line.slope_mN_per_mm_per_s", "fitted_line.intercept_mN"),
    "isotonic": ("force_at_release_mN", "rows."),
    "impedance": ("fit.",),
}


def protocol_cell(*, name: str, kwargs: dict, argv: list) -> dict:
    """The worker side: ``rig.protocols.<NAME>(**kwargs)`` as ``rig protocol``'s document."""
    from rig.cli.protocol import document, library_function
    from rig.version import __version__
    res = library_function(name)(**kwargs)
    return {**document(res, kwargs["muscle"]),
            "provenance": {"argv": ["rig", *argv], "rig_version": __version__}}


class ProtocolTask(CommandTask):
    """A sweep over ``rig protocol NAME`` (see :class:`rig.workflows.sweep.run.Task`)."""

    def __init__(self, spec) -> None:
        from rig.cli.protocol import FUNCTIONS
        self.spec = spec
        self.name = "protocol"
        fixed = dict(spec.fixed)
        self.protocol = fixed.pop("protocol", None)
        if self.protocol not in FUNCTIONS:
            raise ParameterError(f"{spec.source_name}: [fixed] protocol = {self.protocol!r}; "
                                 f"allowed: {', '.join(FUNCTIONS)} (task = \"protocol\" runs "
                                 "rig protocol NAME)")
        self.fixed = fixed
        self.known = self._protocol_options()
        self.seeded = "seed" in self.known
        self.n_streams = 1 if self.seeded else 0
        self.headline = tuple(spec.report.get("results") or self._headline())
        self._last = None

    def _sub_parser(self):
        """``rig protocol NAME``'s own parser."""
        from rig.cli.sweep_tasks import task_parser
        top = task_parser("protocol")
        return next(a for a in top._actions if a.dest == "protocol").choices[self.protocol]

    def _protocol_options(self) -> dict:
        return {s[2:]: a for a in self._sub_parser()._actions for s in a.option_strings
                if s.startswith("--")}

    def _headline(self) -> tuple:
        cycles = self.fixed.get("cycles", "4")
        last = int(cycles) - 1 if str(cycles).isdigit() and int(cycles) >= 1 else 0
        return tuple(h.format(last=last) for h in HEADLINES[self.protocol])

    # one cell ----------------------------------------------------------------
    def argv(self, options: dict, seed: int | None) -> list[str]:
        words = ["protocol", self.protocol, *option_argv({**self.fixed, **options})]
        if seed is not None:
            words += ["--seed", str(seed)]
        if "threads" in self.known:
            words += ["--threads", "1"]
        return [*words, "--quiet", "--json"]

    def _args(self, argv):
        """``rig protocol NAME ...``'s words parsed by its own parser (as the command does)."""
        args = self._sub_parser().parse_args(argv[2:])
        args.command, args.protocol = "protocol", self.protocol
        return args

    def _call(self, argv) -> dict:
        from rig.cli.protocol import in_flags, library_kwargs
        args = self._args(argv)
        try:
            return library_kwargs(args)
        except ParameterError as exc:
            raise ParameterError(in_flags(exc, args)) from None

    def job(self, cell):
        from rig.workflows.sweep.calls import run_cell
        seed = cell.seeds[0] if cell.seeds else None
        argv = self.argv(cell.options, seed)
        try:
            kwargs = self._call(argv)
        except ParameterError as exc:
            return run_cell, {"kind": "refused", "error": str(exc)}
        return run_cell, {"kind": "function", "func": protocol_cell,
                          "kwargs": {"name": self.protocol, "kwargs": kwargs, "argv": argv}}

    def message(self, cell, text: str, arguments) -> str:
        """A library error of the cell in ``rig protocol NAME``'s flags."""
        from rig.cli.protocol import in_flags
        args = self._args(self.argv(cell.options, cell.seeds[0] if cell.seeds else None))
        return in_flags(ParameterError(text, arguments=tuple(arguments)), args)

    def command(self, cell) -> str:
        return shlex.join(["rig", *self.argv(cell.options, cell.seeds[0] if cell.seeds
                                             else None)])

    # checks before any work --------------------------------------------------
    def check(self, spec) -> None:
        where_of = {k: "[fixed]" for k in self.fixed}
        where_of.update({o: a.source for a in spec.axes for o in a.options})
        if "protocol" in where_of:
            raise ParameterError(f"{spec.source_name}: {where_of['protocol']} protocol: the "
                                 "protocol is one per sweep, in [fixed]")
        cmd = f"rig protocol {self.protocol}"
        self._check_names(self.known, where_of, cmd)
        from dataclasses import replace
        check_lists(replace(spec, fixed=self.fixed), self.known)   # the options, not NAME
        if not self.seeded and spec.seeds != 1:
            raise ParameterError(f"{spec.source_name}: seeds = {spec.seeds}, but {cmd} has no "
                                 "--seed (every repeat would be the same); allowed: seeds = 1")
        check_points(spec, lambda opts: self._call(self.argv(opts, 0 if self.seeded
                                                             else None)))


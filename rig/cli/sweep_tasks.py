"""What a sweep's cell runs: a rig command, in-process, exactly as on the command line.

A cell of ``task = "response"`` is ``rig response <fixed> <axes> --seed S
--threads 1 --json --quiet``, parsed by the command's own parser and run by
its own ``run(args)`` inside the worker; its row holds the numbers of the
``--json`` line it printed (:func:`rig.cli.output.captured`), so the command
run alone with the cell's options and seed prints the same numbers. A cell of
``task = "identify"`` runs ``rig response ... --out recN`` for each
``[[recording]]`` in a fresh temporary folder of the worker, then ``rig
identify rec0/response.npz ... --seed S --json`` there.

Before any cell runs, :meth:`CommandTask.check` runs every value of the SPEC
through the command's own option checks (:func:`rig.cli.output.preflight`
stops the command where its work would begin), so a bad value anywhere is
exit 2 naming where it is in the SPEC, the value and what is allowed.
"""

from __future__ import annotations

import functools
import json
import os
import shlex
import socket
import tempfile
import threading
import time

from rig.errors import CheckFailed, DivergenceError, OutputError, ParameterError, RigError
from rig.cli.output import Preflighted, captured, preflight
from rig.cli.provenance import command_line

#: Options a sweep sets itself on every cell (never in a SPEC).
SWEEP_SET = ("seed", "threads", "json", "out", "quiet", "format")
#: Muscle options: shared by an identify cell's recordings, never set per recording.
MUSCLE_OPTIONS = ("muscle", "ki", "kp", "B", "C", "beta")
#: identify options a SPEC may set in [identify] (the loads come from the recordings).
IDENTIFY_EXCLUDED = ("inputs", "ke", "M", "D", "force_series", "stimulus_events")
#: Points checked one by one before any work (beyond: each value alone, then at run time).
CHECK_POINTS_MAX = 20_000
CELL_FLAGS = ("--threads", "1", "--quiet")
_CWD_LOCK = threading.Lock()


@functools.lru_cache(maxsize=1)
def _parser():
    from rig.cli.app import build_parser
    return build_parser()


def task_parser(task: str):
    """The command's own argparse parser (``rig <task>``)."""
    sub = next(a for a in _parser()._actions if a.dest == "command")
    return sub.choices[task]


def _options(task: str) -> dict[str, object]:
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


# --------------------------------------------------------------------------- in the worker

def _run(argv: list[str]) -> tuple[str, str | None, dict | None]:
    """Run ``rig <argv>`` in-process: (status, error, the --json object or None)."""
    lines: list[str] = []
    try:
        args = _parser().parse_args(argv)
        with command_line(["rig", *argv]), captured() as lines:
            args.func(args)
        status, error = "ok", None
    except DivergenceError as exc:
        status, error = "failed", f"engine instability: {exc}"
    except (CheckFailed, OutputError) as exc:
        status, error = "failed", str(exc)
    except RigError as exc:
        status, error = "refused", str(exc)
    except MemoryError:
        status, error = "failed", "out of memory"
    except Exception as exc:   # noqa: BLE001 - a bug in one cell must not stop the others
        status, error = "failed", f"{type(exc).__name__}: {exc}"
    result = None
    for text in reversed(lines):
        try:
            result = json.loads(text)
            break
        except ValueError:
            continue
    return status, error, result if isinstance(result, dict) else None


def run_cell(job: dict) -> dict:
    """The worker side of one cell: run its command(s), time them, name the host."""
    t0 = time.perf_counter()
    if job.get("recordings"):
        status, error, result = _run_identify(job)
    else:
        status, error, result = _run(job["argv"])
    return {"status": status, "error": error, "result": result,
            "wall_s": time.perf_counter() - t0, "host": socket.gethostname()}


def _run_identify(job: dict):
    """The recordings (``rig response ... --out recN``), then ``rig identify``, in a temp folder.

    The folder is the working directory while the cell runs, so the files
    identify reports (``rec0/response.npz``) are the same on every worker.
    """
    with _CWD_LOCK, tempfile.TemporaryDirectory(prefix="rig-sweep-cell-") as tmp:
        here = os.getcwd()
        os.chdir(tmp)
        try:
            for j, argv in enumerate(job["recordings"]):
                status, error, _ = _run([*argv, "--out", f"rec{j}"])
                if status != "ok":
                    return status, f"recording {j} ({job['labels'][j]}): {error}", None
            return _run(job["argv"])
        finally:
            os.chdir(here)


# --------------------------------------------------------------------------- on the client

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
        self.seeded = "seed" in _options(self.name)
        self.n_streams = 1 if self.seeded else 0
        self.headline = tuple(spec.report.get("results") or self.headlines.get(self.name, ()))

    # the argv of one cell ------------------------------------------------------
    def argv(self, options: dict, seed: int | None) -> list[str]:
        words = [self.name, *option_argv({**self.spec.fixed, **options})]
        if seed is not None:
            words += ["--seed", str(seed)]
        return [*words, *CELL_FLAGS, "--json"]

    def job(self, cell):
        return run_cell, {"argv": self.argv(cell.options, cell.seeds[0] if cell.seeds else None)}

    def seed_columns(self, cell) -> dict:
        return {"seed": cell.seeds[0] if cell.seeds else None}

    def command(self, cell) -> str:
        return shlex.join(["rig", *self.job(cell)[1]["argv"]])

    def columns(self, cell) -> dict:
        return {}

    # checks before any work --------------------------------------------------
    def check(self, spec) -> None:
        known = _options(self.name)
        where_of = {k: "[fixed]" for k in spec.fixed}
        where_of.update({o: a.source for a in spec.axes for o in a.options})
        self._check_names(known, where_of, f"rig {self.name}")
        if not self.seeded and spec.seeds != 1:
            raise ParameterError(f"{spec.source_name}: seeds = {spec.seeds}, but rig {self.name} "
                                 "has no --seed (every repeat would be the same); allowed: "
                                 "seeds = 1")
        check_points(spec, lambda opts: self._preflight(self.argv(opts, 0 if self.seeded
                                                                  else None)))

    def _check_names(self, known: dict, where_of: dict, cmd: str) -> None:
        for k, where in where_of.items():
            if k in SWEEP_SET:
                raise ParameterError(f"{where} {k}: the sweep sets --{k} itself on every cell "
                                     f"(allowed: any other option of {cmd})")
            if k not in known:
                near = [o for o in known if o.replace("-", "_") == k.replace("-", "_")]
                hint = f"; did you mean {near[0]!r}?" if near else \
                    f"; see '{cmd} --help' for its options"
                raise ParameterError(f"{where} {k}: {cmd} has no option --{k}{hint}")

    @staticmethod
    def _preflight(argv: list[str]) -> None:
        args = _parser().parse_args(argv)
        with preflight():
            try:
                args.func(args)
            except Preflighted:
                return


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


class IdentifyTask(CommandTask):
    """``rig identify`` on recordings each cell simulates with ``rig response``."""

    def __init__(self, spec) -> None:
        self.spec = spec
        self.name = "identify"
        self.n_streams = len(spec.recordings) + 1
        self._truths: dict[int, dict] = {}       # per point: the same muscle for every seed
        self.headline = tuple(spec.report.get("results") or (
            "parameters.ki_g_per_mm.value", "parameters.kp_g_per_mm.value",
            "parameters.B_g_s_per_mm.value", "parameters.C_g.value",
            "parameters.beta_per_s.value", "parameters.k_g_per_mm.value"))

    def response_argv(self, options: dict, j: int, seed: int) -> list[str]:
        opts = {**self.spec.fixed, **options, **self.spec.recordings[j]}
        return ["response", *option_argv(opts), "--seed", str(seed), *CELL_FLAGS]

    def identify_argv(self, seed: int) -> list[str]:
        files = [f"rec{j}/response.npz" for j in range(len(self.spec.recordings))]
        return ["identify", *files, *option_argv(self.spec.identify), "--seed", str(seed),
                *CELL_FLAGS, "--json"]

    def job(self, cell):
        recs = [self.response_argv(cell.options, j, cell.seeds[j])
                for j in range(len(self.spec.recordings))]
        labels = [", ".join(f"{k}={v}" for k, v in r.items()) for r in self.spec.recordings]
        return run_cell, {"recordings": recs, "labels": labels,
                          "argv": self.identify_argv(cell.seeds[-1])}

    def seed_columns(self, cell) -> dict:
        cols = {"seed": cell.seeds[-1]}
        cols.update({f"seed.{j}": s for j, s in enumerate(cell.seeds[:-1])})
        cols["identify_seed"] = cell.seeds[-1]
        return cols

    def command(self, cell) -> str:
        job = self.job(cell)[1]
        parts = ['cd "$(mktemp -d)"']
        parts += [shlex.join(["rig", *a, "--out", f"rec{j}"])
                  for j, a in enumerate(job["recordings"])]
        parts.append(shlex.join(["rig", *job["argv"]]))
        return " && ".join(parts)

    def columns(self, cell) -> dict:
        if cell.point not in self._truths:
            self._truths[cell.point] = self._truth(cell.options)
        return self._truths[cell.point]

    def _truth(self, options: dict) -> dict:
        """The muscle the recordings simulate, in identify's names and units."""
        from rig.cli import options as o
        from rig.model import units
        from rig.theory.closed_form import k_effective
        args = _parser().parse_args(self.response_argv(options, 0, 0))
        m = o.muscle_from_args(args)
        p = m.to_paper_units()
        return {"truth.ki_g_per_mm": p["ki"], "truth.kp_g_per_mm": p["kp"],
                "truth.B_g_s_per_mm": p["B"], "truth.C_g": p["C"],
                "truth.beta_per_s": p["beta"],
                "truth.k_g_per_mm": units.stiffness_from_si(k_effective(m))}

    def check(self, spec) -> None:
        known = _options("response")
        where_of = {k: "[fixed]" for k in spec.fixed}
        where_of.update({o: a.source for a in spec.axes for o in a.options})
        for n, r in enumerate(spec.recordings, 1):
            for k in r:
                if k in MUSCLE_OPTIONS:
                    raise ParameterError(f"[[recording]] {n} {k}: the recordings of a cell share "
                                         "one muscle; set it in [fixed] or [axes]")
                where_of.setdefault(k, f"[[recording]] {n}")
        self._check_names(known, where_of, "rig response")
        ident = _options("identify")
        for k in spec.identify:
            if k in IDENTIFY_EXCLUDED or k.replace("-", "_") in IDENTIFY_EXCLUDED:
                raise ParameterError(f"[identify] {k}: the recordings carry their own loads and "
                                     "files; allowed: identify's fit options (method, delay, fix)")
        self._check_names(ident, {k: "[identify]" for k in spec.identify}, "rig identify")
        self._check_identify()

        def one(opts):
            for j in range(len(spec.recordings)):
                try:
                    self._preflight(self.response_argv(opts, j, 0))
                except ParameterError as exc:
                    raise ParameterError(f"[[recording]] {j + 1}: {exc}") from None
        check_points(spec, one)

    def _check_identify(self) -> None:
        from rig.cli import identify as ident
        from rig.cli import options as o
        try:
            args = _parser().parse_args(self.identify_argv(0))
            ident.load_options(args)
            delay = ident.delay_option(args)
            ident.fix_options(args)
            o.threads_option(args)
            if args.method == "sysid" and delay == "auto":
                raise ParameterError("--method sysid needs a given --delay (e.g. --delay 0); "
                                     "allowed with auto: freq, time, both")
        except ParameterError as exc:
            raise ParameterError(f"{self.spec.source_name}: [identify]: {exc}") from None


def task_for(spec):
    """The task of a SPEC (exit 2 for one the sweep cannot run)."""
    tasks = {"twitch": CommandTask, "response": CommandTask, "identify": IdentifyTask}
    if spec.task not in tasks:
        raise ParameterError(f"{spec.source_name}: task = {spec.task!r} is not a task a sweep "
                             f"runs; allowed: {', '.join(tasks)}")
    return tasks[spec.task](spec)

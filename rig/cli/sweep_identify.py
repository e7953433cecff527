"""A SPEC's ``task = "identify"`` cells: recordings simulated in memory, then ``rig identify``.

Each cell simulates its ``[[recording]]`` tables with ``rig response``'s
options (parsed once, in the main process, by :mod:`rig.cli.sweep_tasks`'s
rules) and identifies the muscle from them; the row holds what
``rig identify ... --json`` prints and the true parameters beside it
(``truth.*`` columns). :func:`rig.cli.sweep_tasks.task_for` finds this class
by name.
"""

from __future__ import annotations

import shlex

from rig.cli.sweep_tasks import (
    CELL_FLAGS,
    IDENTIFY_EXCLUDED,
    MUSCLE_OPTIONS,
    CommandTask,
    task_options,
    check_lists,
    check_points,
    flags_text,
    library_call,
    option_argv,
)
from rig.errors import ParameterError

__all__ = ["IdentifyTask"]


class IdentifyTask(CommandTask):
    """``rig identify`` on recordings each cell simulates with ``rig response``, in memory."""

    def __init__(self, spec) -> None:
        self.spec = spec
        self.name = "identify"
        self.n_streams = len(spec.recordings) + 1
        self._last = None
        self._ident: dict | None = None
        self._truths: dict[int, dict] = {}       # per point: the same muscle for every seed
        self.headline = tuple(spec.report.get("results") or (
            "parameters.ki_g_per_mm.value", "parameters.kp_g_per_mm.value",
            "parameters.B_g_s_per_mm.value", "parameters.C_g.value",
            "parameters.beta_per_s.value", "parameters.k_g_per_mm.value"))

    def response_argv(self, options: dict, j: int, seed: int) -> list[str]:
        opts = {**self.spec.fixed, **options, **self.spec.recordings[j]}
        return ["response", *option_argv(opts), "--seed", str(seed), *CELL_FLAGS]

    def names(self) -> list[str]:
        """The recordings as ``rig identify`` names their files (``rec0/response.npz``)."""
        return [f"rec{j}/response.npz" for j in range(len(self.spec.recordings))]

    def identify_argv(self, seed: int) -> list[str]:
        return ["identify", *self.names(), *option_argv(self.spec.identify), "--seed",
                str(seed), *CELL_FLAGS, "--json"]

    def labels(self) -> list[str]:
        return [", ".join(f"{k}={v}" for k, v in r.items()) for r in self.spec.recordings]

    def _point(self, cell) -> list[dict]:
        if self._last is None or self._last[0] != cell.point:
            self._last = (cell.point, [library_call(self.response_argv(cell.options, j, 0),
                                                    check=False)
                                       for j in range(len(self.spec.recordings))])
        return self._last[1]

    def identify_call(self) -> dict:
        """identify's own options as rig.identify's keyword arguments (parsed once)."""
        if self._ident is None:
            self._ident = library_call(self.identify_argv(0))
        return self._ident

    def job(self, cell):
        from rig.workflows.sweep.calls import run_cell
        try:
            recs = [{**c, "kwargs": {**c["kwargs"], "seed": cell.seeds[j]}}
                    for j, c in enumerate(self._point(cell))]
        except ParameterError as exc:        # past the points checked one by one
            return run_cell, {"kind": "refused", "error": str(exc)}
        ident = self.identify_call()
        return run_cell, {"kind": "identify", "recordings": recs, "names": self.names(),
                          "labels": self.labels(),
                          "kwargs": {**ident["kwargs"], "seed": cell.seeds[-1]},
                          "provenance": {"argv": ["rig", *self.identify_argv(cell.seeds[-1])]}}

    def message(self, cell, text: str, arguments) -> str:
        """A library error in the commands' words (identify's flags, then response's)."""
        return flags_text(text, arguments, ["identify", "response"])

    def seed_columns(self, cell) -> dict:
        cols = {"seed": cell.seeds[-1]}
        cols.update({f"seed.{j}": s for j, s in enumerate(cell.seeds[:-1])})
        cols["identify_seed"] = cell.seeds[-1]
        return cols

    def command(self, cell) -> str:
        # the recordings' own lines ("wrote rec0/response.npz") go to /dev/null, so the
        # line prints identify's JSON alone, as the row holds it
        parts = ['cd "$(mktemp -d)"']
        parts += [shlex.join(["rig", *self.response_argv(cell.options, j, cell.seeds[j]),
                              "--out", f"rec{j}"]) + " >/dev/null"
                  for j in range(len(self.spec.recordings))]
        parts.append(shlex.join(["rig", *self.identify_argv(cell.seeds[-1])]))
        return " && ".join(parts)

    def columns(self, cell) -> dict:
        if cell.point not in self._truths:
            self._truths[cell.point] = self._truth(cell.options)
        return self._truths[cell.point]

    def _truth(self, options: dict) -> dict:
        """The muscle the recordings simulate, in identify's names and units."""
        from rig.model import units
        from rig.theory.closed_form import k_effective
        m = library_call(self.response_argv(options, 0, 0), check=False)["kwargs"]["muscle"]
        p = m.to_paper_units()
        return {"truth.ki_g_per_mm": p["ki"], "truth.kp_g_per_mm": p["kp"],
                "truth.B_g_s_per_mm": p["B"], "truth.C_g": p["C"],
                "truth.beta_per_s": p["beta"],
                "truth.k_g_per_mm": units.stiffness_from_si(k_effective(m))}

    def check(self, spec) -> None:
        known = task_options("response")
        where_of = {k: "[fixed]" for k in spec.fixed}
        where_of.update({o: a.source for a in spec.axes for o in a.options})
        for n, r in enumerate(spec.recordings, 1):
            for k in r:
                if k in MUSCLE_OPTIONS:
                    raise ParameterError(f"[[recording]] {n} {k}: the recordings of a cell share "
                                         "one muscle; set it in [fixed] or [axes]")
                where_of.setdefault(k, f"[[recording]] {n}")
        self._check_names(known, where_of, "rig response")
        check_lists(spec, known)
        ident = task_options("identify")
        for k in spec.identify:
            if k in IDENTIFY_EXCLUDED or k.replace("-", "_") in IDENTIFY_EXCLUDED:
                raise ParameterError(f"[identify] {k}: the recordings carry their own loads and "
                                     "files; allowed: identify's fit options (method, delay, fix)")
        self._check_names(ident, {k: "[identify]" for k in spec.identify}, "rig identify")
        try:
            self.identify_call()          # identify's own options and the library's check
        except ParameterError as exc:
            raise ParameterError(f"{self.spec.source_name}: [identify]: {exc}") from None

        def one(opts):
            for j in range(len(spec.recordings)):
                try:
                    library_call(self.response_argv(opts, j, 0))
                except ParameterError as exc:
                    raise ParameterError(f"[[recording]] {j + 1}: {exc}") from None
        check_points(spec, one)

"""Baselines, tables and the convergence plot of ``rig regress`` (rig.workflows.regress).

Baselines
---------
A baseline is the report's JSON (:func:`save_baseline`). :func:`compare_baseline`
holds a new report to it cell by cell (key: case, integrator, dt):

* ``max_rel_error_discrete`` (round-off): only "still <= 1e-10"
  (rig.workflows.regress.DISCRETE_TOLERANCE); round-off may move freely below that.
* ``max_rel_error_continuous`` and ``max_rel_error_integrator``: within
  ``BASELINE_RTOL`` = 1e-6 relative (or ``BASELINE_ATOL`` = 1e-9 absolute,
  whichever is larger). Both come from the exact map and the closed form, not
  from the engine, so an engine upgrade must leave them alone; they move only
  by the round-off of the map and closed form (~1e-10 of the peak, the
  accuracy of rig.theory.discrete_map.network_twitch) or when the rig's definitions
  (node-mass rule, map) change, which is what the comparison is there to flag.
* skipped/passed status, cell presence and node masses (1e-12 relative:
  pure arithmetic) must match; ``steps_per_s`` is not compared.

The lever's cells (``lever_cells``, rig.workflows.regress_lever; key: case,
integrator, dt) are held the same way: ``max_rel_error_discrete`` still
<= 1e-10, ``max_rel_error_continuous`` (map vs the closed form, engine-free)
within the same tolerance, node masses, presence and passed status. A
baseline written before the lever cells existed has no ``lever_cells``: the
load cells are compared and :func:`baseline_notes` says the lever's were not.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

from rig.io.recording import atomic_write
from rig.workflows.regress import DISCRETE_TOLERANCE, RegressReport

#: Relative tolerance on the continuous and integrator error figures.
BASELINE_RTOL = 1e-6
#: Absolute floor of that tolerance, fraction of the peak (their round-off, ~1e-10, x10).
BASELINE_ATOL = 1e-9
#: Node masses are arithmetic on the parameters: round-off only.
MASS_RTOL = 1e-12


def save_baseline(report: RegressReport, path) -> Path:
    """Write the report's JSON to ``path`` (atomically) as a baseline."""
    path = Path(path)
    atomic_write(path, (json.dumps(report.to_dict(), indent=1) + "\n").encode())
    return path


#: Baseline files this version reads (files without the key are version 1).
BASELINE_FORMAT_VERSIONS = (1,)
#: Keys every baseline cell must have, with the types they may take.
_CELL_KEYS = {
    "case": (str,), "integrator": (str,), "dt_s": (int, float), "skipped": (str, type(None)),
    "passed": (bool, type(None)), "node_mass_m1_kg": (int, float, type(None)),
    "node_mass_m2_kg": (int, float, type(None)),
    "max_rel_error_discrete": (int, float, type(None)),
    "max_rel_error_continuous": (int, float, type(None)),
    "max_rel_error_integrator": (int, float, type(None)),
}


#: Keys every baseline lever cell must have, with the types they may take.
_LEVER_CELL_KEYS = {
    "case": (str,), "integrator": (str,), "dt_s": (int, float), "passed": (bool,),
    "node_mass_m1_kg": (int, float, type(None)), "node_mass_m2_kg": (int, float, type(None)),
    "max_rel_error_discrete": (int, float, type(None)),
    "max_rel_error_continuous": (int, float, type(None)),
}


def _check_cells(path, d: dict, key: str, keys: dict) -> None:
    from rig.errors import ParameterError
    for i, c in enumerate(d[key]):
        if not isinstance(c, dict):
            raise ParameterError(f"{str(path)!r}: {key}[{i}] is not an object")
        for k, types in keys.items():
            if k not in c:
                raise ParameterError(f"{str(path)!r}: {key}[{i}] has no {k!r}")
            if not isinstance(c[k], types) or (isinstance(c[k], bool) and bool not in types):
                raise ParameterError(f"{str(path)!r}: {key}[{i}].{k} = {c[k]!r} has the "
                                     "wrong type")


def load_baseline(path, *, engine: str | None = None) -> dict:
    """Read and check a baseline written by :func:`save_baseline`, before any run.

    Parameters
    ----------
    path : path-like
        The baseline JSON.
    engine : str, optional
        The engine of the run it will be compared with; a baseline recorded
        with another engine is refused.

    Raises
    ------
    ParameterError
        If the file is not a baseline: not a JSON object, an unknown
        ``format_version``, no cells, a cell (or lever cell) without the keys
        and types the comparison needs, or another engine.
    OSError, ValueError
        If the file cannot be read or is not JSON.
    """
    from rig.errors import ParameterError
    with open(path) as fh:
        d = json.load(fh)
    if not isinstance(d, dict):
        raise ParameterError(f"{str(path)!r} is not a baseline (a JSON object with 'cells'); "
                             f"found a JSON {type(d).__name__}")
    version = d.get("format_version", 1)
    if isinstance(version, bool) or version not in BASELINE_FORMAT_VERSIONS:
        raise ParameterError(f"{str(path)!r} has format_version = {version!r}; allowed: "
                             f"{', '.join(map(str, BASELINE_FORMAT_VERSIONS))} (a newer rig "
                             "wrote it, or it is not a baseline)")
    cells = d.get("cells")
    if not isinstance(cells, list) or not cells:
        raise ParameterError(f"{str(path)!r} has no cells; allowed: a baseline written by "
                             "rig regress --save-baseline")
    _check_cells(path, d, "cells", _CELL_KEYS)
    if "lever_cells" in d:
        if not isinstance(d["lever_cells"], list):
            raise ParameterError(f"{str(path)!r}: lever_cells is not a list")
        _check_cells(path, d, "lever_cells", _LEVER_CELL_KEYS)
    if engine is not None and d.get("engine", "mujoco") != engine:
        raise ParameterError(f"{str(path)!r} was recorded with engine {d.get('engine')!r}; "
                             f"this run tests engine {engine!r}; allowed: a baseline of the "
                             "same engine")
    return d


def _key(c: dict) -> tuple:
    return (c["case"], c["integrator"], float(f"{c['dt_s']:.12g}"))


def _cell_label(key: tuple) -> str:
    return f"{key[0]} / {key[1]} / dt={key[2]:g} s"


def compare_baseline(report: RegressReport, baseline: dict) -> list[str]:
    """Problems of ``report`` against a baseline dict; empty when it holds.

    Each problem is one line naming the cell (case / integrator / dt) and
    the figure that moved, with both values; the lever's cells are named
    ``lever <case> / ...``. A baseline without ``lever_cells`` holds the load
    cells only (:func:`baseline_notes`).
    """
    d = report.to_dict()
    problems = _compare_cells(d["cells"], baseline.get("cells", []))
    if "lever_cells" in baseline:
        problems += _compare_cells(d["lever_cells"], baseline["lever_cells"], prefix="lever ",
                                   figures=("max_rel_error_continuous",))
    return problems


def baseline_notes(report: RegressReport, baseline: dict) -> list[str]:
    """What the comparison left out, one line each (not problems: they do not fail the run)."""
    if "lever_cells" not in baseline and report.lever_cells:
        return [f"the baseline has no lever cells (written before rig regress ran the lever); "
                f"the {len(report.lever_cells)} lever cell(s) of this run were not compared, "
                "the load cells were"]
    return []


def _compare_cells(new_cells: list, old_cells: list, prefix: str = "",
                   figures=("max_rel_error_continuous", "max_rel_error_integrator")) -> list[str]:
    """Problems of one list of cells against the baseline's (module docstring)."""
    new = {_key(c): c for c in new_cells}
    old = {_key(c): c for c in old_cells}

    def _label(key: tuple) -> str:
        return prefix + _cell_label(key)

    problems = []
    for k in old.keys() - new.keys():
        problems.append(f"{_label(k)}: in the baseline but not in this run")
    for k in new.keys() - old.keys():
        problems.append(f"{_label(k)}: not in the baseline")
    for k in sorted(new.keys() & old.keys()):
        a, b = new[k], old[k]
        if (a.get("skipped") is None) != (b.get("skipped") is None):
            problems.append(f"{_label(k)}: skipped is {a['skipped']!r}, baseline "
                            f"{b['skipped']!r}")
            continue
        for name in ("node_mass_m1_kg", "node_mass_m2_kg"):
            x, y = a[name], b[name]
            if (x is None) != (y is None) or (x is not None and abs(x - y) > MASS_RTOL * abs(y)):
                problems.append(f"{_label(k)}: {name} = {x!r}, baseline {y!r}")
        if a.get("skipped") is not None:
            continue
        e = a["max_rel_error_discrete"]
        if e is None or not e <= DISCRETE_TOLERANCE:
            problems.append(f"{_label(k)}: max_rel_error_discrete = {e!r} > "
                            f"{DISCRETE_TOLERANCE:g} (baseline {b['max_rel_error_discrete']!r})")
        for name in figures:
            x, y = a[name], b[name]
            if x is None or y is None:
                if x != y:
                    problems.append(f"{_label(k)}: {name} = {x!r}, baseline {y!r}")
                continue
            tol = max(BASELINE_RTOL * abs(y), BASELINE_ATOL)
            if not abs(x - y) <= tol:
                problems.append(f"{_label(k)}: {name} = {x:.10g}, baseline {y:.10g} "
                                f"(moved {abs(x - y):.3g} > {tol:.3g})")
        if a["passed"] != b["passed"]:
            problems.append(f"{_label(k)}: passed is {a['passed']}, baseline {b['passed']}")
    return problems


# --------------------------------------------------------------------------- table

def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.4g} %"


def _sci(x) -> str:
    return "-" if x is None else f"{x:.2g}"


def markdown_table(report: RegressReport) -> str:
    """The cells and the observed orders as Markdown tables."""
    d = report.to_dict()
    lines = [f"`rig regress`: engine {d['engine']}, MuJoCo {d['mujoco_version']}: "
             + ("**passed**" if d["passed"] else "**FAILED**"), "",
             "| case | integrator | dt (s) | engine vs map | map vs Eq. 7 | integration error "
             "| m1 (kg) | m2 (kg) | steps/s | result |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for c in d["cells"]:
        result = ("skipped: " + c["skipped"]) if c["skipped"] else \
            ("pass" if c["passed"] else "**FAIL**")
        sps = "-" if c["steps_per_s"] is None else f"{c['steps_per_s']:.3g}"
        lines.append(f"| {c['case']} | {c['integrator']} | {c['dt_s']:g} | "
                     f"{_sci(c['max_rel_error_discrete'])} | "
                     f"{_pct(c['max_rel_error_continuous'])} | "
                     f"{_pct(c['max_rel_error_integrator'])} | {c['node_mass_m1_kg']:.3g} | "
                     f"{'-' if c['node_mass_m2_kg'] is None else format(c['node_mass_m2_kg'], '.3g')}"
                     f" | {sps} | {result} |")
    lines += ["", "Errors: fraction of the Eq. 7 twitch peak (max over the record, transducer "
              "force); engine vs map must be <= " f"{DISCRETE_TOLERANCE:g}.", "",
              "| case | integrator | observed order |", "|---|---|---|"]
    for o in d["orders"]:
        v = "-" if o["observed_order"] is None else f"{o['observed_order']:.3f}"
        lines.append(f"| {o['case']} | {o['integrator']} | {v} |")
    return "\n".join(lines + _lever_table(d["lever_cells"])) + "\n"


def _lever_table(cells: list) -> list[str]:
    """The lever cells' Markdown table (none: a line saying so)."""
    if not cells:
        return ["", "No lever cells ran (the lever runs on MuJoCo, implicitfast or implicit)."]
    lines = ["", "| lever case | mode | integrator | dt (s) | engine vs map | map vs closed form "
             "| m1 (kg) | steps/s | result |", "|---|---|---|---|---|---|---|---|---|"]
    for c in cells:
        sps = "-" if c["steps_per_s"] is None else f"{c['steps_per_s']:.3g}"
        m1 = "-" if c["node_mass_m1_kg"] is None else f"{c['node_mass_m1_kg']:.3g}"
        lines.append(f"| {c['case']} | {c['mode']} | {c['integrator']} | {c['dt_s']:g} | "
                     f"{_sci(c['max_rel_error_discrete'])} | "
                     f"{_pct(c['max_rel_error_continuous'])} | {m1} | {sps} | "
                     f"{'pass' if c['passed'] else '**FAIL**'} |")
    return lines + ["", "Lever errors: fraction of the peak of the measured channel (force in "
                    "length mode, length in force mode); the closed form is Eq. (1) with the "
                    "lever's input imposed, massless; engine vs map must be <= "
                    f"{DISCRETE_TOLERANCE:g}."]


# --------------------------------------------------------------------------- plot

def plot_convergence(report: RegressReport, path) -> Path:
    """Log-log integration error (solid) and error vs Eq. 7 (dashed) against dt, per integrator.

    One panel per integrator, one colour per case; written as PNG (Agg).
    """
    import matplotlib

    from rig.output.plots import subplots

    cells = [c for c in report.cells if c.skipped is None]
    integrators = list(dict.fromkeys(c.integrator for c in report.cells))
    cases = list(dict.fromkeys(c.case for c in report.cells))
    ncol = min(2, max(1, len(integrators)))
    nrow = math.ceil(len(integrators) / ncol)
    fig, axes = subplots(nrow, ncol, figsize=(6.5 * ncol, 4.5 * nrow), squeeze=False)
    colours = matplotlib.colormaps["tab20"].colors
    for ax, integ in zip(axes.flat, integrators):
        for j, case in enumerate(cases):
            cs = sorted((c for c in cells if c.case == case and c.integrator == integ),
                        key=lambda c: c.dt_s)
            pts = [(c.dt_s, c.max_rel_error_integrator, c.max_rel_error_continuous) for c in cs
                   if c.max_rel_error_integrator is not None
                   and math.isfinite(c.max_rel_error_integrator)]
            if not pts:
                continue
            col = colours[j % len(colours)]
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], "o-", color=col, label=case,
                      ms=3)
            ax.loglog([p[0] for p in pts], [p[2] for p in pts], "--", color=col, lw=0.8)
        ax.set_title(integ)
        ax.set_xlabel("dt (s)")
        ax.set_ylabel("max error / Eq. 7 peak")
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[len(integrators):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7)
    fig.suptitle("rig regress: integration error (solid) and error vs Eq. 7 (dashed)")
    fig.tight_layout(rect=(0, 0.12 if len(cases) > 6 else 0.08, 1, 0.96))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    path = Path(path)
    atomic_write(path, buf.getvalue())
    return path

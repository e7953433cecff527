"""The regression matrix's shared pieces: its tolerance, its muscles, its results.

``rig regress`` (:mod:`rig.workflows.regress`, the loads' twitch cells, and
:mod:`rig.workflows.regress_lever`, the lever's cells) fills a
:class:`RegressReport`: the loads' :class:`CellResult` rows, their observed
orders (:class:`OrderResult`) and the lever's cells
(:class:`rig.workflows.regress_lever.LeverCellResult`). A cell passes when its
engine trace equals the exact discrete map of the integrator's update within
``DISCRETE_TOLERANCE`` of the peak; the report passes when every cell that ran
passed, lever cells included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rig.model.params import Load, Muscle

#: Engine vs exact map, fraction of the peak: round-off only.
DISCRETE_TOLERANCE = 1e-10

#: Muscles beyond the presets (paper units: g/mm, g*s/mm, g, 1/s).
STIFF_FAST = Muscle.from_paper_units(ki=500.0, kp=200.0, B=9.0, C=1000.0, beta=40.0)
SLOW_SOFT = Muscle.from_paper_units(ki=100.0, kp=30.0, B=8.0, C=200.0, beta=5.0)


def json_float(x: float | None) -> float | None:
    """``x`` as a JSON number: None for None, inf or nan."""
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass(frozen=True, eq=False)
class CellResult:
    """One (case, integrator, dt) cell; error figures are fractions of the Eq. 7 peak.

    ``skipped`` is None for a cell that ran, else the reason; a skipped cell
    has no figures and ``passed`` None. ``note`` (not in the JSON) says why
    a cell failed.
    """

    case: str
    muscle: Muscle
    load: Load
    integrator: str
    dt_s: float
    duration_s: float
    node_mass_m1_kg: float
    node_mass_m2_kg: float | None
    max_rel_error_discrete: float | None = None
    max_rel_error_continuous: float | None = None
    max_rel_error_integrator: float | None = None
    steps_per_s: float | None = None
    passed: bool | None = None
    skipped: str | None = None
    note: str = ""
    max_rel_error_vs_mujoco: float | None = None

    def to_dict(self) -> dict:
        """The cell's JSON object (SI; ke null when isometric)."""
        return {"case": self.case, "muscle_si": self.muscle.to_si(),
                "load_si": self.load.to_dict("si"), "integrator": self.integrator,
                "dt_s": self.dt_s, "duration_s": self.duration_s,
                "node_mass_m1_kg": self.node_mass_m1_kg, "node_mass_m2_kg": self.node_mass_m2_kg,
                "max_rel_error_discrete": json_float(self.max_rel_error_discrete),
                "max_rel_error_continuous": json_float(self.max_rel_error_continuous),
                "max_rel_error_integrator": json_float(self.max_rel_error_integrator),
                "steps_per_s": json_float(self.steps_per_s), "passed": self.passed,
                "skipped": self.skipped,
                "max_rel_error_vs_mujoco": json_float(self.max_rel_error_vs_mujoco)}


@dataclass(frozen=True)
class OrderResult:
    """Observed convergence order of the integration error of one (case, integrator).

    ``observed_order`` is None with fewer than two usable cells; ``dts_s``
    are the timesteps the slope was fitted on.
    """

    case: str
    integrator: str
    observed_order: float | None
    dts_s: tuple = ()

    def to_dict(self) -> dict:
        return {"case": self.case, "integrator": self.integrator,
                "observed_order": self.observed_order}


@dataclass(frozen=True, eq=False)
class RegressReport:
    """The whole matrix: the loads' cells, their orders, the lever's cells, and what ran it.

    ``lever_cells`` are :class:`rig.workflows.regress_lever.LeverCellResult`
    (empty when none ran: another engine than MuJoCo, or no integrator the
    lever's map covers).
    """

    cells: list
    orders: list
    mujoco_version: str
    engine: str
    settings: dict = field(default_factory=dict)
    lever_cells: list = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """True when every cell that ran passed, lever cells too (and a load cell ran)."""
        ran = [c for c in self.cells if c.skipped is None]
        return bool(ran) and all(c.passed for c in ran) and all(c.passed
                                                                for c in self.lever_cells)

    @property
    def failed_cells(self) -> list:
        """The cells that ran and failed: the loads' first, then the lever's."""
        return [c for c in [*self.cells, *self.lever_cells] if c.skipped is None and not c.passed]

    def to_dict(self) -> dict:
        """The JSON of ``rig regress --json``."""
        return {"passed": self.passed, "mujoco_version": self.mujoco_version,
                "engine": self.engine, "cells": [c.to_dict() for c in self.cells],
                "orders": [o.to_dict() for o in self.orders],
                "lever_cells": [c.to_dict() for c in self.lever_cells]}

    def worst_discrete(self) -> dict:
        """Worst engine-vs-map error per integrator over the cells that ran (None if none)."""
        out = {}
        for c in self.cells:
            if c.skipped is None:
                e = math.inf if c.max_rel_error_discrete is None else c.max_rel_error_discrete
                out[c.integrator] = max(out.get(c.integrator, 0.0), e)
        return out

    def worst_lever_discrete(self) -> dict:
        """Worst engine-vs-map error of the lever's cells per (mode, integrator)."""
        out = {}
        for c in self.lever_cells:
            e = math.inf if c.max_rel_error_discrete is None else c.max_rel_error_discrete
            key = f"{c.mode} {c.integrator}"
            out[key] = max(out.get(key, 0.0), e)
        return out

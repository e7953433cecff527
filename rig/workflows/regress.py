"""``rig regress``: the engine against the exact discrete map, to round-off.

A matrix of cases (the verify loads on plantaris plus muscles beyond the
presets) x integrators x a dt ladder. Each cell is a single twitch from
t = 0 (stimulus and logging conventions of ``rig twitch``), simulated by the
engine (all cells of an integrator in one call, on threads) and reported as:

* ``max_rel_error_discrete``: engine vs the exact map (rig.theory.discrete_map,
  iterated step by step). Must be <= ``DISCRETE_TOLERANCE`` = 1e-10: the map
  is the engine's own arithmetic in exact form, so only round-off may remain
  (measured 5e-16 ... 6e-13 of the peak). The only figure that fails a cell.
* ``max_rel_error_continuous``: map vs the paper's massless Eq. (7): what a
  user gets (rig.theory.predict.predicted_max_rel_error).
* ``max_rel_error_integrator``: map vs the continuous model of the same
  network with its node masses (rig.theory.discrete_map.network_twitch): the
  integration error alone.
* ``steps_per_s``: the engine's throughput on the call that ran the cell
  (every cell of that integrator, all threads): steps / wall-clock second.

Relative errors are max |difference| / max |Eq. 7 twitch| over the record,
transducer force. A cell whose load node would be heavier than a load mass
0 < M by more than 1 % (rig.theory.predict.node_mass_alters_load: the simulated load
would not be the load asked for) is skipped with the reason; elastic loads
(M = 0) and the isometric clamp are always run. A divergence is a failed cell.

Per (case, integrator) the observed convergence order is the least-squares
slope of log(max_rel_error_integrator) against log(dt) over the cells with
dt <= ``ORDER_FIT_MAX_DT`` (the asymptotic part of the ladder), measured.

The engine is one seam: a callable ``(conditions, nthread) -> recordings``
(:func:`engine_function`); ``engine="mujoco"`` is rig.engines.mujoco.simulate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from rig.theory.discrete_map import MAPPED_INTEGRATORS, network_twitch, run_maps, step_matrices
from rig.errors import DivergenceError, ParameterError
from rig.workflows.experiments import twitch_condition
from rig.model.builder import check_integrator, node_masses
from rig.model.params import Load, Muscle, preset
from rig.theory.predict import eq7_twitch, load_mass_excess, LOAD_MASS_TOLERANCE
from rig.io.recording import Recording
from rig.engines import Condition, simulate
from rig.workflows.verify import verify_loads

#: Engine vs exact map, fraction of the Eq. 7 peak: round-off only.
DISCRETE_TOLERANCE = 1e-10
#: The order fit uses cells with dt <= this, s (the asymptotic part of the ladder).
ORDER_FIT_MAX_DT = 1e-4
#: Integration errors below this are at the round-off floor of the continuous
#: reference (~1e-10 of the peak, rig.discrete_map.network_twitch) and stay out of the fit.
ORDER_FIT_FLOOR = 1e-9
#: The full dt ladder, s (1e-3 s down to 1e-5 s; each divides the 1e-3 s analysis interval).
FULL_DTS = (1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5)
#: The quick ladder, s (the asymptotic part only).
QUICK_DTS = (1e-4, 5e-5, 2e-5, 1e-5)
#: Twitch record of the full matrix, s (rig twitch's default).
FULL_DURATION_S = 1.0
#: Twitch record of the quick matrix, s (peaks and the first oscillations of every quick case).
QUICK_DURATION_S = 0.3
#: Integrators of the matrix: every one the exact map covers.
REGRESS_INTEGRATORS = MAPPED_INTEGRATORS

#: Muscles beyond the presets (paper units: g/mm, g*s/mm, g, 1/s).
STIFF_FAST = Muscle.from_paper_units(ki=500.0, kp=200.0, B=9.0, C=1000.0, beta=40.0)
SLOW_SOFT = Muscle.from_paper_units(ki=100.0, kp=30.0, B=8.0, C=200.0, beta=5.0)

EngineFn = Callable[[Sequence[Condition], "int | None"], list]
ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class RegressCase:
    """One muscle on one load, with its twitch record length (s)."""

    name: str
    muscle: Muscle
    load: Load
    duration_s: float = FULL_DURATION_S


def regress_cases(quick: bool = False) -> list[RegressCase]:
    """The cases of the full (or quick) matrix.

    Full: the verify loads on plantaris; a stiff fast muscle (ki 500, kp 200,
    B 9, C 1000, beta 40) on ke = 3000 g/mm with 20 g; Table 1's mean muscle
    on a heavy load (ke 66 g/mm, 1500 g); a slow soft muscle (ki 100, kp 30,
    B 8, C 200, beta 5) on a soft damped inertial load (ke 20, 100 g, D 0.5),
    recorded for 2 s (its slowest mode decays as ~exp(-5 t)). Quick: plantaris
    isometric, ke = 66 and ke = 66 with 300 g, and the stiff fast case, 0.3 s.
    """
    L = Load.from_paper_units
    plantaris = preset("plantaris")
    if quick:
        picks = {"isometric", "elastic ke=66", "ke=66 M=300g"}
        cases = [RegressCase(f"plantaris {n}", plantaris, ld, QUICK_DURATION_S)
                 for n, ld in verify_loads() if n in picks]
        return cases + [RegressCase("stiff fast ke=3000 M=20g", STIFF_FAST,
                                    L(ke=3000.0, M=20.0), QUICK_DURATION_S)]
    cases = [RegressCase(f"plantaris {n}", plantaris, ld) for n, ld in verify_loads()]
    return cases + [
        RegressCase("stiff fast ke=3000 M=20g", STIFF_FAST, L(ke=3000.0, M=20.0)),
        RegressCase("table1 ke=66 M=1500g", preset("table1"), L(ke=66.0, M=1500.0)),
        RegressCase("slow soft ke=20 M=100g D=0.5", SLOW_SOFT, L(ke=20.0, M=100.0, D=0.5),
                    duration_s=2.0),
    ]


# --------------------------------------------------------------------------- results

def _num(x: float | None) -> float | None:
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
                "max_rel_error_discrete": _num(self.max_rel_error_discrete),
                "max_rel_error_continuous": _num(self.max_rel_error_continuous),
                "max_rel_error_integrator": _num(self.max_rel_error_integrator),
                "steps_per_s": _num(self.steps_per_s), "passed": self.passed,
                "skipped": self.skipped,
                "max_rel_error_vs_mujoco": _num(self.max_rel_error_vs_mujoco)}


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
    """The whole matrix: cells, orders, and what ran it."""

    cells: list
    orders: list
    mujoco_version: str
    engine: str
    settings: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """True when every cell that ran passed (and at least one ran)."""
        ran = [c for c in self.cells if c.skipped is None]
        return bool(ran) and all(c.passed for c in ran)

    @property
    def failed_cells(self) -> list:
        return [c for c in self.cells if c.skipped is None and not c.passed]

    def to_dict(self) -> dict:
        """The JSON of ``rig regress --json``."""
        return {"passed": self.passed, "mujoco_version": self.mujoco_version,
                "engine": self.engine, "cells": [c.to_dict() for c in self.cells],
                "orders": [o.to_dict() for o in self.orders]}

    def worst_discrete(self) -> dict:
        """Worst engine-vs-map error per integrator over the cells that ran (None if none)."""
        out = {}
        for c in self.cells:
            if c.skipped is None:
                e = math.inf if c.max_rel_error_discrete is None else c.max_rel_error_discrete
                out[c.integrator] = max(out.get(c.integrator, 0.0), e)
        return out


# --------------------------------------------------------------------------- engine seam

def engine_function(engine: str | EngineFn = "mujoco") -> tuple[str, EngineFn]:
    """The engine seam: ``(name, fn)`` with ``fn(conditions, nthread) -> list[Recording]``.

    A string names an engine of rig.engines.mujoco.simulate; a callable is used as
    it is (its ``__name__`` names it in the report).
    """
    if callable(engine):
        return getattr(engine, "__name__", "custom"), engine
    if not isinstance(engine, str):
        raise ParameterError(f"engine = {engine!r} is not an engine name or a callable")
    if engine == "mujoco":
        return engine, lambda conds, nthread: simulate(conds, nthread=nthread)
    return engine, lambda conds, nthread: simulate(conds, nthread=nthread, engine=engine)


def _run_batch(fn: EngineFn, conds: list, nthread) -> tuple[list, float]:
    """Run conditions; on a divergence, run them one by one so each failure is a cell's."""
    t0 = time.perf_counter()
    try:
        recs = list(fn(conds, nthread))
        return recs, time.perf_counter() - t0
    except DivergenceError:
        pass
    t0 = time.perf_counter()
    recs = []
    for c in conds:
        try:
            recs.append(fn([c], nthread)[0])
        except DivergenceError as exc:
            recs.append(exc)
    return recs, time.perf_counter() - t0


# --------------------------------------------------------------------------- the matrix

def _masses(case: RegressCase, dt: float, integrator: str) -> tuple[float, float | None]:
    nm = node_masses(case.muscle, case.load, dt, integrator)
    return nm.m1, (None if case.load.is_isometric else nm.m2)


def _skip_reason(case: RegressCase, dt: float, integrator: str) -> str | None:
    excess = load_mass_excess(case.muscle, case.load, dt, integrator)
    if excess <= LOAD_MASS_TOLERANCE:
        return None
    m2 = node_masses(case.muscle, case.load, dt, integrator).m2
    return (f"node mass m2 = {1e3 * m2:.4g} g exceeds the load mass M = {1e3 * case.load.M:g} g "
            f"by {100 * excess:.3g} % (> {100 * LOAD_MASS_TOLERANCE:g} %) at dt = {dt:g} s")


def _engine_masses(case: RegressCase, dt: float, integrator: str, rec) -> tuple:
    """Node masses the engine reports having simulated (the rule's, if it does not say)."""
    m1, m2 = _masses(case, dt, integrator)
    if isinstance(rec, Recording):
        v1, v2 = rec.meta.get("node_mass_m1_kg"), rec.meta.get("node_mass_m2_kg")
        m1 = m1 if v1 is None else float(v1)
        m2 = None if case.load.is_isometric else (m2 if v2 is None else float(v2))
    return m1, m2


def _analyse(case: RegressCase, cond: Condition, rec, integrator: str, steps_per_s,
             masses: tuple, dmap, g_map: np.ndarray, cache: dict, ref=None) -> CellResult:
    """Compare one engine recording (or the DivergenceError it raised) with the map."""
    dt, n = cond.dt, g_map.size
    m1, m2 = masses
    key = (case.name, dt, n)
    if key not in cache:
        cache[key] = eq7_twitch(case.muscle, case.load, dt, n)
    g_eq7 = cache[key]
    g_net = network_twitch(dmap.network, dt, n)
    scale = float(np.max(np.abs(g_eq7)))
    with np.errstate(over="ignore", invalid="ignore"):
        e_cont = float(np.max(np.abs(g_map - g_eq7)) / scale)
        e_int = float(np.max(np.abs(g_map - g_net)) / scale)
    common = dict(case=case.name, muscle=case.muscle, load=case.load, integrator=integrator,
                  dt_s=dt, duration_s=case.duration_s, node_mass_m1_kg=m1, node_mass_m2_kg=m2,
                  max_rel_error_continuous=e_cont, max_rel_error_integrator=e_int,
                  steps_per_s=steps_per_s)
    if not isinstance(rec, Recording):
        return CellResult(**common, passed=False, note=f"engine: {rec}")
    if rec.g_N.shape != g_map.shape:
        return CellResult(**common, passed=False,
                          note=f"engine logged {rec.g_N.size} rows, the map {g_map.size}")
    with np.errstate(over="ignore", invalid="ignore"):
        e_disc = float(np.max(np.abs(rec.g_N - g_map)) / scale)
    ok = math.isfinite(e_disc) and e_disc <= DISCRETE_TOLERANCE
    note = "" if ok else (f"engine vs exact map {e_disc:.3g} of the peak > {DISCRETE_TOLERANCE:g}"
                          if math.isfinite(e_disc) else "non-finite engine or map output")
    e_ref = None
    if ref is not None:
        # another engine is also held to MuJoCo's own trace, cell by cell
        if not isinstance(ref, Recording) or ref.g_N.shape != rec.g_N.shape:
            e_ref = math.inf
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                e_ref = float(np.max(np.abs(rec.g_N - ref.g_N)) / scale)
        if not (math.isfinite(e_ref) and e_ref <= DISCRETE_TOLERANCE):
            ok = False
            note = (note + "; " if note else "") + f"engine vs MuJoCo {e_ref:.3g} of the peak"
    return CellResult(**common, max_rel_error_discrete=e_disc, passed=ok, note=note,
                      max_rel_error_vs_mujoco=e_ref)


def _map_outputs(runs: list) -> list:
    """The exact map's twitch of every run cell, cells of one shape iterated side by side."""
    maps = []
    for case, integ, cond, rec, _ in runs:
        m1, m2 = _engine_masses(case, cond.dt, integ, rec)
        maps.append(((m1, m2), step_matrices(case.muscle, case.load, cond.dt, integ,
                                             (m1, 0.0 if m2 is None else m2))))
    groups: dict[tuple, list[int]] = {}
    for i, (_, _, cond, _, _) in enumerate(runs):
        counts = cond.stimulus.counts(cond.dt)
        groups.setdefault((maps[i][1].A.shape, counts.tobytes()), []).append(i)
    out: list = [None] * len(runs)
    for idx in groups.values():
        counts = runs[idx[0]][2].stimulus.counts(runs[idx[0]][2].dt)
        for i, r in zip(idx, run_maps([maps[i][1] for i in idx], counts)):
            out[i] = (maps[i][0], maps[i][1], r.g_N)
    return out


def observed_orders(cells: Sequence[CellResult],
                    max_dt: float = ORDER_FIT_MAX_DT) -> list[OrderResult]:
    """Least-squares slope of log(max_rel_error_integrator) vs log(dt) per (case, integrator).

    Uses the cells that ran, with dt <= ``max_dt`` and a finite error above
    ``ORDER_FIT_FLOOR``; None when fewer than two remain.
    """
    groups: dict[tuple, list] = {}
    for c in cells:
        groups.setdefault((c.case, c.integrator), []).append(c)
    out = []
    for (case, integ), cs in groups.items():
        pts = [(c.dt_s, c.max_rel_error_integrator) for c in cs
               if c.skipped is None and c.dt_s <= max_dt * (1 + 1e-9)
               and c.max_rel_error_integrator is not None
               and math.isfinite(c.max_rel_error_integrator)
               and c.max_rel_error_integrator > ORDER_FIT_FLOOR]
        pts.sort()
        order = None
        if len({p[0] for p in pts}) >= 2:
            x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
            order = float(np.polyfit(x, y, 1)[0])
        out.append(OrderResult(case=case, integrator=integ, observed_order=order,
                               dts_s=tuple(p[0] for p in pts)))
    return out


def run_regress(*, quick: bool = False, cases: Sequence[RegressCase] | None = None,
                integrators: Sequence[str] | None = None, dts: Sequence[float] | None = None,
                engine: str | EngineFn = "mujoco", nthread: int | None = None,
                progress: ProgressFn | None = None) -> RegressReport:
    """Run the regression matrix.

    Parameters
    ----------
    quick : bool
        The quick matrix (4 cases x 4 integrators x 4 dts, 0.3 s twitches).
    cases, integrators, dts : sequences, optional
        Override the matrix (defaults: :func:`regress_cases`,
        ``REGRESS_INTEGRATORS``, ``FULL_DTS``/``QUICK_DTS``).
    engine : str or callable
        See :func:`engine_function`.
    nthread : int, optional
        Engine threads (default: the machine's cores).
    progress : callable, optional
        ``progress(cells_done, cells_total)``.

    Returns
    -------
    RegressReport
    """
    cases = list(regress_cases(quick) if cases is None else cases)
    integrators = list(REGRESS_INTEGRATORS if integrators is None else integrators)
    for integ in integrators:
        check_integrator(integ, allowed=REGRESS_INTEGRATORS)
    dts = tuple(QUICK_DTS if quick else FULL_DTS) if dts is None else tuple(dts)
    if not cases or not integrators or not dts:
        raise ParameterError("the regression matrix is empty; allowed: at least one case, "
                             "integrator and dt")
    name, fn = engine_function(engine)
    _, ref_fn = engine_function("mujoco")
    with_reference = name != "mujoco"
    refs: list = []
    total = len(cases) * len(integrators) * len(dts)
    cells: list[CellResult] = []
    runs: list[tuple] = []          # (case, integrator, condition, recording or error, steps/s)
    versions = set()
    for integ in integrators:
        conds, owners = [], []
        for case in cases:
            for dt in dts:
                reason = _skip_reason(case, dt, integ)
                if reason is not None:
                    m1, m2 = _masses(case, dt, integ)
                    cells.append(CellResult(case=case.name, muscle=case.muscle, load=case.load,
                                            integrator=integ, dt_s=dt,
                                            duration_s=case.duration_s, node_mass_m1_kg=m1,
                                            node_mass_m2_kg=m2, skipped=reason))
                    continue
                conds.append(twitch_condition(case.muscle, case.load, dt=dt,
                                              duration_s=case.duration_s, integrator=integ,
                                              name=f"{case.name} {integ} dt={dt:g}"))
                owners.append(case)
        recs, wall = _run_batch(fn, conds, nthread) if conds else ([], 0.0)
        if with_reference:
            refs += (_run_batch(ref_fn, conds, nthread)[0] if conds else [])
        if len(recs) != len(conds):
            recs = [RuntimeError(f"the engine returned {len(recs)} recordings for "
                                 f"{len(conds)} conditions")] * len(conds)
        steps = sum(c.stimulus.n_steps(c.dt) for c in conds)
        rate = steps / wall if wall > 0 else None
        for case, cond, rec in zip(owners, conds, recs):
            if isinstance(rec, Recording):
                versions.add(str(rec.meta.get("mujoco_version", mujoco.__version__)))
            runs.append((case, integ, cond, rec, rate))
        if progress is not None:
            progress(len(cells) + len(runs), total)
    cache: dict = {}
    refs = refs if with_reference else [None] * len(runs)
    for (case, integ, cond, rec, rate), (masses, dmap, g_map), ref in zip(runs, _map_outputs(runs),
                                                                          refs):
        cells.append(_analyse(case, cond, rec, integ, rate, masses, dmap, g_map, cache, ref))
    order = {(c.name, i, d): k for k, (c, i, d) in
             enumerate((c, i, d) for c in cases for i in integrators for d in dts)}
    cells.sort(key=lambda c: order[(c.case, c.integrator, c.dt_s)])
    settings = {"quick": quick, "dts_s": list(dts), "integrators": integrators,
                "cases": [c.name for c in cases], "nthread": nthread}
    version = ", ".join(sorted(versions)) if versions else mujoco.__version__
    return RegressReport(cells=cells, orders=observed_orders(cells), mujoco_version=version,
                         engine=name, settings=settings)

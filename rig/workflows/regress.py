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

Beside the twitches, the lever's cells (rig.workflows.regress_lever: a sine, a
ramp and a random length with a Poisson train, and force mode, against the
lever's exact map to the same ``DISCRETE_TOLERANCE``) run on MuJoCo's lever
engine in the default matrices; the report's ``lever_cells``. The results
(:class:`CellResult`, :class:`OrderResult`, :class:`RegressReport`) and the
tolerance live in rig.workflows.regress_results and are re-exported here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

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
from rig.workflows.regress_lever import (
    LEVER_FULL_DTS,
    LEVER_INTEGRATORS,
    LEVER_QUICK_DTS,
    LeverEngineFn,
    lever_regress_cases,
    run_lever_cells,
)
from rig.workflows.regress_results import (  # also the matrix's API, re-exported
    DISCRETE_TOLERANCE,
    SLOW_SOFT,
    STIFF_FAST,
    CellResult,
    OrderResult,
    RegressReport,
)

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
                progress: ProgressFn | None = None, lever_cases: Sequence | None = None,
                lever_dts: Sequence[float] | None = None,
                lever_engine: str | LeverEngineFn = "mujoco") -> RegressReport:
    """Run the regression matrix.

    Parameters
    ----------
    quick : bool
        The quick matrix (4 cases x 4 integrators x 4 dts, 0.3 s twitches;
        10 lever cases x 2 integrators at the default step).
    cases, integrators, dts : sequences, optional
        Override the matrix (defaults: :func:`regress_cases`,
        ``REGRESS_INTEGRATORS``, ``FULL_DTS``/``QUICK_DTS``). The lever cells
        run the integrators of ``integrators`` that its map covers
        (implicitfast, implicit).
    engine : str or callable
        See :func:`engine_function`.
    nthread : int, optional
        Engine threads (default: the machine's cores).
    progress : callable, optional
        ``progress(cells_done, cells_total)``.
    lever_cases : sequence of rig.workflows.regress_lever.LeverRegressCase, optional
        The lever's cases. Default: its full (or quick) set when ``cases`` is
        None and the engine is MuJoCo (the lever runs on MuJoCo), else none.
    lever_dts : sequence of float, optional
        The lever's dt ladder, s (default ``LEVER_FULL_DTS``/``LEVER_QUICK_DTS``).
    lever_engine : str or callable
        See rig.workflows.regress_lever.lever_engine_function.

    Returns
    -------
    RegressReport
    """
    default_matrix = cases is None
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
    if lever_cases is None:
        lever_cases = lever_regress_cases(quick) if default_matrix and name == "mujoco" else []
    lever_cases = list(lever_cases)
    lever_integs = [i for i in integrators if i in LEVER_INTEGRATORS]
    lever_dts = tuple(LEVER_QUICK_DTS if quick else LEVER_FULL_DTS) if lever_dts is None \
        else tuple(lever_dts)
    refs: list = []
    n_lever = len(lever_cases) * len(lever_integs) * len(lever_dts)
    total = len(cases) * len(integrators) * len(dts) + n_lever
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
    n_loads = len(cells)
    levers = run_lever_cells(lever_cases, lever_integs, lever_dts, lever_engine,
                             None if progress is None else lambda k: progress(n_loads + k, total))
    order = {(c.name, i, d): k for k, (c, i, d) in
             enumerate((c, i, d) for c in cases for i in integrators for d in dts)}
    cells.sort(key=lambda c: order[(c.case, c.integrator, c.dt_s)])
    settings = {"quick": quick, "dts_s": list(dts), "integrators": integrators,
                "cases": [c.name for c in cases], "nthread": nthread,
                "lever_cases": [c.name for c in lever_cases], "lever_dts_s": list(lever_dts),
                "lever_integrators": lever_integs}
    version = ", ".join(sorted(versions)) if versions else mujoco.__version__
    return RegressReport(cells=cells, orders=observed_orders(cells), mujoco_version=version,
                         engine=name, settings=settings, lever_cells=levers)

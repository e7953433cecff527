"""rig regress: the matrix, its JSON, the orders, baselines, failures (rig.workflows.regress)."""

import copy
import json
import math

import numpy as np
import pytest

from rig.workflows import regress as rg
from rig.theory.discrete_map import network, network_twitch
from rig.theory.predict import eq7_twitch
from rig.output import regress_report as ro
from rig.errors import DivergenceError, ParameterError
from rig.model.params import Load, preset
from rig.engines import simulate

L = Load.from_paper_units
CELL_KEYS = {"case", "muscle_si", "load_si", "integrator", "dt_s", "duration_s",
             "node_mass_m1_kg", "node_mass_m2_kg", "max_rel_error_discrete",
             "max_rel_error_continuous", "max_rel_error_integrator", "steps_per_s", "passed",
             "skipped",
             # beside the keys: another engine held to MuJoCo's trace (null for mujoco)
             "max_rel_error_vs_mujoco"}


@pytest.fixture(scope="module")
def quick():
    return rg.run_regress(quick=True, nthread=2)


@pytest.mark.slow
def test_quick_matrix_passes(quick):
    d = quick.to_dict()
    assert d["passed"] is True
    assert set(d) == {"passed", "mujoco_version", "engine", "cells", "orders", "lever_cells"}
    assert d["engine"] == "mujoco"
    assert len({c["integrator"] for c in d["cells"]}) >= 3
    moving = {c["case"] for c in d["cells"] if c["load_si"]["ke"] is not None}
    assert len(moving) >= 3                         # elastic or inertial loads
    for c in d["cells"]:
        assert set(c) == CELL_KEYS
        assert c["skipped"] is None and c["passed"] is True
        assert c["max_rel_error_discrete"] <= rg.DISCRETE_TOLERANCE
        assert c["steps_per_s"] > 0
    iso = [c for c in d["cells"] if c["load_si"]["ke"] is None]
    assert iso and all(c["node_mass_m2_kg"] is None for c in iso)
    json.dumps(d, allow_nan=False)                  # strict JSON: no inf/nan


@pytest.mark.slow
def test_error_figures_are_consistent(quick):
    # map - Eq.7 = (map - network) + (network - Eq.7): the triangle inequality bounds
    # |continuous - integrator| by the idealisation error of the node masses
    for c in quick.cells[::5]:
        n = int(round(c.duration_s / c.dt_s))
        masses = (c.node_mass_m1_kg, c.node_mass_m2_kg or 0.0)
        g7 = eq7_twitch(c.muscle, c.load, c.dt_s, n)
        g_net = network_twitch(network(c.muscle, c.load, masses), c.dt_s, n)
        ideal = np.max(np.abs(g_net - g7)) / np.max(np.abs(g7))
        assert abs(c.max_rel_error_continuous - c.max_rel_error_integrator) <= ideal * (1 + 1e-9)
    # implicit and implicitfast are the same map on this network (no RNE derivative)
    by = {(c.case, c.integrator, c.dt_s): c for c in quick.cells}
    for (case, integ, dt), c in by.items():
        if integ == "implicit":
            assert c.max_rel_error_integrator == by[(case, "implicitfast", dt)].max_rel_error_integrator


@pytest.mark.slow
def test_observed_orders(quick):
    orders = {(o.case, o.integrator): o.observed_order for o in quick.orders}
    assert len(orders) == 16 and all(v is not None for v in orders.values())
    for (case, integ), p in orders.items():
        if case.startswith("plantaris"):
            # implicitfast and euler are first order, rk4 is through its filterexact step
            # (rig.discrete_map); 0.85-1.15 as the engine's convergence test (measured 0.89-1.01)
            assert 0.85 <= p <= 1.15, (case, integ, p)
    stiff = {i: p for (c, i), p in orders.items() if c.startswith("stiff")}
    # stiff fast: euler/rk4 first order (measured 1.004-1.006); implicitfast's light nodes
    # ring at omega = 1/dt and that part dies faster than dt before the asymptote
    # (measured 1.45, the review 1.4-1.6): steeper than first order, below second
    assert 0.85 <= stiff["euler"] <= 1.15 and 0.85 <= stiff["rk4"] <= 1.15
    assert 1.15 < stiff["implicitfast"] < 2.0


def test_order_fit_recovers_a_known_slope():
    mu, ld = preset("plantaris"), L(ke=66.0)
    cells = [rg.CellResult(case="c", muscle=mu, load=ld, integrator="euler", dt_s=dt,
                           duration_s=1.0, node_mass_m1_kg=1.0, node_mass_m2_kg=1.0,
                           max_rel_error_integrator=3.0 * dt ** 1.7)
             for dt in (1e-3, 1e-4, 5e-5, 1e-5)]
    cells[0] = rg.CellResult(**{**cells[0].__dict__, "max_rel_error_integrator": 1.0})
    (o,) = rg.observed_orders(cells)
    assert o.observed_order == pytest.approx(1.7, rel=1e-12)    # dt = 1e-3 is outside the fit
    assert o.dts_s == (1e-5, 5e-5, 1e-4)


def test_skip_rule_names_the_load_mass():
    stiff = [c for c in rg.regress_cases() if c.name.startswith("stiff")][0]
    rep = rg.run_regress(cases=[stiff], integrators=["implicitfast"], dts=[1e-3])
    (cell,) = rep.cells
    # (ki + ke) dt^2 = (4903.3 + 29420) N/m * 1e-6 s^2 = 34.3 g > 1.01 * 20 g
    assert cell.skipped and "34.32 g exceeds the load mass M = 20 g" in cell.skipped
    assert cell.passed is None and cell.max_rel_error_discrete is None
    assert not rep.passed                                  # nothing ran


def _tiny(engine, dts=(1e-4, 5e-5)):
    case = rg.RegressCase("plantaris ke=66", preset("plantaris"), L(ke=66.0), 0.05)
    return rg.run_regress(cases=[case], integrators=["implicitfast", "rk4"], dts=dts,
                          engine=engine)


def test_a_divergence_is_a_failed_cell():
    def engine(conds, nthread):
        if any(c.integrator == "rk4" and c.dt == 5e-5 for c in conds):
            if len(conds) > 1:
                raise DivergenceError("one of them diverged")
            if conds[0].dt == 5e-5:
                raise DivergenceError("this one diverged")
        return simulate(conds, nthread=nthread)

    rep = _tiny(engine)
    bad = [c for c in rep.cells if not c.passed]
    assert [(c.integrator, c.dt_s) for c in bad] == [("rk4", 5e-5)]
    assert "diverged" in bad[0].note and bad[0].max_rel_error_discrete is None
    assert not rep.passed and rep.to_dict()["engine"] == "engine"


def test_an_engine_off_by_1e9_fails():
    def engine(conds, nthread):
        recs = simulate(conds, nthread=nthread)
        for r in recs:
            r.g_N[:] *= 1 + 1e-9     # far above round-off, far below any integration error
        return recs

    rep = _tiny(engine)
    assert not rep.passed and all(not c.passed for c in rep.cells)
    assert all(1e-10 < c.max_rel_error_discrete < 1e-8 for c in rep.cells)


@pytest.mark.slow
def test_baseline_round_trip_and_perturbations(quick, tmp_path):
    path = ro.save_baseline(quick, tmp_path / "baseline.json")
    base = ro.load_baseline(path)
    assert ro.compare_baseline(quick, base) == []
    moved = copy.deepcopy(base)
    cell = moved["cells"][5]
    cell["max_rel_error_integrator"] *= 1 + 1e-5     # 10x the relative tolerance
    problems = ro.compare_baseline(quick, moved)
    assert len(problems) == 1
    assert cell["case"] in problems[0] and "max_rel_error_integrator" in problems[0]
    within = copy.deepcopy(base)
    within["cells"][5]["max_rel_error_continuous"] *= 1 + 1e-7   # inside the tolerance
    within["cells"][6]["max_rel_error_discrete"] = 1e-16         # round-off may move freely
    within["cells"][7]["steps_per_s"] = 1.0                      # timings are not compared
    assert ro.compare_baseline(quick, within) == []
    missing = copy.deepcopy(base)
    gone = missing["cells"].pop(0)
    assert any("not in the baseline" in p and gone["case"] in p
               for p in ro.compare_baseline(quick, missing))


@pytest.mark.slow
def test_baseline_catches_round_off_beyond_tolerance(quick):
    base = quick.to_dict()
    bad = copy.copy(quick.cells[0])
    object.__setattr__(bad, "max_rel_error_discrete", 2e-10)
    rep = rg.RegressReport(cells=[bad] + quick.cells[1:], orders=quick.orders,
                           mujoco_version=quick.mujoco_version, engine=quick.engine,
                           lever_cells=quick.lever_cells)
    problems = ro.compare_baseline(rep, base)
    assert len(problems) == 1 and "max_rel_error_discrete = 2e-10 > 1e-10" in problems[0]


@pytest.mark.slow
def test_table_and_plot(quick, tmp_path):
    md = ro.markdown_table(quick)
    rows = md.count("\n| plantaris") + md.count("\n| stiff")
    assert rows == len(quick.cells) + len(quick.orders) + len(quick.lever_cells)
    assert md.count(" | length | ") + md.count(" | force | ") == len(quick.lever_cells) > 0
    png = ro.plot_convergence(quick, tmp_path / "convergence.png")
    import matplotlib.image
    img = matplotlib.image.imread(png)
    assert img.ndim == 3 and img.shape[0] > 100


def test_bad_integrator_list():
    with pytest.raises(ParameterError, match="integrator = 'discrete'"):
        rg.run_regress(quick=True, integrators=["discrete"])
    with pytest.raises(ParameterError, match="empty"):
        rg.run_regress(quick=True, dts=[])


def test_full_matrix_shape():
    cases = rg.regress_cases()
    names = [c.name for c in cases]
    assert len(names) == len(set(names)) == 12     # 9 verify loads + 3 muscles beyond presets
    stiff = cases[names.index("stiff fast ke=3000 M=20g")]
    assert stiff.muscle.to_paper_units()["ki"] == pytest.approx(500.0)
    assert stiff.muscle.beta == 40.0 and stiff.load.M == pytest.approx(0.02)
    assert rg.FULL_DTS[0] == 1e-3 and rg.FULL_DTS[-1] == 1e-5
    assert all(math.isclose(1e-3 / dt, round(1e-3 / dt)) for dt in rg.FULL_DTS)

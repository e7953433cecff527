"""rig regress's lever cells: round-off, a broken engine, baselines, the step bound.

(rig.workflows.regress_lever; the loads' cells are tests/workflows/test_regress.py.)
"""

import copy
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.params import Load, Muscle, preset
from rig.output import regress_report as ro
from rig.workflows import regress as rg
from rig.workflows import regress_lever as rl

PAPER = {"plantaris": (220.0, 90.0, 4.1), "stiff fast": (500.0, 200.0, 9.0),
         "slow soft": (100.0, 30.0, 8.0)}     # ki, kp (g/mm), B (g*s/mm): the cases' muscles


def case(name):
    return next(c for c in rl.lever_regress_cases() if c.name == name)


def small_report(lever_engine="mujoco"):
    """One load cell beside two lever cells (the sine in both modes), at the default step."""
    load = rg.RegressCase("plantaris ke=66", preset("plantaris"), Load.from_paper_units(ke=66.0),
                          0.05)
    return rg.run_regress(cases=[load], integrators=["implicitfast"], dts=[1e-4],
                          lever_cases=[case("plantaris lever sine"), case("plantaris force sine")],
                          lever_dts=[DEFAULT_DT], lever_engine=lever_engine)


def test_a_lever_cell_passes_at_round_off():
    for name in ("plantaris lever sine", "plantaris force sine"):
        cell = rl.lever_cell(case(name), "implicitfast", DEFAULT_DT)
        assert cell.passed and cell.note == ""
        # the map is the engine's own update: round-off only (measured 1.9e-13, 7.5e-13)
        assert cell.max_rel_error_discrete <= rg.DISCRETE_TOLERANCE
        assert cell.n_steps == 4000 and cell.n_stimuli == 6        # 0.08 s, two 3-pulse bursts
        # m1 = (ki + kp) dt^2 = 310 g/mm (9.80665 N/m each) * (2e-5 s)^2; 1e-12: arithmetic
        assert cell.node_mass_m1_kg == pytest.approx(310 * 9.80665 * 4e-10, rel=1e-12)
        d = cell.to_dict()
        assert d["mode"] == case(name).mode and d["skipped"] is None and d["steps_per_s"] > 0


def test_a_broken_engine_fails_the_cell_naming_it():
    def engine(c, dt, integrator):
        res = rl.run_lever_case(c, dt, integrator)
        res.force_N[:] *= 1 + 1e-9     # far above round-off, far below any integration error
        return res

    rep = small_report(engine)
    assert not rep.passed
    assert [c.case for c in rep.failed_cells] == ["plantaris lever sine", "plantaris force sine"]
    for c in rep.failed_cells:
        assert 1e-10 < c.max_rel_error_discrete < 1e-8
        assert "engine vs exact map" in c.note
    assert all(c.passed for c in rep.cells)                       # the loads are untouched


def test_an_engine_that_moves_a_stimulus_fails():
    def late(c, dt, integrator):
        res = rl.run_lever_case(c, dt, integrator)
        object.__setattr__(res, "stimulus_counts", np.roll(res.stimulus_counts, 1))
        return res

    cell = rl.lever_cell(case("plantaris lever ramp"), "implicitfast", DEFAULT_DT, late)
    assert not cell.passed and "stimuli on other steps" in cell.note


@pytest.fixture(scope="module")
def report():
    return small_report()


def test_baseline_compare_catches_a_moved_lever_figure(report):
    base = copy.deepcopy(report.to_dict())
    assert ro.compare_baseline(report, base) == [] and ro.baseline_notes(report, base) == []
    moved = copy.deepcopy(base)
    moved["lever_cells"][1]["max_rel_error_continuous"] *= 1 + 1e-5   # 10x the tolerance
    (p,) = ro.compare_baseline(report, moved)
    assert p.startswith("lever plantaris force sine / implicitfast / dt=2e-05 s")
    assert "max_rel_error_continuous" in p
    mass = copy.deepcopy(base)
    mass["lever_cells"][0]["node_mass_m1_kg"] *= 1 + 1e-9
    assert any("node_mass_m1_kg" in p for p in ro.compare_baseline(report, mass))
    gone = copy.deepcopy(base)
    gone["lever_cells"].pop(0)
    assert ro.compare_baseline(report, gone) == [
        "lever plantaris lever sine / implicitfast / dt=2e-05 s: not in the baseline"]


def test_round_off_beyond_the_tolerance_is_a_baseline_problem(report):
    base = report.to_dict()
    bad = copy.copy(report.lever_cells[0])
    object.__setattr__(bad, "max_rel_error_discrete", 2e-10)
    rep = rg.RegressReport(cells=report.cells, orders=report.orders,
                           mujoco_version=report.mujoco_version, engine=report.engine,
                           lever_cells=[bad, *report.lever_cells[1:]])
    (p,) = ro.compare_baseline(rep, base)
    assert "lever plantaris lever sine" in p and "max_rel_error_discrete = 2e-10 > 1e-10" in p


def test_a_baseline_without_lever_cells_compares_the_rest_and_says_so(report, tmp_path):
    old = copy.deepcopy(report.to_dict())
    del old["lever_cells"]
    assert ro.compare_baseline(report, old) == []
    (note,) = ro.baseline_notes(report, old)
    assert "no lever cells" in note and "2 lever cell(s)" in note
    old["cells"][0]["max_rel_error_integrator"] *= 1.001
    assert len(ro.compare_baseline(report, old)) == 1              # the load cells still are
    broken = copy.deepcopy(report.to_dict())
    del broken["lever_cells"][0]["max_rel_error_continuous"]
    path = tmp_path / "b.json"
    path.write_text(__import__("json").dumps(broken))
    with pytest.raises(ParameterError, match=r"lever_cells\[0\] has no 'max_rel_error_continuous'"):
        ro.load_baseline(path)


def test_the_report_and_its_table_carry_the_lever_cells(report):
    d = report.to_dict()
    assert [c["case"] for c in d["lever_cells"]] == ["plantaris lever sine",
                                                    "plantaris force sine"]
    md = ro.markdown_table(report)
    assert "| plantaris force sine | force | implicitfast | 2e-05 |" in md


def alpha_iso(name):
    ki, kp, B = PAPER[name]
    return (ki + kp) / B            # Eq. (11), 1/s: the units of g/mm over g*s/mm


@pytest.mark.slow
@pytest.mark.parametrize("muscle", list(PAPER))
def test_length_mode_is_within_the_half_step_bound_at_the_default_step(muscle):
    # docs/lever.md: a first-order step on the node's rate alpha_iso lags by half a step,
    # so the force is within alpha_iso dt / 2 of its peak (golden from Eq. 11, the paper's
    # parameters); measured 0.21-0.98 of the bound over these nine cells
    bound = alpha_iso(muscle) * DEFAULT_DT / 2
    for c in rl.lever_regress_cases():
        if c.name.startswith(muscle) and c.mode == "length":
            cell = rl.lever_cell(c, "implicitfast", DEFAULT_DT)
            assert cell.passed
            assert cell.max_rel_error_continuous <= bound, (c.name, cell.max_rel_error_continuous)


def test_the_continuous_error_is_the_step_error_first_order():
    c = case("plantaris lever sine")
    e1, e2 = (rl.lever_cell(c, "implicitfast", dt).max_rel_error_continuous
              for dt in (DEFAULT_DT, DEFAULT_DT / 2))
    # first order in dt: halving the step halves it (measured 2.001); a wrong closed
    # form would leave a floor that does not halve
    assert 1.9 < e1 / e2 < 2.1


def test_massless_length_is_eq1_with_the_force_imposed():
    # independent: Eq. (1) with F(t) given, B x1' + kp x1 = F - C a, a' = -beta a, a += 1 at a
    # stimulus, x = x1 + F/ki, by solve_ivp between stimuli
    mu = preset("table1")
    w, stim = 2 * math.pi * 25.0, [0.01, 0.013, 0.05]

    def F(t):
        return 0.15 * (1 - np.cos(w * np.asarray(t)))

    t = np.arange(40_001) * 2e-6                       # F's first-order hold is exact to ~1e-9
    want = np.empty_like(t)
    y, a, edges = [0.0], 0.0, [0.0, *stim, t[-1] + 1e-9]
    for k, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        if k:
            a += 1.0
        sel = (t >= lo) & (t < hi)

        def rhs(tt, z):
            return [(F(tt) - mu.C * z[1] - mu.kp * z[0]) / mu.B, -mu.beta * z[1]]
        sol = solve_ivp(rhs, (lo, hi), [y[0], a], t_eval=t[sel], rtol=1e-11, atol=1e-16,
                        method="DOP853", dense_output=True)
        want[sel] = sol.y[0] + F(t[sel]) / mu.ki
        y, a = [sol.sol(hi)[0]], sol.sol(hi)[1]
    got = rl.massless_length(mu, t, F(t), stim)
    # solve_ivp at rtol 1e-11 and the hold's (w dt)^2/8 ~ 1e-8 of F: 1e-7 of the peak x
    assert np.max(np.abs(got - want)) <= 1e-7 * np.max(np.abs(want))


def test_refusals():
    with pytest.raises(ParameterError, match="needs kp > 0"):
        rl.massless_length(Muscle(ki=1.0, kp=0.0, B=1.0, C=1.0, beta=1.0), [0.0, 1.0], [0.0, 0.0])
    with pytest.raises(ParameterError, match="lever_engine = 'lti' is not a lever engine"):
        rl.lever_engine_function("lti")
    with pytest.raises(ParameterError, match="integrator = 'euler'"):
        rl.run_lever_cells([case("plantaris lever sine")], ["euler"], [DEFAULT_DT])


def test_the_sets():
    full, quick = rl.lever_regress_cases(), rl.lever_regress_cases(quick=True)
    assert len(full) == 15 and len({c.name for c in full}) == 15      # 3 muscles x 5 programs
    assert [c.name for c in quick] == [c.name for c in full[:10]]     # plantaris, stiff fast
    assert {c.mode for c in quick} == {"length", "force"}
    assert DEFAULT_DT in rl.LEVER_FULL_DTS and rl.LEVER_QUICK_DTS == (DEFAULT_DT,)
    stiff = case("stiff fast lever sine").muscle
    assert stiff is rg.STIFF_FAST
    # a custom load matrix runs no lever cells unless asked
    load = rg.RegressCase("p", preset("plantaris"), Load.isometric(), 0.01)
    assert rg.run_regress(cases=[load], integrators=["implicitfast"], dts=[1e-4]).lever_cells == []

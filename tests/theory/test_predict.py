"""Predicted twitch error and the automatic dt (rig.theory.predict)."""

import time

import numpy as np
import pytest

from rig.theory import closed_form as cf
from rig.theory import discrete_map as dm
from rig.workflows import experiments
from rig.model import builder as rm
from rig.theory import predict as pr
from rig.errors import ParameterError
from rig.model.params import Load, Muscle, preset

PLANTARIS = preset("plantaris")
STIFF_FAST = Muscle.from_paper_units(ki=500.0, kp=200.0, B=9.0, C=1000.0, beta=40.0)
L = Load.from_paper_units


def test_constants_match_the_experiments():
    assert pr.DEFAULT_DURATION_S == experiments.TWITCH_DURATION_S
    assert pr.ANALYSIS_INTERVAL_S == experiments.ANALYSIS_INTERVAL_S


@pytest.mark.parametrize("mu,ld", [(PLANTARIS, L(ke=66.0)), (PLANTARIS, Load.isometric()),
                                   (STIFF_FAST, L(ke=3000.0, M=20.0)),
                                   (PLANTARIS, L(ke=66.0, M=300.0, D=1.0))])
def test_fast_closed_form_is_closed_form(mu, ld):
    dt, n = 2e-5, 25000
    t = np.arange(n) * dt
    ref = cf.twitch(mu, ld, t)
    # same realisation and expm; block doubling instead of n products: round-off
    assert np.max(np.abs(pr.eq7_twitch(mu, ld, dt, n) - ref)) <= 1e-11 * np.max(np.abs(ref))


@pytest.mark.parametrize("integrator", ["implicitfast", "euler", "rk4"])
def test_prediction_is_the_step_by_step_map_against_eq7(integrator):
    """Two independent paths: doubling + fast Eq. 7 vs the step loop + rig.theory.closed_form."""
    ld, dt, dur = L(ke=220.0), 5e-5, 0.4
    n = pr.n_steps(dur, dt)
    g_map = dm.discrete_twitch(PLANTARIS, ld, dt, integrator, n)
    g7 = cf.twitch(PLANTARIS, ld, np.arange(n) * dt)
    want = np.max(np.abs(g_map - g7)) / np.max(np.abs(g7))
    got = pr.predicted_max_rel_error(PLANTARIS, ld, dt, integrator, dur)
    assert got == pytest.approx(want, rel=1e-8)   # round-off of both paths (~1e-13 of the peak)


def test_prediction_falls_with_dt_at_first_order():
    # implicitfast and its node masses are both first order in dt (rig.model.node_masses)
    e1 = pr.predicted_max_rel_error(PLANTARIS, L(ke=66.0), 4e-5)
    e2 = pr.predicted_max_rel_error(PLANTARIS, L(ke=66.0), 2e-5)
    assert e2 == pytest.approx(e1 / 2, rel=0.05)   # higher-order terms: a few %


def test_prediction_is_fast():
    t0 = time.perf_counter()
    pr.predicted_max_rel_error(PLANTARIS, L(ke=66.0), 2e-5, duration_s=1.0)
    # 50 k steps; measured ~10 ms (0.2 s is the budget per condition; x5 for a busy machine)
    assert time.perf_counter() - t0 < 1.0


def test_auto_dt_picks_the_largest_grid_dt_within_the_bound():
    bound = 0.005
    ch = pr.auto_dt(PLANTARIS, L(ke=66.0), "implicitfast", bound)
    assert ch.predicted_max_rel_error <= bound
    larger = [dt for dt in pr.dt_grid() if dt > ch.dt_s]
    assert larger and all(pr.predicted_max_rel_error(PLANTARIS, L(ke=66.0), dt) > bound
                          for dt in larger)
    assert pr.divides_analysis_interval(ch.dt_s)
    assert ch.node_mass_m1_kg == rm.node_masses(PLANTARIS, L(ke=66.0), ch.dt_s).m1


def test_auto_dt_keeps_a_light_load_mass():
    # M = 1 g: at dt = 1e-3 the node mass (ki + ke) dt^2 is 2.8 g, which would replace it
    ld = L(ke=66.0, M=1.0)
    assert pr.node_mass_alters_load(PLANTARIS, ld, 1e-3)
    ch = pr.auto_dt(PLANTARIS, ld, "implicitfast", max_error=1.0)   # 100 %: any error
    assert not pr.node_mass_alters_load(PLANTARIS, ld, ch.dt_s)
    assert ch.node_mass_m2_kg == ld.M
    # largest grid dt with (ki + ke) dt^2 <= 1.01 g: dt <= sqrt(1.01e-3 kg / 2804.7 N/m) = 6.0e-4 s
    assert ch.dt_s == 5e-4


def test_auto_dt_errors():
    with pytest.raises(ParameterError, match="dt = 0.0003 s in the grid"):
        pr.auto_dt(PLANTARIS, L(ke=66.0), grid=[3e-4])
    with pytest.raises(ParameterError, match="max_error = 0.001 % is out of reach"):
        pr.auto_dt(PLANTARIS, L(ke=66.0), max_error=1e-5)
    with pytest.raises(ParameterError, match="integrator = 'discrete'"):
        pr.predicted_max_rel_error(PLANTARIS, L(ke=66.0), 1e-4, "discrete")

"""The MuJoCo variants against an independent solution (rig.theory.reference).

The reference is the paper's massless-node model written out by hand and integrated
by solve_ivp (rtol 1e-10); first it is held to the paper's own algebra (Eq. 7), then
the engine's variants are held to it. Tolerance of the engine: 0.5 % of the peak at
the default dt (the issue's bound; the linear model's own error there is 0.03-0.2 %,
first-order integration plus the node masses), and the error halves with dt.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig.engines import Condition, simulate
from rig.errors import ParameterError
from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Load, Muscle, beta_from_isometric_natural_frequency, preset
from rig.model.stimulus import poisson_train, regular_train, single_stimulus
from rig.theory import closed_form as cf
from rig.theory.reference import linear_ranges, solve_reference

#: A slow soleus-like muscle (the paper: isometric soleus near 1 Hz), paper units.
SOLEUS = Muscle.from_paper_units(ki=150.0, kp=40.0, B=8.0, C=200.0,
                                 beta=beta_from_isometric_natural_frequency(150, 40, 8.0, 1.0))
MUSCLES = {"plantaris": preset("plantaris"), "table1": preset("table1"), "soleus": SOLEUS}
LOADS = {"isometric": Load.isometric(), "elastic": Load.from_paper_units(ke=66.0),
         "inertial": Load.from_paper_units(ke=66.0, M=300.0)}
#: Each smooth variant at a strength that bends a twitch by 5-90 % (paper units).
VARIANTS = {"ki2": {"ki2": 200.0}, "ki3": {"ki3": 500.0}, "kp2": {"kp2": -50.0},
            "kp3": {"kp3": 100.0}, "B2": {"B2": 0.05}, "B3": {"B3": 1e-3},
            "fv_vmax": {"fv_vmax": 40.0}, "act_max": {"act_max": 0.7}}
#: The issue's bound on the engine against the reference, fraction of the peak.
TOLERANCE = 0.005
#: Output every this many steps (the reference's cost is per output point).
EVERY = 5


def _error(muscle, load, stimulus, nl, dt=2e-5):
    rec = simulate(Condition(muscle, load, stimulus, dt=dt, nonlinearity=nl))
    t = rec.time_s[::EVERY]
    ref = solve_reference(muscle, load, rec.stimulus_times_s, t, nl)
    return float(np.max(np.abs(rec.g_N[::EVERY] - ref.g_N)) / np.max(np.abs(ref.g_N))), ref


# --------------------------------------------------------------------------- the reference itself

@pytest.mark.parametrize("load", [Load.isometric(), Load.from_paper_units(ke=66.0),
                                  Load.from_paper_units(ke=66.0, M=1500.0),
                                  Load.from_paper_units(ke=66.0, D=1.0)],
                         ids=["isometric", "elastic", "inertial", "damped"])
def test_linear_reference_is_eq7(load):
    m = preset("plantaris")
    t = np.linspace(0.0, 0.5, 1001)
    for method in ("LSODA", "Radau"):
        ref = solve_reference(m, load, [0.0], t, method=method)
        g = cf.twitch(m, load, t)
        # rtol 1e-10 of an ODE integrator, accumulated over the twitch
        assert np.max(np.abs(ref.g_N - g)) < 1e-8 * np.max(np.abs(g))


def test_linear_reference_superposes_twitches_on_a_train():
    m, load = preset("table1"), Load.from_paper_units(ke=66.0, M=40.0)
    stim = [0.0, 0.013, 0.013, 0.05, 0.21]                       # two at once at 13 ms
    t = np.linspace(0.0, 0.4, 801)
    ref = solve_reference(m, load, stim, t)
    g1 = cf.twitch(m, load, t)
    # the stimuli lie on the 0.5 ms grid, so the shifted twitch is sampled exactly
    want = sum(np.interp(t - s, t, g1, left=0.0) for s in stim)
    assert np.max(np.abs(ref.g_N - want)) < 1e-8 * np.max(np.abs(want))   # rtol 1e-10


def test_reference_laws_hold_on_its_own_solution():
    nl = Nonlinearity.from_paper_units(ki3=500.0, kp2=-50.0, B2=0.05, fv_vmax=40.0)
    m, load = preset("plantaris"), Load.from_paper_units(ke=66.0)
    t = np.linspace(0.0, 0.2, 2001)
    ref = solve_reference(m, load, [0.0], t, nl)
    # node 1: Fp + Fd + Fa = Fs; node 2 (massless elastic): ke x + Fs = 0
    fp = m.kp * ref.x1_m + nl.kp2 * ref.x1_m ** 2
    v = ref.v1_m_per_s
    fd = m.B * v + nl.B2 * v * np.abs(v)
    fa = m.C * ref.a * np.maximum(0.0, 1.0 + v / nl.fv_vmax)
    fs = m.ki * ref.x2_m + nl.ki3 * ref.x2_m ** 3
    scale = np.max(np.abs(fs))
    assert np.max(np.abs(fp + fd + fa - fs)) < 1e-12 * scale       # the root solve's precision
    assert np.max(np.abs(load.ke * ref.x_m + fs)) < 1e-12 * scale
    # and x1 is the integral of v (trapezoid rule on 1e-4 s steps: ~1e-6 of x1)
    x1 = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2 * np.diff(t))])
    assert np.max(np.abs(x1 - ref.x1_m)) < 1e-5 * np.max(np.abs(ref.x1_m))


def test_reference_refuses_what_it_does_not_solve():
    m, load = preset("plantaris"), Load.isometric()
    with pytest.raises(ParameterError, match="friction is not a smooth variant"):
        solve_reference(m, Load.from_paper_units(ke=66, M=300), [0.0], [0.0, 0.1],
                        Nonlinearity.from_paper_units(friction=1.0))
    with pytest.raises(ParameterError, match="must rise with v"):
        solve_reference(m, load, [0.0], [0.0, 0.1], Nonlinearity.from_paper_units(B3=-1e-3))
    with pytest.raises(ParameterError, match="rtol"):
        solve_reference(m, load, [0.0], [0.0, 0.1], rtol=1e-6)


# --------------------------------------------------------------------------- engine vs reference

@pytest.mark.parametrize("load_name", list(LOADS))
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_plantaris_twitch_variants_match_the_reference(variant, load_name):
    nl = Nonlinearity.from_paper_units(**VARIANTS[variant])
    err, ref = _error(preset("plantaris"), LOADS[load_name], single_stimulus(0.3), nl)
    assert err < TOLERANCE
    # the variant bends the twitch well beyond the tolerance (the test can tell it apart)
    lin = solve_reference(preset("plantaris"), LOADS[load_name], [0.0], ref.time_s)
    assert np.max(np.abs(ref.g_N - lin.g_N)) > 4 * TOLERANCE * np.max(np.abs(lin.g_N))


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("muscle_name", ["table1", "soleus"])
def test_other_muscles_match_the_reference(muscle_name, variant):
    # one load per (muscle, variant), rotating through isometric, elastic and inertial
    load = list(LOADS.values())[(list(VARIANTS).index(variant) + (muscle_name == "soleus")) % 3]
    nl = Nonlinearity.from_paper_units(**VARIANTS[variant])
    err, _ = _error(MUSCLES[muscle_name], load, single_stimulus(0.3), nl)
    assert err < TOLERANCE


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_a_short_poisson_train_matches_the_reference(variant):
    nl = Nonlinearity.from_paper_units(**VARIANTS[variant])
    err, _ = _error(preset("plantaris"), LOADS["elastic"], poisson_train(30.0, 0.4, seed=3), nl)
    assert err < TOLERANCE


def test_act_max_saturates_a_fast_train_as_the_reference_does():
    nl = Nonlinearity(act_max=3.0)
    train = regular_train(100.0, 0.3)                             # a(inf) = 7.9 unclamped
    err, ref = _error(preset("plantaris"), LOADS["isometric"], train, nl)
    assert err < TOLERANCE
    assert ref.a.max() == pytest.approx(3.0, rel=1e-12)


def test_the_error_halves_with_dt():
    nl = Nonlinearity.from_paper_units(B2=0.05)
    errs = [_error(preset("plantaris"), LOADS["isometric"], single_stimulus(0.2), nl, dt=dt)[0]
            for dt in (4e-5, 2e-5, 1e-5)]
    # first order in dt (semi-implicit Euler and node masses ~ dt^2): ratio 2, +-20 %
    assert 1.6 < errs[0] / errs[1] < 2.4 and 1.6 < errs[1] / errs[2] < 2.4
    assert errs[1] < TOLERANCE


# --------------------------------------------------------------------------- linear reach

def test_linear_ranges_of_a_twitch_by_hand():
    m, load = preset("plantaris"), Load.isometric()
    r = linear_ranges(m, load, [0.0], 1.0, grid_s=1e-4)
    # isometric: x2 = -x1 = G/ki; at t = 0+ the massless node moves at -C/B (springs at rest)
    t = np.arange(0, 1.0 + 1e-4 / 2, 1e-4)
    assert r["x2"][1] == pytest.approx(np.max(cf.twitch(m, load, t)) / m.ki, rel=1e-9)
    assert r["v1"][0] == pytest.approx(-m.C / m.B, rel=1e-12)
    assert r["x1"][0] == pytest.approx(-r["x2"][1], rel=1e-12)
    two = linear_ranges(m, load, [0.0, 0.0], 1.0, grid_s=1e-4)   # twice the stimulus, twice
    assert two["x2"][1] == pytest.approx(2 * r["x2"][1], rel=1e-12)
    assert math.isclose(two["v1"][0], -2 * m.C / m.B, rel_tol=1e-12)

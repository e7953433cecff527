"""The reference's imposed-length case (rig.theory.reference.solve_imposed_length).

First the reference is held to the closed form of Eq. (1) with x given
(rig.theory.lever: F = Hx X + Hu U, derived from the paper's algebra, sharing no
code with the reference's solve_ivp), then the lever engine with the muscle's
variants (rig.protocols.lever_run) is held to the reference at the default step,
within the accuracy the loads hold (docs/accuracy.md: 0.5 % of the peak, the
twitch tolerance of rig verify and tests/theory/test_reference.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rig
from rig.engines.lever import program_steps
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import Nonlinearity
from rig.protocols.lever_run import check_variants, run_lever
from rig.theory import lever
from rig.theory.reference import solve_imposed_length

PLANTARIS = rig.preset("plantaris")
#: The bound on the engine against the reference, fraction of the peak force (docs/accuracy.md).
TOLERANCE = 0.005
#: A 25 Hz, 1 mm sine with three 250 Hz pulses in each of its two cycles (on the 2e-5 s grid).
A_M, F_HZ, DURATION_S = 1e-3, 25.0, 0.08
PULSES = [0.004, 0.008, 0.012, 0.044, 0.048, 0.052]
#: Each variant at a strength that bends this force by 20-200 % of its peak (paper units).
VARIANTS = {"kp3": {"kp3": 100.0}, "ki3": {"ki3": 500.0}, "B3": {"B3": 1e-3},
            "fv_vmax": {"fv_vmax": 40.0}, "act_max": {"act_max": 0.7}}


def sine(t):
    return A_M * np.sin(2.0 * math.pi * F_HZ * np.asarray(t))


# --------------------------------------------------------------------------- the reference itself

def test_linear_sine_with_pulses_is_the_closed_form():
    t = np.linspace(0.0, DURATION_S, 801)
    ref = solve_imposed_length(PLANTARIS, sine, PULSES, t)
    want = lever.force_sine(PLANTARIS, A_M, F_HZ, t, stimulus_times_s=PULSES)
    # rtol 1e-10 of the ODE integrator, accumulated over the run
    assert np.max(np.abs(ref.f_N - want)) < 1e-8 * np.max(np.abs(want))
    assert np.array_equal(ref.g_N, ref.f_N)                   # the lever reads Fs(x2) itself
    assert np.max(np.abs(ref.x_m - sine(t))) == 0.0           # x is the program
    assert np.allclose(ref.x1_m + ref.x2_m, ref.x_m, rtol=0, atol=1e-18)


def test_linear_ramp_is_the_closed_form_and_its_steady_slope():
    v, t = -0.05, np.linspace(0.0, 0.2, 401)                 # shortening 50 mm/s
    ref = solve_imposed_length(PLANTARIS, lambda s: v * s, [], t)
    want = lever.force_ramp(PLANTARIS, v, t)
    assert np.max(np.abs(ref.f_N - want)) < 1e-8 * np.max(np.abs(want))   # rtol 1e-10
    # by hand: dF/dt -> v k, k = ki kp/(ki + kp) (Eq. 16), once e^(-alpha t) has died away
    k = PLANTARIS.ki * PLANTARIS.kp / (PLANTARIS.ki + PLANTARIS.kp)
    slope = np.diff(ref.f_N[-2:])[0] / (t[1] - t[0])
    # e^(-alpha 0.2 s) = 3e-7 of the transient left, and the rtol 1e-10 of the force
    assert abs(slope - v * k) < 1e-5 * abs(v * k)


def test_linear_sampled_random_length_with_a_poisson_train_is_the_closed_form():
    rng = np.random.default_rng(3)
    ts = np.linspace(0.0, 0.1, 201)                           # a 0.5 ms first-order hold
    xs = np.concatenate([[0.0], np.cumsum(rng.normal(0.0, 2e-5, ts.size - 1))])
    stim = np.sort(rng.uniform(0.0, 0.1, 8))                  # off the samples
    ref = solve_imposed_length(PLANTARIS, (ts, xs), stim, ts)
    want = lever.force_imposed(PLANTARIS, ts, xs, stim)
    # rtol 1e-10, restarted at each of the 200 kinks of the hold
    assert np.max(np.abs(ref.f_N - want)) < 1e-7 * np.max(np.abs(want))


def test_holding_zero_length_is_the_isometric_reference():
    from rig.model.params import Load
    from rig.theory.reference import solve_reference
    t = np.linspace(0.0, 0.3, 301)
    lev = solve_imposed_length(PLANTARIS, lambda s: 0.0, [0.0, 0.02], t,
                               Nonlinearity.from_paper_units(kp3=100.0))
    iso = solve_reference(PLANTARIS, Load.isometric(), [0.0, 0.02], t,
                          Nonlinearity.from_paper_units(kp3=100.0))
    # the same ODE in two forms (x2 = -x1 against x2 = 0 - x1): both rtol 1e-10
    assert np.max(np.abs(lev.f_N - iso.f_N)) < 1e-8 * np.max(iso.f_N)


def test_imposed_length_refusals():
    t = [0.0, 0.1]
    with pytest.raises(ParameterError, match="load pulley") as e:
        solve_imposed_length(PLANTARIS, sine, [], t, Nonlinearity.from_paper_units(friction=1.0))
    assert e.value.arguments == ("friction",)
    with pytest.raises(ParameterError, match="length_m") as e:
        solve_imposed_length(PLANTARIS, ([0.0, 0.0], [0.0, 1e-3]), [], t)
    assert e.value.arguments == ("length_m",)
    with pytest.raises(ParameterError, match="rtol"):
        solve_imposed_length(PLANTARIS, sine, [], t, rtol=1e-6)


# --------------------------------------------------------------------------- the lever engine

def _engine_error(nl, dt=DEFAULT_DT, every=5):
    x = program_steps(sine, dt, DURATION_S)
    res = run_lever(PLANTARIS, x, PULSES, dt=dt, nonlinearity=check_variants(
        PLANTARIS, nl, x, PULSES, dt))
    t = res.time_s[::every]
    ref = solve_imposed_length(PLANTARIS, lambda s: A_M * math.sin(2 * math.pi * F_HZ * s),
                               res.stimulus_times_s, t, nl)
    peak = np.max(np.abs(ref.f_N))
    return float(np.max(np.abs(res.force_N[::every] - ref.f_N)) / peak), ref


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_lever_variants_match_the_reference(variant):
    nl = Nonlinearity.from_paper_units(**VARIANTS[variant])
    err, ref = _engine_error(nl)
    assert err < TOLERANCE, err
    # the variant bends the force far beyond the tolerance (the test can tell it apart)
    lin = solve_imposed_length(PLANTARIS, sine, PULSES, ref.time_s)
    assert np.max(np.abs(ref.f_N - lin.f_N)) > 20 * TOLERANCE * np.max(np.abs(lin.f_N))


def test_lever_variant_error_is_the_steps_first_order():
    nl = Nonlinearity.from_paper_units(ki3=500.0)
    coarse, _ = _engine_error(nl, dt=2 * DEFAULT_DT, every=2)
    fine, _ = _engine_error(nl, dt=DEFAULT_DT, every=4)
    # semi-implicit Euler and the node mass (ki + kp) dt^2 are both first order in dt:
    # halving dt halves the error (0.4-0.6 allows the sampling grid's share)
    assert 0.4 < fine / coarse < 0.6, (fine, coarse)

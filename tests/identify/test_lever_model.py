"""The lever fit's sampled models against the theory layer (rig.identify.lever.model).

Golden values: rig.theory.lever_map.run_lever_map (the step-by-step iteration of
MuJoCo's lever map, itself held to the engine) and rig.theory.lever.force_imposed.
"""

import numpy as np
import pytest

import rig
from rig.identify.lever.model import LeverData, force_isometric, force_stepped
from rig.identify.lever.start import exp_train, fo_hold
from rig.theory.lever import force_imposed, force_impulses
from rig.theory.lever_map import length_map, run_lever_map


def _case(n=4000, dt=2e-5, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    x = 1e-4 * np.sin(2 * np.pi * 7 * t) + 5e-5 * np.sin(2 * np.pi * 31 * t + 1) + 2e-5
    stim = np.sort(np.append(rng.choice(n, 5, replace=False), [0, 0])) * dt
    return t, x, stim


@pytest.mark.parametrize("muscle", [rig.preset("plantaris"),
                                    rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000,
                                                                beta=40)])
def test_stepped_model_is_the_lever_map(muscle):
    t, x, stim = _case()
    dt = t[1]
    c = np.bincount(np.round(stim / dt).astype(int), minlength=t.size).astype(float)
    ref = run_lever_map(length_map(muscle, dt), x, c).force_N
    got = force_stepped(muscle, LeverData("x", t, x, np.zeros(t.size), stim, "stepped", dt))
    # the cascade by modes reorders the map's sums: round-off only (measured 6e-14)
    assert np.max(np.abs(got - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_isometric_surrogate_is_the_twitch():
    m = rig.preset("plantaris")
    t, _, stim = _case(n=3000, dt=1e-4)
    data = LeverData("x", t, np.zeros(t.size), np.zeros(t.size), stim)
    alpha = (m.kp + m.ki) / m.B
    got = force_isometric(m.ki * m.C / m.B, alpha, m.beta, data)
    ref = force_impulses(m, stim, t)
    # one closed form with another muscle of the same Hu: round-off (measured 1e-15)
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))
    swapped = force_isometric(m.ki * m.C / m.B, m.beta, alpha, data)
    # Hu is symmetric in its two rates: the same force with them swapped
    assert np.max(np.abs(swapped - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_start_bases_are_the_closed_form():
    # F = ki x - (ki^2/B) y_alpha + (ki C/B)(s_beta - s_alpha)/(alpha - beta)
    m = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
    t, x, stim = _case(n=3000, dt=1e-4, seed=2)
    stim = stim + 3.3e-5                       # off the samples
    a = (m.kp + m.ki) / m.B
    model = (m.ki * x - m.ki**2 / m.B * fo_hold(t, x, a)
             + m.ki * m.C / m.B * (exp_train(t, stim, m.beta) - exp_train(t, stim, a))
             / (a - m.beta))
    ref = force_imposed(m, t, x, stim)
    # the same exact solutions summed otherwise: round-off
    assert np.max(np.abs(model - ref)) <= 1e-9 * np.max(np.abs(ref))

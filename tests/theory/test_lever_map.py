"""The lever engine against the exact discrete map of MuJoCo's update (rig.theory.lever_map).

The map is built from MuJoCo's documented implicitfast step on the lever's
network (rig.theory.discrete_map.step_matrices plus the lever's input column),
not from the engine; the two must agree to round-off. A map with one thing
wrong (the node mass 1 % off, the lever's input one step late) must not, so
the check can fail.
"""

from __future__ import annotations

import numpy as np
import pytest

import rig
from rig.engines.lever import run_length_program
from rig.engines.lever_force import run_force_program
from rig.engines.lever_fv import run_isotonic
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.theory.lever_map import force_map, length_map, run_lever_map
from rig.theory.lever_network import lever_node_mass

PLANTARIS = rig.preset("plantaris")
TABLE1 = rig.preset("table1")
N = 10_000                                    # 0.2 s at the default step
T = np.arange(N) * DEFAULT_DT
#: Round-off of a stable float64 map over 1e4 steps, relative to the peak: the
#: engine forms x2 from world positions 0.10 + x - (0.05 + x1) (ulp(0.1 m) = 1.4e-17 m
#: on x2 ~ 1e-3 m) and MuJoCo's factorisation rounds differently from numpy's solve
#: (measured <= 1.8e-12 of the peak over every case here: table1's force mode, where
#: x2 = x - x1 cancels two lengths a Poisson train moves together; 1e-13 elsewhere)
ROUND_OFF = 1e-11


def programs():
    rng = np.random.default_rng(22)
    return {"sine": 1e-3 * np.sin(2 * np.pi * 28 * T),
            "ramp": 0.05 * T,
            "random": np.repeat(rng.uniform(-1e-3, 1e-3, N // 200), 200)}


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
@pytest.mark.parametrize("name", ["sine", "ramp", "random"])
def test_length_mode_is_the_exact_map_to_round_off(muscle, name):
    x = programs()[name]
    train = rig.poisson_train(30.0, N * DEFAULT_DT, seed=3)
    res = run_length_program(muscle, x, train.times_s)
    rec = run_lever_map(length_map(muscle, DEFAULT_DT), x, res.stimulus_counts)
    assert rel(res.force_N, rec.force_N) <= ROUND_OFF            # round-off, see ROUND_OFF
    assert rel(res.x1_m, rec.x1_m) <= ROUND_OFF                  # round-off, see ROUND_OFF
    assert rel(res.active_N, rec.active_N) <= ROUND_OFF          # round-off, see ROUND_OFF


def test_a_wrong_map_is_told_from_the_engine():
    x = programs()["sine"]
    res = run_length_program(PLANTARIS, x, [0.05])
    m1 = lever_node_mass(PLANTARIS, DEFAULT_DT)
    heavy = run_lever_map(length_map(PLANTARIS, DEFAULT_DT, m1=1.01 * m1), x, res.stimulus_counts)
    late = run_lever_map(length_map(PLANTARIS, DEFAULT_DT), np.append(0.0, x[:-1]),
                         res.stimulus_counts)
    # a 1 % heavier node moves the force by 1.5e-8 of the peak, a one-step delay by 2.2e-3
    # (measured): both far above ROUND_OFF
    assert rel(res.force_N, heavy.force_N) > 100 * ROUND_OFF    # the check can fail
    assert rel(res.force_N, late.force_N) > 100 * ROUND_OFF     # the check can fail


@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
@pytest.mark.parametrize("inertia", [None, 1e-3], ids=["ideal", "1g"])
@pytest.mark.parametrize("name", ["sine", "ramp", "random"])
def test_force_mode_is_the_exact_map_to_round_off(muscle, inertia, name):
    F = 300.0 * programs()[name]                 # 0.3 N scale commands
    train = rig.poisson_train(30.0, N * DEFAULT_DT, seed=5)
    res = run_force_program(muscle, F, train.times_s, lever_inertia_kg=inertia)
    rec = run_lever_map(force_map(muscle, DEFAULT_DT, lever_inertia_kg=inertia), F,
                        res.stimulus_counts)
    assert rel(res.force_N, rec.force_N) <= ROUND_OFF            # round-off, see ROUND_OFF
    assert rel(res.x_m, rec.x_m) <= ROUND_OFF                    # round-off, see ROUND_OFF


@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_the_isotonic_split_is_the_two_maps_joined(muscle):
    res = run_isotonic(muscle, rate_hz=100.0, train_duration_s=0.3, release_time_s=0.2,
                       clamp_fraction=0.5)
    r, n = res.release_step, res.time_s.size
    # the stimuli per step from the train itself: 100 Hz from 0 for 0.3 s, on the nearest step
    full = np.bincount(np.rint(np.arange(30) / 100.0 / DEFAULT_DT).astype(int), minlength=n)[:n]
    assert full[r] == 1                               # a stimulus on the release step itself
    iso = run_lever_map(length_map(muscle, DEFAULT_DT), np.zeros(r), full[:r])
    z = iso.states[r].copy()                          # (x1, v1, a) at t_r, without step r's stimulus
    z[2] += full[r]                                   # it joins a_r (the length mode's last control)
    z0 = np.array([z[0], 0.0, z[1], 0.0, z[2]])       # x = the held 0, x' = 0
    ton = run_lever_map(force_map(muscle, DEFAULT_DT), res.isotonic.force_command_N,
                        np.append(0.0, full[r + 1:]), z0)
    ref = np.concatenate([iso.force_N, ton.force_N])
    assert rel(res.force_N, ref) <= ROUND_OFF                    # round-off, see ROUND_OFF
    assert rel(res.x_m[r:], ton.x_m) <= ROUND_OFF                # round-off, see ROUND_OFF


def test_bad_map_input_is_refused():
    with pytest.raises(ParameterError, match="integrator = 'euler' has no lever map"):
        length_map(PLANTARIS, DEFAULT_DT, "euler")
    with pytest.raises(ParameterError, match="lever_inertia_kg = -1 kg is out of range"):
        force_map(PLANTARIS, DEFAULT_DT, lever_inertia_kg=-1.0)
    with pytest.raises(ParameterError, match="z0 has shape"):
        run_lever_map(length_map(PLANTARIS, DEFAULT_DT), [0.0], [0], z0=[0.0, 0.0])

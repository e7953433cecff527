"""compare_models on the rig's own recordings: it picks the model that made them (slow).

Golden values are the generating model's: each variant's strength is set by
hand, the recordings made by rig.response (MuJoCo, its default step, 2 %
noise, three loads), and the comparison must pick that variant and hold its
strength within its 95 % interval; on a linear muscle it must pick the
linear model. A run each: tens of seconds.
"""

import math

import pytest

import rig
from rig.identify.variants import compare_models
from rig.model.nonlinearity import Nonlinearity

A = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
B = rig.Muscle.from_paper_units(ki=300, kp=80, B=4, C=600, beta=25)
LOADS = (30.0, 150.0, math.inf)


def recordings(muscle, nl, seed, duration=2.0):
    return [rig.response(muscle, rig.Load.from_paper_units(ke=ke), duration_s=duration,
                         seed=seed + i, noise_fraction=0.02, nonlinearity=nl).recording
            for i, ke in enumerate(LOADS)]


def covered(est, truth):
    lo, hi = est["ci95"]
    return (-math.inf if lo is None else lo) <= truth <= (math.inf if hi is None else hi)


@pytest.mark.slow
def test_force_velocity_is_picked_and_its_vmax_recovered():
    vmax = 500.0                                                   # mm/s, the truth
    c = compare_models(recordings(A, Nonlinearity.from_paper_units(fv_vmax=vmax), 300),
                       ["fv-vmax"])
    d = c.to_dict()
    assert d["picked"] == "fv-vmax" and d["ok"] is True, d["verdict"]
    fv = c.row("fv-vmax")
    # vmax within 5 % (the table's largest error 2.4 %); its interval is not yet honest
    # (docs/nonlinear-variants.md, "Which model?": 2 of 4 cover), so it is not asserted
    assert abs(fv.parameters["fv_vmax_mm_per_s"]["value"] / vmax - 1.0) < 0.05, fv.parameters
    # (a refused model listed with its reason: tests/cli/test_identify_variants.py)
    # identify's own verdict on the linear model is kept
    assert c.row("linear").refused_reason == c.identify.reason


@pytest.mark.slow
def test_saturation_is_picked_and_its_act_max_recovered():
    n = 2.6                                                         # impulses, the truth
    c = compare_models(recordings(B, Nonlinearity(act_max=n), 400), ["act-max"])
    assert c.picked == "act-max" and c.ok
    assert covered(c.row("act-max").parameters["act_max_impulses"], n)


@pytest.mark.slow
def test_parallel_stiffening_is_picked_and_kp3_recovered():
    kp3 = 0.5                                                       # g/mm^3, the truth
    c = compare_models(recordings(A, Nonlinearity.from_paper_units(kp3=kp3), 500),
                       ["kp3"])
    assert c.picked == "kp3" and c.ok
    assert covered(c.row("kp3").parameters["kp3_g_per_mm3"], kp3)


# A linear muscle picks the linear model: tests/cli/test_identify_variants.py (through the
# command, with its outputs), at one seed; the level's measurement is docs/data's table.

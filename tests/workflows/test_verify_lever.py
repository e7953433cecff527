"""``rig verify``'s lever cases (rig.workflows.verify_lever) and their place in the report.

The golden force is rig.theory.lever's closed form of Eq. (1) with x imposed (the
paper's algebra, no engine code); the tolerance is the loads' twitch tolerance,
0.5 % of the peak (docs/accuracy.md).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import rig
from rig.model.builder import DEFAULT_DT
from rig.workflows.verify import VerifyReport, run_verify, summary_numbers
from rig.workflows.verify import (
    LEVER_TOLERANCE,
    RANDOM_DURATION_S,
    LeverCase,
    lever_programs,
    run_lever_cases,
)

PLANTARIS = rig.preset("plantaris")


def test_the_programs_are_what_their_text_says():
    progs = {name: (x, dur, stim) for name, _, x, dur, stim in lever_programs(20.0, 0)}
    x, dur, stim = progs["lever sine"]
    assert dur == pytest.approx(2 / 25.0) and x(0.01) == pytest.approx(1e-3)   # the crest
    x, dur, stim = progs["lever ramp"]
    assert x(0.1) == pytest.approx(-5e-3)                         # 50 mm/s for 0.1 s
    x, dur, stim = progs["lever random"]
    t = np.arange(0.0, RANDOM_DURATION_S, 1e-4)
    xs = x(t)
    assert xs[0] == pytest.approx(0.0, abs=1e-18)                 # starts at rest
    # 24 components of equal amplitude, 0.3 mm rms in all: not periodic over 2 s, so
    # the sample rms is within 10 % of it (measured 1.3 % low)
    assert np.std(xs) == pytest.approx(3e-4, rel=0.1)
    # the Poisson train: 20/s for 2 s is 40 expected, Poisson sd 6.3: within 4 sd
    assert abs(len(stim) - 40) < 26
    # same seed, same program; another seed, another one
    again = {n: x for n, _, x, _, _ in lever_programs(20.0, 0)}["lever random"]
    other = {n: x for n, _, x, _, _ in lever_programs(20.0, 1)}["lever random"]
    assert np.array_equal(again(t), xs) and not np.allclose(other(t), xs)


def test_sine_and_ramp_pass_at_the_default_step():
    cases = run_lever_cases(PLANTARIS, names=("lever sine", "lever ramp"))
    assert [c.name for c in cases] == ["lever sine", "lever ramp"]
    for c in cases:
        assert c.passed and c.max_rel_error <= LEVER_TOLERANCE
        # not vanishingly small either: the first-order step error of ~alpha dt / 2 is there
        # (alpha_iso dt / 2 = 7.6e-4 for plantaris; measured 1.6-2.6e-4)
        assert c.max_rel_error > 1e-5
        d = c.to_dict()
        assert d["max_tracking_error_m"] < 1e-15          # the mocap lever is exact
        assert d["n_stimuli"] == {"lever sine": 6, "lever ramp": 1}[c.name]


@pytest.mark.slow
def test_the_lever_error_is_first_order_in_dt():
    fine = run_lever_cases(PLANTARIS, dt=DEFAULT_DT)
    coarse = run_lever_cases(PLANTARIS, dt=2 * DEFAULT_DT)
    for f, c in zip(fine, coarse):
        assert f.passed
        # semi-implicit Euler: halving dt halves the error (0.35-0.65: stimuli re-quantized)
        assert 0.35 < f.max_rel_error / c.max_rel_error < 0.65, (f.name, f.max_rel_error,
                                                                  c.max_rel_error)


def test_a_failing_lever_case_fails_the_report():
    good = run_lever_cases(PLANTARIS, names=("lever sine",))[0]
    bad = LeverCase(name="lever bad", program="-", result=good.result,
                    max_rel_error=2 * LEVER_TOLERANCE, max_rel_error_network=0.0)
    assert VerifyReport(cases=[], settings={}, lever_cases=[good]).passed
    rep = VerifyReport(cases=[], settings={}, lever_cases=[good, bad])
    assert not rep.passed and "FAIL" in rep.table()
    d = rep.to_dict()
    assert [c["passed"] for c in d["lever_cases"]] == [True, False]
    assert d["tolerances"]["lever_force_rel_error"] == LEVER_TOLERANCE


@pytest.mark.slow
def test_run_verify_carries_the_lever_cases_and_keeps_its_keys():
    L = rig.Load.from_paper_units
    rep = run_verify(duration_s=4.0, loads=[("elastic ke=66", L(ke=66.0))])
    d = json.loads(json.dumps(rep.to_dict()))
    assert {"passed", "cases", "tolerances", "settings"} <= d.keys()      # the old keys
    assert {"name", "max_rel_error_twitch", "passed"} <= d["cases"][0].keys()
    assert [c["name"] for c in d["lever_cases"]] == ["lever sine", "lever ramp",
                                                      "lever random"]
    assert all(c["passed"] for c in d["lever_cases"])
    assert d["settings"]["lever_engine"] == "mujoco"
    worst = summary_numbers(rep)["worst_lever_force_rel_error"]
    assert worst == max(c["max_rel_error_force"] for c in d["lever_cases"])
    assert not math.isnan(worst)
    off = run_verify(duration_s=4.0, loads=[("elastic ke=66", L(ke=66.0))], lever=False)
    assert off.to_dict()["lever_cases"] == [] and summary_numbers(off)[
        "worst_lever_force_rel_error"] is None

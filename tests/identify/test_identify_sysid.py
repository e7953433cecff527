"""rig.identify.sysid: MuJoCo in the loop through mujoco.sysid (extra [sysid]).

The records come from rig.identify.synthetic_recording: the exact continuous
model (Eq. 7) sampled like a lab's acquisition, with a train that runs on from
before the record (the record starts anywhere) - a path independent of MuJoCo.
The fitted model is the rig's own (rig.model.builder), checked first against
rig.engines.mujoco to round-off. The muscle is the stiff fast one (ki 500, kp 200
g/mm, B 9 g*s/mm, C 1000 g, beta 40 1/s), not a preset. Records are 1 s and
the step 1 ms to keep the file fast; each fit runs in a few seconds.
"""

import json
import math
import sys

import numpy as np
import pytest

from rig import Load, Muscle
from rig.theory import closed_form as cf
from rig.errors import ParameterError
from rig.identify import synthetic_recording
from rig.io.inputs import InputRecording
from rig.identify.sysid import identify_sysid
from rig.identify.sysid.ident import RANK_TOL, alternatives
from rig.identify.sysid.model import Problem
from rig.identify.sysid.spec import import_sysid
from rig.identify.sysid.plan import plan_recordings
from rig.engines import Condition, simulate_one
from rig.model.stimulus import poisson_train

STIFF = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
LOADS = (Load.from_paper_units(ke=50), Load.from_paper_units(ke=200), Load.isometric())
DT = 1e-3
#: The fastest rate of the fitted loads, the isometric alpha (Eq. 11): 77.8 1/s.
ALPHA_ISO = (STIFF.ki + STIFF.kp) / STIFF.B
TRUTH = {**STIFF.to_si(), "k": cf.k_effective(STIFF)}


def records(muscle=STIFF, loads=LOADS, *, seconds=1.0, noise=0.0, seed=0, signs=None):
    signs = signs or [1] * len(loads)
    return [synthetic_recording(muscle, ld, duration_s=seconds, seed=100 * seed + i,
                                noise_fraction=noise, offset_N=0.02 * (i + 1), sign=sg,
                                name=f"r{i}")
            for i, (ld, sg) in enumerate(zip(loads, signs))]


def rel_err(value, name):
    return value / TRUTH[name] - 1.0


@pytest.mark.parametrize("load", [Load.from_paper_units(ke=50), Load.isometric(),
                                  Load.from_paper_units(ke=66, M=300, D=0.5)],
                         ids=["elastic", "isometric", "mass+damping"])
@pytest.mark.parametrize("average_steps", [1, 4])
def test_the_fitted_model_is_the_rigs_model(load, average_steps):
    """The force the fit compares with the data is rig.engines.mujoco's, to round-off."""
    dt = 2.5e-4
    rec = simulate_one(Condition(STIFF, load, poisson_train(20.0, 0.5, seed=3), dt=dt,
                                 average_steps=average_steps))
    inp = InputRecording(file="rig", force_N=rec.g_N, interval_s=rec.sample_interval_s,
                         stimulus_times_s=rec.stimulus_times_s, load=load,
                         average_steps=average_steps, step_s=dt, source="rig")
    problem = Problem(import_sysid(), plan_recordings([inp], dt, DT, notch=False), {}, 1)
    got = problem.forced(STIFF)[0]
    # same model, same steps, same stimuli: only the order of floating-point sums differs
    assert np.max(np.abs(got - rec.g_N)) <= 1e-12 * np.max(np.abs(rec.g_N))


@pytest.mark.slow
def test_three_loads_noise_free_recover_every_parameter():
    recs = records(signs=[1, -1, 1])
    out = identify_sysid(recs, threads=2)
    d = out.diagnostics
    assert out.ok and d["converged"]
    assert [r["sign"] for r in d["per_recording"]] == [1, -1, 1]
    assert d["cond_JtJ"] < 1e4           # ~5e2 measured: far from rank-deficient
    lam_dt = ALPHA_ISO * DT              # 0.078: the step over the fastest time constant
    for name in ("ki", "kp", "B", "C", "beta"):
        raw = rel_err(d["uncorrected_si"][name], name)
        # Richardson in dt leaves a second-order error c (lambda dt)**2, c of order one
        assert abs(raw) <= 2 * lam_dt ** 2, name
        # the reported bias is that error, up to the next order
        assert abs(raw - d["dt_bias"][name]) <= 0.15 * abs(raw) + 2 * lam_dt ** 3, name
        # corrected: what is left is third order
        assert abs(rel_err(out.parameters[name].value, name)) <= 2 * lam_dt ** 3, name
    assert abs(rel_err(out.parameters["k"].value, "k")) <= 2 * lam_dt ** 3
    doc = json.loads(json.dumps(out.to_dict()))
    assert set(doc["parameters"]) == {"ki_g_per_mm", "kp_g_per_mm", "B_g_s_per_mm", "C_g",
                                      "beta_per_s", "k_g_per_mm"}
    ki = doc["parameters"]["ki_g_per_mm"]
    assert ki["ci95"][0] < ki["value"] < ki["ci95"][1]
    assert abs(doc["parameters_si"]["ki_N_per_m"]["value"] / STIFF.ki - 1) < 1e-3
    for key in ("cond_JtJ", "iterations", "converged", "evaluations", "wall_s", "dt_s"):
        assert key in doc["diagnostics"]
    assert doc["diagnostics"]["dt_s"] == DT


@pytest.mark.slow
def test_intervals_cover_the_truth_at_5_percent_noise():
    """Plain model, bias-corrected: the bias left (~0.3 %) is well inside the ~1.5 % intervals.

    Over 40 seeds of this set-up (1 s under each load) the intervals held 230 of 240
    times (95.8 %; 34 seeds all six, 4 five, 2 fewer), RMS error / (half-width / 1.96)
    1.00-1.11 per parameter.
    """
    covered = 0
    for seed in (1, 2):
        out = identify_sysid(records(noise=0.05, seed=seed), threads=2, extrapolate=False)
        assert out.ok
        for name in TRUTH:
            lo, hi = out.parameters[name].ci95
            covered += lo <= TRUTH[name] <= hi
            # never far outside: |error| within 2.5 half-widths (beyond that an honest
            # interval misses with probability ~1e-6; 1.6 is the largest of the 240)
            half = math.log(hi / lo) / 2
            assert abs(math.log(out.parameters[name].value / TRUTH[name])) <= 2.5 * half, name
    # 12 correlated 95 % intervals: at most 2 misses (10 of 12 or more in 38 of 40 seed pairs
    # drawn from the 40 runs above)
    assert covered >= 10


@pytest.mark.slow
def test_one_spring_is_rank_deficient_and_gives_no_parameters():
    seen = []
    out = identify_sysid(records(loads=LOADS[:1]), threads=2, extrapolate=False,
                         progress=lambda done, total: seen.append((done, total)))
    d = out.diagnostics
    assert not out.ok and out.muscle is None
    assert d["cond_JtJ"] > 1 / RANK_TOL ** 2       # measured ~1e21
    assert d["structural_rank"] == 3               # alpha, beta and G0 of Eq. (8)
    for name in ("ki", "kp", "B", "C", "k"):
        assert out.parameters[name].value is None
        assert "rank-deficient" in out.parameters[name].reason
    assert "symmetric" in out.parameters["beta"].reason
    entry = out.to_dict()["parameters"]["kp_g_per_mm"]
    assert entry["value"] is None and entry["ci95"] is None and "cond(J^T J)" in entry["reason"]
    assert seen and seen[-1][0] == seen[-1][1]
    assert all(a[0] <= b[0] for a, b in zip(seen, seen[1:]))


def test_a_mass_load_has_a_second_muscle_with_the_same_response():
    """beta exchanged with the real rate of P (Eq. 4): Eq. (7) agrees to round-off."""
    load = Load.from_paper_units(ke=66, M=300)
    rates = -np.real(cf.poles(STIFF, load))
    (other,) = alternatives(STIFF, load)
    # beta takes P's real rate (31.145 1/s); P takes beta's
    assert abs(other.beta - rates[1]) < 1e-9 * rates[1] and rates[0] == pytest.approx(40.0)
    assert other.kp / STIFF.kp - 1 == pytest.approx(0.3264, abs=1e-3)
    s = 2j * np.pi * np.logspace(-1, 3, 200)
    # same transfer function: only round-off in the polynomial coefficients differs
    assert np.max(np.abs(cf.G(other, load, s) / cf.G(STIFF, load, s) - 1)) < 1e-12


@pytest.mark.slow
def test_one_mass_load_is_regular_but_not_unique():
    load = Load.from_paper_units(ke=66, M=300)
    out = identify_sysid(records(loads=(load,)), threads=2, extrapolate=False)
    d = out.diagnostics
    assert d["structural_rank"] == 5 and not out.ok      # locally regular
    for name in ("ki", "kp", "B", "C", "beta", "k"):
        assert out.parameters[name].value is None
        assert "not unique" in out.parameters[name].reason
    # the fit ends at one of the two muscles and names the other (paper units; 0.6 1/s:
    # the plain model's bias at 1 ms, ~ beta dt)
    assert min(abs(d["alternatives"][0]["beta"] - b) for b in (40.0, 31.145)) < 0.6
    # holding beta picks one: the rest is identified (plain model, bias-corrected: the
    # error left is second order, c (lambda dt)**2)
    held = identify_sysid(records(loads=(load,)), fix={"beta": STIFF.beta}, threads=2,
                          extrapolate=False)
    assert held.ok and held.diagnostics["alternatives"] == []
    for name in ("ki", "kp", "B", "C"):
        assert abs(rel_err(held.parameters[name].value, name)) <= 2 * (ALPHA_ISO * DT) ** 2


def test_fix_makes_one_spring_enough_for_beta_and_C():
    """With ki, kp, B held, alpha is known, so beta is the other rate and C follows (G0).

    The record has a 3 ms pure delay (conduction), given as known.
    """
    fix = {"ki": STIFF.ki, "kp": STIFF.kp, "B": STIFF.B}
    rec = synthetic_recording(STIFF, LOADS[0], duration_s=1.0, seed=5, delay_s=0.003)
    out = identify_sysid([rec], fix=fix, threads=2, extrapolate=False, delay_s=0.003)
    assert out.ok
    for name in fix:
        assert out.parameters[name].fixed and out.parameters[name].value == fix[name]
        assert out.to_dict()["parameters_si"][
            {"ki": "ki_N_per_m", "kp": "kp_N_per_m", "B": "B_N_s_per_m"}[name]]["fixed"]
    # plain model, bias-corrected: the error left is second order, c (lambda dt)**2
    for name in ("C", "beta"):
        assert abs(rel_err(out.parameters[name].value, name)) <= 2 * (ALPHA_ISO * DT) ** 2
    assert out.parameters["k"].reason.startswith("from the fixed")
    assert out.diagnostics["free"] == ["C", "beta"]


@pytest.mark.slow
def test_same_inputs_same_answer():
    recs = records(loads=LOADS[1:], seconds=0.5)
    a = identify_sysid(recs, threads=2, extrapolate=False).to_dict()
    b = identify_sysid(recs, threads=2, extrapolate=False).to_dict()
    a["diagnostics"].pop("wall_s")
    b["diagnostics"].pop("wall_s")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_rig_identify_method_sysid_needs_a_given_delay():
    import rig
    from rig.identify.api import check_options
    recs = records(loads=LOADS[:1], seconds=0.2)
    with pytest.raises(ParameterError, match='method="sysid" needs a given delay='):
        rig.identify(recs, method="sysid")
    with pytest.raises(ParameterError, match='method="sysid" needs a given delay='):
        check_options(method="sysid", delay="auto")      # before any input is read
    with pytest.raises(ParameterError, match="'freq', 'time', 'both', 'sysid'"):
        rig.identify(recs, method="mujoco")


@pytest.mark.slow
def test_rig_identify_method_sysid_is_the_freq_start_then_sysid():
    """rig.identify(method="sysid"): sysid's answer, the freq run it started from beside it."""
    import rig
    res = rig.identify(records(noise=0.01), method="sysid", delay=0.0, nthread=2)
    assert res.ok and res.method == "sysid" and set(res.methods) == {"freq", "sysid"}
    assert res.answer is res.methods["sysid"] and res.primary is res.methods["freq"]
    start, freq = res.methods["sysid"].diagnostics["start"], res.methods["freq"].muscle
    # started from the freq answer (C is rescaled to the recordings at the start)
    assert {k: v for k, v in start.items() if k != "C"} == {
        k: v for k, v in freq.to_paper_units().items() if k != "C"}
    for name in ("ki", "kp", "B", "C", "beta"):
        # 1 % noise on 1 s under each load: sysid's half-widths are ~0.3 % (5 % noise gives
        # ~1.5 %), so 2 % is several of them
        assert getattr(res.muscle, name) == pytest.approx(getattr(STIFF, name), rel=0.02), name
        assert res.parameters[name] is res.methods["sysid"].parameters[name]
    d = res.to_dict()
    assert d["method"] == "sysid" and d["diagnostics"]["ok"] is True
    assert d["parameters"] == d["methods"]["sysid"]["parameters"]
    assert "wall_s" not in d["methods"]["sysid"]["diagnostics"]   # same inputs, same JSON
    assert d["per_recording"] == d["methods"]["freq"]["per_recording"]


def test_bad_arguments():
    recs = records(loads=LOADS[:1], seconds=0.2)
    with pytest.raises(ParameterError, match="not a muscle parameter"):
        identify_sysid(recs, fix={"alpha": 3.0})
    with pytest.raises(ParameterError, match="all five"):
        identify_sysid(recs, fix=STIFF.to_si())
    with pytest.raises(ParameterError, match="does not divide the sample interval"):
        identify_sysid(recs, dt=3e-4)
    with pytest.raises(ParameterError, match="max_iter"):
        identify_sysid(recs, max_iter=0)
    with pytest.raises(ParameterError, match="delay_s"):
        identify_sysid(recs, delay_s=-0.001)
    with pytest.raises(ParameterError, match="InputRecording"):
        identify_sysid([])


def test_missing_extra_names_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco.sysid", None)
    with pytest.raises(ParameterError, match=r"pip install 'virtual-muscle-rig\[sysid\]'"):
        identify_sysid(records(loads=LOADS[:1], seconds=0.2))


def test_rollouts_send_mujoco_warnings_to_the_rig(monkeypatch):
    """The rig's warning callback is no longer installed at import: identify's rollouts
    install it for their duration (rig.engines.mujoco.mujoco_warnings_captured) and put
    the user's back."""
    import mujoco

    import rig.engines.mujoco as rig_mujoco
    import rig.identify.sysid.model as sysid_model
    seen = []
    real = sysid_model.mj_rollout.rollout

    def spy(*args, **kwargs):
        seen.append(mujoco.get_mju_user_warning())
        return real(*args, **kwargs)

    monkeypatch.setattr(sysid_model.mj_rollout, "rollout", spy)
    before = mujoco.get_mju_user_warning()
    rec = synthetic_recording(STIFF, LOADS[0], duration_s=0.5, seed=2)
    problem = Problem(import_sysid(), plan_recordings([rec], DT, DT, notch=False), {}, 1)
    problem.forced(STIFF)
    with rig_mujoco.mujoco_warnings_captured():
        rig_callback = mujoco.get_mju_user_warning()       # the rig's, as installed
    assert seen and all(cb is rig_callback for cb in seen)
    assert mujoco.get_mju_user_warning() is before

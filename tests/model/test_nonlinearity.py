"""The nonlinear variants as MuJoCo elements (rig.model.nonlinearity, rig.model.builder).

Golden values are MuJoCo's documented laws evaluated by hand (docs/nonlinear-variants.md):
a plain polynomial spring -(a e + b e^2 + c e^3), an odd damper -(a v + b v|v| + c v^3),
an affine gain C a (1 - u/vmax), a ← min(a + 1, N), and Coulomb friction whose stick
phase is a damper c = imp/(1 - imp) m 2/(dmax tc).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rig.engines import Condition, simulate
from rig.errors import DivergenceError, ParameterError
from rig.model import builder
from rig.model.nonlinearity import VARIANTS, Nonlinearity
from rig.model.polynomial import max_tangent, sign_loss
from rig.model.params import Load, preset
from rig.model.stimulus import regular_train, single_stimulus
from rig.model.units import GRAM_FORCE_N

MUSCLE = preset("plantaris")
ELASTIC = Load.from_paper_units(ke=66.0)
INERTIAL = Load.from_paper_units(ke=66.0, M=300.0)
G = GRAM_FORCE_N

#: One value per variant that is on (moderate: within the sign-safe range of a twitch).
ON = {"ki2": 200.0, "ki3": 500.0, "kp2": -50.0, "kp3": 100.0, "B2": 0.05, "B3": 1e-3,
      "fv_vmax": 40.0, "act_max": 0.7, "friction": 5.0}


def _trace(nl: Nonlinearity | None, load=INERTIAL, duration_s=0.05):
    cond = Condition(MUSCLE, load, single_stimulus(duration_s)) if nl is None else \
        Condition(MUSCLE, load, single_stimulus(duration_s), nonlinearity=nl)
    rec = simulate(cond)
    return np.stack([rec.g_N, rec.x_m, rec.x1_m, rec.active_N])


# --------------------------------------------------------------------------- units and values

def test_paper_units_convert_by_hand():
    nl = Nonlinearity.from_paper_units(ki2=1.0, ki3=1.0, B2=1.0, B3=1.0, fv_vmax=100.0,
                                       act_max=3.0, friction=2.0)
    # 1 g/mm^2 = 9.80665e-3 N / (1e-3 m)^2; 1 g/mm^3 = 9.80665e-3 N / (1e-3 m)^3
    assert nl.ki2 == pytest.approx(9806.65, rel=1e-15)
    assert nl.ki3 == pytest.approx(9.80665e6, rel=1e-15)
    assert nl.B2 == pytest.approx(9806.65, rel=1e-15)
    assert nl.B3 == pytest.approx(9.80665e6, rel=1e-15)
    assert nl.fv_vmax == pytest.approx(0.1, rel=1e-15)            # 100 mm/s
    assert nl.act_max == 3.0 and nl.friction == pytest.approx(2 * G, rel=1e-15)
    assert nl.active == ("ki2", "ki3", "B2", "B3", "fv_vmax", "act_max", "friction")


def test_option_texts_take_paper_units_and_si():
    nl = Nonlinearity.parse({"kp3": "50", "ki2": "5N/m^2", "B2": "0.1g*s^2/mm^2",
                             "fv_vmax": "0.04m/s", "act_max": "inf", "friction": "0.01N"})
    assert nl.kp3 == pytest.approx(50 * 9.80665e6) and nl.ki2 == 5.0
    assert nl.B2 == pytest.approx(980.665) and nl.fv_vmax == 0.04
    assert math.isinf(nl.act_max) and nl.friction == 0.01
    assert nl.active == ("ki2", "kp3", "B2", "fv_vmax", "friction")


@pytest.mark.parametrize("texts, match", [
    ({"fv_vmax": "-3"}, r"--fv-vmax = '-3' is out of range; allowed: > 0 or inf mm/s"),
    ({"act_max": "0"}, r"--act-max = '0' is out of range"),
    ({"friction": "-1"}, r"--friction = '-1' is out of range; allowed: >= 0 g"),
    ({"B2": "abc"}, r"--B2 = 'abc' is not a number"),
    ({"kp2": "inf"}, r"--kp2 = 'inf' is out of range; allowed: finite"),
    ({"ki3": "3furlongs"}, r"--ki3 = '3furlongs': unknown unit"),
])
def test_bad_values_are_refused_naming_the_option(texts, match):
    with pytest.raises(ParameterError, match=match):
        Nonlinearity.parse(texts)


def test_dict_round_trip_and_json_safe():
    nl = Nonlinearity.from_paper_units(**ON)
    d = nl.to_dict()
    assert Nonlinearity.from_dict(d) == nl
    assert Nonlinearity().to_dict()["si"]["fv_vmax"] is None    # inf is written as null
    assert Nonlinearity.from_dict(None).is_linear


# --------------------------------------------------------------------------- off = today's model

@pytest.mark.parametrize("name", list(VARIANTS))
def test_each_variant_off_is_todays_model_bit_for_bit(name):
    off = Nonlinearity(**{name: VARIANTS[name][2]})
    today = builder.build(MUSCLE, INERTIAL).model
    model = builder.build(MUSCLE, INERTIAL, nonlinearity=off).model
    fields = [f for f in dir(today) if not f.startswith("_")]
    for f in fields:
        a = getattr(today, f)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, getattr(model, f)), f
    assert np.array_equal(_trace(off), _trace(None))
    # and the switch reaches the engine: the variant on changes the trace
    assert not np.array_equal(_trace(Nonlinearity.from_paper_units(**{name: ON[name]})),
                              _trace(None))


# --------------------------------------------------------------------------- MuJoCo's laws

def _forward(nl, load, qpos, qvel, act):
    rig = builder.build(MUSCLE, load, nonlinearity=nl)
    m, d = rig.model, mujoco.MjData(rig.model)
    d.qpos[:], d.qvel[:], d.act[0] = qpos, qvel, act
    mujoco.mj_forward(m, d)
    return m, d


def test_series_spring_is_the_plain_polynomial():
    nl = Nonlinearity.from_paper_units(ki2=200.0, ki3=500.0)
    for x1, x in ((-0.8e-3, -0.5e-3), (0.2e-3, -0.1e-3)):   # x2 = +0.3 mm, then -0.3 mm
        _, d = _forward(nl, ELASTIC, [x1, x], [0.0, 0.0], 0.0)
        e = x - x1
        tension = MUSCLE.ki * e + nl.ki2 * e * e + nl.ki3 * e ** 3     # e^2, not |e| e
        # qfrc on x (coef +1) is -tension; the parallel and external springs add theirs
        assert d.qfrc_spring[1] == pytest.approx(-tension - ELASTIC.ke * x, rel=1e-12)
        assert d.qfrc_spring[0] == pytest.approx(tension - MUSCLE.kp * x1, rel=1e-12)


def test_dashpot_is_odd_with_v_abs_v():
    nl = Nonlinearity.from_paper_units(B2=0.05, B3=1e-3)
    for v in (0.03, -0.03):
        _, d = _forward(nl, ELASTIC, [0.0, 0.0], [v, 0.0], 0.0)
        assert d.qfrc_damper[0] == pytest.approx(-(MUSCLE.B * v + nl.B2 * v * abs(v)
                                                   + nl.B3 * v ** 3), rel=1e-12)


def test_force_velocity_gain_on_the_shortening_speed():
    nl = Nonlinearity.from_paper_units(fv_vmax=40.0)
    vmax = nl.fv_vmax
    for a, v1 in ((1.0, 0.0), (1.0, -0.01), (2.0, -0.02), (1.0, 0.01), (1.0, -0.06)):
        _, d = _forward(nl, ELASTIC, [0.0, 0.0], [v1, 0.0], a)
        u = -v1                                                    # shortening speed
        want = MUSCLE.C * a * max(0.0, 1.0 - u / vmax)             # clamped at 0 beyond vmax
        assert d.actuator_force[0] == pytest.approx(want, rel=1e-12, abs=1e-15)


def test_saturation_is_a_clamp_at_each_stimulus_on_a_fast_train():
    n_max = 3.0
    nl = Nonlinearity(act_max=n_max)
    train = regular_train(100.0, 0.3)                              # 10 ms apart, a(inf) = 7.9
    rec = simulate(Condition(MUSCLE, Load.isometric(), train, nonlinearity=nl))
    k = np.unique(np.round(rec.stimulus_times_s / 2e-5).astype(int))
    a, want = 0.0, []
    for i, step in enumerate(k):
        if i:
            a *= math.exp(-MUSCLE.beta * (step - k[i - 1]) * 2e-5)
        a = min(a + 1.0, n_max)                                    # the law
        want.append(a)
    got = rec.active_N[k] / MUSCLE.C
    # the rig's impulse adds 1 to within eps/(beta dt) ~ 1e-12; decay by exp(-beta dt) per step
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert got.max() == pytest.approx(n_max, rel=1e-12) and np.sum(np.isclose(got, n_max)) > 20


def test_saturation_clamps_the_first_stimulus_too():
    nl = Nonlinearity(act_max=0.5)
    rec = simulate(Condition(MUSCLE, ELASTIC, single_stimulus(0.01), nonlinearity=nl))
    assert rec.active_N[0] == pytest.approx(0.5 * MUSCLE.C, rel=1e-15)   # not 1*C at t = 0


# --------------------------------------------------------------------------- friction

def _step_with_friction(friction_g: float, M_g: float = 300.0, n: int = 15000):
    """A twitch stepped in Python, logging the friction row's force, x and v (dt 2e-5 s)."""
    nl = Nonlinearity.from_paper_units(friction=friction_g)
    load = Load.from_paper_units(ke=66.0, M=M_g)
    rig = builder.build(MUSCLE, load, nonlinearity=nl)
    m, d = rig.model, mujoco.MjData(rig.model)
    d.act[0] = rig.initial_activation(1)
    x, v, f, drive, slide = (np.empty(n) for _ in range(5))
    for k in range(n):
        mujoco.mj_step(m, d)
        row = int(np.flatnonzero(d.efc_type == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)[0])
        x[k], v[k], f[k] = d.qpos[1], d.qvel[1], d.efc_force[row]
        drive[k] = -MUSCLE.ki * (d.qpos[1] - d.qpos[0]) - load.ke * d.qpos[1]
        # sliding where the Huber law saturates (efc_state is not reliable here, NOTE 4.0.1)
        slide[k] = abs(f[k]) >= nl.friction * (1 - 1e-9)
    return nl, load, x, v, f, drive, slide.astype(bool)


def test_friction_below_threshold_moves_only_by_the_creep():
    nl, load, x, v, f, drive, slide = _step_with_friction(400.0)   # > the twitch's 150 g
    creep = builder.friction_creep(nl, MUSCLE, load)
    per_newton = creep["measured_creep_mm_per_s_per_g"] * 1e-3 / G   # m/s per N
    assert not slide.any()
    bound = np.sum(np.abs(drive)) * 2e-5 * per_newton              # creep at v = F/c
    # 1.5: the creep velocity settles within a few steps (tc = 2 dt), the bound uses |F|
    assert np.max(np.abs(x)) <= 1.5 * bound
    assert np.max(np.abs(x)) < 1e-8                                # 1e-5 mm: held
    assert creep["measured_creep_mm_per_s_per_g"] == pytest.approx(
        creep["creep_mm_per_s_per_g"], rel=1e-3)                   # F R / B, the soft law


def test_friction_slides_a_strong_pull_with_the_friction_force():
    nl, load, x, v, f, drive, slide = _step_with_friction(10.0)
    assert slide.sum() > 1000                                      # it slides ...
    # ... and there the constraint force is the friction force, opposing the motion
    np.testing.assert_allclose(np.abs(f[slide]), nl.friction, rtol=1e-9)
    moving = slide & (np.abs(v) > 1e-6)
    assert np.all(np.sign(f[moving]) == -np.sign(v[moving]))
    # the work it does while sliding is the friction force times the distance slid
    work = np.sum(f[slide] * v[slide]) * 2e-5
    distance = np.sum(np.abs(v[slide])) * 2e-5                     # = sum |x_k+1 - x_k| there
    assert work == pytest.approx(-nl.friction * distance, rel=1e-9)
    assert distance == pytest.approx(np.sum(np.abs(np.diff(np.concatenate([[0.0], x])))[slide]),
                                     rel=1e-9)
    # the transducer force is reduced by the friction (same twitch, friction off)
    g_on = -load.ke * x
    g_off = _trace(None, load=load, duration_s=0.3)[0]
    assert np.max(g_on) < np.max(g_off)


def test_friction_creep_grows_as_one_over_the_load_mass():
    nl = Nonlinearity.from_paper_units(friction=5.0)
    creep = [builder.friction_creep(nl, MUSCLE, Load.from_paper_units(ke=66.0, M=M))
             ["creep_mm_per_s_per_g"] for M in (40.0, 300.0, 1500.0)]
    assert creep[0] / creep[1] == pytest.approx(300 / 40, rel=1e-9)
    assert creep[1] / creep[2] == pytest.approx(1500 / 300, rel=1e-9)
    # MuJoCo's defaults (solref 0.02 1, solimp 0.9 0.95) creep 0.26 mm/s per g at 40 g;
    # c = 9 * 0.04 * 2/(0.95 * 0.02) = 37.9 N s/m -> 9.81e-3/37.9 m/s per g
    assert 9.80665e-3 / (9 * 0.04 * 2 / (0.95 * 0.02)) * 1e3 == pytest.approx(0.2588, rel=1e-3)
    assert creep[0] < 1e-6 * 0.2588 * 1e1                         # the rig's: ~1e-6 of that


@pytest.mark.parametrize("load, match", [
    (Load.isometric(), r"friction = 5 g is not allowed with ke inf"),
    (ELASTIC, r"friction = 5 g needs a load mass"),
])
def test_friction_needs_a_moving_mass(load, match):
    with pytest.raises(ParameterError, match=match):
        builder.build(MUSCLE, load, nonlinearity=Nonlinearity.from_paper_units(friction=5.0))


# --------------------------------------------------------------------------- refusals

def test_polynomials_need_mujoco_3_7():
    nl = Nonlinearity.from_paper_units(kp3=100.0, friction=1.0)
    with pytest.raises(ParameterError, match=r"kp3 need MuJoCo >= 3\.7\.0 .*MuJoCo 3\.6\.2"):
        nl.check_mujoco("3.6.2")
    nl.check_mujoco("3.7.0")
    Nonlinearity.from_paper_units(friction=1.0).check_mujoco("3.3.4")   # no polynomial


@pytest.mark.parametrize("engine, values, match", [
    ("lti", {"act_max": 3.0}, r'act_max with engine="lti"'),
    ("lti", {"friction": 1.0}, r'friction with engine="lti"'),
    ("mjx", {"B2": 0.05}, r'B2 with engine="mjx": MJX .* silently ignores'),
])
def test_engines_refuse_what_they_cannot_run(engine, values, match):
    cond = Condition(MUSCLE, INERTIAL, single_stimulus(0.01),
                     nonlinearity=Nonlinearity.from_paper_units(**values))
    with pytest.raises(ParameterError, match=match):
        simulate(cond, engine=engine)


def test_sign_loss_within_the_linear_reach_is_refused_before_the_run():
    # ki2 = -2000 g/mm^2: ki + ki2 e = 0 at e = 220/2000 = 0.11 mm < the twitch's 0.27 mm
    cond = Condition(MUSCLE, ELASTIC, single_stimulus(0.1),
                     nonlinearity=Nonlinearity.from_paper_units(ki2=-2000.0))
    with pytest.raises(ParameterError, match=r"ki2: the series spring's force loses its sign "
                                             r"\(z\*f\(z\) < 0\) from x2 = 0\.11 mm"):
        simulate(cond)


def test_sign_loss_beyond_the_linear_reach_is_caught_naming_the_variant():
    # kp2 = 72 g/mm^2: kp + kp2 e = 0 at x1 = -90/72 = -1.25 mm, beyond the linear -1.18 mm;
    # the softening spring stretches further, loses its sign and the node runs away
    cond = Condition(MUSCLE, ELASTIC, single_stimulus(0.3),
                     nonlinearity=Nonlinearity.from_paper_units(kp2=72.0))
    with pytest.raises(DivergenceError, match=r"kp2 loses its force's sign from x1 = -1\.25 mm"):
        simulate(cond)


def test_a_run_beyond_vmax_is_reported_naming_the_variant():
    nl = Nonlinearity.from_paper_units(fv_vmax=40.0)
    ranges = {"x1": (-1e-3, 0.0), "x2": (0.0, 1e-4), "v1": (-0.05, 0.01)}   # u = 50 mm/s
    with pytest.raises(DivergenceError, match=r"fv_vmax = 40 mm/s: the run reached a "
                                              r"shortening speed of 50 mm/s"):
        nl.check_ranges(MUSCLE, ranges, before_run=False)
    nl.check_ranges(MUSCLE, {**ranges, "v1": (-0.039, 0.0)}, before_run=False)


@pytest.mark.parametrize("a, b, c, lo, hi, odd, want", [
    (100.0, 0.0, 5.0, -1.0, 1.0, False, None),             # c >= 0, b = 0: safe
    (100.0, -300.0, 0.0, -1.0, 1.0, False, 1 / 3),         # 100 - 300 e = 0
    (100.0, -300.0, 0.0, -1.0, 0.2, False, None),          # ... beyond the reach
    (100.0, 300.0, 0.0, -1.0, 0.2, False, -1 / 3),         # e < 0 side
    (4.0, -30.0, 50.0, -1.0, 1.0, True, 0.2),              # 4 - 30 s + 50 s^2: roots 0.2, 0.4
    (4.0, -30.0, 50.0, -0.15, 0.1, True, None),           # |v| < 0.2 on both sides
    (4.0, -30.0, 50.0, -0.5, 0.1, True, -0.2),            # odd: the same root for v < 0
    (0.0, -5.0, 0.0, -1.0, 1.0, False, 0.0),               # kp = 0: lost at once
])
def test_sign_loss_roots_by_hand(a, b, c, lo, hi, odd, want):
    z = sign_loss(a, b, c, lo, hi, odd=odd)
    assert (z is None) if want is None else z == pytest.approx(want, abs=1e-15)


def test_max_tangent_by_hand():
    assert max_tangent(10.0, 2.0, 3.0, -1.0, 2.0) == pytest.approx(10 + 8 + 36)   # 2*2*2, 3*3*4
    assert max_tangent(10.0, 0.0, -3.0, -1.0, 2.0) == pytest.approx(10.0)          # at 0


# --------------------------------------------------------------------------- mjx

@pytest.mark.slow
@pytest.mark.parametrize("values, load", [
    ({"friction": 10.0}, INERTIAL),
    ({"fv_vmax": 40.0}, ELASTIC),
    ({"act_max": 0.7}, Load.isometric()),
    ({"fv_vmax": 40.0, "act_max": 1.5, "friction": 3.0}, INERTIAL),
])
def test_mjx_runs_the_non_polynomial_variants_as_c_mujoco(values, load):
    pytest.importorskip("mujoco.mjx")
    from rig.engines.mjx import simulate_mjx
    cond = Condition(MUSCLE, load, regular_train(40.0, 0.1),
                     nonlinearity=Nonlinearity.from_paper_units(**values))
    c_rec, x_rec = simulate(cond), simulate_mjx([cond])[0]
    for key in ("g_N", "x1_m", "active_N"):
        a, b = getattr(c_rec, key), getattr(x_rec, key)
        # the same float64 update in another order: round-off (measured <= 4e-16 on the
        # note's cases; 1e-12 as tests/engines/test_mjx.py), a wrong law would be >= 1e-6
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a)), key

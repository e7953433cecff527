"""The lever in force mode, the isotonic quick release and the isovelocity ramp.

Checks against things the engine does not compute itself:

(a) x's own step equation, m2 (v_{k+1} - v_k)/dt = F_cmd,k - ki x2_k, to round-off:
    the motor's force is the command exactly, the transducer differs from it by
    the lever node's inertial force (measured here);
(b) the paper's massless model under an imposed force: F = F_cmd, x = x1 + F/ki,
    B x1' + kp x1 = F(t) - C a(t) (Eq. 1 with ki x2 given), by solve_ivp;
(c) the isotonic split: the state is continuous across it (against a length run
    held through), a clamp at the force of the release leaves x where it is, and
    the velocity after the recoil matches (b) with the isometric Eq. (1) before it;
(d) the isovelocity ramp's force at L0 against rig.theory.lever's closed form.
The engine against the exact discrete map: tests/theory/test_lever_map.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rig
from rig.engines.lever import run_length_program
from rig.engines.lever_force import run_force_program
from rig.engines.lever_fv import (
    RINGING_PERIOD_STEPS,
    recoil_velocity,
    run_isotonic,
    run_isovelocity,
    tetanus_times,
)
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.lever import build_force_lever
from rig.theory import lever as theory

PLANTARIS = rig.preset("plantaris")
TABLE1 = rig.preset("table1")
MUSCLES = [PLANTARIS, TABLE1]
IDS = ["plantaris", "table1"]


def step_tolerance(muscle, dt):
    """alpha_iso*dt/2 (Eq. 11's rate (kp + ki)/B): the half-step lag of a first-order step
    on the network's fastest rate, relative (tests/engines/test_lever_engine.py derives it)."""
    return (muscle.kp + muscle.ki) / muscle.B * dt / 2.0


def massless_x1(muscle, force_of_t, stimulus_times_s, t_eval, t0=0.0, x1_0=0.0, breaks=()):
    """x1 of the paper's massless node under a given series force F(t), by solve_ivp.

    Eq. (1) with ki x2 = F: B x1' = F(t) - kp x1 - C a(t), a(t) = sum exp(-beta (t - t_i))
    over t_i <= t, from x1(t0) = x1_0; integrated piece by piece between the
    stimuli and ``breaks`` (where F jumps), DOP853 at rtol 1e-11.
    """
    kp, B, C, beta = muscle.kp, muscle.B, muscle.C, muscle.beta
    ts = np.sort(np.asarray(stimulus_times_s, dtype=float))

    def rhs(t, y):
        a = np.sum(np.exp(-beta * (t - ts[ts <= t])))
        return [(force_of_t(t) - kp * y[0] - C * a) / B]

    cuts = np.concatenate([ts, np.asarray(breaks, dtype=float)])
    edges = np.unique(np.concatenate([[t0], cuts[(cuts > t0) & (cuts < t_eval[-1])],
                                      [t_eval[-1]]]))
    out = np.full(t_eval.size, np.nan)
    y = [x1_0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        last = hi == edges[-1]
        sel = (t_eval >= lo) & ((t_eval <= hi) if last else (t_eval < hi))
        pts = np.append(t_eval[sel], hi) if not last else t_eval[sel]
        # evaluate just inside the piece: the right-hand side jumps at its edges
        sol = solve_ivp(rhs, (lo, hi), y, t_eval=pts, method="DOP853", rtol=1e-11,
                        atol=1e-16, first_step=min(1e-6, hi - lo))
        out[sel] = sol.y[0, :sel.sum()]
        y = [sol.y[0, -1]]
    return out


# --------------------------------------------------------------------------- (a)

@pytest.mark.parametrize("inertia", [None, 1e-3], ids=["ideal", "1g"])
def test_the_motor_force_is_the_command_and_the_transducer_differs_by_inertia(inertia):
    n = 10_000
    t = np.arange(n) * DEFAULT_DT
    F = 0.3 * np.sin(2 * np.pi * 28 * t)
    res = run_force_program(PLANTARIS, F, [0.05, 0.1], lever_inertia_kg=inertia)
    m2 = res.masses.m2
    assert m2 == max(0.0 if inertia is None else inertia, PLANTARIS.ki * DEFAULT_DT ** 2)
    inertial = m2 * np.diff(res.v_m_per_s) / DEFAULT_DT        # m2 x'' over each step
    # implicitfast's step on x (no damping there): m2 (v+ - v) = dt (F_cmd - ki x2), exactly
    # but for round-off in v (~1e-16 relative) times m2/dt
    assert np.max(np.abs(inertial - res.inertial_force_N[:-1])) <= 1e-9 * np.max(np.abs(F))
    lever = build_force_lever(PLANTARIS, lever_inertia_kg=inertia)
    import mujoco
    data = mujoco.MjData(lever.model)
    data.ctrl[lever.motor_index] = 0.123
    mujoco.mj_forward(lever.model, data)
    assert data.actuator_force[lever.motor_index] == 0.123        # gain 1, no bias: exact


def ringing(velocity_jump_m_per_s):
    """The ideal lever node's ringing after x' jumps by dv, in force: ki dt dv.

    With m2 = ki dt^2 the node's own mode has ki dt^2/m2 = 1, semi-implicit Euler's
    eigenvalues e^(+-i pi/3): a 6-step period; a jump dv in the massless x' is an
    initial velocity error dv of the node, i.e. a swing m2 dv/dt = ki dt dv of m2 x''.
    """
    return PLANTARIS.ki * DEFAULT_DT * abs(velocity_jump_m_per_s)


def test_the_ideal_levers_inertial_force_is_its_node_ringing():
    n = 10_000
    t = np.arange(n) * DEFAULT_DT
    smooth = run_force_program(PLANTARIS, 0.15 * (1 - np.cos(2 * np.pi * 28 * t)))
    # no kink, no stimulus: m2 x'' with x ~ F/k is m2 w^2 F/k = dt^2 w^2 ki/k ~ 2e-5 of F
    # (measured 1.2e-5 of 0.3 N)
    assert np.max(np.abs(smooth.inertial_force_N)) <= 1e-4 * 0.3       # see the comment
    # a sine from rest has a kink: x' jumps by F'(0)/ki (massless: x = x1 + F/ki, x1'(0) = 0)
    w = 2 * np.pi * 28
    kink = run_force_program(PLANTARIS, 0.3 * np.sin(w * t))
    assert np.max(np.abs(kink.inertial_force_N)) == pytest.approx(
        ringing(0.3 * w / PLANTARIS.ki), rel=0.01)            # measured 1.0000: the law itself
    # a stimulus jumps x1' by -C/B, and x' with it (x2 is held by the command)
    kicked = run_force_program(PLANTARIS, 0.15 * (1 - np.cos(w * t)), [0.05])
    assert np.max(np.abs(kicked.inertial_force_N)) == pytest.approx(
        ringing(PLANTARIS.C / PLANTARIS.B), rel=0.01)         # measured 0.999


def test_a_force_program_split_in_two_is_the_whole_run():
    n = 5_000
    t = np.arange(2 * n) * DEFAULT_DT
    F = 0.15 * (1 - np.cos(2 * np.pi * 28 * t))
    stim = [0.03, 0.1, 0.13]                         # one on the split step (t = 0.1 s)
    whole = run_force_program(PLANTARIS, F, stim)
    first = run_force_program(PLANTARIS, F[:n], stim[:1])
    second = run_force_program(PLANTARIS, F[n:], [0.0, stim[2] - n * DEFAULT_DT],
                               initial_state=first.final_state)
    joined = np.concatenate([first.x_m, second.x_m])
    # the carried state is MuJoCo's own, as floats: the same steps from the same numbers,
    # but the last stimulus time is 0.13 - 0.1 s, rounded to its step as 0.13 s is
    assert np.max(np.abs(joined - whole.x_m)) <= 1e-12 * np.max(np.abs(whole.x_m))  # round-off
    assert np.array_equal(second.stimulus_counts.nonzero()[0] + n,
                          whole.stimulus_counts.nonzero()[0][1:])


# --------------------------------------------------------------------------- (b)

@pytest.mark.parametrize("muscle", MUSCLES, ids=IDS)
def test_force_mode_follows_eq1_under_an_imposed_force(muscle):
    n = 10_000
    t = np.arange(n) * DEFAULT_DT
    F_of_t = lambda s: 0.3 * np.sin(2 * np.pi * 28 * s)        # noqa: E731
    stim = [0.05, 0.0502, 0.12]
    res = run_force_program(muscle, F_of_t, stim, duration_s=n * DEFAULT_DT)
    x_ref = massless_x1(muscle, F_of_t, stim, t) + F_of_t(t) / muscle.ki
    err = np.max(np.abs(res.x_m - x_ref)) / np.max(np.abs(x_ref))
    # measured 5.4e-4 (plantaris) and 4.6e-4 (table1) of the peak
    assert err <= step_tolerance(muscle, DEFAULT_DT)            # half-step lag, see step_tolerance


# --------------------------------------------------------------------------- (c)

@pytest.mark.parametrize("muscle", MUSCLES, ids=IDS)
def test_the_isotonic_state_is_continuous_across_the_split(muscle):
    res = run_isotonic(muscle, rate_hz=100.0, train_duration_s=0.3, release_time_s=0.2,
                       clamp_fraction=1.0)
    r, n = res.release_step, res.time_s.size
    train = tetanus_times(100.0, 0.3)
    held = run_length_program(muscle, np.zeros(n), train[train < n * DEFAULT_DT])
    assert np.array_equal(res.force_N[:r], held.force_N[:r])      # the same rollout, bit for bit
    scale = np.max(np.abs(held.x1_m))
    # row r is the carried state (the force mode forms x2 = x - x1 from joints,
    # the length mode from world positions: one ulp of 0.05 m on x2 ~ 5e-3 m)
    assert abs(res.force_N[r] - held.force_N[r]) <= 1e-12 * held.force_N[r]   # round-off
    # one step later both integrated the same equation from the same state and the same x_r
    assert abs(res.x1_m[r + 1] - held.x1_m[r + 1]) <= 1e-12 * scale           # round-off
    assert np.allclose(res.active_N, held.active_N, rtol=1e-13, atol=0)     # round-off
    # a clamp at the force of the release: x does not move on the first step...
    assert abs(res.x_m[r + 1] - res.x_m[r]) <= 1e-15               # round-off of 0.0 m
    # ...and then only as x1 does: x2 = F/ki stays at its value at the release (no
    # recoil) but for the node's ringing after each stimulus, ki dt C/B in force
    ring = muscle.ki * DEFAULT_DT * muscle.C / muscle.B
    assert np.max(np.abs(res.force_N[r:] - res.force_at_release_N)) <= 2 * ring  # measured 0.91, 0.90 ring


def isotonic_reference(muscle, res):
    """x of the massless model through the release: isometric Eq. (1) (closed form), then
    the clamp; the engine's 6-step command ramp as a step at t_r + 2.5 dt (equal area)."""
    t, r = res.time_s, res.release_step
    tr = t[r]
    train = tetanus_times(100.0, 0.3)                  # the run's train, from its definition
    stim = train[train < t[-1] + DEFAULT_DT]
    F_r = float(theory.force_impulses(muscle, stim, [tr])[0])        # x held at 0
    x1_r = -F_r / muscle.ki
    t_step = tr + (RINGING_PERIOD_STEPS - 1) / 2.0 * DEFAULT_DT
    # the clamp relative to the reference's own F_r, as the engine's is to its own
    Fc = res.clamp_force_N / res.force_at_release_N * F_r

    def F_of_t(s):
        return np.where(np.asarray(s) < t_step, F_r, Fc)

    after = t[r:]
    x1 = massless_x1(muscle, F_of_t, stim, after, t0=tr, x1_0=x1_r, breaks=[t_step])
    x = np.zeros_like(t)
    x[r:] = x1 + F_of_t(after) / muscle.ki
    return x


@pytest.mark.parametrize("muscle", MUSCLES, ids=IDS)
@pytest.mark.parametrize("fraction", [0.0, 0.5, 1.0])
def test_the_isotonic_velocity_is_the_massless_models(muscle, fraction):
    res = run_isotonic(muscle, rate_hz=100.0, train_duration_s=0.3, release_time_s=0.2,
                       clamp_fraction=fraction)
    x_ref = isotonic_reference(muscle, res)
    v_ref = recoil_velocity(x_ref, DEFAULT_DT, res.release_step, res.velocity_window_s)
    scale = abs(recoil_velocity(isotonic_reference(muscle, run_isotonic(
        muscle, rate_hz=100.0, train_duration_s=0.3, release_time_s=0.2, clamp_fraction=0.0)),
        DEFAULT_DT, res.release_step, res.velocity_window_s))
    # the step error on the node (alpha_iso dt/2 of the swing); measured 3.2e-4, 1.6e-4,
    # 9e-7 (plantaris) and 2.8e-4, 1.4e-4, 2.5e-7 (table1) of the velocity at a release to 0
    assert abs(res.velocity_m_per_s - v_ref) <= step_tolerance(muscle, DEFAULT_DT) * scale


# --------------------------------------------------------------------------- (d)

@pytest.mark.parametrize("muscle", MUSCLES, ids=IDS)
@pytest.mark.parametrize("v", [-0.05, 0.05])
def test_the_isovelocity_force_at_l0_is_the_closed_forms(muscle, v):
    ta, tc = 0.2, 0.3
    force, res = run_isovelocity(muscle, velocity_m_per_s=v, crossing_time_s=tc, ramp_start_s=ta,
                                 rate_hz=100.0, train_duration_s=0.4)
    # closed form: the held start x_a = v (ta - tc) is a step at t = 0 (Hx's step response
    # ki - (ki^2/(B alpha)) (1 - e^(-alpha t))), the ramp from ta is force_ramp, the tetanus
    # force_impulses (rig.theory.lever; Eq. 1 with x given, all linear: superposed)
    ki, B = muscle.ki, muscle.B
    alpha = (muscle.ki + muscle.kp) / B
    t = res.time_s
    x_a = v * (ta - tc)
    step = x_a * (ki - ki ** 2 / (B * alpha) * -np.expm1(-alpha * t))
    ref = step + theory.force_ramp(muscle, v, t, t0=ta) + theory.force_impulses(
        muscle, tetanus_times(100.0, 0.4)[tetanus_times(100.0, 0.4) < t[-1] + DEFAULT_DT], t)
    k = int(round(tc / DEFAULT_DT))
    peak = np.max(np.abs(ref))
    # measured 1.1-1.3e-4 of the peak (trace: 1.3-2.0e-4)
    assert abs(force - ref[k]) <= step_tolerance(muscle, DEFAULT_DT) * peak   # half-step lag
    assert res.x_command_m[k] == pytest.approx(0.0, abs=1e-15)            # L0 at t_c
    assert np.max(np.abs(res.force_N - ref)) <= step_tolerance(muscle, DEFAULT_DT) * peak


def test_isovelocity_is_the_length_program_it_says():
    force, res = run_isovelocity(PLANTARIS, velocity_m_per_s=-0.02, crossing_time_s=0.05,
                                 ramp_start_s=0.04, rate_hz=50.0, train_duration_s=0.1)
    t = res.time_s
    assert np.allclose(res.x_command_m, -0.02 * (np.clip(t, 0.04, t[-1] + DEFAULT_DT) - 0.05),
                       rtol=0, atol=1e-17)                          # round-off of the program
    assert force == res.force_N[int(round(0.05 / DEFAULT_DT))]


# --------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("kwargs, match", [
    ({"F_N": np.array([0.0, np.nan])}, r"F_N = nan N at t = 2e-05 s is out of range"),
    ({"F_N": np.zeros((2, 2))}, r"F_N has shape \(2, 2\)"),
    ({"F_N": lambda t: t}, r"F_N is a callable of t but duration_s is None"),
    ({"F_N": np.zeros(10), "duration_s": 1.0}, r"F_N has 10 values but duration_s = 1 s"),
    ({"F_N": np.zeros(10), "lever_inertia_kg": -1.0}, r"lever_inertia_kg = -1 kg is out of range"),
    ({"F_N": np.zeros(10), "stimulus_times_s": [1.0]}, r"stimulus times must lie in"),
    ({"F_N": np.zeros(10), "initial_state": (0, 0)}, r"initial_state = \(0, 0\) is not a LeverState"),
])
def test_bad_force_programs_are_refused_before_work(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        run_force_program(PLANTARIS, **kwargs)


ISO = dict(rate_hz=100.0, train_duration_s=0.3, release_time_s=0.2)


@pytest.mark.parametrize("kwargs, match", [
    ({}, r"give exactly one of clamp_force_N \(N\) and clamp_fraction"),
    ({"clamp_force_N": 1.0, "clamp_fraction": 0.5}, r"give exactly one of"),
    ({"clamp_force_N": -1.0}, r"clamp_force_N = -1 N is out of range; allowed: >= 0"),
    ({"clamp_fraction": 0.5, "release_time_s": 0.0}, r"release_time_s = 0 s is out of range"),
    ({"clamp_fraction": 0.5, "duration_s": 0.203}, r"duration_s = 0.203 s ends before"),
    ({"clamp_fraction": 0.5, "velocity_window_s": (0.0, 1e-3)},
     r"velocity_window_s = \(0, 0.001\) s is out of range"),
    ({"clamp_fraction": 0.5, "release_steps": 0}, r"release_steps = 0 is out of range"),
    ({"clamp_fraction": 0.5, "rate_hz": -5.0}, r"rate_hz = -5 Hz is out of range"),
    ({"clamp_fraction": 0.5, "rate_hz": 1e5}, r"rate_hz = 100000 Hz is out of range; allowed: "
                                              r"> 0 and <= 1/dt = 50000 Hz"),
    ({"clamp_fraction": -0.5}, r"clamp_fraction = -0.5 \(of the force at release\) is out"),
    ({"clamp_fraction": 0.5, "hold_length_m": 0.05}, r"x_m = 0.05 m at t = 0 s is out of range"),
])
def test_bad_releases_are_refused_before_work(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        run_isotonic(PLANTARIS, **{**ISO, **kwargs})


RAMP = dict(velocity_m_per_s=-0.05, crossing_time_s=0.3, ramp_start_s=0.2, rate_hz=100.0,
            train_duration_s=0.4)


@pytest.mark.parametrize("kwargs, match", [
    ({"velocity_m_per_s": -0.5}, r"velocity_m_per_s = -0.5 m/s over the ramp"),
    ({"velocity_m_per_s": np.nan}, r"velocity_m_per_s = nan m/s is not finite"),
    ({"crossing_time_s": 0.300001}, r"crossing_time_s = 0.300001 s is not on the step grid"),
    ({"ramp_start_s": 0.35}, r"allowed: ramp_start_s < crossing_time_s < ramp_end_s"),
    ({"duration_s": 0.25}, r"duration_s = 0.25 s ends before crossing_time_s = 0.3 s"),
    ({"rate_hz": 0.0}, r"rate_hz = 0 Hz is out of range"),
])
def test_bad_ramps_are_refused_before_work(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        run_isovelocity(PLANTARIS, **{**RAMP, **kwargs})


def test_tetanus_counts_as_the_lab_does():
    assert tetanus_times(275.0, 0.081).size == 22              # issue 22: not 23
    assert np.allclose(tetanus_times(50.0, 0.1, 0.2), [0.2, 0.22, 0.24, 0.26, 0.28], atol=1e-15)

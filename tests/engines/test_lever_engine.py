"""The lever in length mode: rig.model.lever and rig.engines.lever.run_length_program.

The lever is a mocap body moved by ``mujoco.rollout`` (``mjSTATE_MOCAP_POS``); the
series spring ki is a spatial tendon from a site on it to the contractile node.
Three checks, each against something the engine does not compute itself:

(a) the length followed is the command, to round-off (the mocap body is not
    integrated, so the only error is the rounding of 0.10 m + x);
(b) a program that holds x = 0 is the existing isometric model
    (``rig.Load.isometric()``: the load slider deleted, x = 0 exactly), to round-off;
(c) a sine length, with and without stimuli, against an independent numerical
    solution of the paper's Eq. (1) with x imposed (:func:`eq1_force`).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rig
from rig.engines.lever import LengthProgramResult, run_length_program
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.lever import LEVER_RANGE_M, LEVER_X0_M, NODE_X0_M, build_lever

PLANTARIS = rig.preset("plantaris")
TABLE1 = rig.preset("table1")
AMPLITUDE_M = 1e-3          # 1 mm: a work loop's amplitude on a small muscle


def eq1_force(muscle, x_of_t, t_eval, stimulus_times_s=()):
    """Force ki*x2 under an imposed length x(t), from the paper's Eq. (1), by solve_ivp.

    Eq. (1): kp*x1 + B*x1' + C*exp(-beta*t) = ki*x2, with x = x1 + x2
    (/work/shared/paper/EQUATIONS.md, "x = x1 + x2: of the whole muscle"). The
    lever gives x(t), so Eq. (2) (the load's balance) is replaced by the program
    and x2 = x - x1:

        B*x1' = ki*(x(t) - x1) - kp*x1 - C*a(t),  a(t) = sum_i exp(-beta*(t - t_i)), t >= t_i,

    with x1(0) = 0 (at rest), and the force at the lever is Eq. (20), F = ki*x2 =
    ki*(x(t) - x1). a(t) jumps at each stimulus, so the solution is integrated
    piece by piece between stimuli (DOP853, rtol 1e-11), each piece starting from
    the last; the massless node is the paper's, not the engine's (m1 = (ki+kp)*dt**2).
    """
    ki, kp, B, C, beta = muscle.ki, muscle.kp, muscle.B, muscle.C, muscle.beta
    ts = np.sort(np.asarray(stimulus_times_s, dtype=float))

    def active(t):
        past = ts[ts <= t]
        return float(np.sum(np.exp(-beta * (t - past))))

    def rhs(t, y):
        return [(ki * (x_of_t(t) - y[0]) - kp * y[0] - C * active(t)) / B]

    edges = np.unique(np.concatenate([[t_eval[0]], ts[(ts > t_eval[0]) & (ts < t_eval[-1])],
                                      [t_eval[-1]]]))
    x1 = np.empty_like(t_eval)
    y0 = [0.0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        last = hi == edges[-1]
        sel = (t_eval >= lo) & ((t_eval <= hi) if last else (t_eval < hi))
        # the step times of this piece; the piece's own end, to start the next one
        pts = t_eval[sel] if last else np.append(t_eval[sel], hi)
        sol = solve_ivp(rhs, (lo, hi), y0, t_eval=pts, method="DOP853", rtol=1e-11, atol=1e-16,
                        first_step=min(1e-5, hi - lo))
        x1[sel] = sol.y[0, :sel.sum()]
        y0 = [sol.y[0, -1]]
    return ki * (np.array([x_of_t(t) for t in t_eval]) - x1)


def sine(f_hz, amplitude_m=AMPLITUDE_M):
    """x(t) = A*sin(2*pi*f*t), lengthening first."""
    return lambda t: amplitude_m * np.sin(2.0 * np.pi * f_hz * t)


def rel_error(res: LengthProgramResult, reference_N: np.ndarray) -> float:
    return float(np.max(np.abs(res.force_N - reference_N)) / np.max(np.abs(reference_N)))


# --------------------------------------------------------------------------- the model

def test_the_lever_model_is_the_muscle_with_a_mocap_lever():
    lever = build_lever(PLANTARIS)
    m = lever.model
    assert (m.nq, m.nv, m.nu, m.na, m.nmocap) == (1, 1, 1, 1, 1)   # x1 only; the lever is data
    tid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "ki_series")
    assert m.tendon_num[tid] == 2 and m.wrap_type[m.tendon_adr[tid]] == mujoco.mjtWrap.mjWRAP_SITE
    assert m.tendon_stiffness[tid] == PLANTARIS.ki and m.tendon_damping[tid] == 0.0
    # the rest length is the sites' distance at x = x1 = 0: 0.10 m - 0.05 m
    assert lever.rest_length_m == pytest.approx(LEVER_X0_M - NODE_X0_M, abs=1e-16)  # round-off
    node = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "contractile_node")
    # the rig's rule m1 = (ki + kp)*dt**2, to the last bit of 1e-6-scale float arithmetic
    assert m.body_mass[node] == pytest.approx((PLANTARIS.ki + PLANTARIS.kp) * DEFAULT_DT ** 2,
                                              rel=1e-15)
    for obj, count in ((mujoco.mjtObj.mjOBJ_BODY, m.nbody), (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
                       (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom), (mujoco.mjtObj.mjOBJ_TENDON, m.ntendon),
                       (mujoco.mjtObj.mjOBJ_SENSOR, m.nsensor), (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
                       (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu)):
        names = [mujoco.mj_id2name(m, obj, i) for i in range(1 if obj == mujoco.mjtObj.mjOBJ_BODY
                                                             else 0, count)]
        assert all(names), f"an unnamed {obj}"


def test_the_lever_refuses_an_integrator_with_explicit_damping():
    with pytest.raises(ParameterError, match="integrator = 'euler'.*allowed: implicitfast"):
        build_lever(PLANTARIS, integrator="euler")


# --------------------------------------------------------------------------- (a) tracking

def test_the_length_followed_is_the_command_to_round_off():
    rng = np.random.default_rng(22)
    n = 20_000                                       # 0.4 s
    t = np.arange(n) * DEFAULT_DT
    # a sine, a ramp and random steps at once, with a Poisson train on top
    x = (0.5 * AMPLITUDE_M * np.sin(2 * np.pi * 28 * t) + 0.3 * AMPLITUDE_M * t / t[-1]
         + 0.2 * AMPLITUDE_M * np.repeat(rng.uniform(-1, 1, n // 500), 500))
    train = rig.poisson_train(30.0, n * DEFAULT_DT, seed=4)
    res = run_length_program(PLANTARIS, x, train.times_s)
    amp = np.max(np.abs(x))
    # measured 8.4e-15: only the rounding of 0.10 m + x and back (ulp(0.1 m) = 1.4e-17 m)
    assert res.max_tracking_error_m <= 1e-12 * amp          # round-off of the lever's position
    # the spring itself sees it too: x1 + x2 from the joint and the tendon's length
    # (measured 1.3e-14 of the amplitude: the rounding of 0.05 m + x1 adds one more ulp)
    assert np.max(np.abs(res.x1_m + res.x2_m - x)) <= 1e-12 * amp   # round-off, as above
    assert res.stimulus_counts.sum() == train.times_s.size
    assert np.all(res.force_N == PLANTARIS.ki * res.x2_m)


@pytest.mark.parametrize("f_hz", [1.0, 28.0, 100.0, 1000.0])
def test_a_sine_is_tracked_to_round_off_up_to_and_past_100_hz(f_hz):
    res = run_length_program(PLANTARIS, sine(f_hz), duration_s=max(0.05, 3.0 / f_hz))
    # the issue asks 0.1 % of the amplitude up to 100 Hz; a mocap lever has no servo
    # and no bandwidth: measured 6.9e-15 of the amplitude at every frequency
    assert res.max_tracking_error_m <= 1e-12 * AMPLITUDE_M       # round-off of 0.10 m + x


# --------------------------------------------------------------------------- (b) isometric

@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_a_held_length_is_the_isometric_model_to_round_off(muscle):
    train = rig.poisson_train(20.0, 0.5, seed=7)
    times = np.sort(np.append(train.times_s, [0.0, 0.2, 0.2]))     # a stimulus at 0, a doublet
    stim = rig.model.stimulus.StimulusTrain(times, 0.5)
    rec = rig.simulate(rig.Condition(muscle, rig.Load.isometric(), stim), engine="mujoco")
    res = run_length_program(muscle, np.zeros(stim.n_steps(DEFAULT_DT)), times)
    peak = np.max(np.abs(rec.f_N))
    # the two differ only in how x2 is formed: 0.10 - (0.05 + x1) - 0.05 against -x1,
    # ulp(0.05 m) = 7e-18 m on x2 ~ 1e-3 m: 1e-14 at most per step, on a stable map
    # (measured 1.6e-15 plantaris, 0.9e-15 table1)
    assert np.max(np.abs(res.force_N - rec.f_N)) <= 1e-12 * peak    # round-off
    assert np.max(np.abs(res.x1_m - rec.x1_m)) <= 1e-12 * np.max(np.abs(rec.x1_m))  # round-off
    assert np.array_equal(res.active_N, rec.active_N)                # the same actuator, bit for bit
    assert np.array_equal(res.stimulus_counts, rec.stimulus_counts)
    assert np.all(res.x_m == 0.0)


# --------------------------------------------------------------------------- (c) Eq. (1)

def step_tolerance(muscle, dt):
    """alpha_iso*dt/2 of the peak (Eq. 11: alpha_iso = (kp + ki)/B): the half-step lag of a
    first-order step on the contractile node's rate.

    implicitfast on node 1 is, up to its mass term m1*x1'' = O(dt**2), a forward
    step of B*x1' = ki*(x - x1) - kp*x1 - C*a: z = e^(s*dt) gives
    (z - 1)/dt = s + s**2*dt/2, so x1 carries a relative error
    s**2*dt/2/(s + alpha_iso), and F = ki*(x - x1) one of (ki/B)*(dt/2)*w**2/
    (|jw + alpha_iso|*|jw + kp/B|) <= (ki/B)*dt/2 <= alpha_iso*dt/2.
    Against it: a one-step shift of the length gives ki*A*w*dt, 1.3e-3 of the
    peak at 5 Hz, 3.7e-3 at 28 Hz, 1.2e-2 at 100 Hz (plantaris); of the stimuli,
    1.0e-3 or more in the train case below (measured with shifted inputs).
    """
    return (muscle.kp + muscle.ki) / muscle.B * dt / 2.0


@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
@pytest.mark.parametrize("f_hz", [5.0, 28.0, 100.0])
def test_a_sine_length_gives_the_force_of_eq1(muscle, f_hz):
    duration = max(0.2, 3.0 / f_hz)
    res = run_length_program(muscle, sine(f_hz), duration_s=duration)
    err = rel_error(res, eq1_force(muscle, sine(f_hz), res.time_s))
    # measured 1.7-6.2e-4 of the peak (the loads' twitch errors are 0.02-0.23 %,
    # docs/data/verify.json); alpha_iso*dt/2 = 7.56e-4 (plantaris), 7.55e-4 (table1)
    assert err <= step_tolerance(muscle, DEFAULT_DT)        # half-step lag, see step_tolerance


def test_the_sine_force_error_is_first_order_in_dt():
    f_hz, duration = 28.0, 3.0 / 28.0
    errs = []
    for dt in (DEFAULT_DT, DEFAULT_DT / 2):
        res = run_length_program(PLANTARIS, sine(f_hz), dt=dt, duration_s=duration)
        errs.append(rel_error(res, eq1_force(PLANTARIS, sine(f_hz), res.time_s)))
    # a first-order integrator (implicitfast) with a node mass ~ dt**2: the error halves
    # with dt (measured ratio 2.00); the reference's own error (rtol 1e-11) is far below
    assert 1.9 <= errs[0] / errs[1] <= 2.1                   # first order


@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_a_sine_length_with_a_train_gives_the_force_of_eq1(muscle):
    f_hz, duration = 28.0, 3.0 / 28.0
    x = sine(f_hz, 0.2 * AMPLITUDE_M)               # small: the twitches dominate the force
    times = np.array([0.01, 0.012, 0.05, 0.0501])
    res = run_length_program(muscle, x, times, duration_s=duration)
    err = rel_error(res, eq1_force(muscle, x, res.time_s, res.stimulus_times_s))
    # measured 2.7e-4 (plantaris), 2.9e-4 (table1) of the peak; the stimuli one step late
    # or early give 1.0-1.2e-3
    assert err <= step_tolerance(muscle, DEFAULT_DT)        # half-step lag, see step_tolerance


# --------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("kwargs, match", [
    ({"x_m": np.full(100, 2 * LEVER_RANGE_M)}, r"x_m = 0\.04 m at t = 0 s is out of range"),
    ({"x_m": np.array([0.0, np.nan])}, r"x_m = nan m at t = 2e-05 s is out of range"),
    ({"x_m": np.zeros((2, 3))}, r"x_m has shape \(2, 3\)"),
    ({"x_m": np.zeros(10), "duration_s": 1.0}, r"x_m has 10 values but duration_s = 1 s"),
    ({"x_m": sine(10.0)}, r"x_m is a callable of t but duration_s is None"),
    ({"x_m": sine(10.0), "duration_s": -1.0}, r"duration_s = -1\.0 is out of range"),
    ({"x_m": np.zeros(10), "stimulus_times_s": [1.0]}, r"stimulus times must lie in"),
    ({"x_m": np.zeros(10), "dt": 0.01}, r"dt = 0\.01 s is out of range"),
])
def test_bad_programs_are_refused_before_work(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        run_length_program(PLANTARIS, **kwargs)


def test_a_constant_callable_is_held():
    res = run_length_program(PLANTARIS, lambda t: 1e-4, duration_s=0.001)
    assert res.x_command_m.shape == (50,) and np.all(res.x_command_m == 1e-4)


def test_the_final_state_is_where_the_last_step_left_the_muscle():
    full = run_length_program(PLANTARIS, sine(28.0), [0.01, 0.02], duration_s=0.03)
    part = run_length_program(PLANTARIS, sine(28.0), [0.01], duration_s=0.02)
    s = part.final_state                  # t = 0.02 s: the stimulus at 0.02 s is not in it
    assert s.x1_m == full.x1_m[1000] and s.activation * PLANTARIS.C == pytest.approx(
        full.active_N[1000] - PLANTARIS.C, rel=1e-13)            # round-off of a*C
    assert s.x_m == part.x_command_m[-1]

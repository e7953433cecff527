"""The lever's bandwidth (rig.protocols.lever_servo, ``lever_bandwidth_hz``).

Golden values from the servo's algebra, derived here: L(s) = w0^2/(s + w0)^2
with w0 = 2 pi f_c / sqrt(sqrt 2 - 1); its ramp response t - 2/w0 + (t + 2/w0)
e^(-w0 t) (so a command rising linearly over the first step to 1 answers
(r(t) - r(t - dt))/dt); |L(i w)| = w0^2/(w^2 + w0^2), arg L = -2 atan(w/w0);
and the muscle's closed form F = Hx(s) L(s) X_cmd(s) (issue 22), Hx from
rig.theory.lever.Hx, and rig.theory.lever.force_imposed on the filtered length.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rig
from rig.engines.lever import run_length_program
from rig.errors import ParameterError
from rig.io.ddf import write_ddf
from rig.io.ddf_format import SineWave, Stop, Train
from rig.protocols.ddf_program import program_events, sine_command, stimulus_channel
from rig.protocols.forcevelocity import isovelocity
from rig.protocols.lever_run import run_lever
from rig.protocols.lever_servo import (bandwidth_for_lag, check_bandwidth, follow_command,
                                       servo_lag_s, servo_omega, servo_response)
from rig.protocols.replay import replay
from rig.protocols.workloop import workloop
from rig.theory.closed_form import alpha_isometric
from rig.theory.lever import Hx, force_imposed

PLANTARIS = rig.preset("plantaris")
DT = 2e-5
#: The engine's length is the lever site's position 0.10 m + x less 0.10 m: x within
#: 2 ulp of 0.10 m (1.4e-17 m each) of what was commanded to the mocap body.
ULP = 3e-17


def step_bound(muscle, dt=DT):
    """alpha_iso*dt/2 (Eq. 11): the lever's stated force error of the peak (docs/lever.md)."""
    return alpha_isometric(muscle) * dt / 2.0


def _sine_fit(t, y, f):
    """(amplitude, phase in rad) of y's component at f, least squares on whole cycles."""
    w = 2.0 * math.pi * f
    M = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(M, y, rcond=None)[0]
    return math.hypot(a, b), math.atan2(b, a)


def _steady(f, cycles=6, settle_s=0.05):
    """Steps covering settle_s then a whole number of cycles of f (the fit's window)."""
    n_settle = int(round(settle_s / DT))
    n_fit = int(round(cycles / f / DT))
    t = np.arange(n_settle + n_fit) * DT
    return t, slice(n_settle, n_settle + n_fit)


# ----------------------------------------------------------------------------- the servo itself

def test_the_bandwidth_is_minus_3_db():
    f_c = 200.0
    assert abs(servo_response(2j * math.pi * f_c, f_c)) == pytest.approx(1 / math.sqrt(2),
                                                                          rel=1e-14)  # algebra
    assert servo_omega(f_c) == pytest.approx(2 * math.pi * f_c / 0.643594252905582,
                                             rel=1e-12)      # sqrt(sqrt 2 - 1) = 0.64359...


@pytest.mark.parametrize("f_c", [200.0, 500.0, 2000.0])
def test_the_step_response_is_the_analytic_one(f_c):
    w0 = servo_omega(f_c)
    n = 4000
    x = np.ones(n)
    x[0] = 0.0                                  # the command rises over the first step to 1
    t = np.arange(n) * DT

    def ramp(s):
        return np.where(s > 0, s - 2 / w0 + (s + 2 / w0) * np.exp(-w0 * np.clip(s, 0, None)), 0)
    exact = (ramp(t) - ramp(t - DT)) / DT
    y = follow_command(x, DT, f_c)
    # the first-order hold is the exact solution for this command: round-off only
    assert np.max(np.abs(y - exact)) < 1e-11
    assert np.all(y <= 1.0 + 1e-12)             # critically damped: no overshoot


@pytest.mark.parametrize("f", [10.0, 50.0, 100.0])
def test_a_sines_amplitude_and_phase_are_L_of_i_omega(f):
    f_c = 200.0
    t, keep = _steady(f)
    y = follow_command(np.sin(2 * math.pi * f * t), DT, f_c)
    amp, ph = _sine_fit(t[keep], y[keep], f)
    L = servo_response(2j * math.pi * f, f_c)
    # the command is linear between steps: its fundamental's gain is sinc^2(w dt/2) =
    # 1 - (w dt)^2/12, 1.3e-5 at 100 Hz; the hold is symmetric, so no phase error
    assert amp == pytest.approx(abs(L), rel=2e-5)
    assert ph == pytest.approx(np.angle(L), abs=1e-8)
    assert servo_lag_s(f, f_c) == pytest.approx(-np.angle(L) / (2 * math.pi * f), rel=1e-12)


def test_the_lag_seen_in_workloopRs_file_gives_its_bandwidth():
    f_c = bandwidth_for_lag(1.7e-3, 28.0)
    assert 100.0 < f_c < 140.0                  # 2 atan(w/w0)/w = 1.7 ms: f_c near 120 Hz
    t, keep = _steady(28.0, cycles=4)
    y = follow_command(np.sin(2 * math.pi * 28.0 * t), DT, f_c)
    _, ph = _sine_fit(t[keep], y[keep], 28.0)
    assert -ph / (2 * math.pi * 28.0) == pytest.approx(1.7e-3, rel=1e-6)  # fit of a pure sine


def test_none_is_the_command_itself_and_the_lever_starts_at_rest_at_x0():
    x = np.linspace(1e-3, 2e-3, 50)
    assert np.array_equal(follow_command(x, DT, None), x)
    y = follow_command(x, DT, 500.0)
    assert y[0] == x[0] and np.all(y[1:] < x[1:])    # behind a rising command


@pytest.mark.parametrize("bad", [0.0, -5.0, math.nan, math.inf, 5000.1, "fast"])
def test_a_bandwidth_out_of_range_is_refused_naming_it(bad):
    with pytest.raises(ParameterError) as err:
        check_bandwidth(bad, DT)
    assert err.value.arguments == ("lever_bandwidth_hz",)
    assert "Hz" in str(err.value) and "5000" in str(err.value)


def test_the_top_bandwidth_is_allowed():
    assert check_bandwidth(1 / (10 * DT), DT) == pytest.approx(5000.0)


# ----------------------------------------------------------------------------- the muscle on it

def test_none_is_todays_run_bit_for_bit():
    t = np.arange(3000) * DT
    x = 1e-3 * np.sin(2 * math.pi * 28 * t)
    stim = [0.01, 0.012]
    a = run_length_program(PLANTARIS, x, stim, DT)
    b = run_lever(PLANTARIS, x, stim, dt=DT, lever_bandwidth_hz=None)
    for k in ("x_m", "x_command_m", "force_N", "x1_m", "active_N"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k


def test_the_muscle_sees_the_filtered_length_and_is_the_closed_form_there():
    f_c = 200.0
    t = np.arange(int(0.1 / DT)) * DT
    x = 1e-3 * np.sin(2 * math.pi * 28 * t)
    stim = [0.02, 0.0233, 0.0266, 0.0566]
    res = run_lever(PLANTARIS, x, stim, dt=DT, lever_bandwidth_hz=f_c)
    assert np.array_equal(res.x_command_m, x)
    assert np.allclose(res.x_m, follow_command(x, DT, f_c), rtol=0, atol=ULP)
    exact = force_imposed(PLANTARIS, t, res.x_m, stim)
    err = np.max(np.abs(res.force_N - exact)) / np.max(np.abs(exact))
    assert err <= step_bound(PLANTARIS)                  # the lever's stated step bound
    ideal = force_imposed(PLANTARIS, t, x, stim)
    # and the servo matters: far more than the step's error
    assert np.max(np.abs(ideal - exact)) / np.max(np.abs(exact)) > 20 * step_bound(PLANTARIS)


@pytest.mark.parametrize("f", [28.0, 100.0])
def test_the_passive_force_is_Hx_times_L_times_the_command(f):
    f_c, A = 200.0, 1e-3
    t, keep = _steady(f, cycles=4, settle_s=0.3)         # > 5/alpha_iso: the muscle settles too
    res = run_lever(PLANTARIS, A * np.sin(2 * math.pi * f * t), (), dt=DT, lever_bandwidth_hz=f_c)
    amp, ph = _sine_fit(t[keep], res.force_N[keep], f)
    s = 2j * math.pi * f
    G = Hx(PLANTARIS, s) * servo_response(s, f_c) * A
    # the step's first-order error (alpha_iso dt/2 of the peak) bounds gain and phase
    assert amp == pytest.approx(abs(G), rel=step_bound(PLANTARIS))
    assert ph == pytest.approx(np.angle(G), abs=step_bound(PLANTARIS))


def test_a_workloop_on_a_slow_lever_keeps_its_reference_and_says_so():
    kw = dict(cycle_frequency_hz=28.0, amplitude_m=1e-3, cycles=2, phase_pct=10.0,
              stim_rate_hz=300.0, pulses=3)
    ideal = workloop(PLANTARIS, **kw)
    slow = workloop(PLANTARIS, lever_bandwidth_hz=200.0, **kw)
    assert "lever_bandwidth_hz" not in ideal.to_dict()
    assert "lever_bandwidth_hz" not in ideal.recording.meta["lever"]
    assert slow.to_dict()["lever_bandwidth_hz"] == 200.0
    assert slow.recording.meta["lever"]["lever_bandwidth_hz"] == 200.0
    assert np.allclose(slow.recording.x_m, follow_command(ideal.x_m, DT, 200.0), rtol=0,
                       atol=ULP)
    # the work integrated the same way on the closed form: the step's error only
    assert slow.max_rel_difference <= 4 * step_bound(PLANTARIS)   # a work is a cycle's sum of F
    assert "force_imposed" in slow.to_dict()["reference"]["what"]
    assert abs(slow.work_J[0] - ideal.work_J[0]) > 10 * abs(ideal.work_J[0]) * step_bound(PLANTARIS)


def test_a_bad_bandwidth_is_refused_before_work():
    for call in (lambda: workloop(PLANTARIS, cycle_frequency_hz=28.0, amplitude_m=1e-3, cycles=1,
                                  lever_bandwidth_hz=-1.0),
                 lambda: isovelocity(PLANTARIS, velocities_m_per_s=[-0.01], rate_hz=100.0,
                                     train_duration_s=0.2, lever_bandwidth_hz=6000.0)):
        with pytest.raises(ParameterError) as err:
            call()
        assert err.value.arguments == ("lever_bandwidth_hz",)


def test_isovelocity_on_a_slow_lever_keeps_its_closed_form():
    res = isovelocity(PLANTARIS, velocities_m_per_s=[-0.02, 0.0, 0.02], rate_hz=100.0,
                      train_duration_s=0.2, lever_bandwidth_hz=100.0)
    d = res.to_dict()
    assert d["lever_bandwidth_hz"] == 100.0
    assert d["reference"]["max_rel_difference"] <= step_bound(PLANTARIS)   # the step bound
    assert res.recordings[0].meta["lever"]["lever_bandwidth_hz"] == 100.0
    ideal = isovelocity(PLANTARIS, velocities_m_per_s=[-0.02, 0.0, 0.02], rate_hz=100.0,
                        train_duration_s=0.2)
    # the held ramp (v = 0) does not see the servo; the moving ones do
    assert res.force_N[1] == pytest.approx(ideal.force_N[1], rel=1e-12)   # round-off
    # (the 2 ms lag at 20 mm/s moves the force 0.19 %, over twice the step's error)
    assert abs(res.force_N[0] - ideal.force_N[0]) > 2 * step_bound(PLANTARIS) * res.force_N[0]


def test_a_replay_on_a_slow_lever_writes_the_seen_length_on_AI0_and_the_command_on_AO0(tmp_path):
    fs = 10_000.0
    protocol = (Train(0.0, 0.012, 300.0, 2e-4, 3, 28.0), SineWave(0.010, 28.0, 1e-3, 2.0),
                Train(0.0, 0.0, 0.0, 0.0, 0, 0.0), Stop(0.1))
    ev = program_events(protocol, fs)
    n = ev.stop_sample
    cmd = sine_command(ev, n, fs)
    src = write_ddf(tmp_path / "lab.ddf", sample_frequency_hz=fs, length_m=cmd,
                    force_N=np.full(n, 0.3), stimulus=stimulus_channel(ev, n),
                    commanded_length_m=cmd, protocol=protocol)
    res = replay(src, PLANTARIS, lever_bandwidth_hz=120.0)
    assert res.to_dict()["lever_bandwidth_hz"] == 120.0
    m = res.program.steps_per_sample
    assert np.allclose(res.length_m, follow_command(res.program.x_m, res.dt, 120.0)[::m],
                       rtol=0, atol=ULP)
    from rig.io.ddf import read_ddf
    out = read_ddf(res.to_ddf(tmp_path / "replay.ddf"))
    lag = np.max(np.abs(out.length_m - res.commanded_length_m))
    assert lag > 0.1e-3                          # the seen length trails the command


def test_the_variants_run_on_the_seen_length():
    from rig.model.nonlinearity import Nonlinearity
    nl = Nonlinearity(ki3=1e9)                      # a stiffening series spring (N/m^3)
    t = np.arange(3000) * DT
    x = 1e-3 * np.sin(2 * math.pi * 28 * t)
    res = run_lever(PLANTARIS, x, [0.01], dt=DT, nonlinearity=nl, lever_bandwidth_hz=200.0)
    seen = run_lever(PLANTARIS, follow_command(x, DT, 200.0), [0.01], dt=DT, nonlinearity=nl)
    assert np.array_equal(res.force_N, seen.force_N)     # the same run: bit for bit
    assert np.array_equal(res.x_command_m, x)


@pytest.mark.slow
def test_the_impedance_is_still_Hx_on_the_seen_length():
    from rig.protocols.impedance import impedance
    ideal = impedance(PLANTARIS, rms_m=5e-5, duration_s=2.0)
    slow = impedance(PLANTARIS, rms_m=5e-5, duration_s=2.0, lever_bandwidth_hz=200.0)
    assert slow.to_dict()["lever_bandwidth_hz"] == 200.0
    # H = F/X on the length the muscle saw: the step's own map, whatever the servo did to X
    # (periodic steady state; the servo's transient is gone within the settling period)
    assert np.allclose(slow.H, ideal.H, rtol=1e-9, atol=0)
    seen = slow.recording.x_m[slow.settling_periods * int(round(1.0 / DT)):]
    cmd = slow.run.x_command_m[slow.settling_periods * int(round(1.0 / DT)):]
    assert np.std(seen) < np.std(cmd)                    # the servo did cut the perturbation

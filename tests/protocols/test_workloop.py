"""The work loop (rig.protocols.workloop) against the linear muscle's closed form.

Golden values, each computed here from the paper's algebra:

* passive, steady state: W = -pi A^2 Im Hx(i w) with Hx = ki (B s + kp)/(B s + kp + ki)
  (Eq. 1 with x imposed), i.e. -pi A^2 ki^2 B w / ((kp + ki)^2 + B^2 w^2), written
  out below (not rig.theory.lever's);
* stimulated, every cycle from rest: the exact force of rig.theory.lever.force_sine for
  this sine and the commanded pulses, integrated on the run's samples as the work is;
* stimulated, steady state: rig.theory.lever.cycle_work (the fundamental of Hu times
  the train's phasor), after 60 cycles (the transient e^(-beta t) is 1e-12 by then).

Tolerance, derived from the lever's force error (docs/lever.md): the force is
within alpha_iso dt/2 of the peak force (the half-step lag of the node's
first-order step), and rounding each pulse to its nearest step moves it by at
most dt/2, a force error of at most max|dF/dt| dt/2. The work of a cycle is
-integral F dx with x travelling 4A per cycle, so |dW| <= 4A (alpha_iso dt/2
max|F| + max|dF/dt| dt/2). The trapezoid rule's own error on the closed form,
~(w dt)^2 = 1e-5 of the integrand at 28 Hz, is well below it.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

import rig
from rig.errors import ParameterError
from rig.io.recording import Recording
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import Nonlinearity
from rig.protocols import workloop
from rig.theory.lever import cycle_work, force_sine, trace_cycle_works

# the module, not the function rig.protocols.workloop that shadows its name in the package
wl_module = importlib.import_module("rig.protocols.workloop")
PLANTARIS = rig.preset("plantaris")
TABLE1 = rig.preset("table1")
A_M = 1e-3            # 1 mm
F_HZ = 28.0           # the cycle frequency


def work_tolerance(muscle, amplitude_m, force_N, dt=DEFAULT_DT):
    """4A (alpha dt/2 max|F| + max|dF/dt| dt/2), J (see the module docstring)."""
    alpha = (muscle.ki + muscle.kp) / muscle.B
    slope = np.max(np.abs(np.diff(force_N))) / dt
    return 4 * amplitude_m * (alpha * dt / 2 * np.max(np.abs(force_N)) + slope * dt / 2)


def passive_work(muscle, amplitude_m, frequency_hz):
    """-pi A^2 Im Hx(i w), J, from Hx = ki (B s + kp)/(B s + kp + ki)."""
    ki, kp, B = muscle.ki, muscle.kp, muscle.B
    w = 2 * math.pi * frequency_hz
    return -math.pi * amplitude_m**2 * ki**2 * B * w / ((kp + ki) ** 2 + (B * w) ** 2)


@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_passive_steady_state_work_is_minus_pi_A2_Im_Hx(muscle):
    res = workloop(muscle, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=8)
    alpha = (muscle.ki + muscle.kp) / muscle.B
    # cycles 6..8 start at 5/28 s: the start transient's force e^(-alpha t) ki^2 A/B w/(alpha^2+w^2)
    # is below 1e-5 of the peak there (alpha = 75 and 76 1/s); added to the bound as 4A times it
    w = 2 * math.pi * F_HZ
    transient = (muscle.ki**2 * A_M / muscle.B * w / (alpha**2 + w**2)
                 * math.exp(-alpha * 5 / F_HZ))
    tol = work_tolerance(muscle, A_M, res.force_N) + 4 * A_M * transient
    expected = passive_work(muscle, A_M, F_HZ)
    assert expected < 0                      # a passive visco-elastic muscle absorbs work
    for w_J in res.work_J[5:]:
        assert abs(w_J - expected) <= tol, (w_J, expected, tol)
    assert res.stimulus_times_s.size == 0 and res.to_dict()["phase_pct"] is None


@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
@pytest.mark.parametrize("phase_pct", [10.0, 60.0])
def test_stimulated_work_per_cycle_against_the_exact_force(muscle, phase_pct):
    res = workloop(muscle, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=6,
                   phase_pct=phase_pct, stim_rate_hz=300.0, pulses=4)
    t = res.time_s
    exact = force_sine(muscle, A_M, F_HZ, t, 0.0, stimulus_times_s=res.stimulus_times_s)
    x = np.where(t >= 0, A_M * np.sin(2 * math.pi * F_HZ * t), 0.0)
    expected = trace_cycle_works(t, x, exact, F_HZ, 0.0)
    tol = work_tolerance(muscle, A_M, exact)
    assert res.work_J.size == 6
    np.testing.assert_array_less(np.abs(res.work_J - expected), tol)
    # the result's own reference is the same closed form
    np.testing.assert_allclose(res.reference_work_J, expected, rtol=1e-12, atol=0)  # round-off
    assert res.max_rel_difference <= tol / np.max(np.abs(expected))


@pytest.mark.slow           # 0.2 s each, 0.9 s the four: kept out of the fast tier's budget
@pytest.mark.parametrize("muscle", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
@pytest.mark.parametrize("f_hz, offset_s, cycles, sign", [
    (28.0, 0.016, 60, -1),     # stimulated while lengthening: the muscle absorbs work
    (10.0, 0.015, 30, +1),     # stimulated before shortening: the muscle works on the lever
])
def test_stimulated_steady_state_work_is_the_closed_form(muscle, f_hz, offset_s, cycles, sign):
    # >= 2.1 s of cycles: the train's transient e^(-beta t) is below 1e-12 by the last one
    res = workloop(muscle, cycle_frequency_hz=f_hz, amplitude_m=A_M, cycles=cycles,
                   stim_offset_s=offset_s, stim_rate_hz=250.0, pulses=3)
    expected = cycle_work(muscle, A_M, f_hz, res.offsets_s)
    tol = work_tolerance(muscle, A_M, res.force_N[res.time_s > (cycles - 1) / f_hz])
    assert np.sign(expected) == sign and abs(expected) > 10 * tol    # a check that can fail
    assert abs(res.work_J[-1] - expected) <= tol, (res.work_J[-1], expected, tol)
    assert res.net_power_W[-1] == pytest.approx(res.work_J[-1] * f_hz, rel=1e-15)  # definition


def test_work_error_is_the_step_error_first_order():
    # pulses on the step grid at both steps (25 Hz: 0.04 s; 4 ms offsets), so the only
    # difference from the closed form is the step's: it halves with dt (first order)
    kw = dict(cycle_frequency_hz=25.0, amplitude_m=A_M, cycles=4, stim_offset_s=0.004,
              stim_rate_hz=250.0, pulses=3)
    errs = []
    for dt in (2e-5, 1e-5):
        res = workloop(PLANTARIS, dt=dt, **kw)
        errs.append(np.max(np.abs(res.work_J - res.reference_work_J)))
    assert 1.8 < errs[0] / errs[1] < 2.2, errs     # 2 for a first-order error; 10 % for O(dt^2)


def test_json_cycles_units_and_recording():
    res = workloop(PLANTARIS, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=3,
                   stim_offset_s=0.002, stim_rate_hz=300.0, pulses=2)
    d = res.to_dict()
    assert [c["cycle"] for c in d["cycles"]] == [1, 2, 3]
    assert d["amplitude_mm"] == pytest.approx(1.0, rel=1e-15)     # 1e-3 m in mm, round-off
    assert d["cycles"][1]["start_s"] == pytest.approx(1 / F_HZ, rel=1e-15)
    assert d["cycles"][1]["end_s"] == pytest.approx(2 / F_HZ, rel=1e-15)
    for c, w_J in zip(d["cycles"], res.work_J):
        assert c["work_J"] == w_J and c["net_power_W"] == pytest.approx(w_J * F_HZ, rel=1e-15)
    assert d["peak_force_mN"] == pytest.approx(1e3 * res.force_N.max(), rel=1e-15)
    assert [c["cycle"] for c in d["reference"]["cycles"]] == [1, 2, 3]
    assert d["reference"]["max_rel_difference"] == res.max_rel_difference
    rec = res.recording
    assert isinstance(rec, Recording)
    np.testing.assert_array_equal(rec.x_m, res.x_m)
    np.testing.assert_array_equal(rec.f_N, res.force_N)
    assert rec.stimulus_counts.sum() == 6
    assert rec.meta["lever"]["program"]["cycle_frequency_hz"] == F_HZ


@pytest.mark.parametrize("ext", ["npz", "csv"])
def test_recording_round_trips_with_its_program(tmp_path, ext):
    res = workloop(PLANTARIS, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=1,
                   phase_pct=10.0, stim_rate_hz=300.0, pulses=2)
    back = Recording.load(res.recording.save(tmp_path / f"wl.{ext}"))
    np.testing.assert_array_equal(back.x_m, res.x_m)        # %.17g and npz: exact
    np.testing.assert_array_equal(back.f_N, res.force_N)
    assert back.meta["lever"]["program"]["pulses"] == 2


def test_lengthening_first_and_cycles_from_t0():
    res = workloop(PLANTARIS, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=2, t0_s=0.01)
    k = np.searchsorted(res.time_s, 0.01 + 0.25 / F_HZ)
    assert res.x_m[k] == pytest.approx(A_M, rel=1e-3)    # a quarter cycle in: x at +A (one step off)
    assert np.all(res.x_m[res.time_s < 0.01] == 0.0)
    np.testing.assert_allclose(res.cycle_bounds_s()[0], [0.01, 0.01 + 1 / F_HZ], rtol=1e-15)


def test_plot_draws_loops_and_power():
    res = workloop(PLANTARIS, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=2,
                   phase_pct=20.0, stim_rate_hz=300.0, pulses=3)
    loops, power = res.plot()
    assert len(loops.get_lines()) == 4           # per cycle: the loop and its stimulated part
    np.testing.assert_array_equal(power.get_lines()[0].get_ydata(), res.power_W)
    assert loops.get_xlabel().startswith("length change x (mm")


@pytest.mark.parametrize("kw, match", [
    (dict(amplitude_m=0.03), "amplitude_m = 0.03 m is out of range"),
    (dict(amplitude_m=0.0), "amplitude_m = 0 m"),
    (dict(cycles=0), "cycles = 0"),
    (dict(cycle_frequency_hz=-1.0), "cycle_frequency_hz = -1 Hz"),
    (dict(stim_offset_s=0.05, stim_rate_hz=300.0, pulses=1), "beyond the cycle"),
    (dict(phase_pct=10.0, stim_rate_hz=0.0, pulses=1), "stim_rate_hz = 0 Hz"),
    (dict(phase_pct=10.0, stim_rate_hz=1e5, pulses=1), "step rate"),
    (dict(phase_pct=10.0), "with pulses = 0"),
    (dict(pulses=2), "needs stim_rate_hz"),
    (dict(nonlinearity=Nonlinearity(friction=0.01)), "friction"),
    (dict(nonlinearity="kp3"), "is not a Nonlinearity"),
])
def test_refused_before_work(monkeypatch, kw, match):
    def no_run(*a, **k):
        raise AssertionError("the lever ran")
    monkeypatch.setattr(wl_module, "run_lever", no_run)
    args = dict(cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=2) | kw
    with pytest.raises(ParameterError, match=match):
        workloop(PLANTARIS, **args)


def test_a_polynomial_spring_past_its_sign_is_refused_naming_the_amplitude(monkeypatch):
    # kp + kp3 z^2 < 0 beyond |x1| = sqrt(kp/|kp3|) = 0.2 mm; a 1 mm loop takes x1 past it
    kp3 = -PLANTARIS.kp / 0.2e-3**2
    monkeypatch.setattr(wl_module, "run_lever",
                        lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    with pytest.raises(ParameterError, match="amplitude_m = 0.001 m.*loses its sign") as info:
        workloop(PLANTARIS, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=2,
                 nonlinearity=Nonlinearity(kp3=kp3))
    assert "amplitude_m" in info.value.arguments and "kp3" in info.value.arguments


def test_variants_run_on_the_lever():
    # act_max = 1 with one pulse a loop: the active state never passes 1, so the saturated
    # muscle is the linear one (to round-off), while 4 pulses close together saturate it
    one = dict(cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=1, phase_pct=10.0,
               stim_rate_hz=300.0)
    lin = workloop(PLANTARIS, pulses=1, **one)
    sat = workloop(PLANTARIS, pulses=1, nonlinearity=Nonlinearity(act_max=1.0), **one)
    np.testing.assert_allclose(sat.force_N, lin.force_N, rtol=0,
                               atol=1e-12 * lin.force_N.max())   # round-off of the same steps
    assert sat.reference_work_J is None and sat.to_dict()["reference"] is None
    lin4 = workloop(PLANTARIS, pulses=4, **one)
    sat4 = workloop(PLANTARIS, pulses=4, nonlinearity=Nonlinearity(act_max=1.0), **one)
    assert sat4.force_N.max() < 0.6 * lin4.force_N.max()   # capped at 1 of 4 summed pulses
    # a stiffening parallel spring inside its sign range runs and changes the work
    stiff = workloop(PLANTARIS, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=1,
                     nonlinearity=Nonlinearity(kp3=PLANTARIS.kp / 0.5e-3**2))
    assert stiff.work_J[0] != lin.work_J[0]

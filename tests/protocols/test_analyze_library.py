"""rig.protocols.analyze on .ddf files written here, against values worked out independently.

* Work per cycle: a 25 Hz sine on the passive linear muscle, its force the exact
  Eq. (1) response (rig.theory.lever.force_sine), written as a .ddf. In the steady
  state the work of a cycle is -pi A^2 Im Hx(i w); the sampled loop integral of a
  steady sinusoid is that times sin(w dt)/(w dt) exactly (the chord x_{k+1} - x_k and
  the mean (F_k + F_{k+1})/2 each scale the quadrature component by sinc and cos of
  w dt/2): 1 - 4.1e-5 at 400 samples a cycle.
* Timing: a closed-form isometric twitch (Eq. 7 at ke -> inf; rig.theory.closed_form),
  its set points' times found by brentq on the formula.
* time_correct: trials whose work declines linearly with their file time.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from scipy.optimize import brentq

import rig
from rig.errors import ParameterError
from rig.io.ddf import write_ddf
from rig.io.ddf_format import OtherAction, SineWave, Tetanus, Train, Twitch
from rig.model.params import Load
from rig.protocols.analyze import analyze
from rig.protocols.analyze_session import time_correct
from rig.theory.closed_form import twitch
from rig.theory.lever import Hx, force_sine

FS, F_HZ, A_M, N = 1e4, 25.0, 5e-4, 8
T0 = 0.0099                        # the sine's action at 0.0099 s lands on sample 100


def sine_file(path, muscle, *, scale=1.0, protocol=None):
    s0 = round(T0 * FS) + 1
    n = s0 + N * round(FS / F_HZ) + 1
    t = np.arange(n) / FS
    x = np.where(t >= s0 / FS, A_M * np.sin(2 * np.pi * F_HZ * (t - s0 / FS)), 0.0)
    F = scale * force_sine(muscle, A_M, F_HZ, t, s0 / FS)
    return write_ddf(path, sample_frequency_hz=FS, length_m=x, force_N=F, stimulus=np.zeros(n),
                     protocol=protocol or (SineWave(T0, F_HZ, A_M, N),))


def test_work_per_cycle_is_the_dynamic_stiffness_loss(tmp_path):
    m = rig.preset("plantaris")
    res = analyze(sine_file(tmp_path / "sine.ddf", m), keep_cycles=[5, 6])
    w = 2 * math.pi * F_HZ
    exact = -math.pi * A_M**2 * float(np.imag(Hx(m, 1j * w)))
    sampled = exact * math.sin(w / FS) / (w / FS)
    tr = res.trials[0]
    assert tr.type == "workloop" and tr.cycle_frequency_hz == F_HZ      # from the Sine Wave
    assert exact < 0                                     # the passive muscle absorbs work
    # cycles 5-6 start 0.16 s after the onset: the transient e^(-alpha_iso t) is e^-12 of
    # itself there; the file's 6-decimal volts carry 0.25 uN and 0.5 nm: 2e-6 covers both
    np.testing.assert_allclose(tr.work_J, sampled, rtol=2e-6)
    np.testing.assert_allclose(tr.net_power_W, tr.work_J * F_HZ, rtol=1e-15)  # W f, by definition
    # workloopR's filtered net power, in the steady state: its filter's edges take 1.05 % off
    rel = tr.net_power_workloopR_W / (sampled * F_HZ) - 1
    assert np.all((-0.012 < rel) & (rel < -0.009)), rel     # measured -1.053 %: the doc's number


def test_gear_ratio_leaves_the_work(tmp_path):
    m = rig.preset("plantaris")
    p = sine_file(tmp_path / "sine.ddf", m)
    one = analyze(p, keep_cycles=[3, 4, 5])
    two = analyze(p, keep_cycles=[3, 4, 5], gear_ratio=2.5)
    # force * GR times length / GR: the same products, to round-off (1e-12)
    np.testing.assert_allclose(two.trials[0].work_J, one.trials[0].work_J, rtol=1e-12)
    np.testing.assert_allclose(two.trials[0].length_m, one.trials[0].length_m / 2.5, rtol=1e-15)
    assert (two.trials[0].cycles.bounds == one.trials[0].cycles.bounds).all()


def closed_twitch(muscle, tau):
    """Eq. (7) at ke -> inf (isometric): K (e^(-beta tau) - e^(-alpha tau)), alpha = (ki+kp)/B."""
    a, b = (muscle.ki + muscle.kp) / muscle.B, muscle.beta
    K = muscle.ki * muscle.C / (muscle.B * (a - b))
    tau = np.asarray(tau, dtype=float)
    return np.where(tau >= 0, K * (np.exp(-b * np.maximum(tau, 0)) - np.exp(-a * np.maximum(tau, 0))),
                    0.0)


def test_closed_twitch_is_the_theory_layers():
    # the formula above against rig.theory.closed_form's Eq. 7 impulse response (ke -> inf)
    m = rig.preset("plantaris")
    t = np.arange(2000) / FS
    np.testing.assert_allclose(closed_twitch(m, t), twitch(m, Load.isometric(), t),
                               rtol=1e-9, atol=1e-12)       # two evaluations of one formula


def test_timing_of_a_closed_form_twitch(tmp_path):
    m = rig.preset("plantaris")
    delay = 0.0199                       # the twitch's pulse lands on sample 200
    k_stim = round(delay * FS) + 1
    n = 4000
    t = np.arange(n) / FS
    ts = k_stim / FS
    g = closed_twitch(m, t - ts)
    stim = np.zeros(n)
    stim[k_stim:k_stim + 2] = 1
    p = write_ddf(tmp_path / "twitch.ddf", sample_frequency_hz=FS, length_m=np.zeros(n),
                  force_N=g, stimulus=stim, protocol=(Twitch(0.0, delay, 2e-4),))
    res = analyze(p)
    tm = res.trials[0].timing
    assert res.trials[0].type == "twitch"
    assert tm.time_stim_s == pytest.approx(k_stim / FS, abs=1e-12)

    def closed(tt):
        return float(closed_twitch(m, np.array([tt - ts]))[0])

    a, b = (m.ki + m.kp) / m.B, m.beta
    t_peak = ts + math.log(a / b) / (a - b)
    f_peak = closed(t_peak)
    assert abs(tm.time_peak_s - t_peak) <= 0.5 / FS          # the nearest sample to the top
    dt = 1 / FS
    for p_ in tm.rising:                                     # first sample above: [root, root+dt)
        root = brentq(lambda tt, q=p_.percent: closed(tt) - q / 100 * f_peak, ts + 1e-9, t_peak)
        assert 0 <= p_.time_s - root < dt + 1e-9, (p_.percent, p_.time_s, root)
    for p_ in tm.relaxing:                                   # last sample above: (root-dt, root]
        root = brentq(lambda tt, q=p_.percent: closed(tt) - q / 100 * f_peak, t_peak, t[-1])
        assert -dt - 1e-9 < p_.time_s - root <= 1e-9, (p_.percent, p_.time_s, root)


def test_time_correct_removes_a_linear_decline(tmp_path):
    m = rig.preset("plantaris")
    paths = []
    for i in range(4):                   # work falls 5 % a trial, the trials 60 s apart
        p = sine_file(tmp_path / f"{i:02d}.ddf", m, scale=1.0 - 0.05 * i)
        os.utime(p, (1.7e9 + 60 * i, 1.7e9 + 60 * i))
        paths.append(p)
    res = analyze(paths[::-1], keep_cycles=[4, 5, 6])         # given in any order: mtime decides
    tc = res.time_correct
    assert [r["file"] for r in tc["rows"]] == [str(p) for p in paths]
    first = tc["rows"][0]
    # each trial's force is scale * the first's up to the file's 0.25 uN rounding: 1e-5
    for r in tc["rows"]:
        assert r["time_corrected_work_J"] == pytest.approx(first["mean_work_J"], rel=1e-5)
        assert r["time_corrected_net_power_W"] == pytest.approx(first["mean_net_power_W"],
                                                                rel=1e-5)
    assert tc["time_difference_s"] == pytest.approx(180.0)
    d = res.to_dict()
    assert [t["mean_work_J"] for t in d["trials"]][0] == pytest.approx(0.85 * first["mean_work_J"],
                                                                       rel=1e-5)


def test_time_correct_is_exact_on_a_line():
    rows = [{"file": str(i), "mtime": 100.0 + 30 * i, "mean_work_J": 2.0 - 0.25 * i,
             "mean_net_power_W": 50.0 - 6.25 * i} for i in (0, 3, 1, 2)]
    tc = time_correct(rows)
    assert [r["file"] for r in tc["rows"]] == ["0", "1", "2", "3"]
    for r in tc["rows"]:                                      # binary fractions: exact
        assert r["time_corrected_work_J"] == 2.0 and r["time_corrected_net_power_W"] == 50.0
    assert tc["time_correction_rate_W_per_s"] == -6.25 / 30
    same = time_correct([{**r, "mtime": 5.0} for r in rows])
    assert same["rows"] is None and "same file time" in same["reason"]


def test_only_unknown_actions_need_a_type(tmp_path):
    n = 1001
    p = write_ddf(tmp_path / "odd.ddf", sample_frequency_hz=FS, length_m=np.zeros(n),
                  force_N=np.zeros(n), stimulus=np.zeros(n),
                  protocol=(OtherAction(0.0, "Stimulus-Strange", "Stimulator", ("1", "2")),))
    with pytest.raises(ParameterError, match=r"odd\.ddf: line 17: .*Stimulus-Strange"):
        analyze(p)


def test_arguments_checked_before_any_file(tmp_path):
    missing = tmp_path / "none.ddf"
    for kw, word in (({"type": "loop"}, "type"), ({"cycle_definition": "x"}, "cycle_definition"),
                     ({"keep_cycles": [0]}, "keep_cycles"), ({"gear_ratio": -1}, "gear_ratio"),
                     ({"cycle_frequency_hz": 0}, "cycle_frequency_hz"),
                     ({"rising": (90, 10)}, "rising")):
        with pytest.raises(ParameterError) as e:
            analyze(missing, **kw)
        assert word in e.value.arguments
    with pytest.raises(ParameterError, match="does not exist"):
        analyze(missing)


@pytest.mark.parametrize("action,want", [
    (Tetanus(0.0, 0.0199, 100.0, 2e-4, 0.05), "tetanus"),
    (Twitch(0.0, 0.0199, 2e-4), "twitch"),
])
def test_the_type_comes_from_the_protocol_array(tmp_path, action, want):
    m = rig.preset("plantaris")
    n = 3000
    t = np.arange(n) / FS
    g = closed_twitch(m, t - 0.02)
    stim = (np.arange(n) == 200).astype(float)
    p = write_ddf(tmp_path / "iso.ddf", sample_frequency_hz=FS, length_m=np.zeros(n), force_N=g,
                  stimulus=stim, protocol=(action,))
    assert analyze(p).trials[0].type == want
    assert analyze(p, type="twitch").trials[0].type == "twitch"       # type= wins


def test_a_train_without_a_sine_is_a_work_loop_at_its_train_rate(tmp_path):
    m = rig.preset("plantaris")
    p = sine_file(tmp_path / "sine.ddf", m)
    q = sine_file(tmp_path / "train.ddf", m, protocol=(Train(0.0, 0.0, 300.0, 2e-4, 0, 25.0),))
    res = analyze(q, keep_cycles=[5, 6])
    tr = res.trials[0]
    assert tr.type == "workloop" and tr.cycle_frequency_hz == 25.0    # the train rate
    np.testing.assert_allclose(tr.work_J, analyze(p, keep_cycles=[5, 6]).trials[0].work_J,
                               rtol=1e-15)                           # the same samples

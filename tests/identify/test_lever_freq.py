"""The lever's frequency method (rig.identify.lever.freq, freq_model).

Golden values: the sampled responses are the DFT ratios of the closed form's
own impulse responses (rig.theory.lever.force_imposed) and of MuJoCo's lever
map (rig.identify.lever.model.force_stepped); the parameters are the ones the
records were generated with. Records: an own generator here (a multisine
length, a Poisson train on the sample clock acting after a delay, through
force_imposed), and the rig's impedance run.
"""

from __future__ import annotations

import numpy as np
import pytest

from rig.errors import ParameterError
from rig.identify.door import as_inputs
from rig.identify.lever.answer import identify_lever
from rig.identify.lever.freq import fit_lever_freq
from rig.identify.lever.freq_model import hu_sampled, hx_sampled
from rig.identify.lever.model import LeverData, force_stepped
from rig.io.input_recording import InputRecording
from rig.model.params import Load, Muscle, preset
from rig.theory.lever import force_imposed

FIVE = ("ki", "kp", "B", "C", "beta")
MUSCLES = {"plantaris": preset("plantaris"),
           "stiff-fast": Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40),
           "slow-soft": Muscle.from_paper_units(ki=150, kp=40, B=6, C=200, beta=8)}


def _record(muscle, seed=0, *, noise=0.0, delay_s=0.003, T=8.0, fs=2000.0, rate=10.0,
            move=True, name="gen", low_hz=0.5):
    rng = np.random.default_rng(seed)
    t = np.arange(int(T * fs)) / fs
    x = np.zeros(t.size)
    if move:
        f = np.arange(int(low_hz * T), int(50 * T) + 1) / T
        x = np.sum(np.sin(2 * np.pi * f[:, None] * t[None]
                          + rng.uniform(0, 2 * np.pi, f.size)[:, None]), axis=0)
        x *= 2e-4 / np.std(x)
    stim = (np.sort(rng.integers(0, t.size, rng.poisson(rate * T))) / fs if rate
            else np.zeros(0))
    clean = force_imposed(muscle, t, x, stim + delay_s)
    force = clean + noise * np.std(clean) * rng.standard_normal(t.size) + 0.05
    return InputRecording.from_arrays(force, fs, stim, Load.isometric(), name=name,
                                      length_m=x)


@pytest.mark.parametrize("delay", [0.0, 0.3e-3, 1.7e-3, 4e-3])
def test_sampled_responses_are_the_closed_forms(delay):
    m = preset("plantaris")
    h, n = 1e-3, 20000                       # 20 s: both impulse responses decay within
    t = np.arange(n) * h
    f = np.arange(1, 300) / (n * h)
    x = np.zeros(n)
    x[5] = 1.0
    gx = np.fft.rfft(force_imposed(m, t, x))[1:300] / np.fft.rfft(x)[1:300]
    c = np.zeros(n)
    c[7] = 1.0 / h
    gu = (np.fft.rfft(force_imposed(m, t, np.zeros(n), [7 * h + delay]))[1:300]
          / np.fft.rfft(c)[1:300])
    # the same sums, in closed form against term by term: round-off
    np.testing.assert_allclose(hx_sampled(m, h, f), gx, rtol=1e-11)
    np.testing.assert_allclose(hu_sampled(m, h, f, delay), gu, rtol=1e-11)
    equal = Muscle(ki=m.ki, kp=m.kp, B=m.B, C=m.C, beta=(m.ki + m.kp) / m.B)   # alpha = beta
    gu = (np.fft.rfft(force_imposed(equal, t, np.zeros(n), [7 * h + delay]))[1:300]
          / np.fft.rfft(c)[1:300])
    np.testing.assert_allclose(hu_sampled(equal, h, f, delay), gu, rtol=1e-11)


def test_sampled_responses_of_the_stepped_map():
    m = preset("plantaris")
    h, n = 1e-4, 40000
    t = np.arange(n) * h
    f = np.arange(1, 300) / (n * h)
    x = np.zeros(n)
    x[5] = 1.0
    d = LeverData(name="x", t_s=t, x_m=x, force_N=np.zeros(n), stimulus_times_s=np.zeros(0),
                  sampling="stepped", step_s=h)
    gx = np.fft.rfft(force_stepped(m, d))[1:300] / np.fft.rfft(x)[1:300]
    d = LeverData(name="u", t_s=t, x_m=np.zeros(n), force_N=np.zeros(n),
                  stimulus_times_s=np.array([7 * h]), sampling="stepped", step_s=h)
    c = np.zeros(n)
    c[7] = 1.0 / h
    gu = np.fft.rfft(force_stepped(m, d))[1:300] / np.fft.rfft(c)[1:300]
    # the map's transfer function against its own run: round-off (measured 8e-14)
    np.testing.assert_allclose(hx_sampled(m, h, f, stepped="implicitfast"), gx, rtol=1e-10)
    np.testing.assert_allclose(hu_sampled(m, h, f, stepped="implicitfast"), gu, rtol=1e-10)


@pytest.mark.parametrize("name", sorted(MUSCLES))
def test_noise_free_recovery(name):
    m = MUSCLES[name]
    res = fit_lever_freq([_record(m, 1)])
    assert res.ok and res.regime == "five"
    for n in FIVE:
        truth = getattr(m, n)
        # noise-free, what is left is the local polynomial's own error (1e-4 of the
        # responses in the lowest windows, rig.analysis.lpm2): measured under 1e-4
        assert abs(res.values[n] / truth - 1) < 1e-3, n
        assert res.ci95[n][0] <= truth <= res.ci95[n][1], n
    # the delay, 3 ms: measured within 3e-9 s; 1e-6 s is a thousandth of a sample
    assert abs(res.delays_s[0] - 0.003) < 1e-6
    assert res.reasons == dict.fromkeys(res.reasons)


def test_passive_gives_ki_kp_B_only():
    m = preset("plantaris")
    res = fit_lever_freq([_record(m, 2, noise=0.02, rate=0.0)])
    assert res.ok and res.regime == "passive"
    for n in ("ki", "kp", "B"):
        assert res.ci95[n][0] <= getattr(m, n) <= res.ci95[n][1], n
    for n in ("C", "beta"):
        assert res.values[n] is None and "no stimuli" in res.reasons[n]


def test_held_length_gives_none_with_the_reason():
    res = fit_lever_freq([_record(preset("plantaris"), 3, noise=0.02, move=False)])
    assert not res.ok and res.regime == "isometric"
    assert all(v is None for v in res.values.values())
    assert all("held" in r for r in res.reasons.values())


def test_a_wrong_delay_is_refused_by_the_lack_of_fit():
    """Data with a 10 ms delay, the fit told 0: Hu's phase cannot follow (p < 0.001)."""
    rec = _record(preset("plantaris"), 4, noise=0.02, delay_s=0.010)
    res = fit_lever_freq([rec], delay=0.0)
    assert not res.ok and res.lack_of_fit["rejected"]
    assert all("lack of" in r for r in res.reasons.values())
    given = fit_lever_freq([rec], delay=0.0, allow_misfit=True)
    assert given.values["ki"] is not None
    right = fit_lever_freq([rec])                 # the delay fitted: the model fits
    assert right.ok and right.lack_of_fit_p > 1e-3


def test_refusals():
    rec = _record(preset("plantaris"), 5)
    load = InputRecording.from_arrays(np.random.default_rng(0).standard_normal(4000), 2000.0,
                                      [0.1, 0.5], Load(ke=600.0), name="spring")
    with pytest.raises(ParameterError, match="load's recording"):
        fit_lever_freq([rec, load])
    with pytest.raises(ParameterError, match="delay"):
        fit_lever_freq([rec], delay=-1.0)


@pytest.mark.parametrize("name", ["plantaris", "stiff-fast"])
def test_agrees_with_the_time_method(name):
    """The same 2 %-noise recording: the time method's values inside the freq intervals."""
    m = MUSCLES[name]
    rec = _record(m, 6, noise=0.02)
    freq = fit_lever_freq([rec])
    time = identify_lever([rec])
    assert freq.ok and time.ok
    for n in FIVE:
        lo, hi = freq.ci95[n]
        assert lo <= time.parameters[n].value <= hi, n
        # and both cover the truth
        assert lo <= getattr(m, n) <= hi, n


def test_agrees_with_the_time_method_on_a_rig_recording():
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    m = MUSCLES["stiff-fast"]
    run = impedance(m, rms_m=1e-4, band_hz=(1.0, 50.0), duration_s=2.0, seed=2,
                    rate_hz=10.0, dt=1e-4)
    rec = as_inputs([lever_recordings("impedance", run, m, "npz")["protocol.npz"]
                     .with_noise(0.02, noise_seed=2)])[0]
    freq = fit_lever_freq([rec])
    time = identify_lever([rec])
    assert freq.ok and time.ok and freq.delays_s == (0.0,)   # stepped: no delay
    for n in FIVE:
        lo, hi = freq.ci95[n]
        assert lo <= time.parameters[n].value <= hi, n


@pytest.mark.slow
def test_two_recordings_one_preparation():
    """A passive length record and a held-length twitch record: all five, shared."""
    m = preset("plantaris")
    passive = _record(m, 7, noise=0.02, rate=0.0, name="passive")
    twitches = _record(m, 8, noise=0.02, move=False, name="twitches")
    res = fit_lever_freq([passive, twitches])
    assert res.ok and res.regime == "five"
    assert res.delays_s[0] is None and abs(res.delays_s[1] - 0.003) < 1e-4
    time = identify_lever([passive, twitches])
    for n in FIVE:
        lo, hi = res.ci95[n]
        assert lo <= getattr(m, n) <= hi, n
        assert lo <= time.parameters[n].value <= hi, n


def test_a_length_band_from_10_hz():
    """Below the length's band Hx is undetermined (sd 1e15 of it): the start leaves it out."""
    m = preset("plantaris")
    res = fit_lever_freq([_record(m, 9, noise=0.02, low_hz=10.0)])
    assert res.ok
    for n in FIVE:
        assert res.ci95[n][0] <= getattr(m, n) <= res.ci95[n][1], n

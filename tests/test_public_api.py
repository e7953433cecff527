"""The public API: every name of ``rig.__all__`` works from ``import rig`` (issue 12).

One test per name (``TESTED`` lists them; a name added without a test fails
``test_every_public_name_is_tested``). Golden values come from the paper's
algebra (rig.theory.closed_form's Eqs. 7-16 on the true parameters, the unit
conversions 1 g = 9.80665 mN) or from an independent path (a recording saved
and read back as a file), never from the code's own output.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import rig

G = 9.80665                                        # g weight -> mN, g/mm -> N/m
PLANTARIS = {"ki": 220.0, "kp": 90.0, "B": 4.1, "C": 300.0}    # the paper's Fig. 2-3 muscle
STIFF = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)

TESTED = {"Condition", "DivergenceError", "FrequencyResponse", "IdentifyResult",
          "InputRecording", "Load", "Muscle", "ParameterError", "Recording", "RigError",
          "analyze", "closed_form", "fit_eq8", "frequency_response", "identify", "poisson_train", "preset",
          "protocols", "regular_train", "response", "simulate", "single_stimulus", "sweep", "twitch"}


def test_every_public_name_is_tested():
    assert set(rig.__all__) == TESTED
    missing = [n for n in rig.__all__ if f"test_{n}" not in globals()]
    assert not missing, f"public names without a test_<name> here: {missing}"


def test_import_rig_is_cheap():
    code = ("import sys, rig; print(sorted(m for m in ('mujoco', 'numpy', 'scipy', "
            "'matplotlib', 'jax') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


# --------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def at_rest():
    """Plantaris on 20 g/mm: an 8 s train then 2 s of rest, 1 ms block means (lti engine)."""
    muscle, load = rig.preset("plantaris"), rig.Load.from_paper_units(ke=20)
    cond = rig.Condition(muscle, load, rig.poisson_train(20.0, 8.0, seed=1, tail_s=2.0),
                         average_steps=50, name="ke20")
    return rig.simulate(cond, engine="lti")


@pytest.fixture(scope="module")
def two_loads():
    """STIFF under a 100 g/mm spring and the isometric clamp, 12 s trains (lti engine)."""
    conds = [rig.Condition(STIFF, ld, rig.poisson_train(20.0, 12.0, seed=5 + i),
                           average_steps=50, name=f"r{i}")
             for i, ld in enumerate([rig.Load.from_paper_units(ke=100), rig.Load.isometric()])]
    return rig.simulate(conds, engine="lti")


# --------------------------------------------------------------------------- model

def test_Muscle():
    m = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
    assert m.ki == pytest.approx(500 * G, rel=1e-15) and m.C == pytest.approx(G, rel=1e-15)
    assert m.to_paper_units()["B"] == pytest.approx(9.0, rel=1e-15)
    with pytest.raises(rig.ParameterError, match="ki"):
        rig.Muscle(ki=-1.0, kp=1.0, B=1.0, C=1.0, beta=1.0)


def test_Load():
    ld = rig.Load.from_paper_units(ke=66, M=300)
    assert ld.ke == pytest.approx(66 * G, rel=1e-15) and ld.M == pytest.approx(0.3, rel=1e-15)
    assert rig.Load.isometric().is_isometric and rig.Load(ke=100.0).is_elastic
    assert not ld.is_elastic


def test_preset():
    p = rig.preset("plantaris").to_paper_units()
    for k, v in PLANTARIS.items():
        assert p[k] == pytest.approx(v, rel=1e-12)
    # beta from the isometric natural frequency of about 5 Hz (the paper): (2 pi 5)**2 / alpha_iso
    assert p["beta"] == pytest.approx((2 * math.pi * 5.0) ** 2 / ((90 + 220) / 4.1), rel=1e-3)
    with pytest.raises(rig.ParameterError, match="not a preset"):
        rig.preset("soleus")


def test_poisson_train():
    tr = rig.poisson_train(20.0, 100.0, seed=3, tail_s=2.0)
    n = tr.times_s.size
    # 2000 expected; a Poisson count's sd is sqrt(2000) = 45: 5 sd either side
    assert abs(n - 2000) < 5 * math.sqrt(2000)
    assert np.all(np.diff(tr.times_s) >= 0) and tr.times_s.max() < 100.0
    assert np.array_equal(tr.times_s, rig.poisson_train(20.0, 100.0, seed=3, tail_s=2.0).times_s)


def test_regular_train():
    tr = rig.regular_train(10.0, 1.0)
    np.testing.assert_allclose(tr.times_s, np.arange(10) / 10.0, rtol=0, atol=1e-12)


def test_single_stimulus():
    assert rig.single_stimulus(0.5, at_s=0.1).times_s.tolist() == [0.1]
    with pytest.raises(rig.ParameterError, match="at"):
        rig.single_stimulus(0.5, at_s=0.5)


def test_closed_form():
    m, ke = rig.preset("plantaris"), 20 * G
    # Eq. (9) by hand, in the paper's units
    alpha = (90 + 220 * 20 / (220 + 20)) / 4.1
    assert rig.closed_form.alpha(m, rig.Load(ke=ke)) == pytest.approx(alpha, rel=1e-12)
    assert rig.closed_form.k_effective(m) == pytest.approx(90 * 220 / 310 * G, rel=1e-12)


def test_RigError():
    assert issubclass(rig.ParameterError, rig.RigError)
    assert issubclass(rig.DivergenceError, rig.RigError)
    with pytest.raises(rig.RigError):
        rig.Load(ke=-1.0)


def test_ParameterError():
    assert issubclass(rig.ParameterError, ValueError)
    with pytest.raises(ValueError, match="ke"):
        rig.Load(ke=-1.0)


def test_DivergenceError():
    assert issubclass(rig.DivergenceError, RuntimeError)
    # C = 1e7 g: C*a/m1 beyond MuJoCo's 1e10 acceleration limit (tests/engines)
    cond = rig.Condition(rig.preset("plantaris").replace(C=1e7 * G * 1e-3),
                         rig.Load.from_paper_units(ke=66), rig.single_stimulus(0.002))
    with pytest.raises(rig.DivergenceError, match="bad acceleration"):
        rig.simulate(cond)


# --------------------------------------------------------------------------- simulating

def test_Condition():
    m, ld = rig.preset("plantaris"), rig.Load.from_paper_units(ke=66)
    cond = rig.Condition(m, ld, rig.single_stimulus(0.3), average_steps=10)
    assert cond.muscle is m and cond.load is ld and cond.average_steps == 10
    with pytest.raises(rig.ParameterError, match="dt = 0.002 s is out of range"):
        rig.simulate(rig.Condition(m, ld, rig.single_stimulus(0.3), dt=2e-3))


def test_simulate():
    m, ld = rig.preset("plantaris"), rig.Load.from_paper_units(ke=66)
    cond = rig.Condition(m, ld, rig.single_stimulus(0.3))
    rec = rig.simulate(cond)                        # one condition in, one Recording out
    assert isinstance(rec, rig.Recording)
    eq7 = rig.closed_form.twitch(m, ld, rec.time_s, "g")
    # MuJoCo against Eq. (7): the node masses and the step (rig.theory.predict: 0.13 % here)
    assert np.max(np.abs(rec.g_N - eq7)) < 2e-3 * np.max(np.abs(eq7))
    both = rig.simulate([cond, cond], engine="lti")
    assert isinstance(both, list) and len(both) == 2
    np.testing.assert_allclose(both[0].g_N, rec.g_N, rtol=0, atol=1e-9 * np.abs(eq7).max())


def test_twitch():
    m, ld = rig.preset("plantaris"), rig.Load.from_paper_units(ke=66, M=300)
    tw = rig.twitch(m, ld, duration_s=0.6)
    assert tw.max_rel_error < 1e-3                 # MuJoCo against Eq. (7), of the peak
    # the paper's 300 g twitch rings at about 70 ms; the poles of Eq. (7) give it exactly
    assert tw.oscillation_period_s == pytest.approx(rig.closed_form.oscillation_period_s(m, ld),
                                                    rel=0.02)


def test_twitch_takes_its_arguments_by_name():
    import inspect
    params = inspect.signature(rig.twitch).parameters
    assert not any(p.kind is p.VAR_KEYWORD for p in params.values())
    m, ld = rig.preset("plantaris"), rig.Load.from_paper_units(ke=66)
    with pytest.raises(TypeError, match="unexpected keyword argument 'duration'"):
        rig.twitch(m, ld, duration=0.3)
    with pytest.raises(TypeError, match=r"muscle=None is not a Muscle"):
        rig.twitch(None, None)
    with pytest.raises(TypeError, match="muscle and load are swapped"):
        rig.twitch(ld, m)
    tw = rig.twitch(m, ld, duration_s=0.2, dt="auto", engine="lti")
    # dt="auto": the largest step on the 1e-3/n grid whose predicted error is within 0.5 %
    assert tw.prediction.dt_s == tw.recording.meta["dt_s"]
    assert tw.prediction.predicted_max_rel_error <= 0.005 == tw.prediction.max_error
    # the prediction is the exact map against Eq. (7), the lti engine that map itself
    # (rig regress checks it to round-off): the two errors agree to 1e-6 of the peak
    assert tw.max_rel_error == pytest.approx(tw.prediction.predicted_max_rel_error, abs=1e-6)


def test_response():
    m, ld = rig.preset("plantaris"), rig.Load.from_paper_units(ke=66)
    res = rig.response(m, ld, duration_s=8.0, seed=1, engine="lti")
    err = res.errors()
    # H1 over the full record against Eq. (7): the estimator is exact for a record at rest;
    # what is left is the step's error, largest at 50 Hz (0.43 % here at the default 2e-5 s)
    # (8 s of train and the default tail: bands of 8 lines about 0.8 Hz wide, ~60 in 0.5-50 Hz)
    assert err["n_frequencies"] > 50 and err["max_gain_rel_error"] < 5e-3
    # the Eq. (8) fit recovers the paper's beta (13 1/s for the plantaris preset)
    assert res.fit.beta_per_s == pytest.approx(m.beta, rel=0.02)
    assert res.to_dict()["max_error"] == 0.005
    lin = rig.response(m, ld, duration_s=4.0, periods=2, realisations=2, engine="lti")
    assert lin.layout.periods == 2 and not lin.nonlinear_distortion["detected"]
    with pytest.raises(rig.ParameterError, match="periods needs realisations too"):
        rig.response(m, ld, periods=2)
    with pytest.raises(rig.ParameterError, match=r"noise_fraction=5 is out of range"):
        rig.response(m, ld, noise_fraction=5)


def test_Recording(at_rest, tmp_path):
    path = at_rest.save(tmp_path / "r.npz")
    back = rig.Recording.load(path)
    np.testing.assert_array_equal(back.g_N, at_rest.g_N)
    np.testing.assert_array_equal(back.stimulus_times_s, at_rest.stimulus_times_s)


# --------------------------------------------------------------------------- responses

def test_frequency_response(at_rest):
    m, ld = at_rest.muscle, at_rest.load
    fr = rig.frequency_response(at_rest)
    assert fr.method == "full-record"              # the record ends (and starts) at rest
    H = rig.closed_form.G(m, ld, 2j * np.pi * fr.frequency_hz)
    band = fr.band_mask(0.5, 50.0)
    # the engine's node masses and step (0.1-0.2 %) and the 8-bin band average near 0.5 Hz
    assert np.max(np.abs(fr.H[band] / H[band] - 1.0)) < 0.01
    lpm = rig.frequency_response(at_rest, method="local-polynomial")
    assert lpm.method == "local-polynomial" and lpm.H_var is not None
    H = rig.closed_form.G(m, ld, 2j * np.pi * lpm.frequency_hz)
    band = lpm.band_mask(0.5, 50.0)
    # the local quadratics over 13 bins (1.3 Hz in a 10 s record) and the engine's error
    assert np.max(np.abs(lpm.H[band] / H[band] - 1.0)) < 0.01


def test_frequency_response_from_arrays_not_at_rest(at_rest):
    # a DC offset: the record does not start at rest, so the full record is not exact
    y = at_rest.g_N + 0.01
    fr = rig.frequency_response(force_N=y, fs_hz=at_rest.sample_rate_hz,
                                stimulus_times_s=at_rest.stimulus_times_s)
    assert fr.method == "local-polynomial"
    # an offset only moves the DC bin, which is left out; bare arrays are point samples, so
    # the 1 ms block means' boxcar stays in H: Eq. (7) times mean_j exp(2j pi f j dt)
    f = fr.frequency_hz
    dt = at_rest.meta["dt_s"]
    boxcar = np.exp(2j * np.pi * np.outer(f, np.arange(50) * dt)).mean(axis=1)
    H = rig.closed_form.G(at_rest.muscle, at_rest.load, 2j * np.pi * f) * boxcar
    band = fr.band_mask(0.5, 50.0)
    # the local quadratics over 13 bins and the engine's node masses and step (as above)
    assert np.max(np.abs(fr.H[band] / H[band] - 1.0)) < 0.01


def test_frequency_response_refuses_bad_arguments(at_rest):
    with pytest.raises(rig.ParameterError, match="not both"):
        rig.frequency_response(at_rest, fs_hz=1000.0)
    with pytest.raises(rig.ParameterError, match="all of force_N"):
        rig.frequency_response(force_N=at_rest.g_N)
    with pytest.raises(rig.ParameterError, match="method"):
        rig.frequency_response(at_rest, method="welch")


def test_FrequencyResponse(at_rest):
    fr = rig.frequency_response(at_rest)
    assert isinstance(fr, rig.FrequencyResponse)
    sub = fr.band(1.0, 10.0)
    assert sub.frequency_hz.min() >= 1.0 and sub.frequency_hz.max() <= 10.0
    np.testing.assert_array_equal(fr.flipped().H, -fr.H)
    assert json.loads(json.dumps(fr.to_dict()))["method"] == "full-record"


def test_fit_eq8(at_rest):
    m, ld = at_rest.muscle, at_rest.load
    fit = rig.fit_eq8(rig.frequency_response(at_rest, method="local-polynomial"))
    # Eq. (9) and beta of the muscle simulated; the engine's node masses and step (0.2 %)
    # and the 5 % cap of Eq. (8)'s symmetric rates near each other: 1 %
    assert fit.alpha_per_s == pytest.approx(rig.closed_form.alpha(m, ld), rel=0.01)
    assert fit.beta_per_s == pytest.approx(m.beta, rel=0.01)
    assert fit.G0 == pytest.approx(rig.closed_form.G0(m, ld), rel=0.01)      # Eq. (13)


# --------------------------------------------------------------------------- identify

@pytest.mark.slow
def test_identify(two_loads, tmp_path):
    import rig.identify as package                  # the package first: still the function
    assert rig.identify is package and callable(rig.identify)
    # noise-free simulations: their own step error is all the residual, which no noise
    # covers (the lack-of-fit test, issue 13): the fit is asked for anyway
    res = rig.identify(two_loads, allow_misfit=True)    # Recording objects, directly
    assert res.ok
    # the same as reading the saved files, as the command line does
    paths = [r.save(tmp_path / f"r{i}.npz") for i, r in enumerate(two_loads)]
    from rig.identify import load_inputs
    ref = rig.identify(load_inputs(paths), allow_misfit=True)
    assert json.dumps(res.to_dict()["parameters"]) == json.dumps(ref.to_dict()["parameters"])
    # the rig's node masses and 1 ms block means bound the recovery (tests/identify): 1 %
    for name in ("ki", "kp", "B", "C", "beta"):
        assert getattr(res.muscle, name) == pytest.approx(getattr(STIFF, name), rel=0.01)


def test_identify_fix_as_typed_or_si(two_loads):
    a = rig.identify(two_loads[:1], fix={"beta": "40"}, allow_misfit=True).to_dict()  # as typed
    b = rig.identify(two_loads[:1], fix={"beta": 40.0}, allow_misfit=True).to_dict()  # SI
    assert json.dumps(a) == json.dumps(b)


def test_InputRecording(two_loads):
    r = two_loads[1]
    inp = rig.InputRecording.from_arrays(r.g_N, r.sample_rate_hz, r.stimulus_times_s, r.load,
                                         name="iso")
    assert inp.n_samples == r.g_N.size and inp.interval_s == pytest.approx(1e-3, rel=1e-12)
    res = rig.identify([two_loads[0], inp], allow_misfit=True)   # a Recording and arrays
    assert res.ok and res.to_dict()["per_recording"][1]["file"] == "iso"
    with pytest.raises(rig.ParameterError, match="load"):
        rig.InputRecording.from_arrays(r.g_N, r.sample_rate_hz, r.stimulus_times_s, 66.0)


@pytest.mark.slow
def test_IdentifyResult(two_loads):
    one = rig.identify(two_loads[:1], allow_misfit=True)    # one load: Eq. (8) is symmetric
    assert isinstance(one, rig.IdentifyResult)
    assert one.ok and one.muscle is None
    assert "one load" in one.parameters["ki"].reason
    d = json.loads(json.dumps(one.to_dict()))
    assert d["parameters"]["ki_g_per_mm"]["value"] is None
    both = rig.identify(two_loads, method="both", allow_misfit=True)
    freq = both.methods["freq"].parameters
    assert both.muscle is not None
    assert all(getattr(both.muscle, n) == freq[n].value for n in ("ki", "kp", "B", "C", "beta"))


def test_identify_refuses_what_is_not_a_recording():
    with pytest.raises(rig.ParameterError, match=r"inputs\[0\] is a str"):
        rig.identify(["r.npz"])


# --------------------------------------------------------------------------- studies

def test_sweep():
    with pytest.raises(rig.ParameterError):
        rig.sweep({"task": "no such task"})


def test_protocols():
    """A passive work loop in steady state absorbs -pi A**2 Im Hx(i w) per cycle (the series
    spring against the parallel spring and dashpot, Eq. 1 with x imposed); the lab's train
    rule gives 22 pulses for 275 Hz over 0.081 s (floor(f T), as Aurora's DMC)."""
    m = rig.preset("plantaris")
    A, f = 1e-3, 10.0
    res = rig.protocols.workloop(m, cycle_frequency_hz=f, amplitude_m=A, cycles=30)
    w = 2 * math.pi * f
    hx = m.ki * (1j * w * m.B + m.kp) / (1j * w * m.B + m.kp + m.ki)
    last = res.to_dict()["cycles"][-1]
    assert last["cycle"] == 30
    # 30 cycles at 10 Hz leave e**-(3 s * alpha_iso) of the start's transient; the step
    # error (first order, alpha dt / 2 ~ 8e-4) bounds the rest: 2e-3
    assert last["work_J"] == pytest.approx(-math.pi * A * A * hx.imag, rel=2e-3)
    assert rig.protocols.pulse_count(275.0, 0.081) == 22


def test_analyze(tmp_path):
    """``rig.analyze`` on a .ddf of a passive sine (the closed form with x imposed, written by
    the rig's writer): the steady cycles' work is -pi A**2 Im Hx(i w) (Eq. 1, x imposed)."""
    from rig.io.ddf import write_ddf
    from rig.io.ddf_format import SineWave, Stop
    from rig.theory.lever import force_sine
    m, A, f, fs = rig.preset("plantaris"), 1e-3, 25.0, 10_000.0
    n = int(8 * fs / f) + 1          # 8 cycles from t = 0; the Stop waits for the sine
    t = np.arange(n) / fs
    x = A * np.sin(2 * math.pi * f * t)
    path = write_ddf(tmp_path / "sine.ddf", sample_frequency_hz=fs, length_m=x,
                     force_N=force_sine(m, A, f, t), stimulus=np.zeros(n, int),
                     commanded_length_m=x,
                     protocol=(SineWave(wait_s=0.0, frequency_hz=f, amplitude=A * 1e3,
                                        cycles=8.0, port="Length Out"), Stop(wait_s=0.0)))
    res = rig.analyze([path], keep_cycles=[4, 5])
    w = 2 * math.pi * f
    hx = m.ki * (1j * w * m.B + m.kp) / (1j * w * m.B + m.kp + m.ki)
    works = [c["work_J"] for c in res.to_dict()["trials"][0]["cycles"]]
    # cycle 4 starts at 0.12 s: e**(-alpha_iso * 0.12 s) = 1.1e-4 of the start's transient
    # is left (alpha_iso = 76/s), and trapezoids on 400 samples a cycle move a loop by
    # (w dt)**2 / 6 ~ 4e-5: 3e-4
    assert works == pytest.approx([-math.pi * A * A * hx.imag] * 2, rel=3e-4)

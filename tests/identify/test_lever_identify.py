"""rig.identify on lever recordings: all five from one recording, the regimes, the refusals.

Golden values: the true parameters that made the data (the independent
generator tests/identify/lever_data.py: rig.theory.lever.force_imposed, or the
rig's own lever run).
"""

import math

import numpy as np
import pytest

import rig
from rig.errors import ParameterError
from rig.io.input_recording import InputRecording
from rig.model.params import Load

from lever_data import lever_arrays, lever_input

PLANTARIS = rig.preset("plantaris")
BEYOND = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
#: stiff and fast: alpha = (2000 + 600)/2 = 1300 1/s, beta 150 1/s
STIFF_FAST = rig.Muscle.from_paper_units(ki=2000, kp=600, B=2, C=800, beta=150)
FIVE = ("ki", "kp", "B", "C", "beta")


def _covers(res, truth, names=FIVE):
    for n in names:
        lo, hi = res.parameters[n].ci95
        assert lo <= getattr(truth, n) <= hi, (n, lo, getattr(truth, n), hi)


def test_noise_free_recovery_short_record():
    # one short record (0.5 s at 4 kHz) of plantaris: the fast tier's check of the path
    rec = lever_input(PLANTARIS, fs=4000.0, duration_s=0.5, rate_hz=20.0, band_hz=(2, 100))
    res = rig.identify([rec])
    assert res.ok and res.method == "lever-time"
    for n in FIVE:
        # noise-free on the model's own closed form: the fit's precision (measured < 1e-9)
        assert res.parameters[n].value == pytest.approx(getattr(PLANTARIS, n), rel=1e-6)
    _covers(res, PLANTARIS)
    d = res.to_dict()
    assert d["method"] == "lever-time" and d["parameters"]["beta_per_s"]["ci95"] is not None
    assert d["diagnostics"]["lack_of_fit"]["rejected"] is False


@pytest.mark.slow
@pytest.mark.parametrize("muscle,fs", [(PLANTARIS, 2000.0), (BEYOND, 2000.0),
                                       (STIFF_FAST, 20000.0)])
def test_noise_free_recovery(muscle, fs):
    rec = lever_input(muscle, fs=fs, duration_s=2.0, rate_hz=15.0, band_hz=(1, 200))
    res = rig.identify([rec])
    assert res.ok
    for n in FIVE:
        # noise-free on the closed form: the fit's precision (measured < 1e-9)
        assert res.parameters[n].value == pytest.approx(getattr(muscle, n), rel=1e-6)
    _covers(res, muscle)


@pytest.mark.parametrize("muscle", [PLANTARIS, BEYOND])
def test_two_percent_noise_within_intervals(muscle):
    rec = lever_input(muscle, duration_s=8.0, rate_hz=10.0, noise=0.02, seed=5)
    res = rig.identify([rec])
    assert res.ok
    for n in FIVE:
        est = res.parameters[n]
        lo, hi = est.ci95
        sd = math.log(hi / lo) / (2 * 1.96)
        # within 4 sd of the truth (p < 1e-4 each for an honest interval)
        assert abs(math.log(est.value / getattr(muscle, n))) <= 4 * sd
        # 2 % noise on 8 s: every parameter to better than 5 % (measured < 1 %)
        assert hi / lo < 1.1


def test_passive_gives_ki_kp_B_only():
    rec = lever_input(BEYOND, fs=2000.0, duration_s=1.0, rate_hz=0.0, band_hz=(1, 100))
    res = rig.identify([rec])
    assert res.ok
    for n in ("ki", "kp", "B"):
        # noise-free closed form: the fit's precision
        assert res.parameters[n].value == pytest.approx(getattr(BEYOND, n), rel=1e-6)
    for n in ("C", "beta"):
        assert res.parameters[n].value is None
        assert "no stimuli" in res.parameters[n].reason
    assert res.muscle is None
    assert res.to_dict()["parameters"]["C_g"]["value"] is None


def test_isometric_gives_the_unordered_rates_and_gain():
    rec = lever_input(PLANTARIS, fs=2000.0, duration_s=2.0, rate_hz=10.0, move=False)
    res = rig.identify([rec])
    assert res.ok
    for n in FIVE:
        assert res.parameters[n].value is None and "held" in res.parameters[n].reason
    comb = res.to_dict()["diagnostics"]["lever"]["combinations"]
    alpha = (PLANTARIS.kp + PLANTARIS.ki) / PLANTARIS.B
    rates = sorted(r["value"] for r in comb["rates_per_s_unordered"])
    # noise-free: the fit's precision
    assert rates == pytest.approx(sorted([alpha, PLANTARIS.beta]), rel=1e-6)
    gain = PLANTARIS.ki * PLANTARIS.C / PLANTARIS.B
    assert comb["ki_C_over_B_g_per_s"]["value"] == pytest.approx(
        rig.model.units.force_from_si(gain), rel=1e-6)


@pytest.mark.slow
def test_rig_lever_recording_stepped_round_off():
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    run = impedance(PLANTARIS, rms_m=1e-4, band_hz=(1.0, 50.0), duration_s=2.0, seed=1,
                    rate_hz=10.0)
    rec = lever_recordings("impedance", run, PLANTARIS, "npz")["protocol.npz"]
    res = rig.identify([rec])
    assert res.ok
    assert res.diagnostics["recordings"][0]["sampling"] == "stepped"
    for n in FIVE:
        # MuJoCo's own lever map is the model: round-off (measured 3e-13)
        assert res.parameters[n].value == pytest.approx(getattr(PLANTARIS, n), rel=1e-9)
    _covers(res, PLANTARIS)


def test_refusals():
    force = np.linspace(0, 1, 200)
    with pytest.raises(ParameterError, match="nothing to identify"):
        rig.identify([InputRecording.from_arrays(force, 1000.0, [], Load.isometric(),
                                                 length_m=np.zeros(200))])
    with pytest.raises(ParameterError, match="contradict"):
        InputRecording.from_arrays(force, 1000.0, [0.1], Load.from_paper_units(ke=30),
                                   length_m=np.linspace(0, 1e-3, 200))
    bad = np.linspace(0, 1e-3, 200)
    bad[7] = np.nan
    with pytest.raises(ParameterError, match="length_m has a NaN"):
        InputRecording.from_arrays(force, 1000.0, [0.1], Load.isometric(), length_m=bad)
    nf = force.copy()
    nf[3] = np.inf
    with pytest.raises(ParameterError, match="NaN or infinite"):
        InputRecording.from_arrays(nf, 1000.0, [0.1], Load.isometric(),
                                   length_m=np.linspace(0, 1e-3, 200))
    with pytest.raises(ParameterError, match="shape"):
        InputRecording.from_arrays(force, 1000.0, [0.1], Load.isometric(),
                                   length_m=np.zeros(199))
    lever = lever_input(PLANTARIS, fs=2000.0, duration_s=0.2)
    held = lever_input(PLANTARIS, fs=2000.0, duration_s=0.2, move=False)
    spring = rig.identify.synthetic_recording(PLANTARIS, Load.from_paper_units(ke=30),
                                              duration_s=2, seed=0, noise_fraction=0.05)
    with pytest.raises(ParameterError, match="needs a lever recording whose length varies"):
        rig.identify([held, spring])
    with pytest.raises(ParameterError, match="sysid"):
        rig.identify([lever], method="sysid", delay=0.0)
    with pytest.raises(ParameterError, match="fix"):
        rig.identify([lever], fix={"beta": 13.0})
    t, x, f, s = lever_arrays(PLANTARIS, fs=2000.0, duration_s=0.2)
    with pytest.raises(ParameterError, match="constant"):
        rig.identify([InputRecording.from_arrays(np.ones_like(f), 2000.0, s, Load.isometric(),
                                                 length_m=x)])


def test_plot_draws_model_over_each_recording():
    rec = lever_input(PLANTARIS, fs=2000.0, duration_s=0.5, rate_hz=20.0, band_hz=(2, 100))
    res = rig.identify([rec])
    axes = res.plot(figure=0)
    assert len(axes) == 2
    labels = [ln.get_label() for ln in axes[0].get_lines()]
    assert labels == ["measured", "model", "residual"]
    with pytest.raises(ParameterError, match="figure"):
        res.plot(figure=1)


def test_red_noise_is_refused_not_given_narrow_intervals():
    # AR(1) noise (coefficient 0.9, 2 % of the force's sd): the second-difference noise
    # estimate sees only its high frequencies, so the residual reads ~10x too large
    t, x, f, s = lever_arrays(BEYOND, fs=2000.0, duration_s=2.0, rate_hz=10.0)
    rng = np.random.default_rng(11)
    e = rng.standard_normal(t.size)
    red = np.zeros_like(e)
    for i in range(1, e.size):
        red[i] = 0.9 * red[i - 1] + e[i]
    noisy = f + 0.02 * np.std(f) * red / np.std(red)
    rec = InputRecording.from_arrays(noisy, 2000.0, s, Load.isometric(), length_m=x)
    res = rig.identify([rec])
    assert not res.ok and "lack of fit" in res.reason
    assert all(res.parameters[n].value is None for n in FIVE)
    forced = rig.identify([rec], allow_misfit=True)
    assert forced.ok and forced.parameters["ki"].value is not None
    assert forced.diagnostics["lack_of_fit"]["rejected"]


def test_white_noise_p_value_is_not_small():
    # the lack-of-fit test on the right model and white noise: p is uniform; at one seed it
    # must not be below the refusal threshold (p < 0.001 has probability 0.001)
    rec = lever_input(BEYOND, fs=2000.0, duration_s=2.0, rate_hz=10.0, noise=0.02, seed=4)
    res = rig.identify([rec])
    assert res.ok and res.diagnostics["lack_of_fit"]["p"] > 1e-3


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_lever_and_loads_one_joint_fit(noise):
    # a passive lever recording (ki, kp, B) and rig recordings under a spring and the clamp
    # (their stimuli: C and beta), one muscle, one fit
    lever = lever_input(BEYOND, fs=2000.0, duration_s=2.0, rate_hz=0.0, noise=noise, seed=1)
    recs = [rig.simulate(rig.Condition(BEYOND, load, rig.poisson_train(20.0, 4.0, seed=i),
                                       average_steps=50), engine="lti")
            for i, load in enumerate([Load.from_paper_units(ke=30), Load.isometric()])]
    if noise:
        recs = [r.with_noise(noise) for r in recs]
    res = rig.identify([lever, *recs])
    assert res.ok
    assert [r["sampling"] for r in res.diagnostics["recordings"]] == ["closed", "load", "load"]
    if noise == 0.0:
        for n in FIVE:
            # the loads' stepped model is the lti engine's own: round-off (measured 7e-14)
            assert res.parameters[n].value == pytest.approx(getattr(BEYOND, n), rel=1e-9)
    _covers(res, BEYOND)


@pytest.mark.slow
def test_a_refused_first_start_tries_the_next():
    # rig protocol impedance --rms 0.05 --rate 10 --seed 3, 2 % noise: the grid's best cell
    # (kp 12.9 g/mm for 200) led to a local minimum the lack-of-fit test refused
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    run = impedance(BEYOND, rms_m=5e-5, seed=3, rate_hz=10.0)
    rec = lever_recordings("impedance", run, BEYOND, "npz")["protocol.npz"]
    res = rig.identify([rec.with_noise(0.02, noise_seed=3)])
    assert res.ok and res.diagnostics["lever"]["starts_tried"] >= 2
    _covers(res, BEYOND)

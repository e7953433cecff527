"""The lever fit's delay (the stimuli act d after their times) and the held length.

Golden values: the delay and the parameters that made the data (the
independent generator tests/identify/lever_data.py: rig.theory.lever.force_imposed
with its stimuli shifted by ``delay_s``).
"""

import math

import pytest

import rig
from rig.errors import ParameterError
from rig.identify.door import as_inputs
from rig.identify.lever import identify_lever
from rig.identify.lever.design import LENGTH_HELD_M

from lever_data import lever_input

PLANTARIS = rig.preset("plantaris")
FIVE = ("ki", "kp", "B", "C", "beta")


def _delay(res, i=0):
    return res.to_dict()["diagnostics"]["recordings"][i]["delay"]


def _covers(res, truth):
    for n in FIVE:
        lo, hi = res.parameters[n].ci95
        assert lo <= getattr(truth, n) <= hi, (n, lo, getattr(truth, n), hi)


def _within_4sd(res, truth):
    # one seed: each estimate within 4 of its sd (p < 1e-4 each for an honest interval)
    for n in FIVE:
        est = res.parameters[n]
        sd = math.log(est.ci95[1] / est.ci95[0]) / (2 * 1.96)
        assert abs(math.log(est.value / getattr(truth, n))) <= 4 * sd, n


def test_a_known_delay_is_recovered_with_the_five():
    rec = lever_input(PLANTARIS, duration_s=4.0, rate_hz=10.0, noise=0.02, seed=7,
                      delay_s=3e-3)
    res = rig.identify([rec])
    assert res.ok
    d = _delay(res)
    assert d["how"] == "fitted"
    lo, hi = d["ci95_s"]
    # one seed: within 4 sd of the truth (the interval's coverage: the slow test below)
    assert abs(d["value_s"] - 3e-3) <= 4 * (hi - lo) / (2 * 1.96)
    # 2 % noise, 40 twitches: the delay to well under a sample (0.5 ms; measured +-0.03 ms)
    assert hi - lo < 0.5e-3
    _within_4sd(res, PLANTARIS)


@pytest.mark.slow
def test_delay_interval_coverage():
    # 60 seeds of the record above: P(covered <= 51 | coverage 0.95) = 0.003 (binomial), so
    # an honest interval passes; one covering 85 % fails with p 0.56; measured 56 of 60
    hits = 0
    for s in range(60):
        rec = lever_input(PLANTARIS, duration_s=4.0, rate_hz=10.0, noise=0.02, seed=100 + s,
                          delay_s=3e-3)
        lo, hi = _delay(rig.identify([rec]))["ci95_s"]
        hits += lo <= 3e-3 <= hi
    assert hits >= 52


def test_no_delay_gives_an_interval_about_zero():
    rec = lever_input(PLANTARIS, duration_s=4.0, rate_hz=10.0, noise=0.02, seed=8)
    res = rig.identify([rec])
    assert res.ok
    lo, hi = _delay(res)["ci95_s"]
    assert lo <= 0.0 <= hi
    _covers(res, PLANTARIS)


def test_a_given_delay_is_held():
    rec = lever_input(PLANTARIS, duration_s=1.0, rate_hz=20.0, delay_s=3e-3)
    res = identify_lever(as_inputs([rec]), delay=3e-3)
    assert res.ok
    d = _delay(res)
    assert d["ci95_s"] is None and d["value_s"] == 3e-3 and d["how"].startswith("given")
    for n in FIVE:
        # noise-free on the model's own closed form: the fit's precision (measured 4e-15)
        assert res.parameters[n].value == pytest.approx(getattr(PLANTARIS, n), rel=1e-6)
    # held at the wrong delay (0), the same record cannot be fitted: lack of fit
    wrong = identify_lever(as_inputs([rec]), delay=0.0)
    assert not wrong.ok and "lack of fit" in wrong.reason


def test_held_length_gives_rates_gain_and_delay():
    # the length channel records a yield of 20 um that follows the force (a real lever's
    # servo), which the muscle does not see: the recording is held, x = 0 in the model
    rec = lever_input(PLANTARIS, duration_s=4.0, rate_hz=10.0, noise=0.02, seed=9,
                      move=False, yield_m=2e-5, delay_s=3e-3)
    res = rig.identify([rec])
    assert res.ok
    d = res.to_dict()["diagnostics"]
    assert d["lever"]["regime"] == "isometric" and d["recordings"][0]["length_held"]
    for n in FIVE:
        assert res.parameters[n].value is None and "held" in res.parameters[n].reason
    comb = d["lever"]["combinations"]
    alpha = (PLANTARIS.kp + PLANTARIS.ki) / PLANTARIS.B
    r1, r2 = comb["rates_per_s_unordered"]
    assert r1["ci95"][0] <= PLANTARIS.beta <= r1["ci95"][1]
    assert r2["ci95"][0] <= alpha <= r2["ci95"][1]
    gain = rig.model.units.force_from_si(PLANTARIS.ki * PLANTARIS.C / PLANTARIS.B)
    lo, hi = comb["ki_C_over_B_g_per_s"]["ci95"]
    assert lo <= gain <= hi
    lo, hi = comb["delays"][0]["ci95_s"]
    assert lo <= 3e-3 <= hi


def test_a_small_length_excursion_is_held_and_a_perturbation_is_not():
    held = lever_input(PLANTARIS, duration_s=0.5, rate_hz=20.0, move=False,
                       yield_m=0.9 * LENGTH_HELD_M)
    moved = lever_input(PLANTARIS, duration_s=0.5, rate_hz=20.0, rms_m=5e-5,
                        band_hz=(2, 100))
    assert rig.identify([held]).diagnostics["lever"]["regime"] == "isometric"
    assert rig.identify([moved]).diagnostics["lever"]["regime"] == "five"


@pytest.mark.parametrize("bad", ["soon", -1e-3, 1.5, float("nan")])
def test_bad_delay_is_refused(bad):
    rec = lever_input(PLANTARIS, duration_s=0.2, rate_hz=20.0)
    with pytest.raises(ParameterError, match="delay"):
        identify_lever(as_inputs([rec]), delay=bad)


def test_delay_is_not_fitted_without_stimuli():
    rec = lever_input(PLANTARIS, duration_s=1.0, rate_hz=0.0, band_hz=(1, 100))
    res = rig.identify([rec])
    assert res.ok
    d = _delay(res)
    assert d["ci95_s"] is None and d["value_s"] == 0.0 and "no stimuli" in d["how"]
    assert math.isfinite(res.parameters["ki"].value)


def test_one_twitch_at_held_length_like_an_aurora_file():
    # the shape of workloopR's twitch.ddf: 0.4 s at 10 kHz, one stimulus at 0.1 s, a yield of
    # 24 um that follows the force, a 4.5 ms delay, noise 0.3 % of the force's sd
    import numpy as np
    from rig.io.input_recording import InputRecording
    from rig.model.params import Load
    from rig.theory.lever import force_impulses
    fs, n = 10000.0, 4000
    t = np.arange(n) / fs
    clean = force_impulses(PLANTARIS, [0.1 + 4.5e-3], t)
    rng = np.random.default_rng(3)
    force = 0.22 + clean + 0.003 * np.std(clean) * rng.standard_normal(n)
    length = -2.4e-5 * clean / clean.max() + 6e-7 * rng.standard_normal(n)
    rec = InputRecording.from_arrays(force, fs, [0.1], Load.isometric(), length_m=length)
    res = rig.identify([rec])
    assert res.ok
    comb = res.to_dict()["diagnostics"]["lever"]["combinations"]
    alpha = (PLANTARIS.kp + PLANTARIS.ki) / PLANTARIS.B
    for r, truth in zip(comb["rates_per_s_unordered"], sorted([alpha, PLANTARIS.beta])):
        assert r["ci95"][0] <= truth <= r["ci95"][1]
    lo, hi = comb["delays"][0]["ci95_s"]
    assert lo <= 4.5e-3 <= hi


def test_rig_identify_passes_its_delay_to_the_lever_fit():
    """``rig.identify(..., delay=d)`` (and ``--delay``) holds d on lever recordings too."""
    rec = lever_input(PLANTARIS, duration_s=1.0, rate_hz=20.0, delay_s=3e-3)
    res = rig.identify([rec], delay=3e-3)
    d = _delay(res)
    assert d["value_s"] == 3e-3 and d["how"].startswith("given")
    assert not rig.identify([rec], delay=0.0).ok        # held at the wrong delay: lack of fit

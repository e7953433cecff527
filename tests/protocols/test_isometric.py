"""Tetanus and force-frequency (rig.protocols.isometric) against the isometric closed form.

Golden values written out here from Eq. (8) at ke -> inf (the isometric
twitch, G(tau) = K (e^(-beta tau) - e^(-alpha tau)), alpha = (ki + kp)/B,
K = ki C/(B (alpha - beta))) and its integral I(tau) = K [(1 - e^(-beta tau))/beta
- (1 - e^(-alpha tau))/alpha], so G0 = I(inf) = ki C/(beta (ki + kp)).

Tolerance: the isometric model's force is within eps = alpha dt/2 of the peak
(the half-step lag of the contractile node's first-order step; the lever
holding x = 0 is this model to round-off, docs/lever.md; measured 4.6e-4 of
the twitch peak on both presets against 7.6e-4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import rig
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import Nonlinearity
from rig.protocols import force_frequency, tetanus
from rig.protocols.isometric import DELAY_S

PLANTARIS = rig.preset("plantaris")
TABLE1 = rig.preset("table1")
#: Rates whose periods are whole steps of 2e-5 s, so the pulses sit on the grid exactly.
RATES_HZ = [10.0, 20.0, 40.0, 80.0, 125.0, 200.0, 250.0, 400.0]


def rates_of(m):
    return (m.ki + m.kp) / m.B, m.beta


def eps(m, dt=DEFAULT_DT):
    return rates_of(m)[0] * dt / 2


def twitch(m, tau):
    a, b = rates_of(m)
    K = m.ki * m.C / (m.B * (a - b))
    tau = np.clip(tau, 0.0, None)
    return K * (np.exp(-b * tau) - np.exp(-a * tau))


def twitch_integral(m, tau):
    a, b = rates_of(m)
    K = m.ki * m.C / (m.B * (a - b))
    tau = np.clip(tau, 0.0, None)
    return K * (-np.expm1(-b * tau) / b + np.expm1(-a * tau) / a)


def exact_plateau(m, rate_hz, n_pulses):
    """Mean force from pulse n-1 to pulse n of a regular train (pulses 1..n-1 act), N."""
    P = 1.0 / rate_hz
    k = np.arange(n_pulses - 1)
    return float(np.sum(twitch_integral(m, (n_pulses - 1 - k) * P)
                        - twitch_integral(m, (n_pulses - 2 - k) * P)) / P)


@pytest.mark.parametrize("m", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_twitch_timing_against_the_closed_form(m):
    res = tetanus(m, rate_hz=10.0, train_duration_s=0.1)     # floor(10 * 0.1) = 1 pulse: a twitch
    assert res.pulses == 1 and res.plateau_force_N is None
    a, b = rates_of(m)
    t_peak = DELAY_S + math.log(a / b) / (a - b)
    F_p = float(twitch(m, np.array([t_peak - DELAY_S]))[0])
    e = eps(m)
    tab = res.timing
    assert tab.time_stim_s == pytest.approx(DELAY_S, abs=1e-12)   # its own sample (0.01 s on grid)
    assert abs(tab.force_peak_N - F_p) <= e * F_p
    # the engine's top is within 2 eps F_p of the true top's value, where F falls as
    # a b F_p tau^2/2: |t - t_peak| <= 2 sqrt(eps/(a b)), plus one sample
    assert abs(tab.time_peak_s - t_peak) <= 2 * math.sqrt(e / (a * b)) + DEFAULT_DT
    g = lambda t, lv: float(twitch(m, np.array([t - DELAY_S]))[0]) - lv  # noqa: E731
    for pts, lo, hi in ((tab.rising, DELAY_S, t_peak), (tab.relaxing, t_peak, 1.0)):
        for p in pts:
            level = p.percent / 100 * F_p
            root = brentq(g, lo, hi, args=(level,), xtol=1e-14)
            slope = abs(g(root + 1e-7, 0) - g(root - 1e-7, 0)) / 2e-7     # |F'| at the root, N/s
            # force off by <= eps F_p, the level by <= p eps F_p: time off by that over |F'|,
            # plus the sample grid
            tol = (1 + p.percent / 100) * e * F_p / slope + DEFAULT_DT
            assert abs(p.time_s - root) <= tol, (p, root, tol)


def test_the_labs_train_rule_in_a_tetanus():
    res = tetanus(PLANTARIS, rate_hz=275.0, train_duration_s=0.081, tail_s=0.05)
    assert res.pulses == 22 and res.recording.stimulus_counts.sum() == 22
    np.testing.assert_allclose(res.stimulus_times_s, DELAY_S + np.arange(22) / 275.0,
                               rtol=0, atol=DEFAULT_DT / 2)     # each on its nearest step


def test_tetanus_json_and_plot():
    res = tetanus(PLANTARIS, rate_hz=100.0, train_duration_s=0.1, tail_s=0.2,
                  rising=(20, 80), relaxing=(80, 20))
    d = res.to_dict()
    tm = d["isometric_timing"]
    assert set(tm) == {"time_stim_s", "force_stim_mN", "time_peak_s", "force_peak_mN",
                       "rising", "relaxing"}
    assert [p["percent"] for p in tm["rising"]] == [20.0, 80.0]
    assert [p["percent"] for p in tm["relaxing"]] == [80.0, 20.0]
    assert tm["force_peak_mN"] == pytest.approx(1e3 * res.force_N.max(), rel=1e-15)
    assert d["pulses"] == 10 and d["plateau_force_mN"] > 0
    ax = res.plot()
    assert ax.get_ylabel() == "force (mN)"


@pytest.mark.parametrize("m", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_linear_curve_follows_the_closed_form_and_the_sigmoid_is_refused(m):
    T = 0.3
    rates = [10.0, 20.0, 40.0, 80.0, 125.0]
    pulses = [3, 6, 12, 24, 37]         # floor(r T) by hand: 125 Hz * 0.3 s = 37.5 -> 37
    res = force_frequency(m, rates_hz=rates, train_duration_s=T, tail_s=0.05, nthread=1)
    for r, n, plateau, tet in zip(rates, pulses, res.plateau_force_N, res.tetani):
        assert tet.pulses == n
        expected = exact_plateau(m, r, n)
        assert abs(plateau - expected) <= eps(m) * tet.timing.force_peak_N, (r, plateau, expected)
    assert res.sigmoid is None
    assert "does not saturate" in res.sigmoid_reason and "without bound" in res.sigmoid_reason
    d = res.to_dict()
    assert d["sigmoid"] is None and d["sigmoid_reason"] == res.sigmoid_reason
    assert [row["rate_hz"] for row in d["rows"]] == rates
    assert set(d["rows"][0]) == {"rate_hz", "peak_force_mN", "plateau_force_mN"}
    ax = res.plot()
    assert len(ax.get_lines()) == 2 and ax.texts[0].get_text().startswith("no sigmoid")


@pytest.mark.slow
def test_linear_plateau_is_rate_times_G0():
    m = PLANTARIS
    T = 1.0
    res = force_frequency(m, rates_hz=RATES_HZ, train_duration_s=T, tail_s=0.05, nthread=1)
    a, b = rates_of(m)
    G0 = m.ki * m.C / (b * (m.ki + m.kp))
    for r, plateau in zip(RATES_HZ, res.plateau_force_N):
        # the pulses before the train's start are missing: 1/(1 - b/a) e^(-b (T - 1/r)) of it
        transient = math.exp(-b * (T - 1 / r)) / (1 - b / a)
        assert abs(plateau / (r * G0) - 1) <= eps(m) + transient, r
    assert res.sigmoid is None


@pytest.mark.slow
def test_act_max_saturates_and_the_sigmoid_finds_it():
    m, N = PLANTARIS, 5.0
    T = 1.0
    res = force_frequency(m, rates_hz=RATES_HZ, train_duration_s=T, tail_s=0.05, nthread=1,
                          nonlinearity=Nonlinearity(act_max=N))
    a, b = rates_of(m)
    gain = m.ki / (m.ki + m.kp)             # isometric: mean F = ki/(ki + kp) * C * mean(a)
    knee = b / -math.log1p(-1 / N)          # above it the active state hits N at each pulse
    G0 = m.ki * m.C / (b * (m.ki + m.kp))
    for r, plateau, tet in zip(RATES_HZ, res.plateau_force_N, res.tetani):
        if r > knee:    # a = N e^(-b tau) between pulses: mean N (1 - e^(-b/r)) r/b
            expected = gain * m.C * N * -math.expm1(-b / r) * r / b
        else:           # never capped: the linear muscle's r G0, its transient as above
            expected = r * G0 * (1 - math.exp(-b * (T - 1 / r)) / (1 - b / a))
        assert abs(plateau - expected) <= eps(m) * tet.timing.force_peak_N, (r, plateau, expected)
    F_sat = gain * m.C * N           # the limit r -> inf: a held at its cap N
    sig = res.sigmoid
    assert sig is not None and res.sigmoid_reason is None
    lo, hi = sig.intervals["Fmax"]
    assert lo <= F_sat <= hi                       # the fit's own 95 % interval holds the limit
    # the sigmoid is not the law's shape (linear, then 1 - b/(2r)): its misfit, ~1.4 % rms of
    # Fmax here, leaves Fmax a few % off; 5 % says it finds the saturation, not the law
    assert abs(sig.Fmax_N - F_sat) <= 0.05 * F_sat
    assert res.to_dict()["sigmoid"]["Fmax_mN"]["value"] == pytest.approx(1e3 * sig.Fmax_N)
    ax = res.plot()
    assert len(ax.get_lines()) == 3                # peak, plateau, the sigmoid


@pytest.mark.parametrize("kw, match", [
    (dict(rates_hz=[]), "is empty"),
    (dict(rates_hz=[20.0, 10.0]), "not strictly increasing"),
    (dict(rates_hz=[10.0, 10.0]), "not strictly increasing"),
    (dict(rates_hz=[0.0, 10.0]), "rates_hz = 0 Hz"),
    (dict(rates_hz=[10.0, 6e4]), "step rate"),
    (dict(rates_hz=[1.0, 10.0]), "gives 0 pulse"),
    (dict(rates_hz=[10.0], train_duration_s=0.0), "train_duration_s = 0 s"),
    (dict(rates_hz=[10.0], tail_s=-1.0), "tail_s = -1 s"),
])
def test_force_frequency_refusals(monkeypatch, kw, match):
    import rig.engines
    monkeypatch.setattr(rig.engines, "simulate",
                        lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    args = dict(train_duration_s=0.5) | kw
    with pytest.raises(ParameterError, match=match):
        force_frequency(PLANTARIS, **args)


@pytest.mark.parametrize("kw, match", [
    (dict(rate_hz=5.0, train_duration_s=0.1), "0 pulses"),
    (dict(rate_hz=-5.0, train_duration_s=0.1), "rate_hz = -5 Hz"),
    (dict(rate_hz=50.0, train_duration_s=0.1, rising=(90, 10)), "not strictly increasing"),
    (dict(rate_hz=50.0, train_duration_s=0.1, relaxing=(100,)), "between 0 and 100"),
])
def test_tetanus_refusals(kw, match):
    with pytest.raises(ParameterError, match=match):
        tetanus(PLANTARIS, **kw)


def test_a_sigmoid_whose_half_way_rate_lies_outside_the_rates_is_refused():
    """act-max 1.5 saturates below 10 Hz: 10-200 Hz hold only the plateau; the fit's f50
    came out 0.03 Hz with Fmin -4e6 mN. Refused with the reason, not reported."""
    from rig.protocols.sigmoid import fit_sigmoid
    r = np.array([10.0, 20.0, 40.0, 80.0, 120.0, 160.0, 200.0])
    # a known sigmoid with f50 = 3 Hz, sampled where it is all but flat (independent values)
    F = 1.0 + 9.0 * r ** 2 / (r ** 2 + 3.0 ** 2)
    sig, why = fit_sigmoid(r, F)
    assert sig is None and "outside the rates tested" in why, why

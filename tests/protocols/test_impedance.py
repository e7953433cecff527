"""The impedance protocol (issue 22, part 2): the dynamic stiffness against Hx(i w).

Goldens: Hx(s) = ki (B s + kp)/(B s + kp + ki) (Eq. 1 with x imposed, written
out here, not rig.theory.lever's), and the exact discrete map of the lever's
step (rig.theory.lever_map.length_map: z+ = A z + b x, F = ki (x - x1)), whose
frequency response ki (1 - [(e^(i w dt) I - A)^-1 b]_x1) the periodic
multisine and boxcar segments must give to round-off. The step error is what
separates that map from Hx: measured 5.4e-4 (plantaris) and 5.9e-4 (table1) of
|Hx| over 2-200 Hz, within alpha_iso dt/2 (7.6e-4, 7.5e-4), the lever's bound.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

import rig
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import Nonlinearity
from rig.protocols import impedance
from rig.protocols.hx_fit import fit_hx
from rig.theory.closed_form import alpha_isometric
from rig.theory.lever_map import length_map

imp_module = importlib.import_module("rig.protocols.impedance")   # the name is the function
PLANTARIS = rig.preset("plantaris")
TABLE1 = rig.preset("table1")
DT = DEFAULT_DT
QUICK = dict(rms_m=2e-5, band_hz=(2.0, 200.0), duration_s=1.0, period_s=0.5, seed=1)


def _hx(m, f):
    s = 2j * math.pi * np.asarray(f)
    return m.ki * (m.B * s + m.kp) / (m.B * s + m.kp + m.ki)


def _discrete(m, f):
    lmap = length_map(m, DT)
    eye = np.eye(lmap.A.shape[0])
    return np.array([m.ki * (1.0 - np.linalg.solve(np.exp(2j * math.pi * fk * DT) * eye - lmap.A,
                                                   lmap.b_in)[0]) for fk in f])


def _bound(m):
    return 0.5 * alpha_isometric(m) * DT      # the lever's step error bound (docs/lever.md)


@pytest.mark.parametrize("m", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_at_rest_the_estimate_is_the_step_map_and_within_the_step_error_of_Hx(m):
    res = impedance(m, **QUICK)
    assert res.stimulus == "none"
    np.testing.assert_allclose(res.frequency_hz, np.arange(2.0, 200.5, 2.0))   # bins k/P
    # the estimator chain is exact for a periodic input: round-off against the step's map
    hd = _discrete(m, res.frequency_hz)
    assert np.max(np.abs(res.H - hd) / np.abs(hd)) < 1e-10
    hx = _hx(m, res.frequency_hz)
    assert np.max(np.abs(res.H - hx) / np.abs(hx)) <= _bound(m)
    np.testing.assert_allclose(res.Hx_closed, hx, rtol=1e-12)        # round-off
    assert np.all(res.coherence > 1 - 1e-9)                           # noise-free
    # the fit: within the step bound of the truth, and its intervals cover it
    for k in ("ki", "kp", "B"):
        assert getattr(res.fit, k) == pytest.approx(getattr(m, k), rel=_bound(m))
    assert all(res.fit.covers(m).values())


def test_a_tetanus_during_it_leaves_Hx(m=PLANTARIS):
    # linear superposition: the tetanus's force is periodic at 100 Hz, its bins left out
    res = impedance(m, **(QUICK | dict(active=True, rate_hz=100.0)))
    assert res.stimulus == "tetanus"
    assert not np.any(np.isclose(res.frequency_hz % 100.0, 0.0))
    hx = _hx(m, res.frequency_hz)
    assert res.settling_periods == 3            # 15/beta = 1.15 s of the tetanus's rise
    assert np.max(np.abs(res.H - hx) / np.abs(hx)) <= _bound(m)    # the step error alone
    assert all(res.fit.covers(m).values())


@pytest.mark.slow
@pytest.mark.parametrize("m", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_with_a_poisson_train_the_fit_covers_the_truth(m):
    res = impedance(m, rms_m=1e-3, band_hz=(1.0, 100.0), duration_s=8.0, seed=3, rate_hz=20.0)
    assert res.stimulus == "poisson" and res.coherence.min() < 0.5   # the train is noise here
    cover = res.fit.covers(m)
    assert all(cover.values()), (cover, res.fit)
    # ki is held by the high band, where the train's twitches have died out
    assert res.fit.ki == pytest.approx(m.ki, rel=0.02)
    # the estimator's own intervals: |H - Hx| within 3 sigma nearly everywhere
    z = np.abs(res.H - _hx(m, res.frequency_hz)) / res.H_sd
    assert np.mean(z > 3.0) < 0.05


def test_fit_recovers_exact_Hx():
    f = np.arange(1.0, 101.0)
    H = _hx(TABLE1, f)
    fit = fit_hx(f, H, np.zeros(f.size), 1e-6)
    for k in ("ki", "kp", "B"):
        assert getattr(fit, k) == pytest.approx(getattr(TABLE1, k), rel=1e-8)  # solver tol


def test_json_and_figure():
    res = impedance(PLANTARIS, **QUICK)
    d = res.to_dict()
    r0 = d["rows"][0]
    assert set(r0) >= {"frequency_hz", "gain_mN_per_mm", "phase_deg", "coherence"}
    assert r0["gain_mN_per_mm"] == pytest.approx(abs(res.H[0]))       # N/m = mN/mm
    assert d["fit"]["ki_mN_per_mm"]["value"] == res.fit.ki
    axes = res.plot()
    assert len(axes) == 2 and axes[0].lines


def _no_run(monkeypatch):
    monkeypatch.setattr(imp_module, "run_lever",
                        lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))


@pytest.mark.parametrize("kw, match", [
    (dict(rms_m=0.0), "rms_m"),
    (dict(rms_m=0.01), "rms_m = 0.01 m is out of range"),
    (dict(band_hz=(10.0, 5.0)), "band_hz"),
    (dict(band_hz=(1.0, 5000.0)), "band_hz"),
    (dict(band_hz=(2.1, 2.2)), "excited bin"),
    (dict(duration_s=0.7), "whole number"),
    (dict(active=True), "needs rate_hz"),
    (dict(active=True, rate_hz=33.3), "whole number"),
    (dict(rate_hz=0.0), "rate_hz"),
    (dict(rate_hz=1e6), "step rate"),
    (dict(seed=-1), "seed"),
    (dict(nonlinearity=Nonlinearity(friction=0.01)), "friction"),
])
def test_refused_before_work(monkeypatch, kw, match):
    _no_run(monkeypatch)
    with pytest.raises(ParameterError, match=match):
        impedance(PLANTARIS, **(QUICK | kw))


def test_a_polynomial_past_its_sign_names_the_rms(monkeypatch):
    _no_run(monkeypatch)
    kp3 = -PLANTARIS.kp / 0.2e-3**2              # kp + kp3 z^2 < 0 beyond |x1| = 0.2 mm
    with pytest.raises(ParameterError, match="rms_m = 0.001 m.*loses its sign") as info:
        impedance(PLANTARIS, **(QUICK | dict(rms_m=1e-3, nonlinearity=Nonlinearity(kp3=kp3))))
    assert "rms_m" in info.value.arguments and "kp3" in info.value.arguments


def test_an_interval_past_the_floats_is_unbounded_without_a_warning():
    # kp seen over 30-100 Hz only (far above (kp + ki)/B) with a 1e4 error floor: its log
    # interval runs past e**709, which is [.., inf), not an overflow warning
    import warnings
    f = np.arange(30.0, 101.0)
    H = _hx(TABLE1, f)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = fit_hx(f, H, np.full(f.size, 1e4 * np.abs(H).max()), 0.0)
    assert any(hi == math.inf for _, hi in fit.intervals.values())

"""``rig twitch``'s timing table (TimedTwitchResult.isometric_timing, issue 22).

Golden values from the paper's algebra: the isometric twitch is Eq. (7) with
ke -> inf, G(t) = (ki C / B) (e^(-beta t) - e^(-alpha t)) / (alpha - beta),
alpha = (ki + kp)/B, peaking at t* = ln(alpha/beta)/(alpha - beta); its set
points are G's level crossings, found by root finding on that formula.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import rig
from rig.cli import main
from rig.workflows.prepared import TimedTwitchResult

PLANTARIS = rig.preset("plantaris")


def closed_twitch(m):
    alpha = (m.ki + m.kp) / m.B
    peak_t = math.log(alpha / m.beta) / (alpha - m.beta)

    def G(t):
        return m.ki * m.C / m.B * (math.exp(-m.beta * t) - math.exp(-alpha * t)) / (alpha - m.beta)
    return G, peak_t, alpha


@pytest.fixture(scope="module")
def iso():
    return rig.twitch(PLANTARIS, rig.Load.isometric(), duration_s=0.5)


def test_isometric_twitch_timing_is_eq7s(iso):
    assert isinstance(iso, TimedTwitchResult)
    tab = iso.isometric_timing
    G, t_star, alpha = closed_twitch(PLANTARIS)
    g_peak = G(t_star)
    err = iso.max_rel_error                     # the engine's measured error, of the peak
    assert tab.time_stim_s == 0.0 and tab.force_stim_N == 0.0    # the stimulus at rest
    assert tab.force_peak_N == pytest.approx(g_peak, rel=err)    # within the measured error
    # the sampled argmax: where G is within 2 err of its peak, |t - t*| <= sqrt(4 err/|G''/G|),
    # G''/G = -alpha beta at the peak
    assert abs(tab.time_peak_s - t_star) <= math.sqrt(4 * err / (alpha * PLANTARIS.beta))
    dt = iso.recording.meta["dt_s"]
    for rows, side in ((tab.rising, 0), (tab.relaxing, 1)):
        for p in rows:
            level = p.percent / 100 * g_peak
            lo, hi = (1e-9, t_star) if side == 0 else (t_star, 0.5)
            t_cross = brentq(lambda t, lv=level: G(t) - lv, lo, hi, xtol=1e-12)
            slope = abs((G(t_cross + 1e-7) - G(t_cross - 1e-7)) / 2e-7)
            # the level and the trace each off by at most err of the peak, over the slope,
            # plus one sample (first sample above, last sample above)
            bound = 2 * err * g_peak / slope + dt
            assert abs(p.time_s - t_cross) <= bound, (p, t_cross, bound)
            assert p.force_N == pytest.approx(level, abs=2 * err * g_peak + slope * dt)


def test_the_table_is_in_the_json_in_mN(iso):
    d = iso.to_dict(every=50)
    tab = d["isometric_timing"]
    assert tab["force_peak_mN"] == pytest.approx(1e3 * iso.isometric_timing.force_peak_N,
                                                 rel=1e-12)              # N -> mN
    assert [r["percent"] for r in tab["rising"]] == [10.0, 90.0]          # workloopR's defaults
    assert [r["percent"] for r in tab["relaxing"]] == [90.0, 50.0]
    # the prediction's keys stay last, as prepare_twitch's docstring promises
    assert list(d)[-3:] == ["isometric_timing", "predicted_max_rel_error", "max_error"]
    json.dumps(d)


def test_a_loaded_twitch_has_no_isometric_table():
    res = rig.twitch(PLANTARIS, rig.Load.from_paper_units(ke=66.0, M=300.0), duration_s=0.2)
    assert res.isometric_timing is None and res.to_dict()["isometric_timing"] is None


@pytest.mark.slow
def test_the_commands_json_carries_the_librarys_table(capsys):
    assert main(["twitch", "--ke", "inf", "--duration", "0.3", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    lib = rig.twitch(PLANTARIS, rig.Load.isometric(), duration_s=0.3)
    assert out["isometric_timing"] == json.loads(json.dumps(lib.to_dict()["isometric_timing"]))
    assert np.isfinite(out["isometric_timing"]["time_peak_s"])

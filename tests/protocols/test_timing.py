"""workloopR's isometric timing table (rig.protocols.timing) on the closed-form twitch.

The isometric twitch (Eq. 8 with ke -> inf, rig.theory.closed_form) is
F(t) = K (e^(-beta tau) - e^(-alpha tau)), tau = t - t_s, alpha = (ki + kp)/B,
K = ki C/(B (alpha - beta)); it peaks at tau = ln(alpha/beta)/(alpha - beta).
The set points' times are found here by root finding (brentq) on that formula;
the table must give the first sample above a rising level (so within one
sample after its root) and the last sample above a relaxing level (within
one sample before it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import rig
from rig.errors import ParameterError
from rig.protocols.timing import isometric_timing

DT = 1e-5
T_STIM = 0.01


def twitch(muscle, t):
    """The isometric twitch written out from Eq. (8) at ke -> inf, N."""
    a, b = (muscle.ki + muscle.kp) / muscle.B, muscle.beta
    K = muscle.ki * muscle.C / (muscle.B * (a - b))
    tau = np.clip(t - T_STIM, 0.0, None)
    return K * (np.exp(-b * tau) - np.exp(-a * tau)), a, b


@pytest.mark.parametrize("name", ["plantaris", "table1"])
def test_table_on_the_closed_form_twitch(name):
    m = rig.preset(name)
    t = np.arange(int(round(0.6 / DT))) * DT
    F, a, b = twitch(m, t)
    stim = (np.abs(t - T_STIM) < DT / 2).astype(int)
    tab = isometric_timing(t, F, stim, rising=(10, 50, 90), relaxing=(90, 50, 20))
    t_peak = T_STIM + math.log(a / b) / (a - b)
    f_peak = float(twitch(m, np.array([t_peak]))[0][0])
    assert tab.time_stim_s == pytest.approx(T_STIM, abs=1e-15)   # the stimulus's own sample
    assert tab.force_stim_N == 0.0
    assert abs(tab.time_peak_s - t_peak) <= DT + 1e-15   # one of the two samples around the top
    # within one sample of the top: F''/F = -a b there, so F falls by a b dt^2/2 = 5e-8 at most
    assert tab.force_peak_N == pytest.approx(f_peak, rel=1e-7)
    g = lambda s, level: float(twitch(m, np.array([s]))[0][0]) - level  # noqa: E731
    for p in tab.rising:
        root = brentq(g, T_STIM, t_peak, args=(p.percent / 100 * tab.force_peak_N,), xtol=1e-14)
        assert root <= p.time_s < root + DT + 1e-12, p     # first sample above the level
    for p in tab.relaxing:
        root = brentq(g, t_peak, t[-1], args=(p.percent / 100 * tab.force_peak_N,), xtol=1e-14)
        assert root - DT - 1e-12 < p.time_s <= root, p     # last sample above the level


def test_a_level_not_relaxed_below_is_not_reached():
    t = np.linspace(0.0, 1.0, 101)
    F = np.minimum(t, 0.5) * 2.0              # rises to 1 at 0.5 s and holds
    tab = isometric_timing(t, F, t == 0.0, rising=(50,), relaxing=(50,))
    assert tab.relaxing[0].time_s is None and tab.relaxing[0].force_N is None
    assert tab.to_dict()["relaxing"] == [{"percent": 50.0, "time_s": None, "force_mN": None}]
    assert tab.rising[0].time_s == pytest.approx(0.26)   # first sample above 0.5: F(0.26) = 0.52


def test_json_in_mN():
    t = np.linspace(0.0, 1.0, 11)
    F = np.array([0, 1, 2, 3, 2, 1, 0, 0, 0, 0, 0], dtype=float)
    d = isometric_timing(t, F, t == 0.0, rising=(50,), relaxing=(50,)).to_dict()
    assert d["force_peak_mN"] == 3000.0 and d["time_peak_s"] == pytest.approx(0.3)
    assert d["rising"] == [{"percent": 50.0, "time_s": pytest.approx(0.2), "force_mN": 2000.0}]
    assert d["relaxing"] == [{"percent": 50.0, "time_s": pytest.approx(0.4), "force_mN": 2000.0}]


@pytest.mark.parametrize("kw, match", [
    (dict(rising=(0, 50)), "strictly between 0 and 100"),
    (dict(rising=(50, 100)), "strictly between 0 and 100"),
    (dict(rising=(90, 10)), "not strictly increasing"),
    (dict(relaxing=(50, 90)), "not strictly decreasing"),
    (dict(relaxing=(float("nan"),)), "strictly between"),
])
def test_bad_set_points_are_refused(kw, match):
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ParameterError, match=match):
        isometric_timing(t, np.sin(np.pi * t), t == 0.0, **kw)


def test_bad_records_are_refused():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ParameterError, match="one length"):
        isometric_timing(t, t[:-1], t == 0.0)
    with pytest.raises(ParameterError, match="no stimulus"):
        isometric_timing(t, t, np.zeros_like(t))
    with pytest.raises(ParameterError, match="no rise"):
        isometric_timing(t, -t, t == 0.0)

"""The lab's train rule and the work loop's train per cycle (rig.protocols.trains).

Golden values from the rule itself, by hand: floor(f*T) pulses at k/f.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig.errors import ParameterError
from rig.protocols.trains import cycle_offsets, cycle_train, pulse_count, train_times


@pytest.mark.parametrize("rate_hz, duration_s, pulses", [
    (275.0, 0.081, 22),     # the case: 275*0.081 = 22.275 -> 22 (k/f < T would give 23)
    (100.0, 0.1, 10),       # 10 exactly
    (100.0, 0.29, 29),      # 100*0.29 = 28.999999999999996 in floats: the slack's case
    (100.0, 0.07, 7),       # 7.000000000000001: a product just above the integer
    (30.0, 0.1, 3),
    (1.0, 0.5, 0),          # half a pulse is none
])
def test_pulse_count_is_floor_of_rate_times_duration(rate_hz, duration_s, pulses):
    assert pulse_count(rate_hz, duration_s) == pulses


def test_the_slack_matters_in_floats():
    # the plain floor gets 100 Hz for 0.29 s wrong: the rule must not be math.floor(f*T)
    assert math.floor(100.0 * 0.29) == 28
    assert pulse_count(100.0, 0.29) == 29


def test_train_times_at_k_over_f():
    t = train_times(275.0, 0.081)
    assert t.size == 22
    np.testing.assert_array_equal(t, np.arange(22) / 275.0)
    assert 22 / 275.0 < 0.081      # the 23rd pulse k/f < T is there, and the lab leaves it out
    np.testing.assert_array_equal(train_times(100.0, 0.03, start_s=0.5),
                                  0.5 + np.arange(3) / 100.0)


def test_cycle_offsets_from_offset_or_phase():
    f = 28.0
    by_phase = cycle_offsets(f, phase_pct=25.0, stim_rate_hz=300.0, pulses=4)
    by_offset = cycle_offsets(f, stim_offset_s=0.25 / f, stim_rate_hz=300.0, pulses=4)
    np.testing.assert_allclose(by_phase, 0.25 / f + np.arange(4) / 300.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(by_offset, by_phase, rtol=0, atol=1e-15)   # same numbers, round-off


def test_cycle_train_repeats_the_offsets_every_cycle():
    t = cycle_train(10.0, 3, [0.01, 0.02], t0=0.5)
    np.testing.assert_allclose(t, [0.51, 0.52, 0.61, 0.62, 0.71, 0.72], rtol=0, atol=1e-15)


@pytest.mark.parametrize("kw, match", [
    (dict(stim_offset_s=1 / 28.0, stim_rate_hz=300.0, pulses=1), "beyond the cycle"),
    (dict(stim_offset_s=-0.001, stim_rate_hz=300.0, pulses=1), "stim_offset_s = -0.001 s"),
    (dict(phase_pct=100.0, stim_rate_hz=300.0, pulses=1), "phase_pct = 100 %"),
    (dict(stim_rate_hz=300.0, pulses=1), "exactly one of"),
    (dict(phase_pct=10.0, stim_offset_s=0.0, stim_rate_hz=300.0, pulses=1), "exactly one of"),
    (dict(phase_pct=10.0, stim_rate_hz=0.0, pulses=1), "stim_rate_hz = 0 Hz"),
    (dict(phase_pct=10.0, stim_rate_hz=6e4, pulses=1), "step rate"),
    (dict(phase_pct=10.0, stim_rate_hz=300.0, pulses=0), "pulses = 0"),
    (dict(phase_pct=90.0, stim_rate_hz=300.0, pulses=4), "beyond the cycle"),
])
def test_bad_trains_are_refused(kw, match):
    with pytest.raises(ParameterError, match=match):
        cycle_offsets(28.0, **kw)

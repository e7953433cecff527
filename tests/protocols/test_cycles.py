"""workloopR's cycle selection (rig.protocols.cycles) on a synthetic sine with known samples.

The sine x = A sin(2 pi f (k - s0) / fs) from rest at sample s0, 400 samples a
cycle (fs = 10 kHz, f = 25 Hz), N whole cycles, then rest: its peaks are at
s0 + 100 + 400 n, its troughs at s0 + 300 + 400 n, it rises through L0 at
s0 + 400 n (exact on the sample grid, symmetric about each extremum, so the
zero-phase filter moves none of them). Only the first peak's start (the
onset) is spread earlier by the backward pass of the filter.
"""

from __future__ import annotations

import numpy as np
import pytest

from rig.errors import ParameterError
from rig.protocols.cycles import boundaries, find_peaks, gear_ratio_correct, lowpass, select_cycles

FS, F_HZ, S0, N, P = 1e4, 25.0, 100, 6, 400


def sine(n_rest_after=300):
    k = np.arange(S0 + N * P + n_rest_after)
    x = np.where((k >= S0) & (k <= S0 + N * P), 1e-3 * np.sin(2 * np.pi * F_HZ * (k - S0) / FS),
                 0.0)
    return k / FS, x


def test_peaks_and_troughs_on_their_samples():
    t, x = sine()
    c = select_cycles(t, x, cycle_frequency_hz=F_HZ, definition="p2p")
    assert c.peaks.tolist() == [S0 + 100 + P * n for n in range(N)]
    assert c.starts[1:].tolist() == [S0 + 300 + P * n for n in range(N - 1)]
    assert c.ends.tolist() == [S0 + 300 + P * n for n in range(N)]
    # the onset: the filter's backward pass (cutoff 250 Hz, ~1/(2 pi 250 Hz) = 6 samples a time
    # constant) lifts the rest before it; the run starts within 3 time constants (20 samples)
    assert S0 - 20 <= c.starts[0] <= S0


def test_the_three_definitions():
    t, x = sine()
    peaks = [S0 + 100 + P * n for n in range(N)]
    lo = select_cycles(t, x, cycle_frequency_hz=F_HZ, definition="lo")
    # L0 to L0: the onset's run start, the rising L0s of peaks 2..N-1, the last peak
    assert lo.bounds[1:, 0].tolist() == [S0 + P * n for n in range(1, N - 1)]
    assert lo.bounds[-1, 1] == peaks[-1]
    assert lo.total == N - 1
    p2p = select_cycles(t, x, cycle_frequency_hz=F_HZ, definition="p2p")
    assert p2p.bounds.tolist() == [[a, b] for a, b in zip(peaks[:-1], peaks[1:])]
    t2t = select_cycles(t, x, cycle_frequency_hz=F_HZ, definition="t2t")
    troughs = [S0 + 300 + P * n for n in range(N)]
    assert t2t.bounds[1:].tolist() == [[a, b] for a, b in zip(troughs[:-1], troughs[1:])]
    assert t2t.total == N


def test_keep_selects_by_number_and_refuses_a_missing_cycle():
    t, x = sine()
    c = select_cycles(t, x, cycle_frequency_hz=F_HZ, definition="p2p", keep=[2, 4])
    assert c.numbers.tolist() == [2, 4]
    assert c.bounds[:, 0].tolist() == [S0 + 100 + P, S0 + 100 + 3 * P]
    with pytest.raises(ParameterError, match="cycle 9"):
        select_cycles(t, x, cycle_frequency_hz=F_HZ, keep=[9])
    with pytest.raises(ParameterError, match="definition"):
        select_cycles(t, x, cycle_frequency_hz=F_HZ, definition="zz")


def test_no_sine_no_cycles():
    t = np.arange(2000) / FS
    with pytest.raises(ParameterError, match="no whole"):
        select_cycles(t, np.zeros(t.size), cycle_frequency_hz=F_HZ)


def test_find_peaks_needs_the_runs_and_a_flat_step_breaks_them():
    x = np.array([0, 1, 2, 3, 2, 1, 0, 1, 2, 2, 1, 0], dtype=float)
    peaks, starts, ends = find_peaks(x, 2)
    assert peaks.tolist() == [3] and starts.tolist() == [0] and ends.tolist() == [6]


def test_lowpass_is_r_filtfilt_on_a_constant_inside():
    # a zero-state filter of a constant rises from 0 at the start (the forward pass's
    # transient) and its end is pulled to 0 by the 6 padded zeros: R's filtfilt, not scipy's
    y = lowpass(np.ones(2000))
    assert abs(y[1000] - 1.0) < 1e-9          # unit DC gain: settled far from both edges
    assert y[0] < 0.9 and y[-1] < 0.9


def test_gear_ratio_scales_length_down_and_force_up():
    x, F = gear_ratio_correct([2.0, 4.0], [1.0, 3.0], 2.0)
    assert x.tolist() == [1.0, 2.0] and F.tolist() == [2.0, 6.0]
    with pytest.raises(ParameterError, match="gear_ratio"):
        gear_ratio_correct([1.0], [1.0], 0.0)


@pytest.mark.parametrize("start,peak,want", [(11, 16, 13), (12, 17, 15), (10, 16, 13)])
def test_lo_midpoint_is_workloopRs_rounding(start, peak, want):
    # workloopR: round((start + 1 + peak + 1) / 2) on R's 1-based rows, R rounding halves to
    # even (round(14.5) = 14, round(15.5) = 16); that row is our 0-based sample + 1
    b = boundaries([5, peak, 30], [0, start, 25], [start, 25, 35], "lo")
    assert b == [0, want, 30]


def test_reprs_are_short(tmp_path):
    from rig.io.ddf import write_ddf
    from rig.io.ddf_format import SineWave
    from rig.protocols.analyze import analyze
    t, x = sine()
    p = write_ddf(tmp_path / "s.ddf", sample_frequency_hz=FS, length_m=x, force_N=x * 1e3,
                  stimulus=np.zeros(x.size), protocol=(SineWave(0.0099, F_HZ, 1e-3, N),))
    res = analyze(p, keep_cycles=[2, 3])
    for r in (repr(res), repr(res.trials[0]), repr(res.trials[0].trial)):
        assert len(r) < 300 and "array" not in r, r
    assert "2 lo cycles of 25 Hz" in repr(res.trials[0])

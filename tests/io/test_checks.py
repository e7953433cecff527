"""The one time-uniformity rule of every reader (rig.io.checks), on files of each kind."""

import numpy as np
import pytest

from rig import Load, ParameterError
from rig.io.checks import TIME_UNIFORMITY, first_off_grid, sample_grid
from rig.io.inputs import load_inputs, read_lab_csv

INTERVAL = 1e-3     # s


def test_grid_through_the_end_samples():
    t = 12.5 + np.arange(101) * INTERVAL
    assert sample_grid(t) == (12.5, pytest.approx(INTERVAL, rel=1e-12))   # float sums


@pytest.mark.parametrize("k, shift, off", [
    (40, 0.5 * TIME_UNIFORMITY * INTERVAL, None),     # half the allowance: on the grid
    (40, 2.0 * TIME_UNIFORMITY * INTERVAL, 40),       # twice it: jitter
    (0, 2.0 * TIME_UNIFORMITY * INTERVAL, 0),         # the first sample counts too
])
def test_first_off_grid(k, shift, off):
    t = np.arange(100) * INTERVAL
    t[k] += shift
    assert first_off_grid(t, 0.0, INTERVAL) == off


def test_a_gap_or_a_drift_is_off_the_grid():
    t = np.arange(100) * INTERVAL
    gap = t + np.where(np.arange(100) >= 50, INTERVAL, 0.0)      # one sample missing
    start, interval = sample_grid(gap)
    assert first_off_grid(gap, start, interval) is not None
    # a clock 1e-5 fast from sample 50 on: the times drift off any one grid
    drift = t + np.where(np.arange(100) >= 50, (np.arange(100) - 50) * 1e-5 * INTERVAL, 0.0)
    start, interval = sample_grid(drift)
    assert first_off_grid(drift, start, interval) is not None


def _csv(path, t):
    with open(path, "w") as fh:
        fh.write("time_s,force_N,stimulus\n")
        fh.writelines(f"{x!r},0.0,{int(k == 3)}\n" for k, x in enumerate(t.tolist()))
    return path


def test_lab_csv_and_rig_file_share_the_rule(tmp_path):
    t = 7.0 + np.arange(100) * INTERVAL
    read_lab_csv(_csv(tmp_path / "ok.csv", t), ke=100.0)
    t[60] += 2.0 * TIME_UNIFORMITY * INTERVAL
    with pytest.raises(ParameterError, match=r"bad\.csv: time_s is not uniformly sampled: "
                                             r"row 61 .*within 1e-06 of a step"):
        read_lab_csv(_csv(tmp_path / "bad.csv", t), ke=100.0)


def _nwb(path, timestamps):
    import datetime
    import warnings

    import pynwb
    from pynwb.event import EventsTable, TimestampVectorData
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nwb = pynwb.NWBFile(session_description="lab", identifier=path.name,
                            session_start_time=datetime.datetime(2020, 1, 1,
                                                                 tzinfo=datetime.timezone.utc))
        nwb.add_acquisition(pynwb.TimeSeries(name="force", data=np.zeros(timestamps.size),
                                             unit="N", timestamps=timestamps))
        nwb.add_acquisition(EventsTable(name="stim", description="stimuli", columns=[
            TimestampVectorData(name="timestamp", description="s",
                                data=np.array([timestamps[5]]))]))
        with pynwb.NWBHDF5IO(str(path), "w") as io:
            io.write(nwb)
    return path


def test_nwb_timestamps_share_the_rule(tmp_path):
    pytest.importorskip("pynwb")
    t = 3.0 + np.arange(100) * INTERVAL
    r = load_inputs([_nwb(tmp_path / "ok.nwb", t)], ke=100.0)[0]
    assert r.interval_s == pytest.approx(INTERVAL, rel=1e-12)        # from the end samples
    np.testing.assert_allclose(r.stimulus_times_s, [5 * INTERVAL], rtol=1e-9)  # 3 s origin off
    t[60] += 2.0 * TIME_UNIFORMITY * INTERVAL
    with pytest.raises(ParameterError, match=r"bad\.nwb: force series 'force' is not uniformly "
                                             r"sampled: timestamp 60"):
        load_inputs([_nwb(tmp_path / "bad.nwb", t)], ke=100.0)
    assert Load(ke=100.0) == r.load

"""NWB recordings (extra [nwb]): written by rig twitch/response, read back and identified."""

import json

import numpy as np
import pytest

from rig import Load, Recording, preset
from rig.cli import main
from rig.workflows.experiments import response_condition
from rig.engines import simulate_one


@pytest.fixture(scope="module")
def rec():
    return simulate_one(response_condition(preset("plantaris"), Load.from_paper_units(ke=20),
                                           duration_s=4.0, seed=2))


@pytest.mark.slow
def test_round_trip_is_lossless(tmp_path, rec):
    back = Recording.load(rec.save(tmp_path / "r.nwb"))
    for c in ("time_s", "g_N", "f_N", "x_m", "x1_m", "active_N", "stimulus_counts"):
        assert np.array_equal(getattr(back, c), getattr(rec, c)), c
    assert np.array_equal(back.stimulus_times_s, rec.stimulus_times_s)
    assert back.load == rec.load and back.muscle == rec.muscle


@pytest.mark.slow
def test_response_format_nwb_then_identify_needs_no_load(tmp_path, capsys):
    assert main(["response", "--ke", "20", "--duration", "16", "--noise", "2%", "--format", "nwb",
                 "--out", str(tmp_path / "r"), "--quiet"]) == 0
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["response.json",
                                                                  "response.nwb", "response.png"]
    capsys.readouterr()
    assert main(["identify", str(tmp_path / "r" / "response.nwb"), "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    rec = d["per_recording"][0]
    assert rec["ke_g_per_mm"] == pytest.approx(20.0, rel=1e-12)     # from the file's meta
    # one elastic load: both rates and G0, not which rate is beta
    assert d["parameters"]["beta_per_s"]["value"] is None
    assert len(rec["rates_per_s"]) == 2


def _foreign(path, n_force=1, timestamps=None):
    import datetime
    import warnings

    import pynwb
    from pynwb.event import EventsTable, TimestampVectorData
    rng = np.random.default_rng(0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nwb = pynwb.NWBFile(session_description="lab", identifier="x",
                            session_start_time=datetime.datetime(2020, 1, 1,
                                                                 tzinfo=datetime.timezone.utc))
        for i in range(n_force):
            if timestamps is None:
                ts = pynwb.TimeSeries(name=f"force{i}", data=rng.normal(size=4000), unit="g",
                                      rate=1000.0)
            else:
                ts = pynwb.TimeSeries(name=f"force{i}", data=rng.normal(size=timestamps.size),
                                      unit="g", timestamps=timestamps)
            nwb.add_acquisition(ts)
        nwb.add_acquisition(EventsTable(name="stim", description="stimuli", columns=[
            TimestampVectorData(name="timestamp", description="s",
                                data=np.sort(rng.uniform(0, 3.9, 60)))]))
        with pynwb.NWBHDF5IO(str(path), "w") as io:
            io.write(nwb)
    return path


def test_foreign_nwb_needs_the_load_and_a_choice_of_series(tmp_path, capsys):
    one = _foreign(tmp_path / "one.nwb")
    assert main(["identify", str(one), "--quiet"]) == 2
    assert "one.nwb" in capsys.readouterr().err
    two = _foreign(tmp_path / "two.nwb", n_force=2)
    assert main(["identify", str(two), "--ke", "20", "--quiet"]) == 2
    assert "--force-series" in capsys.readouterr().err
    # with the load and the series named, the (noise-only) file is read: the fit may fail (1)
    # but the input is accepted (never 2)
    assert main(["identify", str(two), "--ke", "20", "--force-series", "force0",
                 "--quiet"]) in (0, 1)


def test_a_rig_reader_refuses_a_foreign_nwb(tmp_path):
    from rig.errors import ParameterError
    with pytest.raises(ParameterError, match="not a rig-written NWB file"):
        Recording.load(_foreign(tmp_path / "f.nwb"))


def test_a_dropped_timestamp_is_named_where_it_is(tmp_path, capsys):
    """A timestamp dropped at 3000 is named there, not near the start (a grid fitted
    through the first and last samples tilts, and its first sample off is the second)."""
    t = np.delete(np.arange(5000) * 1e-3, 3000)
    path = _foreign(tmp_path / "gap.nwb", timestamps=t)
    assert main(["identify", str(path), "--ke", "20", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "gap.nwb" in err and "timestamp 3000 breaks the steps" in err, err

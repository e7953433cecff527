"""Reading recordings for rig identify: lab CSV, TOML manifests, rig files, bad inputs."""

import math

import numpy as np
import pytest

from rig import Load, Muscle, ParameterError
from rig.model import units
from rig.identify import load_inputs, synthetic_recording
from rig.io.inputs import read_lab_csv

from conftest import write_lab_csv

MUSCLE = Muscle.from_paper_units(ki=380, kp=103, B=6.4, C=999, beta=13.08)


@pytest.fixture(scope="module")
def rec():
    return synthetic_recording(MUSCLE, Load.from_paper_units(ke=66), duration_s=4.0, seed=1,
                               noise_fraction=0.01)


def test_lab_csv_round_trip(tmp_path, rec):
    p = write_lab_csv(tmp_path / "a.csv", rec, fmt="%.12g")
    r = load_inputs([p], ke=units.stiffness_to_si(66))[0]
    assert r.source == "lab-csv" and r.n_samples == rec.n_samples
    assert r.interval_s == pytest.approx(1e-3, rel=1e-9)            # times written with %.9f
    np.testing.assert_allclose(r.force_N, rec.force_N, rtol=1e-11)   # %.12g
    # stimuli sit on samples: their times are whole multiples of the interval (float error)
    np.testing.assert_allclose(r.stimulus_times_s, rec.stimulus_times_s, atol=1e-9)
    assert r.load.ke == pytest.approx(units.stiffness_to_si(66)) and r.load.M == 0.0


def test_lab_csv_in_grams(tmp_path, rec):
    p = write_lab_csv(tmp_path / "g.csv", rec, grams=True, fmt="%.12g")
    r = read_lab_csv(p, ke=math.inf)
    np.testing.assert_allclose(r.force_N, rec.force_N, rtol=1e-11)   # g weight -> N
    assert r.load.is_isometric


def test_manifest_paths_and_values(tmp_path, rec):
    sub = tmp_path / "data"
    sub.mkdir()
    write_lab_csv(sub / "ke66.csv", rec)
    write_lab_csv(sub / "iso.csv", rec)
    write_lab_csv(sub / "mass.csv", rec)
    (tmp_path / "exp.toml").write_text(
        '[[recording]]\nfile = "data/ke66.csv"\nke = "647.24N/m"\n\n'
        '[[recording]]\nfile = "data/iso.csv"\nke = "inf"\n\n'
        '[[recording]]\nfile = "data/mass.csv"\nke = 66\nM = "300"\nD = 0.5\n')
    rs = load_inputs([tmp_path / "exp.toml"])
    assert [r.load.ke for r in rs][:1] == [pytest.approx(647.24)]          # SI suffix
    assert rs[1].load.is_isometric
    assert rs[2].load.ke == pytest.approx(units.stiffness_to_si(66))       # bare: g/mm
    assert rs[2].load.M == pytest.approx(0.3)                              # grams of mass
    assert rs[2].load.D == pytest.approx(units.viscosity_to_si(0.5))


def test_rig_file_carries_its_load(tmp_path):
    from rig.io.recording import Recording
    from rig.engines import Condition, simulate
    from rig.model.stimulus import poisson_train
    cond = Condition(MUSCLE, Load.from_paper_units(ke=30), poisson_train(20.0, 1.0, seed=2),
                     average_steps=50)
    r = simulate([cond])[0]
    r.save(tmp_path / "r.npz")
    r.save(tmp_path / "r.csv")
    a, b = load_inputs([tmp_path / "r.npz", tmp_path / "r.csv"])
    for x in (a, b):
        assert x.source == "rig" and x.load.ke == pytest.approx(units.stiffness_to_si(30))
        assert x.average_steps == 50 and x.step_s == pytest.approx(2e-5)
        np.testing.assert_allclose(x.force_N, r.g_N, rtol=1e-15)   # %.17g or binary: exact
    with pytest.raises(ParameterError, match="r.npz.*own load"):
        load_inputs([tmp_path / "r.npz"], ke=units.stiffness_to_si(66))
    Recording.load(tmp_path / "r.npz")       # the file is untouched


def _lab(tmp_path, text, name="x.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD_HEADER = "time_s,force_N,stimulus\n"


def _rows(n=100, dt=1e-3, stim_at=(5,), bad=None):
    rows = []
    for k in range(n):
        t = k * dt
        f = 0.1 * k
        if bad == "gap" and k >= 50:
            t += dt
        if bad == "jitter" and k == 40:
            t += 1e-3 * dt
        if bad == "nan" and k == 30:
            f = float("nan")
        rows.append(f"{t:.9f},{f},{1 if k in stim_at else 0}\n")
    return "".join(rows)


@pytest.mark.parametrize("text, match", [
    ("", "is empty"),
    (GOOD_HEADER, "header but no samples"),
    ("time_s,force,stimulus\n" + _rows(), "columns"),
    ("time_s,force_N\n" + _rows(), "columns"),
    (GOOD_HEADER + _rows(bad="gap"), "not uniformly sampled"),
    (GOOD_HEADER + _rows(bad="jitter"), "not uniformly sampled"),
    (GOOD_HEADER + _rows(bad="nan"), "NaN"),
    (GOOD_HEADER + _rows(stim_at=()), "no stimuli"),
    (GOOD_HEADER + _rows().replace(",1\n", ",0.5\n", 1), "whole numbers"),
    (GOOD_HEADER + _rows().replace("0.1,0", "abc,0", 1), "not a number"),
    (GOOD_HEADER + _rows(n=10), "at least"),
])
def test_bad_lab_csv(tmp_path, text, match):
    p = _lab(tmp_path, text)
    with pytest.raises(ParameterError, match=match) as exc:
        load_inputs([p], ke=100.0)
    msg = str(exc.value)
    assert str(p) in msg and "\n" not in msg                 # one line naming the file


def test_lab_csv_without_ke(tmp_path):
    p = _lab(tmp_path, GOOD_HEADER + _rows())
    with pytest.raises(ParameterError, match=r"x\.csv.*carries no load; give ke"):
        load_inputs([p])


@pytest.mark.parametrize("ke, match", [(-5.0, "bad load"), (0.0, "no transducer force"),
                                       (float("nan"), "bad load")])
def test_bad_load(tmp_path, ke, match):
    p = _lab(tmp_path, GOOD_HEADER + _rows())
    with pytest.raises(ParameterError, match=match):
        load_inputs([p], ke=ke)


@pytest.mark.parametrize("toml, match", [
    ("[[recording]\nfile = 1", "not valid TOML"),
    ("title = 'x'\n", "unknown top-level"),
    ("[[recording]]\nke = 20\n", "needs file"),
    ("[[recording]]\nfile = 'x.csv'\nke = 'stiff'\n", "not a number"),
    ("[[recording]]\nfile = 'x.csv'\nke = '20kg'\n", "unknown unit"),
    ("[[recording]]\nfile = 'x.csv'\nke = -20\n", "bad load"),
    ("[[recording]]\nfile = 'missing.csv'\nke = 20\n", "missing.csv: does not exist"),
    ("[[recording]]\nfile = 'x.csv'\nk_e = 20\n", "unknown keys"),
    ("[[recording]]\nfile = 'x.csv'\n", "carries no load"),
])
def test_bad_manifest(tmp_path, toml, match):
    _lab(tmp_path, GOOD_HEADER + _rows())
    m = tmp_path / "m.toml"
    m.write_text(toml)
    with pytest.raises(ParameterError, match=match):
        load_inputs([m])


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(ParameterError, match="nope.csv: does not exist"):
        load_inputs([tmp_path / "nope.csv"], ke=1.0)
    with pytest.raises(ParameterError, match="nope.toml: does not exist"):
        load_inputs([tmp_path / "nope.toml"])
    p = _lab(tmp_path, "x", "x.dat")
    with pytest.raises(ParameterError, match="unknown format"):
        load_inputs([p], ke=1.0)
    with pytest.raises(ParameterError, match="no input"):
        load_inputs([])
    (tmp_path / "d.csv").mkdir()
    with pytest.raises(ParameterError, match="folder"):
        load_inputs([tmp_path / "d.csv"], ke=1.0)


@pytest.mark.slow
def test_nwb_without_the_extra_or_unreadable(tmp_path):
    """Without pynwb an NWB input is a clear error naming the extra; with it, garbage is."""
    p = _lab(tmp_path, "not hdf5", "f.nwb")
    try:
        import pynwb  # noqa: F401
    except ImportError:
        with pytest.raises(ParameterError, match=r"f\.nwb.*\[nwb\]"):
            load_inputs([p], ke=1.0)
        return
    with pytest.raises(ParameterError, match=r"f\.nwb.*not a readable NWB"):
        load_inputs([p], ke=1.0)


def _write_nwb(path, rec, *, notes="", extra_series=False, start=2.0, force_name="force"):
    import datetime
    import warnings
    warnings.filterwarnings("ignore")
    import pynwb
    from pynwb.event import EventsTable
    nwb = pynwb.NWBFile(session_description="identify test", identifier=path.name,
                        session_start_time=datetime.datetime(2026, 1, 1,
                                                             tzinfo=datetime.timezone.utc),
                        notes=notes or None)
    nwb.add_acquisition(pynwb.TimeSeries(name=force_name, data=rec.force_N, unit="N",
                                         rate=1 / rec.interval_s, starting_time=start))
    if extra_series:
        nwb.add_acquisition(pynwb.TimeSeries(name="emg", data=rec.force_N, unit="N",
                                             rate=1 / rec.interval_s, starting_time=start))
    ev = EventsTable(name="stimuli", description="stimulus times")
    for t in rec.stimulus_times_s:
        ev.add_row(timestamp=t + start)
    nwb.add_acquisition(ev)
    with pynwb.NWBHDF5IO(str(path), "w") as io:
        io.write(nwb)
    return path


def test_nwb_foreign_and_rig_written(tmp_path, rec):
    pytest.importorskip("pynwb")
    import json
    p = _write_nwb(tmp_path / "lab.nwb", rec)
    with pytest.raises(ParameterError, match="carries no load"):
        load_inputs([p])
    r = load_inputs([p], ke=units.stiffness_to_si(66))[0]
    np.testing.assert_array_equal(r.force_N, rec.force_N)
    # timestamps stored as float64 with a 2 s origin, subtracted again: round-off only
    np.testing.assert_allclose(r.stimulus_times_s, rec.stimulus_times_s, atol=1e-12)
    assert r.interval_s == pytest.approx(rec.interval_s, rel=1e-12)      # 1/rate: round-off
    meta = {"load_si": {"ke": None, "M": 0.0, "D": 0.0}, "muscle_si": MUSCLE.to_si(),
            "dt_s": 1e-3, "average_steps": 1}
    q = _write_nwb(tmp_path / "rig.nwb", rec, notes="rig-meta: " + json.dumps(meta),
                   extra_series=True, force_name="g_N")
    r2 = load_inputs([q])[0]                 # a rig file: its load, its g_N series
    assert r2.load.is_isometric and r2.truth == MUSCLE
    np.testing.assert_array_equal(r2.force_N, rec.force_N)
    two = _write_nwb(tmp_path / "two.nwb", rec, extra_series=True)
    with pytest.raises(ParameterError, match="several force series.*with force_series"):
        load_inputs([two], ke=1000.0)
    r3 = load_inputs([two], ke=1000.0, force_series="force")[0]
    assert r3.n_samples == rec.n_samples
    with pytest.raises(ParameterError, match="no force series named 'x'"):
        load_inputs([two], ke=1000.0, force_series="x")

"""A lab's CSV read right or refused by name (issue 13, section 5): clocks, text, stimuli."""

import os
import threading
from decimal import Decimal

import numpy as np
import pytest

from rig import Load, Muscle, ParameterError
from rig.identify import identify, synthetic_recording
from rig.io.checks import COARSE_CLOCK_S, TIME_UNIFORMITY
from rig.io.inputs import load_inputs, read_lab_csv
from rig.model import units
from rig.theory.sampled import StimulusLayout, muscle_state_space, simulate

MUSCLE = Muscle.from_paper_units(ki=380, kp=103, B=6.4, C=999, beta=13.08)   # Table 1
LOAD = Load.from_paper_units(ke=66)
KE = LOAD.ke


def write_csv(path, force, interval, *, counts=None, events=None, t0="0", time_scale=1,
              bom=False, head=None, digits=9):
    """A lab CSV written as text: times ``t0 + k * interval`` as exact decimals.

    ``counts`` fills a ``stimulus`` column; ``events`` (s from the first
    sample) a ``stimulus_time_s`` column, one time per row from the top, the
    other cells empty; ``time_scale`` 1000 writes milliseconds.
    """
    n = len(force)
    step, origin = Decimal(repr(interval)) * time_scale, Decimal(t0)
    cols = head or ["time_s", "force_N"] + (["stimulus"] if counts is not None else []) + (
        ["stimulus_time_s"] if events is not None else [])
    rows = []
    for k in range(n):
        r = [f"{origin + k * step:.{digits}f}", f"{force[k]:.12g}"]
        if counts is not None:
            r.append(str(int(counts[k])))
        if events is not None:
            r.append(f"{origin + Decimal(repr(float(events[k]))) * time_scale:.{digits}f}"
                     if k < len(events) else "")
        rows.append(",".join(r))
    text = ",".join(cols) + "\n" + "\n".join(rows) + "\n"
    path.write_text(("\ufeff" if bom else "") + text, encoding="utf-8")
    return path


def counts_of(rec):
    return np.bincount(np.round(rec.stimulus_times_s / rec.interval_s).astype(int),
                       minlength=rec.n_samples)[:rec.n_samples]


@pytest.fixture(scope="module")
def rec():
    return synthetic_recording(MUSCLE, LOAD, duration_s=4.0, seed=3, noise_fraction=0.02)


def test_a_clock_in_milliseconds_is_refused_naming_the_cause(tmp_path, rec):
    p = write_csv(tmp_path / "ms.csv", rec.force_N, rec.interval_s, counts=counts_of(rec),
                  time_scale=1000)
    with pytest.raises(ParameterError, match=r"ms\.csv: time_s gives a sample interval of 1 s "
                                             r".*allowed: <= 10 ms.*milliseconds"):
        read_lab_csv(p, ke=KE)


def test_epoch_timestamps_keep_the_full_time_rule(tmp_path, rec):
    """At 1.7e9 s float64 is 2.4e-7 s coarse; the decimals, origin subtracted exactly, are not."""
    t0 = "1712345678.000000000"
    r = read_lab_csv(write_csv(tmp_path / "epoch.csv", rec.force_N, rec.interval_s,
                               counts=counts_of(rec), t0=t0), ke=KE)
    assert r.interval_s == pytest.approx(1e-3, rel=1e-12)       # 9 decimals of 1 ms: exact
    assert r.meta["time_origin_s"] == pytest.approx(float(t0), rel=1e-15)
    np.testing.assert_allclose(r.stimulus_times_s, rec.stimulus_times_s, atol=1e-12)
    # a 1 us jitter (1e-3 of the interval, 1000x the allowed 1e-6) at row 401 is refused
    lines = (tmp_path / "epoch.csv").read_text().splitlines()
    lines[401] = lines[401].replace(".400000000,", ".400001000,", 1)
    (tmp_path / "jitter.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ParameterError, match=r"jitter\.csv: time_s is not uniformly sampled: "
                                             r"row 401 is at 1712345678\.400001000 s"):
        read_lab_csv(tmp_path / "jitter.csv", ke=KE)
    assert 1e-6 > TIME_UNIFORMITY * 1e-3                         # the jitter is over the rule


def test_a_byte_order_mark_is_read(tmp_path, rec):
    p = write_csv(tmp_path / "bom.csv", rec.force_N, rec.interval_s, counts=counts_of(rec),
                  bom=True)
    assert p.read_bytes()[:3] == b"\xef\xbb\xbf"
    r = load_inputs([p], ke=KE)[0]
    np.testing.assert_allclose(r.force_N, rec.force_N, rtol=1e-11)          # %.12g


@pytest.mark.parametrize("cell, match", [
    ("1_0", r"row 3 \(line 4\): force_N = '1_0' is not a number"),     # float() takes it
    ("0x10", r"row 3 \(line 4\): force_N = '0x10' is not a number"),
    ("", r"row 3 \(line 4\): force_N = '' is empty \(a missing field\)"),
])
def test_a_cell_must_be_a_plain_number(tmp_path, rec, cell, match):
    p = write_csv(tmp_path / "x.csv", rec.force_N, rec.interval_s, counts=counts_of(rec))
    lines = p.read_text().splitlines()
    t, _, s = lines[3].split(",")
    lines[3] = f"{t},{cell},{s}"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ParameterError, match=match):
        read_lab_csv(p, ke=KE)


def test_a_row_with_a_missing_field_is_named(tmp_path, rec):
    p = write_csv(tmp_path / "x.csv", rec.force_N, rec.interval_s, counts=counts_of(rec))
    lines = p.read_text().splitlines()
    lines[57] = lines[57].rsplit(",", 1)[0]                    # the stimulus cell cut off
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ParameterError, match=r"x\.csv: row 57 \(line 58\) has 2 fields; every "
                                             r"row needs 3 \(time_s,force_N,stimulus\)"):
        load_inputs([p], ke=KE)


def _unblock(path):
    """Open a FIFO for writing (non-blocking) so that a reader blocked on it returns."""
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
    except OSError:
        pass


@pytest.mark.parametrize("name", ["pipe.csv", "pipe.npz", "pipe.toml", "pipe.nwb"])
def test_a_fifo_is_refused_not_waited_on(tmp_path, name):
    p = tmp_path / name
    os.mkfifo(p)
    got = {}

    def read():
        try:
            load_inputs([p], ke=KE)
        except Exception as exc:  # noqa: BLE001 - the test reports what it got
            got["exc"] = exc

    th = threading.Thread(target=read, daemon=True)
    th.start()
    th.join(20.0)                      # a refusal takes milliseconds; 20 s: a loaded machine
    if th.is_alive():
        _unblock(p)
        th.join(5.0)
        pytest.fail(f"load_inputs blocked on the FIFO {name}")
    assert isinstance(got.get("exc"), ParameterError), got
    assert str(got["exc"]) .startswith(f"{p}: is a FIFO (named pipe), not a regular file")


def _off_grid(fs, seed, duration=8.0, rate=20.0):
    """Force at ``fs`` Hz from stimuli at exact times between samples (the exact model)."""
    rng = np.random.default_rng(seed)
    dt, sub = 1.0 / fs, 1024
    n = int(round(duration * fs))
    times = np.sort(rng.uniform(0.0, duration, rng.poisson(rate * duration)))
    pos = np.round(times / (dt / sub)).astype(np.int64)
    y = simulate(muscle_state_space(MUSCLE, LOAD), StimulusLayout(n, dt, sub, pos), 0.0)
    y = y + 0.01 * np.std(y) * rng.standard_normal(n)
    return y, dt, pos * (dt / sub)


def test_exact_stimulus_times_as_a_column_reach_the_layout(tmp_path):
    y, dt, times = _off_grid(500.0, 1)
    p = write_csv(tmp_path / "ev.csv", y, dt, events=times, t0="1712345678.5")
    r = read_lab_csv(p, ke=KE)
    # written with 9 decimals on an epoch clock, read as decimals: to 0.5 ns
    np.testing.assert_allclose(r.stimulus_times_s, times, atol=5.1e-10)
    assert r.warnings == () and r.meta["stimulus_times"] == "exact"
    layout, err = r.layout()
    # between samples: placed on a 64-step sub-grid, within half a sub-step (15.6 us at 2 ms)
    assert layout.sub == 64 and err <= dt / 128 * (1 + 1e-9)


def test_exact_stimulus_times_from_an_events_file_named_in_the_manifest(tmp_path):
    y, dt, times = _off_grid(500.0, 2)
    write_csv(tmp_path / "rec.csv", y, dt, t0="100.25")
    (tmp_path / "rec_events.csv").write_text(
        "# stimulus times on the clock of rec.csv\nstimulus_time_s\n"
        + "".join(f"{100.25 + t:.9f}\n" for t in times))
    (tmp_path / "m.toml").write_text('[[recording]]\nfile = "rec.csv"\nke = 66\n'
                                     'stimulus_events_file = "rec_events.csv"\n')
    r = load_inputs([tmp_path / "m.toml"])[0]
    np.testing.assert_allclose(r.stimulus_times_s, times, atol=5.1e-10)     # 9 decimals
    with pytest.raises(ParameterError, match=r"rec\.csv: has the columns 'time_s,force_N'"):
        load_inputs([tmp_path / "rec.csv"], ke=KE)          # no stimuli without the file


@pytest.mark.parametrize("fs, warned", [(500.0, True), (1000.0, True), (2000.0, False)])
def test_stimuli_counted_on_a_coarse_clock_are_warned_about(tmp_path, fs, warned):
    # 1 kHz warns too: counts on its samples covered 11 of 30 (docs/identify.md)
    y, dt, times = _off_grid(fs, 3, duration=2.0)
    counts = np.bincount(np.round(times / dt).astype(int), minlength=y.size)[:y.size]
    r = read_lab_csv(write_csv(tmp_path / "c.csv", y, dt, counts=counts), ke=KE)
    assert bool(r.warnings) is warned and (dt >= COARSE_CLOCK_S) is warned
    if warned:
        assert f"counted on samples {dt * 1e3:g} ms apart" in r.warnings[0]
        assert "stimulus_time_s" in r.warnings[0] and "\n" not in r.warnings[0]
    if fs == 500.0:                  # the warning reaches identify's messages (one clock)
        res = identify([r, synthetic_recording(MUSCLE, Load.isometric(), duration_s=2.0,
                                               fs_hz=fs, seed=4, noise_fraction=0.01)])
        assert res.diagnostics["messages"][0] == r.warnings[0]   # in identify's messages


@pytest.mark.parametrize("change, match", [
    (lambda t: t * 1000.0, "do not overlap the force"),          # event times in ms
    (lambda t: t + 5000.0, "do not overlap the force"),          # another clock's origin
])
def test_exact_times_that_miss_the_force_are_refused(tmp_path, change, match):
    y, dt, times = _off_grid(500.0, 5)
    p = write_csv(tmp_path / "ev.csv", y, dt, events=change(times))
    with pytest.raises(ParameterError, match=match):
        read_lab_csv(p, ke=KE)


def test_counts_and_times_together_are_refused(tmp_path):
    y, dt, times = _off_grid(500.0, 6, duration=1.0)
    counts = np.zeros(y.size, dtype=int)
    p = write_csv(tmp_path / "both.csv", y, dt, counts=counts, events=times)
    with pytest.raises(ParameterError, match="has the columns 'time_s,force_N,stimulus,"
                                             "stimulus_time_s'"):
        read_lab_csv(p, ke=KE)


def test_grams_and_exact_times_together(tmp_path):
    y, dt, times = _off_grid(1000.0, 7, duration=1.0)
    p = write_csv(tmp_path / "g.csv", units.force_from_si(y), dt, events=times,
                  head=["time_s", "force_g", "stimulus_time_s"])
    r = read_lab_csv(p, ke=KE)
    np.testing.assert_allclose(r.force_N, y, rtol=1e-11)                    # %.12g of grams

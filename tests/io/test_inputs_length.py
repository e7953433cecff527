"""Readers of lever recordings: a length channel from lab CSVs, .ddf trials, rig files, manifests.

Golden values: the arrays written (the files are written here, by the rig's own
writers or as text), and the true parameters behind them.
"""

import math

import numpy as np
import pytest

import rig
from rig.errors import ParameterError
from rig.io.ddf import write_ddf
from rig.io.inputs import load_inputs
from rig.theory.lever import force_imposed

PLANTARIS = rig.preset("plantaris")


def _lever(fs=2000.0, n=1000, seed=0, stim_on_samples=True, rate=20.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    x = 1e-4 * np.sin(2 * np.pi * 5 * t) + 4e-5 * np.sin(2 * np.pi * 37 * t + 1)
    k = np.sort(rng.choice(n, int(rate * n / fs), replace=False))
    stim = k / fs if stim_on_samples else k / fs + 0.3 / fs
    f = force_imposed(PLANTARIS, t, x, stim) + 0.01
    return t, x, f, stim, k


def _csv(path, t, f, x, *, length_col="length_mm", counts=None, scale=1e3):
    lines = ["# a lever's export", f"time_s,force_N,{length_col}"
             + ("" if counts is None else ",stimulus")]
    for i in range(t.size):
        row = f"{t[i] + 3.0:.9f},{f[i]:.12g},{x[i] * scale + 1.5:.12g}"
        if counts is not None:
            row += f",{int(counts[i])}"
        lines.append(row)
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("column,scale", [("length_mm", 1e3), ("length_m", 1.0)])
def test_lab_csv_length_column(tmp_path, column, scale):
    t, x, f, stim, k = _lever()
    counts = np.bincount(k, minlength=t.size)
    rec = load_inputs([_csv(tmp_path / "lever.csv", t, f, x, length_col=column,
                            counts=counts, scale=scale)])[0]
    assert rec.is_lever and rec.load.is_isometric
    # the first sample's length is the rest: the channel from it (written to 12 digits)
    assert np.allclose(rec.length_m, x - x[0], atol=1e-12 * max(1.0, 1.5 / scale) * 10)
    assert rec.meta["length_origin_m"] == pytest.approx((x[0] * scale + 1.5) / scale)
    assert np.allclose(rec.stimulus_times_s, stim, atol=1e-9)


def test_lab_csv_length_without_stimulus_column_is_passive(tmp_path):
    t, x, f, _, _ = _lever()
    rec = load_inputs([_csv(tmp_path / "passive.csv", t, f, x)])[0]
    assert rec.is_lever and rec.stimulus_times_s.size == 0


def test_lab_csv_length_refusals(tmp_path):
    t, x, f, _, _ = _lever()
    p = _csv(tmp_path / "passive.csv", t, f, x)
    with pytest.raises(ParameterError, match="contradicts"):
        load_inputs([p], ke=100.0)
    text = p.read_text().replace("time_s,force_N,length_mm", "time_s,force_N,length_mm,length_m")
    q = tmp_path / "two.csv"
    q.write_text("\n".join(ln + (",0" if i > 1 else "") for i, ln in
                           enumerate(text.splitlines())) + "\n")
    with pytest.raises(ParameterError, match="at most one length column"):
        load_inputs([q])
    lines = p.read_text().splitlines()
    lines[5] = lines[5].rsplit(",", 1)[0] + ",nan"
    r = tmp_path / "nan.csv"
    r.write_text("\n".join(lines) + "\n")
    with pytest.raises(ParameterError, match="length_mm has a NaN or infinite sample"):
        load_inputs([r])


@pytest.mark.slow
def test_ddf_trial_read_and_identified(tmp_path):
    fs, n = 10000.0, 20000
    rng = np.random.default_rng(3)
    t = np.arange(n) / fs
    x = 2e-4 * (np.sin(2 * np.pi * 3 * t) + np.sin(2 * np.pi * 17 * t + 2)
                + np.sin(2 * np.pi * 41 * t + 1)) / 3
    x -= x[0]                   # a lab's file: the muscle rests at its first sample's length
    onsets = np.sort(rng.choice(np.arange(10, n - 10, 8), 30, replace=False))
    stim_col = np.zeros(n, dtype=int)
    stim_col[onsets] = 1
    stim_col[onsets + 1] = 1                  # 0.2 ms pulses: two samples high, one stimulus
    clean = force_imposed(PLANTARIS, t, x, onsets / fs)
    f = clean + 0.02 * np.std(clean) * rng.standard_normal(n) + 0.03
    path = write_ddf(tmp_path / "trial.ddf", sample_frequency_hz=fs, length_m=x + 1e-3,
                     force_N=f, stimulus=stim_col)
    rec = load_inputs([path])[0]
    assert rec.source == "ddf" and rec.is_lever
    assert np.allclose(rec.stimulus_times_s, onsets / fs)
    res = rig.identify([rec])
    assert res.ok
    for name in ("ki", "kp", "B", "C", "beta"):
        est = res.parameters[name]
        lo, hi = est.ci95
        sd = math.log(hi / lo) / (2 * 1.96)
        # within 4 sd of the truth (p < 1e-4 each for an honest interval; the file's
        # 6-decimal volts add a quantisation far below the 2 % noise)
        assert abs(math.log(est.value / getattr(PLANTARIS, name))) <= 4 * sd, name


@pytest.mark.slow
def test_rig_lever_file_and_manifest_mix(tmp_path):
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    run = impedance(PLANTARIS, rms_m=1e-4, band_hz=(2.0, 40.0), duration_s=2.0, seed=2,
                    rate_hz=10.0, period_s=0.5, dt=1e-4)
    rec = lever_recordings("impedance", run, PLANTARIS, "npz")["protocol.npz"]
    path = rec.save(tmp_path / "lever.npz")
    got = load_inputs([path])[0]
    assert got.is_lever and np.array_equal(got.length_m, rec.x_m)
    spring = rig.identify.synthetic_recording(PLANTARIS, rig.Load.from_paper_units(ke=30),
                                              duration_s=2, seed=0, noise_fraction=0.05)
    sim = rig.simulate(rig.Condition(PLANTARIS, rig.Load.from_paper_units(ke=30),
                                     rig.poisson_train(20.0, 2.0, seed=1), average_steps=50),
                       engine="lti")
    sp = sim.save(tmp_path / "spring.npz")
    (tmp_path / "m.toml").write_text('[[recording]]\nfile = "lever.npz"\n\n'
                                     '[[recording]]\nfile = "spring.npz"\n')
    both = load_inputs([tmp_path / "m.toml"])
    assert [r.is_lever for r in both] == [True, False]
    assert spring is not None and sp.exists()
    res = rig.identify(both)               # one joint fit: the lever's and the spring's
    assert res.ok
    for name in ("ki", "kp", "B", "C", "beta"):
        # both noise-free, each by its own stepped model (lever map, lti): round-off
        assert res.parameters[name].value == pytest.approx(getattr(PLANTARIS, name),
                                                           rel=1e-8)


@pytest.mark.slow
def test_a_rig_written_ddf_is_read_as_the_rig_run_it_holds(tmp_path):
    """A .ddf the rig wrote (its rig-meta line) is the rig's stepped run: identify fits the
    lever's exact map of it, not the lab's continuous model, which the engine's step error
    (alpha_iso dt/2 ~ 7e-4 of the force here) would bias beyond 2 %-noise intervals."""
    from rig.output.protocol_recordings import lever_recordings
    from rig.protocols.impedance import impedance
    run = impedance(PLANTARIS, rms_m=1e-4, band_hz=(2.0, 40.0), duration_s=2.0, seed=2,
                    rate_hz=10.0, period_s=0.5)
    rec = lever_recordings("impedance", run, PLANTARIS, "ddf")["protocol.ddf"]
    path = rec.save(tmp_path / "lever.ddf")
    got = load_inputs([path])[0]
    assert got.is_lever and got.source == "rig"
    assert got.truth == PLANTARIS               # the rig's meta came back: a rig run
    # the length channel is the run's own, within the file's printed 1e-6 V resolution
    # (0.5e-6 V times the channel's scale, at most 1.25e-7 of its peak: docs/files.md)
    assert np.max(np.abs(got.length_m - rec.x_m)) <= 1.25e-7 * np.max(np.abs(rec.x_m))


def test_dmcs_all_zero_stop_row_is_left_out(tmp_path):
    """DMC ends a trial with a row of 0 V on every channel (workloopR's files all do): read
    as data it is a step of the length to 0 mm; the reader leaves it out."""
    fs, n = 2000.0, 400
    t = np.arange(n) / fs
    x = 1e-3 + 1e-4 * np.sin(2 * np.pi * 5 * t)            # the lever near L0 = 1 mm
    f = 0.3 + force_imposed(PLANTARIS, t, x - x[0], [0.05])
    stim = (np.abs(t - 0.05) < 0.25 / fs).astype(int)
    x[-1] = f[-1] = 0.0                                     # the Stop row: 0 V everywhere
    path = write_ddf(tmp_path / "trial.ddf", sample_frequency_hz=fs, length_m=x, force_N=f,
                     stimulus=stim)
    rec = load_inputs([path])[0]
    assert rec.n_samples == n - 1 and rec.meta["stop_row_dropped"] is True
    assert np.max(np.abs(rec.length_m)) <= 2.1e-4          # no 1 mm step at the end
    path2 = write_ddf(tmp_path / "kept.ddf", sample_frequency_hz=fs, length_m=x + 1e-4,
                      force_N=f + 0.1, stimulus=stim)       # a last row of data is kept
    assert load_inputs([path2])[0].n_samples == n

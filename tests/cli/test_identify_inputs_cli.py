"""``rig identify`` on inputs it must refuse or read right (issue 13): exit 2 with one line,
warnings on stderr and in the JSON, and the --out lock taken before any input is read."""

import fcntl
import json
import os
import shutil

import numpy as np
import pytest

from rig import Load, Muscle, Recording
from rig.cli import main
from rig.cli.output import LOCK_NAME
from rig.identify import synthetic_recording

MUSCLE = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)


def lab_csv(path, rec, *, time_scale=1.0):
    counts = np.bincount(np.round(rec.stimulus_times_s / rec.interval_s).astype(int),
                         minlength=rec.n_samples)[:rec.n_samples]
    path.write_text("time_s,force_N,stimulus\n" + "".join(
        f"{k * rec.interval_s * time_scale:.9f},{f:.12g},{c}\n"
        for k, (f, c) in enumerate(zip(rec.force_N, counts))))
    return path


def rig_file(path, rec):
    """A rig NPZ/CSV holding a synthetic recording (1 step per sample)."""
    n, dt = rec.n_samples, rec.interval_s
    steps = np.round(rec.stimulus_times_s / dt).astype(np.int64)
    z = np.zeros(n)
    return Recording(time_s=np.arange(n) * dt, g_N=rec.force_N, f_N=z, x_m=z, x1_m=z,
                     active_N=z, stimulus_counts=np.bincount(steps, minlength=n)[:n],
                     stimulus_times_s=steps * dt, muscle=MUSCLE, load=rec.load,
                     meta={"dt_s": dt, "sample_interval_s": dt, "average_steps": 1,
                           "name": "t"}).save(path)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("in")
    ke30 = synthetic_recording(MUSCLE, Load.from_paper_units(ke=30), duration_s=4.0, seed=1,
                               noise_fraction=0.02)
    iso = synthetic_recording(MUSCLE, Load.isometric(), duration_s=4.0, seed=2,
                              noise_fraction=0.02)
    rig_file(d / "ke30.npz", ke30)
    rig_file(d / "iso.npz", iso)
    shutil.copyfile(d / "ke30.npz", d / "copy.npz")
    lab_csv(d / "ms.csv", ke30, time_scale=1000.0)
    lab_csv(d / "ke30.csv", ke30)
    return d


def _one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_the_same_data_twice_is_exit_2_naming_both(files, capsys):
    assert main(["identify", str(files / "ke30.npz"), str(files / "iso.npz"),
                 str(files / "copy.npz"), "--quiet"]) == 2
    line = _one_line(capsys)
    assert f"{files / 'copy.npz'}: holds the same samples as {files / 'ke30.npz'}" in line
    assert main(["identify", str(files / "ke30.npz"), str(files / "ke30.csv"), "--ke", "30",
                 "--quiet"]) == 2                       # a lab export of the same recording
    # the lab CSV counts its stimuli on a 1 kHz clock: the reader's warning, then the refusal
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "counted on samples 1 ms apart" in err[0], err
    assert "holds the same samples as" in err[1]


@pytest.mark.parametrize("argv, match", [
    (["{d}/ke30.npz", "--ke", "66"], "own load (ke = 30 g/mm (294.2 N/m) in its meta); "
                                     "ke = 66 g/mm (647.239 N/m) from --ke"),
    (["{d}/ke30.npz", "--M", "300"], "own load (M = 0 g (0 kg) in its meta); M = 300 g (0.3 kg) "
                                     "from --M"),
    (["{d}/ke30.npz", "--D", "0.5"], "own load (D = 0 g*s/mm (0 N*s/m) in its meta); D = 0.5 "
                                     "g*s/mm"),
    (["{d}/m.toml", "--ke", "66"], "ke = 30 g/mm (294.2 N/m) in the table conflicts with --ke: "
                                   "ke = 66 g/mm"),
])
def test_a_load_given_twice_is_exit_2_naming_both_values(files, argv, match, capsys):
    (files / "m.toml").write_text('[[recording]]\nfile = "ke30.csv"\nke = 30\n')
    assert main(["identify", *[a.format(d=files) for a in argv], "--quiet"]) == 2
    assert match in _one_line(capsys)


def test_a_clock_in_ms_is_exit_2_naming_the_cause(files, capsys):
    assert main(["identify", str(files / "ms.csv"), "--ke", "30", "--quiet"]) == 2
    line = _one_line(capsys)
    assert "ms.csv: time_s gives a sample interval of 1 s" in line and "milliseconds" in line


def test_a_twitch_is_exit_2_asking_for_a_random_train(tmp_path, capsys):
    """rig twitch's own output (1 s, one stimulus at 0) ended in a LinAlgError."""
    assert main(["twitch", "--out", str(tmp_path / "tw"), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["identify", str(tmp_path / "tw" / "twitch.npz"), "--quiet"]) == 2
    assert "has 1 stimulus in its 1 s record; identify fits the response to a random train" \
        in _one_line(capsys)


def test_the_out_lock_is_taken_before_the_inputs_are_read(files, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)          # another run holds --out
        os.pwrite(fd, b"pid 1, rig identify", 0)
        # a missing input is not even looked at: the lock is the first thing identify takes
        assert main(["identify", str(tmp_path / "nope.csv"), "--ke", "30", "--out", str(out),
                     "--quiet"]) == 2
        line = _one_line(capsys)
        assert f"--out = {str(out)!r} is in use by another run (pid 1, rig identify)" in line
    finally:
        os.close(fd)
    assert main(["identify", str(tmp_path / "nope.csv"), "--ke", "30", "--out", str(out),
                 "--quiet"]) == 2                        # free again: now the input's error
    assert "nope.csv: does not exist" in _one_line(capsys)
    assert [p.name for p in out.iterdir() if p.name != LOCK_NAME] == []      # nothing written


@pytest.mark.slow
def test_stimuli_on_a_coarse_clock_warn_on_stderr_and_in_the_json(tmp_path, capsys):
    recs = [synthetic_recording(MUSCLE, ld, duration_s=4.0, fs_hz=500.0, seed=s,
                                noise_fraction=0.02)
            for s, ld in ((1, Load.from_paper_units(ke=30)), (2, Load.isometric()))]
    lab_csv(tmp_path / "a.csv", recs[0])
    lab_csv(tmp_path / "b.csv", recs[1])
    (tmp_path / "m.toml").write_text('[[recording]]\nfile = "a.csv"\nke = 30\n'
                                     '[[recording]]\nfile = "b.csv"\nke = "inf"\n')
    assert main(["identify", str(tmp_path / "m.toml"), "--json", "--quiet",
                 "--out", str(tmp_path / "o")]) == 0
    cap = capsys.readouterr()
    warned = [ln for ln in cap.err.splitlines() if ln.startswith("warning: ")]
    assert len(warned) == 2 and all("counted on samples 2 ms apart" in w for w in warned)
    msgs = json.loads(cap.out)["diagnostics"]["messages"]
    assert [m for m in msgs if "counted on samples" in m] == [w[len("warning: "):]
                                                             for w in warned]
    saved = json.loads((tmp_path / "o" / "identify.json").read_text())
    assert saved["diagnostics"]["messages"][:2] == msgs[:2]
    assert "counted on samples 2 ms apart" in (tmp_path / "o" / "report.md").read_text()


def test_render_of_a_complex_force_is_exit_2(files, tmp_path, capsys):
    with np.load(files / "ke30.npz") as z:
        d = {k: z[k] for k in z.files}
    d["g_N"] = d["g_N"] + 1e-3j
    np.savez(tmp_path / "c.npz", **d)
    out = tmp_path / "v.gif"
    assert main(["render", "--recording", str(tmp_path / "c.npz"), "--out", str(out),
                 "--quiet"]) == 2
    line = _one_line(capsys)
    assert "c.npz" in line and "column g_N holds complex values" in line
    assert not out.exists()

"""Failure modes of the whole command (issue 7): signals, streams, locks, instability.

Processes are started only where the behaviour needs one (signals, streams,
concurrency); the rest calls ``main()`` in-process.
"""

import errno
import json
import os
import signal
import stat
import subprocess
import sys
import time

import pytest

import rig.model.builder as rm
from rig import DivergenceError, Load, preset
from rig.cli import main
from rig.workflows.experiments import twitch_condition
from rig.engines import simulate

RIG = [sys.executable, "-m", "rig.cli"]
#: A twitch long enough (10 s at dt 2e-5: 5e5 steps, several seconds) to be caught mid-run.
LONG = ["twitch", "--duration", "10", "--every", "1000"]


def _env(**extra):
    env = dict(os.environ)
    env.pop("MUJOCO_GL", None)
    env.update(extra)
    return env


def _wait_for(pred, timeout=60.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        time.sleep(0.02)
    return False


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


# --------------------------------------------------------------------------- signals

@pytest.mark.slow
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_mid_simulation_leaves_nothing(tmp_path, sig, code):
    out = tmp_path / "out"
    p = subprocess.Popen([*RIG, *LONG, "--out", str(out)], stderr=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=_env())
    # progress lines go to stderr; the first one means the simulation is running
    assert p.stderr.readline().startswith("twitch:")
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == code, err
    assert "Traceback" not in err
    assert _leftovers(out) == []


def _catches(pid, sig):
    """Whether process ``pid`` has a handler installed for ``sig`` (Linux: /proc/pid/status)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            mask = next(int(line.split()[1], 16) for line in f if line.startswith("SigCgt:"))
    except (FileNotFoundError, ProcessLookupError, StopIteration):
        return False
    return bool(mask >> (sig - 1) & 1)


@pytest.mark.skipif(not os.path.exists(f"/proc/{os.getpid()}/status"),
                    reason="reads a process's signal handlers from /proc (Linux)")
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_at_start_up_is_clean(tmp_path, sig, code):
    p = subprocess.Popen([*RIG, *LONG, "--out", str(tmp_path / "o")], stderr=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=_env())
    # The rig's start-up handlers (rig/cli/__init__.py) are ready once SIGTERM is caught:
    # Python itself never catches it, and the rig installs SIGINT's handler first. A fixed
    # sleep could land inside Python's own start-up (site import), where SIGINT is Python's
    # "Fatal Python error: init_import_site", exit 1: not the rig's behaviour to test.
    ready = _wait_for(lambda: _catches(p.pid, signal.SIGTERM) or p.poll() is not None)
    p.send_signal(sig)           # inside the imports (numpy, mujoco: ~1 s) or main()'s start
    _, err = p.communicate(timeout=60)
    assert ready and p.returncode == code, err
    assert "Traceback" not in err
    assert _leftovers(tmp_path / "o") == []


@pytest.mark.parametrize("exc,code", [("KeyboardInterrupt", 130), ("Terminated", 143)])
def test_signal_mid_write_leaves_nothing(tmp_path, monkeypatch, exc, code):
    from rig.cli import app
    import rig.output.plots
    error = KeyboardInterrupt if exc == "KeyboardInterrupt" else app.Terminated

    def interrupted(res, path):
        path.write_bytes(b"half a png")   # something was being written
        raise error()
    monkeypatch.setattr(rig.output.plots, "plot_twitch", interrupted)
    out = tmp_path / "out"
    assert main(["twitch", "--duration", "0.05", "--out", str(out), "--quiet"]) == code
    assert _leftovers(out) == []


def test_disk_full_while_writing_is_exit_1_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    import rig.io.recording

    def full(self, path, format=None):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(rig.io.recording.Recording, "save", full)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("earlier result")
    assert main(["twitch", "--duration", "0.05", "--out", str(out), "--quiet"]) == 1
    assert "No space left on device" in capsys.readouterr().err
    assert _leftovers(out) == ["keep.txt"]


@pytest.mark.slow
def test_stale_staging_of_a_killed_run_is_removed(tmp_path):
    out = tmp_path / "out"
    p = subprocess.Popen([*RIG, *LONG, "--out", str(out)], stderr=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=_env())
    assert p.stderr.readline().startswith("twitch:")
    p.kill()                                   # SIGKILL: nothing can be cleaned up
    p.wait(timeout=30)
    left = _leftovers(out)
    assert all(n.startswith(".rig") for n in left)    # only staging and the lock, no results
    assert main(["twitch", "--duration", "0.05", "--out", str(out), "--quiet"]) == 0
    assert _leftovers(out) == ["twitch.json", "twitch.npz", "twitch.png"]


# --------------------------------------------------------------------------- locks

@pytest.mark.slow
def test_second_run_into_a_locked_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    p = subprocess.Popen([*RIG, *LONG, "--out", str(out)], stderr=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=_env())
    try:
        assert p.stderr.readline().startswith("twitch:")
        q = subprocess.run([*RIG, "twitch", "--duration", "0.05", "--out", str(out), "--quiet"],
                           capture_output=True, text=True, env=_env(), timeout=60)
        assert q.returncode == 2
        assert f"in use by another run (pid {p.pid}, rig twitch" in q.stderr
    finally:
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=60)
    assert _leftovers(out) == []               # the lock is gone with the run


def test_lock_file_of_a_dead_process_is_taken_over(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".rig.lock").write_text("pid 999999, rig twitch, started long ago")
    assert main(["twitch", "--duration", "0.05", "--out", str(out), "--quiet"]) == 0
    assert _leftovers(out) == ["twitch.json", "twitch.npz", "twitch.png"]


def test_outputs_have_normal_modes(tmp_path):
    old = os.umask(0o022)
    try:
        assert main(["twitch", "--duration", "0.05", "--out", str(tmp_path / "o"), "--quiet"]) == 0
    finally:
        os.umask(old)
    for p in (tmp_path / "o").iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == 0o644, p


# --------------------------------------------------------------------------- streams

def _shell(cmd, tmp_path):
    return subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, env=_env(),
                          cwd=tmp_path, timeout=120)


@pytest.mark.slow
def test_closed_stdout_is_exit_1_and_leaves_no_files(tmp_path):
    py = f"{sys.executable} -m rig.cli"
    r = _shell(f"{py} twitch --duration 0.05 --json --quiet --out o >&-", tmp_path)
    assert r.returncode == 1, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "stdout" in r.stderr
    assert _leftovers(tmp_path / "o") == []


@pytest.mark.slow
def test_broken_stdout_pipe_is_141_quietly(tmp_path):
    py = f"{sys.executable} -m rig.cli"
    r = _shell(f"{py} twitch --duration 0.5 --every 1 --json --quiet | head -c 10; "
               "echo \" ${PIPESTATUS[0]}\"", tmp_path)
    assert r.stdout.endswith(" 141\n"), (r.stdout[-50:], r.stderr)
    assert r.stderr == ""


@pytest.mark.slow
@pytest.mark.parametrize("redirect", ["2>&-", "2> >(head -c 1 > /dev/null)"])
def test_unusable_stderr_drops_progress_and_the_run_goes_on(tmp_path, redirect):
    py = f"{sys.executable} -m rig.cli"
    r = _shell(f"{py} twitch --duration 0.2 --json {redirect}", tmp_path)
    assert r.returncode == 0
    assert json.loads(r.stdout)["peak_force_N"] > 0


def test_bad_environment_is_exit_2(tmp_path):
    for env, match in (({"MUJOCO_GL": "bogus"}, "MUJOCO_GL = 'bogus'"),
                       ({"RIG_MODELS_DIR": str(tmp_path)}, "RIG_MODELS_DIR")):
        r = subprocess.run([*RIG, "twitch", "--quiet"], capture_output=True, text=True,
                           env=_env(**env), timeout=60)
        assert r.returncode == 2 and match in r.stderr and "Traceback" not in r.stderr


# --------------------------------------------------------------------------- engine health

def test_instability_is_found_per_condition():
    # MuJoCo's counters are checked per condition: the healthy one beside does not hide it
    m = preset("plantaris")
    good = twitch_condition(m, Load.from_paper_units(ke=66), duration_s=0.01, name="healthy")
    bad = twitch_condition(m.replace(C=1e5), Load.from_paper_units(ke=66), duration_s=0.01,
                           name="huge C")
    for order in ([good, bad], [bad, good]):
        with pytest.raises(DivergenceError, match="condition huge C: MuJoCo flagged a bad "
                                                  "acceleration.*increase dt or reduce C"):
            simulate(order, nthread=2)


def test_tiny_dt_in_the_api_is_an_instability_not_a_zero_trace():
    cond = twitch_condition(preset("plantaris"), Load.from_paper_units(ke=66), dt=1e-7,
                            duration_s=1e-4)
    with pytest.raises(DivergenceError, match="MuJoCo flagged a bad acceleration"):
        simulate([cond])


def test_engine_instability_is_exit_3(monkeypatch, capsys, tmp_path):
    # omega*dt = 10 > 2: too light nodes that pass the preflight but make the engine unstable
    monkeypatch.setattr(rm, "NODE_OMEGA_DT", 10.0)
    # --max-error 100%: the predicted error of such nodes is huge, accepted knowingly here
    assert main(["twitch", "--duration", "0.05", "--out", str(tmp_path / "o"), "--max-error",
                 "100%", "--quiet"]) == 3
    assert "engine instability" in capsys.readouterr().err
    assert _leftovers(tmp_path / "o") == []


def test_no_mujoco_log_in_the_working_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(DivergenceError):
        simulate([twitch_condition(preset("plantaris"), Load.from_paper_units(ke=66), dt=1e-7,
                                   duration_s=1e-4)])
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


# --------------------------------------------------------------------------- long records

def _response_peak_kib(duration_s: str):
    """`rig response --duration D --dt 1e-4` in a child: (exit code, JSON, its peak KiB)."""
    # the child's own peak: VmHWM of its address space (exec starts a new one); ru_maxrss
    # survives exec and so reports the forking pytest worker's size (1.3-1.5 GB late in a
    # full run), not the command's
    code = ("import resource, sys; from rig.cli import main; "
            f"rc = main(['response', '--duration', '{duration_s}', '--dt', '1e-4', "
            "'--max-error', '1%', '--json', '--quiet']); "
            "hwm = [int(l.split()[1]) for l in open('/proc/self/status') "
            "if l.startswith('VmHWM:')]; "
            "print(hwm[0] if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
            "file=sys.stderr); "
            "sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=_env(), timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), int(r.stderr.strip().splitlines()[-1])


@pytest.mark.slow
def test_long_response_runs_with_bounded_memory():
    # 30 s and 150 s at dt 1e-4 (3e5 and 1.5e6 steps; predicted twitch error 0.64 %, so
    # --max-error 1%): the tail check judges the silent tail, and the peak memory grows only
    # by the 1 kHz samples kept, not by the steps taken
    short, short_kib = _response_peak_kib("30")
    long, long_kib = _response_peak_kib("150")
    for out in (short, long):
        # the coarse step's first-order error is ~0.5 % in gain (README); 2 % bounds it
        assert out["max_gain_rel_error"] < 0.02
    # 1.2e6 more steps: a per-step log of even ~100 B a step would add 120 MB; the 1.2e5 more
    # samples of ~400 B add ~48 MB, so 100 MB (102,400 KiB) of growth separates the two
    assert long_kib - short_kib < 102_400, (short_kib, long_kib)
    # and the whole command stays small: the interpreter (~250 MB) and its samples
    assert long_kib < 1_000_000


def test_a_folder_in_the_way_is_exit_1_and_nothing_is_replaced(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "twitch.png").mkdir(parents=True)
    (out / "twitch.json").write_text("earlier")
    assert main(["twitch", "--duration", "0.05", "--out", str(out), "--quiet"]) == 1
    cap = capsys.readouterr()
    assert cap.out == "" and "in the way" in cap.err          # no "wrote ..." for files not written
    assert (out / "twitch.json").read_text() == "earlier" and _leftovers(out) == ["twitch.json",
                                                                                  "twitch.png"]


def test_out_under_proc_is_exit_2(capsys):
    assert main(["twitch", "--duration", "0.05", "--out", "/proc/rig-test/x", "--quiet"]) == 2
    assert "--out = '/proc/rig-test/x'" in capsys.readouterr().err


@pytest.mark.parametrize("duration", ["0.001", "1e-4", "0.028"])
def test_a_twitch_that_ends_before_its_peak_is_exit_2(capsys, duration):
    """Before: a traceback in the features (1 ms, the filter longer than the record); the
    isometric plantaris twitch peaks at 28.1 ms (Eq. 7: ln(alpha/beta)/(alpha - beta))."""
    assert main(["twitch", "--ke", "inf", "--duration", duration, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--duration" in err[0] and "peaks at 28.1 ms" in err[0], err

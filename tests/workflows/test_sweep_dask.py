"""rig sweep on real Dask: the local cluster, and `dask scheduler` + `dask worker` processes.

The tables of 1 and 2 local workers and of a separate cluster are identical
(every column but wall time and host), and each row equals its command run
alone; a client killed mid-sweep (SIGKILL) and resumed, and a worker killed
mid-sweep (Dask reschedules), end with the same table. Every process started
here is killed at the end and every wait is bounded.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("distributed")

from rig.cli import main
from rig.workflows.sweep.table import flatten

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
# 2 x 2 points x 4 seeds = 16 cells of ~0.1-0.5 s (the exact map: --engine lti)
SPEC = """
task = "response"
seeds = 4
[fixed]
duration = "6"
engine = "lti"
noise = "5%"
[axes]
ke = ["20", "inf"]
[[zip]]
C = ["300", "400"]
beta = ["13.05", "10"]
"""
WAIT_S = 240            # bound of every wait on a sweep or a cluster (a loaded 2-core machine)


def _env():
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "osmesa")
    env["PYTHONPATH"] = str(ROOT)
    return env


def _table(folder) -> "pd.DataFrame":
    return pd.read_parquet(Path(folder) / "results.parquet").drop(columns=["wall_s", "host"])


def _same(a, b) -> bool:
    """A JSON value and a table cell: null is a missing cell, numbers equal exactly."""
    if a is None:
        return bool(pd.isna(b))
    return a == b


def _kill_group(p: subprocess.Popen) -> None:
    """SIGKILL a process started in its own session and everything it started."""
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    try:
        p.wait(timeout=30)
    except subprocess.TimeoutExpired:
        pass


def _wait_for_cells(folder: Path, n: int, proc: subprocess.Popen) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < WAIT_S:
        k = len(list((folder / "cells").glob("[0-9]*.json"))) if (folder / "cells").is_dir() else 0
        if k >= n:
            return k
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended early (rc {proc.returncode})")
        time.sleep(0.02)
    raise AssertionError(f"fewer than {n} cells committed in {WAIT_S} s")


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "small.toml"
    p.write_text(SPEC)
    return p


@pytest.fixture(scope="module")
def reference(spec_file, tmp_path_factory):
    """The uninterrupted sweep on the local cluster (a SubprocessCluster) of 2 workers."""
    out = tmp_path_factory.mktemp("ref") / "sweep"
    assert main(["sweep", str(spec_file), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    return out


def test_outputs_and_each_row_equals_its_command_alone(reference, spec_file, capsys):
    names = {p.name for p in reference.iterdir()}
    assert {"results.parquet", "results.csv", "spec.toml", "summary.md", "summary.json",
            "cells"} <= names
    # summary.json holds summary.md's numbers: the counts agree with the table
    summ = json.loads((reference / "summary.json").read_text())
    assert summ["counts"]["ok"] == 16 and summ["provenance"]["argv"][:2] == ["rig", "sweep"]
    assert any(n.startswith("fig-") and n.endswith(".png") for n in names)
    assert (reference / "spec.toml").read_text() == spec_file.read_text()
    assert not any(n.startswith(".rig") for n in names)          # lock and staging gone
    df = pd.read_parquet(reference / "results.parquet")
    assert list(df["cell"]) == list(range(16)) and set(df["status"]) == {"ok"}
    assert list(df.columns[:6]) == ["cell", "point", "rep", "ke", "C", "beta"]
    csv = pd.read_csv(reference / "results.csv")
    assert list(csv.columns) == list(df.columns) and len(csv) == 16
    capsys.readouterr()
    for _, row in df.iterrows():
        argv = shlex.split(row["command"])
        assert argv[0] == "rig" and f"--seed {row['seed']}" in row["command"]
        assert main(argv[1:]) == 0
        alone = json.loads(capsys.readouterr().out)
        assert alone["provenance"]["argv"] == argv
        for k, v in flatten(alone).items():
            assert _same(v, row[k]), (row["cell"], k, v, row[k])


def test_one_worker_gives_the_same_table(reference, spec_file, tmp_path):
    out = tmp_path / "one"
    assert main(["sweep", str(spec_file), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    pd.testing.assert_frame_equal(_table(out), _table(reference))


def test_sigkill_of_the_client_then_resume_gives_the_same_table(reference, spec_file,
                                                                tmp_path):
    out = tmp_path / "killed"
    p = subprocess.Popen([str(BIN / "rig"), "sweep", str(spec_file), "--out", str(out),
                          "--workers", "2", "--quiet"], env=_env(), start_new_session=True,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        k = _wait_for_cells(out, 2, p)
        os.kill(p.pid, signal.SIGKILL)           # the client only: its workers are orphaned
        p.wait(timeout=30)
    finally:
        _kill_group(p)                           # then the orphans, so nothing is left running
    committed = len(list((out / "cells").glob("[0-9]*.json")))
    assert 2 <= k <= committed < 16, "the kill came too late to test anything"
    assert not (out / "results.parquet").exists()
    assert main(["sweep", str(spec_file), "--out", str(out), "--workers", "2", "--quiet",
                 "--resume"]) == 0
    pd.testing.assert_frame_equal(_table(out), _table(reference))
    assert not any(n.name.startswith(".rig") for n in out.iterdir())


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_mid_sweep_keeps_the_committed_cells(spec_file, tmp_path, sig, code):
    out = tmp_path / "signalled"
    p = subprocess.Popen([str(BIN / "rig"), "sweep", str(spec_file), "--out", str(out),
                          "--workers", "2", "--quiet"], env=_env(), start_new_session=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for_cells(out, 2, p)
        p.send_signal(sig)
        stdout, err = p.communicate(timeout=WAIT_S)
    finally:
        _kill_group(p)
    assert p.returncode == code, err.decode()[-2000:]
    assert stdout == b"" and b"Traceback" not in err
    names = sorted(n.name for n in out.iterdir())
    assert names == ["cells"]                   # no table, no lock, no staging
    assert len(list((out / "cells").glob("[0-9]*.json"))) >= 2


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """`dask scheduler` and two `dask worker` processes (no nanny: a killed one stays dead)."""
    d = tmp_path_factory.mktemp("cluster")
    sched_file = d / "scheduler.json"
    procs = []

    def start(*args):
        procs.append(subprocess.Popen([str(BIN / "dask"), *args], env=_env(), cwd=d,
                                      start_new_session=True, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        return procs[-1]

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--scheduler-file", str(sched_file))
        t0 = time.monotonic()
        while not sched_file.exists() and time.monotonic() - t0 < WAIT_S:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        workers = [start("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                         "--host", "127.0.0.1") for _ in range(2)]
        from distributed import Client
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=WAIT_S)
        yield address, workers
    finally:
        for p in procs:
            _kill_group(p)


def test_dask_scheduler_and_workers_give_the_same_table(reference, spec_file, dask_cluster,
                                                        tmp_path):
    address, _ = dask_cluster
    out = tmp_path / "cluster"
    assert main(["sweep", str(spec_file), "--out", str(out), "--scheduler", address,
                 "--quiet"]) == 0
    pd.testing.assert_frame_equal(_table(out), _table(reference))


def test_sigkill_of_a_worker_mid_sweep_is_rescheduled(reference, spec_file, dask_cluster,
                                                      tmp_path):
    address, workers = dask_cluster
    out = tmp_path / "worker-killed"
    p = subprocess.Popen([str(BIN / "rig"), "sweep", str(spec_file), "--out", str(out),
                          "--scheduler", address, "--quiet"], env=_env(),
                         start_new_session=True, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    try:
        _wait_for_cells(out, 2, p)
        os.kill(workers[0].pid, signal.SIGKILL)
        _, err = p.communicate(timeout=WAIT_S)
    finally:
        _kill_group(p)
    assert p.returncode == 0, err.decode()[-2000:]
    pd.testing.assert_frame_equal(_table(out), _table(reference))


def test_a_cell_refused_by_its_run_is_a_row_and_exit_1(tmp_path, monkeypatch, capsys):
    from rig.cli import sweep_tasks
    # the client's checks are skipped: the cell's own call is what refuses (--M with ke inf,
    # met where the cell's words become its library call)
    monkeypatch.setattr(sweep_tasks.CommandTask, "check", lambda self, spec: None)
    spec = tmp_path / "bad.toml"
    spec.write_text('task = "response"\n[fixed]\nduration = "2"\nengine = "lti"\nM = "300"\n'
                    '[axes]\nke = ["20", "inf"]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--json"]) == 1
    cap = capsys.readouterr()
    info = json.loads(cap.out)
    assert (info["ok"], info["refused"], info["not_ok_cells"]) == (1, 1, [1])
    assert "1 of 2 cells did not end ok" in cap.err
    df = pd.read_parquet(out / "results.parquet")
    assert list(df["status"]) == ["ok", "refused"]
    assert "--M = '300' is not allowed with --ke inf" in df["error"][1]
    assert "Cells that did not end ok" in (out / "summary.md").read_text()


def test_identify_cells_equal_their_commands_alone(tmp_path, monkeypatch, capsys):
    spec = tmp_path / "id.toml"
    spec.write_text('task = "identify"\nseeds = 2\n[fixed]\nduration = "4"\nengine = "lti"\n'
                    'noise = "5%"\n[axes]\nbeta = ["13.05"]\n[[recording]]\nke = "20"\n'
                    '[[recording]]\nke = "inf"\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    df = pd.read_parquet(out / "results.parquet")
    assert set(df["status"]) == {"ok"}
    assert (df["truth.C_g"] == 300.0).all() and (df["truth.beta_per_s"] == 13.05).all()
    row = df.iloc[1]
    assert row["identify_seed"] == row["seed"] and row["seed.0"] != row["seed.1"]
    cmd = row["command"].split(" && ")
    assert cmd[0] == 'cd "$(mktemp -d)"'
    (tmp_path / "alone").mkdir()
    monkeypatch.chdir(tmp_path / "alone")
    capsys.readouterr()
    for part in cmd[1:]:
        words = shlex.split(part)
        quiet = words[-1] == ">/dev/null"            # a recording's own lines, not the JSON
        assert main(words[1:-1] if quiet else words[1:]) == 0
        if quiet:
            capsys.readouterr()
    alone = json.loads(capsys.readouterr().out)      # the line prints identify's JSON alone
    for k, v in flatten(alone).items():
        assert _same(v, row[k]), (k, v, row[k])
    summary = (out / "summary.md").read_text()
    assert "Intervals against the truth" in summary and "parameters.ki_g_per_mm" in summary

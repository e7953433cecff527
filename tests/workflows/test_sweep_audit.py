"""rig sweep: the edges a hostile audit found (issue 21, section 4), each exit 2 before work."""

from __future__ import annotations

import re

import pytest

from rig.cli import main


def _sweep(tmp_path, text: str, *extra: str) -> tuple[int, str, object]:
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    return main(["sweep", str(spec), "--out", str(out), *extra]), spec, out


@pytest.mark.parametrize("text,match", [
    # an axis value that is a list would give --C once per item (and the last would win)
    ('task = "twitch"\n[axes]\nC = [["200", "300"]]\n',
     r'\[axes\] C = \["200", "300"\]: --C takes one value'),
    ('task = "response"\n[fixed]\nke = ["20", "66"]\n',
     r'\[fixed\] ke = \["20", "66"\]: --ke takes one value'),
    ('task = "identify"\n[[recording]]\nke = ["20", "66"]\n',
     r'\[\[recording\]\] 1 ke = \["20", "66"\]: --ke takes one value'),
])
def test_a_list_for_an_option_that_takes_one_value_is_refused(tmp_path, capsys, text, match):
    code, _, out = _sweep(tmp_path, text)
    err = capsys.readouterr().err
    assert code == 2, err
    assert re.search(match, err), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_a_list_for_identify_fix_is_still_a_repeated_option(tmp_path, capsys):
    # --fix is meant to repeat: a list in [identify] is checked, not refused as a list
    text = ('task = "identify"\n[[recording]]\nke = "20"\n[identify]\n'
            'fix = ["beta=13.05", "wobble=1"]\n')
    code, _, _ = _sweep(tmp_path, text)
    err = capsys.readouterr().err
    assert code == 2 and "takes one value" not in err and "wobble" in err, err


# --------------------------------------------------------------------------- --scheduler

TWO_CELLS = 'task = "twitch"\n[axes]\nC = ["200", "300"]\n'


@pytest.fixture
def impostor():
    """A loopback TCP server that is not a Dask scheduler; stops by itself (or at teardown).

    ``impostor(kind)`` starts one and returns its address: ``"ssh"`` sends an
    SSH banner first, ``"http"`` answers what it reads with an HTTP 400,
    ``"silent"`` accepts and never says anything.
    """
    import socket
    import threading

    servers = []

    def start(kind: str) -> str:
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen(8)
        srv.settimeout(0.2)
        stop = threading.Event()

        def serve():
            conns = []
            deadline = __import__("time").monotonic() + 30      # bounded: it stops by itself
            while not stop.is_set() and __import__("time").monotonic() < deadline:
                try:
                    c, _ = srv.accept()
                except OSError:
                    continue
                conns.append(c)
                try:
                    if kind == "ssh":
                        c.sendall(b"SSH-2.0-OpenSSH_8.9p1 Ubuntu-3\r\n")
                    elif kind == "http":
                        c.settimeout(2)
                        c.recv(65536)
                        c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                except OSError:
                    pass
            for c in conns:
                c.close()
            srv.close()

        t = threading.Thread(target=serve, daemon=True)
        t.start()
        servers.append((stop, t))
        return f"tcp://127.0.0.1:{srv.getsockname()[1]}"

    yield start
    for stop, t in servers:
        stop.set()
        t.join(5)


@pytest.mark.parametrize("kind,match", [
    ("ssh", r"is not a Dask scheduler \(it answers, but not in Dask's protocol\)"),
    ("http", r"is not a Dask scheduler \(it answers, but not in Dask's protocol\)"),
    pytest.param("silent", r"is not a Dask scheduler \(no answer within 1 s\)",
                 marks=pytest.mark.slow),                       # waits out its 1 s timeout
])
def test_a_port_that_is_no_dask_scheduler_is_refused_quickly(tmp_path, capsys, monkeypatch,
                                                             impostor, kind, match):
    pytest.importorskip("distributed")
    from rig.workflows.sweep import runner
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT_S", 1.0)   # the silent port: 1 s, not 20
    address = impostor(kind)
    t0 = __import__("time").monotonic()
    code, _, out = _sweep(tmp_path, TWO_CELLS, "--scheduler", address, "--quiet")
    wall = __import__("time").monotonic() - t0
    err = capsys.readouterr().err
    assert code == 2, err
    assert re.search(f"--scheduler {re.escape(repr(address))}|{re.escape(address)}", err), err
    assert re.search(match, err), err
    assert "memory" not in err and len(err.strip().splitlines()) == 1
    assert wall < 15                  # refused, not hung (1 s timeout plus start-up)
    assert not out.exists()           # nothing left: no DIR, no DIR/cells/


# --------------------------------------------------------------------------- --out

@pytest.mark.parametrize("command", [["sweep", "SPEC"], ["twitch"]])
def test_an_out_path_that_is_not_utf8_is_refused_before_any_work(tmp_path, capsys, command):
    import os
    spec = tmp_path / "spec.toml"
    spec.write_text(TWO_CELLS)
    bad = tmp_path / os.fsdecode(b"out\xff")              # the byte 0xff: not UTF-8
    argv = [str(spec) if w == "SPEC" else w for w in command]
    assert main([*argv, "--out", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"--out = '.*out\\udcff' is not UTF-8 .*b'.*out\\xff'", err), err
    assert "stdout" not in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert sorted(os.listdir(tmp_path)) == ["spec.toml"]  # nothing made: no folder, no cells/


# --------------------------------------------------------------------------- left behind

@pytest.mark.slow
def test_sigint_mid_identify_sweep_leaves_no_temporary_folder(tmp_path):
    """An identify cell's recordings live in memory: a signal leaves no rig-* folder in TMPDIR.

    (The audit found ``rig-sweep-cell-*`` folders of 1.5 MB each when its cells
    wrote their recordings to disk.) TMPDIR is a fresh folder, so anything the
    sweep, its cluster or its cells put in the temporary directory is seen.
    """
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path
    pytest.importorskip("distributed")
    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    spec = tmp_path / "id.toml"
    spec.write_text('task = "identify"\nseeds = 8\n[fixed]\nduration = "4"\nengine = "lti"\n'
                    'noise = "5%"\n[[recording]]\nke = "20"\n[[recording]]\nke = "inf"\n')
    out = tmp_path / "out"
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "TMPDIR": str(tmp), "PYTHONPATH": str(root)}
    env.setdefault("MUJOCO_GL", "osmesa")
    p = subprocess.Popen([str(Path(sys.executable).parent / "rig"), "sweep", str(spec), "--out",
                          str(out), "--workers", "2", "--quiet"], env=env,
                         start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 240:     # a loaded 2-core machine
            if (out / "cells").is_dir() and any((out / "cells").glob("[0-9]*.json")):
                break
            assert p.poll() is None, p.communicate()[1].decode()[-2000:]
            time.sleep(0.02)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=240)
    finally:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        p.wait(timeout=30)
    assert p.returncode == 130, err.decode()[-2000:]
    left = sorted(n.name for n in tmp.iterdir())
    assert not [n for n in left if n.startswith("rig-")], left
    # the workers' folders live in the sweep's own (removed at close); Dask keeps only its
    # shared dask-scratch-space with its two lock files
    assert not list(tmp.glob("dask-scratch-space/worker-*")), list(tmp.rglob("*"))


# --------------------------------------------------------------------------- [report] results

def _table_of(records, spec):
    from rig.workflows.sweep.table import frame
    return frame(records, spec.axis_options)


def _records():
    base = {"point": 0, "rep": 0, "options": {"C": "200"}, "seeds": {}, "status": "ok",
            "error": None, "command": "rig twitch --C 200"}
    return [{**base, "cell": 0, "result": {"peak_force_N": 1.0, "time_to_peak_s": 0.05}},
            {**base, "cell": 1, "point": 1, "options": {"C": "300"},
             "result": {"peak_force_N": 1.5, "time_to_peak_s": 0.05}}]


def test_a_misspelled_report_result_is_refused_naming_the_names_allowed():
    import tomllib

    from rig.errors import ParameterError
    from rig.workflows.sweep import parse_spec, summarise
    spec = parse_spec(tomllib.loads('task = "twitch"\n[axes]\nC = ["200", "300"]\n'
                                    '[report]\nresults = ["peak_forse_N"]\n'))
    df = _table_of(_records(), spec)
    with pytest.raises(ParameterError, match=r"\[report\] results names 'peak_forse_N', which "
                       r"is no numeric result .*allowed: .*peak_force_N, time_to_peak_s"):
        summarise(df, spec, ["peak_forse_N"])
    good = parse_spec(tomllib.loads('task = "twitch"\n[axes]\nC = ["200", "300"]\n'
                                    '[report]\nresults = ["peak_force_N", "time_"]\n'))
    with pytest.raises(ParameterError, match="'time_'"):   # a prefix ends in '.'
        summarise(df, good, ["peak_force_N", "time_"])
    ok = parse_spec(tomllib.loads('task = "twitch"\n[axes]\nC = ["200", "300"]\n'
                                  '[report]\nresults = ["peak_force_N"]\n'))
    assert summarise(df, ok, ["peak_force_N"])["results"] == ["peak_force_N"]


# --------------------------------------------------------------------------- messages

@pytest.mark.parametrize("text,line", [
    ('task = "response"\n[axes]\nquiet = [true, false]\n',
     "[axes] quiet: the sweep sets --quiet itself on every cell"),
    ('task = "response"\n[axes]\nwobble = ["1"]\n', "[axes] wobble: rig response has no option "
                                                    "--wobble;"),
    ('task = "response"\n[fixed]\n"--duration" = "2"\n',
     "[fixed] --duration: rig response has no option --duration; a SPEC names an option "
     "without its dashes: 'duration'"),
    ('task = "response"\nseeds = true\n', "seeds = true; allowed: an integer >= 1"),
    ('task = "response"\n[fixed]\nduration = true\n',
     '[fixed] duration = true: --duration takes a value, not true/false; allowed: the value '
     'as text, duration = "VALUE"'),
])
def test_messages_name_each_thing_once_as_written(tmp_path, capsys, text, line):
    code, _, _ = _sweep(tmp_path, text)
    err = capsys.readouterr().err
    assert code == 2 and line in err, err
    assert "----" not in err and "quiet quiet" not in err and "True" not in err


def test_an_axis_column_holds_a_list_as_the_spec_writes_it():
    from rig.workflows.sweep.table import axis_column
    assert axis_column([["beta=13.05"], ["beta=13.05", "kp=90"]]) == \
        ['["beta=13.05"]', '["beta=13.05", "kp=90"]']
    assert axis_column(["20", "inf"]) == [20.0, float("inf")]       # numbers stay numbers
    assert axis_column(["20", "5%"]) == ["20", "5%"]


# --------------------------------------------------------------------------- --workers

def test_workers_beyond_two_per_core_are_refused_stating_the_cap(tmp_path, capsys, monkeypatch):
    from rig.workflows.sweep import runner
    monkeypatch.setattr(runner, "default_workers", lambda: 2)       # a 2-core machine
    code, _, out = _sweep(tmp_path, TWO_CELLS, "--workers", "5", "--quiet")
    err = capsys.readouterr().err
    assert code == 2, err
    assert "--workers = '5' is more than this machine can run: at most 4 (2 per core on the " \
           "2 core(s) this process may use); allowed: an integer from 1 to 4" in err, err
    assert not out.exists()


def test_a_local_cluster_starts_no_more_workers_than_cells(monkeypatch):
    from rig.workflows.sweep import runner
    monkeypatch.setattr(runner, "default_workers", lambda: 8)
    assert runner.local_workers(None, cells=3) == 3
    assert runner.local_workers(16, cells=100) == 16
    assert runner.local_workers(2) == 2
    with pytest.raises(Exception, match=r"workers=17 .*at most 16"):
        runner.local_workers(17, cells=100)


# --------------------------------------------------------------------------- rig.sweep's door

def _twice(a, seed):
    return {"twice": 2 * a}


@pytest.mark.parametrize("call,match", [
    (lambda rig: rig.sweep(None), r"study=None has type NoneType; allowed: a function, a SPEC"),
    (lambda rig: rig.sweep(42), r"study=42 has type int; allowed"),
    (lambda rig: rig.sweep(_twice, axes=[1, 2]), r"axes=\[1, 2\] has type list; allowed: a dict "
                                                 r"of argument name -> list of values"),
    (lambda rig: rig.sweep(_twice, axes={"a": [1]}, fixed=[1]), r"fixed=\[1\] has type list; "
                                                                 r"allowed: a dict"),
])
def test_rig_sweep_refuses_a_wrong_type_at_the_door_naming_the_argument(call, match):
    import rig
    with pytest.raises(TypeError, match=match):
        call(rig)

"""rig sweep without Dask: SPECs refused before any work, cells, seeds, table, statistics.

Every refusal here is exit 2 before a cluster starts (so these tests are quick);
the runs on Dask are in test_sweep_dask.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig.cli import main
from rig.errors import ParameterError
from rig.workflows.sweep import clopper_pearson, make_cell, parse_spec
from rig.workflows.sweep.summary import mean_ci
from rig.workflows.sweep.table import flatten

GOOD = """
task = "response"
seeds = 2
[fixed]
duration = "2"
engine = "lti"
[axes]
C = { start = 200, stop = 400, num = 3 }
[[zip]]
ke = ["20", "66"]
M = ["0", "300"]
"""


def _spec(tmp_path, text: str):
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,match", [
    ('task = "dance"\n', r"task = 'dance' is not a task a sweep runs; allowed: twitch, "
                         r"response, identify"),
    ('task = "response"\n[fixed]\nwobble = "3"\n', r"\[fixed\] wobble: rig response has no "
                                                   r"option --wobble"),
    ('task = "response"\n[axes]\nC = ["300", "-5"]\n',
     r"\[axes\] C: C = '-5': --C = '-5' is out of range; allowed: > 0 g"),
    ('task = "response"\n[axes]\nC = []\n', r"\[axes\] C = \[\] is an empty axis"),
    ('task = "response"\n[axes]\nC = { start = 1, stop = 2, num = 0 }\n',
     r"num = 0 makes an empty axis"),
    ('task = "response"\n[fixed]\nC = "300"\n[axes]\nC = ["200", "400"]\n',
     r"\[axes\] C: option 'C' is already in \[fixed\]; each option appears in exactly one"),
    ('task = "response"\n[axes]\nseed = ["1", "2"]\n',
     r"the sweep sets --seed itself on every cell"),
    ('task = "response"\n[axes]\nC = { start = 1, stop = 2, num = 1000 }\n'
     'B = { start = 1, stop = 2, num = 1000 }\nki = { start = 100, stop = 200, num = 1000 }\n',
     r"has 1,000,000,000 cells .*allowed: at most 1,000,000 cells"),
    ('task = "response"\n[[zip]]\nke = ["20", "66"]\nM = ["0"]\n',
     r"need one length; got ke 2, M 1"),
    ('task = "response"\n[[zip]]\nke = ["20", "inf"]\nM = ["300", "300"]\n',
     r"--M = '300' is not allowed with --ke inf"),
    ('task = "response"\n[axes]\nke = ["20", "inf"]\nM = ["0", "300"]\n',
     r"the combination ke = 'inf', M = '300': --M = '300' is not allowed with --ke inf"),
    ('task = "response"\n[fixed]\nengine = "warp"\n', r"invalid choice: 'warp'"),
    ('task = "twitch"\nseeds = 3\n', r"rig twitch has no --seed .*allowed: seeds = 1"),
    ('task = "response"\nsees = 3\n', r"unknown key\(s\) sees"),
    ('task = "identify"\n[fixed]\nduration = "2"\n', r"needs one or more \[\[recording\]\]"),
    ('task = "identify"\n[[recording]]\nke = "20"\nC = "300"\n',
     r"\[\[recording\]\] 1 C: the recordings of a cell share one muscle"),
    ('task = "identify"\n[[recording]]\nke = "20"\n[identify]\ndelay = "2 days"\n',
     r"\[identify\]: --delay = '2 days' is not 'auto' or a time"),
    ('task = "identify"\n[[recording]]\nke = "-20"\n',
     r"\[\[recording\]\] 1: --ke = '-20' is out of range"),
    # rig.identify's own check (one copy, in the library), in the command's words
    ('task = "identify"\n[[recording]]\nke = "20"\n[identify]\nmethod = "sysid"\n',
     r"\[identify\]: --method sysid needs a given --delay"),
    # the library's preflight of a response (prepare_response): its dt rule, in flags
    ('task = "response"\n[fixed]\nengine = "lti"\n[axes]\ndt = ["2e-5", "1e-4"]\n',
     r"\[axes\] dt: dt = '1e-4': .*--dt = '1e-4'.*allowed: --dt <= "),
    ('task = "response"\n[axes\n', r"is not valid TOML"),
])
def test_bad_spec_is_exit_2_naming_it_before_any_work(tmp_path, capsys, text, match):
    out = tmp_path / "out"
    assert main(["sweep", str(_spec(tmp_path, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    import re
    assert re.search(match, err), err
    assert not out.exists()            # nothing was started, nothing left


def test_resume_with_another_spec_names_what_changed(tmp_path, capsys):
    from rig.workflows.sweep import CellStore
    a = parse_spec(__import__("tomllib").loads(GOOD))
    out = tmp_path / "out"
    out.mkdir()
    store = CellStore(out, a)
    store.start(resume=False)
    store.commit({"cell": 0, "status": "ok"})      # one committed cell: something to keep
    changed = _spec(tmp_path, GOOD.replace('duration = "2"', 'duration = "3"'))
    assert main(["sweep", str(changed), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert 'fixed.duration: "2" -> "3"' in err, err
    assert main(["sweep", str(changed), "--out", str(out)]) == 2   # without --resume: refused
    assert "add --resume to finish it" in capsys.readouterr().err


def test_cells_are_the_product_of_the_axes_times_the_seeds():
    spec = parse_spec(__import__("tomllib").loads(GOOD))
    assert spec.n_points == 3 * 2 and spec.n_cells == 12
    cells = [make_cell(spec, i, 1) for i in range(spec.n_cells)]
    assert [c.options for c in cells[:4]] == [
        {"C": "200", "ke": "20", "M": "0"}, {"C": "200", "ke": "20", "M": "0"},
        {"C": "200", "ke": "66", "M": "300"}, {"C": "200", "ke": "66", "M": "300"}]
    assert cells[-1].options == {"C": "400", "ke": "66", "M": "300"}
    assert [c.rep for c in cells[:3]] == [0, 1, 0]
    seeds = [c.seeds[0] for c in cells]
    assert len(set(seeds)) == len(seeds)                      # every cell its own stream
    assert all(0 <= s < 2 ** 63 for s in seeds)               # what --seed accepts


def test_seeds_depend_on_the_spec_seed_and_the_cell_only():
    import tomllib
    spec = parse_spec(tomllib.loads(GOOD))
    more = parse_spec(tomllib.loads(GOOD.replace("seeds = 2", "seeds = 5")))
    other = parse_spec(tomllib.loads("seed = 7\n" + GOOD))
    # repeat r of point p keeps its seed when more repeats are added
    assert make_cell(spec, 3, 1).seeds == make_cell(more, 1 * 5 + 1, 1).seeds
    assert make_cell(spec, 3, 1).seeds != make_cell(other, 3, 1).seeds
    # an identify cell's streams: the first is the same stream as a one-stream cell's
    assert make_cell(spec, 3, 3).seeds[0] == make_cell(spec, 3, 1).seeds[0]


def test_log_range_and_units():
    import tomllib
    spec = parse_spec(tomllib.loads('task = "response"\n[axes]\n'
                                    'ke = { start = 10, stop = 1000, num = 3, scale = "log" }\n'
                                    'noise = { start = 1, stop = 5, num = 3, unit = "%" }\n'))
    assert spec.axes[0].values == (("10",), ("100",), ("1000",))     # 10^(1, 2, 3)
    assert spec.axes[1].values == (("1%",), ("3%",), ("5%",))
    with pytest.raises(ParameterError, match="scale = 'log' needs start and stop > 0"):
        parse_spec(tomllib.loads('task = "response"\n[axes]\n'
                                 'ke = { start = 0, stop = 10, num = 3, scale = "log" }\n'))


def test_flatten_joins_keys_splits_intervals_and_leaves_arrays_out():
    d = {"a": 1.5, "b": {"c": {"value": 2.0, "ci95": [1.0, 3.0]}, "ok": True},
         "per": [{"x": 1}, {"x": 2}], "trace": [0.1, 0.2, 0.3], "label": "ke 20",
         "none": {"value": None, "ci95": None}}
    assert flatten(d) == {"a": 1.5, "b.c.value": 2.0, "b.c.ci95.lo": 1.0, "b.c.ci95.hi": 3.0,
                          "b.ok": True, "per.0.x": 1, "per.1.x": 2, "label": "ke 20",
                          "none.value": None, "none.ci95.lo": None, "none.ci95.hi": None}


def test_clopper_pearson_against_its_closed_ends():
    # k = 0: the upper end solves (1 - p)^n = 0.025; k = n: the lower end solves p^n = 0.025
    for n in (1, 10, 57):
        assert clopper_pearson(0, n) == (0.0, pytest.approx(1 - 0.025 ** (1 / n), rel=1e-12))
        assert clopper_pearson(n, n) == (pytest.approx(0.025 ** (1 / n), rel=1e-12), 1.0)
    lo, hi = clopper_pearson(95, 100)          # published table value: [0.8872, 0.9836]
    assert (round(lo, 4), round(hi, 4)) == (0.8872, 0.9836)


def test_mean_interval_is_students_t():
    r = mean_ci([0.0, 2.0])                    # t(0.975, 1) = 12.7062 (tables); s = sqrt 2
    assert r["mean"] == 1.0 and r["hi"] - 1.0 == pytest.approx(12.7062047, rel=1e-7)
    assert mean_ci([3.0])["lo"] is None and mean_ci([])["n"] == 0
    assert math.isclose(mean_ci(np.ones(5))["hi"], 1.0)


def test_summary_groups_by_axis_and_counts_coverage_by_hand():
    import tomllib

    import pandas as pd

    from rig.workflows.sweep import summarise
    spec = parse_spec(tomllib.loads('task = "identify"\nseeds = 2\n[axes]\nnoise = ["1%", "5%"]\n'
                                    '[[recording]]\nke = "20"\n'))
    # cells 0, 1 at 1 %, cells 2, 3 at 5 %; truth 10; intervals that hold it: cells 0, 1, 2
    df = pd.DataFrame({"cell": [0, 1, 2, 3], "point": [0, 0, 1, 1], "rep": [0, 1, 0, 1],
                       "noise": ["1%", "1%", "5%", "5%"], "status": ["ok"] * 4,
                       "error": [None] * 4, "command": ["rig ..."] * 4,
                       "p.x.value": [10.0, 12.0, 9.0, 13.0],
                       "p.x.ci95.lo": [9.0, 9.5, 8.0, 11.0],
                       "p.x.ci95.hi": [11.0, 12.5, 10.5, 14.0],
                       "truth.x": [10.0] * 4})
    s = summarise(df, spec, ["p.x.value"])
    (curve,) = s["curves"]
    pts = curve["lines"][0]["points"]
    assert curve["x_labels"] == ["1%", "5%"] and [p["mean"] for p in pts] == [11.0, 11.0]
    (cov,) = s["coverage"]
    assert (cov["all"]["hits"], cov["all"]["n_intervals"]) == (3, 4)
    assert cov["all"]["coverage_ci95"] == list(clopper_pearson(3, 4))
    # relative errors 0, +0.2, -0.1, +0.3: bias +10 %, RMS sqrt((0.04 + 0.01 + 0.09) / 4)
    assert cov["all"]["bias_pct"] == pytest.approx(10.0, rel=1e-12)
    assert cov["all"]["rms_pct"] == pytest.approx(100 * math.sqrt(0.14 / 4), rel=1e-12)
    by = {r["group"]: r["hits"] for r in cov["by_axis"]["noise"]}
    assert by == {"1%": 2, "5%": 1}


def test_a_spec_repr_is_short_and_says_its_cells():
    import tomllib
    spec = parse_spec(tomllib.loads(GOOD), source_text=GOOD)
    text = repr(spec)
    assert text == ("<Spec 'response': 6 point(s) x 2 seed(s) = 12 cell(s); axes C (3), "
                    "ke+M (2)>")                     # 3 x 2 points, by hand from GOOD


def test_a_library_refusal_in_a_worker_is_a_row_in_the_commands_words():
    import tomllib

    from rig.cli.sweep_tasks import task_for
    from rig.workflows.sweep.run import record
    # dt 1e-4 on the lti engine: refused by rig.response's own preflight (prepare_response),
    # which the sweep's check runs up front; here the worker's call meets it instead
    spec = parse_spec(tomllib.loads('task = "response"\n[fixed]\nengine = "lti"\n'
                                    'duration = "2"\n[axes]\ndt = ["1e-4"]\n'))
    task = task_for(spec)
    cell = make_cell(spec, 0, task.n_streams)
    fn, job = task.job(cell)
    assert job["kind"] == "response" and job["kwargs"]["dt"] == 1e-4   # Python values
    outcome = fn(job)                                  # the worker's side, in this process
    assert outcome["status"] == "refused" and "dt" in outcome["arguments"]
    rec = record(task, cell, outcome, None)
    assert "--dt = '1e-4'" in rec["error"] and "allowed: --dt <= " in rec["error"], rec["error"]


@pytest.mark.parametrize("text", [
    'task = "twitch"\n[fixed]\nduration = "0.2"\nengine = "lti"\n[axes]\nke = ["20"]\n',
    'task = "response"\nseeds = 2\n[fixed]\nduration = "2"\nengine = "lti"\nnoise = "2%"\n'
    'periods = "2"\nrealisations = "2"\n[axes]\nke = ["66"]\n',
    pytest.param(  # two recordings and identify: seconds, the slow tier's
        'task = "identify"\n[fixed]\nduration = "2"\nengine = "lti"\nnoise = "2%"\n'
        '[[recording]]\nke = "20"\n[[recording]]\nke = "inf"\n[identify]\nmethod = "freq"\n',
        marks=pytest.mark.slow),
], ids=["twitch", "periodic-response", "identify"])
def test_a_cells_library_call_gives_its_commands_json(text, tmp_path, monkeypatch, capsys):
    """The worker's side of one cell, in this process, against its command line run alone."""
    import json
    import shlex
    import tomllib

    import pandas as pd

    from rig.cli.sweep_tasks import task_for
    from rig.workflows.sweep.run import record
    from rig.workflows.sweep.table import frame
    spec = parse_spec(tomllib.loads(text))
    task = task_for(spec)
    task.check(spec)
    cell = make_cell(spec, spec.n_cells - 1, task.n_streams)
    fn, job = task.job(cell)
    assert "argv" not in job                           # Python values, not words
    outcome = fn(job)
    assert outcome["status"] == "ok", outcome["error"]
    row = frame([record(task, cell, outcome, None)], spec.axis_options).iloc[0]
    monkeypatch.chdir(tmp_path)                        # identify's commands write rec0/ ...
    capsys.readouterr()
    for part in row["command"].split(" && "):
        if part.startswith("cd "):
            continue
        words = shlex.split(part)
        quiet = words[-1] == ">/dev/null"            # a recording's own lines, not the JSON
        assert main(words[1:-1] if quiet else words[1:]) == 0
        if quiet:
            capsys.readouterr()
    alone = json.loads(capsys.readouterr().out)      # the line prints the JSON alone
    for k, v in flatten(alone).items():
        assert (pd.isna(row[k]) if v is None else v == row[k]), (k, v, row[k])

"""rig.sweep of a plain Python function: its grid, seeds, resume, a script without a guard.

Refusals and the drawing need no cluster; the runs on Dask are few (each cluster start
costs seconds): one plain script in a subprocess (no ``if __name__ == "__main__":``),
one in-process sweep with ``out=`` resumed after a lost cell.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from rig.errors import ParameterError, RigError
from rig.workflows.sweep.function import sweep

pd = pytest.importorskip("pandas")

ROOT = Path(__file__).resolve().parents[2]
WAIT_S = 240            # bound of a sweep's subprocess on a loaded 2-core machine


def _seed(entropy: int, point: int, rep: int) -> int:
    """The cell's seed by the documented rule, computed here from numpy alone."""
    ss = np.random.SeedSequence(entropy=entropy, spawn_key=(point, rep))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def affine(a, b, seed, c=0.0):
    """A dict of numbers, nested, from the cell's values (module level: importable)."""
    return {"y": a * b + c, "inner": {"twice_a": 2 * a}, "seed_low": seed % 1000}


@pytest.mark.parametrize("kwargs,match", [
    ({"axes": {"seed": [1, 2]}}, r"axes\['seed'\]: the sweep passes seed= itself"),
    ({"axes": {"a": [1]}, "fixed": {"a": 2, "b": 1}}, r"a in both axes= and fixed="),
    ({"axes": {"a": []}, "fixed": {"b": 1}}, r"axes\['a'\] is empty"),
    ({"axes": {"a": "123"}, "fixed": {"b": 1}}, r"axes\['a'\] = '123' is not a list"),
    ({"axes": {"a": [float("nan")]}, "fixed": {"b": 1}}, r"axes\['a'\] = nan; allowed: numbers"),
    ({"axes": {"a": [object()]}, "fixed": {"b": 1}}, r"allowed: numbers \(finite\), strings"),
    ({"axes": {"a": [1]}, "fixed": {"b": 1}, "seeds": 0}, r"seeds=0; allowed: an integer >= 1"),
    ({"axes": {"a": [1]}}, r"cannot be called as func\(\*\*fixed, \*\*point, seed=...\).*'b'"),
    ({"axes": {"a": [1]}, "fixed": {"b": 1, "d": 2}}, r"unexpected keyword argument 'd'"),
    ({"axes": {"a": [1]}, "fixed": {"b": 1}, "resume": True}, r"resume=True needs out="),
])
def test_a_bad_grid_is_refused_before_any_cluster(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        sweep(affine, **kwargs)


def test_not_callable_is_refused():
    with pytest.raises(ParameterError, match=r"func=3 is not callable"):
        sweep(3, axes={"a": [1]})


def test_a_multiprocessing_rerun_of_a_script_is_refused_naming_the_guard(monkeypatch):
    from rig.workflows.sweep.runner import connect
    # what spawn/forkserver make of an unguarded script in a child: __main__ is __mp_main__
    monkeypatch.setitem(sys.modules, "__main__", types.ModuleType("__mp_main__"))
    with pytest.raises(RigError, match=r'if __name__ == "__main__":'):
        connect(None, 1)


SCRIPT = """
import json
import rig

def f(a, b, seed):
    if a == 3:
        raise ValueError("a = 3 is refused by the function")
    return {"y": a * b, "nested": {"half": a / 2}, "seed_mod": seed % 1000}

table = rig.sweep(f, axes={"a": [1, 2, 3]}, fixed={"b": 10}, seeds=2, seed=7, workers=2)
print(json.dumps(table.drop(columns=["wall_s", "host"]).to_dict(orient="list")))
"""


@pytest.mark.slow
def test_a_plain_script_without_a_main_guard_sweeps_its_own_function(tmp_path):
    script = tmp_path / "plain.py"
    script.write_text(SCRIPT)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.setdefault("MUJOCO_GL", "osmesa")
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=WAIT_S)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Traceback" not in p.stderr, p.stderr[-3000:]
    t = json.loads(p.stdout.strip().splitlines()[-1])
    assert t["cell"] == list(range(6)) and t["a"] == [1, 1, 2, 2, 3, 3]
    assert t["point"] == [0, 0, 1, 1, 2, 2] and t["rep"] == [0, 1] * 3
    seeds = [_seed(7, c // 2, c % 2) for c in range(6)]
    assert t["seed"] == seeds                                 # the SPEC's seeding rule
    assert t["status"] == ["ok"] * 4 + ["failed"] * 2
    assert all("ValueError: a = 3 is refused by the function" in e for e in t["error"][4:])
    assert t["y"][:4] == [10, 10, 20, 20] and t["nested.half"][:4] == [0.5, 0.5, 1.0, 1.0]
    assert t["seed_mod"][:4] == [s % 1000 for s in seeds[:4]]   # the function got its seed
    assert t["command"][0] == f"f(a=1, b=10, seed={seeds[0]})"


@pytest.mark.slow
def test_out_keeps_the_cells_and_resume_runs_only_the_lost_one(tmp_path):
    def local(a, b, seed, c=0.0):       # by value to the workers (they cannot import tests/)
        return {"y": a * b + c, "inner": {"twice_a": 2 * a}, "seed_low": seed % 1000}
    out = tmp_path / "grid"
    kw = dict(axes={"a": [1, 2], "b": [0.5, 4]}, fixed={"c": 1.0}, seeds=2, workers=1)
    first = sweep(local, out=out, **kw)
    assert list(first["status"]) == ["ok"] * 8
    a, b = np.repeat([1, 1, 2, 2], 2), np.repeat([0.5, 4, 0.5, 4], 2)
    assert list(first["y"]) == list(a * b + 1.0)              # a * b + c, by hand
    assert list(first["a"]) == list(a) and first["a"].dtype.kind == "i"   # kept as given
    assert pd.read_parquet(out / "results.parquet")["y"].tolist() == first["y"].tolist()
    with pytest.raises(ParameterError, match=r"add resume=True to finish it"):
        sweep(local, out=out, **kw)
    with pytest.raises(ParameterError, match=r'fixed.c: 1.0 -> 2.0'):
        sweep(local, out=out, resume=True, **{**kw, "fixed": {"c": 2.0}})
    (out / "cells" / "0000005.json").unlink()                 # a cell lost (never committed)
    again = sweep(local, out=out, resume=True, **kw)
    cols = [c for c in first.columns if c not in ("wall_s", "host")]
    pd.testing.assert_frame_equal(again[cols], first[cols])
    assert (again["wall_s"] != first["wall_s"]).sum() == 1    # only cell 5 ran again


def test_plot_draws_the_mean_and_interval_of_each_point():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from rig.workflows.sweep.plot import plot
    # two seeds at each of a = 1, 2 (b fixed): means 1.0 and 4.0; t(0.975, 1) = 12.7062
    t = pd.DataFrame({"cell": [0, 1, 2, 3], "point": [0, 0, 1, 1], "rep": [0, 1, 0, 1],
                      "a": [1.0, 1.0, 2.0, 2.0], "seed": [5, 6, 7, 8], "status": ["ok"] * 4,
                      "error": [None] * 4, "command": ["f()"] * 4, "y": [0.0, 2.0, 3.0, 5.0],
                      "wall_s": [0.1] * 4, "host": ["h"] * 4})
    ax = plot(t, "a", "y")
    assert isinstance(ax.figure.canvas, FigureCanvasAgg)
    (line,) = ax.lines[:1]
    assert list(line.get_xdata()) == [1.0, 2.0] and list(line.get_ydata()) == [1.0, 4.0]
    assert ax.get_xlabel() == "a" and ax.get_ylabel() == "y"
    # the error bar of point a = 1: mean +- t * s / sqrt(2), s = sqrt(2): +- 12.7062
    segs = ax.collections[0].get_segments()
    assert segs[0][1][1] - segs[0][0][1] == pytest.approx(2 * 12.7062047, rel=1e-7)
    mine = plot(t, "a", "y", ax=ax)
    assert mine is ax
    with pytest.raises(ParameterError, match=r"x='b' is not an axis of the table"):
        plot(t, "b", "y")
    with pytest.raises(ParameterError, match=r"y='status' is not a numeric result"):
        plot(t, "a", "status")


"""Importing or calling the rig leaves the user's session as it was.

What a library must not change behind its user's back (issue 12): matplotlib's
backend, MuJoCo's process-global warning callback, JAX's x64 flag and
``MUJOCO_GL``. The end-to-end check runs in a fresh interpreter, so that it does
not depend on what earlier tests imported or set in this one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import mujoco
import pytest

from rig.engines.mujoco import mujoco_warnings_captured

REPO = Path(__file__).resolve().parents[1]

_SESSION = r"""
import importlib, importlib.util, json, pkgutil, sys, tempfile
from pathlib import Path

import matplotlib
import mujoco

def user_warning(msg):          # the user's own MuJoCo warning callback
    pass

mujoco.set_mju_user_warning(user_warning)
HAVE_MJX = all(importlib.util.find_spec(m) is not None for m in ("jax", "mujoco.mjx"))
if HAVE_MJX:
    import jax

def state():
    import os
    return {
        # the raw value: reading rcParams["backend"] would itself resolve the backend
        "matplotlib backend": repr(dict.__getitem__(matplotlib.rcParams, "backend")),
        "pyplot imported": "matplotlib.pyplot" in sys.modules,
        "mujoco warning callback is the user's": mujoco.get_mju_user_warning() is user_warning,
        "jax_enable_x64": bool(jax.config.jax_enable_x64) if HAVE_MJX else None,
        "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
    }

before = state()
import rig
modules = [m.name for m in pkgutil.walk_packages(rig.__path__, "rig.")
           if not any(part.startswith("_") for part in m.name.split("."))]
for name in modules:
    importlib.import_module(name)
after_import = state()

from rig.engines import Condition, simulate
from rig.model.params import Load, preset
from rig.model.stimulus import single_stimulus
from rig.output.plots import plot_twitch
from rig.workflows.experiments import run_twitch

seen_during_run = []
def progress(done, total):
    seen_during_run.append(mujoco.get_mju_user_warning() is user_warning)

result = run_twitch(preset("plantaris"), Load.from_paper_units(ke=66), duration_s=0.05,
                    progress=progress, nthread=1)
with tempfile.TemporaryDirectory() as tmp:
    png = plot_twitch(result, Path(tmp) / "twitch.png")
    png_ok = png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
mjx_dtype = None
if HAVE_MJX:
    rec = simulate(Condition(preset("plantaris"), Load.from_paper_units(ke=66),
                             single_stimulus(0.02)), engine="mjx")
    mjx_dtype = str(rec.g_N.dtype)
print(json.dumps({"before": before, "after_import": after_import, "after_calls": state(),
                  "modules": len(modules), "png_ok": png_ok, "mjx_dtype": mjx_dtype,
                  "user_callback_during_run": seen_during_run}))
"""


@pytest.mark.slow
def test_import_and_calls_leave_the_session_as_it_was():
    # MUJOCO_GL unset: the case in which importing rig.output.render used to set it
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "MPLBACKEND", "JAX_ENABLE_X64", "PYOPENGL_PLATFORM")}
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(_SESSION)], capture_output=True,
                       text=True, timeout=600, cwd=REPO, env=env)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["modules"] > 30                        # every public module was imported
    before = out["before"]
    assert before["MUJOCO_GL"] is None and before["pyplot imported"] is False
    assert out["after_import"] == before
    assert out["after_calls"] == before
    assert out["png_ok"]
    # during the run the rig's callback stood in for the user's (no MUJOCO_LOG.TXT)
    assert out["user_callback_during_run"] and not any(out["user_callback_during_run"])
    if before["jax_enable_x64"] is not None:
        assert before["jax_enable_x64"] is False
        assert out["mjx_dtype"] == "float64"          # x64 inside the engine's own call


def _user_warning(msg: str) -> None:
    pass


def test_concurrent_runs_share_one_callback_and_the_last_restores_it():
    # Two threads in overlapping blocks: the first to leave must not put the user's
    # callback back while the other still runs; the last one must.
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_user_warning)
    try:
        a_in, b_in, a_out, b_may_leave = (threading.Event() for _ in range(4))
        seen = {}

        def a():
            with mujoco_warnings_captured():
                a_in.set()
                b_in.wait(10)
            a_out.set()

        def b():
            a_in.wait(10)
            with mujoco_warnings_captured():
                b_in.set()
                a_out.wait(10)
                seen["after a left"] = mujoco.get_mju_user_warning()
                b_may_leave.wait(10)

        ts = [threading.Thread(target=f) for f in (a, b)]
        for t in ts:
            t.start()
        a_out.wait(10)
        b_may_leave.set()
        for t in ts:
            t.join(10)
        assert seen["after a left"] is not _user_warning and seen["after a left"] is not None
        assert mujoco.get_mju_user_warning() is _user_warning
    finally:
        mujoco.set_mju_user_warning(previous)


def test_concurrent_simulations_restore_the_users_callback():
    from rig.engines import simulate
    from rig.model.params import Load, preset
    from rig.workflows.experiments import twitch_condition
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_user_warning)
    try:
        cond = twitch_condition(preset("plantaris"), Load.from_paper_units(ke=66),
                                duration_s=0.05)
        errors = []

        def run():
            try:
                for _ in range(3):
                    simulate([cond], nthread=1)
            except BaseException as exc:  # noqa: BLE001 - reported below
                errors.append(exc)

        ts = [threading.Thread(target=run) for _ in range(4)]
        for t in ts:
            t.start()
        for t in ts:
            t.join(120)
        assert not errors
        assert mujoco.get_mju_user_warning() is _user_warning
    finally:
        mujoco.set_mju_user_warning(previous)


def test_an_error_in_a_run_still_restores_the_users_callback():
    from rig.engines import simulate
    from rig.errors import DivergenceError
    from rig.model.params import Load, preset
    from rig.workflows.experiments import twitch_condition
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_user_warning)
    try:
        # dt = 1e-7 s makes the nodes too light for C: MuJoCo flags a bad qacc (exit 3 case)
        cond = twitch_condition(preset("plantaris"), Load.from_paper_units(ke=66), dt=1e-7,
                                duration_s=1e-4)
        with pytest.raises(DivergenceError, match="MuJoCo flagged a bad acceleration"):
            simulate([cond])
        assert mujoco.get_mju_user_warning() is _user_warning
    finally:
        mujoco.set_mju_user_warning(previous)

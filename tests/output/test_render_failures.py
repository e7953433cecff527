"""rig.output.render when things go wrong: all-or-nothing output, closed contexts, bad recordings,
MUJOCO_GL and a missing OSMesa.

Skipped when no OpenGL backend (OSMesa: ``apt-get install -y libosmesa6``) starts here.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from rig.output import render as R
from rig.errors import DivergenceError, ParameterError, RigError
from rig.workflows.experiments import run_twitch
from rig.model.params import Load, preset


pytestmark = pytest.mark.usefixtures("opengl")       # skips when no backend starts (conftest)

REPO = Path(__file__).resolve().parents[2]
#: Small, fast video: 160x120, one frame per 1/(10*2) s = 50 ms of simulated time.
SMALL = R.RenderOptions(width=160, height=120, fps=10, slowmo=2)


@pytest.fixture(scope="module")
def twitch():
    # 300 g on 66 g/mm: the load oscillates (a moving picture); 0.2 s -> 4 frames at SMALL.
    return run_twitch(preset("plantaris"), Load(ke=647.24, M=0.3), duration_s=0.2).recording


def _truncate(rec, n: int):
    """The first n samples of a Recording (stimulus times kept)."""
    cols = {c: np.asarray(getattr(rec, c))[:n] for c in (*R.SIGNALS, "stimulus_counts")}
    return dataclasses.replace(rec, **cols)


def _run(code: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    full = {**os.environ, **(env or {})}
    full = {k: v for k, v in full.items() if v is not None}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO, env=full)


# --------------------------------------------------------------------------- all or nothing

@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt(), SystemExit(143)])
@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_failure_mid_render_leaves_nothing_and_closes_contexts(tmp_path, twitch, monkeypatch,
                                                               exc, suffix):
    made = []
    init, frame = R.SceneRenderer.__init__, R.Renderer.frame

    def tracked_init(self, *a, **kw):
        made.append(self)
        init(self, *a, **kw)

    def boom(self, k):
        if k == 2:
            raise exc
        return frame(self, k)

    monkeypatch.setattr(R.SceneRenderer, "__init__", tracked_init)
    monkeypatch.setattr(R.Renderer, "frame", boom)
    with pytest.raises(type(exc)):
        R.render_video(twitch, tmp_path / f"v{suffix}", SMALL)
    assert list(tmp_path.iterdir()) == []
    assert len(made) == 1 and made[0].closed


def test_context_closed_when_renderer_setup_fails(twitch, monkeypatch):
    made = []
    init = R.SceneRenderer.__init__

    def tracked_init(self, *a, **kw):
        made.append(self)
        init(self, *a, **kw)

    def bad_project(self, points):
        raise RuntimeError("projection failed")

    monkeypatch.setattr(R.SceneRenderer, "__init__", tracked_init)
    monkeypatch.setattr(R.SceneRenderer, "project", bad_project)
    with pytest.raises(RuntimeError, match="projection failed"):
        R.Renderer(R.plan_frames(twitch, SMALL))
    assert len(made) == 1 and made[0].closed


def test_writes_exactly_the_given_path_with_normal_mode(tmp_path, twitch):
    old = os.umask(0o027)
    try:
        out = R.render_video(twitch, tmp_path / "v.gif", SMALL)
    finally:
        os.umask(old)
    assert out == tmp_path / "v.gif"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.gif"]  # no staging or .tmp files
    assert out.stat().st_mode & 0o777 == 0o666 & ~0o027


@pytest.mark.slow
def test_parallel_workers_give_the_same_video(tmp_path, twitch):
    # 8 frames, 2 spawned workers: same pixels as serial, so the same (lossless) gif bytes.
    opts = dataclasses.replace(SMALL, slowmo=4)
    a = R.render_video(twitch, tmp_path / "serial.gif", opts, workers=1)
    b = R.render_video(twitch, tmp_path / "parallel.gif", opts, workers=2)
    assert a.read_bytes() == b.read_bytes()


def test_worker_setup_error_comes_back_with_the_first_frame(twitch, monkeypatch):
    from rig.output.render import video

    def broken(*a, **kw):
        raise R.RenderError("no GL in this worker")

    monkeypatch.setattr(video, "Renderer", broken)
    monkeypatch.setattr(video, "_WORKER_ERROR", None)
    monkeypatch.setattr(video, "_WORKER", None)
    handler = signal.getsignal(signal.SIGINT)
    try:
        video._worker_init(R.plan_frames(twitch, SMALL))  # must not raise (Pool would respawn)
    finally:
        signal.signal(signal.SIGINT, handler)
    with pytest.raises(R.RenderError, match="no GL in this worker"):
        video._worker_frame(0)


_WRITE_FULL = """
    import os, resource, signal, sys
    from pathlib import Path
    from rig.output import render as R
    from rig.workflows.experiments import run_twitch
    from rig.model.params import Load, preset
    rec = run_twitch(preset("plantaris"), Load(ke=647.24, M=0.3), duration_s=0.2).recording
    folder = Path(sys.argv[1])
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes beyond the limit fail with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (3000, 3000))  # 8 frames make > 10 kB
    for suffix in (".mp4", ".gif"):
        try:
            R.render_video(rec, folder / ("v" + suffix), R.RenderOptions(width=160, height=120,
                                                                         fps=10, slowmo=4))
            print(suffix, "no error")
        except OSError as exc:
            print(suffix, type(exc).__name__, "|", exc, "|", exc.strerror)
    print("left:", sorted(os.listdir(folder)))
"""


@pytest.mark.slow
def test_full_file_is_a_write_error_and_leaves_nothing(tmp_path):
    # RLIMIT_FSIZE stands for a full disk: ffmpeg dies (SIGXFSZ), Pillow gets EFBIG.
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(_WRITE_FULL), str(tmp_path)],
                       capture_output=True, text=True, timeout=180, cwd=REPO)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[-1] == "left: []"
    for suffix, line in zip((".mp4", ".gif"), lines[:2]):
        assert line.startswith(f"{suffix} VideoWriteError | cannot write the video "), line
    assert "ffmpeg was killed by SIGXFSZ" in lines[0]
    assert "File too large" in lines[1]
    assert "Traceback" not in p.stderr and "Exception ignored" not in p.stderr, p.stderr


_SIGNALLED = """
    import os, signal, sys
    from pathlib import Path
    from rig.output import render as R
    from rig.workflows.experiments import run_twitch
    from rig.model.params import Load, preset
    if sys.argv[2] == "SIGTERM":  # as the CLI does: SIGTERM becomes an exception
        def on_term(signum, frame):
            raise SystemExit(143)
        signal.signal(signal.SIGTERM, on_term)
    rec = run_twitch(preset("plantaris"), Load(ke=647.24, M=0.3), duration_s=0.3).recording
    folder = Path(sys.argv[1])
    def progress(done, total):
        print("frame", done, flush=True)
    try:
        R.render_video(rec, folder / "v.mp4", R.RenderOptions(width=160, height=120, fps=30,
                                                              slowmo=10), progress=progress)
        print("finished", flush=True)
    except BaseException as exc:
        print("stopped", type(exc).__name__, sorted(os.listdir(folder)), flush=True)
        raise
"""


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_signal_mid_render_leaves_nothing(tmp_path, sig):
    # the child starts with SIGINT at its default, as from a shell: an ignored SIGINT is
    # inherited across exec, and a test earlier in this worker may have left it ignored
    p = subprocess.Popen([sys.executable, "-c", textwrap.dedent(_SIGNALLED), str(tmp_path), sig],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        for line in p.stdout:
            if line.strip() == "frame 10":  # 90 frames in all: well inside the video
                p.send_signal(getattr(signal, sig))
                break
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    expected = "KeyboardInterrupt" if sig == "SIGINT" else "SystemExit"
    assert f"stopped {expected} []" in out, (out, err)
    # an uncaught KeyboardInterrupt ends Python by SIGINT itself (-2); SystemExit(143): 143
    assert p.returncode == (-signal.SIGINT if sig == "SIGINT" else 143)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- recordings

@pytest.mark.parametrize("signal_name", ["g_N", "x_m", "x1_m", "active_N", "f_N"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_recording_is_divergence(tmp_path, twitch, signal_name, bad):
    values = np.array(getattr(twitch, signal_name), dtype=float)
    values[5000:] = bad  # from t = 5000 * 20 us = 0.1 s on, as after a blow-up
    rec = dataclasses.replace(twitch, **{signal_name: values})
    with pytest.raises(DivergenceError, match=rf"non-finite samples .*{signal_name}.*t = 0\.1 s"):
        R.render_video(rec, tmp_path / "v.mp4", SMALL)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("n", [0, 1, 2, 499])
def test_recording_too_short_for_one_frame(tmp_path, twitch, n):
    # SMALL: a frame is 1/(10*2) = 50 ms and frames = round(duration * 20); 499 samples of
    # 20 us = 9.98 ms -> round(0.1996) = 0 frames.
    with pytest.raises(ParameterError, match=r"recording '.*' is too short to make one frame: "
                                             rf"{n} sample"):
        R.render_video(_truncate(twitch, n), tmp_path / "v.gif", SMALL)
    assert list(tmp_path.iterdir()) == []


def test_recording_of_just_over_half_a_frame_makes_one_frame(tmp_path, twitch):
    import imageio.v2 as iio
    # 1500 samples = 30 ms = 0.6 of a 50 ms frame: round(0.6) = 1 frame.
    out = R.render_video(_truncate(twitch, 1500), tmp_path / "v.gif", SMALL)
    assert len(iio.mimread(str(out))) == 1


def test_duration_shorter_than_half_a_frame_is_refused(tmp_path, twitch):
    opts = dataclasses.replace(SMALL, duration_s=0.02)  # 20 ms < 25 ms, half a 50 ms frame
    with pytest.raises(ParameterError, match=r"duration_s = 0.02 s is too short to make one "
                                             r"frame; allowed: >= 0.025 s"):
        R.render_video(twitch, tmp_path / "v.gif", opts)
    assert list(tmp_path.iterdir()) == []


def test_signals_of_different_lengths_are_refused(tmp_path, twitch):
    rec = dataclasses.replace(twitch, x_m=np.asarray(twitch.x_m)[:-3])
    with pytest.raises(ParameterError, match="signals differ in length"):
        R.render_video(rec, tmp_path / "v.gif", SMALL)


# --------------------------------------------------------------------------- outputs

def test_check_output(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        R.check_output(tmp_path / "no" / "v.mp4")
    (tmp_path / "d.mp4").mkdir()
    with pytest.raises(ParameterError, match="is a folder"):
        R.check_output(tmp_path / "d.mp4")
    with pytest.raises(ParameterError, match="unknown format '.avi'"):
        R.check_output(tmp_path / "v.avi")
    assert R.check_output(tmp_path / "v.mp4") == tmp_path / "v.mp4"


# --------------------------------------------------------------------------- MUJOCO_GL, OSMesa

@pytest.mark.parametrize("value", ["bogus", "osmesa2", "gl"])
def test_bad_mujoco_gl_is_a_one_line_render_error(tmp_path, twitch, monkeypatch, value):
    monkeypatch.setenv("MUJOCO_GL", value)
    for call in (lambda: R.check_options(SMALL),
                 lambda: R.SceneRenderer(64, 48),
                 lambda: R.render_video(twitch, tmp_path / "v.gif", SMALL)):
        with pytest.raises(R.RenderError) as info:
            call()
        msg = str(info.value)
        assert f"MUJOCO_GL = {value!r}" in msg and "osmesa, egl, glfw" in msg and "\n" not in msg
    assert isinstance(info.value, RigError)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", ["osmesa", " OSMesa ", "glfw", "disable", ""])
def test_mujoco_gl_values_that_mujoco_accepts_render(monkeypatch, value):
    monkeypatch.setenv("MUJOCO_GL", value)
    with R.SceneRenderer(64, 48, "osmesa") as r:
        assert r.render(0.0, 0.0).shape == (48, 64, 3)


def test_missing_osmesa_is_a_render_error_with_the_install_line(monkeypatch):
    from rig.output.render import backend
    monkeypatch.setattr(backend, "osmesa_installed", lambda: False)
    for call in (lambda: R.check_options(dataclasses.replace(SMALL, backend="osmesa")),
                 lambda: R.SceneRenderer(64, 48, "osmesa")):
        with pytest.raises(R.RenderError, match=r"apt-get install -y libosmesa6"):
            call()


_IMPORT = """
    import os, sys
    import rig                      # the package itself; may or may not import mujoco
    if "mujoco" in sys.modules:
        print("SKIP rig imports mujoco itself")
        raise SystemExit(0)
    import ctypes.util
    if os.environ.get("HIDE_OSMESA"):
        real = ctypes.util.find_library
        ctypes.util.find_library = lambda name: None if name == "OSMesa" else real(name)
    from rig.errors import RigError
    try:
        import rig.output.render as R
    except RigError as exc:
        print("ERROR", type(exc).__name__, "|", exc)
        raise SystemExit(0)
    print("IMPORTED", os.environ.get("MUJOCO_GL"))
    try:
        R.SceneRenderer(64, 48)
    except RigError as exc:
        print("ERROR", type(exc).__name__, "|", exc)
"""


def _import_in_fresh_process(env: dict) -> str:
    p = _run(_IMPORT, env)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    if p.stdout.startswith("SKIP"):
        pytest.skip(p.stdout.strip())
    return p.stdout


def test_bad_mujoco_gl_at_import_of_mujoco_is_a_render_error():
    # Here rig.output.render is the first to import mujoco, which would raise RuntimeError itself.
    out = _import_in_fresh_process({"MUJOCO_GL": "bogus"})
    assert out.startswith("ERROR RenderError | MUJOCO_GL = 'bogus' is not"), out
    assert len(out.strip().splitlines()) == 1


def test_mujoco_gl_osmesa_without_osmesa_at_import_is_a_render_error():
    # mujoco's own import would fail inside PyOpenGL (AttributeError) without libOSMesa.
    out = _import_in_fresh_process({"MUJOCO_GL": "osmesa", "HIDE_OSMESA": "1"})
    assert out.startswith("ERROR RenderError | OSMesa (software OpenGL) is not installed"), out
    assert "apt-get install -y libosmesa6" in out


def test_unset_mujoco_gl_without_osmesa_imports_and_says_how_to_install():
    from rig.output.render import backend
    if backend._gpu_present():
        pytest.skip("the default backend here is egl (an NVIDIA GPU is present)")
    out = _import_in_fresh_process({"MUJOCO_GL": None, "HIDE_OSMESA": "1"})
    lines = out.splitlines()
    assert lines[0] == "IMPORTED None"  # MUJOCO_GL left unset: mujoco keeps its own default
    assert lines[1].startswith("ERROR RenderError | OSMesa (software OpenGL) is not installed")


def test_unset_mujoco_gl_is_left_unset_and_the_default_backend_renders():
    # the library never sets MUJOCO_GL (only `rig render` does, for its workers)
    out = _import_in_fresh_process({"MUJOCO_GL": None})
    assert out.splitlines() == ["IMPORTED None"], out


_OTHER_BACKEND = """
    import os
    from rig.output import render as R
    if os.environ.get("MAKE_CONTEXT"):
        R.SceneRenderer(64, 48, "osmesa").close()
    try:
        R.check_backend("egl")
    except R.RenderError as exc:
        print("ERROR", exc)
"""


@pytest.mark.parametrize("env, how", [
    ({"MUJOCO_GL": "osmesa"}, "mujoco was imported with MUJOCO_GL = 'osmesa'"),
    ({"MUJOCO_GL": None, "MAKE_CONTEXT": "1"}, "an osmesa context was made in this process"),
])
def test_asking_for_another_backend_than_the_process_has_names_both(env, how):
    # PyOpenGL binds one platform per process: mujoco's import (MUJOCO_GL) or a first context
    p = _run(_OTHER_BACKEND, {"PYOPENGL_PLATFORM": None, **env})
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    msg = p.stdout.strip()
    # the library names its argument (backend=); the command line writes --backend
    assert msg.startswith("ERROR backend = 'egl' is asked for, but this process already "
                          "renders with osmesa"), msg
    assert how in msg and "MUJOCO_GL=egl" in msg and 'backend="osmesa"' in msg
    assert len(msg.splitlines()) == 1

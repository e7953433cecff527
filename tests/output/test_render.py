"""Videos of the rig (rig.output.render, rig render): decode, size, fps, motion, trace, bad options.

Skipped when no OpenGL backend (OSMesa: ``apt-get install -y libosmesa6``) starts here.
"""

from __future__ import annotations

import numpy as np
import pytest

imageio = pytest.importorskip("imageio.v2")

from rig.output import render as R
from rig.cli import main
from rig.workflows.experiments import run_twitch
from rig.model.params import Load, preset
from rig.model.units import GRAM_FORCE_N


pytestmark = pytest.mark.usefixtures("opengl")       # skips when no backend starts (conftest)

W, H, FPS, SLOWMO, MAG = 320, 240, 20.0, 4.0, 10.0
DURATION = 0.25  # s simulated -> 0.25 * 20 * 4 = 20 frames


@pytest.fixture(autouse=True)
def _ffmpeg_reader_without_preexec_fn(monkeypatch):
    # imageio-ffmpeg starts its reader with preexec_fn=os.setpgrp, i.e. Python code in the
    # forked child; with JAX loaded (tests/engines/test_mjx.py) that forks a multithreaded
    # process ("os.fork() was called ... JAX is multithreaded"). Without it, subprocess is a
    # plain fork+exec in C. (The rig's own ffmpeg writer never sets preexec_fn.)
    monkeypatch.setenv("IMAGEIO_FFMPEG_NO_PREVENT_SIGINT", "1")


@pytest.fixture(scope="module")
def mass_twitch():
    # 300 g mass: the load oscillates (paper's Fig. 3), so x changes sign of slope often.
    return run_twitch(preset("plantaris"), Load(ke=647.24, M=0.3), duration_s=DURATION).recording


@pytest.fixture(scope="module")
def video(tmp_path_factory, mass_twitch):
    out = tmp_path_factory.mktemp("v") / "twitch.mp4"
    opts = R.RenderOptions(width=W, height=H, fps=FPS, magnify=MAG, slowmo=SLOWMO)
    R.render_video(mass_twitch, out, opts)
    return out, opts


@pytest.mark.slow
def test_mp4_decodes_with_frame_count_size_fps(video):
    out, opts = video
    reader = imageio.get_reader(str(out))
    frames = [f for f in reader]
    meta = reader.get_meta_data()
    reader.close()
    assert len(frames) == round(DURATION * FPS * SLOWMO)
    assert frames[0].shape == (H, W, 3)
    assert meta["fps"] == pytest.approx(FPS)
    # frames change from one to the next (the load moves, the trace grows)
    diffs = [np.abs(a.astype(int) - b.astype(int)).mean() for a, b in zip(frames, frames[1:])]
    assert min(diffs) > 0


def test_gif_decodes(tmp_path, mass_twitch):
    out = tmp_path / "t.gif"
    R.render_video(mass_twitch, out, R.RenderOptions(width=160, height=120, fps=10, slowmo=2,
                                                     duration_s=0.2))
    frames = imageio.mimread(str(out))
    assert len(frames) == 4 and frames[0].shape[:2] == (120, 160)


def _tag_centroid(frame: np.ndarray, hs: int) -> np.ndarray:
    """Centroid (col, row) of the load's magenta tag in the scene part of a frame."""
    s = frame[:hs].astype(int)
    # lossy video: magenta = strong red and blue, weak green (tolerance for x264 chroma)
    mask = (s[..., 0] > 170) & (s[..., 2] > 170) & (s[..., 1] < 110)
    assert mask.sum() >= 4, "load tag not found"
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()])


@pytest.mark.slow
def test_load_marker_moves_in_proportion_to_displacement(mass_twitch):
    opts = R.RenderOptions(width=W, height=H, fps=FPS, magnify=MAG, slowmo=SLOWMO)
    plan = R.plan_frames(mass_twitch, opts)
    with R.Renderer(plan) as r:
        frames = [r.frame(k) for k in range(plan.n_frames)]
        # pixels per metre of world x at the load, from the camera (independent of the tag)
        p = r.scene.project([[R.LOAD_X, 0, 0], [R.LOAD_X + 0.01, 0, 0]])
    px_per_m = (p[1, 0] - p[0, 0]) / 0.01
    hs = R.scene_height(H)
    c = np.array([_tag_centroid(f, hs) for f in frames])
    shift = c[:, 0] - c[0, 0]
    expected = MAG * (plan.x_m - plan.x_m[0]) * px_per_m
    assert np.ptp(expected) > 10  # the motion spans many pixels
    # tolerance: centroid quantisation of a ~6 px tag, about 0.5 px, plus perspective 1 %
    np.testing.assert_allclose(shift, expected, atol=0.6 + 0.01 * np.ptp(expected))
    assert np.ptp(c[:, 1]) < 0.6  # the load slides along x only


def test_trace_matches_recording(mass_twitch):
    opts = R.RenderOptions(width=W, height=H, fps=FPS, magnify=MAG, slowmo=SLOWMO)
    plan = R.plan_frames(mass_twitch, opts)
    with R.Renderer(plan) as r:
        last = r.frame(plan.n_frames - 1)
    trace = np.all(last == np.array(R.TRACE_RGB, dtype=np.uint8), axis=-1)
    cols = [c for c in plan.trace_cols if trace[:, c].any() and plan.trace_t_s[c - plan.trace_cols[0]] <= plan.t_s[-1]]
    assert len(cols) > 0.8 * plan.trace_cols.size
    rows = np.array([np.nonzero(trace[:, c])[0].mean() for c in cols])
    t_col = plan.trace_t_s[np.asarray(cols) - plan.trace_cols[0]]
    g = np.interp(t_col, mass_twitch.time_s, mass_twitch.g_N)
    # expected row from the axis limits alone (bottom = force_range low)
    left, top, right, bottom = plan.axes_box
    lo, hi = plan.force_range_g
    expect = bottom - (g / GRAM_FORCE_N - lo) / (hi - lo) * (bottom - top)
    # tolerance: a 2 px line, steep parts join columns vertically -> a few px
    assert np.median(np.abs(rows - expect)) < 1.5
    assert np.corrcoef(rows, g)[0, 1] < -0.99  # higher force, higher on screen


@pytest.mark.parametrize("argv, match", [
    (["--width", "4000"], "--width = 4000 px is larger than the offscreen buffer"),
    (["--height", "2000"], "--height = 2000 px is larger than the offscreen buffer"),
    # the library says duration_s, fps, slowmo (its arguments); the command, its flags
    (["--duration", "0.001", "--fps", "10", "--slowmo", "2"],
     "--duration = 0.001 s is too short to make one frame; allowed: >= 0.025 s (half a "
     "frame: a frame is 1/(fps*slowmo) = 50 ms of simulated time at --fps 10 --slowmo 2)"),
])
def test_bad_size(tmp_path, capsys, argv, match):
    out = tmp_path / "v.mp4"
    assert main(["render", "--out", str(out), "--quiet", *argv]) == 2
    assert match in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_unknown_format(tmp_path, capsys):
    assert main(["render", "--out", str(tmp_path / "v.avi"), "--quiet"]) == 2
    assert "unknown format '.avi'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_folder(tmp_path):
    # (a missing folder is the CLI output layer's to create; see test_render_failures)
    import os
    from rig.errors import ParameterError
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores the mode
            pytest.skip("running as root: a read-only folder is writable")
        with pytest.raises(ParameterError, match="not writable"):
            R.check_output(ro / "v.mp4")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_failure_leaves_no_partial_file(tmp_path, mass_twitch, monkeypatch):
    def boom(self, k):
        if k == 3:
            raise RuntimeError("disk full")
        return orig(self, k)
    orig = R.Renderer.frame
    monkeypatch.setattr(R.Renderer, "frame", boom)
    with pytest.raises(RuntimeError):
        R.render_video(mass_twitch, tmp_path / "v.mp4",
                       R.RenderOptions(width=160, height=120, slowmo=2, duration_s=0.2))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_cli_twitch_and_recording(tmp_path, mass_twitch, capsys):
    rec = mass_twitch.save(tmp_path / "r.npz")
    out = tmp_path / "r.gif"
    assert main(["render", "--recording", str(rec), "--out", str(out), "--width", "160",
                 "--height", "120", "--fps", "10", "--slowmo", "2", "--duration", "0.1",
                 "--quiet"]) == 0
    assert len(imageio.mimread(str(out))) == 2
    out2 = tmp_path / "train.mp4"
    assert main(["render", "--train", "regular", "--rate", "20", "--duration", "0.1",
                 "--out", str(out2), "--width", "160", "--height", "120", "--fps", "10",
                 "--slowmo", "2", "--quiet"]) == 0
    assert imageio.get_reader(str(out2)).count_frames() == 2


def test_no_traceback_at_exit_with_unclosed_renderer():
    import subprocess
    import sys
    code = ("from rig.output import render as R\n"
            "r = R.SceneRenderer(64, 48); r.render(0.0, 0.0)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr

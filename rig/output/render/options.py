"""What a video looks like (RenderOptions), and the checks made before any work."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from rig.errors import ParameterError
from rig.output.render.backend import BACKENDS, check_backend
from rig.output.render.scene import SCENE_XML

#: Video formats, by file suffix.
FORMATS = (".mp4", ".gif")


@dataclass(frozen=True)
class RenderOptions:
    """What the video looks like; none of it changes the simulation.

    Attributes
    ----------
    width, height : int
        Frame size, px (even; at most the scene's offscreen buffer).
    fps : float
        Frames per second of the video, 1/s.
    magnify : float
        Motion magnification of the drawing (real displacements are ~1 mm).
    slowmo : float
        Slow-motion factor: one second of simulation lasts ``slowmo`` s of video.
    duration_s : float or None
        Simulated time shown, s (None: the whole recording).
    backend : str or None
        ``"osmesa"``, ``"egl"`` or None (:func:`rig.output.render.default_backend`).
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    magnify: float = 10.0
    slowmo: float = 10.0
    duration_s: float | None = None
    backend: str | None = None

    def caption(self) -> str:
        """The statement of magnification and slow motion, e.g. ``motion x10, 1/10 speed``."""
        return f"motion x{self.magnify:g}, 1/{self.slowmo:g} speed"

    @property
    def frame_interval_s(self) -> float:
        """Simulated time between two frames, s: ``1 / (fps * slowmo)``."""
        return 1.0 / (self.fps * self.slowmo)


def offscreen_size(scene_xml: Path = SCENE_XML) -> tuple[int, int]:
    """(offwidth, offheight) of the scene, px."""
    m = mujoco.MjSpec.from_file(str(scene_xml)).compile()
    return int(m.vis.global_.offwidth), int(m.vis.global_.offheight)


def check_options(opts: RenderOptions, out: str | os.PathLike | None = None,
                  scene_xml: Path = SCENE_XML) -> None:
    """Validate options, the OpenGL set-up and the output path before any work is done.

    Raises
    ------
    ParameterError
        Naming the argument (``width`` ...; the command line writes its flag), the value and what is allowed.
    RenderError
        A bad ``$MUJOCO_GL`` or a missing OpenGL library (:func:`rig.output.render.check_backend`).
    """
    offw, offh = offscreen_size(scene_xml)
    for name, v, cap in (("width", opts.width, offw), ("height", opts.height, offh)):
        if not isinstance(v, (int, np.integer)) or v < 32 or v % 2:
            raise ParameterError(f"{name} = {v!r} px is out of range; allowed: an even "
                                 f"integer from 32 to {cap} px", arguments=(name,))
        if v > cap:
            attr = "offwidth" if name == "width" else "offheight"
            raise ParameterError(
                f"{name} = {v} px is larger than the offscreen buffer ({cap} px); allowed: "
                f"<= {cap} px, or raise <global {attr}=...> in {scene_xml}", arguments=(name,))
    for name, v, hi in (("fps", opts.fps, 240.0), ("magnify", opts.magnify, 1e4),
                        ("slowmo", opts.slowmo, 1e4)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= hi):
            raise ParameterError(f"{name} = {v!r} is out of range; allowed: > 0 and <= {hi:g}",
                                 arguments=(name,))
    if opts.duration_s is not None:
        if not (math.isfinite(opts.duration_s) and opts.duration_s > 0):
            raise ParameterError(f"duration_s = {opts.duration_s!r} s is out of range; "
                                 "allowed: > 0 s", arguments=("duration_s",))
        if frame_count(opts.duration_s, opts.fps, opts.slowmo) < 1:
            raise ParameterError(
                f"duration_s = {opts.duration_s:g} s is too short to make one frame; allowed: "
                f">= {0.5 * opts.frame_interval_s:.3g} s (half a frame: a frame is "
                f"1/(fps*slowmo) = {1e3 * opts.frame_interval_s:.3g} ms of simulated time at "
                f"fps {opts.fps:g} slowmo {opts.slowmo:g})",
                arguments=("duration_s", "fps", "slowmo"))
    if opts.backend is not None and opts.backend not in BACKENDS:
        raise ParameterError(f"backend = {opts.backend!r} is not known; allowed: "
                             f"{', '.join(BACKENDS)}", arguments=("backend",))
    check_backend(opts.backend)
    if out is not None:
        check_output(out)


def frame_count(duration_s: float, fps: float, slowmo: float) -> int:
    """Frames of a video that shows ``duration_s`` of simulated time, s.

    ``round(duration_s * fps * slowmo)``: frame k shows ``k / (fps * slowmo)``.
    """
    return int(round(duration_s * fps * slowmo))


def check_output(out: str | os.PathLike) -> Path:
    """Check the video path: a known suffix, an existing writable folder, no folder or device.

    Raises
    ------
    ParameterError
        Naming ``out``, the path and what is wrong.
    """
    path = Path(out)
    if path.suffix.lower() not in FORMATS:
        raise ParameterError(f"out = {str(path)!r}: unknown format {path.suffix or '(none)'!r}; "
                             f"allowed: {', '.join(FORMATS)}", arguments=("out",))
    folder = path.parent
    if not folder.is_dir():
        raise ParameterError(f"out = {str(path)!r}: folder {str(folder)!r} does not exist", arguments=("out",))
    if path.exists() and not path.is_file():
        kind = "a folder" if path.is_dir() else "not a regular file"
        raise ParameterError(f"out = {str(path)!r} is {kind}; allowed: a new or regular "
                             f"{path.suffix.lower()} file", arguments=("out",))
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ParameterError(f"out = {str(path)!r} is not writable", arguments=("out",))
    return path

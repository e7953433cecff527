"""Headless videos of the rig: the lab drawing moving with a Recording.

Each frame is the scene (top) over a live trace of the transducer force with
the stimulus marks (bottom); the caption states the magnification and the
slow motion ("motion x10, 1/10 speed"). Nothing is re-simulated:
magnification and slow motion change the picture only.

Modules, one job each:

- :mod:`~rig.output.render.backend`: the OpenGL backend (osmesa or egl), its
  contexts, and ``MUJOCO_GL`` (read, never set: a value the rig cannot use is a
  :class:`RenderError`, also when it would break ``import mujoco``, and so is
  asking for one backend in a process already bound to the other);
- :mod:`~rig.output.render.scene`: :class:`SceneRenderer`, the schematic drawing;
- :mod:`~rig.output.render.options`: :class:`RenderOptions` and the checks made
  before any work;
- :mod:`~rig.output.render.frames`: the :class:`FramePlan` sampled from a Recording,
  the trace panel and the frame :class:`Renderer`;
- :mod:`~rig.output.render.encode`: the mp4 (ffmpeg) and gif (Pillow) writers, whose
  every failure is a :class:`VideoWriteError` (an OSError);
- :mod:`~rig.output.render.video`: frames in order, :func:`render_video` (all or
  nothing at the path it is given).

Public names are re-exported here, one per line.

Examples
--------
The options change the picture only; the caption states them:

>>> from rig.output.render import RenderOptions, render_video
>>> opts = RenderOptions(width=320, height=240, magnify=10, slowmo=4)
>>> opts.caption()
'motion x10, 1/4 speed'

Writing the video needs an OpenGL backend and a Recording (``rig.simulate``):

>>> render_video(recording, "twitch.mp4", opts)  # doctest: +SKIP
PosixPath('twitch.mp4')
"""

# backend first: it imports mujoco before rig.model does, turning GL failures into RenderError.
from rig.output.render.backend import BACKENDS
from rig.output.render.backend import INSTALL_HINT
from rig.output.render.backend import MUJOCO_GL_VALUES
from rig.output.render.backend import RenderError
from rig.output.render.backend import bound_backend
from rig.output.render.backend import check_backend
from rig.output.render.backend import default_backend
from rig.output.render.backend import gl_env
from rig.output.render.backend import make_context
from rig.output.render.backend import osmesa_installed
from rig.output.render.scene import ELEMENT_RGBA
from rig.output.render.scene import KE_BOTTOM_Z
from rig.output.render.scene import KE_TOP_Z
from rig.output.render.scene import KE_X
from rig.output.render.scene import LEGEND
from rig.output.render.scene import LOAD_HALF
from rig.output.render.scene import LOAD_TAG_RGB
from rig.output.render.scene import LOAD_X
from rig.output.render.scene import NODE1_X
from rig.output.render.scene import PULLEY_R
from rig.output.render.scene import PULLEY_X
from rig.output.render.scene import PULLEY_Z
from rig.output.render.scene import ROW_B
from rig.output.render.scene import ROW_CE
from rig.output.render.scene import ROW_KP
from rig.output.render.scene import SCENE_XML
from rig.output.render.scene import SceneRenderer
from rig.output.render.scene import VIEW_BOX
from rig.output.render.options import FORMATS
from rig.output.render.options import RenderOptions
from rig.output.render.options import check_options
from rig.output.render.options import check_output
from rig.output.render.options import frame_count
from rig.output.render.options import offscreen_size
from rig.output.render.encode import VideoWriteError
from rig.output.render.frames import LABELS
from rig.output.render.frames import SCENE_FRACTION
from rig.output.render.frames import SIGNALS
from rig.output.render.frames import TRACE_RGB
from rig.output.render.frames import FramePlan
from rig.output.render.frames import Renderer
from rig.output.render.frames import check_recording
from rig.output.render.frames import frame_times
from rig.output.render.frames import max_magnify
from rig.output.render.frames import plan_frames
from rig.output.render.frames import record_duration_s
from rig.output.render.frames import recording_label
from rig.output.render.frames import scene_height
from rig.output.render.video import default_workers
from rig.output.render.video import iter_frames
from rig.output.render.video import render_video

__all__ = [
    "BACKENDS",
    "ELEMENT_RGBA",
    "FORMATS",
    "FramePlan",
    "INSTALL_HINT",
    "KE_BOTTOM_Z",
    "KE_TOP_Z",
    "KE_X",
    "LABELS",
    "LEGEND",
    "LOAD_HALF",
    "LOAD_TAG_RGB",
    "LOAD_X",
    "MUJOCO_GL_VALUES",
    "NODE1_X",
    "PULLEY_R",
    "PULLEY_X",
    "PULLEY_Z",
    "ROW_B",
    "ROW_CE",
    "ROW_KP",
    "RenderError",
    "RenderOptions",
    "Renderer",
    "SCENE_FRACTION",
    "SCENE_XML",
    "SIGNALS",
    "SceneRenderer",
    "TRACE_RGB",
    "VIEW_BOX",
    "VideoWriteError",
    "bound_backend",
    "check_backend",
    "check_options",
    "check_output",
    "check_recording",
    "default_backend",
    "default_workers",
    "frame_count",
    "frame_times",
    "gl_env",
    "iter_frames",
    "make_context",
    "max_magnify",
    "offscreen_size",
    "osmesa_installed",
    "plan_frames",
    "record_duration_s",
    "recording_label",
    "render_video",
    "scene_height",
]

"""
A video of a twitch
===================

``rig render`` draws the rig as a lab schematic moving with a recording, with a
live trace of the transducer force below it. Here a 0.3 s twitch of plantaris
pulling 300 g on a 66 g/mm spring, at 320x240 and x10 slow motion, written as an
MP4; three of its frames are shown. Needs an offscreen OpenGL backend
(``MUJOCO_GL=osmesa``, set before MuJoCo is first imported; ``scripts/docs.sh``
does it).
"""

import tempfile
from pathlib import Path

import imageio.v3 as iio
import matplotlib.pyplot as plt

import rig
from rig.output.render import RenderOptions, render_video

tw = rig.twitch(rig.preset("plantaris"), rig.Load.from_paper_units(ke=66, M=300),
                duration_s=0.3)
video = Path(tempfile.mkdtemp()) / "twitch.mp4"
render_video(tw.recording, video, RenderOptions(width=320, height=240, fps=30, magnify=10,
                                                slowmo=10))
frames = iio.imread(video)           # (n_frames, height, width, 3)
print(f"{video.name}: {frames.shape[0]} frames of {frames.shape[2]}x{frames.shape[1]}")

fig, axes = plt.subplots(1, 3, figsize=(9, 2.6), layout="constrained")
for ax, k in zip(axes, (0, frames.shape[0] // 6, frames.shape[0] // 2)):
    ax.imshow(frames[k])
    ax.set_title(f"frame {k}")
    ax.axis("off")
plt.show()

"""Encoders of the videos: mp4 through ffmpeg, gif through Pillow; every failure raised.

mp4. Frames go as raw RGB through a pipe into the ffmpeg binary that
imageio-ffmpeg ships, with the arguments imageio's FFMPEG writer uses for
``codec="libx264", pixelformat="yuv420p", quality=8, macro_block_size=1``
(``-crf 10``). The rig runs ffmpeg itself because imageio-ffmpeg does not
look at ffmpeg's exit status: at a full disk or a file-size limit ffmpeg
exits with status 229 and a truncated file, and imageio returned normally.
Here a non-zero status, or a closed pipe, is a :class:`VideoWriteError`
carrying ffmpeg's last error line. ffmpeg runs in its own session, so a
Ctrl-C reaches only Python, which stops ffmpeg (:meth:`Mp4Writer.abort`).

gif. All frames are saved at :meth:`GifWriter.close` by one Pillow call (what
imageio's pillow plugin does), so a failure is raised once, there.
"""

from __future__ import annotations

import re
import signal
import subprocess
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np

#: ffmpeg's ``-crf`` for imageio's ``quality=8``: ``int((1 - 8 / 10) * 51)``.
MP4_CRF = 10


class VideoWriteError(OSError):
    """The video file could not be written (a full disk, a file-size limit, ffmpeg failed).

    ``strerror`` is the reason in one line and ``filename`` the path, so a
    caller can name its own path; ``str()`` gives both.
    """

    def __str__(self) -> str:
        return f"cannot write the video {str(self.filename)!r}: {self.strerror}"


def write_error(path: Path, exc: OSError) -> VideoWriteError:
    """A :class:`VideoWriteError` (one line) for an OSError met while writing ``path``."""
    if isinstance(exc, VideoWriteError):
        return exc
    reason = exc.strerror or (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    return VideoWriteError(exc.errno, reason, str(path))


class Mp4Writer:
    """H.264 mp4 through an ffmpeg pipe; a resource: :meth:`close` or :meth:`abort` it.

    Parameters
    ----------
    path : pathlib.Path
        The file (ffmpeg overwrites it).
    width, height : int
        Frame size, px.
    fps : float
        Frames per second, 1/s.
    """

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        import imageio_ffmpeg
        self.path, self.shape = Path(path), (int(height), int(width), 3)
        fps_arg = str(Fraction(fps).limit_denominator())
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo",
               "-s", f"{int(width)}x{int(height)}", "-pix_fmt", "rgb24", "-r", fps_arg,
               "-i", "-", "-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p",
               "-crf", str(MP4_CRF), "-v", "error", str(self.path)]
        # stderr to a file, not a pipe: a flood of messages cannot block ffmpeg
        self._err = tempfile.TemporaryFile()
        try:
            self._p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                       stderr=self._err, start_new_session=True)
        except OSError as exc:
            self._err.close()
            raise write_error(self.path, exc) from None

    def append(self, frame: np.ndarray) -> None:
        """Send one RGB frame (height, width, 3) uint8."""
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.shape != self.shape:
            raise ValueError(f"frame of shape {frame.shape}; expected {self.shape}")
        try:
            self._p.stdin.write(memoryview(frame).cast("B"))
        except (BrokenPipeError, ValueError, OSError):  # ffmpeg ended early
            self._finish()
            raise self._failure() from None

    def close(self) -> None:
        """Finish the file; raise :class:`VideoWriteError` unless ffmpeg succeeded."""
        if self._finish() != 0:
            raise self._failure()
        self._err.close()

    def abort(self) -> None:
        """Stop ffmpeg at once (the file is the caller's to remove)."""
        if self._p.poll() is None:
            self._p.kill()
        self._finish()
        self._err.close()

    def _finish(self) -> int:
        try:
            self._p.stdin.close()
        except OSError:
            pass
        return self._p.wait()

    def _failure(self) -> VideoWriteError:
        self._err.seek(0)
        text = self._err.read().decode(errors="replace")
        self._err.close()
        lines = [re.sub(r"^\[[^\]]*\]\s*", "", ln).strip() for ln in text.splitlines()]
        lines = [ln for ln in lines if ln and not ln.startswith("Last message repeated")]
        rc = self._p.returncode
        how = (f"ffmpeg was killed by {_signal_name(-rc)}" if rc < 0
               else f"ffmpeg exited with status {rc}")
        return VideoWriteError(None, f"{how}: {lines[-1]}" if lines else how, str(self.path))


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class GifWriter:
    """Animated gif through Pillow, written at :meth:`close`.

    Parameters
    ----------
    path : pathlib.Path
        The file.
    fps : float
        Frames per second, 1/s (each frame lasts ``1000 / fps`` ms, looped).
    """

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.duration_ms = Path(path), 1000.0 / fps
        self._frames: list = []

    def append(self, frame: np.ndarray) -> None:
        """Keep one RGB frame (height, width, 3) uint8."""
        from PIL import Image
        self._frames.append(Image.fromarray(np.asarray(frame, dtype=np.uint8)))

    def close(self) -> None:
        """Write the file; raise :class:`VideoWriteError` when that fails."""
        frames, self._frames = self._frames, []
        if not frames:
            return
        try:
            frames[0].save(self.path, format="GIF", save_all=True, append_images=frames[1:],
                           duration=self.duration_ms, loop=0)
        except OSError as exc:
            raise write_error(self.path, exc) from None

    def abort(self) -> None:
        """Drop the frames; nothing is written."""
        self._frames = []


def open_writer(path: Path, width: int, height: int, fps: float):
    """The writer for ``path`` by its suffix: :class:`Mp4Writer` or :class:`GifWriter`."""
    if Path(path).suffix.lower() == ".mp4":
        return Mp4Writer(path, width, height, fps)
    return GifWriter(path, fps)

"""Videos: frames in order (serial or in worker processes), encoded to mp4 or gif.

Output. :func:`render_video` writes exactly the path it is given, and on any
exception (KeyboardInterrupt and SystemExit included) removes what it wrote
before re-raising, so a failed render leaves nothing at that path. It does
not stage the file itself: a caller that wants the file to appear atomically
(the CLI's output layer) renders into a staging folder and moves the file. A
SIGKILL, or a SIGTERM while Python's default handler is in place, ends the
process without clean-up and can leave a partial file. Write failures (a
full disk) are raised as :class:`VideoWriteError`, an OSError with a one-line
message (:mod:`rig.output.render.encode` says why the rig runs ffmpeg itself). The GL
contexts are closed in every case.

Parallel frames. ``render_video(..., workers=N)`` renders interleaved frames
in N spawned processes, each with its own context (see
scripts/bench_render.py for the serial/parallel ratio on this machine).
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import signal
from pathlib import Path

from rig.io.recording import Recording
from rig.output.render.backend import check_backend, make_context
from rig.output.render.encode import VideoWriteError, open_writer, write_error
from rig.output.render.frames import FramePlan, Renderer, plan_frames
from rig.output.render.options import RenderOptions, check_options

__all__ = ["VideoWriteError", "default_workers", "iter_frames", "render_video"]

# --------------------------------------------------------------------------- parallel workers

_WORKER: Renderer | None = None
_WORKER_ERROR: BaseException | None = None


def _worker_init(plan: FramePlan) -> None:
    """Open the worker's Renderer; an error is kept and raised by the first frame.

    (An initializer that raises makes multiprocessing.Pool start new workers
    forever, so the error travels back with a frame instead.)
    """
    global _WORKER, _WORKER_ERROR
    from multiprocessing.util import Finalize
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        _WORKER = Renderer(plan)
    except Exception as exc:  # noqa: BLE001 - re-raised in _worker_frame
        _WORKER_ERROR = exc
        return
    Finalize(_WORKER, _WORKER.close, exitpriority=10)


def _worker_frame(k: int):
    if _WORKER_ERROR is not None:
        raise _WORKER_ERROR
    return _WORKER.frame(k)


def default_workers() -> int:
    """Processes for frames: 1 (serial).

    llvmpipe (OSMesa) already renders on all cores, and spawning workers costs
    an import of mujoco and matplotlib each: scripts/bench_render.py measured
    on 2 cores, for the 150-frame 0.5 s twitch at 640x480, 5.97 s serial vs
    10.89 s with 2 processes (ratio 0.55), so serial is the default.
    """
    return 1


def iter_frames(plan: FramePlan, workers: int = 1):
    """Yield the frames in order, rendered in ``workers`` processes (1: here).

    Close the generator (``contextlib.closing``) when stopping early: that
    closes the Renderer or stops the workers.

    Raises
    ------
    RenderError
        No OpenGL backend (checked here before any worker starts).
    """
    if workers <= 1 or plan.n_frames < 2 * workers:
        with Renderer(plan) as r:
            for k in range(plan.n_frames):
                yield r.frame(k)
        return
    # Start a context here first: a backend that cannot start fails once, here, with
    # its message. The workers are told the backend itself, not through MUJOCO_GL (the
    # library leaves the environment alone); they inherit PYOPENGL_PLATFORM, which
    # mujoco's backend module has just set here, so their PyOpenGL binds the same one.
    backend = check_backend(plan.options.backend)
    make_context(backend, 32, 32).free()
    plan = dataclasses.replace(plan, options=dataclasses.replace(plan.options, backend=backend))
    ctx = multiprocessing.get_context("spawn")
    pool = ctx.Pool(workers, initializer=_worker_init, initargs=(plan,))
    try:
        yield from pool.imap(_worker_frame, range(plan.n_frames), chunksize=2)
        pool.close()
        pool.join()
    finally:
        pool.terminate()


# --------------------------------------------------------------------------- writing

def _remove(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:  # already gone, or not ours to remove: the original error matters
        pass


def _encode(plan: FramePlan, path: Path, workers: int, progress) -> None:
    """Render and encode every frame into ``path`` (which exists and is ours)."""
    o = plan.options
    frames = iter_frames(plan, workers)
    with contextlib.closing(frames):  # closes the Renderer (or stops the workers) on error
        writer = open_writer(path, o.width, o.height, o.fps)
        try:
            for k, frame in enumerate(frames):
                writer.append(frame)
                if progress is not None:
                    progress(k + 1, plan.n_frames)
            writer.close()
        except BaseException:
            writer.abort()  # also after a failed close: ffmpeg is never left running
            raise


def render_video(rec: Recording, out: str | os.PathLike, opts: RenderOptions = RenderOptions(),
                 *, workers: int | None = None, progress=None) -> Path:
    """Write a video of a Recording (mp4 or gif, by the suffix of ``out``).

    All checks come first; the file is then written at ``out`` itself and
    removed again if anything fails, so either the whole video is there or
    nothing is (see the module docstring for what SIGKILL can leave).

    Parameters
    ----------
    rec : Recording
        What to show (not re-simulated).
    out : path
        ``.mp4`` or ``.gif``; an existing regular file there is replaced.
    opts : RenderOptions
        Size, fps, magnification, slow motion, duration, backend.
    workers : int, optional
        Rendering processes (default :func:`default_workers`).
    progress : callable, optional
        ``progress(frames_done, frames_total)``.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ParameterError
        Bad options or output path, or a recording too short to make one frame.
    DivergenceError
        A recording with non-finite samples.
    RenderError
        No OpenGL backend (a bad ``MUJOCO_GL``, OSMesa missing).
    VideoWriteError
        (an OSError) The video could not be written (one-line message).
    """
    check_options(opts, out)
    path = Path(out)
    plan = plan_frames(rec, opts)
    workers = default_workers() if workers is None else max(1, int(workers))
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o666)
    except OSError as exc:
        raise write_error(path, exc) from None
    try:
        os.close(fd)
        _encode(plan, path, workers, progress)
    except BaseException:
        _remove(path)
        raise
    return path

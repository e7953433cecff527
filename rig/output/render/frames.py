"""Frames of a video: the FramePlan sampled from a Recording, the trace panel, the Renderer.

Each frame is the scene (top, :class:`rig.output.render.SceneRenderer`) over a live
trace of the transducer force with the stimulus marks (bottom); the caption
states the magnification and the slow motion ("motion x10, 1/10 speed").
Frame k shows simulated time ``k / (fps * slowmo)``; the positions are
interpolated from the Recording, never re-simulated.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rig.errors import DivergenceError, ParameterError
from rig.io.recording import Recording
from rig.model.units import GRAM_FORCE_N
from rig.output.render.options import RenderOptions, frame_count
from rig.output.render.scene import (
    ELEMENT_RGBA,
    KE_X,
    LEGEND,
    LOAD_X,
    PULLEY_X,
    ROW_B,
    ROW_CE,
    ROW_KP,
    SceneRenderer,
)

#: Fraction of the frame height taken by the scene (the trace gets the rest).
SCENE_FRACTION = 0.62
#: Colour of the live force trace, RGB (unique in the frame: tests find it).
TRACE_RGB = (20, 60, 200)
#: Per-sample signals of a Recording that must be finite to be drawn.
SIGNALS = ("time_s", "g_N", "f_N", "x_m", "x1_m", "active_N")

@dataclass(frozen=True, eq=False)
class FramePlan:
    """Everything a frame needs, sampled from a Recording (small, picklable).

    Attributes
    ----------
    t_s : numpy.ndarray
        Simulated time of each frame, s (frame k at ``k / (fps * slowmo)``).
    x1_m, x_m : numpy.ndarray
        Length changes at the frame times, m (not magnified).
    active_frac : numpy.ndarray
        Active-state force at the frame times over its maximum in the record (0..1).
    stim_s : numpy.ndarray
        Stimulus times, s.
    trace_cols, trace_rows : numpy.ndarray
        Pixel column and row (in the whole frame) of the force trace, one per
        column of the trace axes.
    trace_t_s : numpy.ndarray
        Simulated time of each trace column, s.
    title : str
        What is shown (muscle, load, stimulus).
    """

    t_s: np.ndarray
    x1_m: np.ndarray
    x_m: np.ndarray
    active_frac: np.ndarray
    stim_s: np.ndarray
    trace_cols: np.ndarray
    trace_rows: np.ndarray
    trace_t_s: np.ndarray
    title: str
    options: RenderOptions
    background: np.ndarray = field(repr=False)  # trace panel, (H - Hs, W, 3) uint8
    axes_box: tuple = ()                          # (left, top, right, bottom) px in the frame
    force_range_g: tuple = ()                     # (low, high) of the trace axis, g weight
    time_range_s: tuple = ()

    @property
    def n_frames(self) -> int:
        return int(self.t_s.size)

    @property
    def scene_height(self) -> int:
        return scene_height(self.options.height)

    def force_to_row(self, g_N):
        """Frame row of a transducer force, N (the mapping of the trace axes)."""
        left, top, right, bottom = self.axes_box
        lo, hi = self.force_range_g
        return bottom - (np.asarray(g_N) / GRAM_FORCE_N - lo) / (hi - lo) * (bottom - top)

    def time_to_col(self, t_s):
        """Frame column of a simulated time, s."""
        left, top, right, bottom = self.axes_box
        t0, t1 = self.time_range_s
        return left + (np.asarray(t_s) - t0) / (t1 - t0) * (right - left)


def scene_height(height: int) -> int:
    """Rows of the frame taken by the scene (even), px."""
    return int(2 * round(SCENE_FRACTION * height / 2))


def frame_times(duration_s: float, fps: float, slowmo: float) -> np.ndarray:
    """Simulated time of each frame, s: ``round(duration * fps * slowmo)`` frames."""
    n = max(1, frame_count(duration_s, fps, slowmo))
    return np.arange(n) / (fps * slowmo)


def recording_label(rec: Recording) -> str:
    """How messages name a Recording: ``recording 'twitch'`` (its ``meta['name']``)."""
    name = rec.meta.get("name") if isinstance(rec.meta, dict) else None
    return f"recording {name!r}" if name else "the recording"


def record_duration_s(rec: Recording) -> float:
    """Simulated time a Recording covers, s: last sample time plus one sample interval."""
    t = np.asarray(rec.time_s, dtype=float)
    return float(t[-1] + rec.sample_interval_s) if t.size else 0.0


def check_recording(rec: Recording, opts: RenderOptions) -> None:
    """Refuse a Recording that cannot make a truthful video.

    Parameters
    ----------
    rec : Recording
        What is to be shown.
    opts : RenderOptions
        The video (its ``fps * slowmo`` sets the simulated time of one frame).

    Raises
    ------
    ParameterError
        Signals of different lengths, or a recording too short to make one
        frame (fewer than 2 samples, or shorter than half a frame interval,
        ``0.5 / (fps * slowmo)`` s; the frame count is ``round(duration * fps * slowmo)``).
    DivergenceError
        Non-finite samples: the simulation that made it diverged, and drawing
        it would show a broken or flat trace.
    """
    label = recording_label(rec)
    lengths = {c: np.asarray(getattr(rec, c)).shape for c in SIGNALS}
    n = np.asarray(rec.time_s).size
    if any(len(shape) != 1 or shape[0] != n for shape in lengths.values()):
        shown = ", ".join(f"{c} {shape}" for c, shape in lengths.items())
        raise ParameterError(f"{label}: its signals differ in length ({shown}); allowed: one "
                             "1-D array per signal, all of the same length")
    finite = {c: np.isfinite(np.asarray(getattr(rec, c), dtype=float)) for c in SIGNALS}
    bad = [c for c in SIGNALS if not finite[c].all()]
    if bad:
        t = np.asarray(rec.time_s, dtype=float)
        k = int(np.argmin(np.all([finite[c] for c in bad], axis=0)))  # first bad sample
        when = f"t = {t[k]:.6g} s" if np.isfinite(t[k]) else f"sample {k}"
        raise DivergenceError(
            f"{label} has non-finite samples (NaN or inf in {', '.join(bad)}, from {when}): the "
            "simulation that made it diverged; nothing was rendered")
    stim = np.asarray(rec.stimulus_times_s, dtype=float)
    if not np.all(np.isfinite(stim)):
        raise DivergenceError(f"{label} has non-finite stimulus times; nothing was rendered")
    try:
        interval = rec.sample_interval_s
    except (KeyError, TypeError, ValueError):
        interval = float("nan")
    if not (math.isfinite(interval) and interval > 0):
        raise ParameterError(f"{label}: sample_interval_s = {rec.meta.get('sample_interval_s')!r} "
                             "s in its meta is not usable; allowed: finite and > 0 s")
    record_s = record_duration_s(rec) if n else 0.0
    if n < 2 or frame_count(record_s, opts.fps, opts.slowmo) < 1:
        raise ParameterError(
            f"{label} is too short to make one frame: {n} sample(s) spanning "
            f"{1e3 * record_s:.3g} ms; allowed: >= 2 samples spanning >= "
            f"{1e3 * 0.5 * opts.frame_interval_s:.3g} ms (half a frame: a frame is "
            f"1/(fps*slowmo) = {1e3 * opts.frame_interval_s:.3g} ms of simulated time at "
            f"--fps {opts.fps:g} --slowmo {opts.slowmo:g})")


def plan_frames(rec: Recording, opts: RenderOptions) -> FramePlan:
    """Sample a Recording for the frames and draw the static trace panel.

    Raises
    ------
    ParameterError, DivergenceError
        From :func:`check_recording`.
    """
    check_recording(rec, opts)
    t = np.asarray(rec.time_s, dtype=float)
    record_s = record_duration_s(rec)
    duration = record_s if opts.duration_s is None else min(opts.duration_s, record_s)
    ft = frame_times(duration, opts.fps, opts.slowmo)
    ft = ft[ft <= t[-1]]
    act = np.asarray(rec.active_N, dtype=float)
    act_max = float(np.max(act)) if np.max(act) > 0 else 1.0
    stim = np.asarray(rec.stimulus_times_s, dtype=float)
    stim = stim[stim < duration]
    x1s = np.interp(ft, t, rec.x1_m)
    xs = np.interp(ft, t, rec.x_m)
    limit = max_magnify(x1s, xs)
    if opts.magnify > limit:
        step = 10.0 ** (math.floor(math.log10(limit)) - 1)  # 2 significant digits, rounded down
        new = round(math.floor(limit / step) * step, 12)
        warnings.warn(f"--magnify {opts.magnify:g} would draw the elements through each other "
                      f"(|x| up to {1e3 * max(np.abs(xs).max(), np.abs(x1s).max()):.2f} mm); "
                      f"using x{new:g}", stacklevel=2)
        opts = dataclasses.replace(opts, magnify=new)
    background, box, frange, trange = _trace_panel(rec, opts, duration, stim)
    left, top, right, bottom = box
    cols = np.arange(int(math.ceil(left)), int(math.floor(right)) + 1)
    ct = trange[0] + (cols - left) / (right - left) * (trange[1] - trange[0])
    g_cols = np.interp(ct, t, rec.g_N)
    rows = bottom - (g_cols / GRAM_FORCE_N - frange[0]) / (frange[1] - frange[0]) * (bottom - top)
    from rig.workflows.experiments import load_label
    stim_text = rec.meta.get("stimulus") or f"{stim.size} stimuli"
    title = f"{stim_text}; load {load_label(rec.load)}"
    return FramePlan(t_s=ft, x1_m=x1s, x_m=xs,
                     active_frac=np.clip(np.interp(ft, t, act) / act_max, 0.0, 1.0), stim_s=stim,
                     trace_cols=cols, trace_rows=rows, trace_t_s=ct, title=title, options=opts,
                     background=background, axes_box=box, force_range_g=frange,
                     time_range_s=trange)


def max_magnify(x1_m, x_m) -> float:
    """Largest magnification at which the drawing stays readable.

    Each drawn element may change its length by at most 60 % of its rest
    length: 0.6 * 0.05 m for the parallel group (x1) and the series spring
    (x - x1), 0.6 * 0.04 m for the external spring (x).
    """
    x1, x = np.abs(np.asarray(x1_m)), np.asarray(x_m)
    lims = [0.03 / max(x1.max(initial=0.0), 1e-12),
            0.03 / max(np.abs(x - np.asarray(x1_m)).max(initial=0.0), 1e-12),
            0.024 / max(np.abs(x).max(initial=0.0), 1e-12)]
    return float(min(lims))



def _trace_panel(rec: Recording, opts: RenderOptions, duration: float, stim: np.ndarray):
    """Static trace panel (axes, faint full curve, stimulus marks, legend) with matplotlib Agg."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    W, H = opts.width, opts.height
    h = H - scene_height(H)
    dpi = 100.0
    fig = Figure(figsize=(W / dpi, h / dpi), dpi=dpi, facecolor="white")
    canvas = FigureCanvasAgg(fig)
    fs = max(5.0, min(10.0, H / 55.0))
    ax = fig.add_axes((0.10, 0.22, 0.58, 0.70))
    t = np.asarray(rec.time_s)
    keep = t <= duration
    g = np.asarray(rec.g_N)[keep] / GRAM_FORCE_N
    t = t[keep]
    lo, hi = float(min(0.0, g.min())), float(max(g.max(), 1e-9))
    pad = 0.08 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    ax.set_xlim(0.0, duration)
    ax.set_ylim(lo, hi)
    ax.plot(t, g, color="0.85", lw=1.0)
    for s in stim:
        ax.axvline(s, color="#d62728", lw=0.8, alpha=0.6)
    if stim.size:
        ax.plot(stim, np.full(stim.size, lo + 0.5 * pad), "^", color="#d62728", ms=fs * 0.6,
                clip_on=False)
    ax.set_xlabel("time (s)   (red: stimuli)", fontsize=fs, labelpad=1)
    ax.set_ylabel("transducer g (g wt)", fontsize=fs, labelpad=1)
    ax.tick_params(labelsize=fs * 0.9, length=2, pad=1)
    handles = [Patch(color=ELEMENT_RGBA[k][:3], label=f"{k}: {text}") for k, text in LEGEND]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(0.70, 0.5), fontsize=fs * 0.9,
               frameon=False, handlelength=1.0, borderaxespad=0.2, labelspacing=0.25)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    # axes box in frame pixels (matplotlib's origin is bottom-left)
    bb = ax.get_window_extent()
    top_off = scene_height(H)
    box = (float(bb.x0), float(top_off + h - bb.y1), float(bb.x1), float(top_off + h - bb.y0))
    return img, box, (lo, hi), (0.0, float(duration))


def _font(size: int):
    from PIL import ImageFont
    try:
        import matplotlib
        path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
        return ImageFont.truetype(str(path), size)
    except Exception:  # noqa: BLE001 - fall back to PIL's bitmap font
        return ImageFont.load_default()


LABELS = (("C (active state)", (0.025, 0, ROW_CE + 0.0095)), ("kp", (0.025, 0, ROW_KP + 0.0095)),
          ("B", (0.017, 0, ROW_B - 0.0105)), ("ki", (0.075, 0, 0.0095)),
          ("M", (LOAD_X, 0, 0.0125)), ("pulley", (PULLEY_X, 0, 0.0085)),
          ("ke", (KE_X + 0.011, 0, -0.045)), ("transducer g", (KE_X, 0, -0.085)))


class Renderer:
    """Frames of a video of the rig: the scene over the live force trace.

    A resource (it holds a :class:`SceneRenderer`): close it, or use ``with``.

    Parameters
    ----------
    plan : FramePlan
        From :func:`plan_frames`.
    """

    def __init__(self, plan: FramePlan) -> None:
        self.plan = plan
        o = plan.options
        self.scene = SceneRenderer(o.width, scene_height(o.height), o.backend)
        try:
            fs = max(8, int(round(o.height / 34)))
            self._font = _font(fs)
            self._small = _font(max(7, int(round(fs * 0.85))))
            self._labels = [(text, self.scene.project(p)[0]) for text, p in LABELS]
        except BaseException:
            self.scene.close()  # never leave a GL context behind
            raise

    def frame(self, k: int) -> np.ndarray:
        """Frame k, RGB (height, width, 3) uint8."""
        from PIL import Image, ImageDraw
        p, o = self.plan, self.plan.options
        hs = scene_height(o.height)
        img = np.empty((o.height, o.width, 3), dtype=np.uint8)
        img[:hs] = self.scene.render(o.magnify * p.x1_m[k], o.magnify * p.x_m[k],
                                     p.active_frac[k])
        img[hs:] = p.background
        pil = Image.fromarray(img)
        draw = ImageDraw.Draw(pil)
        t = p.t_s[k]
        upto = p.trace_t_s <= t
        if np.count_nonzero(upto) >= 2:
            pts = list(zip(p.trace_cols[upto].tolist(), np.round(p.trace_rows[upto]).tolist()))
            draw.line(pts, fill=TRACE_RGB, width=2)
        col = float(p.time_to_col(t))
        left, top, right, bottom = p.axes_box
        draw.line([(col, top), (col, bottom)], fill=(120, 120, 120), width=1)
        for text, (c, r) in self._labels:
            w = draw.textlength(text, font=self._small)
            draw.text((c - w / 2, r - self._small.size / 2), text, fill=(30, 30, 30), font=self._small)
        draw.text((6, 4), p.title, fill=(20, 20, 20), font=self._font)
        draw.text((6, 6 + self._font.size), f"{o.caption()}   t = {1e3 * t:7.1f} ms",
                  fill=(150, 20, 20), font=self._font)
        return np.asarray(pil)

    def close(self) -> None:
        """Free the GL context (safe to call twice)."""
        self.scene.close()

    @property
    def closed(self) -> bool:
        """Whether the GL context has been freed."""
        return self.scene.closed

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


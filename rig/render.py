"""Headless videos of the rig: the lab drawing moving with a Recording.

The picture is made from a *separate* visual model, ``models/scene.xml``
(which includes the physics file ``models/muscle.xml``): for each frame its
qpos is set to ``magnify * x1`` and ``magnify * x`` interpolated from the
Recording at the frame's time, and the elements the physics models as fixed
tendons (springs, dashpot, contractile element) are drawn as user geoms
between the moving bodies. Nothing is re-simulated: magnification and slow
motion change the picture only.

Each frame is the scene (top) over a live trace of the transducer force with
the stimulus marks (bottom); the caption states the magnification and the
slow motion ("motion x10, 1/10 speed").

Backend. OpenGL contexts are made here, not by ``mujoco.Renderer``, so the
choice does not depend on when mujoco was first imported: ``osmesa``
(software, CPU; ``apt-get install -y libosmesa6``) or ``egl`` (GPU). The
default is ``$MUJOCO_GL`` when it names one of them, else EGL when an NVIDIA
device is present, else OSMesa. This module also sets ``MUJOCO_GL`` (when
unset) before it imports mujoco, so worker processes and ``mujoco.Renderer``
agree with it. PyOpenGL binds one platform per process, so a process renders
with one backend only.

Parallel frames. ``render_video(..., workers=N)`` renders interleaved frames
in N spawned processes, each with its own context (see
scripts/bench_render.py for the serial/parallel ratio on this machine).
"""

from __future__ import annotations

import ctypes.util
import glob
import math
import os


def _gpu_present() -> bool:
    return bool(glob.glob("/dev/nvidia[0-9]*"))


def default_backend() -> str:
    """``$MUJOCO_GL`` if it is ``osmesa`` or ``egl``, else egl with an NVIDIA GPU, else osmesa."""
    env = os.environ.get("MUJOCO_GL", "").strip().lower()
    if env in ("osmesa", "egl"):
        return env
    return "egl" if _gpu_present() else "osmesa"


# Must precede the first `import mujoco` to take effect for mujoco.Renderer.
os.environ.setdefault("MUJOCO_GL", default_backend())

import atexit  # noqa: E402
import multiprocessing  # noqa: E402
import weakref  # noqa: E402
import tempfile  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from .errors import ParameterError, RigError  # noqa: E402
from .model import MODELS_DIR  # noqa: E402
from .recording import Recording  # noqa: E402
from .units import GRAM_FORCE_N  # noqa: E402

SCENE_XML = MODELS_DIR / "scene.xml"
#: Video formats, by file suffix.
FORMATS = (".mp4", ".gif")
#: Backends.
BACKENDS = ("osmesa", "egl")
#: Install line printed when no backend works.
INSTALL_HINT = "apt-get install -y libosmesa6"
#: Fraction of the frame height taken by the scene (the trace gets the rest).
SCENE_FRACTION = 0.62
#: Colour of the live force trace, RGB (unique in the frame: tests find it).
TRACE_RGB = (20, 60, 200)
#: Colour of the tag on the load mass, RGB (emissive, so lighting keeps it pure).
LOAD_TAG_RGB = (255, 0, 255)
#: Rest geometry of the drawing, m (see models/scene.xml).
NODE1_X, LOAD_X, LOAD_HALF = 0.05, 0.10, 0.006
ROW_CE, ROW_KP, ROW_B = 0.02, 0.0, -0.02
PULLEY_X, PULLEY_Z, PULLEY_R = 0.135, -0.008, 0.008
KE_X = PULLEY_X + PULLEY_R
KE_TOP_Z, KE_BOTTOM_Z = -0.025, -0.065
#: Visible region that the camera always frames (x min, x max, z min, z max), m.
VIEW_BOX = (-0.012, 0.172, -0.090, 0.046)

ELEMENT_RGBA = {
    "C": (0.85, 0.15, 0.12, 1.0),
    "kp": (0.15, 0.55, 0.22, 1.0),
    "B": (0.45, 0.35, 0.65, 1.0),
    "ki": (0.92, 0.52, 0.08, 1.0),
    "ke": (0.05, 0.55, 0.62, 1.0),
    "M": (0.2, 0.4, 0.9, 1.0),
    "g": (0.25, 0.55, 0.35, 1.0),
    "string": (0.15, 0.15, 0.15, 1.0),
}
LEGEND = (("C", "contractile element"), ("kp", "parallel spring"),
          ("B", "dashpot"), ("ki", "series spring"), ("ke", "external spring"),
          ("M", "load mass"), ("g", "force transducer"))


class RenderError(RigError, RuntimeError):
    """No OpenGL backend could be started, or a video could not be written."""


# --------------------------------------------------------------------------- options, plan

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
        ``"osmesa"``, ``"egl"`` or None (:func:`default_backend`).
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


def offscreen_size(scene_xml: Path = SCENE_XML) -> tuple[int, int]:
    """(offwidth, offheight) of the scene, px."""
    m = mujoco.MjSpec.from_file(str(scene_xml)).compile()
    return int(m.vis.global_.offwidth), int(m.vis.global_.offheight)


def check_options(opts: RenderOptions, out: str | os.PathLike | None = None,
                  scene_xml: Path = SCENE_XML) -> None:
    """Validate options (and the output path) before any work is done.

    Raises
    ------
    ParameterError
        Naming the option (``--width`` ...), the value and what is allowed.
    """
    offw, offh = offscreen_size(scene_xml)
    for name, v, cap in (("width", opts.width, offw), ("height", opts.height, offh)):
        if not isinstance(v, (int, np.integer)) or v < 32 or v % 2:
            raise ParameterError(f"--{name} = {v!r} px is out of range; allowed: an even "
                                 f"integer from 32 to {cap} px")
        if v > cap:
            attr = "offwidth" if name == "width" else "offheight"
            raise ParameterError(
                f"--{name} = {v} px is larger than the offscreen buffer ({cap} px); allowed: "
                f"<= {cap} px, or raise <global {attr}=...> in {scene_xml}")
    for name, v, hi in (("fps", opts.fps, 240.0), ("magnify", opts.magnify, 1e4),
                        ("slowmo", opts.slowmo, 1e4)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= hi):
            raise ParameterError(f"--{name} = {v!r} is out of range; allowed: > 0 and <= {hi:g}")
    if opts.duration_s is not None and not (math.isfinite(opts.duration_s) and opts.duration_s > 0):
        raise ParameterError(f"--duration = {opts.duration_s!r} s is out of range; allowed: > 0 s")
    if opts.backend is not None and opts.backend not in BACKENDS:
        raise ParameterError(f"--backend = {opts.backend!r} is not known; allowed: "
                             f"{', '.join(BACKENDS)}")
    if out is not None:
        check_output(out)


def check_output(out: str | os.PathLike) -> Path:
    """Check the video path: a known suffix, an existing writable folder."""
    path = Path(out)
    if path.suffix.lower() not in FORMATS:
        raise ParameterError(f"--out = {str(path)!r}: unknown format {path.suffix or '(none)'!r}; "
                             f"allowed: {', '.join(FORMATS)}")
    folder = path.parent
    if not folder.is_dir():
        raise ParameterError(f"--out = {str(path)!r}: folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ParameterError(f"--out = {str(path)!r} is not writable")
    return path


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
    n = max(1, int(round(duration_s * fps * slowmo)))
    return np.arange(n) / (fps * slowmo)


def plan_frames(rec: Recording, opts: RenderOptions) -> FramePlan:
    """Sample a Recording for the frames and draw the static trace panel."""
    t = np.asarray(rec.time_s, dtype=float)
    record_s = float(t[-1] + rec.sample_interval_s) if t.size else 0.0
    duration = record_s if opts.duration_s is None else min(opts.duration_s, record_s)
    ft = frame_times(duration, opts.fps, opts.slowmo)
    ft = ft[ft <= t[-1]] if t.size else ft
    act = np.asarray(rec.active_N, dtype=float)
    act_max = float(np.max(act)) if act.size and np.max(act) > 0 else 1.0
    stim = np.asarray(rec.stimulus_times_s, dtype=float)
    stim = stim[stim < duration]
    x1s = np.interp(ft, t, rec.x1_m)
    xs = np.interp(ft, t, rec.x_m)
    limit = max_magnify(x1s, xs)
    if opts.magnify > limit:
        import dataclasses
        import warnings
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
    from .experiments import load_label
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
    import matplotlib
    matplotlib.use("Agg", force=False)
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


# --------------------------------------------------------------------------- GL context

def _make_context(backend: str, width: int, height: int):
    """An OpenGL context of mujoco's osmesa or egl module, made current."""
    if backend == "osmesa" and ctypes.util.find_library("OSMesa") is None:
        raise RenderError(f"OSMesa (software OpenGL) is not installed; install it with "
                          f"`{INSTALL_HINT}` (Debian/Ubuntu), or use --backend egl on a GPU machine")
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.egl import GLContext
        ctx = GLContext(width, height)
        ctx.make_current()
    except Exception as exc:  # noqa: BLE001 - any failure of the GL stack is reported alike
        other = "egl" if backend == "osmesa" else "osmesa"
        raise RenderError(
            f"cannot start the {backend} OpenGL backend ({type(exc).__name__}: {exc}); on a CPU "
            f"machine install OSMesa with `{INSTALL_HINT}`, or try --backend {other} "
            "(MUJOCO_GL/PYOPENGL_PLATFORM must not name another backend)") from None
    return ctx


#: Open renderers, closed at interpreter exit before PyOpenGL is torn down
#: (else the GL context's __del__ prints a traceback during shutdown).
_OPEN: "weakref.WeakSet[SceneRenderer]" = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    for r in list(_OPEN):
        try:
            r.close()
        except Exception:  # noqa: BLE001 - never raise at exit
            pass


class SceneRenderer:
    """Renders the lab drawing of the rig for given x1, x (m, already magnified).

    A resource: call :meth:`close` (or use ``with``) to free the GL context.

    Parameters
    ----------
    width, height : int
        Image size, px (at most the scene's offscreen buffer).
    backend : str, optional
        ``"osmesa"`` or ``"egl"`` (default :func:`default_backend`).

    Examples
    --------
    >>> with SceneRenderer(320, 200) as r:          # doctest: +SKIP
    ...     img = r.render(x1_m=-0.01, x_m=-0.008, active_frac=1.0)
    """

    def __init__(self, width: int, height: int, backend: str | None = None,
                 scene_xml: Path = SCENE_XML) -> None:
        self._ctx = None
        self._mjr = None
        self.width, self.height = int(width), int(height)
        self.backend = backend or default_backend()
        spec = mujoco.MjSpec.from_file(str(scene_xml))
        # Emissive tag on the load's front face: a pure colour that tests can track.
        spec.add_material(name="load_tag", rgba=[c / 255 for c in LOAD_TAG_RGB] + [1.0],
                          emission=1.0, specular=0.0, shininess=0.0)
        spec.body("load").add_geom(name="load_tag", type=mujoco.mjtGeom.mjGEOM_BOX,
                                   size=[0.0025, 0.0004, 0.0025], pos=[0, -0.0066, 0],
                                   material="load_tag", contype=0, conaffinity=0, group=1)
        self.model = spec.compile()
        m = self.model
        m.geom_rgba[m.geom("load_marker").id] = ELEMENT_RGBA["M"]
        self.data = mujoco.MjData(m)
        self._qx1 = int(m.jnt_qposadr[m.joint("x1").id])
        self._qx = int(m.jnt_qposadr[m.joint("x").id])
        self._cam_id = m.camera("side").id
        self._frame_camera()
        offw, offh = m.vis.global_.offwidth, m.vis.global_.offheight
        if self.width > offw or self.height > offh:
            raise ParameterError(f"image {self.width}x{self.height} px is larger than the "
                                 f"offscreen buffer {offw}x{offh} px of {scene_xml}")
        self._ctx = _make_context(self.backend, self.width, self.height)
        _OPEN.add(self)
        self._mjr = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._scn = mujoco.MjvScene(m, maxgeom=400)
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self._cam_id
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)

    # -- camera and projection
    def _frame_camera(self) -> None:
        """Move the camera back along -y until VIEW_BOX fits the image's aspect."""
        m = self.model
        x0, x1, z0, z1 = VIEW_BOX
        half = math.tan(math.radians(m.cam_fovy[self._cam_id]) / 2)
        aspect = self.width / self.height
        d = max((z1 - z0) / (2 * half), (x1 - x0) / (2 * half * aspect))
        m.cam_pos[self._cam_id] = [(x0 + x1) / 2, -d, (z0 + z1) / 2]
        mujoco.mj_kinematics(m, self.data)
        mujoco.mj_camlight(m, self.data)

    def project(self, points_m) -> np.ndarray:
        """Pixel (column, row) of world points (x, y, z), m, in this image."""
        p = np.atleast_2d(np.asarray(points_m, dtype=float))
        c = self.data.cam_xpos[self._cam_id]
        R = self.data.cam_xmat[self._cam_id].reshape(3, 3)
        v = (p - c) @ R
        f = (self.height / 2) / math.tan(math.radians(self.model.cam_fovy[self._cam_id]) / 2)
        col = self.width / 2 + f * v[:, 0] / -v[:, 2]
        row = self.height / 2 - f * v[:, 1] / -v[:, 2]
        return np.column_stack([col, row])

    # -- user geoms
    def _geom(self, gtype, size, pos, rgba, mat=None):
        scn = self._scn
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, gtype, np.asarray(size, float), np.asarray(pos, float),
                            np.eye(3).ravel() if mat is None else mat, np.asarray(rgba, np.float32))
        scn.ngeom += 1
        return g

    def _line(self, p0, p1, width, rgba, gtype=mujoco.mjtGeom.mjGEOM_CAPSULE):
        g = self._geom(gtype, [0, 0, 0], [0, 0, 0], rgba)
        if g is not None:
            mujoco.mjv_connector(g, gtype, width, np.asarray(p0, float), np.asarray(p1, float))

    def _spring(self, p0, p1, rgba, coils=7, amplitude=0.0035, lead=0.004, width=0.0007):
        """Zig-zag spring between two points in the x-z plane: it stretches with them."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        axis = p1 - p0
        length = float(np.linalg.norm(axis))
        u = axis / length
        n = np.array([-u[2], 0.0, u[0]])  # in-plane normal
        lead = min(lead, 0.2 * length)
        a, b = p0 + lead * u, p1 - lead * u
        k = 2 * coils
        s = np.linspace(0, 1, k + 1)
        off = np.zeros(k + 1)
        off[1:-1:2], off[2:-1:2] = amplitude, -amplitude
        pts = a[None] + s[:, None] * (b - a)[None] + off[:, None] * n[None]
        self._line(p0, a, width, rgba)
        for q0, q1 in zip(pts[:-1], pts[1:]):
            self._line(q0, q1, width, rgba)
        self._line(b, p1, width, rgba)

    def _elements(self, x1v: float, xv: float, active_frac: float) -> None:
        """The drawn elements for magnified x1, x (m)."""
        n1, L = NODE1_X + x1v, LOAD_X + xv
        dark = ELEMENT_RGBA["string"]
        cyl = mujoco.mjtGeom.mjGEOM_CYLINDER
        # node bar joining the parallel group, and the wall leads
        self._line([n1, 0, ROW_B], [n1, 0, ROW_CE], 0.0012, dark)
        # contractile element: a box whose colour and thickness show the active state
        a = float(active_frac)
        rest, full = np.array([0.93, 0.80, 0.78, 1.0]), np.array(ELEMENT_RGBA["C"])
        rgba = rest + a * (full - rest)
        x0, x1_ = 0.0015, n1 - 0.0015
        self._geom(mujoco.mjtGeom.mjGEOM_BOX, [(x1_ - x0) / 2, 0.004, 0.0030 + 0.0018 * a],
                   [(x0 + x1_) / 2, 0, ROW_CE], rgba)
        # parallel spring
        self._spring([0, 0, ROW_KP], [n1, 0, ROW_KP], ELEMENT_RGBA["kp"], coils=6, lead=0.006)
        # dashpot: fixed housing (open cylinder) and a piston on a rod from the node
        housing0, housing1 = 0.004, 0.030
        self._line([0, 0, ROW_B], [housing0, 0, ROW_B], 0.0008, dark)
        hr = list(ELEMENT_RGBA["B"][:3]) + [0.45]
        self._line([housing0, 0, ROW_B], [housing1, 0, ROW_B], 0.0052, hr, cyl)
        piston = n1 - 0.030
        self._line([piston, 0, ROW_B], [n1, 0, ROW_B], 0.0008, dark)
        self._line([piston - 0.0008, 0, ROW_B], [piston + 0.0008, 0, ROW_B], 0.0045,
                   ELEMENT_RGBA["B"], cyl)
        # series spring from the node to the load mass
        self._spring([n1, 0, ROW_KP], [L - LOAD_HALF, 0, ROW_KP], ELEMENT_RGBA["ki"], coils=7)
        # string from the load over the pulley, down to the external spring
        self._line([L + LOAD_HALF, 0, 0], [PULLEY_X, 0, PULLEY_Z + PULLEY_R], 0.0005, dark)
        arc = np.linspace(math.pi / 2, 0, 7)
        pts = [[PULLEY_X + PULLEY_R * math.cos(q), -0.0023, PULLEY_Z + PULLEY_R * math.sin(q)]
               for q in arc]
        for q0, q1 in zip(pts[:-1], pts[1:]):
            self._line(q0, q1, 0.0005, dark)
        ke_top = KE_TOP_Z - xv  # the string takes up what the load gives: -x lifts it
        self._line([KE_X, 0, PULLEY_Z], [KE_X, 0, ke_top], 0.0005, dark)
        self._spring([KE_X, 0, ke_top], [KE_X, 0, KE_BOTTOM_Z], ELEMENT_RGBA["ke"], coils=6,
                     amplitude=0.003)
        # pulley spokes turn with the string: angle = -x / r (counter-clockwise for -x)
        th = -xv / PULLEY_R
        for k in range(2):
            q = th + k * math.pi / 2
            dx, dz = 0.0065 * math.cos(q), 0.0065 * math.sin(q)
            self._line([PULLEY_X - dx, -0.0024, PULLEY_Z - dz], [PULLEY_X + dx, -0.0024, PULLEY_Z + dz],
                       0.0007, (0.45, 0.33, 0.15, 1.0))

    def render(self, x1_m: float, x_m: float, active_frac: float = 0.0) -> np.ndarray:
        """RGB image (height, width, 3) uint8 for x1, x already magnified, m."""
        if self._mjr is None:
            raise RuntimeError("render called after close")
        m, d = self.model, self.data
        d.qpos[self._qx1], d.qpos[self._qx] = x1_m, x_m
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        mujoco.mjv_updateScene(m, d, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL,
                               self._scn)
        self._elements(x1_m, x_m, active_frac)
        self._ctx.make_current()
        mujoco.mjr_render(self._rect, self._scn, self._mjr)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        return self._rgb[::-1].copy()

    def close(self) -> None:
        """Free the GL context (safe to call twice)."""
        if self._mjr is not None:
            if self._ctx is not None:
                try:
                    self._ctx.make_current()
                except Exception:  # noqa: BLE001 - closing anyway
                    pass
            self._mjr.free()
            self._mjr = None
        if self._ctx is not None:
            self._ctx.free()
            self._ctx = None

    def __enter__(self) -> "SceneRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - never raise at interpreter exit
            pass


# --------------------------------------------------------------------------- frames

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
        fs = max(8, int(round(o.height / 34)))
        self._font = _font(fs)
        self._small = _font(max(7, int(round(fs * 0.85))))
        self._labels = [(text, self.scene.project(p)[0]) for text, p in LABELS]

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
        self.scene.close()

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --------------------------------------------------------------------------- parallel workers

_WORKER: Renderer | None = None


def _worker_init(plan: FramePlan) -> None:
    global _WORKER
    from multiprocessing.util import Finalize
    _WORKER = Renderer(plan)
    Finalize(_WORKER, _WORKER.close, exitpriority=10)


def _worker_frame(k: int) -> np.ndarray:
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
    """Yield the frames in order, rendered in ``workers`` processes (1: here)."""
    if workers <= 1 or plan.n_frames < 2 * workers:
        with Renderer(plan) as r:
            for k in range(plan.n_frames):
                yield r.frame(k)
        return
    ctx = multiprocessing.get_context("spawn")
    pool = ctx.Pool(workers, initializer=_worker_init, initargs=(plan,))
    try:
        yield from pool.imap(_worker_frame, range(plan.n_frames), chunksize=2)
        pool.close()
        pool.join()
    finally:
        pool.terminate()


def _writer(path: Path, fps: float):
    import imageio.v2 as iio
    if path.suffix.lower() == ".mp4":
        return iio.get_writer(str(path), format="FFMPEG", mode="I", fps=fps, codec="libx264",
                              pixelformat="yuv420p", macro_block_size=1, quality=8,
                              ffmpeg_log_level="error")
    return iio.get_writer(str(path), format="GIF", mode="I", duration=1000.0 / fps, loop=0)


def render_video(rec: Recording, out: str | os.PathLike, opts: RenderOptions = RenderOptions(),
                 *, workers: int | None = None, progress=None) -> Path:
    """Write a video of a Recording (mp4 or gif, by the suffix of ``out``).

    The file is written under a temporary name in the same folder and renamed
    at the end, so a failure leaves no partial file.

    Parameters
    ----------
    rec : Recording
        What to show (not re-simulated).
    out : path
        ``.mp4`` or ``.gif``.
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
    """
    check_options(opts, out)
    path = Path(out)
    plan = plan_frames(rec, opts)
    workers = default_workers() if workers is None else max(1, int(workers))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.stem + ".",
                               suffix=".tmp" + path.suffix.lower())
    os.close(fd)
    try:
        writer = _writer(Path(tmp), opts.fps)
        try:
            for k, frame in enumerate(iter_frames(plan, workers)):
                writer.append_data(frame)
                if progress is not None:
                    progress(k + 1, plan.n_frames)
        finally:
            writer.close()
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path

"""The lab drawing of the rig, rendered offscreen for given x1, x.

The picture is made from a *separate* visual model, ``models/scene.xml``
(which includes the physics file ``models/muscle.xml``): its qpos is set to
the (magnified) x1 and x, and the elements the physics models as fixed
tendons (springs, dashpot, contractile element) are drawn as user geoms
between the moving bodies. Nothing is simulated here.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from rig.errors import ParameterError
from rig.model.builder import MODELS_DIR
from rig.output.render.backend import OPEN, check_backend, make_context

#: The visual model (includes the physics file).
SCENE_XML = MODELS_DIR / "scene.xml"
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


class SceneRenderer:
    """Renders the lab drawing of the rig for given x1, x (m, already magnified).

    A resource: call :meth:`close` (or use ``with``) to free the GL context.

    Parameters
    ----------
    width, height : int
        Image size, px (at most the scene's offscreen buffer).
    backend : str, optional
        ``"osmesa"`` or ``"egl"`` (default :func:`rig.output.render.default_backend`).

    Raises
    ------
    RenderError
        No OpenGL backend (see :func:`rig.output.render.check_backend`).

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
        self.backend = check_backend(backend)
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
        self._ctx = make_context(self.backend, self.width, self.height)
        OPEN.add(self)
        try:
            self._mjr = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        except BaseException:
            self.close()  # the context is freed also when the GL set-up fails
            raise
        self._scn = mujoco.MjvScene(m, maxgeom=400)
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self._cam_id
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)

    @property
    def closed(self) -> bool:
        """Whether the GL context has been freed."""
        return self._ctx is None and self._mjr is None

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
        OPEN.discard(self)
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


"""OpenGL backend of the rig's videos: which one, its contexts, and ``MUJOCO_GL``.

Backends. OpenGL contexts are made here, not by ``mujoco.Renderer``, so the
choice does not depend on when mujoco was first imported: ``osmesa``
(software, CPU; ``apt-get install -y libosmesa6``) or ``egl`` (GPU). The
default is ``$MUJOCO_GL`` when it names one of them, else EGL when an NVIDIA
device is present, else OSMesa. PyOpenGL binds one platform per process, so a
process renders with one backend only.

``MUJOCO_GL``. mujoco reads it once, when it is first imported (mujoco 4.0.1,
``mujoco/rendering/classic/gl_context.py``):

- a value it does not know (``MUJOCO_GL=bogus``) makes ``import mujoco`` raise
  ``RuntimeError('invalid value for environment variable MUJOCO_GL: bogus')``;
- ``MUJOCO_GL=osmesa`` without libOSMesa makes ``import mujoco`` fail inside
  PyOpenGL with ``AttributeError: 'NoneType' object has no attribute 'glGetError'``.

The rig asks for ``osmesa``, ``egl`` or ``glfw`` (mujoco's on-screen default;
the videos are then made with the default offscreen backend) or an unset
variable, and accepts every other value that mujoco accepts on this platform
(``disable``, ``glx`` ...), ignoring case and blanks as mujoco does: the
videos' contexts are the rig's own, so those work too. Any other value, and
the import failures above, become a one-line :class:`RenderError` saying what
to do. The library never sets the variable (a user's session keeps its own
environment); only ``rig render`` sets it, for the processes it starts.

One backend per process. Once mujoco's osmesa or egl module is loaded (by
``import mujoco`` with ``MUJOCO_GL`` naming it, or by a context made earlier),
PyOpenGL is bound to that platform; asking for the other one is then a
:class:`RenderError` naming both (:func:`bound_backend`), raised before any work.
"""

from __future__ import annotations

import atexit
import ctypes.util
import glob
import os
import sys
import weakref

from rig.errors import ParameterError, RigError

#: Backends of the offscreen contexts.
BACKENDS = ("osmesa", "egl")
#: Values of ``$MUJOCO_GL`` that the rig names in its messages (besides unset).
MUJOCO_GL_VALUES = ("osmesa", "egl", "glfw")
#: Every value mujoco's import accepts on this platform (mujoco 4.0.1, gl_context.py).
_MUJOCO_ACCEPTS = ("", "glfw", "enable", "enabled", "on", "true", "1",
                   "disable", "disabled", "off", "false", "0") + {
    "linux": ("glx", "egl", "osmesa"), "win32": ("wgl",), "darwin": ("cgl",)}.get(sys.platform, ())
#: Install line printed when OSMesa is missing.
INSTALL_HINT = "apt-get install -y libosmesa6"


class RenderError(RigError, RuntimeError):
    """No OpenGL backend could be started: a bad ``MUJOCO_GL``, a missing library."""


def _gpu_present() -> bool:
    return bool(glob.glob("/dev/nvidia[0-9]*"))


def osmesa_installed() -> bool:
    """Whether the OSMesa library (software OpenGL) can be found."""
    return ctypes.util.find_library("OSMesa") is not None


def gl_env() -> str:
    """``$MUJOCO_GL`` lower-cased and stripped (``""`` when unset or empty).

    Raises
    ------
    RenderError
        For a value that mujoco does not accept (it would fail at ``import mujoco``).
    """
    raw = os.environ.get("MUJOCO_GL")
    env = (raw or "").strip().lower()
    if env not in _MUJOCO_ACCEPTS:
        raise RenderError(f"MUJOCO_GL = {raw!r} is not an OpenGL backend the rig can use; "
                          f"allowed: {', '.join(MUJOCO_GL_VALUES)} (or unset it: osmesa on a "
                          "CPU, egl with an NVIDIA GPU)")
    return env


def default_backend() -> str:
    """The backend of a render that names none.

    ``$MUJOCO_GL`` if it is ``osmesa`` or ``egl``, else the backend this process
    is already bound to (:func:`bound_backend`), else egl with an NVIDIA GPU,
    else osmesa.

    Raises
    ------
    RenderError
        For a ``$MUJOCO_GL`` that the rig does not accept (see :func:`gl_env`).
    """
    env = gl_env()
    if env in BACKENDS:
        return env
    return bound_backend() or ("egl" if _gpu_present() else "osmesa")


def _osmesa_missing_message(how: str) -> str:
    return (f"OSMesa (software OpenGL) is not installed{how}; install it with "
            f"`{INSTALL_HINT}` (Debian/Ubuntu), or use --backend egl (MUJOCO_GL=egl) on a "
            "GPU machine")


def bound_backend() -> str | None:
    """The backend this process's OpenGL is already bound to, or None if not yet.

    mujoco's ``osmesa`` and ``egl`` modules set ``PYOPENGL_PLATFORM`` and import
    PyOpenGL when they are loaded: by ``import mujoco`` when ``MUJOCO_GL`` named
    one of them then, or by a context made in this process.

    Returns
    -------
    str or None
        ``"osmesa"``, ``"egl"`` or None.
    """
    for name in BACKENDS:
        if f"mujoco.{name}" in sys.modules:
            return name
    return None


def _check_not_bound_to_another(chosen: str) -> None:
    bound = bound_backend()
    if bound is None or bound == chosen:
        return
    # what mujoco read at its first import (mujoco 4.0.1 keeps it in gl_context)
    read = getattr(sys.modules.get("mujoco.rendering.classic.gl_context"), "_MUJOCO_GL", None)
    how = (f"mujoco was imported with MUJOCO_GL = {read!r}" if read == bound
           else f"an {bound} context was made in this process")
    raise RenderError(
        f"backend = {chosen!r} is asked for, but this process already renders with {bound} "
        f"({how}; mujoco reads MUJOCO_GL once, at its first import, and a process renders with "
        f'one backend only); use backend="{bound}", or start a new process with '
        f"MUJOCO_GL={chosen}", arguments=("backend",))


def check_backend(backend: str | None = None) -> str:
    """The backend a render will use, checked before any work is done.

    Parameters
    ----------
    backend : str, optional
        ``"osmesa"``, ``"egl"`` or None (:func:`default_backend`).

    Returns
    -------
    str
        The backend.

    Raises
    ------
    RenderError
        A bad ``$MUJOCO_GL``, OSMesa missing for ``osmesa``, or this process
        already bound to the other backend (:func:`bound_backend`).
    ParameterError
        An unknown backend.
    """
    chosen = default_backend() if backend is None else backend  # validates MUJOCO_GL
    gl_env()  # also when the backend is given
    if chosen not in BACKENDS:
        raise ParameterError(f"backend = {chosen!r} is not known; allowed: "
                             f"{', '.join(BACKENDS)}", arguments=("backend",))
    if chosen == "osmesa" and not osmesa_installed():
        raise RenderError(_osmesa_missing_message(""))
    _check_not_bound_to_another(chosen)
    return chosen


def import_mujoco():
    """Import mujoco, turning the GL set-up failures of its import into :class:`RenderError`.

    Returns
    -------
    module
        ``mujoco``.

    Raises
    ------
    RenderError
        A ``$MUJOCO_GL`` the rig does not accept, or an OpenGL library that
        ``MUJOCO_GL`` names but that cannot be loaded (see the module docstring).
    """
    if "mujoco" in sys.modules:
        return sys.modules["mujoco"]
    env = gl_env()
    if env == "osmesa" and not osmesa_installed():
        raise RenderError(_osmesa_missing_message(" (MUJOCO_GL=osmesa)"))
    try:
        import mujoco
    except ModuleNotFoundError as exc:
        if exc.name == "mujoco":
            raise
        raise _import_error(env, exc) from None
    except Exception as exc:  # noqa: BLE001 - mujoco's GL set-up fails in several ways
        raise _import_error(env, exc) from None
    return mujoco


def _import_error(env: str, exc: BaseException) -> RenderError:
    first = (str(exc).strip().splitlines() or [""])[0]
    return RenderError(
        f"mujoco cannot set up OpenGL with MUJOCO_GL={env or '(unset)'} "
        f"({type(exc).__name__}: {first}); on a CPU machine install OSMesa with "
        f"`{INSTALL_HINT}` and set MUJOCO_GL=osmesa, on a GPU machine set MUJOCO_GL=egl")


def make_context(backend: str, width: int, height: int):
    """An OpenGL context of mujoco's osmesa or egl module, made current.

    Parameters
    ----------
    backend : str
        ``"osmesa"`` or ``"egl"``.
    width, height : int
        Largest image of the context, px.

    Raises
    ------
    RenderError
        When the backend's library is missing, the process is bound to the
        other backend, or the context cannot be made.
    """
    if backend == "osmesa" and not osmesa_installed():
        raise RenderError(_osmesa_missing_message(""))
    _check_not_bound_to_another(backend)
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.egl import GLContext
        ctx = GLContext(width, height)
    except Exception as exc:  # noqa: BLE001 - any failure of the GL stack is reported alike
        raise _context_error(backend, exc) from None
    try:
        ctx.make_current()
    except Exception as exc:  # noqa: BLE001
        ctx.free()
        raise _context_error(backend, exc) from None
    return ctx


def _context_error(backend: str, exc: BaseException) -> RenderError:
    other = "egl" if backend == "osmesa" else "osmesa"
    first = (str(exc).strip().splitlines() or [""])[0]
    return RenderError(
        f"cannot start the {backend} OpenGL backend ({type(exc).__name__}: {first}); on a CPU "
        f"machine install OSMesa with `{INSTALL_HINT}`, or try --backend {other} "
        "(MUJOCO_GL/PYOPENGL_PLATFORM must not name another backend)")


#: Open renderers (anything with ``close()``), closed at interpreter exit before
#: PyOpenGL is torn down (else a GL context's __del__ prints a traceback then).
OPEN: "weakref.WeakSet" = weakref.WeakSet()


def _close_all() -> None:
    for r in list(OPEN):
        try:
            r.close()
        except Exception:  # noqa: BLE001 - never raise at exit
            pass


# Order matters: the exit hook after the first import of mujoco, so that it runs
# before whatever mujoco's import registered (atexit is LIFO).
import_mujoco()
atexit.register(_close_all)

"""Headless MuJoCo rendering: the OpenGL backend, chosen before ``mujoco`` is imported, and
an offscreen renderer that draws a model from a fixed free camera at the target image size.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and PyOpenGL reads
``PYOPENGL_PLATFORM`` once, when ``OpenGL`` is first imported. The env modules that render
(``reach_hard_walls``, ``point_maze``) therefore call :func:`configure_mujoco_gl` before
importing ``mujoco``, Metaworld or Gymnasium-Robotics. The choice, in order:

1. ``MUJOCO_GL`` if set (the user's word is final; ``egl``/``osmesa`` are checked for their library);
2. ``PYOPENGL_PLATFORM`` if set (MuJoCo must use the same platform): ``egl``/``osmesa`` as
   they are, any other (windowing) platform as ``glfw``;
3. off Linux, MuJoCo's own default (CGL on macOS, WGL/GLFW on Windows);
4. ``egl`` where an NVIDIA GPU is present and ``libEGL`` is found;
5. ``osmesa`` (software rendering) where ``libOSMesa`` is found;
6. ``glfw`` where a display is available;
7. otherwise an error naming what to install.

Example (the decision alone, with a fake environment):

>>> choose_gl_backend({}, gpu=False, find_library=lambda name: f"lib{name}.so", system="Linux")
'osmesa'
>>> choose_gl_backend({"MUJOCO_GL": "egl"}, gpu=False, find_library=lambda name: f"lib{name}.so", system="Linux")
'egl'
"""

from __future__ import annotations

import atexit
import ctypes.util
import os
import platform
import shutil
import sys
import warnings
import weakref
from collections.abc import Callable, Mapping, MutableMapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # importing mujoco here would fix its backend before configure_mujoco_gl runs
    import mujoco

#: headless backends -> the shared library each one loads
HEADLESS_LIBRARIES: dict[str, str] = {"egl": "EGL", "osmesa": "OSMesa"}
#: what to install when a backend's library is missing
INSTALL_HINTS: dict[str, str] = {
    "egl": "an NVIDIA driver with EGL support (e.g. `apt-get install libnvidia-gl-<driver version>` or `libegl1`)",
    "osmesa": "`apt-get install libosmesa6` (software rendering, needs the `pyopengl` Python package too)",
    "glfw": "a display (set DISPLAY) or a headless backend: `apt-get install libosmesa6` and MUJOCO_GL=osmesa",
}


def gpu_present() -> bool:
    """Whether an NVIDIA GPU is visible: ``/dev/nvidia0`` exists or ``nvidia-smi`` is on the PATH."""
    return Path("/dev/nvidia0").exists() or shutil.which("nvidia-smi") is not None


def _missing_library_error(backend: str, why: str) -> RuntimeError:
    return RuntimeError(
        f"MuJoCo cannot render with MUJOCO_GL={backend!r}: {why}. Install {INSTALL_HINTS[backend]}, "
        f"or choose another backend with MUJOCO_GL=egl (GPU), osmesa (CPU) or glfw (display)."
    )


def choose_gl_backend(
    environ: Mapping[str, str],
    gpu: bool,
    find_library: Callable[[str], str | None],
    system: str,
) -> str | None:
    """Decide MuJoCo's OpenGL backend (the rules in the module docstring); no side effects.

    :param environ: the environment variables (``MUJOCO_GL``, ``PYOPENGL_PLATFORM``, ``DISPLAY``)
    :param gpu: whether an NVIDIA GPU is present (:func:`gpu_present`)
    :param find_library: ``ctypes.util.find_library``-like lookup of a shared library by name
    :param system: ``platform.system()`` (``"Linux"``, ``"Darwin"``, ``"Windows"``)
    :return: the value for ``MUJOCO_GL``, or ``None`` to leave MuJoCo's platform default
    :raises RuntimeError: when the requested backend's library is missing, ``MUJOCO_GL`` and
        ``PYOPENGL_PLATFORM`` disagree, or no backend can work; the message says what to install
    """
    requested = environ.get("MUJOCO_GL", "").strip().lower()
    pyopengl = environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if requested:
        if requested in HEADLESS_LIBRARIES and pyopengl and pyopengl != requested:
            raise RuntimeError(
                f"MUJOCO_GL={requested!r} needs PYOPENGL_PLATFORM={requested!r} or unset, got "
                f"PYOPENGL_PLATFORM={pyopengl!r}; set both to the same backend (egl or osmesa)"
            )
        if requested in HEADLESS_LIBRARIES and find_library(HEADLESS_LIBRARIES[requested]) is None:
            raise _missing_library_error(requested, f"lib{HEADLESS_LIBRARIES[requested]} was not found")
        return requested
    if pyopengl in HEADLESS_LIBRARIES:
        return choose_gl_backend({**environ, "MUJOCO_GL": pyopengl}, gpu, find_library, system)
    if pyopengl:
        return "glfw"
    if system != "Linux":
        return None
    if gpu and find_library(HEADLESS_LIBRARIES["egl"]) is not None:
        return "egl"
    if find_library(HEADLESS_LIBRARIES["osmesa"]) is not None:
        return "osmesa"
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return "glfw"
    raise RuntimeError(
        "MuJoCo has no OpenGL backend to render with: no display, "
        + ("no libEGL for the GPU and " if gpu else "no GPU and ")
        + f"no libOSMesa. Install {INSTALL_HINTS['osmesa']} (CPU), or {INSTALL_HINTS['egl']} on a GPU "
        "machine, then set MUJOCO_GL=osmesa or egl."
    )


def configure_mujoco_gl(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Choose the backend with :func:`choose_gl_backend` and export it; call before importing ``mujoco``.

    Sets ``MUJOCO_GL`` and, for ``egl``/``osmesa``, ``PYOPENGL_PLATFORM`` (unless already set).
    Calling it again is harmless. If ``mujoco`` was imported before and ``MUJOCO_GL`` is unset,
    nothing can be changed any more: it warns and returns ``None``.

    :param environ: the mapping to read and update; ``os.environ`` by default
    :return: the backend now in ``MUJOCO_GL``, or ``None`` for MuJoCo's platform default
    :raises RuntimeError: when no backend can work, naming what to install
    """
    environ = os.environ if environ is None else environ
    if "mujoco" in sys.modules and not environ.get("MUJOCO_GL"):
        warnings.warn(
            "mujoco was imported before sb3_drag could choose a headless OpenGL backend, so it uses its "
            "default (glfw, which needs a display). Set MUJOCO_GL=egl (GPU) or MUJOCO_GL=osmesa (CPU) "
            "before importing mujoco, metaworld or gymnasium_robotics.",
            stacklevel=2,
        )
        return None
    backend = choose_gl_backend(environ, gpu_present(), ctypes.util.find_library, platform.system())
    if backend is not None:
        environ["MUJOCO_GL"] = backend
        if backend in HEADLESS_LIBRARIES:
            environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


@dataclass(frozen=True)
class FreeCamera:
    """Pose of a MuJoCo free camera (the fields of ``mujoco.MjvCamera``).

    :param lookat: point the camera looks at (x, y, z)
    :param distance: distance from ``lookat`` to the camera
    :param azimuth: horizontal angle in degrees (270 looks along -y)
    :param elevation: vertical angle in degrees (-90 looks straight down)
    :param orthographic: parallel projection; the view then spans ``model.vis.global_.fovy``
        length units vertically
    """

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float
    elevation: float
    orthographic: bool = False


def silence_robotics_notice() -> None:
    """Drop the notice gymnasium-robotics prints on stderr at import (about its Adroit envs'
    rewards, which sb3_drag does not use), before it is imported."""
    try:
        from farama_notifications import notifications
    except ImportError:
        return
    notifications.pop("gymnasium_robotics", None)


#: renderers not closed yet: closed at interpreter exit, while the GL bindings still exist (an env
#: left open would otherwise print "Exception ignored in ... __del__" tracebacks at exit)
_OPEN_RENDERERS: weakref.WeakSet[OffscreenRenderer] = weakref.WeakSet()


@atexit.register
def _close_open_renderers() -> None:
    for renderer in list(_OPEN_RENDERERS):
        renderer.close()


class OffscreenRenderer:
    """Renders square uint8 RGB frames of a MuJoCo model from a fixed free camera, offscreen.

    Frames are rendered at ``image_size`` directly (no resizing). Each instance owns its GL
    context and makes it current before every frame and before freeing it, so several envs
    can render in one process. (``mujoco.Renderer.close`` frees its GL objects after its
    context, i.e. in whichever context is current then, which breaks the other renderers of
    the process; this class frees them in its own context.)

    :param model: the compiled model
    :param image_size: side of the square frame in pixels
    :param camera: the camera pose
    :param max_geom: most geoms drawn in one frame
    :param plain: draw without shadows, reflections and multisampling (anti-aliasing): about
        4x faster in software rendering, but the frames look flatter than the model's settings
    :raises RuntimeError: when no OpenGL context can be created, saying what to install
    """

    def __init__(
        self, model: mujoco.MjModel, image_size: int, camera: FreeCamera, max_geom: int = 2000, plain: bool = False
    ) -> None:
        import mujoco

        backend = os.environ.get("MUJOCO_GL", "") or "glfw"
        try:
            self._gl: mujoco.GLContext | None = mujoco.GLContext(image_size, image_size)
            self._gl.make_current()
        except Exception as e:  # the backends raise many types (ImportError, RuntimeError, GLError...)
            raise _missing_library_error(backend if backend in INSTALL_HINTS else "glfw", f"{type(e).__name__}: {e}") from e
        _OPEN_RENDERERS.add(self)
        self._model = model
        # the offscreen buffer is sized from the model when the context is made: exactly the frame,
        # since multisampled frames are resolved over the whole buffer (the model's values are restored)
        model_settings = (model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.offsamples)
        model.vis.global_.offwidth = model.vis.global_.offheight = image_size
        if plain:
            model.vis.quality.offsamples = 0
        try:
            self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        finally:
            model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.offsamples = model_settings
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=max_geom)
        if plain:
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._viewport = mujoco.MjrRect(0, 0, image_size, image_size)
        self._pixels = np.empty((image_size, image_size, 3), dtype=np.uint8)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.lookat[:] = camera.lookat
        self.camera.distance = camera.distance
        self.camera.azimuth = camera.azimuth
        self.camera.elevation = camera.elevation
        self.camera.orthographic = int(camera.orthographic)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The frame of ``data`` (its kinematics must be current, e.g. after ``mj_forward``): a new uint8 (H, W, 3)."""
        import mujoco

        if self._gl is None:
            raise RuntimeError("render() called after close(); create a new env")
        self._gl.make_current()
        mujoco.mjv_updateScene(
            self._model, data, self._option, self._perturb, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        mujoco.mjr_render(self._viewport, self._scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._context)
        return np.flipud(self._pixels).copy()  # OpenGL's first row is the bottom one

    def close(self) -> None:
        """Free the GL objects, then the GL context (idempotent)."""
        if self._gl is None:
            return
        self._gl.make_current()
        self._context.free()
        self._gl.free()
        self._gl = None

    def __del__(self) -> None:
        if getattr(self, "_gl", None) is not None:
            self.close()

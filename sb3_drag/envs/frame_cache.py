"""A disk cache of the frames of fixed state sets, for the MuJoCo envs whose frames are slow to make.

Software (OSMesa) rendering makes a frame of the arm in 0.1-0.5 s on a CPU core, and every run
renders the same sets again: the evaluation goals (``CoverageEvalCallback``) and the
embedding-shift states (``RepresentationCallback``), drawn from fixed seeds. ``render_states`` of
those envs goes through :class:`FrameCache`: a set is rendered once per machine and read back
(in milliseconds) by every later run.

A cached set is the array that rendering would return: the file name is a SHA-256 of the states
and of everything else the frames depend on (the compiled MuJoCo model, the image size, the
renderer settings, the MuJoCo version and the source of the env and renderer modules), so any
change to them renders anew. The folder is ``~/.cache/sb3_drag/frames``, or ``$SB3_DRAG_FRAME_CACHE``;
``SB3_DRAG_FRAME_CACHE=off`` renders every time. Files are written atomically (a temporary file,
then a rename), so runs sharing the folder never read a half-written set; an unreadable file is
rendered again, an unwritable folder only costs the time.
"""

from __future__ import annotations

import hashlib
import inspect
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # importing mujoco here would fix its backend before configure_mujoco_gl runs
    import mujoco

#: environment variable naming the cache folder; "off" (or "") disables the cache
CACHE_ENV_VAR = "SB3_DRAG_FRAME_CACHE"
#: the folder when the variable is unset
DEFAULT_CACHE_DIR = "~/.cache/sb3_drag/frames"
#: sets with fewer states are rendered every time (a file is not worth it)
MIN_CACHED_STATES = 10


def cache_dir() -> Path | None:
    """The cache folder (``$SB3_DRAG_FRAME_CACHE`` or :data:`DEFAULT_CACHE_DIR`), ``None`` when disabled."""
    value = os.environ.get(CACHE_ENV_VAR, DEFAULT_CACHE_DIR).strip()
    if value.lower() in ("", "off", "0", "false", "no"):
        return None
    return Path(value).expanduser()


def _source_bytes(cls: type) -> bytes:
    """The source file of ``cls``'s module, or its qualified name where it has none (an interactive session)."""
    try:
        return Path(inspect.getfile(cls)).read_bytes()
    except (TypeError, OSError):
        return f"{cls.__module__}.{cls.__qualname__}".encode()


class FrameCache:
    """Frames of state sets, rendered once per machine and kept on disk.

    :param model: the compiled MuJoCo model the frames are drawn from (hashed at the first cached set)
    :param image_size: side of the square frames
    :param settings: everything else the frames depend on (camera, renderer flags), as text
    :param sources: the classes whose modules' source the frames depend on (env, renderer)
    """

    def __init__(self, model: mujoco.MjModel, image_size: int, settings: str, sources: Iterable[type]) -> None:
        self._model = model
        self._shape = (image_size, image_size, 3)
        self._settings = settings
        self._sources = tuple(sources)
        self._key: bytes | None = None

    def _scene_key(self) -> bytes:
        """SHA-256 of the model, the settings, MuJoCo's version and the modules' source (computed once)."""
        if self._key is None:
            import mujoco

            digest = hashlib.sha256()
            model = np.empty(mujoco.mj_sizeModel(self._model), np.uint8)
            mujoco.mj_saveModel(self._model, None, model)
            digest.update(model.tobytes())
            digest.update(f"{mujoco.__version__}|{self._shape}|{self._settings}".encode())
            for cls in sorted({*self._sources, FrameCache}, key=lambda c: f"{c.__module__}.{c.__qualname__}"):
                digest.update(_source_bytes(cls))
            self._key = digest.digest()
        return self._key

    def render(self, states: np.ndarray, render: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """``render(states)``, read from the cache when this set was rendered before (and written there if not).

        :param states: float64 (n, state_dim), already checked by the env
        :param render: the env's uncached rendering, ``states -> uint8 (n, H, W, 3)``
        """
        folder = cache_dir()
        if folder is None or len(states) < MIN_CACHED_STATES:
            return render(states)
        states = np.ascontiguousarray(states, dtype=np.float64)
        name = hashlib.sha256(self._scene_key() + str(states.shape).encode() + states.tobytes()).hexdigest()
        path = folder / f"{name}.npy"
        try:
            frames = np.load(path, allow_pickle=False)
            if frames.shape == (len(states), *self._shape) and frames.dtype == np.uint8:
                return frames
        except (OSError, ValueError, EOFError):
            pass  # not cached yet, or damaged: render it
        frames = render(states)
        tmp_name = None
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=folder, suffix=".tmp", delete=False) as tmp:
                tmp_name = tmp.name
                np.save(tmp, frames, allow_pickle=False)
            os.replace(tmp_name, path)
        except OSError:  # a read-only or full disk: the frames are still right, only not kept
            if tmp_name is not None:
                Path(tmp_name).unlink(missing_ok=True)
        return frames

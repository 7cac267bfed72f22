"""The rendering the MuJoCo envs share (``point_maze``, ``reach_hard_walls``): a fixed camera
draws the env's own physics for its observations, and a scratch copy of it for
:meth:`~sb3_drag.envs.PixelEnv.render_states`, whose sets of states go through the disk
:class:`~sb3_drag.envs.frame_cache.FrameCache`.

Like :mod:`sb3_drag.envs.mujoco_gl`, this module imports ``mujoco`` only when an env is built,
after :func:`~sb3_drag.envs.mujoco_gl.configure_mujoco_gl` has chosen the GL backend.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import TYPE_CHECKING

import numpy as np

from sb3_drag.envs.base import PixelEnv
from sb3_drag.envs.frame_cache import FrameCache
from sb3_drag.envs.mujoco_gl import FreeCamera, OffscreenRenderer

if TYPE_CHECKING:  # importing mujoco here would fix its backend before configure_mujoco_gl runs
    import mujoco


class MujocoPixelEnv(PixelEnv):
    """A :class:`~sb3_drag.envs.PixelEnv` whose frames a MuJoCo camera draws of the env's physics.

    A subclass calls :meth:`_setup_rendering` in its constructor and says where its physics
    state lives (:meth:`_physics`), which states are valid (:meth:`_check_states`) and how one
    is put into physics data (:meth:`_place`); :meth:`render_states`, :meth:`set_state`, the
    observation frames and :meth:`close` come from here.
    """

    #: side of the square frames in pixels
    image_size: int
    #: what one state is, for messages (e.g. ``"a ball position (x, y)"``)
    state_name: str

    def _setup_rendering(
        self, drawn: mujoco.MjModel, physics: mujoco.MjModel, camera: FreeCamera, settings: str, plain: bool = False
    ) -> None:
        """Build the renderer of ``drawn``, its frame cache and the scratch physics of ``render_states``.

        :param drawn: the model the camera draws (the physics model, or a copy drawn differently)
        :param physics: the physics model
        :param camera: the camera pose
        :param settings: everything else the frames depend on, as text (the frame cache's key)
        :param plain: draw without shadows, reflections and anti-aliasing (:class:`OffscreenRenderer`)
        """
        import mujoco

        self._renderer = OffscreenRenderer(drawn, self.image_size, camera, plain=plain)
        self._frame_cache = FrameCache(drawn, self.image_size, settings, (type(self), MujocoPixelEnv, OffscreenRenderer))
        #: physics of the rendering-only placements of render_states (the env's own is untouched)
        self._scratch = mujoco.MjData(physics)

    def render_states(self, states: np.ndarray) -> np.ndarray:
        """The observations at ``states`` (n, state_dim) -> uint8 (n, H, W, 3); the env's state is untouched.

        Sets of 10 states or more are rendered once per machine (:mod:`sb3_drag.envs.frame_cache`).
        """
        return self._frame_cache.render(self._check_states(states), self._render_states)

    def _render_states(self, states: np.ndarray) -> np.ndarray:
        frames = np.empty((len(states), self.image_size, self.image_size, 3), dtype=np.uint8)
        for i, state in enumerate(states):
            self._place(self._scratch, state)
            frames[i] = self._renderer.render(self._scratch)
        return frames

    def set_state(self, state: np.ndarray) -> np.ndarray:
        """Put the env at ``state`` (state_dim,), at rest, and return the observation there.

        :raises ValueError: for a state :meth:`_check_states` refuses or :meth:`_place` cannot reach
        """
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (self.state_dim,):
            raise ValueError(f"state must be {self.state_name} of shape ({self.state_dim},), got shape {state.shape}")
        (state,) = self._check_states(state[None])
        self._place(self._physics(), state)
        return self._current_frame()

    def _current_frame(self) -> np.ndarray:
        return self._renderer.render(self._physics())

    def close(self) -> None:
        """Free the renderer's GL context."""
        self._renderer.close()
        super().close()

    @abstractmethod
    def _physics(self) -> mujoco.MjData:
        """The env's own physics data, which ``step`` advances and the observations show."""

    @abstractmethod
    def _check_states(self, states: np.ndarray) -> np.ndarray:
        """``states`` as float64 (n, state_dim) if every one is valid, else a ``ValueError``."""

    @abstractmethod
    def _place(self, data: mujoco.MjData, state: np.ndarray) -> None:
        """Put ``data`` at the (checked) ``state``, at rest, its kinematics current."""

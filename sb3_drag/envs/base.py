"""The interface every pixel environment of sb3_drag offers to the agent and to evaluation."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np

#: smallest supported image side in pixels
MIN_IMAGE_SIZE = 32
#: the frame side of every sb3_drag env and of :class:`~sb3_drag.RepresentationConfig` by default
#: (the cpu scale), so that ``gym.make(env_id)`` and ``Representation()`` fit together
DEFAULT_IMAGE_SIZE = 48
#: the paper's frame side: ``gym.make(env_id, image_size=PAPER_IMAGE_SIZE)`` with
#: :meth:`~sb3_drag.RepresentationConfig.paper` (``train.py`` gives the env ``representation.image_size``)
PAPER_IMAGE_SIZE = 82


#: memory of one pixel env in a VecEnv, in order of magnitude (66 kB measured for a 48 px maze), to
#: check ``n_envs`` before the envs are built
ENV_BYTES = 64 * 1024


class PixelEnv(gym.Env[np.ndarray, np.ndarray], ABC):
    """A Gymnasium env whose observation is a uint8 RGB frame (H, W, 3).

    The agent only sees pixels. The true state is exposed for evaluation only:

    - ``info["state"]``: the true state after ``reset`` and every ``step``;
    - :meth:`sample_valid_states`, :meth:`render_states`, :meth:`set_state`.

    Subclasses set the class attributes below and declare ``observation_space`` as
    ``Box(0, 255, (H, W, 3), uint8)``.
    """

    #: distance in state space under which a goal counts as reached (paper's δ)
    success_threshold: float
    #: episode length T (the registered ``max_episode_steps``)
    horizon: int
    #: dimension of the true state (2 for the mazes, 3 for the arm's hand position)
    state_dim: int

    @abstractmethod
    def sample_valid_states(self, n: int, seed: int | None = None) -> np.ndarray:
        """Draw ``n`` valid goal states, reproducibly for a given seed.

        :param n: number of states
        :param seed: seed of the draw; the same seed gives the same states
        :return: float64 array (n, state_dim)
        """

    @abstractmethod
    def render_states(self, states: np.ndarray) -> np.ndarray:
        """Render what the agent would see at each state.

        :param states: array (n, state_dim)
        :return: uint8 array (n, H, W, 3); ``render_states([s])[0]`` equals the
            observation the env returns at state ``s``
        """

    @abstractmethod
    def set_state(self, state: np.ndarray) -> np.ndarray:
        """Move the env to ``state`` and return the observation there."""

    def step_state(self, action: np.ndarray) -> np.ndarray:
        """Take one step and return only the true state (state-based oracles; no reward, no frame needed).

        The same transition as :meth:`step` (which returns the same state in ``info["state"]``); envs
        whose frames are expensive override it to skip rendering. Wrappers (``TimeLimit``) do not see it.
        """
        return self.step(action)[4]["state"]

    def render(self) -> np.ndarray:  # type: ignore[override]
        """The current frame (``render_mode="rgb_array"``)."""
        return self._current_frame()

    @abstractmethod
    def _current_frame(self) -> np.ndarray:
        """The observation at the current state."""


def check_state_count(n: Any) -> int:
    """Validate the ``n`` of :meth:`PixelEnv.sample_valid_states` (an int >= 0)."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise ValueError(f"n must be an int >= 0, got {n!r}")
    return int(n)


def get_pixel_env(env: Any) -> PixelEnv:
    """Return the :class:`PixelEnv` under any Gymnasium wrappers, or raise a clear error."""
    base = env.unwrapped
    if not isinstance(base, PixelEnv):
        raise TypeError(
            f"sb3_drag needs a PixelEnv (an env with sample_valid_states/render_states/set_state), "
            f"got {type(base).__name__}; use one of the sb3_drag/... env ids or subclass sb3_drag.envs.PixelEnv"
        )
    return base

"""A pixel env of your own: the whole PixelEnv contract (docs/own-env.md) on a red square in an empty room.

Copy this file, change the state, the move and the drawing, keep the rest. Train on it with

    python train.py --algo td3 --method drag --gym-packages examples.own_env --env own_env/Room-v0
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_drag.envs import PixelEnv


class RoomEnv(PixelEnv):
    """A point (x, y) in the unit square, seen from above: a red square on white, moved by (dx, dy)."""

    success_threshold = 0.1  # a goal is reached within this distance, in the units of info["state"]
    horizon = 50  # episode length; registered below as max_episode_steps, so TimeLimit ends the episode
    state_dim = 2  # info["state"] is (x, y)
    metadata = {"render_modes": ["rgb_array"]}  # render() returns the current frame

    def __init__(self, image_size: int = 48, render_mode: str | None = None) -> None:  # train.py passes image_size
        self.image_size, self.render_mode = image_size, render_mode
        self.observation_space = spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.state = np.zeros(2)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.state = self.np_random.uniform(0.0, 0.2, size=2)  # start near the bottom-left corner
        return self._current_frame(), {"state": self.state.copy()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.state = np.clip(self.state + 0.1 * np.clip(action, -1.0, 1.0), 0.0, 1.0)
        # reward 0, never terminated: LatentGoalWrapper computes the latent reward, TimeLimit truncates at horizon
        return self._current_frame(), 0.0, False, False, {"state": self.state.copy()}

    def sample_valid_states(self, n: int, seed: int | None = None) -> np.ndarray:
        """Reachable states, the same ones for the same seed: the evaluation goals and embedding-shift states."""
        return np.random.default_rng(seed).uniform(0.0, 1.0, size=(n, 2))

    def render_states(self, states: np.ndarray) -> np.ndarray:
        """What the agent would see at each state (the evaluation goals' frames), without moving the agent."""
        size, side = self.image_size, self.image_size // 6
        frames = np.full((len(states), size, size, 3), 255, np.uint8)
        corners = np.round(np.asarray(states) * (size - side)).astype(int)
        for frame, (x, y) in zip(frames, corners, strict=True):
            frame[size - side - y : size - y, x : x + side] = (255, 0, 0)  # y grows upwards
        return frames

    def set_state(self, state: np.ndarray) -> np.ndarray:
        self.state = np.clip(np.asarray(state, dtype=np.float64), 0.0, 1.0)
        return self._current_frame()

    def _current_frame(self) -> np.ndarray:
        return self.render_states(self.state[None])[0]


if "own_env/Room-v0" not in gym.registry:
    gym.register("own_env/Room-v0", entry_point=RoomEnv, max_episode_steps=RoomEnv.horizon)

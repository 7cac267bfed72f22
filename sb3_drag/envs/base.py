"""The interface every pixel environment of sb3_drag offers to the agent and to evaluation."""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from sb3_drag.checks import UsageError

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

#: where a contract error sends the user
CONTRACT_HELP = "docs/own-env.md, template examples/own_env.py"


class EnvContractError(UsageError, TypeError):
    """An env that breaks the :class:`PixelEnv` contract, in one line naming the missing piece and the fix.

    A ``TypeError`` (the env is of the wrong kind) and a :class:`~sb3_drag.checks.UsageError`
    (``train.py`` prints it as one line and exits with status 2).
    """


class PixelEnv(gym.Env[np.ndarray, np.ndarray], ABC):
    """A Gymnasium env whose observation is a uint8 RGB frame (H, W, 3).

    The agent only sees pixels. The true state is exposed for evaluation only:

    - ``info["state"]``: the true state after ``reset`` and every ``step``;
    - :meth:`sample_valid_states`, :meth:`render_states`, :meth:`set_state`.

    Subclasses set the class attributes below and declare ``observation_space`` as
    ``Box(0, 255, (H, W, 3), uint8)``. The whole contract, with a template: ``docs/own-env.md``.
    """

    #: distance in true-state units (those of ``info["state"]``) under which a goal counts as reached (paper's δ)
    success_threshold: float
    #: episode length T; the episode must end there (register the id with ``max_episode_steps=horizon``)
    horizon: int
    #: dimension of the true state (2 for the mazes, 3 for the arm's hand position)
    state_dim: int

    def __new__(cls, *args: Any, **kwargs: Any) -> PixelEnv:
        """Name the methods a subclass lacks and where the contract is (Python's own error does neither)."""
        missing = sorted(getattr(cls, "__abstractmethods__", ()))
        if missing:
            raise EnvContractError(
                f"{cls.__name__} does not implement {', '.join(missing)} of sb3_drag.envs.PixelEnv; add them ({CONTRACT_HELP})"
            )
        return super().__new__(cls)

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


def check_image_size(image_size: Any) -> int:
    """Validate an env's ``image_size`` (an int >= :data:`MIN_IMAGE_SIZE`) and return it as an int.

    :raises TypeError: for a value that is not an int (a float, a bool)
    :raises ValueError: for an int below :data:`MIN_IMAGE_SIZE`
    """
    if isinstance(image_size, bool) or not isinstance(image_size, int | np.integer):
        raise TypeError(f"image_size must be an int (e.g. image_size=48), got {type(image_size).__name__} {image_size!r}")
    if image_size < MIN_IMAGE_SIZE:
        raise ValueError(
            f"image_size must be an int >= {MIN_IMAGE_SIZE} (e.g. 48, 64, 82, 128), got {image_size}; pass a larger image_size"
        )
    return int(image_size)


def check_render_mode(render_mode: str | None, render_modes: list[str]) -> None:
    """Raise a ``ValueError`` unless ``render_mode`` is ``None`` or one of the env's ``metadata["render_modes"]``."""
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode must be None or one of {render_modes}, got {render_mode!r}")


def _is_int(value: Any, low: int) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool) and bool(value >= low)


def _is_distance(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value) and float(value) > 0


#: the contract's attributes: the test of a valid value and what to set
_ATTRIBUTES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "success_threshold": (_is_distance, "a distance > 0 in the units of info['state'], e.g. success_threshold = 0.15"),
    "horizon": (lambda v: _is_int(v, 1), "the episode length, an int >= 1, e.g. horizon = 50"),
    "state_dim": (lambda v: _is_int(v, 1), "the length of info['state'], an int >= 1, e.g. state_dim = 2"),
}


def get_pixel_env(env: Any) -> PixelEnv:
    """The :class:`PixelEnv` under any Gymnasium wrappers (of a VecEnv: its first env), its contract checked.

    :param env: a Gymnasium env, or a VecEnv of them (a ``DummyVecEnv``, or one whose envs can be pickled)
    :raises EnvContractError: for the first missing piece, naming the fix
    """
    if isinstance(env, VecEnv):  # a DummyVecEnv's first env, else a copy from its process
        envs = getattr(env, "envs", None)  # (VecEnv wrappers forward the attribute to their VecEnv)
        env = envs[0] if envs is not None else env.get_attr("unwrapped", indices=[0])[0]
    base = env.unwrapped
    name = type(base).__name__
    if not isinstance(base, PixelEnv):
        raise EnvContractError(
            f"sb3_drag needs a PixelEnv, got {name}, a plain gymnasium.Env without sample_valid_states/render_states/"
            f"set_state; use an sb3_drag/... env id or subclass sb3_drag.envs.PixelEnv ({CONTRACT_HELP})"
        )
    for attribute, (valid, fix) in _ATTRIBUTES.items():
        if not hasattr(base, attribute):
            raise EnvContractError(f"{name} has no {attribute}: set the class attribute to {fix} ({CONTRACT_HELP})")
        if not valid(getattr(base, attribute)):
            raise EnvContractError(f"{name}.{attribute} must be {fix}, got {getattr(base, attribute)!r}")
    return base


def check_state_info(info: dict[str, Any], env_name: str, method: str) -> None:
    """Raise :class:`EnvContractError` unless ``info`` (from ``reset`` or ``step``) holds the true state.

    :param info: the info dict
    :param env_name: the env's class name, for the message
    :param method: ``"reset"`` or ``"step"``
    """
    if "state" not in info:
        raise EnvContractError(
            f"{env_name}.{method}() returned no info['state']: return the true state (an array of state_dim numbers) "
            f"as info['state'] from both reset() and step() ({CONTRACT_HELP})"
        )


def check_reset_info(venv: VecEnv, env_name: str) -> None:
    """:func:`check_state_info` on the reset info of a VecEnv's first env (kept by the innermost VecEnv).

    :param venv: a VecEnv just reset, possibly wrapped
    :param env_name: the env's class name, for the message
    """
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    check_state_info(venv.reset_infos[0], env_name, "reset")

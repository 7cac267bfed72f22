"""LatentGoalWrapper: pixels -> goal-conditioned latent observations (paper §1.2, Alg. 1 l. 2-4)."""

from __future__ import annotations

import pickle
from collections import deque
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sb3_drag.envs.base import EnvContractError, check_reset_info, check_state_info, get_pixel_env
from sb3_drag.goals import GoalStrategy, PriorGoalStrategy
from sb3_drag.latent_cache import LatentCache
from sb3_drag.plain import OBJECTS, restore, snapshot
from sb3_drag.representation import Representation

REWARD_TYPES = ("sparse", "dense")
#: the most finished goals kept between two :meth:`LatentGoalWrapper.pop_finished_goals` (the oldest go first)
MAX_FINISHED_GOALS = 100_000


class LatentGoalWrapper(VecEnvWrapper):
    """Turns a VecEnv of pixel envs into a goal-conditioned VecEnv of latent vectors.

    Paper: Castanet et al. 2025, "Imagine Beyond!" (arXiv 2505.17830), §1.2 and Alg. 1.

    Observations are ``Dict(observation=z, achieved_goal=z, desired_goal=z_g)`` where
    ``z = q_phî(x)`` is the EMA encoder's posterior mean of the current frame (encoded in
    one batch for all envs) and ``z_g`` is drawn once per episode by the goal strategy
    (default: the prior N(0, I)). No image enters the policy's observation.

    The reward is latent: sparse ``1[||z' - z_g|| < δ]`` (paper, App. E) or dense
    ``-||z' - z_g||``. Side data in ``info`` (documented keys):

    - ``"obs_frame"``: the uint8 frame of the observation the action was taken in;
    - ``"next_frame"``: the frame after the step (the terminal frame when the episode ends);
    - ``"is_success"``: **latent** success — whether ``z`` came within ``δ`` of ``z_g`` at any
      step of the episode so far (with ``new_goal_on_success``: of the current goal). Training goals are latent codes with no true state, so this
      is not the paper's success coverage (see ``CoverageEvalCallback``);
    - ``"goal_finished"``: whether the pursuit of the step's goal ended at this step (the episode
      ended, or with ``new_goal_on_success`` the goal was reached); ``"is_success"`` then says
      whether that goal was reached, so that over these steps it is the share of goals reached;
    - ``"latent_distance"``: ``||z' - z_g||``;
    - ``"terminal_observation"`` (on episode end): the latent Dict observation of the last frame.

    Example::

        >>> import sb3_drag
        >>> from stable_baselines3.common.env_util import make_vec_env
        >>> rep = sb3_drag.Representation(image_size=32, channels=(8, 16), dense=(32,))
        >>> venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=2, env_kwargs={"image_size": 32})
        >>> env = sb3_drag.LatentGoalWrapper(venv, rep, seed=0)
        >>> env.reset()["desired_goal"].shape
        (2, 2)

    :param venv: a VecEnv of :class:`~sb3_drag.envs.PixelEnv` envs (``docs/own-env.md``), whose
        observations are uint8 frames (H, W, 3) of the representation's size; the contract is checked
        here and on the first reset and step (``info["state"]``, the episode's end at ``horizon``)
    :param representation: the :class:`~sb3_drag.Representation` whose EMA encoder gives the latents
    :param goal_strategy: picks each episode's goal; ``None`` samples the prior (paper default)
    :param distance_threshold: latent success threshold δ (paper precursor: 0.15)
    :param reward_type: ``"sparse"`` (paper) or ``"dense"``
    :param terminate_on_success: end the episode at the first latent success
    :param new_goal_on_success: draw a new goal from the goal strategy, from the state where the
        agent is, whenever it reaches its goal, so that it goes on exploring instead of holding
        still for the rest of the episode (not in the paper; excludes ``terminate_on_success``)
    :param match_success_radius: after each representation phase that is not blind, the
        :class:`~sb3_drag.RepresentationCallback` sets ``distance_threshold`` to the env's success
        radius in latent units, δ × the acting latents' scale on fixed valid states
        (``representation/delta_in_latent_units``); ``distance_threshold`` is the radius until then
        (not in the paper: the paper's latents are not refit to the visited frames' scale)
    :param seed: seed of the goal-sampling random generator
    """

    def __init__(
        self,
        venv: VecEnv,
        representation: Representation,
        goal_strategy: GoalStrategy | None = None,
        distance_threshold: float = 0.15,
        reward_type: str = "sparse",
        terminate_on_success: bool = False,
        new_goal_on_success: bool = False,
        match_success_radius: bool = False,
        seed: int | None = None,
    ) -> None:
        if not isinstance(venv, VecEnv):
            raise TypeError(
                f"LatentGoalWrapper wraps a VecEnv, got {type(venv).__name__}; "
                "use make_vec_env(env_id, n_envs=1) or DummyVecEnv([lambda: env])"
            )
        pixel_env = get_pixel_env(venv)
        frame_space = venv.observation_space
        if not (isinstance(frame_space, spaces.Box) and frame_space.dtype == np.uint8 and len(frame_space.shape) == 3):
            raise ValueError(
                f"LatentGoalWrapper requires a VecEnv of uint8 frames (H, W, 3), got observation space {frame_space}; "
                "use a pixel env such as sb3_drag/PixelMaze1-v0"
            )
        if tuple(frame_space.shape) != tuple(representation.image_shape):
            raise ValueError(
                f"the env's frames have shape {tuple(frame_space.shape)} but the representation expects "
                f"{tuple(representation.image_shape)}; make them match, e.g. env_kwargs={{'image_size': "
                f"{representation.image_shape[0]}}} or RepresentationConfig(image_size={frame_space.shape[0]})"
            )
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {REWARD_TYPES}, got {reward_type!r}")
        if terminate_on_success and new_goal_on_success:
            raise ValueError("terminate_on_success and new_goal_on_success both act on a latent success; set one of them")
        if not distance_threshold > 0:
            raise ValueError(f"distance_threshold must be > 0, got {distance_threshold}")
        d = representation.latent_dim
        latent = spaces.Box(-np.inf, np.inf, (d,), np.float32)
        observation_space = spaces.Dict({"observation": latent, "achieved_goal": latent, "desired_goal": latent})
        super().__init__(venv, observation_space=observation_space)
        self.representation = representation
        self.horizon = pixel_env.horizon
        self._env_name = type(pixel_env).__name__
        #: the latents of the frames seen since the encoder last changed (shared with DRAGBuffer's refresh)
        self.latent_cache = LatentCache(representation)
        self.distance_threshold = float(distance_threshold)
        self.reward_type = reward_type
        self.terminate_on_success = terminate_on_success
        self.new_goal_on_success = new_goal_on_success
        self.match_success_radius = match_success_radius
        self.rng = np.random.default_rng(seed)
        self.goal_strategy = goal_strategy if goal_strategy is not None else PriorGoalStrategy()
        self.goal_strategy.setup(d, self.rng)
        n = self.num_envs
        self.num_steps = 0
        self.goal_stats: dict[str, float] = {}
        self._frames = np.zeros((n, *frame_space.shape), np.uint8)
        self._latents = np.zeros((n, d), np.float32)
        self._goals = np.zeros((n, d), np.float32)
        self._start_latents = np.zeros((n, d), np.float32)
        self._start_frames = np.zeros((n, *frame_space.shape), np.uint8)
        self._reached = np.zeros(n, bool)
        self._episode_steps = np.zeros(n, np.int64)
        #: goals whose pursuit ended (episode end or a success with ``new_goal_on_success``) since
        #: :meth:`pop_finished_goals` was last called, and whether each was reached (diagnostics)
        self._finished_goals: deque[np.ndarray] = deque(maxlen=MAX_FINISHED_GOALS)
        self._finished_reached: deque[bool] = deque(maxlen=MAX_FINISHED_GOALS)

    # -- latent reward ---------------------------------------------------------------
    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, _info: Any = None) -> np.ndarray:
        """Vectorised latent reward for batches of goals (leading dimensions broadcast)."""
        distance = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        if self.reward_type == "sparse":
            return self._within(distance).astype(np.float32)
        return -distance.astype(np.float32)

    def is_success(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """``||z - z_g|| < δ`` per row."""
        return self._within(np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1))

    def _within(self, distance: np.ndarray) -> np.ndarray:
        """The latent success test, distance < δ."""
        return distance < self.distance_threshold

    # -- VecEnv API --------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        self._frames = np.asarray(self.venv.reset(), dtype=np.uint8)
        check_reset_info(self.venv, self._env_name)
        self._episode_steps[:] = 0
        self._latents = self.latent_cache.encode(self._frames)
        self._start_episodes(np.arange(self.num_envs))
        return self._observation()

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        frames, dones, infos, next_frames = self._step_inner()
        ended = np.flatnonzero(dones)
        next_latents, reset_latents = self._encode_step(next_frames, frames[ended])
        rewards = self.compute_reward(next_latents, self._goals)
        distance = np.linalg.norm(next_latents - self._goals, axis=-1)
        self._reached |= self._within(distance)
        if self.terminate_on_success:
            reset_latents = self._end_on_success(frames, dones, infos, next_latents, reset_latents)
            ended = np.flatnonzero(dones)
        self._fill_infos(infos, dones, next_frames, next_latents, distance)
        renewed = self._finish_goals(dones)
        self._frames = frames
        self._latents = next_latents.copy()
        self._latents[ended] = reset_latents
        if len(ended) or len(renewed):  # a renewed goal starts from the frame the agent is in
            self._start_episodes(np.union1d(ended, renewed))
        self.num_steps += self.num_envs
        self.goal_stats = self.goal_strategy.on_step(self.num_steps) or self.goal_stats
        return self._observation(), rewards, dones, infos

    # -- the steps of step_wait ----------------------------------------------------------
    def _step_inner(self) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]], np.ndarray]:
        """The inner envs' step, checked: frames after it (reset frames where an episode ended),
        dones, infos, and the frames each step led to (the terminal frames where one ended)."""
        frames, _, dones, infos = self.venv.step_wait()
        check_state_info(infos[0], self._env_name, "step")
        frames = np.asarray(frames, dtype=np.uint8)
        dones = np.asarray(dones, dtype=bool).copy()
        self._check_horizon(dones)
        next_frames = frames.copy()
        for i in np.flatnonzero(dones).tolist():
            next_frames[i] = infos[i]["terminal_observation"]
        return frames, dones, infos, next_frames

    def _encode_step(self, next_frames: np.ndarray, reset_frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One encoder pass for the frames after the step and the reset frames of ended episodes."""
        latents = self.latent_cache.encode(np.concatenate([next_frames, reset_frames]))
        return latents[: self.num_envs], latents[self.num_envs :]

    def _end_on_success(
        self,
        frames: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
        next_latents: np.ndarray,
        reset_latents: np.ndarray,
    ) -> np.ndarray:
        """``terminate_on_success``: end (and reset) the episodes that reached their goal this step.

        ``frames``, ``dones`` and ``infos`` are updated in place; returns the reset latents of all
        ended episodes, in env order.
        """
        ended = np.flatnonzero(dones)
        newly_done = np.flatnonzero(self._reached & ~dones)
        for i in newly_done.tolist():
            frames[i] = self._reset_one(i)
            infos[i]["TimeLimit.truncated"] = False
        if not len(newly_done):
            return reset_latents
        first_latents = np.zeros_like(next_latents)  # encode only the new reset frames, then merge in env order
        first_latents[ended] = reset_latents
        first_latents[newly_done] = self.latent_cache.encode(frames[newly_done])
        dones[newly_done] = True
        self._episode_steps[newly_done] = 0
        return first_latents[np.flatnonzero(dones)]

    def _fill_infos(
        self,
        infos: list[dict[str, Any]],
        dones: np.ndarray,
        next_frames: np.ndarray,
        next_latents: np.ndarray,
        distance: np.ndarray,
    ) -> None:
        """The documented info keys: the transition's frames (for DRAGBuffer), success, latent distance, terminal observation."""
        for i, info in enumerate(infos):
            info["obs_frame"] = self._frames[i]
            info["next_frame"] = next_frames[i]
            info["is_success"] = bool(self._reached[i])
            info["goal_finished"] = bool(dones[i] or (self._reached[i] and self.new_goal_on_success))
            info["latent_distance"] = float(distance[i])
            if dones[i]:
                info["terminal_observation"] = {
                    "observation": next_latents[i],
                    "achieved_goal": next_latents[i],
                    "desired_goal": self._goals[i].copy(),
                }

    def _finish_goals(self, dones: np.ndarray) -> np.ndarray:
        """End the goals of the ended episodes, then those reached with ``new_goal_on_success``; returns the latter envs."""
        for i in np.flatnonzero(dones).tolist():
            self._finish_goal(i, bool(self._reached[i]))
        renewed = np.flatnonzero(self._reached & ~dones & self.new_goal_on_success)
        for i in renewed.tolist():
            self._finish_goal(i, True)
        return renewed

    # -- helpers ------------------------------------------------------------------------
    def _check_horizon(self, dones: np.ndarray) -> None:
        """The env must end its episodes at ``horizon`` (evaluation and hindsight relabelling rely on it)."""
        self._episode_steps += 1
        if np.any(self._episode_steps > self.horizon):
            raise EnvContractError(
                f"{self._env_name}'s episode did not end at horizon={self.horizon} steps: register the id with "
                f"gym.register(..., max_episode_steps={self.horizon}) or return truncated=True at step {self.horizon}"
            )
        self._episode_steps[dones] = 0

    def _finish_goal(self, i: int, reached: bool) -> None:
        """Env ``i``'s goal is over: tell the goal strategy and log it."""
        self.goal_strategy.observe_episode(self._start_latents[i], self._goals[i], reached)
        self._finished_goals.append(self._goals[i].copy())
        self._finished_reached.append(reached)

    def pop_finished_goals(self) -> tuple[np.ndarray, np.ndarray]:
        """The goals given to the agent whose pursuit ended since the last call, and whether each was
        reached (latent success); the log is then emptied.

        :return: float32 (n, d) goals and bool (n,) successes
        """
        goals, reached = self._finished_log()
        self._finished_goals.clear()
        self._finished_reached.clear()
        return goals, reached

    def _finished_log(self) -> tuple[np.ndarray, np.ndarray]:
        goals = np.array(self._finished_goals, dtype=np.float32).reshape(-1, self.representation.latent_dim)
        return goals, np.array(self._finished_reached, dtype=bool)

    def _reset_one(self, i: int) -> np.ndarray:
        """Reset inner env ``i`` (episode ended on latent success) and return its first frame."""
        frame, _ = self.venv.env_method("reset", indices=[i])[0]
        return np.asarray(frame, dtype=np.uint8)

    def _start_episodes(self, indices: np.ndarray) -> None:
        self._start_frames[indices] = self._frames[indices]
        self._start_latents[indices] = self._latents[indices]
        self._goals[indices] = self.goal_strategy.sample_goals(self._latents[indices])
        self._reached[indices] = False

    def _observation(self) -> dict[str, np.ndarray]:
        return {
            "observation": self._latents.copy(),
            "achieved_goal": self._latents.copy(),
            "desired_goal": self._goals.copy(),
        }

    @property
    def current_frames(self) -> np.ndarray:
        """The frames of the current observations, (n_envs, H, W, 3) uint8."""
        return self._frames

    def reencode(self) -> dict[str, np.ndarray]:
        """Re-encode the current frames after a representation phase; returns the new observation.

        The episodes' first frames are re-encoded too (goal strategies learn from start latents);
        goals are latent codes with no frame and are kept as drawn.
        """
        latents = self.latent_cache.encode(np.concatenate([self._frames, self._start_frames]))
        self._latents, self._start_latents = latents[: self.num_envs], latents[self.num_envs :]
        return self._observation()

    # -- checkpointing ---------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Episode state, goal strategy, random generators and the latent cache; the inner envs when picklable."""
        state: dict[str, Any] = {
            "frames": self._frames.copy(),
            "latents": self._latents.copy(),
            "goals": self._goals.copy(),
            "start_latents": self._start_latents.copy(),
            "start_frames": self._start_frames.copy(),
            "reached": self._reached.copy(),
            "distance_threshold": self.distance_threshold,  # moved by match_success_radius
            "num_steps": self.num_steps,
            "rng": self.rng.bit_generator.state,
            "goal_strategy": self.goal_strategy.state_dict(),
            "finished_goals": self._finished_log(),
            "latent_cache": self.latent_cache.state_dict(),
            "envs": None,
        }
        envs = getattr(self.venv, "envs", None)
        if envs is not None:
            try:  # the test that all their state is data: MuJoCo envs hold renderer handles, resume resets them
                pickle.dumps(envs)
            except Exception:
                state["envs"] = None
            else:
                state["envs"] = snapshot(envs)  # data only: a checkpoint holds no pickle
        return state

    def load_state_dict(self, state: dict[str, Any]) -> bool:
        """Restore :meth:`state_dict`; returns whether the inner envs' episodes were restored too."""
        self._frames = state["frames"].copy()
        self._latents = state["latents"].copy()
        self._goals = state["goals"].copy()
        self._start_latents = state["start_latents"].copy()
        self._start_frames = state["start_frames"].copy()
        self._reached = state["reached"].copy()
        self.distance_threshold = float(state.get("distance_threshold", self.distance_threshold))  # older: the config's
        self.num_steps = int(state["num_steps"])
        self.rng.bit_generator.state = state["rng"]
        self.goal_strategy.load_state_dict(state["goal_strategy"])
        goals, reached = state.get("finished_goals", ([], []))  # absent from checkpoints before the log
        self._finished_goals = deque((np.array(g, dtype=np.float32) for g in goals), maxlen=MAX_FINISHED_GOALS)
        self._finished_reached = deque((bool(r) for r in reached), maxlen=MAX_FINISHED_GOALS)
        if "latent_cache" in state:  # absent from checkpoints before the cache was kept
            self.latent_cache.load_state_dict(state["latent_cache"])
        saved, envs = state["envs"], getattr(self.venv, "envs", None)
        if saved is not None and envs is not None and len(envs) == len(saved.get(OBJECTS, ())):
            restore(envs, saved)  # into the envs just built from the config
            return True
        return False


def find_latent_wrapper(env: VecEnv | None) -> LatentGoalWrapper | None:
    """The :class:`LatentGoalWrapper` inside a VecEnv wrapper stack, or ``None``."""
    while env is not None:
        if isinstance(env, LatentGoalWrapper):
            return env
        env = getattr(env, "venv", None)
    return None

"""DRAGBuffer: a HerReplayBuffer that stores each frame once and keeps its latents fresh."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

from sb3_drag.latent_cache import CacheInterrupted
from sb3_drag.representation import Representation
from sb3_drag.wrappers import LatentGoalWrapper, find_latent_wrapper


class DRAGBuffer(HerReplayBuffer):
    """Hindsight replay buffer for latent goals learned from pixels.

    Paper: Castanet et al. 2025 (arXiv 2505.17830), Alg. 1 (buffers B and R); HER
    (Andrychowicz et al. 2017) for the "future" relabelling.

    With a :class:`~sb3_drag.LatentGoalWrapper` in the env stack (pixel mode):

    - each transition stores its observation frame once (uint8); the frame after the last
      transition of an episode is kept apart, so next frames need no second copy;
    - the policy trains on the small latent vectors stored beside the frames;
    - goals are relabelled with the same episode's future achieved goals (``n_sampled_goal=4``
      gives the paper's 0.8), and optionally a fraction of them with prior samples;
    - rewards and dones are computed here from the latents for every sampled transition
      (no ``env_method`` round trip); dones for relabelled goals are recomputed when episodes
      end on latent success (SB3 issue #627), never set by time limits;
    - :meth:`refresh_latents` re-encodes every stored frame after a representation phase;
    - the representation is found at run time through the env (it is not pickled).

    Without a LatentGoalWrapper, on any goal env (state or image observations), it is a plain
    ``HerReplayBuffer``.

    The constructor arguments are those of ``HerReplayBuffer`` plus:

    :param prior_goal_fraction: fraction of relabelled goals drawn from the prior N(0, I)
        instead of the episode's future
    :param refresh_batch_size: frames encoded per chunk by :meth:`refresh_latents` (bounds memory)
    """

    frames: np.ndarray
    #: float32 numbers per transition besides the latents: the action (a few dimensions), reward, done, timeout
    SCALARS_PER_TRANSITION = 8

    @staticmethod
    def transition_bytes(frame_shape: tuple[int, ...], latent_dim: int) -> int:
        """Bytes one stored transition takes in pixel mode, in order of magnitude (to check a
        ``buffer_size`` before it is allocated): its uint8 frame, the three latent observations
        and their next ones (float32), the action, reward and flags, and HER's episode start and
        length (int64).

        :param frame_shape: the frame's shape (H, W, 3)
        :param latent_dim: the latent dimension d
        """
        return int(np.prod(frame_shape)) + 4 * (6 * latent_dim + DRAGBuffer.SCALARS_PER_TRANSITION) + 8 * 2

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        env: VecEnv,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        n_sampled_goal: int = 4,
        goal_selection_strategy: str = "future",
        copy_info_dict: bool = False,
        prior_goal_fraction: float = 0.0,
        refresh_batch_size: int = 1024,
    ) -> None:
        if not isinstance(observation_space, spaces.Dict):
            hint = (
                "wrap your pixel VecEnv first: LatentGoalWrapper(venv, representation)"
                if is_image_space(observation_space, check_channels=False)
                else "use a goal-conditioned env (observation, achieved_goal, desired_goal)"
            )
            raise ValueError(f"DRAGBuffer needs goal-conditioned Dict observations, got {observation_space}; {hint}")
        if not 0.0 <= prior_goal_fraction <= 1.0:
            raise ValueError(f"prior_goal_fraction must be in [0, 1], got {prior_goal_fraction}")
        if refresh_batch_size < 1:
            raise ValueError(f"refresh_batch_size must be >= 1, got {refresh_batch_size}")
        latent_env = find_latent_wrapper(env)
        if latent_env is None and prior_goal_fraction > 0:
            raise ValueError(
                "prior_goal_fraction > 0 draws goals from the VAE prior N(0, I): it needs a LatentGoalWrapper env "
                f"(got prior_goal_fraction={prior_goal_fraction} on a state-based env); use 0.0 there"
            )
        if latent_env is not None and buffer_size // n_envs < latent_env.horizon:
            raise ValueError(
                f"buffer_size {buffer_size} cannot hold one whole episode ({latent_env.horizon} steps) per env ({n_envs} "
                f"envs), which hindsight relabelling needs; set buffer_size >= {latent_env.horizon * n_envs}"
            )
        if latent_env is not None and copy_info_dict:
            raise ValueError(
                "copy_info_dict=True would keep every frame of LatentGoalWrapper's info alive; DRAGBuffer stores "
                "frames itself and computes rewards without infos: use copy_info_dict=False"
            )
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            env=env,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
            n_sampled_goal=n_sampled_goal,
            goal_selection_strategy=goal_selection_strategy,
            copy_info_dict=copy_info_dict,
        )
        self.prior_goal_fraction = prior_goal_fraction
        self.refresh_batch_size = refresh_batch_size
        self.latent_env = latent_env
        self.pixel_mode = latent_env is not None
        if self.pixel_mode:
            frame_shape = self.latent_wrapper.representation.image_shape
            self.frames = np.zeros((self.buffer_size, self.n_envs, *frame_shape), dtype=np.uint8)
            #: frame after the last transition of an episode, keyed by (position, env index)
            self.terminal_frames: dict[tuple[int, int], np.ndarray] = {}
            #: next frame of the latest transition of each env (its successor is not stored yet)
            self.last_next_frames = np.zeros((self.n_envs, *frame_shape), dtype=np.uint8)
        #: true state after each stored transition (``info["state"]``) when the env reports one, for
        #: diagnostics only (:mod:`sb3_drag.zoo.frontier`): nothing trains on it; ``None`` until the first one
        self.states: np.ndarray | None = None

    # -- run-time links (never pickled) -----------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        """Drops the env links and pickles only the filled part of the frames."""
        state = super().__getstate__()
        state.pop("latent_env", None)
        if self.pixel_mode:
            state["frames"] = self.frames[: self.size()]
        if self.states is not None:
            state["states"] = self.states[: self.size()]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        if state.get("pixel_mode"):
            filled = state["frames"]
            frames = np.zeros((state["buffer_size"], state["n_envs"], *filled.shape[2:]), dtype=np.uint8)
            frames[: len(filled)] = filled
            state["frames"] = frames
        if state.get("states") is not None:
            filled = state["states"]
            state["states"] = np.zeros((state["buffer_size"], state["n_envs"], *filled.shape[2:]), dtype=np.float32)
            state["states"][: len(filled)] = filled
        state.setdefault("states", None)  # buffers saved before the true states were kept
        super().__setstate__(state)
        self.latent_env = None

    def truncate_last_trajectory(self) -> None:
        """Close unfinished episodes (SB3) and keep their last next frame as a terminal frame."""
        unfinished = np.flatnonzero(self._current_ep_start != self.pos)
        super().truncate_last_trajectory()
        if self.pixel_mode:
            last = (self.pos - 1) % self.buffer_size
            for env_idx in unfinished:
                self.terminal_frames[(last, int(env_idx))] = self.last_next_frames[env_idx].copy()

    def set_env(self, env: VecEnv) -> None:
        """Attach the env after loading; in pixel mode it must contain the LatentGoalWrapper."""
        super().set_env(env)
        self.latent_env = find_latent_wrapper(env)
        if self.pixel_mode and self.latent_env is None:
            raise ValueError("this DRAGBuffer holds pixel transitions: set_env needs a VecEnv with a LatentGoalWrapper")

    @property
    def representation(self) -> Representation:
        """The representation of the env's LatentGoalWrapper (pixel mode only)."""
        return self.latent_wrapper.representation

    @property
    def latent_wrapper(self) -> LatentGoalWrapper:
        """The env's :class:`~sb3_drag.LatentGoalWrapper` (pixel mode only): it encodes, rewards and draws goals."""
        if self.latent_env is None:
            raise RuntimeError("DRAGBuffer has no LatentGoalWrapper attached; call set_env(env) after loading")
        return self.latent_env

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> DictReplayBufferSamples:  # type: ignore[override]
        """HER's sample, with the reason when the buffer holds no finished episode yet.

        SB3's message blames ``learning_starts``; the usual cause is a model made by ``load``, whose
        buffer starts empty while its step count (past ``learning_starts``) lets training sample at once.
        """
        if not (self.ep_length > 0).any():
            raise RuntimeError(
                f"DRAGBuffer is empty: it holds no finished episode ({self.size()} steps of unfinished ones). A model made "
                "by Model.load(...) starts with an empty replay buffer: load it too, model.load_replay_buffer(path), "
                "before learn() (train.py: --resume RUN_DIR); for a new model, set learning_starts above the episode length"
            )
        return super().sample(batch_size, env)

    # -- storage ------------------------------------------------------------------------------
    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        if self.pixel_mode:
            if "obs_frame" not in infos[0]:
                raise ValueError(
                    "DRAGBuffer in pixel mode stores frames from LatentGoalWrapper's info['obs_frame']; "
                    "collect transitions through a LatentGoalWrapper"
                )
            for env_idx, info in enumerate(infos):
                self.frames[self.pos, env_idx] = info["obs_frame"]
                self.last_next_frames[env_idx] = info["next_frame"]
                self.terminal_frames.pop((self.pos, env_idx), None)
                if done[env_idx]:
                    self.terminal_frames[(self.pos, env_idx)] = np.array(info["next_frame"], dtype=np.uint8)
        if "state" in infos[0]:
            if self.states is None:
                self.states = np.zeros((self.buffer_size, self.n_envs, np.size(infos[0]["state"])), dtype=np.float32)
            self.states[self.pos] = [np.ravel(info["state"]) for info in infos]
        super().add(obs, next_obs, action, reward, done, infos)

    def stored_states(self) -> np.ndarray | None:
        """The true states of the stored transitions, (size · n_envs, state_dim); ``None`` when the env reports none."""
        if self.states is None:
            return None
        return self.states[: self.size()].reshape(-1, self.states.shape[-1])

    def sample_images(self, n: int) -> np.ndarray:
        """``n`` stored frames drawn uniformly with replacement (the representation's data R).

        :return: uint8 (n, H, W, 3)
        """
        positions, envs = self._sample_stored(n)
        return self.frames[positions, envs]

    def sample_latents(self, n: int) -> np.ndarray:
        """``n`` stored achieved-goal latents, uniformly (for goal strategies' density models).

        An empty buffer gives an empty (0, d) array: density models then keep choosing uniformly.
        """
        if self.size() == 0:
            return np.zeros((0, self.observations["achieved_goal"].shape[-1]), np.float32)
        positions, envs = self._sample_stored(n)
        return self.observations["achieved_goal"][positions, envs].astype(np.float32)

    def _sample_stored(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        if self.size() == 0:
            raise RuntimeError("the replay buffer is empty: collect transitions before sampling frames")
        flat = np.random.randint(0, self.size() * self.n_envs, size=n)
        positions, envs = np.unravel_index(flat, (self.size(), self.n_envs))
        return positions, envs

    def reward_rates(self, n: int) -> tuple[float, float]:
        """Mean latent reward of ``n`` real and of ``n`` relabelled transitions of finished episodes.

        A rate near 1 for both means the latent reward fires whatever the agent does (a
        collapsed latent space); near 0 for both, that it never teaches anything (pixel mode only).

        :return: (real mean reward, relabelled mean reward)
        """
        finished = np.flatnonzero(self.ep_length[: self.size()].ravel() > 0)  # HER samples finished episodes only
        if len(finished) == 0:
            return float("nan"), float("nan")
        positions, envs = np.unravel_index(finished[np.random.randint(0, len(finished), size=n)], (self.size(), self.n_envs))
        real = self._get_real_samples(positions, envs).rewards
        relabelled = self._get_virtual_samples(positions, envs).rewards
        return float(real.mean()), float(relabelled.mean())

    def latent_std(self) -> float:
        """Mean over latent dimensions of the std of the stored achieved-goal latents (pixel mode only)."""
        stored = self.observations["achieved_goal"][: self.size()]
        return float(stored.reshape(-1, stored.shape[-1]).std(axis=0).mean())

    # -- latent refresh ----------------------------------------------------------------------------
    def refresh_latents(self, should_stop: Callable[[], bool] | None = None) -> bool:
        """Re-encode every stored frame with the current (EMA) encoder, in bounded chunks of distinct frames.

        Observation and achieved-goal latents come from the frames; next latents are the
        following transition's, the episode's terminal frame, or, for the latest transition of
        each env, its stored next frame. Desired goals are latent codes with no frame and stay
        as drawn.

        :param should_stop: checked before every chunk; when it returns true the refresh stops
            and the buffer is left as it was (a Ctrl-C within one chunk)
        :return: ``False`` when ``should_stop`` stopped it, else ``True``
        """
        if not self.pixel_mode or self.size() == 0:
            return True
        cache = self.latent_wrapper.latent_cache  # each distinct frame is encoded once (sb3_drag.latent_cache)
        upper = self.size()
        flat_frames = self.frames[:upper].reshape(upper * self.n_envs, *self.frames.shape[2:])
        try:
            latents = cache.encode(flat_frames, self.refresh_batch_size, should_stop).reshape(upper, self.n_envs, -1)
        except CacheInterrupted:
            return False
        next_latents = np.roll(latents, -1, axis=0)  # transition t continues at t + 1 (same env)
        last_written = (self.pos - 1) % self.buffer_size
        next_latents[last_written] = cache.encode(self.last_next_frames)
        if self.terminal_frames:
            keys = list(self.terminal_frames)
            terminal = cache.encode(np.stack([self.terminal_frames[key] for key in keys]))
            positions, envs = (np.array(index) for index in zip(*keys))
            next_latents[positions, envs] = terminal
        for key in ("observation", "achieved_goal"):
            self.observations[key][:upper] = latents
            self.next_observations[key][:upper] = next_latents
        return True

    # -- sampling --------------------------------------------------------------------------------
    def _get_real_samples(  # type: ignore[override]
        self, batch_indices: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        if not self.pixel_mode:
            return super()._get_real_samples(batch_indices, env_indices, env)
        return self._latent_samples(batch_indices, env_indices, env, new_goals=None)

    def _get_virtual_samples(  # type: ignore[override]
        self, batch_indices: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        if not self.pixel_mode:
            return super()._get_virtual_samples(batch_indices, env_indices, env)
        return self._latent_samples(batch_indices, env_indices, env, new_goals=self._sample_goals(batch_indices, env_indices))

    def _sample_goals(self, batch_indices: np.ndarray, env_indices: np.ndarray) -> np.ndarray:
        """Hindsight goals from the episode's future, a ``prior_goal_fraction`` of them from the prior."""
        goals = super()._sample_goals(batch_indices, env_indices)
        if self.prior_goal_fraction > 0:
            from_prior = np.random.uniform(size=len(goals)) < self.prior_goal_fraction
            if from_prior.any():
                prior = np.random.standard_normal((int(from_prior.sum()), goals.shape[-1]))
                goals[from_prior] = prior.astype(goals.dtype)
        return goals

    def _latent_samples(
        self,
        batch_indices: np.ndarray,
        env_indices: np.ndarray,
        env: VecNormalize | None,
        new_goals: np.ndarray | None,
    ) -> DictReplayBufferSamples:
        obs = {key: values[batch_indices, env_indices] for key, values in self.observations.items()}
        next_obs = {key: values[batch_indices, env_indices] for key, values in self.next_observations.items()}
        if new_goals is not None:
            obs["desired_goal"] = new_goals
        # the target bootstraps on the transition's goal, also where the wrapper drew a new one
        next_obs["desired_goal"] = obs["desired_goal"]
        latent_env = self.latent_wrapper
        # the reward of (s, a, s') for goal g depends on the *next* achieved goal
        rewards = latent_env.compute_reward(next_obs["achieved_goal"], obs["desired_goal"])
        if latent_env.terminate_on_success:
            dones = latent_env.is_success(next_obs["achieved_goal"], obs["desired_goal"]).astype(np.float32)
        else:  # episodes end only by time limit, which is not terminal
            stored = self.dones[batch_indices, env_indices] * (1 - self.timeouts[batch_indices, env_indices])
            dones = stored.astype(np.float32)
        obs_n = self._normalize_obs(obs, env)  # type: ignore[arg-type]
        next_obs_n = self._normalize_obs(next_obs, env)  # type: ignore[arg-type]
        assert isinstance(obs_n, dict) and isinstance(next_obs_n, dict), "dict observations stay dicts"
        return DictReplayBufferSamples(
            observations={key: self.to_torch(value) for key, value in obs_n.items()},
            actions=self.to_torch(self.actions[batch_indices, env_indices]),
            next_observations={key: self.to_torch(value) for key, value in next_obs_n.items()},
            dones=self.to_torch(dones).reshape(-1, 1),
            rewards=self.to_torch(self._normalize_reward(rewards.reshape(-1, 1), env)),
        )

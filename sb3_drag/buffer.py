"""DRAGBuffer: a HerReplayBuffer that stores each frame once and keeps its latents fresh.

The two modes are two classes over :class:`BaseDRAGBuffer`: :class:`DRAGBuffer` (pixel mode,
a :class:`~sb3_drag.LatentGoalWrapper` in the env stack) and :class:`StateDRAGBuffer` (any other
goal env, a plain ``HerReplayBuffer``). ``DRAGBuffer(...)`` builds the one its env calls for.
"""

from __future__ import annotations

import inspect
from abc import abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar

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


class BaseDRAGBuffer(HerReplayBuffer):
    """What both modes of :class:`DRAGBuffer` share: the argument checks, the true states kept for
    diagnostics, sampling stored transitions, and the reason an empty buffer cannot be sampled.

    The constructor arguments are those of ``HerReplayBuffer`` plus:

    :param prior_goal_fraction: fraction of relabelled goals drawn from the prior N(0, I)
        instead of the episode's future (pixel mode only)
    :param refresh_batch_size: frames encoded per chunk by :meth:`DRAGBuffer.refresh_latents` (bounds memory)
    """

    #: whether the buffer stores frames (:class:`DRAGBuffer`) or is a plain HER buffer (:class:`StateDRAGBuffer`)
    pixel_mode: ClassVar[bool]
    #: true state after each stored transition (``info["state"]``) when the env reports one, for
    #: diagnostics only (:mod:`sb3_drag.zoo.frontier`): nothing trains on it; ``None`` until the first one
    states: np.ndarray | None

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
        _check_goal_space(observation_space)
        if not 0.0 <= prior_goal_fraction <= 1.0:
            raise ValueError(f"prior_goal_fraction must be in [0, 1], got {prior_goal_fraction}")
        if refresh_batch_size < 1:
            raise ValueError(f"refresh_batch_size must be >= 1, got {refresh_batch_size}")
        self._check_env(env, buffer_size, n_envs, copy_info_dict, prior_goal_fraction)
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
        self._allocate_storage()
        self.states = None

    @abstractmethod
    def _check_env(self, env: VecEnv, buffer_size: int, n_envs: int, copy_info_dict: bool, prior_goal_fraction: float) -> None:
        """Raise a ``ValueError`` where the env does not fit this mode or these arguments."""

    def _allocate_storage(self) -> None:
        """Allocate what this mode stores besides HER's arrays (nothing by default)."""

    def _restore_storage(self, state: dict[str, Any]) -> None:
        """Bring what this mode stores besides HER's arrays back to full size in a pickled ``state`` (nothing by default)."""

    # -- pickling ---------------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        """Drops the env (HER) and pickles only the filled part of the true states."""
        state = super().__getstate__()
        if self.states is not None:
            state["states"] = self.states[: self.size()]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        # a buffer pickled when one class held both modes is a "DRAGBuffer" with the mode as an attribute
        if state.pop("pixel_mode", self.pixel_mode) != self.pixel_mode:
            self.__class__ = StateDRAGBuffer if type(self) is DRAGBuffer else DRAGBuffer  # type: ignore[assignment]
        self._restore_storage(state)
        if state.get("states") is not None:
            state["states"] = _grown(state["states"], state["buffer_size"], state["n_envs"], np.float32)
        state.setdefault("states", None)  # buffers saved before the true states were kept
        super().__setstate__(state)

    # -- storage and sampling ---------------------------------------------------------------------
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

    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """HER's add, after what this mode keeps beside the transition (:meth:`_store_extras`)."""
        self._store_extras(done, infos)
        super().add(obs, next_obs, action, reward, done, infos)

    def _store_extras(self, done: np.ndarray, infos: list[dict[str, Any]]) -> None:
        """Keep the true states the env reports in ``info["state"]``."""
        if "state" in infos[0]:
            if self.states is None:
                self.states = np.zeros((self.buffer_size, self.n_envs, np.size(infos[0]["state"])), dtype=np.float32)
            self.states[self.pos] = [np.ravel(info["state"]) for info in infos]

    def stored_states(self) -> np.ndarray | None:
        """The true states of the stored transitions, (size · n_envs, state_dim); ``None`` when the env reports none."""
        if self.states is None:
            return None
        return self.states[: self.size()].reshape(-1, self.states.shape[-1])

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


class DRAGBuffer(BaseDRAGBuffer):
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

    Without a LatentGoalWrapper, on any goal env (state or image observations), ``DRAGBuffer(...)``
    builds a :class:`StateDRAGBuffer`, a plain ``HerReplayBuffer`` (and an instance of DRAGBuffer too).

    The constructor arguments are those of :class:`BaseDRAGBuffer`.
    """

    pixel_mode = True
    frames: np.ndarray
    #: frame after the last transition of an episode, keyed by (position, env index)
    terminal_frames: dict[tuple[int, int], np.ndarray]
    #: next frame of the latest transition of each env (its successor is not stored yet)
    last_next_frames: np.ndarray
    latent_env: LatentGoalWrapper | None
    #: float32 numbers per transition besides the latents: the action (a few dimensions), reward, done, timeout
    SCALARS_PER_TRANSITION = 8

    def __new__(cls, *args: Any, **kwargs: Any) -> DRAGBuffer:
        """``DRAGBuffer(...)`` on an env without a LatentGoalWrapper builds a :class:`StateDRAGBuffer`."""
        arguments = inspect.signature(cls.__init__).bind_partial(None, *args, **kwargs).arguments
        if cls is DRAGBuffer and "env" in arguments and find_latent_wrapper(arguments["env"]) is None:
            return StateDRAGBuffer(*args, **kwargs)  # type: ignore[return-value]  # registered as a DRAGBuffer
        return super().__new__(cls)  # no env: unpickling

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

    def _check_env(self, env: VecEnv, buffer_size: int, n_envs: int, copy_info_dict: bool, prior_goal_fraction: float) -> None:
        """The env must hold a LatentGoalWrapper, the buffer one episode per env, and infos no frame copies."""
        latent_env = find_latent_wrapper(env)
        if latent_env is None:
            raise ValueError(
                f"{type(self).__name__} stores frames and needs a VecEnv with a LatentGoalWrapper; "
                "wrap the pixel VecEnv first: LatentGoalWrapper(venv, representation)"
            )
        if buffer_size // n_envs < latent_env.horizon:
            raise ValueError(
                f"buffer_size {buffer_size} cannot hold one whole episode ({latent_env.horizon} steps) per env ({n_envs} "
                f"envs), which hindsight relabelling needs; set buffer_size >= {latent_env.horizon * n_envs}"
            )
        if copy_info_dict:
            raise ValueError(
                "copy_info_dict=True would keep every frame of LatentGoalWrapper's info alive; DRAGBuffer stores "
                "frames itself and computes rewards without infos: use copy_info_dict=False"
            )

    def _allocate_storage(self) -> None:
        """The frame of every transition slot, the terminal frames and each env's latest next frame."""
        self.latent_env = find_latent_wrapper(self.env)
        frame_shape = self.latent_wrapper.representation.image_shape
        self.frames = np.zeros((self.buffer_size, self.n_envs, *frame_shape), dtype=np.uint8)
        self.terminal_frames = {}
        self.last_next_frames = np.zeros((self.n_envs, *frame_shape), dtype=np.uint8)

    # -- run-time links (never pickled) -----------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        """Drops the env links and pickles only the filled part of the frames."""
        state = super().__getstate__()
        state.pop("latent_env", None)
        state["frames"] = self.frames[: self.size()]
        return state

    def _restore_storage(self, state: dict[str, Any]) -> None:
        """The frames at full size; the env link stays unset until ``set_env``."""
        state["frames"] = _grown(state["frames"], state["buffer_size"], state["n_envs"], np.uint8)
        state["latent_env"] = None

    def truncate_last_trajectory(self) -> None:
        """Close unfinished episodes (SB3) and keep their last next frame as a terminal frame."""
        unfinished = np.flatnonzero(self._current_ep_start != self.pos)
        super().truncate_last_trajectory()
        last = (self.pos - 1) % self.buffer_size
        for env_idx in unfinished:
            self.terminal_frames[(last, int(env_idx))] = self.last_next_frames[env_idx].copy()

    def set_env(self, env: VecEnv) -> None:
        """Attach the env after loading; it must contain the LatentGoalWrapper."""
        super().set_env(env)
        self.latent_env = find_latent_wrapper(env)
        if self.latent_env is None:
            raise ValueError("this DRAGBuffer holds pixel transitions: set_env needs a VecEnv with a LatentGoalWrapper")

    @property
    def representation(self) -> Representation:
        """The representation of the env's LatentGoalWrapper."""
        return self.latent_wrapper.representation

    @property
    def latent_wrapper(self) -> LatentGoalWrapper:
        """The env's :class:`~sb3_drag.LatentGoalWrapper`: it encodes, rewards and draws goals."""
        if self.latent_env is None:
            raise RuntimeError("DRAGBuffer has no LatentGoalWrapper attached; call set_env(env) after loading")
        return self.latent_env

    # -- storage ------------------------------------------------------------------------------
    def _store_extras(self, done: np.ndarray, infos: list[dict[str, Any]]) -> None:
        """Keep the frames of LatentGoalWrapper's ``info["obs_frame"]`` and ``info["next_frame"]``, then the true states."""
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
        super()._store_extras(done, infos)

    def sample_images(self, n: int) -> np.ndarray:
        """``n`` stored frames drawn uniformly with replacement (the representation's data R).

        :return: uint8 (n, H, W, 3)
        """
        positions, envs = self._sample_stored(n)
        return self.frames[positions, envs]

    def reward_rates(self, n: int) -> tuple[float, float]:
        """Mean latent reward of ``n`` real and of ``n`` relabelled transitions of finished episodes.

        A rate near 1 for both means the latent reward fires whatever the agent does (a
        collapsed latent space); near 0 for both, that it never teaches anything.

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
        """Mean over latent dimensions of the std of the stored achieved-goal latents."""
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
        if self.size() == 0:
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
        return self._latent_samples(batch_indices, env_indices, env, new_goals=None)

    def _get_virtual_samples(  # type: ignore[override]
        self, batch_indices: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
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


class StateDRAGBuffer(BaseDRAGBuffer):
    """:class:`DRAGBuffer` on a goal env without a LatentGoalWrapper (state or image observations):
    a plain ``HerReplayBuffer`` that keeps the true states and explains an empty buffer.

    ``DRAGBuffer(...)`` builds it on such an env, and it counts as a DRAGBuffer
    (``isinstance(buffer, DRAGBuffer)``); ``pixel_mode`` tells the two apart.

    The constructor arguments are those of :class:`BaseDRAGBuffer`.
    """

    pixel_mode = False

    def _check_env(self, env: VecEnv, buffer_size: int, n_envs: int, copy_info_dict: bool, prior_goal_fraction: float) -> None:
        """Prior goals are latent codes: they need a LatentGoalWrapper."""
        if prior_goal_fraction > 0:
            raise ValueError(
                "prior_goal_fraction > 0 draws goals from the VAE prior N(0, I): it needs a LatentGoalWrapper env "
                f"(got prior_goal_fraction={prior_goal_fraction} on a state-based env); use 0.0 there"
            )


DRAGBuffer.register(StateDRAGBuffer)  # what DRAGBuffer(...) builds is a DRAGBuffer in both modes


def _check_goal_space(observation_space: spaces.Space) -> None:
    """Raise a ``ValueError`` unless the observations are goal-conditioned Dicts, saying how to get them."""
    if not isinstance(observation_space, spaces.Dict):
        hint = (
            "wrap your pixel VecEnv first: LatentGoalWrapper(venv, representation)"
            if is_image_space(observation_space, check_channels=False)
            else "use a goal-conditioned env (observation, achieved_goal, desired_goal)"
        )
        raise ValueError(f"DRAGBuffer needs goal-conditioned Dict observations, got {observation_space}; {hint}")


def _grown(filled: np.ndarray, buffer_size: int, n_envs: int, dtype: type) -> np.ndarray:
    """A pickled array's filled part (size, n_envs, ...) back in a zeroed array of all (buffer_size, n_envs) slots."""
    grown: np.ndarray = np.zeros((buffer_size, n_envs, *filled.shape[2:]), dtype=dtype)
    grown[: len(filled)] = filled
    return grown

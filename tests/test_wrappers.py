"""LatentGoalWrapper: latent observations and rewards, goals, success handling, re-encoding."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from latent_agent import ENV_ID, SIZE, TINY_REP, make_agent
from stable_baselines3.common.env_util import make_vec_env

import sb3_drag
from sb3_drag import (
    LatentGoalWrapper,
    Representation,
)


def test_new_goal_on_success_draws_a_goal_from_where_the_agent_is() -> None:
    """With δ huge every step succeeds: each step draws a new goal, the episode goes on, and the
    buffer's targets bootstrap on the goal the transition was taken for."""
    rep, env, model = make_agent("rig", n_envs=2, new_goal_on_success=True, distance_threshold=1e6)
    obs = env.reset()
    goals = [obs["desired_goal"]]
    for _ in range(3):
        obs, rewards, dones, infos = env.step(np.zeros((2, 2), np.float32))
        goals.append(obs["desired_goal"])
        assert not dones.any() and rewards.tolist() == [1.0, 1.0] and all(info["is_success"] for info in infos)
        np.testing.assert_allclose(env._start_latents, obs["observation"])
    assert all(not np.isclose(a, b).any() for a, b in zip(goals, goals[1:]))
    model.learn(300)
    batch = model.replay_buffer.sample(256)
    np.testing.assert_array_equal(batch.next_observations["desired_goal"].numpy(), batch.observations["desired_goal"].numpy())


def test_new_goal_on_success_excludes_termination() -> None:
    venv = make_vec_env(ENV_ID, n_envs=1, env_kwargs={"image_size": SIZE})
    with pytest.raises(ValueError, match="set one of them"):
        LatentGoalWrapper(venv, Representation(**TINY_REP), terminate_on_success=True, new_goal_on_success=True)


def test_frame_shape_mismatch_is_a_clear_error() -> None:
    rep = Representation(method="rig", **TINY_REP)
    venv = make_vec_env(ENV_ID, n_envs=1, env_kwargs={"image_size": 64})
    with pytest.raises(ValueError, match="image_size"):
        LatentGoalWrapper(venv, rep)


def test_wrapping_a_plain_gym_env_is_a_clear_error() -> None:
    rep = Representation(method="rig", seed=0, **TINY_REP)
    # rl_zoo3 (imported by test_plots.py) replaces gymnasium's TimeLimit by its PatchedTimeLimit
    with pytest.raises(TypeError, match="LatentGoalWrapper wraps a VecEnv, got (Patched)?TimeLimit; use make_vec_env"):
        LatentGoalWrapper(gym.make(ENV_ID, image_size=SIZE), rep)


def test_wrapper_observations_and_info() -> None:
    rep = Representation(method="rig", **TINY_REP)
    venv = make_vec_env(ENV_ID, n_envs=3, seed=1, env_kwargs={"image_size": SIZE})
    env = LatentGoalWrapper(venv, rep, seed=1)
    obs = env.reset()
    np.testing.assert_allclose(obs["observation"], rep.encode(env.current_frames), atol=1e-6)
    first_goals = obs["desired_goal"].copy()
    for t in range(50):
        obs, rewards, dones, infos = env.step(np.zeros((3, 2), np.float32))
        if t < 49:
            np.testing.assert_array_equal(obs["desired_goal"], first_goals)
            assert not dones.any()
            np.testing.assert_allclose(rewards, env.compute_reward(obs["achieved_goal"], first_goals))
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)
    assert not np.allclose(obs["desired_goal"], first_goals), "a new goal is drawn per episode"
    assert infos[0]["terminal_observation"]["achieved_goal"].shape == (rep.latent_dim,)
    assert infos[0]["next_frame"].shape == rep.image_shape


class RecordingPrior(sb3_drag.goals.PriorGoalStrategy):
    """Prior goals; remembers the start latent each ended episode reports."""

    def __init__(self) -> None:
        super().__init__()
        self.starts: list[np.ndarray] = []

    def observe_episode(self, start_latent: np.ndarray, goal_latent: np.ndarray, success: bool) -> None:
        self.starts.append(start_latent.copy())


def test_reencode_moves_the_episode_start_latents_to_the_new_encoder() -> None:
    """Goal strategies learn from (start, goal, success): after a phase the start must be in the new code."""
    rep = Representation(method="rig", seed=0, **TINY_REP)
    strategy = RecordingPrior()
    env = LatentGoalWrapper(make_vec_env(ENV_ID, n_envs=2, seed=0, env_kwargs={"image_size": SIZE}), rep, strategy, seed=0)
    env.reset()
    start_frames = env.current_frames.copy()
    old_start = rep.encode(start_frames)
    rng = np.random.default_rng(0)
    rep.train_phase(lambda n: rng.integers(0, 256, (n, SIZE, SIZE, 3), dtype=np.uint8))
    env.reencode()
    for _ in range(50):  # T = 50: both episodes end on the last step
        env.step(np.zeros((2, 2), np.float32))
    assert len(strategy.starts) == 2
    np.testing.assert_allclose(np.stack(strategy.starts), rep.encode(start_frames), atol=1e-6)
    assert not np.allclose(np.stack(strategy.starts), old_start, atol=1e-4)


def test_success_termination_encodes_each_frame_once() -> None:
    """One env ends at its time limit while two end on latent success in the same step."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    rep = Representation(method="rig", seed=0, **TINY_REP)
    horizons = [1, 50, 50]
    venv = DummyVecEnv([lambda t=t: Monitor(gym.make(ENV_ID, image_size=SIZE, max_episode_steps=t)) for t in horizons])
    env = LatentGoalWrapper(venv, rep, seed=0, terminate_on_success=True, distance_threshold=1e6)  # every step succeeds
    env.reset()
    encoded: list[int] = []
    encode = rep.encode
    rep.encode = lambda frames: encoded.append(len(frames)) or encode(frames)  # type: ignore[method-assign]
    obs, _, dones, infos = env.step(np.zeros((3, 2), np.float32))
    assert dones.all() and [info["TimeLimit.truncated"] for info in infos] == [True, False, False]
    # at most 3 frames after the step + 3 first frames of the new episodes: frames seen before are looked up (LatentCache)
    assert 0 < sum(encoded) <= 6, encoded
    np.testing.assert_allclose(obs["observation"], encode(env.current_frames), atol=1e-6)
    for info in infos:
        np.testing.assert_allclose(info["terminal_observation"]["observation"], encode(info["next_frame"][None])[0], atol=1e-6)

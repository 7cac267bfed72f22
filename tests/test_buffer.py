"""DRAGBuffer: hindsight relabelling, latent rewards, frames and latents, save/load, a drop-in HerReplayBuffer."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from latent_agent import ENV_ID, SIZE, TINY_REP, make_agent
from stable_baselines3 import DDPG, DQN, SAC, TD3, HerReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv

from sb3_drag import (
    DRAGBuffer,
    LatentGoalWrapper,
    Representation,
)
from sb3_drag.buffer import StateDRAGBuffer


def test_hindsight_goals_come_from_the_same_episode_future() -> None:
    rep, env, model = make_agent("rig", n_envs=2)
    model.learn(400)
    buffer = model.replay_buffer
    rng = np.random.default_rng(0)
    valid = np.argwhere(buffer.ep_length[: buffer.size()] > 0)
    picks = valid[rng.integers(len(valid), size=300)]
    batch_idx, env_idx = picks[:, 0], picks[:, 1]
    goals = buffer._sample_goals(batch_idx, env_idx)
    for g, t, e in zip(goals, batch_idx, env_idx):
        start, length = buffer.ep_start[t, e], buffer.ep_length[t, e]
        future = [(start + k) % buffer.buffer_size for k in range((t - start) % buffer.buffer_size, length)]
        candidates = buffer.next_observations["achieved_goal"][future, e]
        assert np.isclose(candidates, g).all(axis=1).any()


def test_prior_goal_fraction_replaces_relabelled_goals() -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    model.replay_buffer.prior_goal_fraction = 1.0
    model.learn(250)
    buffer = model.replay_buffer
    idx = np.zeros(500, int) + np.argmax(buffer.ep_length[:, 0] > 0)
    goals = buffer._sample_goals(idx, np.zeros(500, int))
    future = buffer.next_observations["achieved_goal"][:50, 0]
    assert not np.isclose(goals[:, None], future[None]).all(-1).any(), "prior goals must not be hindsight goals"
    assert abs(goals.std() - 1.0) < 0.15


def test_success_termination_recomputes_dones() -> None:
    rep, env, model = make_agent("rig", n_envs=1, terminate_on_success=True, distance_threshold=0.5)
    model.learn(400)
    batch = model.replay_buffer.sample(512)
    success = env.is_success(batch.next_observations["achieved_goal"].numpy(), batch.observations["desired_goal"].numpy())
    np.testing.assert_array_equal(batch.dones.numpy().ravel(), success.astype(np.float32))


@pytest.mark.parametrize("n_envs", [1, 2])
@pytest.mark.parametrize("algo", [SAC, TD3, DDPG, DQN], ids=lambda a: a.__name__)
@pytest.mark.parametrize("image_obs_space", [False, True], ids=["state", "image"])
def test_drop_in_replacement_for_her_on_a_goal_env(image_obs_space: bool, algo, n_envs: int) -> None:
    """With no LatentGoalWrapper, DRAGBuffer trains and samples exactly as HerReplayBuffer does."""
    batches = []
    for buffer_class in (HerReplayBuffer, DRAGBuffer):
        env = make_vec_env(
            lambda: BitFlippingEnv(n_bits=6, continuous=algo is not DQN, max_steps=6, image_obs_space=image_obs_space),
            n_envs=n_envs, seed=3,
        )  # fmt: skip
        model = algo("MultiInputPolicy", env, replay_buffer_class=buffer_class, learning_starts=50, seed=3, batch_size=16,
                     policy_kwargs=dict(net_arch=[16]), buffer_size=1000)  # fmt: skip
        model.learn(100)
        np.random.seed(7)
        batches.append(model.replay_buffer.sample(64))
    her, drag = batches
    for key in her.observations:
        assert torch.equal(her.observations[key], drag.observations[key])
    assert torch.equal(her.actions, drag.actions)
    assert torch.equal(her.rewards, drag.rewards) and torch.equal(her.dones, drag.dones)


def test_dragbuffer_builds_the_class_of_its_env_and_pickles_keep_it(tmp_path) -> None:
    """A LatentGoalWrapper env gets the pixel DRAGBuffer, any other goal env a StateDRAGBuffer (a DRAGBuffer too)."""
    _, _, pixel = make_agent("rig", n_envs=1)
    state = TD3("MultiInputPolicy", BitFlippingEnv(n_bits=4, continuous=True), replay_buffer_class=DRAGBuffer)
    assert type(pixel.replay_buffer) is DRAGBuffer and pixel.replay_buffer.pixel_mode
    assert type(state.replay_buffer) is StateDRAGBuffer and not state.replay_buffer.pixel_mode
    assert isinstance(state.replay_buffer, DRAGBuffer) and issubclass(StateDRAGBuffer, DRAGBuffer)
    state.learn(60)
    state.save_replay_buffer(tmp_path / "state.pkl")
    state.load_replay_buffer(tmp_path / "state.pkl")
    assert type(state.replay_buffer) is StateDRAGBuffer
    # a state-mode pickle from when one DRAGBuffer class held both modes (its pixel_mode attribute False)
    legacy = DRAGBuffer.__new__(DRAGBuffer)
    legacy.__setstate__({**state.replay_buffer.__getstate__(), "pixel_mode": False})
    assert type(legacy) is StateDRAGBuffer and "pixel_mode" not in vars(legacy)


def test_save_and_load_replay_buffer_keeps_frames(tmp_path) -> None:
    rep, env, model = make_agent("drag", n_envs=1)
    model.learn(330)  # ends inside an episode
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    buffer = model.replay_buffer
    frames = buffer.frames[: buffer.size()].copy()
    pending = env.current_frames.copy()
    # only the filled part of the frames is written (5000 slots, 330 filled)
    assert (tmp_path / "buffer.pkl").stat().st_size < 0.2 * buffer.frames.nbytes
    _, env2, model2 = make_agent("drag", n_envs=1)
    model2.load_replay_buffer(tmp_path / "buffer.pkl", truncate_last_traj=True)
    loaded = model2.replay_buffer
    assert loaded.frames.shape == buffer.frames.shape
    np.testing.assert_array_equal(loaded.frames[: len(frames)], frames)
    assert loaded.representation is env2.representation
    # the truncated episode keeps its last next frame: refreshed latents stay exact
    np.testing.assert_array_equal(loaded.terminal_frames[(loaded.pos - 1, 0)], pending[0])
    loaded.refresh_latents()
    np.testing.assert_allclose(
        loaded.next_observations["achieved_goal"][loaded.pos - 1, 0], env2.representation.encode(pending)[0], atol=1e-3
    )
    loaded.sample(32)


def test_a_loaded_model_without_its_buffer_says_the_buffer_is_empty(tmp_path) -> None:
    rep, env, model = make_agent("drag", n_envs=1)
    model.learn(330)
    model.save(tmp_path / "model")
    loaded = TD3.load(tmp_path / "model", env=env)
    assert loaded.num_timesteps > loaded.learning_starts  # training samples from the first step on
    with pytest.raises(RuntimeError, match=r"DRAGBuffer is empty: .* model.load_replay_buffer\(path\)"):
        loaded.learn(100, reset_num_timesteps=False)


def test_buffer_is_not_pickled_into_the_model_zip(tmp_path) -> None:
    rep, env, model = make_agent("drag", n_envs=1)
    model.save(tmp_path / "model")
    size_mb = (tmp_path / "model.zip").stat().st_size / 2**20
    assert size_mb < 2, "the representation or frames leaked into the model zip"


def test_dragbuffer_on_a_pixel_env_without_wrapper_is_a_clear_error() -> None:
    venv = make_vec_env(ENV_ID, n_envs=1, env_kwargs={"image_size": SIZE})
    with pytest.raises(ValueError, match="LatentGoalWrapper"):
        TD3("MultiInputPolicy", venv, replay_buffer_class=DRAGBuffer)


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_sampled_rewards_follow_the_latent_rule_on_the_next_achieved_goal(reward_type: str) -> None:
    # a wide threshold makes sparse rewards non-trivial; dense rewards differ for every sample
    rep, env, model = make_agent("rig", n_envs=2, reward_type=reward_type, distance_threshold=1.0)
    model.learn(300)
    batch = model.replay_buffer.sample(512)
    next_ag, obs_ag = batch.next_observations["achieved_goal"].numpy(), batch.observations["achieved_goal"].numpy()
    goal = batch.observations["desired_goal"].numpy()
    distance = np.linalg.norm(next_ag - goal, axis=-1)
    expected = (distance < 1.0).astype(np.float32) if reward_type == "sparse" else -distance
    np.testing.assert_allclose(batch.rewards.numpy().ravel(), expected, rtol=1e-6)
    assert 0 < (distance < 1.0).mean() < 1
    assert not np.allclose(np.linalg.norm(obs_ag - goal, axis=-1), distance)


def test_prior_goals_and_info_copies_are_rejected_where_they_make_no_sense() -> None:
    with pytest.raises(ValueError, match="prior_goal_fraction"):
        TD3(
            "MultiInputPolicy",
            BitFlippingEnv(n_bits=4, continuous=True),
            replay_buffer_class=DRAGBuffer,
            replay_buffer_kwargs=dict(prior_goal_fraction=0.5),
        )
    rep = Representation(method="rig", **TINY_REP)
    env = LatentGoalWrapper(make_vec_env(ENV_ID, n_envs=1, env_kwargs={"image_size": SIZE}), rep)
    with pytest.raises(ValueError, match="copy_info_dict"):
        TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, replay_buffer_kwargs=dict(copy_info_dict=True))


def test_refresh_after_a_second_learn_keeps_the_last_next_latent() -> None:
    """A second learn() resets the env mid-episode; the stored transition keeps its own next frame."""
    rep, env, model = make_agent("rig", n_envs=1)
    model.learn(230)
    buffer = model.replay_buffer
    last = buffer.pos - 1
    expected = buffer.next_observations["achieved_goal"][last, 0].copy()
    model.learn(0)  # reset_num_timesteps=True resets the env
    buffer.refresh_latents()
    np.testing.assert_allclose(buffer.next_observations["achieved_goal"][last, 0], expected, atol=1e-3)


def test_a_stopped_refresh_leaves_the_buffer_as_it_was() -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    model.learn(300)
    buffer = model.replay_buffer
    stored = {key: value.copy() for key, value in buffer.observations.items()}
    rep.train_phase(buffer.sample_images)
    buffer.refresh_batch_size, calls = 10, []  # chunks of distinct frames
    assert not buffer.refresh_latents(lambda: calls.append(1) or len(calls) > 1)  # stops before its 2nd chunk
    for key, value in stored.items():
        np.testing.assert_array_equal(buffer.observations[key], value)
    assert buffer.refresh_latents(lambda: False)
    assert not np.allclose(buffer.observations["observation"][:300], stored["observation"][:300])

"""End-to-end tests of the SB3 integration: wrapper, buffer, callbacks on a real maze and real SB3 agents."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch
from sb3_contrib import TQC
from stable_baselines3 import DDPG, DQN, SAC, TD3, HerReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv

import sb3_drag
from sb3_drag import (
    CoverageEvalCallback,
    DRAGBuffer,
    LatentGoalWrapper,
    Representation,
    RepresentationCallback,
    RepresentationSchedule,
)

ENV_ID = "sb3_drag/PixelMaze1-v0"
SIZE = 48
TINY_REP = dict(image_size=SIZE, channels=(8, 16, 32), dense=(64,), train_size=200, batch_size=50, n_epochs=2)
TINY_AGENT = dict(
    learning_starts=200, batch_size=64, buffer_size=5_000, train_freq=4, gradient_steps=1,
    policy_kwargs=dict(net_arch=[32, 32]),
)


def make_agent(method: str, algo=TD3, n_envs: int = 2, seed: int = 0, **wrapper_kwargs):
    rep = Representation(method=method, seed=seed, **TINY_REP)
    venv = make_vec_env(ENV_ID, n_envs=n_envs, seed=seed, env_kwargs={"image_size": SIZE})
    env = LatentGoalWrapper(venv, rep, seed=seed, **wrapper_kwargs)
    model = algo("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, seed=seed, **copy.deepcopy(TINY_AGENT))
    return rep, env, model


def assert_latents_fresh(buffer: DRAGBuffer, rep: Representation) -> None:
    """Stored latents equal a fresh encoding of the stored frames (obs and next obs).

    Encoding one frame and a batch of frames differ by float rounding (~1e-7 at the VAE's own
    scale); standardized latents (unit RMS) scale that up by 1 / the VAE's spread, which is ~1e-3
    for these tiny, briefly trained VAEs, hence 1e-3 (a stale latent is off by O(1)).
    """
    size = buffer.size()
    fresh = rep.encode(buffer.frames[:size].reshape(-1, *rep.image_shape)).reshape(size, buffer.n_envs, -1)
    np.testing.assert_allclose(buffer.observations["observation"][:size], fresh, atol=1e-3)
    np.testing.assert_allclose(buffer.observations["achieved_goal"][:size], fresh, atol=1e-3)
    for (pos, env_idx), frame in buffer.terminal_frames.items():
        np.testing.assert_allclose(buffer.next_observations["achieved_goal"][pos, env_idx], rep.encode(frame[None])[0], atol=1e-3)
    continuing = [(p, e) for p in range(size - 1) for e in range(buffer.n_envs) if (p, e) not in buffer.terminal_frames]
    for p, e in continuing:
        np.testing.assert_allclose(buffer.next_observations["achieved_goal"][p, e], fresh[p + 1, e], atol=1e-3)


@pytest.mark.parametrize("method", ["rig", "skewfit", "drag"])
def test_td3_end_to_end(method: str, tmp_path) -> None:
    rep, env, model = make_agent(method)
    rep_cb = RepresentationCallback(rep, RepresentationSchedule(every=400, first=400), save_path=str(tmp_path), n_shift_states=64)
    eval_venv = make_vec_env(ENV_ID, n_envs=8, seed=100, env_kwargs={"image_size": SIZE})
    eval_cb = CoverageEvalCallback(eval_venv, rep, n_goals=20, eval_freq=600, log_path=str(tmp_path), best_model_save_path=str(tmp_path), verbose=0)
    model.learn(1200, callback=[rep_cb, eval_cb])
    buffer = model.replay_buffer
    assert rep.n_phases >= 2
    assert buffer.size() * buffer.n_envs == 1200
    assert_latents_fresh(buffer, rep)
    # rewards of sampled batches follow the latent rule on (next achieved goal, desired goal)
    batch = buffer.sample(256)
    expected = env.compute_reward(batch.next_observations["achieved_goal"].numpy(), batch.observations["desired_goal"].numpy())
    np.testing.assert_array_equal(batch.rewards.numpy().ravel(), expected)
    assert batch.dones.sum() == 0  # time limits are never terminal
    assert "embedding_shift" in rep_cb.last_stats and rep_cb.last_stats["embedding_shift"] >= 0
    data = np.load(tmp_path / "evaluations.npz")
    assert set(data.files) >= {"timesteps", "results", "ep_lengths", "successes", "goal_states"}
    assert data["successes"].shape == (len(data["timesteps"]), 20)
    assert 0.0 <= eval_cb.last_coverage <= 1.0
    assert (tmp_path / "representation.pt").exists() and (tmp_path / "best_model.zip").exists()


@pytest.mark.parametrize("algo", [SAC, TQC])
def test_sac_and_tqc_run(algo) -> None:
    rep, env, model = make_agent("drag", algo=algo, n_envs=1)
    model.learn(500, callback=RepresentationCallback(rep, RepresentationSchedule(every=300, first=300), n_shift_states=0))
    assert rep.n_phases == 1
    assert_latents_fresh(model.replay_buffer, rep)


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
    np.testing.assert_allclose(loaded.next_observations["achieved_goal"][loaded.pos - 1, 0],
                               env2.representation.encode(pending)[0], atol=1e-3)
    loaded.sample(32)


def test_coverage_with_few_goals_skips_trustworthiness(tmp_path) -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    eval_venv = make_vec_env(ENV_ID, n_envs=4, seed=100, env_kwargs={"image_size": SIZE})
    eval_cb = CoverageEvalCallback(eval_venv, rep, n_goals=6, eval_freq=250, log_path=str(tmp_path), verbose=0)
    model.learn(250, callback=eval_cb)
    assert np.load(tmp_path / "evaluations.npz")["successes"].shape == (1, 6)


def test_first_eval_comes_early_then_the_grid(tmp_path) -> None:
    rep, env, model = make_agent("rig", n_envs=2)
    eval_venv = make_vec_env(ENV_ID, n_envs=4, seed=100, env_kwargs={"image_size": SIZE})
    eval_cb = CoverageEvalCallback(eval_venv, rep, n_goals=4, eval_freq=300, first_eval=100, log_path=str(tmp_path), verbose=0)
    model.learn(700, callback=eval_cb)
    assert np.load(tmp_path / "evaluations.npz")["timesteps"].tolist() == [100, 300, 600]


def test_continuing_from_python_appends_to_the_evaluation_history(tmp_path) -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    eval_venv = make_vec_env(ENV_ID, n_envs=4, seed=100, env_kwargs={"image_size": SIZE})
    log = str(tmp_path)
    model.learn(450, callback=CoverageEvalCallback(eval_venv, rep, n_goals=4, eval_freq=200, log_path=log, verbose=0))
    model.save(tmp_path / "model")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    rep.save(tmp_path / "representation.pt")
    first = np.load(tmp_path / "evaluations.npz")["successes"]

    rep2 = Representation.load(tmp_path / "representation.pt")
    env2 = LatentGoalWrapper(make_vec_env(ENV_ID, n_envs=1, seed=1, env_kwargs={"image_size": SIZE}), rep2, seed=1)
    model2 = TD3.load(tmp_path / "model", env=env2)
    model2.load_replay_buffer(tmp_path / "buffer.pkl")
    fresh = CoverageEvalCallback(eval_venv, rep2, n_goals=4, eval_freq=200, verbose=0)
    model2.learn(10, callback=fresh, reset_num_timesteps=False)
    assert fresh.timesteps == [], "a loaded model at step 450 is not evaluated at once"
    evaluation = CoverageEvalCallback(eval_venv, rep2, n_goals=4, eval_freq=200, log_path=log, verbose=0)
    evaluation.load_evaluations()
    assert evaluation.next_eval == 600 and evaluation.best_coverage == first.mean(1).max()
    model2.learn(400, callback=evaluation, reset_num_timesteps=False)
    with np.load(tmp_path / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [200, 400, 600, 800]
        np.testing.assert_array_equal(data["successes"][:2], first)
    other_goals = CoverageEvalCallback(eval_venv, rep2, n_goals=4, goal_seed=1, log_path=log, verbose=0)
    with pytest.raises(ValueError, match="another goal set"):
        other_goals.load_evaluations()


def test_buffer_is_not_pickled_into_the_model_zip(tmp_path) -> None:
    rep, env, model = make_agent("drag", n_envs=1)
    model.save(tmp_path / "model")
    size_mb = (tmp_path / "model.zip").stat().st_size / 2**20
    assert size_mb < 2, "the representation or frames leaked into the model zip"


def test_frame_shape_mismatch_is_a_clear_error() -> None:
    rep = Representation(method="rig", **TINY_REP)
    venv = make_vec_env(ENV_ID, n_envs=1, env_kwargs={"image_size": 64})
    with pytest.raises(ValueError, match="image_size"):
        LatentGoalWrapper(venv, rep)


def test_wrapping_a_plain_gym_env_is_a_clear_error() -> None:
    rep = Representation(method="rig", seed=0, **TINY_REP)
    with pytest.raises(TypeError, match="LatentGoalWrapper wraps a VecEnv, got TimeLimit; use make_vec_env"):
        LatentGoalWrapper(gym.make(ENV_ID, image_size=SIZE), rep)


def test_dragbuffer_on_a_pixel_env_without_wrapper_is_a_clear_error() -> None:
    venv = make_vec_env(ENV_ID, n_envs=1, env_kwargs={"image_size": SIZE})
    with pytest.raises(ValueError, match="LatentGoalWrapper"):
        TD3("MultiInputPolicy", venv, replay_buffer_class=DRAGBuffer)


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
        TD3("MultiInputPolicy", BitFlippingEnv(n_bits=4, continuous=True), replay_buffer_class=DRAGBuffer,
            replay_buffer_kwargs=dict(prior_goal_fraction=0.5))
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
    buffer.refresh_batch_size, calls = 100, []
    assert not buffer.refresh_latents(lambda: calls.append(1) or len(calls) > 1)  # stops before its 2nd chunk
    for key, value in stored.items():
        np.testing.assert_array_equal(buffer.observations[key], value)
    assert buffer.refresh_latents(lambda: False)
    assert not np.allclose(buffer.observations["observation"][:300], stored["observation"][:300])


def test_a_stop_during_the_refresh_undoes_the_phase_and_keeps_it_pending() -> None:
    rep, env, model = make_agent("drag", n_envs=1)
    model.learn(150)
    stop = []
    callback = RepresentationCallback(rep, RepresentationSchedule(first=100, every=100), n_shift_states=0,
                                      should_stop=lambda: bool(stop), on_interrupt=lambda: None)
    before = copy.deepcopy(rep.state_dict())
    refresh = model.replay_buffer.refresh_latents

    def stop_then_refresh(should_stop=None):
        stop.append(1)  # a signal arrives after the phase's last step
        return refresh(should_stop)

    model.replay_buffer.refresh_latents = stop_then_refresh
    model.learn(60, callback=callback, reset_num_timesteps=False)  # the phase at step 200
    assert callback.pending_updates is not None and rep.n_phases == 0
    for key, value in rep.state_dict()["vae"].items():
        torch.testing.assert_close(value, before["vae"][key])


def test_an_interrupted_evaluation_stays_due_and_runs_when_training_starts_again(tmp_path) -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    eval_venv = make_vec_env(ENV_ID, n_envs=4, seed=100, env_kwargs={"image_size": SIZE})
    stop = [False]
    cb = CoverageEvalCallback(eval_venv, rep, n_goals=4, eval_freq=200, log_path=str(tmp_path), should_stop=lambda: stop[0], verbose=0)
    model.learn(196, callback=cb)
    stop[0] = True
    model.learn(10, callback=cb, reset_num_timesteps=False)
    assert cb.timesteps == [] and cb.next_eval == 200 and not (tmp_path / "evaluations.npz").exists()
    resumed = CoverageEvalCallback(eval_venv, rep, n_goals=4, eval_freq=200, log_path=str(tmp_path), verbose=0)
    resumed.load_state_dict(cb.state_dict())  # as train.py --resume does from the checkpoint
    model.learn(0, callback=resumed, reset_num_timesteps=False)  # on training start, before any step
    assert resumed.timesteps == [model.num_timesteps] and model.num_timesteps > 200 and resumed.next_eval == 400


def test_coverage_start_states_do_not_depend_on_the_number_of_eval_envs(tmp_path) -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    coverage = []
    for n_eval_envs in (3, 7):
        eval_venv = make_vec_env(ENV_ID, n_envs=n_eval_envs, seed=5, env_kwargs={"image_size": SIZE})
        cb = CoverageEvalCallback(eval_venv, rep, n_goals=12, eval_freq=0, verbose=0)
        cb.goal_states = np.zeros_like(cb.goal_states)  # the start cell: first-hit times depend on the start
        cb.threshold = 0.2
        cb.init_callback(model)
        coverage.append(cb.rollout_goals()[1])
    assert len(set(coverage[0])) > 2, "first-hit steps should vary with the start states"
    np.testing.assert_array_equal(*coverage)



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
    assert sum(encoded) == 6, encoded  # 3 frames after the step + 3 first frames of the new episodes
    np.testing.assert_allclose(obs["observation"], encode(env.current_frames), atol=1e-6)
    for info in infos:
        np.testing.assert_allclose(info["terminal_observation"]["observation"], encode(info["next_frame"][None])[0], atol=1e-6)

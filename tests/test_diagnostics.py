"""AgentDiagnosticsCallback and the buffer statistics it logs, on a real maze with a real TD3."""

from __future__ import annotations

import numpy as np
import pytest
import pandas as pd
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation
from sb3_drag.diagnostics import AgentDiagnosticsCallback
from sb3_drag.goals import GoalStrategy

SIZE = 48
TINY_REP = dict(image_size=SIZE, channels=(8, 16, 32), dense=(64,), train_size=200, batch_size=50, n_epochs=2)


def make_model(seed: int = 0, learning_starts: int = 200) -> TD3:
    rep = Representation(method="rig", seed=seed, **TINY_REP)
    venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=seed, env_kwargs={"image_size": SIZE})
    env = LatentGoalWrapper(venv, rep, seed=seed)
    return TD3(
        "MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, seed=seed, learning_starts=learning_starts,
        batch_size=32, buffer_size=2000, train_freq=4, gradient_steps=1, policy_kwargs=dict(net_arch=[16]),
    )  # fmt: skip


def next_frames(buffer: DRAGBuffer) -> np.ndarray:
    n = buffer.size()
    following = np.concatenate([buffer.frames[1:n, 0], buffer.last_next_frames[None, 0]])
    for (pos, _), frame in buffer.terminal_frames.items():
        following[pos] = frame
    return following


def test_logged_fractions_match_the_stored_transitions(tmp_path) -> None:
    model = make_model(learning_starts=600)  # random actions only: every row covers 200 steps
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(600, callback=AgentDiagnosticsCallback(sample_freq=100, n_samples=256))
    rows = pd.read_csv(tmp_path / "progress.csv")
    buffer = model.replay_buffer
    saturated = np.mean(np.abs(buffer.actions[:600, 0]) >= 0.99)
    unchanged = np.mean(np.all(buffer.frames[:600, 0] == next_frames(buffer), axis=(1, 2, 3)))
    assert np.isclose(rows["diagnostics/saturated_actions"].mean(), saturated)
    assert np.isclose(rows["diagnostics/unchanged_frames"].mean(), unchanged)
    pinned = np.mean(
        np.all(buffer.frames[:600, 0] == next_frames(buffer), axis=(1, 2, 3))
        & (np.abs(buffer.actions[:600, 0]).max(axis=1) >= 0.5)
    )
    assert np.isclose(rows["diagnostics/pinned_steps"].mean(), pinned) and 0 < pinned < unchanged
    assert rows["diagnostics/latent_success"].between(0, 1).all()
    # an untrained encoder squeezes every frame together: every hindsight reward fires, no prior goal is reached
    assert rows["diagnostics/relabelled_reward"].dropna().eq(1.0).all()
    assert rows["diagnostics/real_reward"].dropna().eq(0.0).all()
    assert (rows["diagnostics/latent_std"].dropna() < 0.15).all()


class ReachedThenFar(GoalStrategy):
    """Goals that alternate: the start latent (reached at the first step), then one no state reaches."""

    calls = 0

    def sample_goals(self, start_latents: np.ndarray) -> np.ndarray:
        self.calls += 1
        return start_latents.copy() if self.calls % 2 else np.full_like(start_latents, 1e3)


def test_latent_success_is_the_share_of_goals_reached_also_with_a_new_goal_at_each_success(tmp_path) -> None:
    rep = Representation(method="rig", seed=0, **TINY_REP)  # untrained: every frame within 0.15 of the start's
    venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=0, env_kwargs={"image_size": SIZE})
    env = LatentGoalWrapper(venv, rep, ReachedThenFar(), seed=0, new_goal_on_success=True)
    model = TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, learning_starts=500, buffer_size=1000)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(200, callback=AgentDiagnosticsCallback())  # 4 episodes, each: one goal reached, one not
    rows = pd.read_csv(tmp_path / "progress.csv")
    assert rows["diagnostics/latent_success"].dropna().tolist() == [pytest.approx(0.5)]  # the goals at the ends: 0


def test_training_is_the_same_with_and_without_diagnostics() -> None:
    actions = []
    for callback in (None, AgentDiagnosticsCallback(sample_freq=50, n_samples=64)):
        model = make_model(seed=3)
        model.learn(500, callback=callback)
        actions.append(model.replay_buffer.actions[:500].copy())
    np.testing.assert_array_equal(actions[0], actions[1])


def test_reward_rates_of_an_empty_buffer_are_nan() -> None:
    model = make_model()
    model._setup_learn(10)
    real, relabelled = model.replay_buffer.reward_rates(8)
    assert np.isnan(real) and np.isnan(relabelled)

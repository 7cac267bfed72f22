"""RepresentationCallback and CoverageEvalCallback: end-to-end runs, phases, evaluations, interrupts."""

from __future__ import annotations

import copy
import time
import zipfile

import numpy as np
import pandas as pd
import pytest
import torch
from latent_agent import ENV_ID, SIZE, assert_latents_fresh, make_agent
from sb3_contrib import TQC
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnvWrapper

from sb3_drag import (
    CoverageEvalCallback,
    LatentGoalWrapper,
    Representation,
    RepresentationCallback,
    RepresentationSchedule,
)


@pytest.mark.parametrize("method", ["rig", "skewfit", "drag"])
def test_td3_end_to_end(method: str, tmp_path) -> None:
    rep, env, model = make_agent(method)
    rep_cb = RepresentationCallback(
        rep, RepresentationSchedule(every=400, first=400), save_path=str(tmp_path), n_shift_states=64
    )
    eval_venv = make_vec_env(ENV_ID, n_envs=8, seed=100, env_kwargs={"image_size": SIZE})
    eval_cb = CoverageEvalCallback(
        eval_venv, rep, n_goals=20, eval_freq=600, log_path=str(tmp_path), best_model_save_path=str(tmp_path), verbose=0
    )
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
    assert rep_cb.last_stats["embedding_shift_relative"] > 0  # in units of the encodings' spread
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


def test_coverage_with_few_goals_skips_trustworthiness_and_logs_its_time(tmp_path) -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    eval_venv = make_vec_env(ENV_ID, n_envs=4, seed=100, env_kwargs={"image_size": SIZE})
    eval_cb = CoverageEvalCallback(eval_venv, rep, n_goals=6, eval_freq=250, log_path=str(tmp_path), verbose=0)
    started = time.perf_counter()
    model.learn(250, callback=eval_cb)
    assert np.load(tmp_path / "evaluations.npz")["successes"].shape == (1, 6)
    row = pd.read_csv(tmp_path / "progress.csv").dropna(subset=["eval/success_coverage"]).iloc[0]
    assert 0.0 < row["eval/time"] < time.perf_counter() - started
    assert "eval/trustworthiness_states" not in row.index
    with zipfile.ZipFile(tmp_path / "evaluations.npz") as archive:  # compressed: the committed results stay small
        assert {info.compress_type for info in archive.infolist()} == {zipfile.ZIP_DEFLATED}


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


def test_a_stop_during_the_refresh_undoes_the_phase_and_keeps_it_pending() -> None:
    rep, env, model = make_agent("drag", n_envs=1)
    model.learn(150)
    stop = []
    callback = RepresentationCallback(
        rep,
        RepresentationSchedule(first=100, every=100),
        n_shift_states=0,
        should_stop=lambda: bool(stop),
        on_interrupt=lambda: None,
    )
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
    cb = CoverageEvalCallback(
        eval_venv, rep, n_goals=4, eval_freq=200, log_path=str(tmp_path), should_stop=lambda: stop[0], verbose=0
    )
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


class StepCount(VecEnvWrapper):
    """Counts the steps of the wrapped eval VecEnv."""

    def __init__(self, venv) -> None:
        super().__init__(venv)
        self.steps = 0

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        self.steps += 1
        return self.venv.step_wait()


def test_a_batch_of_goals_ends_when_every_episode_has_its_first_success() -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    eval_venv = StepCount(make_vec_env(ENV_ID, n_envs=3, seed=5, env_kwargs={"image_size": SIZE}))
    cb = CoverageEvalCallback(eval_venv, rep, n_goals=7, eval_freq=0, verbose=0)
    cb.init_callback(model)
    cb.threshold = 100.0  # every state reaches every goal: each episode ends at its first step
    reached, lengths, _ = cb.rollout_goals()
    assert reached.all() and np.all(lengths == 1) and eval_venv.steps == 3  # 3 batches (3 + 3 + 1 goals), 1 step each
    cb.threshold = 0.0  # nothing is reached: every batch runs the whole horizon T
    eval_venv.steps = 0
    reached, lengths, _ = cb.rollout_goals()
    assert not reached.any() and np.all(lengths == cb.horizon) and eval_venv.steps == 3 * cb.horizon


def test_goal_frames_are_rendered_once_when_training_starts_not_at_construction() -> None:
    rep, env, model = make_agent("rig", n_envs=1)
    eval_venv = make_vec_env(ENV_ID, n_envs=2, seed=5, env_kwargs={"image_size": SIZE})
    base = eval_venv.envs[0].unwrapped
    rendered = []
    render_states = base.render_states
    base.render_states = lambda states: rendered.append(len(states)) or render_states(states)
    cb = CoverageEvalCallback(eval_venv, rep, n_goals=5, eval_freq=0, verbose=0)
    assert rendered == []
    cb.init_callback(model)
    cb.rollout_goals()
    cb.rollout_goals()
    assert rendered == [5]
    np.testing.assert_array_equal(cb.goal_frames, render_states(cb.goal_states))

"""A user's own pixel env: the template (examples/own_env.py) trains, and each break of the contract is one line.

The broken envs are the template with one edit, registered under their own id, as a user's
first try would look.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

import examples.own_env
from sb3_drag.zoo import plots
from sb3_drag import CoverageEvalCallback, DRAGBuffer, LatentGoalWrapper, Representation
from sb3_drag.envs import EnvContractError, get_pixel_env

REPO = Path(__file__).resolve().parents[1]
TEMPLATE = REPO / "examples" / "own_env.py"
ENV_ID = "own_env/Room-v0"
SIZE = 32
TINY_REP = dict(image_size=SIZE, channels=(8, 16), dense=(32,), train_size=100, batch_size=50, n_epochs=1)

#: a user's mistake: (the template's text, what it became, the start of the one-line error)
BREAKS = {
    "plain_gymnasium_env": [("class RoomEnv(PixelEnv):", "class RoomEnv(gym.Env):")],
    "no_success_threshold": [("    success_threshold = 0.1", "    # success_threshold = 0.1")],
    "no_horizon": [("    horizon = 50", "    # horizon = 50"), ("max_episode_steps=RoomEnv.horizon", "max_episode_steps=50")],
    "no_sample_valid_states": [("def sample_valid_states", "def sample_states")],
    "no_state_on_reset": [('self._current_frame(), {"state"', 'self._current_frame(), {"position"')],
    "no_state_on_step": [('False, False, {"state"', 'False, False, {"position"')],
    "no_time_limit": [("max_episode_steps=RoomEnv.horizon", "max_episode_steps=None")],
    "time_limit_past_horizon": [("max_episode_steps=RoomEnv.horizon", "max_episode_steps=100")],
}
ERRORS = {
    "plain_gymnasium_env": "sb3_drag needs a PixelEnv, got RoomEnv, a plain gymnasium.Env",
    "no_success_threshold": "RoomEnv has no success_threshold: set the class attribute to a distance > 0 in the units of info['state']",
    "no_horizon": "RoomEnv has no horizon: set the class attribute to the episode length",
    "no_sample_valid_states": "RoomEnv does not implement sample_valid_states of sb3_drag.envs.PixelEnv",
    "no_state_on_reset": "RoomEnv.reset() returned no info['state']",
    "no_state_on_step": "RoomEnv.step() returned no info['state']",
    "no_time_limit": "RoomEnv's episode did not end at horizon=50 steps: register the id with gym.register(..., max_episode_steps=50)",
    "time_limit_past_horizon": "RoomEnv's episode did not end at horizon=50 steps",
}


def broken_source(case: str) -> str:
    """The template with the case's edits, registered as ``broken/<case>-v0``."""
    source = TEMPLATE.read_text().replace(ENV_ID, f"broken/{case}-v0")
    for old, new in BREAKS[case]:
        assert old in source, f"the template no longer holds {old!r}: update BREAKS"
        source = source.replace(old, new)
    return source


def broken_env_id(case: str) -> str:
    exec(compile(broken_source(case), f"broken_{case}.py", "exec"), {"__name__": f"broken_{case}"})
    return f"broken/{case}-v0"


def venv_of(env_id: str, n_envs: int = 2):
    return make_vec_env(env_id, n_envs=n_envs, seed=0, env_kwargs={"image_size": SIZE})


def assert_one_line(error: pytest.ExceptionInfo[BaseException], case: str) -> None:
    assert ERRORS[case] in str(error.value), str(error.value)
    assert "\n" not in str(error.value)


# --- the template --------------------------------------------------------------------------------


def test_the_template_keeps_the_contract() -> None:
    env = gym.make(ENV_ID, image_size=SIZE)
    base = get_pixel_env(env)
    obs, info = env.reset(seed=0)
    assert obs.shape == (SIZE, SIZE, 3) and obs.dtype == np.uint8 and info["state"].shape == (base.state_dim,)
    states = base.sample_valid_states(5, seed=1)
    np.testing.assert_array_equal(states, base.sample_valid_states(5, seed=1))
    frames = base.render_states(states)
    for state, frame in zip(states, frames, strict=True):  # render_states([s])[0] is the observation at s
        np.testing.assert_array_equal(base.set_state(state), frame)
    assert len({frame.tobytes() for frame in frames}) == 5  # the agent shows: every state its own frame
    for t in range(1, base.horizon + 1):
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert "state" in info and (terminated or truncated) == (t == base.horizon)
    assert examples.own_env.RoomEnv.__abstractmethods__ == frozenset()


def test_the_template_trains_with_train_py_gym_packages(tmp_path: Path) -> None:
    """The command of docs/own-env.md, made short: real TD3, a phase and an evaluation, from the template."""
    command = [
        sys.executable, str(REPO / "train.py"), "--algo", "td3", "--method", "drag", "--gym-packages", "examples.own_env",
        "--env", ENV_ID, "-n", "400", "-f", str(tmp_path / "logs"), "--num-threads", "1", "--device", "cpu",
        "-params", "learning_starts:200", "representation_schedule.every:200", "representation.n_epochs:1",
        "representation.train_size:100", "--eval-freq", "400", "--eval-episodes", "10", "--n-eval-envs", "10",
    ]  # fmt: skip
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    run = tmp_path / "logs" / "td3" / "own_env-Room-v0_1"
    with np.load(run / "evaluations.npz") as data:
        assert list(data["timesteps"]) == [400] and data["successes"].shape == (1, 10)
    assert (run / "representation.pt").is_file()
    assert "Success coverage:" in result.stdout


def test_docs_python_example_trains_on_the_template(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/own-env.md's Python use runs as written, and its folder (no train.py args.yml) plots."""
    (block,) = re.findall(r"```python\n(.*?)```", (REPO / "docs" / "own-env.md").read_text(), flags=re.S)
    result = subprocess.run(
        [sys.executable, "-c", block], cwd=tmp_path, capture_output=True, text=True, timeout=300,
        env={**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert "success coverage:" in result.stdout
    (command,) = re.findall(r"`python -m sb3_drag.plots (logs/own_env [^`]*)`", (REPO / "docs" / "own-env.md").read_text())
    monkeypatch.chdir(tmp_path)
    assert plots.main(command.split()) == 0
    assert {"coverage.png", "success_maps.png", "latent_map_Room-v0_drag.png"} <= {
        p.name for p in (tmp_path / "logs" / "own_env" / "plots").iterdir()
    }


# --- each break of the contract: one line, at construction or on the first reset or step ----------------


@pytest.mark.parametrize("case", sorted(BREAKS))
def test_latent_goal_wrapper_names_the_missing_piece(case: str) -> None:
    with pytest.raises(EnvContractError) as error:
        env = LatentGoalWrapper(venv_of(broken_env_id(case)), Representation(**TINY_REP), seed=0)
        env.reset()
        for _ in range(60):  # past the horizon
            env.step(np.stack([env.action_space.sample() for _ in range(env.num_envs)]))
    assert_one_line(error, case)


@pytest.mark.parametrize("case", sorted(set(BREAKS) - {"no_time_limit", "time_limit_past_horizon"}))  # it stops at horizon
def test_coverage_evaluation_names_the_missing_piece(case: str) -> None:
    rep = Representation(**TINY_REP)
    model = TD3("MultiInputPolicy", LatentGoalWrapper(venv_of(ENV_ID), rep), policy_kwargs=dict(net_arch=[8]),
                replay_buffer_class=DRAGBuffer, buffer_size=200, learning_starts=0)  # fmt: skip
    with pytest.raises(EnvContractError) as error:
        evaluation = CoverageEvalCallback(venv_of(broken_env_id(case), n_envs=4), rep, n_goals=4)
        evaluation.init_callback(model)
        evaluation.evaluate()
    assert_one_line(error, case)


def test_a_buffer_smaller_than_an_episode_names_the_horizon() -> None:
    env = LatentGoalWrapper(venv_of(ENV_ID), Representation(**TINY_REP))
    with pytest.raises(ValueError, match=r"buffer_size 60 cannot hold one whole episode \(50 steps\) per env \(2 envs\)"):
        TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, buffer_size=60)


def test_train_py_says_the_missing_state_in_one_line_before_training(tmp_path: Path) -> None:
    """Measured before: 54 s of training, then ``KeyError: 'state'`` and 30 lines at the first evaluation."""
    (tmp_path / "my_env.py").write_text(broken_source("no_state_on_step"))
    result = subprocess.run(
        [sys.executable, str(REPO / "train.py"), "--gym-packages", "my_env", "--env", "broken/no_state_on_step-v0",
         "-f", str(tmp_path / "logs"), "--num-threads", "1", "--device", "cpu"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(tmp_path)},
    )  # fmt: skip
    assert result.returncode == 2, result.stderr[-2000:]
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"train.py: error: {ERRORS['no_state_on_step']}: return the true state")

"""The README's Python example is examples/drag_maze.py, and it runs as written."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env

from sb3_drag import LatentGoalWrapper, Representation, RepresentationConfig
from sb3_drag.envs.base import DEFAULT_IMAGE_SIZE, PAPER_IMAGE_SIZE
from sb3_drag.envs.registration import MAZE_IDS, POINT_MAZE_IDS

ROOT = Path(__file__).resolve().parents[1]


def readme_python_block() -> str:
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert blocks, "README.md has no python example"
    return blocks[0]


def test_readme_example_is_the_examples_file() -> None:
    assert readme_python_block() == (ROOT / "examples" / "drag_maze.py").read_text()


@pytest.mark.slow
def test_readme_example_runs_as_written(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "drag_maze.py")], cwd=tmp_path, capture_output=True, text=True, timeout=1200
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "success coverage:" in out.stdout
    data = np.load(tmp_path / "logs" / "example" / "evaluations.npz")
    assert list(data["timesteps"]) == [1500, 3000]
    assert (tmp_path / "logs" / "example" / "representation.pt").exists()


def test_readme_example_needs_no_env_kwargs() -> None:
    """The README's Python use: the env ids and ``Representation()`` agree on the frame size."""
    assert "env_kwargs" not in readme_python_block()


@pytest.mark.parametrize("env_id", sorted(MAZE_IDS))
def test_env_ids_and_representation_share_the_frame_size(env_id: str) -> None:
    representation = Representation(seed=0)
    venv = make_vec_env(env_id, n_envs=1, seed=0)
    env = LatentGoalWrapper(venv, representation, seed=0)  # raises when the sizes differ
    assert venv.observation_space.shape == tuple(representation.image_shape) == (DEFAULT_IMAGE_SIZE, DEFAULT_IMAGE_SIZE, 3)
    assert env.reset()["observation"].shape == (1, representation.config.latent_dim)
    env.close()


def test_paper_frame_size_is_one_argument_each_side() -> None:
    representation = Representation(config=RepresentationConfig.paper(), seed=0)
    venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=0, env_kwargs={"image_size": PAPER_IMAGE_SIZE})
    LatentGoalWrapper(venv, representation, seed=0).close()
    assert venv.observation_space.shape == tuple(representation.image_shape) == (82, 82, 3)


def test_the_representation_table_of_the_docs_names_every_config_field() -> None:
    """docs/command-line.md's ``representation`` table (the README links it) lists every RepresentationConfig field."""
    text = (ROOT / "docs" / "command-line.md").read_text()
    table = text.split("### `representation` block", 1)[1].split("\n### ", 1)[0]
    keys = {key for row in table.splitlines() if row.startswith("| `") for key in re.findall(r"`(\w+)`", row.split("|")[1])}
    fields = {f.name for f in dataclasses.fields(RepresentationConfig)}
    assert fields - keys == set(), "add these fields to docs/command-line.md's representation table"
    assert keys - fields == set(), "the table names settings that RepresentationConfig does not have"
    assert "sb3_drag/representation/config.py" in (ROOT / "README.md").read_text()


@pytest.mark.parametrize("env_id", ["sb3_drag/PixelReachHardWalls-v0", *sorted(POINT_MAZE_IDS)])
def test_robotics_env_ids_render_the_representations_frame_size(env_id: str) -> None:
    pytest.importorskip("mujoco", reason="the robotics envs are in the robotics extra")
    env = gym.make(env_id)
    assert env.observation_space.shape == (RepresentationConfig().image_size,) * 2 + (3,)
    env.close()


def readme_smoke_test() -> tuple[str, list[str]]:
    """The README's smoke-test command and the console lines it promises."""
    text = (ROOT / "README.md").read_text()
    command = re.search(r"```bash\n(python train\.py [^\n]*-f logs/smoke)\n```", text)
    expected = re.search(r"-f logs/smoke\n```\n```\n(.*?)```", text, flags=re.S)
    assert command and expected, "README.md lost its smoke test (command, then its output)"
    return command.group(1), expected.group(1).splitlines()


@pytest.mark.slow
def test_readme_smoke_test_prints_what_the_readme_shows(tmp_path: Path) -> None:
    command, expected = readme_smoke_test()
    argv = [str(ROOT / "train.py"), *command.split()[2:], "--num-threads", "1"]
    out = subprocess.run([sys.executable, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=1200)
    assert out.returncode == 0, out.stderr[-2000:]
    printed = [line for line in out.stdout.splitlines() if not line.startswith(("|", "-"))]
    for line in expected:  # "..." stands for what varies (times, the run folder)
        pattern = ".*".join(re.escape(part) for part in line.split("..."))
        assert any(re.fullmatch(pattern, p) for p in printed), f"README's smoke test shows {line!r}; printed:\n{out.stdout}"

"""``train.py --resume`` on every registered env id: a tiny run, stopped mid-episode, continues.

The toy mazes' state is data, so their episodes continue where they were; the MuJoCo envs (renderer
handles) cannot, so a resume closes their unfinished episode in the buffer and restarts it.
The MuJoCo ones render in software (~10-20 frames/s) and are marked slow.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import sb3_drag  # noqa: F401  (registers the ids)
from sb3_drag.zoo.cli import main
from sb3_drag.zoo.cli.checkpoint import read_checkpoint
from sb3_drag.zoo.results import env_name
from latent_agent import TINY_YML_REPRESENTATION
from test_train_cli import saved_buffer

ENV_IDS = [i for i in gym.registry if i.startswith("sb3_drag/")]
#: pure numpy envs, fast enough for the default suite
FAST_IDS = [i for i in ENV_IDS if i.startswith("sb3_drag/PixelMaze")]
TINY = {
    "default": {
        "learning_starts": 300,
        "batch_size": 32,
        "buffer_size": 2000,
        "train_freq": 4,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [32, 32]},
        "env_kwargs": {"image_size": 32},
        "representation": dict(TINY_YML_REPRESENTATION),
        "representation_schedule": {"first": 100, "every": 200},
    }
}
#: the checkpoint at 260 is mid-episode for every horizon (50, 300, 600, 800); the first gradient
#: step, at 300, can sample a MuJoCo env's transitions only once the resume closed its first episode
FIRST, RESUMED = 260, 340


@pytest.mark.parametrize("env_id", [pytest.param(i, marks=[] if i in FAST_IDS else [pytest.mark.slow]) for i in ENV_IDS])
def test_a_tiny_run_of_every_registered_env_resumes_and_continues(
    env_id: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    conf = tmp_path / "tiny.yml"
    conf.write_text(yaml.safe_dump(TINY))
    monkeypatch.chdir(tmp_path)
    common = ["--num-threads", "1", "--device", "cpu", "--verbose", "0", "--save-replay-buffer"]
    argv = ["-conf", str(conf), "--env", env_id, "--seed", "0", "-n", str(FIRST), "--save-freq", "220", "--eval-freq", "-1"]
    assert main([*common, *argv]) == 0
    run = tmp_path / "logs" / "td3" / f"{env_name(env_id)}_1"
    restored = read_checkpoint(run / "checkpoints").state["env"]["envs"] is not None
    assert restored is (env_id in FAST_IDS)
    assert main([*common, "--resume", str(run), "-n", str(RESUMED)]) == 0
    assert read_checkpoint(run / "checkpoints").meta["step"] == RESUMED
    buffer = saved_buffer(run / "replay_buffer.npz")
    assert buffer.size() == RESUMED
    # an env that could not be restored restarted its episode: the buffer closed the one before
    assert bool(buffer.dones[FIRST - 1, 0]) is not restored

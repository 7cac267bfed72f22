"""enjoy.py on a tiny train.py run: the animation's frames, its decoded goals, the rl-zoo flags and bad input."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image
from latent_agent import TINY_RUN as TINY

from sb3_drag.zoo.cli import main as train_main
from sb3_drag.zoo.cli.enjoy import animation_frames, load_agent, main, rollout, run_paths, side_by_side

ENV_NAME = "sb3_drag-PixelMaze1-v0"


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("enjoy")
    conf = folder / "tiny.yml"
    conf.write_text(yaml.safe_dump(TINY))
    argv = [
        "-conf",
        str(conf),
        "-f",
        str(folder / "logs"),
        "--seed",
        "0",
        "--save-freq",
        "200",
        "--device",
        "cpu",
        "--verbose",
        "0",
    ]
    assert train_main(argv) == 0
    return folder / "logs"


def test_gif_has_one_frame_per_step(logs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gif = tmp_path / "agent.gif"
    assert main(["--algo", "td3", "-f", str(logs), "--exp-id", "1", "-n", "60", "--gif", str(gif), "--deterministic"]) == 0
    with Image.open(gif) as image:
        assert image.n_frames == 60
        assert image.size == (2 * 6 * 32 + 2, 6 * 32 + 16)  # two panels enlarged to ~192 px, a gap, a caption
    out = capsys.readouterr().out
    assert "episode 1: 50 steps" in out and "1 episodes" in out and "(60 frames)" in out


def test_the_goal_shown_is_the_decoders_output(logs: Path) -> None:
    agent = load_agent(run_paths(logs / "td3" / f"{ENV_NAME}_1"))
    steps = rollout(agent, 70, seed=3, verbose=False)
    assert steps.frames.shape == (70, 32, 32, 3) and steps.episodes == [(50, steps.episodes[0][1])]
    assert (steps.goals[:50] == steps.goals[0]).all() and not (
        steps.goals[50] == steps.goals[0]
    ).all()  # a prior goal per episode
    images = animation_frames(agent.representation, steps)
    assert len(images) == 70
    for t in (0, 49, 50, 69):
        decoded = agent.representation.decode(steps.goals[t : t + 1])[0]
        expected = side_by_side(steps.frames[t], decoded, 6)
        np.testing.assert_array_equal(images[t][: expected.shape[0]], expected)
        z = agent.representation.encode(steps.frames[t : t + 1])[0]
        assert steps.distances[t] == pytest.approx(float(np.linalg.norm(z - steps.goals[t])), abs=1e-5)


def test_load_checkpoint_takes_its_representation(logs: Path) -> None:
    paths = run_paths(logs / "td3" / f"{ENV_NAME}_1")
    assert load_agent(paths).representation.n_phases == 2
    assert load_agent(paths, checkpoint_step=200).representation.n_phases == 1
    assert load_agent(paths, load_best=True).source.startswith("best_model.zip")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--exp-id", "7"], "no run"),
        (["--load-checkpoint", "250"], "no such checkpoint in .* \\(steps: \\[200, 400\\]\\)"),
        (["--method", "rig"], "was trained with 'drag'"),
        (["--load-best", "--load-checkpoint", "200"], "exclude each other"),
        (["--algo", "ppo"], "needs an off-policy algorithm"),
        (["-n", "0"], "must be >= 1"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_and_status_2(
    logs: Path, argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["-f", str(logs), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("enjoy.py: error: ")
    assert re.search(message, err), err

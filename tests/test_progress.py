"""What train.py prints while it runs: the start line, set-up durations, one line per phase, with -P too."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from latent_agent import TINY_RUN as TINY

from sb3_drag.zoo.cli import main

cli_main_module = importlib.import_module("sb3_drag.zoo.cli.main")  # the package's ``main`` is the function

RUN = "sb3_drag-PixelMaze1-v0"
PHASE_LINE = re.compile(
    r"^== Representation phase (\d+) at step (\d+): [\d.]+ s \(networks [\d.]+ s, then the buffer re-encoded\), "
    r"loss -?[\d.e+-]+, ESS \d+ of 50, embedding shift [\d.e+-]+ x the latent spread$",
    re.M,
)


def train(tmp_path: Path, *argv: str) -> int:
    conf = tmp_path / "tiny.yml"
    conf.write_text(yaml.safe_dump(TINY))
    return main(["-conf", str(conf), "-f", str(tmp_path / "logs"), "--seed", "0", "--device", "cpu", *argv])


def test_one_line_per_phase_and_the_progress_bar_keeps_working(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert train(tmp_path, "-P") == 0
    out = capsys.readouterr().out
    assert "First representation phase at step 100, first coverage evaluation at step 300." in out
    assert [(int(n), int(step)) for n, step in PHASE_LINE.findall(out)] == [(1, 100), (2, 300)]
    assert "Training finished: 400 env steps." in out
    assert "-- step" not in out  # the bar gives the time left


def test_the_start_line_names_only_what_happens_before_the_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert train(tmp_path, "-n", "200", "--eval-freq", "1000", "-params", "representation_schedule.first:300") == 0
    out = capsys.readouterr().out
    assert "No representation phase before step 200, one coverage evaluation at the end (step 200)." in out
    assert not PHASE_LINE.search(out)


def test_a_resume_says_its_step_and_long_set_up_steps_their_duration(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    assert train(tmp_path, "--save-freq", "200", "--verbose", "0") == 0
    capsys.readouterr()
    monkeypatch.setattr(cli_main_module, "SETUP_LINE_SECONDS", 0.0)  # every set-up step is "long"
    assert (
        main(["--resume", str(tmp_path / "logs" / "td3" / f"{RUN}_1"), "-n", "600", "--device", "cpu", "--verbose", "1"]) == 0
    )
    out = capsys.readouterr().out
    assert "up to step 600, resuming from step 400 (step_0000000400)" in out
    assert "Next representation phase at step 500, next coverage evaluation at step 600." in out
    assert re.search(r"^Set-up: checkpoint verified and read: [\d.]+ s$", out, re.M)
    assert re.search(r"^Set-up: model, replay buffer and envs restored from step_0000000400: [\d.]+ s$", out, re.M)
    assert [int(n) for n, _ in PHASE_LINE.findall(out)] == [3]


#: a line of SB3's console table that every table has
TABLE_ROW = re.compile(r"^\|\s+total_timesteps\s+\|", re.M)
PROGRESS_LINE = re.compile(r"^-- step (\d+) of 400 \((\d+) %\), [\d.]+ steps/s, about \d+ (s|min|h) left$", re.M)


def test_the_console_table_is_sparse_by_default_and_every_dump_with_log_interval(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """SB3 dumps every 4 episodes (200 steps of a maze): the console shows one table each CONSOLE_EVERY_STEPS."""
    monkeypatch.setattr(cli_main_module, "CONSOLE_EVERY_STEPS", 250)  # 5000 in a real run
    (tmp_path / "default").mkdir()
    (tmp_path / "every").mkdir()
    assert train(tmp_path / "default") == 0
    out = capsys.readouterr().out
    rows = (tmp_path / "default" / "logs" / "td3" / f"{RUN}_1" / "progress.csv").read_text().count("\n") - 1
    # dumps at steps 200, 300 (the evaluation's) and 400, all in the csv; tables at the first and past step 250
    assert (len(TABLE_ROW.findall(out)), rows) == (2, 3)
    assert [(int(step), int(share)) for step, share, _ in PROGRESS_LINE.findall(out)] == [(250, 62)]
    assert re.search(r"^== Evaluation at step 300: success coverage [\d.]+ \(best [\d.]+\)$", out, re.M)
    assert train(tmp_path / "every", "--log-interval", "1") == 0
    assert len(TABLE_ROW.findall(capsys.readouterr().out)) >= 8  # every episode's dump: 400 steps / 50


def test_ctrl_c_while_the_modules_load_is_one_line_and_exit_130(tmp_path: Path) -> None:
    """A Ctrl-C while torch loads: an import hook raises KeyboardInterrupt at ``import torch``, as SIGINT would there."""
    train_py = Path(__file__).resolve().parents[1] / "train.py"
    hook = (
        "import runpy, sys\n"
        "class CtrlC:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'torch':\n"
        "            raise KeyboardInterrupt\n"
        "sys.meta_path.insert(0, CtrlC())\n"
        f"sys.argv = [{str(train_py)!r}, '--help']\n"
        f"runpy.run_path({str(train_py)!r}, run_name='__main__')\n"
    )
    done = subprocess.run([sys.executable, "-c", hook], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 130 and done.stdout == "", done.stderr
    assert done.stderr == "train.py: interrupted while loading its modules; nothing was written\n"

"""A run folder that defends itself (issue 31): a final save as safe as a checkpoint, one writer
at a time, checkpoints that belong to their run, logs that survive a resume, untrusted files.

Each test reproduces one case measured on a tiny run (``test_train_cli.TINY``).
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest
import torch
from stable_baselines3 import TD3
from test_train_cli import ENV_NAME, load_model, write_tiny_conf

from sb3_drag.cli import main
from sb3_drag.cli.checkpoint import read_checkpoint
from sb3_drag.finite import nonfinite_tensors

BASE = ["--num-threads", "1", "--device", "cpu", "--verbose", "0"]


def run_dir(tmp_path: Path) -> Path:
    return tmp_path / "logs" / "td3" / f"{ENV_NAME}_1"


def one_error_line(err: str, *parts: str) -> None:
    assert err.count("\n") == 1 and err.startswith("train.py: error: ") and "Traceback" not in err, err
    for part in parts:
        assert part in err, err


# --- 1. the final save is a checkpoint -----------------------------------------------------------

#: learning rate 1e6 and 4 gradient steps in the very last rollout only (TINY: train_freq 4)
DIVERGES_AT_THE_END = ["-n", "400", "--seed", "1", "--eval-freq", "-1", "-params", "learning_rate:1e6", "learning_starts:396",
                       "gradient_steps:4", "representation_schedule.every:100000"]  # fmt: skip


@pytest.mark.parametrize("save_freq", [[], ["--save-freq", "200"]], ids=["no_checkpoints", "with_checkpoints"])
def test_a_run_that_diverges_in_its_last_updates_writes_no_final_model(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], save_freq: list[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    assert main([*BASE, "-conf", str(conf), *DIVERGES_AT_THE_END, *save_freq]) == 1
    one_error_line(capsys.readouterr().err, "the run diverged", "before step 400")
    run = run_dir(tmp_path)
    assert not (run / f"{ENV_NAME}.zip").exists()
    if save_freq:
        assert read_checkpoint(run / "checkpoints").meta["step"] == 200  # the last sound state is kept


def _full_disk(*args: object, **kwargs: object) -> None:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _torch_full_disk(*args: object, **kwargs: object) -> None:
    raise RuntimeError("[enforce fail at inline_container.cc:626] . unexpected pos 128 vs 64")  # torch.save's words


@pytest.mark.parametrize(
    ("target", "fail", "flags", "names"),
    [
        (TD3, ("save_replay_buffer", _full_disk), ["--save-replay-buffer"], "replay_buffer.pkl in"),  # the final save
        (TD3, ("save", _full_disk), [], f"{ENV_NAME}.zip in"),
        (torch, ("save", _torch_full_disk), [], "representation.pt after phase 1 in"),  # the first phase's save
    ],
    ids=["final_replay_buffer", "final_model", "phase_representation"],
)  # fmt: skip
def test_a_full_disk_outside_the_checkpoints_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], target: object, fail: tuple, flags: list[str], names: str
) -> None:
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    monkeypatch.setattr(target, *fail)
    assert main([*BASE, "-conf", str(conf), "--seed", "1", "-n", "200", "--eval-freq", "-1", *flags]) == 1
    one_error_line(capsys.readouterr().err, "cannot write", names, "free disk space, then resume")
    assert not list(run_dir(tmp_path).glob(".tmp_*"))

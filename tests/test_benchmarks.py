"""The comparison script records the commands a user would type, with repository-relative paths."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def load_compare():
    spec = importlib.util.spec_from_file_location("compare", REPO / "benchmarks" / "compare.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["compare"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


def test_recorded_train_commands_are_relative_to_the_repository() -> None:
    compare = load_compare()
    _, preset = compare.parse_args([])
    task = compare.Task(method="drag", env="sb3_drag/PixelMaze1-v0", seed=0)
    command = compare.train_command(preset, task, REPO / "benchmarks" / "results" / "x", 1)
    assert command[0] == sys.executable  # what runs
    shown = compare.shown(command)  # what the report and timings.json record
    assert shown.startswith("python train.py --algo td3 --method drag") and str(REPO) not in shown
    assert "-f benchmarks/results/x/runs/drag" in shown
    assert compare.shown([sys.executable, "/elsewhere/train.py"]) == "python /elsewhere/train.py"

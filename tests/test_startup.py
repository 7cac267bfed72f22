"""Start-up of train.py: the first env step of a default maze run comes within 30 s of the call."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from sb3_drag import LatentGoalWrapper
from sb3_drag.zoo.cli import main

#: the most seconds from ``train.py``'s call (modules imported) to the first env step on a maze
MAZE_STARTUP_SECONDS = 30.0


@pytest.mark.slow
def test_a_default_maze_run_reaches_its_first_env_step_within_30_s(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The default DRAG run with its evaluation envs, goals, shift and frontier states (one step, then its evaluation)."""
    first_step: list[float] = []
    step_wait = LatentGoalWrapper.step_wait

    def timed(self: LatentGoalWrapper):  # type: ignore[no-untyped-def]
        if not first_step:
            first_step.append(time.perf_counter())
        return step_wait(self)

    monkeypatch.setattr(LatentGoalWrapper, "step_wait", timed)
    start = time.perf_counter()
    assert main(["--algo", "td3", "--method", "drag", "-n", "1", "--seed", "0", "-f", str(tmp_path), "--verbose", "0"]) == 0
    assert first_step, "the run took no env step"
    assert first_step[0] - start <= MAZE_STARTUP_SECONDS, f"first env step after {first_step[0] - start:.1f} s"

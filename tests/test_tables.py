"""The markdown tables of rliable statistics: their numbers are the metrics' on the runs' final coverage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sb3_drag import metrics, tables
from sb3_drag.results import Run

MAZES = ("sb3_drag/PixelMaze1-v0", "sb3_drag/PixelMaze3-v0")


def _run(method: str, env: str, seed: int, coverage: float, n_goals: int = 20) -> Run:
    successes = (np.arange(n_goals) < round(coverage * n_goals)).astype(np.float64)[None]
    args = {"method": method, "env": env, "seed": seed}
    return Run(Path(f"{method}_{seed}"), args, np.array([1000]), successes, np.zeros((n_goals, 2)))


@pytest.fixture
def runs() -> list[Run]:
    """DRAG ends above RIG on PixelMaze1 and below it on PixelMaze3; Skew-Fit only on PixelMaze1."""
    final = {("drag", MAZES[0]): (0.6, 0.7, 0.8), ("rig", MAZES[0]): (0.3, 0.4, 0.5), ("drag", MAZES[1]): (0.2, 0.25, 0.3), ("rig", MAZES[1]): (0.4, 0.45, 0.5)}
    return [_run(m, env, seed, c) for (m, env), values in final.items() for seed, c in enumerate(values)]


def test_improvement_table_gives_overall_and_per_env_probabilities(runs: list[Run]) -> None:
    lines = tables.improvement_lines(runs, "drag")
    assert lines[0] == "## Probability of improvement of DRAG (95% stratified-bootstrap CI)"
    assert "| X > Y | all envs | PixelMaze1-v0 | PixelMaze3-v0 |" in lines
    (row,) = [line for line in lines if line.startswith("| DRAG > RIG |")]
    cells = [cell.strip() for cell in row.strip("|").split("|")][1:]
    overall = metrics.probability_of_improvement(np.array([[0.6, 0.2], [0.7, 0.25], [0.8, 0.3]]), np.array([[0.3, 0.4], [0.4, 0.45], [0.5, 0.5]]))
    assert cells[0] == f"{overall.point:.2f} [{overall.low:.2f}, {overall.high:.2f}]"
    assert overall.point == pytest.approx(0.5)  # always better on one maze, always worse on the other
    assert cells[1].startswith("1.00") and cells[2].startswith("0.00")


def test_improvement_table_needs_the_reference_and_a_common_env(runs: list[Run]) -> None:
    assert tables.improvement_lines(runs, "skewfit") == []  # no Skew-Fit run
    assert tables.improvement_lines([r for r in runs if r.method == "drag"], "drag") == []  # nothing to compare with
    apart = [r for r in runs if (r.method, r.env_id) in {("drag", MAZES[0]), ("rig", MAZES[1])}]
    assert tables.improvement_lines(apart, "drag") == []  # no env that both ran


def test_aggregate_table_rows_are_the_rliable_intervals(runs: list[Run]) -> None:
    lines = tables.aggregate_lines(runs)
    (row,) = [line for line in lines if line.startswith("| DRAG |")]
    mean = metrics.aggregate_scores({"drag": np.array([[0.6, 0.2], [0.7, 0.25], [0.8, 0.3]])})["drag"]["mean"]
    assert tables.percent(mean) in row and f"{100 * mean.point:.1f}" == "47.5"
    assert tables.aggregate_lines(runs[:3])[0].startswith("## rliable aggregates")
    assert tables.aggregate_lines([runs[0], _run("rig", MAZES[1], 0, 0.5)])[0].startswith("rliable aggregates skipped: no env")

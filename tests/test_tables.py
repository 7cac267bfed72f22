"""The markdown tables of rliable statistics: their numbers are the metrics' on the runs' final coverage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sb3_drag import metrics
from sb3_drag.zoo import tables
from sb3_drag.zoo.results import Run

MAZES = ("sb3_drag/PixelMaze1-v0", "sb3_drag/PixelMaze3-v0")


def _run(method: str, env: str, seed: int, coverage: float, n_goals: int = 20) -> Run:
    successes = (np.arange(n_goals) < round(coverage * n_goals)).astype(np.float64)[None]
    args = {"method": method, "env": env, "seed": seed}
    return Run(Path(f"{method}_{seed}"), args, np.array([1000]), successes, np.zeros((n_goals, 2)))


@pytest.fixture
def runs() -> list[Run]:
    """DRAG ends above RIG on PixelMaze1 and below it on PixelMaze3; Skew-Fit only on PixelMaze1."""
    final = {
        ("drag", MAZES[0]): (0.6, 0.7, 0.8),
        ("rig", MAZES[0]): (0.3, 0.4, 0.5),
        ("drag", MAZES[1]): (0.2, 0.25, 0.3),
        ("rig", MAZES[1]): (0.4, 0.45, 0.5),
    }
    return [_run(m, env, seed, c) for (m, env), values in final.items() for seed, c in enumerate(values)]


def test_improvement_table_gives_overall_and_per_env_probabilities(runs: list[Run]) -> None:
    lines = tables.improvement_lines(runs, "drag")
    assert (
        lines[0] == "## Probability of improvement of DRAG on the final evaluation, all 12 runs (95% stratified-bootstrap CI)"
    )
    assert "| X > Y | all envs | PixelMaze1-v0 | PixelMaze3-v0 |" in lines
    (row,) = [line for line in lines if line.startswith("| DRAG > RIG |")]
    cells = [cell.strip() for cell in row.strip("|").split("|")][1:]
    overall = metrics.probability_of_improvement(
        np.array([[0.6, 0.2], [0.7, 0.25], [0.8, 0.3]]), np.array([[0.3, 0.4], [0.4, 0.45], [0.5, 0.5]])
    )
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
    assert lines[0].startswith("## rliable aggregates of final success coverage on all 12 runs, 3 per env and method")
    assert tables.aggregate_lines(runs[:3])[0].startswith("## rliable aggregates")
    assert tables.aggregate_lines([runs[0], _run("rig", MAZES[1], 0, 0.5)])[0].startswith("rliable aggregates skipped: no env")


def _curve(method: str, env: str, seed: int, coverages: list[float], n_goals: int = 20) -> Run:
    successes = np.array([(np.arange(n_goals) < round(c * n_goals)) for c in coverages], dtype=np.float64)
    steps = 10_000 * np.arange(1, len(coverages) + 1)
    return Run(
        Path(f"{method}_{env[-5:]}_{seed}"),
        {"method": method, "env": env, "seed": seed},
        steps,
        successes,
        np.zeros((n_goals, 2)),
    )


def test_endpoints_of_a_curve() -> None:
    from sb3_drag.zoo import endpoints

    run = _curve("drag", MAZES[0], 0, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 1.0])
    assert endpoints.last_mean(run) == pytest.approx(np.mean([0.2, 0.3, 0.4, 0.5, 1.0]))
    assert endpoints.last_mean(run, k=20) == pytest.approx(np.mean([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 1.0]))
    # trapezoids over 6 intervals of 10k: (0.05 + 0.15 + 0.25 + 0.35 + 0.45 + 0.75) / 6
    assert endpoints.curve_mean(run) == pytest.approx(2.0 / 6)
    assert endpoints.final(run) == 1.0
    with pytest.raises(ValueError, match="unknown endpoint 'best'"):
        endpoints.endpoint("best")


def test_endpoint_table_keeps_every_seed_of_every_env() -> None:
    # 4 seeds on one maze, 2 on the other: nothing is cut to a rectangle
    last = {
        ("drag", MAZES[0]): (0.6, 0.7, 0.8, 0.9),
        ("rig", MAZES[0]): (0.3, 0.4, 0.5, 0.55),
        ("drag", MAZES[1]): (0.5, 0.6),
        ("rig", MAZES[1]): (0.4, 0.45),
    }
    runs = [_curve(m, env, seed, [0.0] * 5 + [c] * 5) for (m, env), values in last.items() for seed, c in enumerate(values)]
    lines = tables.endpoint_lines(runs, "last5", "Primary endpoint", pairs=[("drag", "rig"), ("drag", "skewfit")])
    assert lines[0] == "## Primary endpoint: mean of the last 5 evaluations (`last5`)"
    assert any(line.startswith("| PixelMaze1-v0 | ") and line.count("(4)") == 2 for line in lines)
    (row,) = [line for line in lines if line.startswith("| DRAG > RIG |")]
    overall, maze1, maze3 = [cell.strip() for cell in row.strip("|").split("|")][1:]
    expected = metrics.task_probability_of_improvement(
        [np.array(last["drag", MAZES[0]]), np.array(last["drag", MAZES[1]])],
        [np.array(last["rig", MAZES[0]]), np.array(last["rig", MAZES[1]])],
    )
    assert overall.startswith(f"{expected.point:.2f} [{expected.low:.2f}, {expected.high:.2f}] / p = ")
    # every DRAG run above every RIG run on both mazes: the exact p is 1 / (C(8, 4) · C(4, 2))
    assert overall.endswith(f"p = {1 / (70 * 6):.3f}")
    assert maze1.startswith("1.00") and maze1.endswith(f"p = {1 / 70:.3f}")
    assert not any(line.startswith("| DRAG > Skew-Fit") for line in lines)  # no Skew-Fit run: no row


def _logged_run(tmp_path: Path, method: str, seed: int, rare_share: list[float]) -> Run:
    """A run whose progress.csv logged ``goals/rare_share`` at the phases 5k, 10k, 15k, ..."""
    run = _run(method, MAZES[0], seed, 0.5)
    run.path = tmp_path / f"{method}_{seed}"
    run.path.mkdir()
    steps = 5_000 * np.arange(1, len(rare_share) + 1)
    pd.DataFrame({"time/total_timesteps": steps, "goals/rare_share": rare_share}).to_csv(
        run.path / "progress.csv", index=False
    )
    return run


def test_frontier_table_averages_each_run_from_its_first_counted_phase(tmp_path: Path) -> None:
    runs = [
        _logged_run(tmp_path, "drag", 0, [0.9, 0.2, 0.4]),  # the 5k phase is left out: (0.2 + 0.4) / 2
        _logged_run(tmp_path, "drag", 1, [0.9, 0.4, 0.6]),
        _logged_run(tmp_path, "rig", 0, [0.0, 0.1, float("nan")]),
        _run("rig", MAZES[0], 1, 0.5),  # a run from before goals/* was logged: not counted
        _run("skewfit", MAZES[0], 0, 0.5),  # a method with no such run: no row
    ]
    lines = tables.frontier_lines(runs)
    assert lines[0].startswith("## The mechanism inside RL") and lines[-1] == ""
    assert "| PixelMaze1-v0 | DRAG | 2 | 0.400 ± 0.100 |" in lines  # run means 0.3 and 0.5
    assert "| PixelMaze1-v0 | RIG | 1 | 0.100 ± 0.000 |" in lines  # the nan phase is not counted
    assert not any("Skew-Fit" in line for line in lines)
    assert tables.frontier_lines(runs, from_step=20_000) == []
    assert tables.frontier_lines([_run("rig", MAZES[0], 0, 0.5)]) == []  # no progress.csv


def test_what_the_runs_rule_out_is_the_mean_gap_and_its_slope_in_points() -> None:
    from sb3_drag.zoo import endpoints

    # DRAG's curves climb 10 points per 100k steps faster than RIG's on one maze, 20 on the other
    runs = [
        _curve(m, env, seed, [0.1 + rate * k / 10 + 0.01 * seed for k in range(10)], n_goals=100)
        for env, rates in zip(MAZES, [(0.2, 0.1), (0.3, 0.1)])
        for m, rate in zip(("drag", "rig"), rates)
        for seed in range(3)
    ]
    assert endpoints.coverage_slope(runs[0], from_step=50_000) == pytest.approx(0.2 / 100_000)
    assert np.isnan(endpoints.coverage_slope(runs[0], from_step=100_000))  # one evaluation from there
    (line,) = tables.rules_out_lines(runs, "last5", "drag", "rig")
    gap = metrics.task_mean_difference(
        [np.array([endpoints.last_mean(r) for r in runs if (r.method, r.env_id) == ("drag", e)]) for e in MAZES],
        [np.array([endpoints.last_mean(r) for r in runs if (r.method, r.env_id) == ("rig", e)]) for e in MAZES],
    )
    assert gap.point == pytest.approx(np.mean([0.1, 0.2]) * np.mean(np.arange(5, 10)) / 10)
    assert f"all 2 envs {100 * gap.point:+.2f} [{100 * gap.low:+.2f}, {100 * gap.high:+.2f}]" in line
    assert line.endswith(
        "its slope over training from 50,000 steps (all envs, runs resampled whole): +15.00 [+15.00, +15.00] points per 100k steps"
    )
    assert tables.rules_out_lines(runs, "last5", "drag", "skewfit") == []

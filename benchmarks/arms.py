"""Arms of a screening check side by side: the same methods and seeds run under different settings.

Each arm is a ``compare.py`` folder (``<folder>/<arm>/runs/...``). Per method and seed the report
gives, for every arm, the mechanism inside RL (``goals/*`` of :class:`sb3_drag.zoo.frontier.GoalFrontierCallback`,
averaged over the phases from ``--from-step`` on, :func:`sb3_drag.zoo.tables.frontier_means`) and the
mean coverage of the last ``--last`` evaluations, then each arm's paired difference from the first.

    python benchmarks/arms.py benchmarks/results/refit-rl --arms current candidate afterthought --last 2
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sb3_drag.zoo import endpoints, plots, results, tables

#: the per-run numbers of the report, with their column labels
COLUMNS: dict[str, str] = {"goals/rare_share": "rare share", "goals/unvisited_share": "unvisited share",
                           "goals/rare_success": "rare success", "coverage": "coverage (%)"}  # fmt: skip


def run_numbers(run: results.Run, from_step: int, last: int) -> dict[str, float]:
    """The report's numbers of one run (:data:`COLUMNS`)."""
    numbers = {key: tables.frontier_means(run, key, from_step) for key in COLUMNS if key.startswith("goals/")}
    return {**numbers, "coverage": 100 * endpoints.last_mean(run, last)}


def collect(
    folder: Path, arms: Sequence[str], from_step: int, last: int
) -> dict[tuple[str, str, int], dict[str, dict[str, float]]]:
    """``(env, method, seed) -> arm -> numbers`` for every run under ``folder/<arm>/runs``."""
    table: dict[tuple[str, str, int], dict[str, dict[str, float]]] = {}
    for arm in arms:
        runs_dir = folder / arm / "runs"
        if not runs_dir.is_dir():
            raise SystemExit(f"arms.py: no runs in {runs_dir}; run compare.py --out {folder / arm} first, or drop the arm")
        for run in results.find_runs([runs_dir]):
            table.setdefault((run.env_id, run.method, run.seed), {})[arm] = run_numbers(run, from_step, last)
    return table


def report_lines(table: dict[tuple[str, str, int], dict[str, dict[str, float]]], arms: Sequence[str]) -> list[str]:
    """One markdown table per number: a row per env, method and seed, a column per arm and per paired difference."""
    order = {m: i for i, m in enumerate(plots.ordered_methods(method for _, method, _ in table))}
    keys = sorted(table, key=lambda k: (k[0], order[k[1]], k[2]))
    lines: list[str] = []
    for column, label in COLUMNS.items():
        diffs = [f"{arm} − {arms[0]}" for arm in arms[1:]]
        lines += [
            f"## {label}",
            "",
            "| env | method | seed | " + " | ".join([*arms, *diffs]) + " |",
            "|---|---|---|" + "---|" * (len(arms) + len(diffs)),
        ]
        for env, method, seed in keys:
            values = [table[(env, method, seed)].get(arm, {}).get(column, float("nan")) for arm in arms]
            digits = 1 if column == "coverage" else 3
            cells = [f"{v:.{digits}f}" if np.isfinite(v) else "-" for v in values]
            cells += [f"{v - values[0]:+.{digits}f}" if np.isfinite(v - values[0]) else "-" for v in values[1:]]
            lines.append(f"| {env.split('/')[-1]} | {plots.method_label(method)} | {seed} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="the folder holding one compare.py folder per arm")
    parser.add_argument("--arms", nargs="+", required=True, help="arm folder names; the first is the reference")
    parser.add_argument(
        "--from-step", type=int, default=tables.FRONTIER_FROM_STEP, help="first phase step the goals/* means count"
    )
    parser.add_argument("--last", type=int, default=5, help="evaluations averaged for the coverage column")
    args = parser.parse_args(argv)
    lines = report_lines(collect(args.folder, args.arms, args.from_step, args.last), args.arms)
    print("\n".join(lines))


if __name__ == "__main__":
    main()

"""What a run reaches at one step count, per env and method: the README's per-env table.

Reads every run folder under the given folders (``evaluations.npz``, ``progress.csv``) that evaluated
at ``--step`` and prints one markdown row per env and method: the runs' seeds, their success coverage
at that step (mean, and the range), and the training wall minutes to it (SB3's ``time/time_elapsed``,
from the start of ``learn()``). A run of the defaults for that many steps ends with that evaluation.

    python benchmarks/per_env.py benchmarks/results/campaign-200k benchmarks/results/exploration/default --step 100000
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from collections.abc import Sequence

import numpy as np

from sb3_drag.results import Run, find_runs


def table(runs: Sequence[Run], step: int) -> str:
    """The markdown table of the runs that evaluated at ``step`` (env, method, seeds, coverage %, minutes).

    :param runs: the runs
    :param step: the env step of the evaluation read
    """
    groups: dict[tuple[str, str], list[tuple[int, float, float]]] = defaultdict(list)
    for run in runs:
        at = np.flatnonzero(run.timesteps == step)
        if len(at):
            wall = float(run.eval_wall_times[at[0]]) / 60
            groups[(run.env_id, run.method)].append((run.seed, 100 * float(run.coverage[at[0]]), wall))
    lines = [f"| env | method | seeds | coverage at {step:,} steps (%) | training minutes to it |", "|---|---|---|---|---|"]
    for (env_id, method), rows in sorted(groups.items()):
        ordered = sorted(rows)
        seeds = [seed for seed, _, _ in ordered]
        coverage = np.array([value for _, value, _ in ordered])
        minutes = np.array([value for _, _, value in ordered])
        spread = f" ({coverage.min():.1f}-{coverage.max():.1f})" if len(rows) > 1 else ""
        low, high = f"{np.nanmin(minutes):.0f}", f"{np.nanmax(minutes):.0f}"
        lines.append(
            f"| `{env_id}` | {method} | {', '.join(map(str, seeds))} | {coverage.mean():.1f}{spread} "
            f"| {low if low == high else f'{low}-{high}'} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", help="folders holding run folders")
    parser.add_argument("--step", type=int, required=True, help="the env step of the evaluation to read")
    args = parser.parse_args(argv)
    runs = find_runs(args.folders)
    if not runs:
        raise SystemExit(f"no run folder (one with evaluations.npz) under {args.folders}")
    print(table(runs, args.step))


if __name__ == "__main__":
    main()

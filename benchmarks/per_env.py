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

from sb3_drag.zoo.results import Run, find_runs


def _numbers(run: Run, index: int) -> tuple[float, float, float]:
    """Coverage (%), training minutes and the evaluations' share of the time (:meth:`Run.evaluation_share`) at evaluation ``index``."""
    return 100 * float(run.coverage[index]), float(run.eval_wall_times[index]) / 60, run.evaluation_share(index)


def _spread(values: np.ndarray, digits: int) -> str:
    low, high = f"{np.nanmin(values):.{digits}f}", f"{np.nanmax(values):.{digits}f}"
    return low if low == high else f"{low}-{high}"


def table(runs: Sequence[Run], step: int) -> str:
    """The markdown table of the runs that evaluated at ``step``: env, method, seeds, coverage, minutes, evaluation share.

    :param runs: the runs
    :param step: the env step of the evaluation read
    """
    groups: dict[tuple[str, str], list[tuple[int, tuple[float, float, float]]]] = defaultdict(list)
    for run in runs:
        at = np.flatnonzero(run.timesteps == step)
        if len(at):
            groups[(run.env_id, run.method)].append((run.seed, _numbers(run, int(at[0]))))
    lines = [
        f"| env | method | seeds | coverage at {step:,} steps (%) | training minutes to it | evaluations' share of it |",
        "|---|---|---|---|---|---|",
    ]
    for (env_id, method), rows in sorted(groups.items()):
        ordered = sorted(rows)
        seeds = ", ".join(str(seed) for seed, _ in ordered)
        coverage, minutes, share = (np.array(column) for column in zip(*(numbers for _, numbers in ordered)))
        mean = f"{coverage.mean():.1f}" + (f" ({_spread(coverage, 1)})" if len(ordered) > 1 else "")
        shares = "-" if np.isnan(share).all() else f"{_spread(100 * share, 0)} %"
        lines.append(f"| `{env_id}` | {method} | {seeds} | {mean} | {_spread(minutes, 0)} | {shares} |")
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

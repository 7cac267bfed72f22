"""What the agent did, run by run: the ``diagnostics/*`` of ``progress.csv`` before and after learning starts.

Reads rl-zoo run folders (``progress.csv``, ``evaluations.npz``, ``config.yml``) and writes a
markdown table and a figure of the diagnostics over time (``sb3_drag.diagnostics``): saturated
action components, unchanged frames, the latent reward of real and relabelled transitions, the
latent spread, the embedding shift per phase and the success coverage. A pinned agent shows
as saturated actions and unchanged frames far above their warm-up values::

    python benchmarks/diagnostics_report.py --runs NAME=FOLDER [NAME=FOLDER ...] --out DIR
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

#: (progress.csv column, label) of the figure's panels
PANELS = (
    ("diagnostics/saturated_actions", "saturated action components"),
    ("diagnostics/unchanged_frames", "steps with an unchanged frame"),
    ("diagnostics/pinned_steps", "unchanged frame despite |a| >= 0.5"),
    ("diagnostics/relabelled_reward", "relabelled latent reward"),
    ("diagnostics/latent_std", "latent std of the buffer"),
    ("representation/embedding_shift", "embedding shift per phase"),
    ("eval/success_coverage", "success coverage"),
)
STEP = "time/total_timesteps"


def read_run(folder: Path) -> tuple[pd.DataFrame, int]:
    """The run's progress rows (step-sorted) and its ``learning_starts``."""
    rows = pd.read_csv(folder / "progress.csv")
    rows[STEP] = rows[STEP].ffill().bfill()
    config = next(folder.rglob("config.yml"), None)
    learning_starts = 0
    if config is not None:
        saved = yaml.safe_load(config.read_text())
        learning_starts = int(saved.get("learning_starts", 0)) if isinstance(saved, dict) else 0
    return rows.sort_values(STEP, kind="stable"), learning_starts


def mean_between(rows: pd.DataFrame, column: str, low: float, high: float) -> float:
    if column not in rows:
        return float("nan")
    window = rows[(rows[STEP] > low) & (rows[STEP] <= high)][column].dropna()
    return float(window.mean()) if len(window) else float("nan")


def coverage(folder: Path) -> list[tuple[int, float]]:
    path = folder / "evaluations.npz"
    if not path.exists():
        return []
    data = np.load(path)
    return [(int(t), float(np.mean(s))) for t, s in zip(data["timesteps"], data["successes"])]


def table(runs: dict[str, Path]) -> str:
    lines = [
        "| run | steps | saturated: warm-up / after | unchanged frames: warm-up / after | relabelled reward | real reward | latent std | success coverage (step: value) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, folder in runs.items():
        rows, start = read_run(folder)
        end = float(rows[STEP].max())
        cells = [
            f"{mean_between(rows, c, 0, start):.3f} / {mean_between(rows, c, start, end):.3f}"
            for c in ("diagnostics/saturated_actions", "diagnostics/unchanged_frames")
        ]
        after = [
            f"{mean_between(rows, c, start, end):.3f}"
            for c in ("diagnostics/relabelled_reward", "diagnostics/real_reward", "diagnostics/latent_std")
        ]
        evals = ", ".join(f"{t // 1000}k: {100 * c:.1f} %" for t, c in coverage(folder))
        lines.append(f"| {name} | {int(end)} | {' | '.join(cells)} | {' | '.join(after)} | {evals or '-'} |")
    return "\n".join(lines)


def figure(runs: dict[str, Path], path: Path) -> None:
    fig, axes = plt.subplots(2, 4, figsize=(16, 7), sharex=True)
    for ax, (column, label) in zip(axes.flat, PANELS):
        for name, folder in runs.items():
            rows, _ = read_run(folder)
            if column in rows:
                series = rows[[STEP, column]].dropna()
                ax.plot(series[STEP] / 1000, series[column], label=name, lw=1)
        ax.set_title(label, fontsize=9)
    axes.flat[-1].axis("off")
    axes.flat[0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("env steps (k)")
    fig.tight_layout()
    fig.savefig(path.with_suffix(".png"), dpi=120)
    fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", nargs="+", required=True, metavar="NAME=FOLDER", help="run folders with progress.csv")
    parser.add_argument("--out", type=Path, required=True, help="folder for diagnostics.md and diagnostics.png/pdf")
    args = parser.parse_args()
    runs = {}
    for spec in args.runs:
        name, _, folder = spec.partition("=")
        if not folder or not (Path(folder) / "progress.csv").is_file():
            parser.error(f"--runs: {spec!r} is not NAME=FOLDER with a progress.csv in FOLDER")
        runs[name] = Path(folder)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "diagnostics.md").write_text(table(runs) + "\n")
    figure(runs, args.out / "diagnostics")
    print(table(runs))


if __name__ == "__main__":
    main()

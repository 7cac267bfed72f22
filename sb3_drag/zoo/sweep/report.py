"""A sweep's report: ``python -m sb3_drag.sweep report OUT`` writes ``OUT/report.md``, ``results.json``, ``plots/``.

The numbers are read from the run folders (``evaluations.npz`` through :mod:`sb3_drag.zoo.results`)
of the trials listed in ``OUT/sweep.json``; a variant is one row per env, its seeds averaged.
The rliable aggregates and the probability of improvement (of DRAG, else of the first variant in
the paper's method order, over each other variant) are :mod:`sb3_drag.zoo.tables`'s.
Figures: when every variant is a plain method (the main comparison) they are exactly
``python -m sb3_drag.plots``'s; otherwise (a hyperparameter sweep) coverage curves and rliable
aggregates compare the variants, and each variant gets its own set of figures in
``plots/<variant>/``.
"""

from __future__ import annotations

import dataclasses
import json
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_drag.zoo import plots, tables
from sb3_drag.zoo.results import EVALUATIONS_FILE, Run, write_text_atomic
from sb3_drag.zoo.sweep.spec import Trial
from sb3_drag.zoo.sweep.trial import read_record, trial_state

#: evaluations averaged for the "last evaluations" column (one evaluation is noisy)
LAST_EVALS = 3
SWEEP_FILE = "sweep.json"


def read_sweep(out: Path) -> dict[str, Any]:
    """``OUT/sweep.json``, written when the sweep starts (name, command, variants, trials).

    :raises FileNotFoundError: when ``out`` holds no sweep
    """
    path = Path(out) / SWEEP_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: {out} is not a sweep output folder (python -m sb3_drag.sweep SWEEP.yml writes it)"
        )
    return json.loads(path.read_text())


def _label(trial: Trial, algos: set[str]) -> str:
    return trial.variant if len(algos) == 1 else f"{trial.variant} ({trial.algo})"


def collect(out: Path) -> tuple[list[dict[str, Any]], list[Run]]:
    """One row per trial, and the finished runs relabelled by variant (``method`` = the variant's label).

    :param out: the sweep output folder
    """
    root = out.absolute()  # the folder may have moved since the sweep ran: rebase the trials' paths on it
    trials = [
        Trial.from_dict({**t, "out": str(root), "log_folder": str(root / "runs" / t["variant"])})
        for t in read_sweep(out)["trials"]
    ]
    algos = {t.algo for t in trials}
    rows, runs = [], []
    for trial in trials:
        state = trial_state(trial)
        attempts = read_record(trial)["attempts"]
        row: dict[str, Any] = {
            "trial": trial.name, "variant": _label(trial, algos), "folder": trial.variant, "method": trial.method, "algo": trial.algo,
            "env": trial.env, "seed": trial.seed, "status": state.status, "step": state.step,
            "n_timesteps": trial.n_timesteps, "attempts": len(attempts),
            "wall_s": float(sum(a["wall_s"] for a in attempts)),
            "run_dir": None if state.run_dir is None else str(state.run_dir.relative_to(root)),
            "final_coverage": float("nan"), "last_evals_coverage": float("nan"), "best_coverage": float("nan"),
        }  # fmt: skip
        if state.run_dir is not None and (state.run_dir / EVALUATIONS_FILE).is_file():
            run = Run.from_folder(state.run_dir)
            if len(run.timesteps):
                coverage = run.coverage
                row.update(
                    final_coverage=float(coverage[-1]),
                    last_evals_coverage=float(coverage[-LAST_EVALS:].mean()),
                    best_coverage=float(coverage.max()),
                )
                if state.status == "finished":
                    runs.append(dataclasses.replace(run, args={**run.args, "method": row["variant"]}))
        rows.append(row)
    return rows, runs


def _mean_std(values: Sequence[float], scale: float = 100.0) -> str:
    finite = np.asarray([v for v in values if np.isfinite(v)], dtype=np.float64) * scale
    return f"{finite.mean():.1f} ± {finite.std():.1f}" if len(finite) else "–"


def _summary(rows: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| env | variant | finished | final coverage (%) | last 3 evals (%) | best (%) | wall per run (min) |",
        "|---|---|---|---|---|---|---|",
    ]
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    for env in sorted({r["env"] for r in rows}):
        for variant in variants:
            group = [r for r in rows if r["env"] == env and r["variant"] == variant]
            done = [r for r in group if r["status"] == "finished"]
            if not group:
                continue
            col = lambda key, scale=100.0: _mean_std([r[key] for r in done], scale)  # noqa: E731
            lines.append(
                f"| {env.split('/')[-1]} | {variant} | {len(done)}/{len(group)} | {col('final_coverage')} "
                f"| {col('last_evals_coverage')} | {col('best_coverage')} | {col('wall_s', 1 / 60)} |"
            )
    return lines


def _reference(runs: list[Run]) -> str:
    """The variant the others are compared with: DRAG when it is one, else the first in the paper's order."""
    variants = plots.ordered_methods(run.method for run in runs)
    return "drag" if "drag" in variants else (variants[0] if variants else "")


def make_plots(out: Path, rows: list[dict[str, Any]], runs: list[Run]) -> list[Path]:
    """The sweep's figures in ``OUT/plots`` (see the module docstring); ``[]`` when no run has evaluations."""
    if not runs:
        return []
    plot_dir = out / "plots"
    variant_dirs = {r["variant"]: out / "runs" / r["folder"] for r in rows}
    if all(r["variant"] == r["method"] for r in rows):
        return plots.make_all_plots(sorted(set(variant_dirs.values())), plot_dir)
    written = plots.save_figure(plots.plot_coverage_curves(runs), plot_dir, "coverage")
    try:
        written += plots.save_figure(plots.plot_aggregates(runs), plot_dir, "aggregates")
    except (ValueError, ImportError) as e:
        print(f"skipping aggregates: {e}")
    for variant in sorted({run.method for run in runs}):
        written += plots.make_all_plots([variant_dirs[variant]], plot_dir / variant.replace(" ", "_"))
    return written


def write_report(out: str | Path) -> Path:
    """Write ``OUT/report.md``, ``OUT/results.json`` and ``OUT/plots/`` for a sweep; returns the report's path.

    :param out: the sweep output folder
    """
    out = Path(out)
    sweep = read_sweep(out)
    rows, runs = collect(out)
    write_text_atomic(out / "results.json", json.dumps(rows, indent=1) + "\n")
    figures = [p for p in make_plots(out, rows, runs) if p.suffix == ".png"]
    finished = sum(r["status"] == "finished" for r in rows)
    lines = [
        f"# Sweep `{sweep['name']}`: success coverage",
        "",
        f"{finished} of {len(rows)} trials finished. Produced by:",
        "",
        "```",
        sweep["command"],
        "```",
        "",
        f"- sweep file: `{sweep['sweep_file']}`; machine of the report: {platform.platform()}",
        "- success coverage = share of the fixed evaluation goals reached (true distance < δ, deterministic policy); "
        f"'last {LAST_EVALS}' = mean of the last {LAST_EVALS} evaluations; mean ± std over the finished seeds",
        "- wall = train.py time summed over a trial's attempts (start-up, evaluations and checkpoints included)",
        "",
        "## Summary",
        "",
        *_summary(rows),
        "",
        *tables.aggregate_lines(runs, "variant"),
        "",
        *tables.improvement_lines(runs, _reference(runs)),
        "",
        "## Variants",
        "",
        "| variant | method | -params |",
        "|---|---|---|",
        *(
            f"| {v['name']} | {v['method']} | {' '.join(f'{k}:{x}' for k, x in v['hyperparams'].items()) or '–'} |"
            for v in sweep["variants"]
        ),
        "",
        "## Trials",
        "",
        "| trial | status | step | final cov. (%) | last 3 (%) | best (%) | attempts | wall (min) | run folder |",
        "|---|---|---|---|---|---|---|---|---|",
        *(
            f"| {r['trial']} | {r['status']} | {r['step'] if r['step'] is not None else '–'}/{r['n_timesteps']} "
            f"| {100 * r['final_coverage']:.1f} | {100 * r['last_evals_coverage']:.1f} | {100 * r['best_coverage']:.1f} "
            f"| {r['attempts']} | {r['wall_s'] / 60:.1f} | {r['run_dir'] or '–'} |"
            for r in rows
        ),
        "",
        "## Figures",
        "",
        *(f"![{p.stem}]({p.relative_to(out).as_posix()})" for p in figures),
        "",
    ]
    path = out / "report.md"
    write_text_atomic(path, "\n".join(lines))
    return path

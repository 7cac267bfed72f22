"""RIG vs Skew-Fit vs DRAG: success coverage, trustworthiness and speed, measured side by side.

Runs ``train.py`` for every method x env x seed (``--jobs`` at a time, one torch thread each
when the cores allow), then writes one folder::

    OUT/runs/<method>/<algo>/<EnvName>_<id>/   the rl-zoo run folders
    OUT/logs/<method>_<EnvName>_<seed>.txt     each run's stdout and stderr
    OUT/command.txt, OUT/preset.json           the command that runs the whole folder, and its settings
    OUT/tasks.json                             the planned runs: every run a command asked for
    OUT/timings.json                           wall time and exit status per run
    OUT/results.json                           every number of the report
    OUT/report.md                              the report, with the exact command
    OUT/plots/                                 every figure of ``python -m sb3_drag.plots`` (PNG and PDF)

It keeps its own runner (a thread pool of ``train.py`` processes) rather than the sweep runner
(``python -m sb3_drag.sweep``, e.g. ``sweeps/cpu.yml``): that one needs Ray Tune, an optional
dependency, while this script runs with the base install; both read and write the run folders
through :mod:`sb3_drag.zoo.results`.

Three presets (``--preset``): ``cpu``, the default, is sized for this 2-core CPU machine
(PixelMaze1, 3 methods x 2 seeds, at most about 90 minutes); ``table7`` asks the paper's Table 7
question on 2 cores (PixelMaze1 and PixelMaze3, 3 seeds, 200k steps, about 4.5 h a maze);
``paper`` is the paper's scale for GPUs (TQC, 82 px images, 4 mazes, 6 seeds, 4M steps).

The same command completes a comparison split over several sittings (``--envs`` one maze at a
time) or cut short: runs that finished (exit 0 in ``OUT/timings.json`` and a last evaluation at
``--steps``) are not run again, a run stopped by SIGINT/SIGTERM (which writes a checkpoint) is
resumed, and any other unfinished try is moved to ``OUT/failed/`` and started again. Ctrl-C, or
SIGTERM to the process group (``kill -- -PGID``), stops a comparison so that it resumes: the running
``train.py`` write their checkpoints, their wall time is kept, and no other run starts. A subset
(``--seeds 0``) run into a folder adds to it: the folder's settings become the union, and a
setting that changes the numbers (``--steps``, ``--algo``, ...) must match the folder's.
Examples::

    python benchmarks/compare.py                       # the CPU default, ~90 min on 2 cores
    python benchmarks/compare.py --steps 600 --eval-freq 300 --eval-episodes 20 --out /tmp/smoke
    python benchmarks/compare.py --preset table7 --out benchmarks/results/cpu-200k
    python benchmarks/compare.py --preset paper --jobs 4 --out results/paper
    python benchmarks/compare.py --report-only --out benchmarks/results/maze1   # rebuild report and plots
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from sb3_drag import metrics
from sb3_drag.zoo import endpoints, plots, results, tables
from sb3_drag.representation.methods import BUILTIN_METHODS, methods

REPO = Path(__file__).resolve().parents[1]
MAZES = tuple(f"sb3_drag/PixelMaze{i}-v0" for i in range(1, 5))
#: the pre-registered endpoints (``sb3_drag.zoo.endpoints``; ``benchmarks/results/campaign-200k/PLAN.md`` says why):
#: the report leads with the primary one, then gives the secondary ones in this order
PRIMARY_ENDPOINT = "last5"
SECONDARY_ENDPOINTS = ("auc", "final")


@dataclass(frozen=True)
class Preset:
    """One scale of the comparison.

    :param algo: ``--algo`` of train.py
    :param methods: representation methods compared
    :param seeds: seeds per method and env
    :param envs: gym ids
    :param steps: env steps per run (``-n``)
    :param eval_freq: env steps between coverage evaluations
    :param eval_episodes: evaluation goals K
    :param train_args: further train.py arguments
    """

    algo: str
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    envs: tuple[str, ...]
    steps: int
    eval_freq: int
    eval_episodes: int
    train_args: tuple[str, ...] = field(default_factory=tuple)


PRESETS: dict[str, Preset] = {
    # this machine: 2 cores, 3 methods x 2 seeds = 3 waves of 2 parallel runs, each <= ~30 min
    "cpu": Preset("td3", BUILTIN_METHODS, (0, 1), ("sb3_drag/PixelMaze1-v0",), steps=60_000, eval_freq=5_000, eval_episodes=1000),
    # the paper's Table 7 question on 2 cores: 2 mazes x 3 methods x 3 seeds x 200k steps; ~58 min a run
    # two at a time on a 2-core Xeon, so ~4.5 h a maze (benchmarks/results/cpu-200k)
    "table7": Preset(
        "td3", BUILTIN_METHODS, (0, 1, 2), ("sb3_drag/PixelMaze1-v0", "sb3_drag/PixelMaze3-v0"),
        steps=200_000, eval_freq=10_000, eval_episodes=1000,
    ),
    # the paper (Fig. 3): TQC, 82x82 images (tqc.yml), 6 seeds, 4M steps on the four mazes
    "paper": Preset("tqc", BUILTIN_METHODS, tuple(range(6)), MAZES, steps=4_000_000, eval_freq=100_000, eval_episodes=1000),
}  # fmt: skip
#: the paper's success coverage (%) after 1, 3 and 11 V100-hours (Table 7: 82 px, the runs of Fig. 3)
PAPER_TABLE7: dict[int, dict[str, int]] = {
    1: {"drag": 34, "skewfit": 31, "rig": 26},
    3: {"drag": 45, "skewfit": 42, "rig": 28},
    11: {"drag": 81, "skewfit": 66, "rig": 42},
}
#: training wall times (min) at which the report reads each run's coverage
WALL_TIME_MINUTES = (30, 60)


@dataclass(frozen=True)
class Task:
    """One train.py run of the comparison."""

    method: str
    env: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method}_{self.env.split('/')[-1]}_{self.seed}"


def train_command(preset: Preset, task: Task, out: Path, num_threads: int) -> list[str]:
    """The train.py command line of one run (rl-zoo flags)."""
    return [
        sys.executable, str(REPO / "train.py"), "--algo", preset.algo, "--method", task.method, "--env", task.env,
        "-n", str(preset.steps), "--seed", str(task.seed), "-f", str(out / "runs" / task.method),
        "--eval-freq", str(preset.eval_freq), "--eval-episodes", str(preset.eval_episodes),
        "--num-threads", str(num_threads), *preset.train_args,
    ]  # fmt: skip


def shown(command: Sequence[str]) -> str:
    """A command as typed in the repository: ``python train.py ...`` with paths relative to it."""

    def relative(arg: str) -> str:
        path = Path(arg)
        return str(path.relative_to(REPO)) if path.is_absolute() and path.is_relative_to(REPO) else arg

    return shlex.join(["python", *(relative(arg) for arg in command[1:])])


def task_folders(out: Path, task: Task) -> list[Path]:
    """The run folders under ``out/runs`` that train.py made for ``task`` (by their ``args.yml``), oldest first."""
    folders = []
    for args_file in sorted((out / "runs" / task.method).glob("*/*/*/args.yml")):
        args = results.read_yaml(args_file)
        if (args.get("method"), args.get("env"), args.get("seed")) == (task.method, task.env, task.seed):
            folders.append(args_file.parent.parent)
    return sorted(folders, key=lambda folder: results.RunPaths.of_existing(folder).run_id)


def is_finished(out: Path, task: Task, steps: int, timings: dict[str, dict[str, Any]]) -> bool:
    """Exit 0 in ``timings.json`` and a last evaluation at ``steps`` (a run stopped by a signal exits 0 too)."""
    if timings.get(task.name, {}).get("returncode") != 0:
        return False
    for folder in task_folders(out, task):
        if (folder / results.EVALUATIONS_FILE).is_file():
            timesteps = results.Run.from_folder(folder).timesteps
            if len(timesteps) and timesteps[-1] >= steps:
                return True
    return False


def resumable(out: Path, task: Task) -> Path | None:
    """The newest run folder of ``task`` with a checkpoint (an interrupted try), else ``None``."""
    folders = [
        f
        for f in task_folders(out, task)
        if results.latest_checkpoint_step(results.RunPaths.of_existing(f).checkpoints_dir) is not None
    ]
    return folders[-1] if folders else None


def set_aside(out: Path, task: Task) -> None:
    """Move the run folders an earlier, unfinished try of ``task`` left to ``out/failed/``, so the report reads one run per task."""
    for folder in task_folders(out, task):
        target = out / "failed" / folder.relative_to(out / "runs")
        target.parent.mkdir(parents=True, exist_ok=True)
        folder.rename(target.with_name(f"{target.name}_{time.strftime('%Y%m%d-%H%M%S')}"))


def run_tasks(preset: Preset, tasks: Sequence[Task], out: Path, jobs: int) -> dict[str, dict[str, Any]]:
    """Run every task not finished before, ``jobs`` at a time; returns ``task name -> {wall_s, returncode, command}``.

    Timings are written to ``out/timings.json`` as runs finish, so a crash keeps the finished ones.
    A finished task is skipped; an interrupted one with a checkpoint (SIGINT/SIGTERM write one)
    is resumed with ``train.py --resume`` and its wall time added up; any other earlier try is
    moved to ``out/failed/`` and the task started again.
    """
    (out / "logs").mkdir(parents=True, exist_ok=True)
    timings_file = out / "timings.json"
    timings: dict[str, dict[str, Any]] = json.loads(timings_file.read_text()) if timings_file.exists() else {}
    num_threads = max(1, (os.cpu_count() or 1) // jobs)
    child_env = {**os.environ, "OMP_NUM_THREADS": str(num_threads), "MKL_NUM_THREADS": str(num_threads)}

    def run(task: Task) -> None:
        resume_dir = resume_dirs[task.name]
        if resume_dir is None:
            command, before_s = train_command(preset, task, out, num_threads), 0.0
        else:
            command = [
                sys.executable,
                str(REPO / "train.py"),
                "--resume",
                str(resume_dir),
                "-n",
                str(preset.steps),
                "--num-threads",
                str(num_threads),
            ]
            before_s = float(timings.get(task.name, {}).get("wall_s", 0.0))
        start = time.perf_counter()
        with open(out / "logs" / f"{task.name}.txt", "a" if resume_dir else "w") as log:
            log.write(shown(command) + "\n")
            log.flush()
            returncode = subprocess.run(command, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, env=child_env).returncode
        wall_s = before_s + time.perf_counter() - start
        first_command = timings.get(task.name, {}).get("command") if resume_dir else None
        timings[task.name] = {
            "wall_s": wall_s,
            "returncode": returncode,
            "command": first_command or shown(command),
            **asdict(task),
        }
        results.write_text_atomic(timings_file, json.dumps(timings, indent=1))
        print(f"{task.name}: exit {returncode} after {wall_s / 60:.1f} min", flush=True)

    finished = [task for task in tasks if is_finished(out, task, preset.steps, timings)]
    if finished:
        print(f"{len(finished)} runs finished before, not run again: {', '.join(t.name for t in finished)}", flush=True)
    pending = [task for task in tasks if task not in finished]
    # Every try is settled before the first starts: a thread reading the run folders' args.yml
    # while another moves a folder aside (or train.py makes one) would find a file gone.
    resume_dirs = {task.name: resumable(out, task) for task in pending}
    for task in pending:
        if resume_dirs[task.name] is None:
            set_aside(out, task)
    with ThreadPoolExecutor(max_workers=jobs) as pool, stop_on_sigterm():
        try:
            list(pool.map(run, pending))
        except KeyboardInterrupt:  # the running train.py got the signal too and write their checkpoints
            pool.shutdown(cancel_futures=True)  # start no other run; wait for those, so their wall time is kept
            left = [task for task in pending if not is_finished(out, task, preset.steps, timings)]
            raise SystemExit(
                f"stopped by a signal: {len(left)} runs not finished; the same command runs or resumes them"
            ) from None
    return timings


@contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """Read SIGTERM as Ctrl-C (``KeyboardInterrupt``) while the runs go on; ``kill -- -PGID`` reaches train.py too."""

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    before = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


def last_logged(run: results.Run, key: str) -> float:
    """The last value of ``key`` in the run's ``progress.csv`` (nan if never logged)."""
    values = run.logged(key)[1]
    return float(values[-1]) if len(values) else float("nan")


def finished_runs(out: Path, steps: int) -> list[results.Run]:
    """The runs under ``out/runs`` whose last evaluation is at ``steps`` or later: an unfinished run is not counted."""
    return [run for run in results.find_runs([out / "runs"]) if len(run.timesteps) and run.timesteps[-1] >= steps]


def collect(out: Path, timings: dict[str, dict[str, Any]], steps: int) -> list[dict[str, Any]]:
    """One row of numbers per run folder under ``out/runs``, finished or not (``final_step``).

    Everything is read from the small files (``evaluations.npz``, ``progress.csv``, ``timings.json``),
    so a report regenerates from a committed result folder without the runs' weights.
    """
    rows = []
    for run in results.find_runs([out / "runs"]):
        task = Task(run.method, run.env_id, run.seed)
        timing = timings.get(task.name, {})
        wall_s = float(timing.get("wall_s", float("nan")))
        coverage = run.coverage
        rows.append(
            {
                **asdict(task),
                "run_dir": str(run.path.relative_to(out)),
                "final_step": int(run.timesteps[-1]) if len(run.timesteps) else 0,
                "final_coverage": run.final_coverage,
                **{f"{name}_coverage": endpoints.endpoint(name)(run) for name in (PRIMARY_ENDPOINT, *SECONDARY_ENDPOINTS)},
                "best_coverage": float(coverage.max()) if len(coverage) else float("nan"),
                # the last evaluation's, by CoverageEvalCallback: the final encoder on the evaluation goals
                "trustworthiness_states": last_logged(run, "eval/trustworthiness_states"),
                "trustworthiness_pixels": last_logged(run, "eval/trustworthiness_pixels"),
                "training_s": float(run.eval_wall_times[-1]) if len(run.timesteps) else float("nan"),
                **{f"coverage_{m}min": run.coverage_at_time(60.0 * m) for m in WALL_TIME_MINUTES},
                "wall_s": wall_s,
                "steps_per_s": steps / wall_s,
                "returncode": timing.get("returncode"),
            }
        )
    return rows


def _mean_std(values: Sequence[float], scale: float = 1.0, digits: int = 1) -> str:
    scaled = np.asarray(values, dtype=np.float64) * scale
    if len(scaled) == 0 or np.all(np.isnan(scaled)):
        return "–"
    return f"{np.nanmean(scaled):.{digits}f} ± {np.nanstd(scaled):.{digits}f}"


def _mean_ci(values: Sequence[float]) -> str:
    """Mean with its 95% bootstrap CI over seeds, in %."""
    finite = np.asarray([v for v in values if np.isfinite(v)], dtype=np.float64)
    if len(finite) == 0:
        return "–"
    return tables.percent(metrics.aggregate_scores({"x": finite[:, None]})["x"]["mean"])


def _groups(rows: list[dict[str, Any]]) -> list[tuple[str, str, list[dict[str, Any]]]]:
    """(env, method, rows) per env and method, in the paper's method order."""
    groups = []
    for env in sorted({r["env"] for r in rows}):
        for method in plots.ordered_methods(r["method"] for r in rows if r["env"] == env):
            groups.append((env, method, [r for r in rows if r["env"] == env and r["method"] == method]))
    return groups


def summary_lines(rows: list[dict[str, Any]]) -> list[str]:
    """Final coverage per env and method, mean and 95% CI over seeds, with the other per-run numbers."""
    lines = [
        "## Final success coverage per maze (%, mean [95% bootstrap CI] over seeds; other columns mean ± std)",
        "",
        "| env | method | seeds | final coverage | last 5 evals | curve mean (AUC) | trust. states (%) | trust. pixels (%) | training (min) | steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env, method, group in _groups(rows):
        col = lambda key, scale=1.0, digits=1: _mean_std([r[key] for r in group], scale, digits)  # noqa: E731
        lines.append(
            f"| {env.split('/')[-1]} | {plots.method_label(method)} | {len(group)} | {_mean_ci([r['final_coverage'] for r in group])} "
            f"| {_mean_ci([r['last5_coverage'] for r in group])} | {_mean_ci([r['auc_coverage'] for r in group])} | {col('trustworthiness_states', 100)} "
            f"| {col('trustworthiness_pixels', 100)} | {col('training_s', 1 / 60)} | {col('steps_per_s', 1.0, 0)} |"
        )
    return lines


def wall_time_lines(rows: list[dict[str, Any]]) -> list[str]:
    """Coverage after 30 and 60 min of training on this machine, next to the paper's Table 7 (V100-hours)."""
    methods = plots.ordered_methods(r["method"] for r in rows)
    minutes = ", ".join(f"{m} min" for m in WALL_TIME_MINUTES)
    lines = [
        f"## Success coverage per wall-clock time ({minutes} of training here; the paper's Table 7 in V100-hours)",
        "",
        "Each run's coverage at time t is its last evaluation done within t of training (`time/time_elapsed`, "
        "start-up excluded); a run that ended sooner keeps its final coverage. Mean [95% bootstrap CI] over all "
        "runs of the method (seeds × mazes), in %; the paper's rows are its Table 7 (82 px, TQC, one V100).",
        "",
        "| time | " + " | ".join(plots.method_label(m) for m in methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    ended = False
    for m in WALL_TIME_MINUTES:
        cells = []
        for method in methods:
            group = [r for r in rows if r["method"] == method]
            sooner = sum(r["training_s"] < 60.0 * m for r in group)
            ended |= sooner > 0
            cells.append(_mean_ci([r[f"coverage_{m}min"] for r in group]) + (f" †{sooner}/{len(group)}" if sooner else ""))
        lines.append(f"| {m} min, this machine | " + " | ".join(cells) + " |")
    for hours, row in PAPER_TABLE7.items():
        lines.append(f"| {hours} V100-h, paper | " + " | ".join(str(row.get(m, "–")) for m in methods) + " |")
    ends = [r["training_s"] / 60 for r in rows if np.isfinite(r["training_s"])]
    lines.append("")
    if ended:
        lines.append("† k/n: k of the n runs ended sooner and count with their final coverage.")
    if ends:
        lines.append(f"Runs ended after {min(ends):.0f}-{max(ends):.0f} min of training.")
    for env, method, group in _groups(rows):
        line = ", ".join(f"{m} min {_mean_ci([r[f'coverage_{m}min'] for r in group])}" for m in WALL_TIME_MINUTES)
        lines.append(f"- {env.split('/')[-1]}, {plots.method_label(method)}: {line}")
    return lines


def planned_tasks(out: Path, preset: Preset) -> list[Task]:
    """The runs the folder's plan holds: ``OUT/tasks.json``, the union of the runs its commands asked for
    (a plan need not be a product: 6 seeds on some mazes, 3 on others), else every run of the preset."""
    plan_file = out / "tasks.json"
    if plan_file.is_file():
        return [Task(**task) for task in json.loads(plan_file.read_text())]
    return [Task(m, e, s) for e in preset.envs for m in preset.methods for s in preset.seeds]


def add_to_plan(out: Path, tasks: Sequence[Task]) -> None:
    """Write ``OUT/tasks.json``: the folder's planned runs with ``tasks`` added, by env, method and seed."""
    plan_file = out / "tasks.json"
    earlier = [Task(**task) for task in json.loads(plan_file.read_text())] if plan_file.is_file() else []
    order = {m: i for i, m in enumerate(methods())}
    joined = sorted({*earlier, *tasks}, key=lambda t: (t.env, order.get(t.method, len(order)), t.method, t.seed))
    results.write_text_atomic(plan_file, json.dumps([asdict(t) for t in joined], indent=1))


def missing_line(rows: list[dict[str, Any]], preset: Preset, out: Path) -> str:
    """How many of the planned runs (:func:`planned_tasks`) the report holds, and which are still to run."""
    present = {Task(r["method"], r["env"], r["seed"]).name for r in rows if r["final_step"] >= preset.steps}
    planned = [task.name for task in planned_tasks(out, preset)]
    missing = [name for name in planned if name not in present]
    source = "`tasks.json`" if (out / "tasks.json").is_file() else "the preset"
    line = f"- the plan ({source}): {len(planned)} runs; {len(planned) - len(missing)} reached {preset.steps:,} steps"
    return line + (f"; still to run (the same commands run them): {', '.join(missing)}" if missing else ", all of them")


def report_markdown(
    rows: list[dict[str, Any]],
    command: str,
    preset: Preset,
    timings: dict[str, dict[str, Any]],
    plot_files: list[Path],
    out: Path,
) -> str:
    """The markdown report: summary per env and method, wall-clock table, rliable statistics, runs, figures, commands.

    The statistics count the runs that reached ``preset.steps``; the table of runs lists every run.
    """
    runs = finished_runs(out, preset.steps)
    counted = [r for r in rows if r["final_step"] >= preset.steps]
    lines = [
        "# RIG vs Skew-Fit vs DRAG: success coverage comparison",
        "",
        "Produced by `benchmarks/compare.py` (numbers below come from this command only):",
        "",
        "```",
        command,
        "```",
        "",
        f"- machine: {platform.platform()}, {os.cpu_count()} CPU cores, "
        f"{'CUDA ' + torch.cuda.get_device_name(0) if torch.cuda.is_available() else 'no GPU'}; "
        f"python {platform.python_version()}, torch {torch.__version__} (the machine that wrote this report)",
        f"- `{preset.algo}`, {preset.steps:,} env steps per run, coverage on {preset.eval_episodes} fixed valid goal states "
        f"every {preset.eval_freq:,} steps; seeds {list(preset.seeds)}",
        missing_line(rows, preset, out),
        *tables.rules_out_lines(runs, PRIMARY_ENDPOINT, "drag", "rig"),
        "- success coverage = share of the goals reached (true distance < δ at any step, deterministic policy); "
        "'last 5' = mean of the last 5 evaluations, 'AUC' = time-averaged coverage over the curve (single evaluations are noisy)",
        "- trustworthiness (k = 5) of the encoder at the last evaluation on the evaluation goals, input space = true states or flattened pixels",
        "- training time = `time/time_elapsed` at the last evaluation; wall time = the whole train.py process "
        "(start-up and evaluations included); steps/s = env steps / wall time",
        "",
        *tables.endpoint_lines(runs, PRIMARY_ENDPOINT, "Primary endpoint (pre-registered)"),
        "",
        *(line for name in SECONDARY_ENDPOINTS for line in [*tables.endpoint_lines(runs, name, "Secondary endpoint"), ""]),
        *tables.frontier_lines(runs),
        *summary_lines(counted),
        "",
        *wall_time_lines(counted),
        "",
        *tables.aggregate_lines(runs),
        "",
        *tables.improvement_lines(runs, "drag"),
        "",
        "## Runs",
        "",
        "| method | env | seed | last eval step | final cov. (%) | last 5 (%) | AUC (%) | best (%) | trust. states | trust. pixels | wall (min) | steps/s | exit |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(
        rows, key=lambda r: (r["env"], methods().index(r["method"]) if r["method"] in methods() else 99, r["seed"])
    ):
        lines.append(
            f"| {r['method']} | {r['env'].split('/')[-1]} | {r['seed']} | {r['final_step']:,} | {100 * r['final_coverage']:.1f} "
            f"| {100 * r['last5_coverage']:.1f} | {100 * r['auc_coverage']:.1f} | {100 * r['best_coverage']:.1f} | {r['trustworthiness_states']:.3f} "
            f"| {r['trustworthiness_pixels']:.3f} | {r['wall_s'] / 60:.1f} | {r['steps_per_s']:.0f} | {r['returncode']} |"
        )
    unfinished = sorted(Task(r["method"], r["env"], r["seed"]).name for r in rows if r["final_step"] < preset.steps)
    if unfinished:
        lines += ["", f"Not counted above, as they stopped before {preset.steps:,} steps: {', '.join(unfinished)}"]
    failed = [name for name, t in timings.items() if t.get("returncode") != 0]
    if failed:
        lines += ["", f"**Failed runs** (see `logs/`): {', '.join(sorted(failed))}"]
    pngs = sorted(
        {*(p for p in plot_files if p.suffix == ".png"), *(out / "plots").glob("*.png")}
    )  # maps of runs whose weights are gone too
    lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.relative_to(out).as_posix()})" for p in pngs]
    lines += ["", "## train.py commands", "", "```"] + [timings[name]["command"] for name in sorted(timings)] + ["```", ""]
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None) -> tuple[argparse.Namespace, Preset]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--preset", choices=sorted(PRESETS), default="cpu",
        help="cpu: PixelMaze1, 3 methods x 2 seeds x 60k steps (~90 min on 2 cores); table7: PixelMaze1 and 3, "
        "3 seeds x 200k steps (~4.5 h a maze on 2 cores); paper: TQC, 82 px, 4 mazes, 6 seeds, 4M steps (GPUs)",
    )  # fmt: skip
    parser.add_argument("--methods", nargs="+", choices=methods(), help="methods (default: the paper's three)")
    parser.add_argument("--seeds", nargs="+", type=int, help="seeds (default: preset's)")
    parser.add_argument("--envs", nargs="+", help="gym ids (default: preset's)")
    parser.add_argument("--algo", choices=("td3", "sac", "tqc"), help="RL algorithm (default: preset's)")
    parser.add_argument("--steps", type=int, help="env steps per run (default: preset's)")
    parser.add_argument("--eval-freq", type=int, help="env steps between evaluations (default: preset's)")
    parser.add_argument("--eval-episodes", type=int, help="number of evaluation goals (default: preset's)")
    parser.add_argument(
        "--jobs", type=int, default=os.cpu_count() or 1, help="runs in parallel (default: the number of cores)"
    )
    parser.add_argument("--out", type=Path, default=Path("compare_results"), help="output folder")
    parser.add_argument("--report-only", action="store_true", help="rebuild report and plots from the runs already in --out")
    parser.add_argument("train_args", nargs="*", help="extra train.py arguments after '--', e.g. -- -params batch_size:128")
    args = parser.parse_args(argv)
    base = PRESETS[args.preset]
    chosen = {
        "algo": args.algo, "methods": tuple(args.methods) if args.methods else None,
        "seeds": tuple(args.seeds) if args.seeds else None, "envs": tuple(args.envs) if args.envs else None,
        "steps": args.steps, "eval_freq": args.eval_freq, "eval_episodes": args.eval_episodes,
    }  # fmt: skip
    preset = Preset(**{**asdict(base), **{k: v for k, v in chosen.items() if v is not None}})
    preset = Preset(**{**asdict(preset), "train_args": (*base.train_args, *args.train_args)})
    for name in ("steps", "eval_freq", "eval_episodes", "jobs"):
        value = args.jobs if name == "jobs" else getattr(preset, name)
        if value < 1:
            raise SystemExit(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    unknown = [env for env in preset.envs if env not in gym.registry]
    if unknown:
        raise SystemExit(
            f"--envs: unknown gym ids {unknown}; sb3_drag registers {sorted(e for e in gym.registry if e.startswith('sb3_drag/'))}"
        )
    return args, preset


def load_preset(out: Path) -> Preset:
    """The settings of the comparison in ``out`` (its ``preset.json``)."""
    saved = json.loads((out / "preset.json").read_text())
    fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in saved.items()}
    return Preset(**fields)


#: the Preset fields a command may narrow; the others change the numbers and must agree within a folder
SUBSETS = ("methods", "seeds", "envs")


def merged_preset(folder: Preset, added: Preset, out: Path) -> Preset:
    """The folder's comparison after this command: its methods, envs and seeds joined with the new ones.

    A command may run a subset (``--envs`` one maze, ``--seeds 0``) into a folder; the folder still
    holds, and its report still plans, the whole comparison. Settings that change the numbers must agree.
    """
    for name in (f.name for f in fields(Preset) if f.name not in SUBSETS):
        if getattr(folder, name) != getattr(added, name):
            raise SystemExit(
                f"--out {out} holds a comparison with {name}={getattr(folder, name)!r}, not {getattr(added, name)!r}; "
                "give another --out, or the same settings"
            )
    return Preset(
        **{**asdict(folder), "methods": tuple(m for m in methods() if m in folder.methods + added.methods),
           "envs": tuple(sorted({*folder.envs, *added.envs})), "seeds": tuple(sorted({*folder.seeds, *added.seeds}))}
    )  # fmt: skip


def preset_command(name: str, preset: Preset, out: Path) -> str:
    """The compare.py command that runs every run of ``preset`` into ``out``: ``--preset name`` and the settings that differ."""
    base = PRESETS[name]
    flags = ["--preset", name, "--out", str(out)]
    for field_name in (f.name for f in fields(Preset) if f.name != "train_args"):
        value = getattr(preset, field_name)
        if value != getattr(base, field_name):
            flags += [f"--{field_name.replace('_', '-')}", *map(str, value if isinstance(value, tuple) else (value,))]
    extra = preset.train_args[len(base.train_args) :]
    return shlex.join(["python", "benchmarks/compare.py", *flags, *(["--", *extra] if extra else [])])


def main(argv: Sequence[str] | None = None) -> None:
    torch.set_num_threads(1)
    args, preset = parse_args(argv)
    out: Path = args.out
    if not args.report_only:
        tasks = [Task(m, e, s) for e in preset.envs for m in preset.methods for s in preset.seeds]
        preset = merged_preset(load_preset(out), preset, out) if (out / "preset.json").is_file() else preset
        print(f"{len(tasks)} runs, {args.jobs} at a time, into {out}", flush=True)
        command = preset_command(args.preset, preset, out)
        out.mkdir(parents=True, exist_ok=True)
        results.write_text_atomic(out / "command.txt", command + "\n")
        results.write_text_atomic(out / "preset.json", json.dumps(asdict(preset), indent=1))
        add_to_plan(out, tasks)
        run_tasks(preset, tasks, out, args.jobs)
    else:  # the numbers belong to the command and preset that produced the runs
        if not (out / "preset.json").is_file():
            raise SystemExit(f"--report-only: {out} holds no preset.json; give the --out folder of an earlier comparison")
        command = (out / "command.txt").read_text().strip()
        preset = load_preset(out)
    if not (out / "runs").is_dir():
        raise SystemExit(
            f"{out} holds no run folder yet (runs/): no train.py run got far enough; their output is in {out / 'logs'}"
        )
    timings = json.loads((out / "timings.json").read_text()) if (out / "timings.json").exists() else {}
    rows = collect(out, timings, preset.steps)
    results.write_text_atomic(out / "results.json", json.dumps(rows, indent=1))
    plot_files = plots.plot_runs(finished_runs(out, preset.steps), out / "plots")
    results.write_text_atomic(out / "report.md", report_markdown(rows, command, preset, timings, plot_files, out))
    print(f"wrote {out / 'report.md'}")


if __name__ == "__main__":
    main()

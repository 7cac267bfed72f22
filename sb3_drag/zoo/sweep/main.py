"""``python -m sb3_drag.sweep SWEEP.yml [--address ...] [--resources-per-trial ...]`` and ``... report OUT``."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from sb3_drag.checks import USAGE_EXIT_CODE
from sb3_drag.zoo.results import write_text_atomic
from sb3_drag.zoo.sweep.report import SWEEP_FILE, write_report
from sb3_drag.zoo.sweep.spec import SweepSpec, Trial, load_sweep, parse_resources
from sb3_drag.zoo.sweep.trial import TrialState, blocked_message, train_command, trial_state


def build_parser() -> argparse.ArgumentParser:
    """The sweep command line (``report OUT`` is handled before it)."""
    p = argparse.ArgumentParser(
        prog="python -m sb3_drag.sweep",
        description="Run a sweep file's trials (envs x variants x algos x seeds, one train.py run each) on Ray Tune. "
        "Re-running the same command skips finished trials and resumes the others from their last checkpoint. "
        "'python -m sb3_drag.sweep report OUT' rebuilds the report and plots of a sweep.",
    )  # fmt: skip
    p.add_argument("sweep_file", help="sweep .yml file (see sweeps/ and docs/sweeps.md)")
    p.add_argument("--address", default=None, help="existing Ray cluster: auto (on a cluster node) or ray://HOST:10001; "
                   "default: start a local Ray instance sized to this machine")  # fmt: skip
    p.add_argument("--resources-per-trial", default=None, metavar="cpu=1,gpu=0.25",
                   help="Ray resources of one trial (default: the sweep file's resources_per_trial, else cpu=1)")  # fmt: skip
    p.add_argument("--out", default=None, help="output folder (default: the sweep file's out, else sweep_results/<name>)")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray instance (default: all)")
    p.add_argument("--temp-dir", default=None, help="temporary folder of the local Ray instance (default: Ray's)")
    p.add_argument("--dry-run", action="store_true", help="print every trial's state and command; run nothing")
    return p


def _plan_line(trial: Trial, state: TrialState) -> str:
    where = {"new": "new run", "restart": "new run (its folder has no checkpoint)", "finished": "finished: skipped"}
    return f"  {trial.name}: " + (f"resume from step {state.step}" if state.status == "resume" else where[state.status])


def _write_sweep_file(spec: SweepSpec, trials: list[Trial], sweep_file: str, command: str) -> None:
    data = {
        "name": spec.name,
        "command": command,
        "sweep_file": str(Path(sweep_file).absolute()),
        "variants": [{"name": v.name, "method": v.method, "hyperparams": v.hyperparams} for v in spec.variants],
        "trials": [t.to_dict() for t in trials],
    }
    spec.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(spec.out / SWEEP_FILE, json.dumps(data, indent=1) + "\n")


def run_sweep(args: argparse.Namespace, command: str) -> int:
    """Plan the sweep (every check first), run the unfinished trials on Ray Tune, write the report."""
    from sb3_drag.zoo.sweep import ray_tune

    if args.address is not None and (args.num_cpus is not None or args.temp_dir is not None):
        raise ValueError(
            "--num-cpus and --temp-dir size a local Ray instance; drop them with --address (the cluster has its own)"
        )
    if args.num_cpus is not None and args.num_cpus < 1:
        raise ValueError(f"--num-cpus must be >= 1, got {args.num_cpus}")
    spec = load_sweep(args.sweep_file, out=args.out)
    resources = parse_resources(args.resources_per_trial) if args.resources_per_trial else spec.resources_per_trial
    trials = spec.trials()
    states = {t.name: trial_state(t) for t in trials}
    blocked = [blocked_message(t, states[t.name]) for t in trials if states[t.name].status == "blocked"]
    if blocked:
        raise ValueError("; ".join(blocked))
    todo = [t for t in trials if states[t.name].status != "finished"]
    print(
        f"sweep {spec.name}: {len(trials)} trials, {len(trials) - len(todo)} finished, {len(todo)} to run; output {spec.out}"
    )
    for trial in trials:
        print(_plan_line(trial, states[trial.name]))
    if args.dry_run:
        for trial in todo:
            flags = train_command(trial, states[trial.name], max(1, int(resources["cpu"])), "cpu")[3:]
            print(shlex.join(["python", "train.py", *flags]))
        return 0
    if todo:
        ray_tune.require_ray()
    _write_sweep_file(spec, trials, args.sweep_file, command)
    if todo:
        ray_tune.init_ray(args.address, args.num_cpus, args.temp_dir)
        try:
            ray_tune.run_trials(spec, todo, resources)
        finally:
            ray_tune.require_ray().shutdown()
    print(f"report: {write_report(spec.out)}")
    unfinished = [t.name for t in todo if trial_state(t).status != "finished"]  # failed after retries, or interrupted
    if unfinished:
        print(f"sweep {spec.name}: {len(unfinished)} trial(s) unfinished: {', '.join(unfinished)} "
              f"(logs in {spec.out / 'logs'}); run the same command again to resume them", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the sweep command line with ``argv`` (default ``sys.argv[1:]``); returns the exit status.

    Bad input: one line on stderr, exit status 2, nothing run. A trial still failing after its
    retries: exit status 1 (re-running the command resumes it).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    command = shlex.join(["python", "-m", "sb3_drag.zoo.sweep", *argv])
    if argv[:1] == ["report"]:
        report = argparse.ArgumentParser(
            prog="python -m sb3_drag.sweep report", description="Rebuild a sweep's report and plots."
        )
        report.add_argument("out", help="the sweep's output folder")
        try:
            print(write_report(report.parse_args(argv[1:]).out))
        except FileNotFoundError as e:
            print(f"sweep report: error: {e}", file=sys.stderr)
            return USAGE_EXIT_CODE
        return 0
    args = build_parser().parse_args(argv)
    try:
        return run_sweep(args, command)
    except (ValueError, ImportError) as e:
        print(f"sweep: error: {e}", file=sys.stderr)
        return USAGE_EXIT_CODE

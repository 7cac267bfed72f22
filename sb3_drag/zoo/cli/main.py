"""``train.py``: plan the run (every check, nothing written), create or reopen its folder, train, summarise."""

from __future__ import annotations

import dataclasses
import importlib
import shlex
import sys
import time
import typing
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sb3_drag.callbacks import CoverageEvalCallback, EvaluationInterrupted, RepresentationCallback
from sb3_drag.checks import USAGE_EXIT_CODE, UsageError, coerce, user_errors
from sb3_drag.zoo.cli.arguments import FLAG_KEYS, RunArgs, parse_args
from sb3_drag.zoo.cli.assembly import Training, build_callbacks, build_training, check_env_id, resolve_device
from sb3_drag.zoo.cli.checkpoint import (
    Checkpoint,
    ResumeCheckpointCallback,
    StopRequest,
    check_finite,
    final_files_complete,
    read_checkpoint,
    restore_training,
    write_checkpoint,
    write_final_files,
)
from sb3_drag.zoo.cli.logs import (
    CONSOLE_EVERY_STEPS,
    ProgressLineCallback,
    attach_monitor_file,
    build_logger,
    load_logger_state,
    monitor_at_checkpoint,
    progress_at_checkpoint,
)
from sb3_drag.zoo.cli.rng import restore_rng
from sb3_drag.zoo.cli.signals import TrainingStarted, stop_on_signals
from sb3_drag.zoo.config import (
    ExperimentConfig,
    build_experiment_config,
    default_conf_file,
    load_experiment_config,
    select_section,
)
from sb3_drag.diagnostics import AgentDiagnosticsCallback
from sb3_drag.finite import NonFiniteError
from sb3_drag.zoo.frontier import GoalFrontierCallback
from sb3_drag.zoo.results import (
    PROGRESS_FILE,
    RunFolderLock,
    EVALUATIONS_FILE,
    RunPaths,
    RunWriteError,
    append_command,
    check_writable,
    create_run_dir,
    env_name,
    next_run_dir,
    read_yaml,
    write_yaml,
)
from sb3_drag.threads import oversubscription_warning
from sb3_drag.zoo.yml import get_dotted

#: a set-up step that takes at least this long gets a line with its duration
SETUP_LINE_SECONDS = 3.0

#: flags that define a run; with ``--resume`` they may only repeat the saved value (the others may change)
RESUME_FIXED = ("algo", "method", "env", "seed", "conf_file", "hyperparams", "env_kwargs", "n_envs",
                "eval_freq", "eval_episodes", "n_eval_envs", "log_folder", "gym_packages")  # fmt: skip


@dataclass
class Plan:
    """A checked run, built in memory: nothing is on disk yet (or nothing new, when resuming).

    :param args: the command line with every default resolved (what ``args.yml`` holds)
    :param config: the experiment configuration
    :param training: the run's objects
    :param rep_callback: representation phases
    :param eval_callback: coverage evaluation, ``None`` when disabled
    :param paths: the run folder (planned for a new run)
    :param checkpoint: the checkpoint being resumed, ``None`` for a new run
    :param monitor_content: resuming: ``0.monitor.csv`` as it was at the checkpoint
    :param progress_lines: resuming: ``progress.csv``'s lines at the checkpoint, from its copy
        (``None``: an older checkpoint, the file is cut back to its rows)
    :param lock: the run folder's writer lock, held from planning a resume (or creating a new
        run's folder) to the end of the process's run
    :param evaluations_damaged: resuming: ``evaluations.npz`` is unreadable, and is rewritten from the checkpoint
    """

    args: RunArgs
    config: ExperimentConfig
    training: Training
    rep_callback: RepresentationCallback
    eval_callback: CoverageEvalCallback | None
    paths: RunPaths
    checkpoint: Checkpoint | None = None
    monitor_content: bytes | None = None
    progress_lines: list[str] | None = None
    lock: RunFolderLock | None = None
    evaluations_damaged: bool = False


@contextmanager
def _timed(what: str, verbose: int) -> Iterator[None]:
    """Print ``what: N s`` after a set-up step that took :data:`SETUP_LINE_SECONDS` or more (``verbose`` >= 1)."""
    start = time.perf_counter()
    yield
    seconds = time.perf_counter() - start
    if verbose and seconds >= SETUP_LINE_SECONDS:
        print(f"{what}: {seconds:.1f} s", flush=True)


def import_gym_packages(modules: list[str]) -> None:
    """Import the ``--gym-packages`` modules (they register their env ids), or a :class:`UsageError`."""
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as e:
            raise UsageError(f"--gym-packages: cannot import {module!r}: {e}") from e


def load_run_config(args: RunArgs) -> tuple[ExperimentConfig, Path]:
    """The checked configuration of a new run, and its yml file (``--gym-packages`` imported, ``--env`` checked).

    :param args: the parsed command line
    :raises UsageError: for any bad input in the flags or the yml
    """
    import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    conf_file = Path(args.conf_file) if args.conf_file is not None else default_conf_file(args.algo)
    return load_experiment_config(conf_file, args.env, args.algo, args.method, args.overrides()), conf_file


def plan_new_run(args: RunArgs) -> Plan:
    """Check everything of a new run and build it in memory.

    :param args: the parsed command line
    :raises UsageError: for any bad input
    """
    config, conf_file = load_run_config(args)
    check_writable(args.log_folder, "-f/--log-folder")
    if args.tensorboard_log:
        check_writable(args.tensorboard_log, "-tb/--tensorboard-log")
    seed = args.seed if args.seed >= 0 else int(np.random.SeedSequence().generate_state(1)[0] >> 1)
    device = resolve_device(args.device)
    with _timed("Set-up: model, replay buffer and envs", args.verbose):
        training = build_training(config, args.algo, args.env, seed, device, args.verbose, args.trained_agent)
    paths = RunPaths(next_run_dir(args.log_folder, args.algo, env_name(args.env)), env_name(args.env))
    with _timed("Set-up: evaluation goals rendered", args.verbose):
        rep_callback, eval_callback = build_callbacks(training, config, paths.run_dir, args.thread_counts()[1], args.verbose)
    resolved = args.resolved(config, seed=seed, conf_file=str(conf_file))
    return Plan(resolved, config, training, rep_callback, eval_callback, paths)


def _check_resume_flags(args: RunArgs, saved: dict[str, Any]) -> None:
    for name in RESUME_FIXED:
        if name not in args.given:
            continue
        given, before = getattr(args, name), saved.get(name)
        if name == "conf_file":
            same = Path(given).resolve() == Path(str(before)).resolve()
        elif name == "env_kwargs":
            same = all(before.get(k) == v for k, v in given.items()) if isinstance(before, dict) else False
        else:
            same = given == before
        if not same:
            flag = "--" + name.replace("_", "-")
            raise UsageError(
                f"--resume: incompatible {flag}: the run was started with {before!r}, got {given!r}; "
                "drop the flag to continue the run, or start a new run"
            )


def _saved_args(saved: dict[str, Any], paths: RunPaths) -> RunArgs:
    """``args.yml`` as :class:`RunArgs`, each value checked against its flag's type, and the flags
    that set a config key against ``config.yml``: an edit is refused before anything is rewritten.

    :raises UsageError: naming the value and the fix
    """
    hints = typing.get_type_hints(RunArgs)
    values = {}
    for f in dataclasses.fields(RunArgs):
        if f.name in saved and f.name != "given":
            with user_errors(f"--resume: {str(paths.args_file)!r} is damaged"):
                values[f.name] = coerce(f.name, saved[f.name], hints[f.name])
    saved_args = RunArgs(**values)
    section = select_section(read_yaml(paths.config_file), saved_args.env, paths.config_file)
    for flag, key in FLAG_KEYS.items():
        value, recorded = values.get(flag), get_dotted(section, key)
        if flag != "n_timesteps" and value is not None and value != recorded:
            raise UsageError(
                f"--resume: {str(paths.args_file)!r} says {flag} {value!r}, but the run's config.yml has {key} "
                f"{recorded!r}; restore the run's args.yml, or start a new run"
            )
    return saved_args


#: what makes a checkpoint a run's own (its meta.yml, checksummed by its manifest, against args.yml)
RUN_IDENTITY = ("algo", "method", "env", "seed")


def _foreign(checkpoint: Checkpoint, run: RunArgs) -> str | None:
    """Why a checkpoint was written by another run (one phrase), or ``None`` when it is this run's."""
    differ = [
        f"{k} {checkpoint.meta.get(k)!r}, this run's {getattr(run, k)!r}"
        for k in RUN_IDENTITY
        if checkpoint.meta.get(k) != getattr(run, k)
    ]
    return f"another run's checkpoint ({', '.join(differ)})" if differ else None


def plan_resume(args: RunArgs) -> Plan:
    """Lock the run folder, check a ``--resume`` and rebuild the run from its last checkpoint, in memory.

    :param args: the parsed command line (``args.resume`` set)
    :raises UsageError: no run or checkpoint there, another process writing it, or flags /
        ``config.yml`` that do not fit it (the lock is released again)
    """
    assert args.resume is not None, "plan_resume needs --resume"
    paths = RunPaths.of_existing(args.resume)
    lock = RunFolderLock(paths)
    try:
        lock.acquire()
    except UsageError as e:
        raise UsageError(f"--resume: {e}") from None
    try:
        return dataclasses.replace(_plan_resume(args, paths), lock=lock)
    except BaseException:
        lock.release()
        raise


def _plan_resume(args: RunArgs, paths: RunPaths) -> Plan:
    """Every check of a resume, in order, then the run's objects restored from its checkpoint."""
    saved, saved_args = _read_saved_args(args, paths)
    verbose = args.verbose if "verbose" in args.given else int(saved.get("verbose", args.verbose))
    with _timed("Set-up: checkpoint verified and read", verbose):
        checkpoint = read_checkpoint(paths.checkpoints_dir, lambda candidate: _foreign(candidate, saved_args))
    monitor_content, monitor_damage = monitor_at_checkpoint(paths.monitor_file, checkpoint.state["monitor"])
    progress = paths.run_dir / PROGRESS_FILE
    progress_lines, progress_damage = progress_at_checkpoint(
        progress, int(checkpoint.state["progress_rows"]), checkpoint.state.get("progress")
    )
    if checkpoint.skipped:
        print(f"train.py: warning: newer checkpoint(s) skipped, damaged or not this run's ({'; '.join(checkpoint.skipped)}); "
              f"resuming from {checkpoint.path.name}", file=sys.stderr, flush=True)  # fmt: skip
    config = _resumed_config(args, saved, saved_args, paths, checkpoint)
    resolved = _resumed_args(args, saved_args, config.n_timesteps, paths)
    training, rep_callback, eval_callback = _restore_run(resolved, config, paths, checkpoint)
    evaluations = paths.run_dir / EVALUATIONS_FILE
    evaluations_damage = None
    if eval_callback is not None and checkpoint.state["eval_callback"] is not None:
        evaluations_damage = _evaluations_damage(evaluations, eval_callback.timesteps)
    for path, damage in ((paths.monitor_file, monitor_damage), (progress, progress_damage), (evaluations, evaluations_damage)):
        if damage is not None:  # (once every check has passed: the file is rewritten when the run starts)
            print(f"train.py: warning: {str(path)!r} {damage}; rewritten from {checkpoint.path.name}'s copy",
                  file=sys.stderr, flush=True)  # fmt: skip
    return Plan(
        resolved, config, training, rep_callback, eval_callback, paths, checkpoint, monitor_content, progress_lines,
        evaluations_damaged=evaluations_damage is not None,
    )  # fmt: skip


def _read_saved_args(args: RunArgs, paths: RunPaths) -> tuple[dict[str, Any], RunArgs]:
    """``args.yml`` read and checked against the command line; its ``--gym-packages`` imported once confirmed."""
    saved = read_yaml(paths.args_file)
    missing = [name for name in ("algo", "method", "env", "seed") if not isinstance(saved, dict) or name not in saved]
    if missing:
        raise UsageError(
            f"--resume: {str(paths.args_file)!r} is damaged (no {', '.join(missing)}); restore it or start a new run"
        )
    _check_resume_flags(args, saved)
    saved_args = _saved_args(saved, paths)
    if saved_args.gym_packages and "gym_packages" not in args.given:  # a shared folder must not choose what is imported
        named = " ".join(saved_args.gym_packages)
        raise UsageError(
            f"--resume: {str(paths.args_file)!r} names --gym-packages {named}, and importing a module runs its code: "
            f"pass --gym-packages {named} to confirm"
        )
    import_gym_packages(saved_args.gym_packages)
    check_env_id(saved_args.env)
    return saved, saved_args


def _resumed_config(
    args: RunArgs, saved: dict[str, Any], saved_args: RunArgs, paths: RunPaths, checkpoint: Checkpoint
) -> ExperimentConfig:
    """The run's ``config.yml`` with the resumed ``n_timesteps``, refused where it differs from the checkpoint's."""
    section = dict(select_section(read_yaml(paths.config_file), saved_args.env, paths.config_file))
    n_timesteps = args.n_timesteps if args.n_timesteps is not None else int(section["n_timesteps"])
    step = int(checkpoint.state["num_timesteps"])
    # the last rollout may end past n_timesteps (train_freq); a run stopped there, before its final
    # files (a kill, or a signal in the final evaluation), only evaluates and writes them
    unfinished = n_timesteps <= step and not final_files_complete(
        paths, bool(args.save_replay_buffer or saved.get("save_replay_buffer"))
    )
    if n_timesteps <= step and not unfinished:
        raise UsageError(
            f"--resume: the checkpoint is at step {step}, nothing left to train up to {n_timesteps}; pass -n/--n-timesteps > {step}"
        )
    n_timesteps = max(n_timesteps, step)
    section["n_timesteps"] = n_timesteps
    try:
        config = build_experiment_config(section, saved_args.algo)
    except UsageError as e:
        raise UsageError(f"--resume: incompatible config {str(paths.config_file)!r}: {e}") from e
    # both sides resolved, so that a default added since the run started (filled in on one side) is no edit
    resolved_section = config.to_section()
    saved_section = build_experiment_config(
        {**checkpoint.state["config"], "n_timesteps": n_timesteps}, saved_args.algo
    ).to_section()
    changed = sorted(k for k in {*resolved_section, *saved_section} if resolved_section.get(k) != saved_section.get(k))
    if changed:
        raise UsageError(
            f"--resume: incompatible config: {paths.config_file} differs from the checkpoint's in {', '.join(changed)}; "
            "undo the edit to continue the run, or start a new run"
        )
    return config


def _resumed_args(args: RunArgs, saved_args: RunArgs, n_timesteps: int, paths: RunPaths) -> RunArgs:
    """The saved command line with the flags given now that a resume may change (``--n-timesteps``, ``-tb``, ...)."""
    run_flags = [
        f.name
        for f in dataclasses.fields(RunArgs)
        if f.name not in (*RESUME_FIXED, "n_timesteps", "resume", "trained_agent", "given")
    ]
    resolved = dataclasses.replace(
        saved_args,
        n_timesteps=n_timesteps,
        resume=str(paths.run_dir),
        **{k: getattr(args, k) for k in run_flags if k in args.given},
    )
    if resolved.tensorboard_log:
        check_writable(resolved.tensorboard_log, "-tb/--tensorboard-log")
    return resolved


def _restore_run(
    resolved: RunArgs, config: ExperimentConfig, paths: RunPaths, checkpoint: Checkpoint
) -> tuple[Training, RepresentationCallback, CoverageEvalCallback | None]:
    """The model, buffer, envs and callbacks, each restored to its state at the checkpoint."""
    device = resolve_device(resolved.device)
    with _timed(f"Set-up: model, replay buffer and envs restored from {checkpoint.path.name}", resolved.verbose):
        training = restore_training(checkpoint, config, resolved.algo, resolved.env, resolved.seed, device, resolved.verbose)
    with _timed("Set-up: evaluation goals rendered", resolved.verbose):
        rep_callback, eval_callback = build_callbacks(
            training, config, paths.run_dir, resolved.thread_counts()[1], resolved.verbose
        )
    rep_callback.load_state_dict(checkpoint.state["rep_callback"])  # the schedule position, the coverage history
    if eval_callback is not None and checkpoint.state["eval_callback"] is not None:
        eval_callback.load_state_dict(checkpoint.state["eval_callback"])
    return training, rep_callback, eval_callback


def _evaluations_damage(path: Path, timesteps: list[int]) -> str | None:
    """Why ``evaluations.npz`` cannot be the run's (one phrase), or ``None``: it must load and hold
    at least the checkpoint's evaluations (those after it are evaluated again)."""
    if not path.is_file():
        return "is missing" if timesteps else None
    try:
        with np.load(path, allow_pickle=False) as data:
            saved = [int(t) for t in data["timesteps"]]
    except Exception:  # truncated, garbled, not an npz, no timesteps
        return "is unreadable"
    return None if saved[: len(timesteps)] == [int(t) for t in timesteps] else "differs from the checkpoint's copy"


def _tensorboard_dir(args: RunArgs, paths: RunPaths) -> str | None:
    return (
        str(Path(args.tensorboard_log) / paths.env_name / f"{args.algo.upper()}_{paths.run_id}")
        if args.tensorboard_log
        else None
    )


def _open_run_folder(plan: Plan, command: str) -> RunPaths:
    """Create the new run's folder and description files, or update a resumed run's."""
    args = plan.args
    if plan.checkpoint is None:
        paths = create_run_dir(args.log_folder, args.algo, plan.paths.env_name)
        plan.lock = RunFolderLock(paths)
        plan.lock.acquire()  # a new folder: only a resume started right now could hold it
        if paths.run_dir != plan.paths.run_dir:  # another run took the planned id: write where this one is
            plan.rep_callback.save_path = str(paths.run_dir)
            if plan.eval_callback is not None:
                plan.eval_callback.log_path = plan.eval_callback.best_model_save_path = str(paths.run_dir)
        write_yaml(paths.config_file, plan.config.to_section())
    else:
        paths = plan.paths
        for stray in paths.run_dir.glob(".tmp_*"):  # final files of a process killed while writing them
            stray.unlink()
        if plan.evaluations_damaged and plan.eval_callback is not None:
            plan.eval_callback._save_evaluations(str(paths.run_dir))
        config = read_yaml(paths.config_file)
        if config.get("n_timesteps") != args.n_timesteps:
            write_yaml(paths.config_file, {**config, "n_timesteps": args.n_timesteps})
    write_yaml(paths.args_file, args.to_yaml_dict())
    append_command(paths, command)
    return paths


def _summary(plan: Plan, paths: RunPaths, steps: int, seconds: float, stop: StopRequest, checkpoint_step: int | None) -> str:
    model, rep = plan.training.model, plan.training.representation
    stopped = checkpoint_step is not None
    lines = []
    if stopped:
        lines.append(f"Stopped by {stop.signal_name}: checkpoint written at step {checkpoint_step}. "
                     f"Resume with: python train.py --resume {paths.run_dir}")  # fmt: skip
    else:
        lines.append(f"Training finished: {model.num_timesteps} env steps.")
    lines.append(f"This session: {steps} env steps in {seconds:.1f} s ({steps / max(seconds, 1e-9):.1f} steps/s).")
    evaluation = plan.eval_callback
    if evaluation is not None and evaluation.timesteps:
        lines.append(
            f"Success coverage: {evaluation.last_coverage:.3f} at step {evaluation.timesteps[-1]} "
            f"(best {evaluation.best_coverage:.3f}, {len(evaluation.timesteps)} evaluations)."
        )
    else:
        lines.append("Success coverage: no evaluation ran (see --eval-freq).")
    lines.append(f"Representation phases: {rep.n_phases} (trained in {rep.training_precision}). Logs: {paths.run_dir}")
    return "\n".join(lines)


def _start_line(plan: Plan, paths: RunPaths) -> str:
    """What the run does, from which step, and when its first numbers come (only those within the run)."""
    args, model, resumed = plan.args, plan.training.model, plan.checkpoint
    assert args.n_timesteps is not None, "n_timesteps is resolved by planning"
    end = args.n_timesteps
    agent_threads, phase_threads = args.thread_counts()
    first = "first" if resumed is None else "next"
    if resumed is None:
        phase = plan.rep_callback.schedule.resolved(model.learning_starts).next_after(0)
    else:
        phase = plan.rep_callback.next_phase
    phases = (
        f"{first.capitalize()} representation phase at step {phase}"
        if phase <= end
        else f"No representation phase before step {end}"
    )
    evaluation = plan.eval_callback
    if evaluation is None:
        evaluations = "no coverage evaluation"
    elif evaluation.next_eval <= end:
        evaluations = f"{first} coverage evaluation at step {evaluation.next_eval}"
    elif not evaluation.timesteps:
        evaluations = f"one coverage evaluation at the end (step {end})"
    else:
        evaluations = f"no coverage evaluation before step {end}"
    start = "" if resumed is None else f", resuming from step {resumed.state['num_timesteps']} ({resumed.path.name})"
    return (
        f"{args.algo.upper()} + {args.method} on {args.env}, seed {args.seed}, up to step {end}{start} "
        f"({agent_threads} agent / {phase_threads} phase torch threads). Logs: {paths.run_dir}\n"
        f"{phases}, {evaluations}. "
        f"Ctrl-C writes a checkpoint; continue with: python train.py --resume {paths.run_dir}"
    )


def _final_evaluation(eval_callback: CoverageEvalCallback | None, step: int) -> None:
    """Evaluate at the last step when the run was shorter than ``eval_freq`` (so that every run has
    an ``evaluations.npz`` and a final coverage; longer runs keep rl-zoo's grid of evaluations).
    It comes after the final checkpoint, which stays where an uninterrupted run would be."""
    if eval_callback is not None and not eval_callback.timesteps:
        eval_callback.num_timesteps = step
        eval_callback.evaluate()


def run(plan: Plan, command: str) -> int:
    """Train a planned run to the end (or to a signal) and print the summary.

    :param plan: the checked run
    :param command: the command line, for ``command.txt``
    :return: the exit status (0)
    """
    args, training = plan.args, plan.training
    model = training.model
    paths = _open_run_folder(plan, command)
    resumed = plan.checkpoint
    monitor = resumed.state["monitor"] if resumed is not None else None
    attach_monitor_file(
        training.monitor, paths.monitor_file, args.env,
        resume_content=plan.monitor_content,
        elapsed=0.0 if monitor is None else monitor["elapsed"],
    )  # fmt: skip
    logger, progress_csv = build_logger(
        paths.run_dir, _tensorboard_dir(args, paths), args.verbose,
        keep_rows=None if resumed is None else resumed.state["progress_rows"],
        purge_step=None if resumed is None else resumed.state["num_timesteps"],
        kept_lines=plan.progress_lines,
        console_every=0 if args.log_interval > 0 else CONSOLE_EVERY_STEPS,  # --log-interval: SB3's table at each dump
    )  # fmt: skip
    model.set_logger(logger)
    if resumed is not None:  # the row the checkpoint spans gets the values recorded before it
        load_logger_state(logger, resumed.state.get("logger"))
    meta = {"algo": args.algo, "method": args.method, "env": args.env, "seed": args.seed, "config": plan.config.to_section()}

    lock = plan.lock
    assert lock is not None, "the run folder is locked before it is written"

    def write() -> Path:
        lock.check_held()
        return write_checkpoint(paths.checkpoints_dir, training, plan.rep_callback, plan.eval_callback, progress_csv, meta)

    stop = StopRequest()
    checkpointer = ResumeCheckpointCallback(write, args.save_freq, stop)
    plan.rep_callback.should_stop = lambda: stop.requested  # a signal stops a phase within one step
    plan.rep_callback.on_interrupt = checkpointer.stop_now
    if plan.eval_callback is not None:  # and an evaluation within one step; it runs again on resume
        plan.eval_callback.should_stop = plan.rep_callback.should_stop
    started = TrainingStarted()  # first: a signal during the others' set-up exits at once
    frontier = [GoalFrontierCallback()] if training.latent_env.venv.has_attr("cell_index_of") else []  # mazes: goals/*
    assert args.n_timesteps is not None, "n_timesteps is resolved by planning"
    progress_line = [ProgressLineCallback(args.n_timesteps, CONSOLE_EVERY_STEPS)] if args.verbose and not args.progress else []
    callbacks = [started, checkpointer, plan.rep_callback, *frontier, AgentDiagnosticsCallback(), *progress_line] + (
        [plan.eval_callback] if plan.eval_callback is not None else []
    )
    start_steps = model.num_timesteps if resumed is not None else 0  # -i restarts the counters (as rl-zoo)
    remaining = args.n_timesteps - start_steps
    learn_kwargs: dict[str, Any] = {"log_interval": args.log_interval} if args.log_interval > 0 else {}
    if resumed is not None:
        restore_rng(resumed.state["rng"], model.action_space)
    if args.verbose:
        print(_start_line(plan, paths), flush=True)
    warning = oversubscription_warning(max(args.thread_counts()))
    if warning is not None:
        print(f"train.py: warning: {warning}", file=sys.stderr, flush=True)
    start = time.perf_counter()
    with stop_on_signals(stop, graceful=lambda: started.started):
        model.learn(
            remaining, callback=callbacks, progress_bar=args.progress, reset_num_timesteps=resumed is None, **learn_kwargs
        )
        seconds = time.perf_counter() - start
        steps = model.num_timesteps - start_steps
        if checkpointer.stopped:
            steps -= model.n_envs  # the step after the stop checkpoint is dropped
        else:
            checkpointer.check_losses()  # the last rollout's gradient updates: no rollout start followed them
            check_finite(training, f"the final files at step {model.num_timesteps}", paths.checkpoints_dir)
            if args.save_freq > 0:
                checkpointer.write_now()
            try:
                _final_evaluation(plan.eval_callback, model.num_timesteps)
            except (
                EvaluationInterrupted
            ):  # a signal: the last step's checkpoint, no final files; the resume evaluates and ends
                checkpointer.stop_now()
        if not checkpointer.stopped or checkpointer.last_step != model.num_timesteps:
            lock.check_held()
            write_final_files(training, paths, args.save_replay_buffer)
    logger.close()
    training.monitor.close()
    if training.eval_env is not None:
        training.eval_env.close()
    stop_step = checkpointer.last_step if checkpointer.stopped else None
    print(_summary(plan, paths, steps, seconds, stop, stop_step), flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``train.py`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status.

    Bad input: one line on stderr, exit status 2, nothing written. SIGINT/SIGTERM: a
    checkpoint is written and the status is 0. A diverged run (NaN/inf parameters or losses):
    one line, exit status 1, and no checkpoint of the diverged state.

    :param argv: the command-line arguments
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parse_args(argv)
        torch.set_num_threads(args.thread_counts()[0])
        plan = plan_resume(args) if args.resume is not None else plan_new_run(args)
        torch.set_num_threads(plan.args.thread_counts()[0])
    except UsageError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return USAGE_EXIT_CODE
    except KeyboardInterrupt:
        print("train.py: interrupted before training started; nothing was written", file=sys.stderr)
        return 130
    try:
        return run(plan, shlex.join(["python", "train.py", *argv]))
    except UsageError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return USAGE_EXIT_CODE
    except NonFiniteError as e:
        print(f"train.py: error: the run diverged: {e}", file=sys.stderr)
        return 1
    except RunWriteError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as e:
        print(f"train.py: {e or 'interrupted'}: exiting without a new checkpoint (the last one is kept)", file=sys.stderr)
        return 130
    finally:
        if plan.lock is not None:
            plan.lock.release()

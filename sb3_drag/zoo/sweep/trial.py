"""One trial of a sweep on disk: find its run folder, tell new / resumable / finished, run one attempt.

Everything a trial knows lives in files, so any process on any node (a Ray Tune retry, a
re-launched sweep) picks it up where it stopped:

- ``OUT/runs/<variant>/<algo>/<EnvName>_<id>/`` — the train.py run folder, found by the
  ``env`` and ``seed`` of its ``args.yml``; ``checkpoints/latest.yml`` is what a retry resumes;
- ``<run folder>/sweep_done.yml`` — written once the run reached its ``n_timesteps``;
- ``OUT/trials/<name>.json`` — every attempt (steps, exit status, wall time, command);
- ``OUT/trials/<name>.lock`` — held by the running train.py process (``flock``), so no two
  processes ever train the same run folder;
- ``OUT/logs/<name>.txt`` — train.py's output, all attempts.
"""

from __future__ import annotations

import fcntl
import json
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from sb3_drag.zoo.results import env_name, latest_checkpoint_step, read_yaml, write_text_atomic, write_yaml
from sb3_drag.zoo.sweep.spec import Trial

#: written into a run folder once its run reached ``n_timesteps``
DONE_MARKER = "sweep_done.yml"
#: seconds between looks at a running trial (progress reports to Ray Tune)
POLL_S = 2.0
#: seconds train.py gets to write its checkpoint after SIGTERM before it is killed
STOP_GRACE_S = 300.0

Report = Callable[[dict[str, Any]], None]


class TrialError(RuntimeError):
    """An attempt ended before its run reached ``n_timesteps`` (Ray Tune retries it)."""


@dataclass(frozen=True)
class TrialState:
    """Where a trial stands on disk.

    :param status: ``"new"`` (no run folder), ``"restart"`` (a run folder without checkpoint,
        removed before a new run), ``"resume"`` (from its last checkpoint), ``"finished"``, or
        ``"blocked"`` (finished for a smaller ``n_timesteps`` and its checkpoint removed by
        ``keep_checkpoints: false``: it cannot be extended)
    :param run_dir: the run folder, ``None`` for ``"new"``
    :param step: the checkpoint (or finished) step, ``None`` without one
    """

    status: str
    run_dir: Path | None
    step: int | None


def trial_file(trial: Trial, suffix: str) -> Path:
    """``OUT/trials/<name><suffix>`` (``.json`` record, ``.lock``)."""
    return Path(trial.out) / "trials" / f"{trial.name}{suffix}"


def log_file(trial: Trial) -> Path:
    """``OUT/logs/<name>.txt``: train.py's stdout and stderr, every attempt."""
    return Path(trial.out) / "logs" / f"{trial.name}.txt"


def find_run_dir(trial: Trial) -> Path | None:
    """The trial's run folder: the one under its log folder whose ``args.yml`` has its env and seed.

    :raises RuntimeError: when several run folders match (runs added by hand to the sweep's folder)
    """
    name = env_name(trial.env)
    root = Path(trial.log_folder) / trial.algo
    matches = []
    for args_file in sorted(root.glob(f"{name}_*/{name}/args.yml")):
        args = read_yaml(args_file)
        if args.get("env") == trial.env and args.get("seed") == trial.seed:
            matches.append(args_file.parent.parent)
    if len(matches) > 1:
        raise RuntimeError(
            f"trial {trial.name}: several run folders have env {trial.env} and seed {trial.seed}: "
            f"{[str(m) for m in matches]}; move all but one out of {root}"
        )
    return matches[0] if matches else None


def trial_state(trial: Trial) -> TrialState:
    """Read the trial's state from its run folder (see :class:`TrialState`)."""
    run_dir = find_run_dir(trial)
    if run_dir is None:
        return TrialState("new", None, None)
    marker = run_dir / DONE_MARKER
    done_step = int(read_yaml(marker)["step"]) if marker.is_file() else None
    step = latest_checkpoint_step(run_dir / "checkpoints")
    best = max((s for s in (done_step, step) if s is not None), default=None)
    if best is not None and best >= trial.n_timesteps:
        return TrialState("finished", run_dir, best)
    if step is None and done_step is not None:
        return TrialState("blocked", run_dir, done_step)
    if step is None:
        return TrialState("restart", run_dir, None)
    return TrialState("resume", run_dir, step)


def train_command(trial: Trial, state: TrialState, num_threads: int, device: str) -> list[str]:
    """The command of the trial's next attempt: a new run, or ``--resume`` of its run folder.

    ``python -m sb3_drag.zoo.cli FLAGS`` is ``python train.py FLAGS`` wherever sb3_drag is installed.
    """
    if state.status == "resume":
        assert state.run_dir is not None, "a resumable trial has a run folder"
        flags = ["--resume", str(state.run_dir), "-n", str(trial.n_timesteps)]
    else:
        flags = list(trial.train_flags)
    flags += ["--save-freq", str(trial.save_freq), "--num-threads", str(num_threads), "--device", device, "--verbose", "0"]
    return [sys.executable, "-m", "sb3_drag.zoo.cli", *flags]


def read_record(trial: Trial) -> dict[str, Any]:
    """The trial's record ``OUT/trials/<name>.json`` (empty attempts when it never ran)."""
    path = trial_file(trial, ".json")
    if path.is_file():
        return json.loads(path.read_text())
    return {"trial": trial.to_dict(), "status": "new", "run_dir": None, "attempts": []}


def _write_record(trial: Trial, record: dict[str, Any]) -> None:
    write_text_atomic(trial_file(trial, ".json"), json.dumps(record, indent=1) + "\n")


@contextmanager
def _exclusive(trial: Trial, report: Report) -> Iterator[IO[str]]:
    """Hold the trial's lock; if another process holds it (a run that outlived its sweep), wait for it."""
    path = trial_file(trial, ".lock")
    with open(path, "a+") as lock:
        waited = False
        while True:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if not waited:
                    lock.seek(0)
                    holder = lock.read().strip() or "unknown"
                    print(f"trial {trial.name}: its run is still going in process {holder}; waiting for it to end", flush=True)
                    waited = True
                report({"status": "waiting"})
                time.sleep(POLL_S)
        yield lock  # closing the file releases the lock (once train.py, which shares it, has exited)


def blocked_message(trial: Trial, state: TrialState) -> str:
    """Why a ``"blocked"`` trial cannot run, and what to do."""
    return (
        f"trial {trial.name}: its run finished at step {state.step} < n_timesteps {trial.n_timesteps} and its checkpoint "
        f"was removed (keep_checkpoints: false), so it cannot be extended; lower n_timesteps, or move {state.run_dir} "
        "out of the sweep's folder to train it again from scratch"
    )


def _finish(trial: Trial, run_dir: Path, step: int, record: dict[str, Any]) -> dict[str, Any]:
    marker = run_dir / DONE_MARKER
    if not marker.is_file() or read_yaml(marker).get("step") != step:
        write_yaml(marker, {"step": step, "n_timesteps": trial.n_timesteps, "trial": trial.name})
    if not trial.keep_checkpoints:
        shutil.rmtree(run_dir / "checkpoints", ignore_errors=True)
    record.update(status="finished", run_dir=str(run_dir))
    _write_record(trial, record)
    return {"status": "finished", "timesteps": step, "run_dir": str(run_dir)}


def _watch(process: subprocess.Popen[bytes], trial: Trial, report: Report) -> int:
    """Wait for train.py, reporting each new checkpoint step; stop it (SIGTERM: checkpoint) if interrupted."""
    last = None
    try:
        while True:
            try:
                return process.wait(timeout=POLL_S)
            except subprocess.TimeoutExpired:
                run_dir = find_run_dir(trial)
                step = None if run_dir is None else latest_checkpoint_step(run_dir / "checkpoints")
                if step is not None and step != last:
                    report({"status": "running", "timesteps": step})
                    last = step
    finally:
        if process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def run_trial(trial: Trial, num_threads: int = 1, device: str = "cpu", report: Report | None = None) -> dict[str, Any]:
    """Bring one trial to its ``n_timesteps``: skip it if finished, else one train.py attempt.

    :param trial: the trial
    :param num_threads: torch threads of train.py (the trial's CPUs)
    :param device: torch device of train.py
    :param report: called with progress metrics (Ray Tune's ``tune.report``); ``None`` for none
    :return: ``status`` (``"finished"`` or ``"skipped"``), ``timesteps``, ``run_dir``
    :raises TrialError: when the attempt ended before ``n_timesteps`` (crash, kill, stop signal)
    """
    report = report or (lambda metrics: None)
    for folder in (trial_file(trial, "").parent, log_file(trial).parent):
        folder.mkdir(parents=True, exist_ok=True)
    with _exclusive(trial, report) as lock:
        record = read_record(trial)
        state = trial_state(trial)
        if state.status == "finished":
            assert state.run_dir is not None and state.step is not None, "a finished trial has a run folder and step"
            return {**_finish(trial, state.run_dir, state.step, record), "status": "skipped"}
        if state.status == "blocked":
            raise TrialError(blocked_message(trial, state))
        if state.status == "restart":  # no checkpoint to resume: its partial logs would duplicate the new run's
            assert state.run_dir is not None, "a trial to restart has a run folder"
            shutil.rmtree(state.run_dir)
        command = train_command(trial, state, num_threads, device)
        start, started_at = time.perf_counter(), time.strftime("%Y-%m-%d %H:%M:%S")
        with open(log_file(trial), "ab") as log:
            log.write(f"\n# {started_at} on {socket.gethostname()}: {' '.join(command)}\n".encode())
            log.flush()
            process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, pass_fds=(lock.fileno(),))
            lock.truncate(0)
            lock.write(f"{process.pid} on {socket.gethostname()}")
            lock.flush()
            returncode = _watch(process, trial, report)
        end = trial_state(trial)
        record["attempts"].append(
            {
                "started_at": started_at, "host": socket.gethostname(), "start_step": state.step or 0,
                "end_step": end.step, "returncode": returncode, "wall_s": round(time.perf_counter() - start, 3),
                "command": command,
            }
        )  # fmt: skip
        if end.status != "finished":
            record.update(status="failed", run_dir=None if end.run_dir is None else str(end.run_dir))
            _write_record(trial, record)
            raise TrialError(
                f"trial {trial.name}: train.py exited with status {returncode} at checkpoint step {end.step} "
                f"of {trial.n_timesteps}; see {log_file(trial)}. A retry resumes it from its last checkpoint"
            )
        assert end.run_dir is not None and end.step is not None, "a finished trial has a run folder and step"
        return _finish(trial, end.run_dir, end.step, record)

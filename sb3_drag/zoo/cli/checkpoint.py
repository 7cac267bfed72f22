"""Crash-safe checkpoints of a whole run, and the callback that writes them.

A checkpoint is one folder ``<run>/checkpoints/step_<N>/`` holding ``model.zip``,
``replay_buffer.npz``, ``state.pt`` (representation, env, callbacks, monitor, RNG states, the
logger's values not yet dumped, the model's last observation) and ``meta.yml``, and last ``manifest.yml`` (size and sha256 of
each file). It is written under a temporary name, fsynced, renamed into place; then the pointer
``checkpoints/latest.yml`` is replaced atomically and all but the two newest checkpoints are
removed. A crash at any moment leaves an intact checkpoint, and ``--resume`` takes the newest
one whose files match their manifest, falling back to the one before when the newest is damaged.

Reading a checkpoint never unpickles: ``state.pt`` is plain data read with ``weights_only=True``,
the replay buffer arrays with a JSON header, and ``model.zip`` is loaded with every pickled
entry replaced (:func:`sb3_drag.zoo.cli.assembly.load_model`).

Checkpoints are taken at the start of a rollout, after the previous rollout's gradient
updates: the one point where nothing is half done, so a resumed run makes exactly the same
steps as an uninterrupted one.
"""

from __future__ import annotations

import hashlib
import io
import math
import numbers
import os
import shutil
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from sb3_drag.callbacks import CoverageEvalCallback, RepresentationCallback
from sb3_drag.checks import UsageError, user_errors
from sb3_drag.zoo.cli.assembly import (
    Training,
    build_envs,
    load_model,
    load_replay_buffer,
    model_runtime,
    pickle_refusal,
    save_replay_buffer,
)
from sb3_drag.zoo.cli.logs import ProgressCSVOutputFormat, load_monitor_state, logger_state, monitor_state
from sb3_drag.zoo.cli.rng import capture_rng
from sb3_drag.zoo.config import ExperimentConfig
from sb3_drag.files import atomic_path, fsync
from sb3_drag.finite import NonFiniteError, describe, nonfinite_entries
from sb3_drag.plain import HEADER, load_state, save_state
from sb3_drag.representation import Representation
from sb3_drag.zoo.results import (
    LATEST_CHECKPOINT,
    OLD_REPLAY_BUFFER_FILE,
    REPLAY_BUFFER_FILE,
    RunPaths,
    checkpoint_folders,
    latest_checkpoint_step,
    read_yaml,
    write_errors,
    write_yaml,
)

#: 2: no pickle in a checkpoint (1: ``state.pt`` and ``replay_buffer.pkl`` were pickles)
FORMAT_VERSION = 2
MANIFEST = "manifest.yml"
FILES = ("model.zip", REPLAY_BUFFER_FILE, "state.pt", "meta.yml")
#: checkpoints kept: the newest, and one to fall back on when it is damaged
KEEP = 2


@dataclass
class Checkpoint:
    """A checkpoint read back from disk.

    :param path: its folder
    :param meta: ``meta.yml`` (step, algo, method, env, ...)
    :param state: ``state.pt``
    :param skipped: newer checkpoints that were damaged, with the reason (``"step_…: why"``)
    """

    path: Path
    meta: dict[str, Any]
    state: dict[str, Any]
    skipped: list[str] = field(default_factory=list)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


def check_finite(training: Training, what: str, checkpoints_dir: Path) -> None:
    """Refuse to write ``what`` from a diverged run: nothing a resume would refuse is ever saved
    (:func:`nonfinite_state`: parameters, optimiser state, the env's latents).

    :param training: the run's objects
    :param what: what would be written, for the message (``"the checkpoint at step 300"``)
    :param checkpoints_dir: ``<run>/checkpoints``, to name the checkpoint that is kept
    :raises NonFiniteError: naming the first non-finite tensors
    """
    env = training.latent_env.state_dict()
    broken = nonfinite_state(training.model.policy.state_dict(), training.representation.state_dict(), env)
    if broken:
        raise NonFiniteError(f"not writing {what}: it would hold NaN/inf ({describe(broken)}); {_kept(checkpoints_dir)}")


def nonfinite_state(policy: dict[str, Any], representation: dict[str, Any], env: dict[str, Any]) -> list[str]:
    """The NaN/inf entries of a run's state, by the one rule of writing and of resuming: the
    policy, the representation (its optimisers' state included) and the env's latents.

    :param policy: the policy's state dict (``policy.pth``)
    :param representation: :meth:`Representation.state_dict`
    :param env: :meth:`LatentGoalWrapper.state_dict`
    """
    broken = nonfinite_entries(policy, "policy") + nonfinite_entries(representation, "representation")
    return broken + nonfinite_entries({k: env[k] for k in ("latents", "goals", "start_latents")}, "env")


def write_checkpoint(
    checkpoints_dir: Path,
    training: Training,
    rep_callback: RepresentationCallback,
    eval_callback: CoverageEvalCallback | None,
    progress_csv: ProgressCSVOutputFormat,
    meta: dict[str, Any],
    keep: int = KEEP,
) -> Path:
    """Write a checkpoint of the run's current state atomically; returns its folder.

    The files, then ``manifest.yml`` (size and sha256 of each, written last), go to a temporary
    folder that is renamed into place; then ``latest.yml`` points at it and all but the ``keep``
    newest checkpoints are removed.

    :param checkpoints_dir: ``<run>/checkpoints``
    :param training: the run's objects
    :param rep_callback: its schedule position is saved
    :param eval_callback: its coverage history is saved (``None`` when evaluation is off)
    :param progress_csv: the rows of ``progress.csv`` written so far are recorded
    :param meta: run identity (algo, method, env, config) stored in ``meta.yml``/``state.pt``
    :param keep: checkpoints kept (the newest ones), >= 1
    :raises NonFiniteError: when parameters hold NaN/inf (nothing is written)
    :raises RunWriteError: when the disk is full or unwritable (the temporary folder is removed)
    """
    model = training.model
    step = int(model.num_timesteps)
    check_finite(training, f"the checkpoint at step {step}", checkpoints_dir)
    final = checkpoints_dir / f"step_{step:010d}"
    tmp = checkpoints_dir / f".tmp_step_{step:010d}_{os.getpid()}"
    with write_errors(f"the checkpoint at step {step} in {str(checkpoints_dir)!r}", _kept(checkpoints_dir)):
        try:
            checkpoints_dir.mkdir(exist_ok=True)
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.mkdir()
            _write_files(tmp, training, rep_callback, eval_callback, progress_csv, meta, step)
            if final.exists():  # the same step again (a stop right after a periodic checkpoint)
                shutil.rmtree(final)
            os.replace(tmp, final)
            write_yaml(checkpoints_dir / LATEST_CHECKPOINT, {"checkpoint": final.name, "step": step})
            fsync(checkpoints_dir)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    for old in checkpoint_folders(checkpoints_dir)[keep:]:
        shutil.rmtree(old, ignore_errors=True)
    for stray in checkpoints_dir.glob(".tmp_step_*"):  # left by a process killed while writing
        shutil.rmtree(stray, ignore_errors=True)
    return final


def _kept(checkpoints_dir: Path) -> str:
    """Which checkpoint survives a failed write, for the error message."""
    kept = latest_checkpoint_step(checkpoints_dir)
    return "no earlier checkpoint exists" if kept is None else f"the checkpoint at step {kept} is kept"


def _write_files(
    folder: Path,
    training: Training,
    rep_callback: RepresentationCallback,
    eval_callback: CoverageEvalCallback | None,
    progress_csv: ProgressCSVOutputFormat,
    meta: dict[str, Any],
    step: int,
) -> None:
    model = training.model
    model.save(folder / "model.zip")
    save_replay_buffer(model, folder / REPLAY_BUFFER_FILE)
    state = {
        "format_version": FORMAT_VERSION,
        "num_timesteps": step,
        "representation": training.representation.state_dict(),
        "env": training.latent_env.state_dict(),
        "monitor": monitor_state(training.monitor),
        "progress_rows": progress_csv.rows,
        "progress": progress_csv.content(),
        "logger": logger_state(model.logger),
        "rep_callback": rep_callback.state_dict(),
        "eval_callback": None if eval_callback is None else eval_callback.state_dict(),
        "rng": capture_rng(model.action_space),
        "config": meta["config"],
        "model": model_runtime(model),
    }
    save_state(state, folder / "state.pt")
    summary = {k: v for k, v in meta.items() if k != "config"}
    summary.update(
        step=step,
        n_phases=training.representation.n_phases,
        buffer_transitions=int(model.replay_buffer.size() * model.replay_buffer.n_envs),  # type: ignore[union-attr]
        written_at=time.strftime("%Y-%m-%d %H:%M:%S"),
    )
    write_yaml(folder / "meta.yml", summary)
    seal(folder)


def seal(folder: Path) -> None:
    """Flush a checkpoint's files, then write its ``manifest.yml`` (size and sha256 of each)."""
    for name in FILES:
        fsync(folder / name)
    manifest = {name: {"size": (folder / name).stat().st_size, "sha256": _sha256(folder / name)} for name in FILES}
    write_yaml(folder / MANIFEST, {"format_version": FORMAT_VERSION, "files": manifest})
    fsync(folder / MANIFEST)
    fsync(folder)


def verify_checkpoint(path: Path) -> str | None:
    """Why the checkpoint in ``path`` cannot be trusted (one phrase), or ``None`` when every file
    matches the size and sha256 of its ``manifest.yml``."""
    try:
        files = yaml.safe_load((path / MANIFEST).read_text())["files"]
    except FileNotFoundError:
        return f"no {MANIFEST} (its write did not finish)"
    except Exception:  # truncated, binary or not the expected mapping
        return f"{MANIFEST} is unreadable"
    for name in FILES:
        entry = files.get(name) if isinstance(files, dict) else None
        file = path / name
        if not isinstance(entry, dict) or not file.is_file():
            return f"{name} is missing"
        if file.stat().st_size != entry.get("size"):
            return f"{name} has {file.stat().st_size} bytes, its manifest says {entry.get('size')}"
        if _sha256(file) != entry.get("sha256"):
            return f"{name} does not match its checksum"
    return None


def unusable(checkpoint: Checkpoint) -> str | None:
    """Why a checkpoint whose files match their manifest still cannot be resumed (one phrase), or ``None``.

    Its step must be its folder's (``meta.yml`` and ``state.pt`` agree), and the policy, the
    representation and the env's latents must be finite: a run never resumes a diverged state.

    :param checkpoint: a verified checkpoint
    """
    path, meta, state = checkpoint.path, checkpoint.meta, checkpoint.state
    folder_step = int(path.name.rsplit("_", 1)[1])
    if not (meta.get("step") == state.get("num_timesteps") == folder_step):
        return f"its step is {meta.get('step')} (state.pt: {state.get('num_timesteps')}), its folder's is {folder_step}"
    with zipfile.ZipFile(path / "model.zip") as archive, archive.open("policy.pth") as f:
        policy = torch.load(io.BytesIO(f.read()), map_location="cpu", weights_only=True)
    with np.load(path / REPLAY_BUFFER_FILE, allow_pickle=False) as buffer:
        if HEADER not in buffer.files:
            return f"{REPLAY_BUFFER_FILE} has no {HEADER}"
    broken = nonfinite_state(policy, state["representation"], state["env"])
    return f"it holds NaN/inf ({describe(broken)})" if broken else None


def read_checkpoint(checkpoints_dir: Path, belongs: Callable[[Checkpoint], str | None] | None = None) -> Checkpoint:
    """Read the newest usable checkpoint of a run.

    Every ``step_*`` folder is a candidate, newest first (``latest.yml`` is not needed). A
    checkpoint is used only when all its files match its manifest, ``state.pt`` loads, it is
    :func:`unusable` for no reason and it ``belongs`` to the run; the newer ones are skipped and
    named in :attr:`Checkpoint.skipped`.

    :param checkpoints_dir: ``<run>/checkpoints``
    :param belongs: why a checkpoint is not the run's (one phrase), or ``None`` when it is
    :raises UsageError: when the run has no checkpoint, or none is usable; when none ``belongs``,
        the message blames the run's ``args.yml``
    """
    folders = checkpoint_folders(checkpoints_dir)
    if not folders:
        raise UsageError(
            f"--resume: {str(checkpoints_dir.parent)!r} has no checkpoint; checkpoints are "
            "written every --save-freq steps and on SIGINT/SIGTERM: start a new run, with --save-freq N"
        )
    skipped: list[str] = []
    foreign = 0  # checkpoints that are sound but not the run's
    for path in folders:
        if (path / OLD_REPLAY_BUFFER_FILE).exists() and not (path / REPLAY_BUFFER_FILE).exists():
            raise UsageError(f"--resume: {str(path / OLD_REPLAY_BUFFER_FILE)!r} {pickle_refusal(checkpoints_dir.parent)}")
        problem = verify_checkpoint(path)
        if problem is None:
            try:
                state = load_state(path / "state.pt")
                meta = read_yaml(path / "meta.yml")
            except Exception as e:  # verified, yet unreadable: written by something else
                problem = f"state.pt or meta.yml is unreadable ({type(e).__name__})"
            else:
                if state.get("format_version") != FORMAT_VERSION:
                    raise UsageError(
                        f"--resume: checkpoint format {state.get('format_version')} is not {FORMAT_VERSION}; "
                        "resume it with the sb3_drag version that wrote it"
                    )
                candidate = Checkpoint(path, meta, state, skipped)
                try:
                    problem = unusable(candidate)
                    if problem is None and belongs is not None:
                        problem = belongs(candidate)
                        foreign += problem is not None
                except Exception as e:  # verified, yet not what train.py writes
                    problem = f"its contents are unreadable ({type(e).__name__})"
                if problem is None:
                    return candidate
        skipped.append(f"{path.name}: {problem}")
    if foreign == len(folders):
        raise UsageError(
            f"--resume: no checkpoint in {str(checkpoints_dir)!r} is this run's ({'; '.join(skipped)}): the run's "
            "args.yml is another run's; restore the run's own args.yml, or start a new run"
        )
    raise UsageError(f"--resume: no usable checkpoint in {str(checkpoints_dir)!r} ({'; '.join(skipped)}); start a new run")


def write_final_files(training: Training, paths: RunPaths, with_replay_buffer: bool) -> None:
    """The run's end-of-training files, each written to a temporary name and renamed into place,
    with the checks of a checkpoint: nothing non-finite, a full disk in one line.

    :param training: the run's objects
    :param paths: the run folder
    :param with_replay_buffer: also ``replay_buffer.npz`` (``--save-replay-buffer``)
    :raises NonFiniteError: when parameters hold NaN/inf (nothing is written)
    :raises RunWriteError: when the disk is full or unwritable (each file is whole or as it was)
    """
    model = training.model
    check_finite(training, f"the final model at step {model.num_timesteps}", paths.checkpoints_dir)
    kept = _kept(paths.checkpoints_dir)
    with write_errors(f"{paths.representation_file.name} in {str(paths.run_dir)!r}", kept):
        training.representation.save(paths.representation_file)  # atomic itself
    writers = [(paths.final_model, model.save)] + (
        [(paths.replay_buffer_file, lambda path: save_replay_buffer(model, path))] if with_replay_buffer else []
    )
    for path, write in writers:
        with write_errors(f"{path.name} in {str(paths.run_dir)!r}", kept), atomic_path(path) as tmp:
            write(tmp)


def final_files_complete(paths: RunPaths, with_replay_buffer: bool) -> bool:
    """Whether a run's end-of-training files all exist (the model as a whole zip)."""
    files = [paths.representation_file] + ([paths.replay_buffer_file] if with_replay_buffer else [])
    return zipfile.is_zipfile(paths.final_model) and all(f.is_file() for f in files)


class StopRequest:
    """Whether a signal asked the run to stop (set by :mod:`sb3_drag.zoo.cli.signals`).

    :param signal_name: ``"SIGINT"``/``"SIGTERM"`` once requested, else ``None``
    """

    def __init__(self) -> None:
        self.signal_name: str | None = None

    @property
    def requested(self) -> bool:
        return self.signal_name is not None


class ResumeCheckpointCallback(BaseCallback):
    """Writes a checkpoint every ``save_freq`` env steps and when a stop is requested.

    Both happen at the next rollout start (after the gradient updates), where a resumed run
    continues exactly. After a stop checkpoint, training ends at the next step.
    Put it first in the callback list, so that its state is taken before the others act.

    :param write: writes the checkpoint (a closure over the run's objects)
    :param save_freq: env steps (all envs counted) between checkpoints; ``<= 0``: only on stop
    :param stop: the stop flag set by the signal handler
    """

    def __init__(self, write: Callable[[], Path], save_freq: int, stop: StopRequest) -> None:
        super().__init__(verbose=0)
        self.write = write
        self.save_freq = save_freq
        self.stop = stop
        self.last_step: int | None = None
        self.stopped = False

    def _on_training_start(self) -> None:
        self.next_save = (self.num_timesteps // self.save_freq + 1) * self.save_freq if self.save_freq > 0 else None

    def write_now(self) -> None:
        """Write a checkpoint unless one exists for the current step."""
        if self.last_step != self.num_timesteps:
            self.write()
            self.last_step = self.num_timesteps

    def stop_now(self) -> None:
        """Write a checkpoint of the current state now and end training at the next step
        (after a representation phase was interrupted at a rollout end)."""
        self.write_now()
        self.stopped = True

    def check_losses(self) -> None:
        """Raise :class:`NonFiniteError` when the last gradient updates logged a non-finite loss
        (O(1); the parameters are checked before anything is written)."""
        broken = [
            k
            for k, v in self.logger.name_to_value.items()
            if k.startswith("train/") and isinstance(v, numbers.Real) and not math.isfinite(v)
        ]
        if broken:
            raise NonFiniteError(
                f"the agent's gradient updates before step {self.num_timesteps} gave non-finite {', '.join(sorted(broken))}; "
                f"usual cause: a learning rate too large (learning_rate={self.model.learning_rate})"
            )

    def _on_rollout_start(self) -> None:
        self.check_losses()
        if self.next_save is not None and self.num_timesteps >= self.next_save:
            self.write_now()
            self.next_save = (self.num_timesteps // self.save_freq + 1) * self.save_freq
        if self.stop.requested:
            self.write_now()
            self.stopped = True

    def _on_step(self) -> bool:
        return not self.stopped


def restore_training(
    checkpoint: Checkpoint, config: ExperimentConfig, algo: str, env_id: str, seed: int, device: str, verbose: int
) -> Training:
    """Rebuild a run's objects and put the checkpoint's state back into them.

    The callbacks' state (their ``load_state_dict``) and the global RNG states
    (:func:`sb3_drag.zoo.cli.rng.restore_rng`, right before ``learn``) are restored separately.

    :param checkpoint: the checkpoint
    :param config: the run's configuration (its ``config.yml``)
    :param algo: the algorithm
    :param env_id: the env id
    :param seed: the run's seed
    :param device: a torch device name
    :param verbose: SB3 verbosity
    :raises UsageError: when the checkpoint does not fit the configuration
    """
    state = checkpoint.state
    with user_errors("--resume: the checkpoint's representation does not fit config.yml"):
        representation = Representation(config.representation, device=device, seed=seed)
        representation.load_state_dict(state["representation"])
    latent_env, monitor, eval_env = build_envs(config, env_id, seed, representation)
    # envs that cannot be pickled (MuJoCo renderers) restart their episodes: learn() resets the
    # envs (and the monitor's running sums), and the buffer closes the episodes it was in
    continued = latent_env.load_state_dict(state["env"])
    load_monitor_state(monitor, state["monitor"])
    model = load_model(
        checkpoint.path / "model.zip", algo, config, monitor, device, "--resume", state["model"],
        force_reset=not continued, verbose=verbose,
    )  # fmt: skip
    with user_errors(f"--resume: {checkpoint.path.name}'s {REPLAY_BUFFER_FILE} does not fit config.yml"):
        load_replay_buffer(model, checkpoint.path / REPLAY_BUFFER_FILE, truncate_last_traj=not continued)
    return Training(model, representation, latent_env, monitor, eval_env)

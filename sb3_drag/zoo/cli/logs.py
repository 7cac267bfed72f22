"""SB3 logger outputs and the monitor file of a run, both able to continue after a resume."""

from __future__ import annotations

import csv
import os
import sys
import time
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import CSVOutputFormat, HumanOutputFormat, KVWriter, Logger, TensorBoardOutputFormat
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import VecMonitor

from sb3_drag.checks import UsageError
from sb3_drag.zoo.results import atomic_path, write_errors

#: what survives a failed write of a log row (a resume cuts the logs back to the checkpoint)
LOGS_KEPT = "the last checkpoint is kept"
#: env steps between two of SB3's console tables, and between two progress lines, by default
CONSOLE_EVERY_STEPS = 5000
#: info keys the monitor file records besides r, l, t (rl-zoo's plot_train reads ``is_success``)
MONITOR_INFO_KEYWORDS = ("is_success",)


def read_progress_lines(path: Path) -> list[str]:
    """The lines of a ``progress.csv`` (header first); none when it does not exist.

    :raises UsageError: when it is not UTF-8 text (the run folder is damaged)
    """
    try:
        with path.open(encoding="utf-8") as f:
            return f.readlines()
    except FileNotFoundError:
        return []
    except UnicodeDecodeError as e:
        raise UsageError(f"{str(path)!r} is not UTF-8 text (garbled bytes); restore it or start a new run") from e


class ProgressCSVOutputFormat(CSVOutputFormat):
    """SB3's ``progress.csv`` writer that counts its rows and can continue an existing file.

    :param filename: the csv file
    :param keep_rows: when resuming, the number of data rows to keep (those written before the
        checkpoint); ``None`` starts a new file. The kept rows go to a new file that replaces the
        old one atomically, so a kill at any moment leaves either the old rows or the kept ones.

    A failed write (a full disk) is one :class:`~sb3_drag.zoo.results.RunWriteError` line.
    """

    def __init__(self, filename: str, keep_rows: int | None = None, kept_lines: list[str] | None = None) -> None:
        self.rows = 0
        self.path = filename
        if kept_lines is None and (keep_rows is None or not os.path.exists(filename)):
            super().__init__(filename)
            return
        lines = kept_lines if kept_lines is not None else read_progress_lines(Path(filename))[: 1 + (keep_rows or 0)]
        with (
            write_errors(repr(filename), "the file is as it was"),
            atomic_path(filename) as tmp,
        ):  # the open file follows the rename
            super().__init__(str(tmp))
            self.file.writelines(lines)
            self.file.flush()
        if lines:
            self.keys = lines[0].rstrip("\n").split(self.separator)
            self.rows = len(lines) - 1

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]], step: int = 0) -> None:
        with write_errors(f"a row of {self.path!r}", LOGS_KEPT):
            super().write(key_values, key_excluded, step)
        self.rows += 1

    def content(self) -> str:
        """The file as written so far (header and :attr:`rows` rows): the copy a checkpoint keeps."""
        self.file.flush()
        return Path(self.path).read_text(encoding="utf-8")  # (after a resume the open file has its temporary name)


def progress_at_checkpoint(path: Path, rows: int, copy: str | None) -> tuple[list[str] | None, str | None]:
    """The lines of ``progress.csv`` to resume with, and why the file on disk differs from the checkpoint's.

    A checkpoint keeps a copy of the file (:meth:`ProgressCSVOutputFormat.content`): a file cut,
    deleted, garbled or edited in its first ``rows`` rows is rewritten from it. The file may have
    gained columns after the checkpoint (SB3 rewrites it when a new key appears), so its rows are
    compared in the copy's columns. A checkpoint written before copies were kept only has the row
    count: then the file must still hold that many rows of UTF-8 text, and it is kept as it is.

    :param path: the run's ``progress.csv``
    :param rows: the data rows written before the checkpoint
    :param copy: the checkpoint's copy, ``None`` for an older checkpoint
    :return: the kept lines (``None``: cut the file on disk back to ``rows``) and the damage found
        (one phrase), ``None`` when the file matches
    :raises UsageError: for a damaged file and a checkpoint without a copy
    """
    damage: str | None = None
    try:
        lines = read_progress_lines(path) if path.exists() else None
    except UsageError:
        if copy is None:
            raise
        lines, damage = None, "is not UTF-8 text (garbled bytes)"
    else:
        damage = None if lines is not None else "is missing"
    if copy is None:
        n_rows = max(len(lines or []) - 1, 0)
        if n_rows < rows:
            raise UsageError(
                f"--resume: {str(path)!r} holds {n_rows} rows, {rows} at the checkpoint: rows were lost "
                "(truncated or deleted file); restore it or start a new run"
            )
        return None, None
    kept = copy.splitlines(keepends=True)
    if damage is None and lines is not None:
        expected, found = csv.DictReader(kept), csv.DictReader(lines)
        want, have = list(expected), list(found)
        columns = expected.fieldnames or []
        if len(have) < len(want):
            damage = f"holds {len(have)} rows, {len(want)} at the checkpoint (rows lost)"
        elif not set(columns) <= set(found.fieldnames or []) or any(
            {c: row.get(c) for c in columns} != old for row, old in zip(have, want)
        ):
            damage = f"differs from the checkpoint's copy in its first {len(want)} rows (garbled or edited)"
    return kept, damage


class MonitorWriter(ResultsWriter):
    """SB3's monitor file writer, with a full disk as one :class:`~sb3_drag.zoo.results.RunWriteError` line."""

    def write_row(self, epinfo: dict[str, float]) -> None:
        with write_errors(f"a row of {self.file_handler.name!r}", LOGS_KEPT):
            super().write_row(epinfo)


class ResumedTensorBoardOutputFormat(TensorBoardOutputFormat):
    """TensorBoard output that hides the events a crashed run wrote after its last checkpoint.

    :param folder: the event folder of the run
    :param purge_step: the checkpoint's step; earlier files' events at or after it are purged
    """

    def __init__(self, folder: str, purge_step: int) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=folder, purge_step=purge_step)
        self._is_closed = False


class SparseHumanOutputFormat(HumanOutputFormat):
    """SB3's console table at most once every ``every`` env steps (``progress.csv`` and TensorBoard keep every dump).

    SB3's off-policy algorithms dump their logs every 4 episodes: a table every 200 steps on a maze.

    :param every: env steps between two tables; 0 prints every dump
    """

    def __init__(self, every: int) -> None:
        super().__init__(sys.stdout)
        self.every = every
        self._next = 0

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]], step: int = 0) -> None:
        if step >= self._next:
            super().write(key_values, key_excluded, step)
            self._next = (step // self.every + 1) * self.every if self.every > 0 else 0


class ProgressLineCallback(BaseCallback):
    """One line every ``every`` env steps: the step, the speed so far and the time left (``train.py`` without ``-P``).

    :param end: the run's last step
    :param every: env steps between two lines
    """

    def __init__(self, end: int, every: int = CONSOLE_EVERY_STEPS) -> None:
        super().__init__()
        self.end, self.every = end, every

    def _on_training_start(self) -> None:
        self._start, self._start_step = time.perf_counter(), self.num_timesteps
        self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next = (self.num_timesteps // self.every + 1) * self.every
            rate = (self.num_timesteps - self._start_step) / max(time.perf_counter() - self._start, 1e-9)
            left = max(self.end - self.num_timesteps, 0) / max(rate, 1e-9)
            print(
                f"-- step {self.num_timesteps} of {self.end} ({100 * self.num_timesteps / self.end:.0f} %), "
                f"{rate:.1f} steps/s, about {_duration(left)} left",
                flush=True,
            )
        return True


def _duration(seconds: float) -> str:
    """``"42 min"``, ``"1.5 h"``, ``"30 s"``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.0f} min" if seconds < 90 * 60 else f"{seconds / 3600:.1f} h"


def build_logger(
    run_dir: Path,
    tensorboard_dir: str | None,
    verbose: int,
    keep_rows: int | None = None,
    purge_step: int | None = None,
    kept_lines: list[str] | None = None,
    console_every: int = CONSOLE_EVERY_STEPS,
) -> tuple[Logger, ProgressCSVOutputFormat]:
    """The run's SB3 logger: stdout (``verbose >= 1``), ``progress.csv``, and TensorBoard if asked.

    :param run_dir: the run folder
    :param tensorboard_dir: the TensorBoard event folder, ``None`` for none
    :param verbose: SB3 verbosity
    :param keep_rows: resuming: rows of ``progress.csv`` written before the checkpoint
    :param purge_step: resuming: the checkpoint's step
    :param kept_lines: resuming: the lines to continue from (:func:`progress_at_checkpoint`), instead
        of the file's first ``keep_rows`` rows
    :param console_every: env steps between two console tables (:class:`SparseHumanOutputFormat`); 0: every dump
    :return: the logger and its csv output (whose ``rows`` a checkpoint records)
    """
    progress = ProgressCSVOutputFormat(str(run_dir / "progress.csv"), keep_rows, kept_lines)
    formats: list[KVWriter] = [progress]
    if verbose >= 1:
        formats.insert(0, SparseHumanOutputFormat(console_every))
    if tensorboard_dir:
        os.makedirs(tensorboard_dir, exist_ok=True)
        tb = (
            TensorBoardOutputFormat(tensorboard_dir)
            if purge_step is None
            else ResumedTensorBoardOutputFormat(tensorboard_dir, purge_step)
        )
        formats.append(tb)
    return Logger(folder=str(run_dir), output_formats=formats), progress


def logger_state(logger: Logger) -> dict[str, dict[str, Any]]:
    """The values recorded since the logger's last dump (the row a checkpoint spans), to be
    written by the resumed run's first dump: a phase's stats, the diagnostics means and their
    counts, the last ``train/`` losses.

    :param logger: the run's SB3 logger
    """
    return {
        "name_to_value": dict(logger.name_to_value),
        "name_to_count": dict(logger.name_to_count),
        "name_to_excluded": dict(logger.name_to_excluded),
    }


def load_logger_state(logger: Logger, state: dict[str, dict[str, Any]] | None) -> None:
    """Put the pending values of :func:`logger_state` back into a fresh logger.

    :param logger: the resumed run's SB3 logger
    :param state: what :func:`logger_state` returned; ``None`` for a checkpoint written before it was kept
    """
    for name, values in (state or {}).items():
        getattr(logger, name).update(values)


def attach_monitor_file(
    monitor: VecMonitor, path: Path, env_id: str, resume_content: bytes | None = None, elapsed: float = 0.0
) -> None:
    """Give a ``VecMonitor`` built without a file its ``0.monitor.csv`` (rl-zoo's name).

    :param monitor: the VecMonitor of the training env
    :param path: the csv file
    :param env_id: the env id written in the csv header
    :param resume_content: resuming: the file as it was at the checkpoint (:func:`monitor_at_checkpoint`);
        it replaces the file atomically (rows after the checkpoint, episodes the resumed run
        replays, are dropped), and new rows are appended
    :param elapsed: resuming: the training time at the checkpoint, so that ``t`` continues
    """
    monitor.t_start = time.time() - elapsed
    if resume_content is None:
        monitor.results_writer = MonitorWriter(
            str(path), header={"t_start": monitor.t_start, "env_id": env_id}, extra_keys=MONITOR_INFO_KEYWORDS
        )
        return
    with atomic_path(path) as tmp:
        tmp.write_bytes(resume_content)
    monitor.results_writer = MonitorWriter(str(path), extra_keys=MONITOR_INFO_KEYWORDS, override_existing=False)


def monitor_at_checkpoint(path: Path, state: dict[str, Any]) -> tuple[bytes | None, str | None]:
    """What ``0.monitor.csv`` held at a checkpoint, and why the file on disk differs from it.

    A checkpoint keeps a copy of the file (:func:`monitor_state`): a file cut, deleted, garbled
    or edited before the checkpoint's last row is rewritten from it. A checkpoint written before
    copies were kept only has the file's size: then the file on disk must still hold that many
    bytes of UTF-8 text.

    :param path: the run's ``0.monitor.csv``
    :param state: the checkpoint's monitor state
    :return: the content to resume with (``None``: the run had no monitor file), and the damage
        found in the file on disk (one phrase), ``None`` when it matches
    :raises UsageError: for a damaged file and a checkpoint without a copy
    """
    offset, copy = state["offset"], state.get("content")
    if offset is None:
        return None, None
    try:
        with path.open("rb") as f:
            current = f.read(offset)
    except FileNotFoundError:
        current = None
    if copy is not None:
        if current == copy:
            return copy, None
        if current is None:
            return copy, "is missing"
        if len(current) < offset:
            return copy, f"holds {len(current)} bytes, {offset} at the checkpoint (rows lost)"
        return copy, f"differs from the checkpoint's copy in its first {offset} bytes (garbled or edited)"
    size = 0 if current is None else len(current)
    if current is None or size < offset:
        raise UsageError(
            f"--resume: {str(path)!r} holds {size} bytes, {offset} at the checkpoint: episodes were lost "
            "(truncated or deleted file); restore it or start a new run"
        )
    try:
        current.decode("utf-8")
    except UnicodeDecodeError as e:
        raise UsageError(f"--resume: {str(path)!r} is not UTF-8 text (garbled bytes); restore it or start a new run") from e
    return current, None


def monitor_state(monitor: VecMonitor) -> dict[str, Any]:
    """What a checkpoint keeps of the monitor: running episode sums, the file's size and content, training time.

    :param monitor: the training env's VecMonitor
    """
    writer = monitor.results_writer
    offset, content = None, None
    if writer is not None:
        writer.file_handler.flush()
        offset = writer.file_handler.tell()
        with open(writer.file_handler.name, "rb") as f:
            content = f.read(offset)
    return {
        "episode_returns": monitor.episode_returns.copy(),
        "episode_lengths": monitor.episode_lengths.copy(),
        "episode_count": monitor.episode_count,
        "offset": offset,
        "content": content,
        "elapsed": time.time() - monitor.t_start,
    }


def load_monitor_state(monitor: VecMonitor, state: dict[str, Any]) -> None:
    """Restore the running episode sums of :func:`monitor_state` (the file is handled by :func:`attach_monitor_file`).

    :param monitor: the training env's VecMonitor
    :param state: what :func:`monitor_state` returned
    """
    monitor.episode_returns = state["episode_returns"].copy()
    monitor.episode_lengths = state["episode_lengths"].copy()
    monitor.episode_count = int(state["episode_count"])

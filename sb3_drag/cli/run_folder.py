"""rl-zoo's run folder: ``<log_folder>/<algo>/<EnvName>_<id>/`` and the files that describe the run."""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from sb3_drag.checks import UsageError


def env_name(env_id: str) -> str:
    """rl-zoo's ``EnvironmentName``: the id without a ``module:`` prefix, ``/`` replaced by ``-``.

    :param env_id: a Gymnasium id, e.g. ``"sb3_drag/PixelMaze1-v0"`` -> ``"sb3_drag-PixelMaze1-v0"``
    """
    return env_id.split(":")[-1].replace("/", "-")


@dataclass(frozen=True)
class RunPaths:
    """Where everything of one run lives.

    :param run_dir: ``<log_folder>/<algo>/<EnvName>_<id>``
    :param env_name: ``EnvName``; the run's description files are in ``run_dir/EnvName/``
    """

    run_dir: Path
    env_name: str

    @property
    def meta_dir(self) -> Path:
        """``<run>/<EnvName>/`` holding ``config.yml``, ``args.yml`` and ``command.txt``."""
        return self.run_dir / self.env_name

    @property
    def config_file(self) -> Path:
        return self.meta_dir / "config.yml"

    @property
    def args_file(self) -> Path:
        return self.meta_dir / "args.yml"

    @property
    def command_file(self) -> Path:
        return self.meta_dir / "command.txt"

    @property
    def final_model(self) -> Path:
        """``<run>/<EnvName>.zip``: the model at the end of training."""
        return self.run_dir / f"{self.env_name}.zip"

    @property
    def representation_file(self) -> Path:
        return self.run_dir / "representation.pt"

    @property
    def replay_buffer_file(self) -> Path:
        return self.run_dir / "replay_buffer.pkl"

    @property
    def monitor_file(self) -> Path:
        """``<run>/0.monitor.csv``: one row per training episode (all envs)."""
        return self.run_dir / "0.monitor.csv"

    @property
    def checkpoints_dir(self) -> Path:
        return self.run_dir / "checkpoints"

    @property
    def run_id(self) -> int:
        return int(self.run_dir.name.rsplit("_", 1)[1])

    @classmethod
    def of_existing(cls, run_dir: str | Path) -> RunPaths:
        """The paths of an existing run folder (found through its ``<EnvName>/args.yml``).

        :raises UsageError: when the folder is missing or is not a ``train.py`` run folder
        """
        run_dir = Path(run_dir)
        if not run_dir.is_dir():
            raise UsageError(f"--resume: no such run folder {str(run_dir)!r}; give a folder like logs/td3/<EnvName>_1")
        candidates = sorted(p.parent.name for p in run_dir.glob("*/args.yml"))
        if len(candidates) != 1:
            raise UsageError(
                f"--resume: {str(run_dir)!r} is not a train.py run folder (expected one <EnvName>/args.yml inside, "
                f"found {len(candidates)})"
            )
        return cls(run_dir, candidates[0])


def next_run_dir(log_folder: str | Path, algo: str, name: str) -> Path:
    """``<log_folder>/<algo>/<name>_<latest id + 1>`` (rl-zoo's ``get_latest_run_id`` + 1); nothing is created.

    :param log_folder: the log root
    :param algo: the algorithm
    :param name: the ``EnvName``
    """
    root = Path(log_folder) / algo
    pattern = re.compile(rf"^{re.escape(name)}_(\d+)$")
    ids = [int(m.group(1)) for p in root.glob(f"{name}_*") if (m := pattern.match(p.name))] if root.is_dir() else []
    return root / f"{name}_{max(ids, default=0) + 1}"


def check_writable(folder: str | Path, flag: str) -> None:
    """Raise :class:`UsageError` unless ``folder`` exists as a writable directory or can be created.

    Nothing is created: the nearest existing ancestor is checked instead.

    :param folder: the log folder
    :param flag: the flag that gave it, for the error message
    """
    path = Path(folder).absolute()
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise UsageError(f"{flag}: {str(probe)!r} is a file, not a folder; choose another log folder")
    try:  # os.access says yes to root everywhere: create (and remove) a folder to know
        os.rmdir(tempfile.mkdtemp(prefix=".sb3_drag_probe_", dir=probe))
    except OSError as e:
        raise UsageError(f"{flag}: cannot write to {str(probe)!r} ({e.strerror or e}); choose a writable folder") from e


def create_run_dir(log_folder: str | Path, algo: str, name: str) -> RunPaths:
    """Create the next free run folder and its ``<EnvName>/`` subfolder (safe against concurrent runs).

    :param log_folder: the log root
    :param algo: the algorithm
    :param name: the ``EnvName``
    """
    while True:
        run_dir = next_run_dir(log_folder, algo, name)
        try:
            run_dir.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            continue
        paths = RunPaths(run_dir, name)
        paths.meta_dir.mkdir()
        return paths


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder, fsync, ``os.replace``.

    :param path: the file
    :param text: its new content
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_yaml(path: Path, data: dict[str, Any]) -> None:
    """Write a plain dict as sorted yml, atomically.

    :param path: the file
    :param data: plain values only (``yaml.safe_dump``)
    """
    write_text_atomic(path, yaml.safe_dump(data, sort_keys=True, default_flow_style=False))


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a yml file written by :func:`write_yaml` (a damaged file is a :class:`UsageError`).

    :param path: the file
    """
    try:
        with path.open() as f:
            data = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as e:
        raise UsageError(f"cannot read {str(path)!r}: {' '.join(str(e).split())}; the run folder is damaged") from e
    if not isinstance(data, dict):
        raise UsageError(f"{str(path)!r} does not hold a mapping; the run folder is damaged")
    return data


def append_command(paths: RunPaths, command: str) -> None:
    """Add one command line to ``command.txt`` (the first run and every resume).

    :param paths: the run
    :param command: the shell command
    """
    with paths.command_file.open("a") as f:
        f.write(command + "\n")

"""Run folders, read and written in one place: rl-zoo's ``<log_folder>/<algo>/<EnvName>_<id>/``.

The callbacks, ``train.py``, the sweeps, the plots and ``benchmarks/compare.py`` write and read
runs through this module. Every file is written atomically (:func:`sb3_drag.files.atomic_path`,
re-exported here): a crash leaves the old file or the new one, never half of one.
"""

from __future__ import annotations

import fcntl
import importlib
import os
import re
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import pandas as pd
import yaml

from sb3_drag import metrics
from sb3_drag.checks import UsageError
from sb3_drag.envs import PixelEnv, get_pixel_env
from sb3_drag.zoo.yml import check_bounded
from sb3_drag.files import (  # re-exported: the run writers and readers take the core's names from here
    EVALUATIONS_FILE as EVALUATIONS_FILE,
    REPRESENTATION_FILE as REPRESENTATION_FILE,
    RunWriteError as RunWriteError,
    atomic_path as atomic_path,
    write_errors as write_errors,
    write_text_atomic,
)

if TYPE_CHECKING:
    from sb3_drag.representation import Representation

#: SB3's csv log of the run, one row per log dump
PROGRESS_FILE = "progress.csv"
REPLAY_BUFFER_FILE = "replay_buffer.npz"
#: what ``--save-replay-buffer`` wrote before run folders held no pickle (refused when loaded)
OLD_REPLAY_BUFFER_FILE = "replay_buffer.pkl"
#: ``<run>/checkpoints/latest.yml``: the step of the last complete checkpoint
LATEST_CHECKPOINT = "latest.yml"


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
    def lock_file(self) -> Path:
        """``<run>/<EnvName>/train.lock``: the file of the one-writer lock (:class:`RunFolderLock`)."""
        return self.meta_dir / "train.lock"

    @property
    def final_model(self) -> Path:
        """``<run>/<EnvName>.zip``: the model at the end of training."""
        return self.run_dir / f"{self.env_name}.zip"

    @property
    def representation_file(self) -> Path:
        return self.run_dir / REPRESENTATION_FILE

    @property
    def replay_buffer_file(self) -> Path:
        return self.run_dir / REPLAY_BUFFER_FILE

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
            below = sorted({p.parent.parent for depth in ("*/*", "*/*/*") for p in run_dir.glob(f"{depth}/args.yml")})
            hint = (
                f"; the run folders below it: {', '.join(map(str, below[-3:]))}{' (the latest 3)' if len(below) > 3 else ''}"
                if below
                else ""
            )
            raise UsageError(
                f"--resume: {str(run_dir)!r} is not a train.py run folder (expected one <EnvName>/args.yml inside, "
                f"found {len(candidates)}){hint}"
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
    if not str(folder).strip():
        raise UsageError(f"{flag}: the folder is empty; give one, e.g. {flag.split('/')[0]} logs")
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


class RunFolderLock:
    """One writer per run folder: an exclusive OS lock (``flock``) on :attr:`RunPaths.lock_file`,
    held by one ``train.py`` process for its whole life. The OS releases it when the process
    ends, however it ends (SIGKILL too); nothing is written to take it.

    :param paths: the run folder
    """

    def __init__(self, paths: RunPaths) -> None:
        self.paths = paths
        self._fd: int | None = None

    def acquire(self) -> None:
        """Take the lock now, or fail at once.

        :raises UsageError: when another process holds it (named by its PID), or the folder is unwritable
        """
        path = self.paths.lock_file
        try:
            fd = os.open(path, os.O_RDONLY | os.O_CREAT, 0o644)  # an existing file is not modified
        except OSError as e:
            raise UsageError(f"cannot open {str(path)!r} ({e.strerror or e}); the run folder must be writable") from e
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _flock_holder(os.fstat(fd))
            os.close(fd)
            who = f"process {holder}" if holder is not None else "another process"
            raise UsageError(
                f"{str(self.paths.run_dir)!r} is in use by {who} (a train.py run or resume holds {path.name}); "
                "wait for it to end, or stop it, then resume"
            ) from None
        self._fd = fd

    def check_held(self) -> None:
        """Make sure the lock is still the folder's: a deleted or replaced lock file lets a second
        ``train.py`` lock a new one and write beside this one.

        :raises RunWriteError: when the lock file is gone or another file
        """
        if self._fd is None:
            return
        held = os.fstat(self._fd)
        try:
            current = os.stat(self.paths.lock_file)
        except FileNotFoundError:
            current = None
        if current is None or (current.st_dev, current.st_ino) != (held.st_dev, held.st_ino):
            raise RunWriteError(
                f"{str(self.paths.lock_file)!r} was deleted or replaced while this run wrote, so another train.py "
                "may be writing the folder too: stopping without writing; check that no other run uses it, then resume"
            )

    def release(self) -> None:
        """Release the lock (the file stays, so that no second process locks a new file beside it)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _flock_holder(stat: os.stat_result) -> int | None:
    """The PID holding a ``flock`` on the file of ``stat``, from Linux's ``/proc/locks`` (``None`` elsewhere)."""
    try:
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return None
    device = f"{os.major(stat.st_dev):02x}:{os.minor(stat.st_dev):02x}:{stat.st_ino}"
    for fields in (line.split() for line in lines):
        if len(fields) > 5 and fields[1] == "FLOCK" and fields[5] == device and fields[4].isdigit():
            return int(fields[4])
    return None


def write_yaml(path: Path, data: dict[str, Any]) -> None:
    """Write a plain dict as sorted yml, atomically.

    :param path: the file
    :param data: plain values only (``yaml.safe_dump``)
    """
    write_text_atomic(path, yaml.safe_dump(data, sort_keys=True, default_flow_style=False))


class _YamlLoader(yaml.SafeLoader):
    """Safe YAML loader that also reads rl-zoo's ``!!python/object/apply:collections.OrderedDict`` args."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.SequenceNode) -> dict[str, Any]:
    """``OrderedDict([[key, value], ...])`` as a plain dict: the node's only argument is the list of pairs."""
    return dict(loader.construct_sequence(node.value[0], deep=True))


_YamlLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def read_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a mapping written by :func:`write_yaml` or by rl-zoo (its ``OrderedDict`` dump), never running code.

    :param path: the file
    :raises UsageError: when it is unreadable or holds no mapping (the run folder is damaged)
    """
    try:
        with open(path) as f:
            data = yaml.load(f, Loader=_YamlLoader)  # noqa: S506 - a SafeLoader subclass
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as e:
        raise UsageError(f"cannot read {str(path)!r}: {' '.join(str(e).split())}; the run folder is damaged") from e
    if not isinstance(data, dict):
        raise UsageError(f"{str(path)!r} does not hold a mapping; the run folder is damaged")
    return check_bounded(data, repr(str(path)))


def append_command(paths: RunPaths, command: str) -> None:
    """Add one command line to ``command.txt`` (the first run and every resume).

    :param paths: the run
    :param command: the shell command
    """
    with paths.command_file.open("a") as f:
        f.write(command + "\n")


def checkpoint_folders(checkpoints_dir: Path) -> list[Path]:
    """The ``step_*`` checkpoint folders of a run (written by ``train.py``), newest first."""
    if not checkpoints_dir.is_dir():
        return []
    return sorted((p for p in checkpoints_dir.glob("step_*") if p.is_dir()), key=lambda p: p.name, reverse=True)


def latest_checkpoint_step(checkpoints_dir: Path) -> int | None:
    """The step of the latest complete checkpoint, ``None`` if there is none.

    :param checkpoints_dir: ``<run>/checkpoints``
    """
    pointer = checkpoints_dir / LATEST_CHECKPOINT
    try:
        return int(read_yaml(pointer)["step"]) if pointer.is_file() else None
    except Exception:  # a damaged pointer: the folders still tell
        folders = checkpoint_folders(checkpoints_dir)
        return int(folders[0].name.split("_")[1]) if folders else None


#: what a run is, from its ``args.yml`` (train.py) or its ``evaluations.npz`` (the Python API)
RUN_KEYS = ("method", "env", "seed")


@dataclass
class Run:
    """One training run read from its rl-zoo folder.

    :param path: the run folder ``<log_folder>/<algo>/<EnvName>_<id>``
    :param args: its ``args.yml``
    :param timesteps: evaluation steps (E,)
    :param successes: per-goal success at each evaluation (E, K)
    :param goal_states: the K evaluation goal states (K, state_dim)
    """

    path: Path
    args: dict[str, Any]
    timesteps: np.ndarray
    successes: np.ndarray
    goal_states: np.ndarray
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_folder(cls, path: str | os.PathLike[str]) -> Run:
        """Load a run folder: ``evaluations.npz``, and train.py's ``args.yml`` in it or one level below when there is one.

        Without ``args.yml`` (a run of the Python API) the env, method and seed are those
        :class:`~sb3_drag.CoverageEvalCallback` wrote into ``evaluations.npz``.

        :param path: the run folder
        """
        path = Path(path)
        evaluations = path / EVALUATIONS_FILE
        if not evaluations.is_file():
            raise FileNotFoundError(
                f"{path} is not a run folder: it needs {EVALUATIONS_FILE} (written by sb3_drag.CoverageEvalCallback)"
            )
        candidates = sorted([*path.glob("args.yml"), *path.glob("*/args.yml")])
        with np.load(evaluations) as data:
            args = read_yaml(candidates[0]) if candidates else {k: data[k].item() for k in RUN_KEYS if k in data.files}
            where = str(candidates[0]) if candidates else f"{evaluations} (no args.yml beside it)"
            for key in RUN_KEYS:
                if key not in args:
                    raise ValueError(
                        f"{where} has no {key!r} entry; write it with sb3_drag's train.py or CoverageEvalCallback"
                    )
            missing = {"timesteps", "successes", "goal_states"} - set(data.files)
            if missing:
                raise ValueError(f"{evaluations} lacks {sorted(missing)}; write it with sb3_drag.CoverageEvalCallback")
            timesteps, successes, goal_states = data["timesteps"], data["successes"], data["goal_states"]
        if successes.ndim != 2 or successes.shape != (len(timesteps), len(goal_states)):
            raise ValueError(
                f"{evaluations}: successes must have shape (n_evals, n_goals) = ({len(timesteps)}, {len(goal_states)}), "
                f"got {successes.shape}"
            )
        return cls(path, args, np.asarray(timesteps), np.asarray(successes, dtype=np.float64), np.asarray(goal_states))

    @property
    def method(self) -> str:
        """``rig``, ``skewfit`` or ``drag``."""
        return str(self.args["method"])

    @property
    def env_id(self) -> str:
        """The gym id the run trained on."""
        return str(self.args["env"])

    @property
    def seed(self) -> int:
        """The run's seed."""
        return int(self.args["seed"])

    @property
    def coverage(self) -> np.ndarray:
        """Success coverage at each evaluation (E,)."""
        return np.array([metrics.success_coverage(s) for s in self.successes])

    @property
    def final_coverage(self) -> float:
        """Success coverage at the last evaluation (nan when there was none)."""
        return float(self.coverage[-1]) if len(self.timesteps) else float("nan")

    @property
    def progress(self) -> pd.DataFrame:
        """The run's ``progress.csv`` (SB3's csv log); empty when the run wrote none."""
        if "progress" not in self._cache:
            path = self.path / PROGRESS_FILE
            self._cache["progress"] = pd.read_csv(path) if path.is_file() and path.stat().st_size else pd.DataFrame()
        return self._cache["progress"]

    def logged(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """The env steps at which ``key`` was logged in ``progress.csv``, and its values there.

        A row without a step (the evaluation rows of runs from before the evaluation logged
        ``time/total_timesteps``) gets the step of the row after it.

        :param key: a logger key, e.g. ``eval/trustworthiness_states``
        :return: steps (n,) and values (n,); empty when the key was never logged
        """
        log = self.progress
        if key not in log or "time/total_timesteps" not in log:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        steps = log["time/total_timesteps"].bfill().ffill()
        logged = log[key].notna() & steps.notna()
        return steps[logged].to_numpy(np.int64), log.loc[logged, key].to_numpy(np.float64)

    @property
    def eval_wall_times(self) -> np.ndarray:
        """Training wall time (s) at each evaluation (E,), interpolated from ``progress.csv``.

        SB3 logs ``time/time_elapsed`` from the start of ``learn()``, so the process start-up is
        not counted; a resumed run's clock restarts at 0 and is added to the time before it.
        NaN when the run logged no time.
        """
        steps, elapsed = self.logged("time/time_elapsed")
        if len(steps) == 0:
            return np.full(len(self.timesteps), np.nan)
        gained = np.diff(elapsed, prepend=0.0)
        restarted = gained < 0
        gained[restarted] = elapsed[restarted]  # a resume: the clock counts from 0 again
        return np.interp(self.timesteps, steps, np.cumsum(gained))

    def evaluation_share(self, index: int) -> float:
        """The evaluations' share of the run's wall time up to evaluation ``index`` (nan: not logged).

        The evaluations' wall seconds (``eval/time``) up to that step over the training wall time to
        it plus the last evaluation, which SB3's clock has not counted yet.
        """
        steps, seconds = self.logged("eval/time")
        spent = seconds[steps <= self.timesteps[index]]
        if len(spent) != index + 1:
            return float("nan")
        return float(spent.sum() / (self.eval_wall_times[index] + spent[-1]))

    def coverage_at_time(self, seconds: float) -> float:
        """Success coverage of the last evaluation done within ``seconds`` of training (nan if none).

        A run that ended sooner keeps its final coverage.

        :param seconds: training wall time
        """
        done = self.eval_wall_times <= seconds
        return float(self.coverage[done][-1]) if done.any() else float("nan")

    @property
    def representation(self) -> Representation:
        """The final representation, loaded from ``representation.pt`` on the CPU."""
        if "representation" not in self._cache:
            path = self.path / REPRESENTATION_FILE
            if not path.is_file():
                raise FileNotFoundError(
                    f"{path} not found: the run saved no representation (RepresentationCallback save_path)"
                )
            from sb3_drag.representation import Representation  # lazy: only loading a representation needs torch

            self._cache["representation"] = Representation.load(path)
        return self._cache["representation"]

    @property
    def has_env(self) -> bool:
        """Whether the run's env id is registered (after importing its ``--gym-packages``), so that :attr:`pixel_env` works."""
        try:
            for module in self.args.get("gym_packages") or ():
                importlib.import_module(module)
        except ImportError:
            return False
        return self.env_id in gym.registry

    @property
    def pixel_env(self) -> PixelEnv:
        """The run's env, re-created from ``args.yml`` (``env``, ``env_kwargs``) or the id in ``evaluations.npz``."""
        if "pixel_env" not in self._cache:
            env = gym.make(self.env_id, **(self.args.get("env_kwargs") or {}))
            self._cache["pixel_env"] = get_pixel_env(env)
        return self._cache["pixel_env"]

    @property
    def goal_frames(self) -> np.ndarray:
        """The evaluation goals rendered by the run's env, uint8 (K, H, W, 3)."""
        if "goal_frames" not in self._cache:
            frames = self.pixel_env.render_states(self.goal_states)
            expected = tuple(self.representation.image_shape)
            if tuple(frames.shape[1:]) != expected:
                raise ValueError(
                    f"{self.path}: the env renders {frames.shape[1:]} frames but the representation takes {expected}; "
                    f"args.yml env_kwargs must give the image size used in training"
                )
            self._cache["goal_frames"] = frames
        return self._cache["goal_frames"]


def find_runs(log_dirs: Iterable[str | os.PathLike[str]]) -> list[Run]:
    """Every run folder (one holding ``evaluations.npz``) under the given folders, sorted by path.

    :param log_dirs: rl-zoo log folders, algo folders or run folders
    :return: the runs
    """
    folders: set[Path] = set()
    for log_dir in log_dirs:
        log_dir = Path(log_dir)
        if not log_dir.is_dir():
            raise FileNotFoundError(f"log folder {log_dir} does not exist")
        folders.update(p.parent for p in log_dir.rglob(EVALUATIONS_FILE))
    runs = [Run.from_folder(folder) for folder in sorted(folders)]
    if not runs:
        raise FileNotFoundError(
            f"no {EVALUATIONS_FILE} under {[str(d) for d in log_dirs]}: train with an eval frequency first"
        )
    return runs

"""The command line of ``train.py``: rl-zoo's flag names and defaults, plus ``--method`` and ``--resume``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import typing
from dataclasses import dataclass, field
from typing import Any, NoReturn

from sb3_drag.checks import UsageError, check_choice
from sb3_drag.zoo.config import ALGO_CLASSES, ExperimentConfig
from sb3_drag.representation import methods
from sb3_drag.zoo.yml import get_dotted, parse_key_values

ALGOS = tuple(ALGO_CLASSES)
#: SB3 / sb3-contrib algorithms that learn on-policy, from rollouts without a replay buffer
ON_POLICY_ALGOS = ("a2c", "ppo", "recurrentppo", "trpo")
DEFAULT_ENV = "sb3_drag/PixelMaze1-v0"
#: flags that count something, so that 0 or less is a mistake (named by its flag, not its yml key)
_COUNT_FLAGS = ("n_timesteps", "n_envs", "eval_episodes", "n_eval_envs")
#: flags that set a config key: the same dotted keys as ``-params`` (applied after it)
FLAG_KEYS = {
    "n_timesteps": "n_timesteps",
    "n_envs": "n_envs",
    "eval_freq": "evaluation.eval_freq",
    "eval_episodes": "evaluation.n_goals",
    "n_eval_envs": "evaluation.n_eval_envs",
}


def _flag(names: str, help: str, default: Any = None, **options: Any) -> Any:
    """A :class:`RunArgs` field that is a ``train.py`` flag: its names, ``--help`` text and argparse options."""
    metadata = {"names": names.split(), "help": help, "options": options}
    if isinstance(default, (dict, list)):
        return field(default_factory=type(default), metadata=metadata)
    return field(default=default, metadata=metadata)


@dataclass
class RunArgs:
    """The parsed command line: one field per flag, its ``--help`` text in the field's metadata.

    ``None`` means "not given: use the yml value". ``given`` holds the fields given explicitly.
    """

    algo: str = _flag("--algo", "RL algorithm: " + ", ".join(ALGOS), "td3")
    method: str = _flag("--method", "representation method: " + ", ".join(methods()), "drag")
    env: str = _flag("--env", "Gymnasium id of a pixel env", DEFAULT_ENV)
    n_timesteps: int | None = _flag(
        "-n --n-timesteps", "total env steps (default: the yml's n_timesteps); with --resume, the run's new total"
    )
    seed: int = _flag("--seed", "random seed, -1 draws one (written to args.yml)", -1)
    log_folder: str = _flag("-f --log-folder", "log root: <folder>/<algo>/<EnvName>_<id>", "logs")
    eval_freq: int | None = _flag(
        "--eval-freq", "env steps between coverage evaluations (all envs counted), <0 disables (default: yml)"
    )
    eval_episodes: int | None = _flag("--eval-episodes", "number of coverage goals per evaluation (default: yml)")
    n_eval_envs: int | None = _flag("--n-eval-envs", "evaluation envs run side by side, no effect on results (default: yml)")
    save_freq: int = _flag("--save-freq", "env steps between checkpoints (all envs counted); <= 0: only on SIGINT/SIGTERM", -1)
    save_replay_buffer: bool = _flag(
        "--save-replay-buffer", "also write replay_buffer.npz at the end", False, action="store_true"
    )
    hyperparams: dict[str, Any] = _flag(
        "-params --hyperparams",
        "override yml keys, e.g. learning_rate:1e-3 representation.lam:10 (given twice: merged in order)",
        {},
        nargs="+",
        action="extend",
        metavar="KEY:VALUE",
    )
    conf_file: str | None = _flag("-conf --conf-file", "yml hyperparameter file (default: zoo_configs/<algo>.yml)")
    env_kwargs: dict[str, Any] = _flag(
        "--env-kwargs",
        "override the yml's env_kwargs (given twice: merged in order)",
        {},
        nargs="+",
        action="extend",
        metavar="KEY:VALUE",
    )
    n_envs: int | None = _flag("--n-envs", "number of training envs (default: yml, else 1)")
    device: str = _flag("--device", "torch device of the model and the representation (cpu, cuda, auto)", "auto")
    tensorboard_log: str = _flag("-tb --tensorboard-log", "tensorboard log root, '' for none", "")
    progress: bool = _flag("-P --progress", "show a progress bar (tqdm + rich)", False, action="store_true")
    trained_agent: str | None = _flag(
        "-i --trained-agent",
        "model .zip to continue training in a new run (loads representation.pt and replay_buffer.npz beside it)",
    )
    resume: str | None = _flag(
        "--resume",
        "continue the run in RUN_DIR from its last checkpoint, in the same folder (logs are appended)",
        metavar="RUN_DIR",
    )
    verbose: int = _flag("--verbose", "0 quiet, 1 info, 2 debug", 1)
    log_interval: int = _flag(
        "--log-interval",
        "episodes between log dumps, each with SB3's console table; -1: the algorithm's default (4 episodes) "
        "in progress.csv, a console table every ~5000 steps",
        -1,
    )
    num_threads: int = _flag(
        "--num-threads", "torch threads of the agent (env steps, encoding, gradient updates), -1: one", -1
    )
    #: one phase thread by default: 2 were 1.2x faster alone but 1.9x slower beside one busy process
    #: on 2 cores (``benchmarks/results/throughput.md``)
    phase_threads: int = _flag(
        "--phase-threads", "torch threads of the representation phases, -1: as --num-threads; more only on an idle machine", -1
    )
    gym_packages: list[str] = _flag(
        "--gym-packages", "modules to import to register more env ids", [], nargs="+", metavar="MODULE"
    )
    given: frozenset[str] = frozenset()

    def thread_counts(self) -> tuple[int, int]:
        """(agent threads, phase threads) with the ``-1`` defaults resolved on this machine."""
        agent = self.num_threads if self.num_threads > 0 else 1
        return agent, self.phase_threads if self.phase_threads > 0 else agent

    def overrides(self) -> dict[str, Any]:
        """The command line's changes to the yml section as dotted keys: ``-params``, then the flags
        of :data:`FLAG_KEYS`, then ``--env-kwargs``."""
        flags = {key: getattr(self, flag) for flag, key in FLAG_KEYS.items() if getattr(self, flag) is not None}
        return {**self.hyperparams, **flags, **{f"env_kwargs.{key}": value for key, value in self.env_kwargs.items()}}

    def resolved(self, config: ExperimentConfig, **changes: Any) -> RunArgs:
        """A copy whose config flags hold the run's values (what ``args.yml`` records).

        :param config: the run's configuration
        :param changes: further fields to set (``seed``, ``conf_file``)
        """
        section = config.to_section()
        flags = {flag: get_dotted(section, key) for flag, key in FLAG_KEYS.items()}
        return dataclasses.replace(self, env_kwargs=config.pixel_env_kwargs, **flags, **changes)

    def to_yaml_dict(self) -> dict[str, Any]:
        """Plain values for ``args.yml`` (``given`` left out)."""
        return {key: value for key, value in dataclasses.asdict(self).items() if key != "given"}


def check_algo(algo: str) -> None:
    """Raise :class:`UsageError` unless ``algo`` is one of :data:`ALGOS`; an on-policy one is told why."""
    if algo.lower() in ON_POLICY_ALGOS:
        raise UsageError(
            f"--algo {algo}: sb3_drag needs an off-policy algorithm, as its methods live in a replay buffer "
            f"(DRAGBuffer relabels goals and keeps the frames the VAE trains on) and {algo} learns from rollouts "
            f"without one; use one of {', '.join(ALGOS)}"
        )
    check_choice("--algo", algo, ALGOS)


class _OneLineParser(argparse.ArgumentParser):
    """``ArgumentParser`` whose errors are one line on stderr (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see python train.py --help)")


_EPILOG = """examples:
  python train.py --algo td3 --method drag                  # cpu scale (zoo_configs/td3.yml), about 1 h on 2 cores
  python train.py --algo tqc --method drag --device cuda    # paper scale (zoo_configs/tqc.yml)
  python train.py --method skewfit --seed 3 -params representation.alpha:-0.5 learning_rate:3e-4
  python train.py --method rig -f logs/rig --save-freq 10000   # checkpoints; kill it any time, then:
  python train.py --resume logs/rig/td3/sb3_drag-PixelMaze1-v0_1

bad input exits with status 2 and one line on stderr, before anything is written;
SIGINT/SIGTERM write a checkpoint and exit with status 0. More: docs/command-line.md
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``train.py`` argument parser, from the fields of :class:`RunArgs`; defaults are applied by :func:`parse_args`."""
    p = _OneLineParser(
        prog="train.py",
        description="Train a visual goal-conditioned agent (RIG, Skew-Fit or DRAG) with rl-zoo style flags.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        argument_default=None,
    )
    hints = typing.get_type_hints(RunArgs)
    for f in dataclasses.fields(RunArgs):
        if not f.metadata:
            continue
        options = dict(f.metadata["options"])
        if "action" not in options and "nargs" not in options:
            options["type"] = next(t for t in (int, str) if t in (hints[f.name], *typing.get_args(hints[f.name])))
        shown = f.default not in (None, False, dataclasses.MISSING)
        p.add_argument(
            *f.metadata["names"], help=f.metadata["help"] + (f" (default: {f.default!r})" if shown else ""), **options
        )
    return p


def _note_repeated_keys(parsed: dict[str, Any], namespace: argparse.Namespace, field_name: str, flag: str) -> None:
    """One line on stderr for each key given more than once to ``flag`` (the last value is used)."""
    keys = [item.partition(":")[0].strip() for item in getattr(namespace, field_name) or []]
    for key in sorted({k for k in keys if keys.count(k) > 1}):
        print(
            f"train.py: note: {flag} {key} is given {keys.count(key)} times; the last value, {parsed[key]!r}, is used",
            file=sys.stderr,
        )


def parse_args(argv: list[str] | None) -> RunArgs:
    """Parse and check the command line.

    :param argv: the arguments (``None``: ``sys.argv[1:]``)
    :raises UsageError: for an unknown flag or value, a malformed ``key:value`` or conflicting flags
    """
    namespace = build_parser().parse_args(argv)
    given = {k for k, v in vars(namespace).items() if v is not None and v is not False}
    values: dict[str, Any] = {k: v for k, v in vars(namespace).items() if k in given}
    for key, flag in (("hyperparams", "-params"), ("env_kwargs", "--env-kwargs")):
        values[key] = parse_key_values(values.get(key, []), flag)
        _note_repeated_keys(values.get(key, {}), namespace, key, flag)
        if not values[key]:
            given.discard(key)
    args = RunArgs(**values, given=frozenset(given))
    check_algo(args.algo)
    check_choice("--method", args.method, methods())
    if args.resume is not None and args.trained_agent is not None:
        raise UsageError("--resume and -i/--trained-agent exclude each other: --resume continues a run, -i starts a new one")
    if args.seed < -1:
        raise UsageError(f"--seed must be >= 0, or -1 to draw one, got {args.seed}")
    for flag in ("num_threads", "phase_threads", "log_interval"):
        value = getattr(args, flag)
        if value == 0 or value < -1:
            raise UsageError(f"--{flag.replace('_', '-')} must be -1 (the default) or >= 1, got {value}")
    for f in dataclasses.fields(RunArgs):
        value = getattr(args, f.name)
        if f.name in _COUNT_FLAGS and value is not None and value < 1:
            raise UsageError(f"{'/'.join(f.metadata['names'])} must be >= 1, got {value}")
    return args

"""The command line of ``train.py``: rl-zoo's flag names and defaults, plus ``--method`` and ``--resume``."""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass, field
from typing import Any, NoReturn

from sb3_drag.checks import UsageError, check_choice
from sb3_drag.config import ALGO_CLASSES, ExperimentConfig
from sb3_drag.representation import METHODS
from sb3_drag.yml import get_dotted, parse_key_values

ALGOS = tuple(ALGO_CLASSES)
DEFAULT_ENV = "sb3_drag/PixelMaze1-v0"
#: flags that set a config key: the same dotted keys as ``-params`` (applied after it)
FLAG_KEYS = {
    "n_timesteps": "n_timesteps",
    "n_envs": "n_envs",
    "eval_freq": "evaluation.eval_freq",
    "eval_episodes": "evaluation.n_goals",
    "n_eval_envs": "evaluation.n_eval_envs",
}


@dataclass
class RunArgs:
    """The parsed command line. ``None`` means "not given: use the yml value" where noted.

    :param algo: RL algorithm (``td3``, ``sac``, ``tqc``)
    :param method: representation-learning method (``rig``, ``skewfit``, ``drag``)
    :param env: Gymnasium id of a pixel env
    :param n_timesteps: total env steps; ``None``: the yml's ``n_timesteps``
    :param seed: seed of everything; ``-1`` draws one (written to ``args.yml``)
    :param log_folder: root of the log tree ``<log_folder>/<algo>/<EnvName>_<id>``
    :param eval_freq: env steps between coverage evaluations; ``None``: yml; ``< 0`` disables
    :param eval_episodes: number of coverage goals; ``None``: yml
    :param n_eval_envs: evaluation envs run side by side; ``None``: yml
    :param save_freq: env steps between checkpoints; ``<= 0`` disables periodic checkpoints
    :param save_replay_buffer: also write ``replay_buffer.pkl`` at the end
    :param hyperparams: ``-params`` overrides, dotted keys allowed
    :param conf_file: yml file; ``None``: ``zoo_configs/<algo>.yml``
    :param env_kwargs: overrides of the yml's ``env_kwargs``
    :param n_envs: number of training envs; ``None``: yml
    :param device: torch device of the model and the representation
    :param tensorboard_log: tensorboard root, ``""`` for none
    :param progress: show a progress bar
    :param trained_agent: ``.zip`` of a model to continue training in a new run
    :param resume: run folder to resume
    :param verbose: 0 quiet, 1 info, 2 debug
    :param log_interval: episodes between log dumps; ``-1``: the algorithm's default
    :param num_threads: torch threads of the agent (env steps, encoding, gradient updates);
        ``-1``: one (:mod:`sb3_drag.threads`)
    :param phase_threads: torch threads of the representation phases; ``-1``: as ``num_threads``
        (one by default: 2 phase threads were 1.2x faster alone but 1.9x slower beside one busy
        process on 2 cores, ``benchmarks/results/throughput.md``)
    :param gym_packages: modules to import so they register their env ids
    :param given: the destinations given explicitly on the command line
    """

    algo: str = "td3"
    method: str = "drag"
    env: str = DEFAULT_ENV
    n_timesteps: int | None = None
    seed: int = -1
    log_folder: str = "logs"
    eval_freq: int | None = None
    eval_episodes: int | None = None
    n_eval_envs: int | None = None
    save_freq: int = -1
    save_replay_buffer: bool = False
    hyperparams: dict[str, Any] = field(default_factory=dict)
    conf_file: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    n_envs: int | None = None
    device: str = "auto"
    tensorboard_log: str = ""
    progress: bool = False
    trained_agent: str | None = None
    resume: str | None = None
    verbose: int = 1
    log_interval: int = -1
    num_threads: int = -1
    phase_threads: int = -1
    gym_packages: list[str] = field(default_factory=list)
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
        values = dataclasses.asdict(self)
        values.pop("given")
        return values


class _OneLineParser(argparse.ArgumentParser):
    """``ArgumentParser`` whose errors are one line on stderr (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see python train.py --help)")


_EPILOG = """examples:
  python train.py --algo td3 --method drag                  # cpu scale (zoo_configs/td3.yml), < 1 h on 2 cores
  python train.py --algo tqc --method drag --device cuda    # paper scale (zoo_configs/tqc.yml)
  python train.py --method skewfit --seed 3 -params representation.alpha:-0.5 learning_rate:3e-4
  python train.py --method rig -f logs/rig --save-freq 10000   # checkpoints; kill it any time, then:
  python train.py --resume logs/rig/td3/sb3_drag-PixelMaze1-v0_1

bad input exits with status 2 and one line on stderr, before anything is written;
SIGINT/SIGTERM write a checkpoint and exit with status 0. More: docs/command-line.md
"""


def _default(value: Any) -> str:
    return f" (default: {value})"


def build_parser() -> argparse.ArgumentParser:
    """The ``train.py`` argument parser; defaults are applied by :func:`parse_args`."""
    p = _OneLineParser(
        prog="train.py",
        description="Train a visual goal-conditioned agent (RIG, Skew-Fit or DRAG) with rl-zoo style flags.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        argument_default=None,
    )
    p.add_argument("--algo", type=str, help="RL algorithm: " + ", ".join(ALGOS) + _default("td3"))
    p.add_argument("--method", type=str, help="representation method: " + ", ".join(METHODS) + _default("drag"))
    p.add_argument("--env", type=str, help="Gymnasium id of a pixel env" + _default(DEFAULT_ENV))
    p.add_argument("-n", "--n-timesteps", type=int, help="total env steps (default: the yml's n_timesteps); with --resume, the run's new total")
    p.add_argument("--seed", type=int, help="random seed, -1 draws one" + _default(-1))
    p.add_argument("-f", "--log-folder", type=str, help="log root: <folder>/<algo>/<EnvName>_<id>" + _default("logs"))
    p.add_argument("--eval-freq", type=int, help="env steps between coverage evaluations (all envs counted), <0 disables (default: yml)")
    p.add_argument("--eval-episodes", type=int, help="number of coverage goals per evaluation (default: yml)")
    p.add_argument("--n-eval-envs", type=int, help="evaluation envs run side by side, no effect on results (default: yml)")
    p.add_argument("--save-freq", type=int, help="env steps between checkpoints (all envs counted); -1: only on SIGINT/SIGTERM" + _default(-1))
    p.add_argument("--save-replay-buffer", action="store_true", help="also write replay_buffer.pkl at the end")
    p.add_argument("-params", "--hyperparams", nargs="+", metavar="KEY:VALUE", help="override yml keys, e.g. learning_rate:1e-3 representation.lam:10")
    p.add_argument("-conf", "--conf-file", type=str, help="yml hyperparameter file (default: zoo_configs/<algo>.yml)")
    p.add_argument("--env-kwargs", nargs="+", metavar="KEY:VALUE", help="override the yml's env_kwargs, e.g. image_size:48")
    p.add_argument("--n-envs", type=int, help="number of training envs (default: yml, else 1)")
    p.add_argument("--device", type=str, help="torch device (cpu, cuda, auto)" + _default("auto"))
    p.add_argument("-tb", "--tensorboard-log", type=str, help="tensorboard log root, '' for none" + _default("''"))
    p.add_argument("-P", "--progress", action="store_true", help="show a progress bar (tqdm + rich)")
    p.add_argument("-i", "--trained-agent", type=str, help="model .zip to continue training in a new run (loads representation.pt and replay_buffer.pkl beside it)")
    p.add_argument("--resume", type=str, metavar="RUN_DIR", help="continue the run in RUN_DIR from its last checkpoint, in the same folder (logs are appended)")
    p.add_argument("--verbose", type=int, help="0 quiet, 1 info, 2 debug" + _default(1))
    p.add_argument("--log-interval", type=int, help="episodes between log dumps, -1 the algorithm's default" + _default(-1))
    p.add_argument("--num-threads", type=int, help="torch threads of the agent, -1: one" + _default(-1))
    p.add_argument("--phase-threads", type=int, help="torch threads of the representation phases, -1: as --num-threads; more only on an idle machine" + _default(-1))
    p.add_argument("--gym-packages", nargs="+", metavar="MODULE", help="modules to import to register more env ids")
    return p


def parse_args(argv: list[str] | None) -> RunArgs:
    """Parse and check the command line.

    :param argv: the arguments (``None``: ``sys.argv[1:]``)
    :raises UsageError: for an unknown flag or value, a malformed ``key:value`` or conflicting flags
    """
    namespace = build_parser().parse_args(argv)
    given = {k for k, v in vars(namespace).items() if v is not None and v is not False}
    values: dict[str, Any] = {k: v for k, v in vars(namespace).items() if k in given}
    values["hyperparams"] = parse_key_values(values.get("hyperparams", []), "-params")
    values["env_kwargs"] = parse_key_values(values.get("env_kwargs", []), "--env-kwargs")
    for key in ("hyperparams", "env_kwargs"):
        if not values[key]:
            given.discard(key)
    args = RunArgs(**values, given=frozenset(given))
    check_choice("--algo", args.algo, ALGOS)
    check_choice("--method", args.method, METHODS)
    if args.resume is not None and args.trained_agent is not None:
        raise UsageError("--resume and -i/--trained-agent exclude each other: --resume continues a run, -i starts a new one")
    if args.n_timesteps is not None and args.n_timesteps <= 0:
        raise UsageError(f"-n/--n-timesteps must be > 0, got {args.n_timesteps}")
    if args.n_envs is not None and args.n_envs < 1:
        raise UsageError(f"--n-envs must be >= 1, got {args.n_envs}")
    if args.seed < -1:
        raise UsageError(f"--seed must be >= 0, or -1 to draw one, got {args.seed}")
    for flag in ("num_threads", "phase_threads"):
        value = getattr(args, flag)
        if value == 0 or value < -1:
            raise UsageError(f"--{flag.replace('_', '-')} must be -1 (the default) or >= 1, got {value}")
    return args

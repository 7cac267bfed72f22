"""A sweep file: envs x variants (method + hyperparameters) x algos x seeds, expanded into trials.

A sweep file is a yml mapping (see ``docs/sweeps.md`` and ``sweeps/*.yml``)::

    name: lambda                      # default: the file name without .yml
    out: sweep_results/lambda         # default: sweep_results/<name>
    algos: tqc                        # one algo or a list
    envs: [sb3_drag/PixelMaze1-v0]
    seeds: 6                          # n -> 0..n-1, or a list of seeds
    methods: [drag]                   # every method gets every point of `grid`
    grid: {representation.lam: [1, 10, 100]}
    variants:                         # further (method, hyperparameters) pairs, e.g. λ = ∞ = RIG
      - {name: rig_laminf, method: rig}
    n_timesteps: 4000000              # default: the yml's n_timesteps
    conf_file: zoo_configs/tqc.yml    # default: zoo_configs/<algo>.yml

Each trial is one ``train.py`` run with its rl-zoo log folder
``OUT/runs/<variant>/<algo>/<EnvName>_<id>/`` (the layout of ``benchmarks/compare.py``).
Every (variant, env, algo) is checked by the very code ``train.py`` runs before anything is
launched, so a typo or an invalid value (``lam: .inf`` with DRAG) fails at once.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from sb3_drag.checks import UsageError, check_choice, check_keys, coerce, user_errors
from sb3_drag.zoo.cli.arguments import ALGOS, parse_args
from sb3_drag.zoo.cli.main import load_run_config
from sb3_drag.representation import methods as registered_methods
from sb3_drag.zoo.results import env_name
from sb3_drag.zoo.yml import load_yaml

#: flags a trial's train.py command gets from the sweep (``train_args`` may not repeat them)
SWEEP_FLAGS = (
    "--algo", "--method", "--env", "--seed", "-f", "--log-folder", "-n", "--n-timesteps", "--eval-freq",
    "--eval-episodes", "--save-freq", "-params", "--hyperparams", "-conf", "--conf-file", "--env-kwargs",
    "--resume", "-i", "--trained-agent", "--device", "--num-threads", "--gym-packages", "--verbose",
)  # fmt: skip
#: characters kept in a variant's folder name (others become ``-``)
_NAME_CHARS = re.compile(r"[^A-Za-z0-9._=+-]")


def format_value(value: Any) -> str:
    """A ``-params``/``--env-kwargs`` value as train.py reads it back (yml flow style).

    ``0.05`` -> ``"0.05"``, ``float("inf")`` -> ``".inf"``, ``[16, 32]`` -> ``"[16, 32]"``.

    :param value: a yml scalar, list or mapping
    """
    text = yaml.safe_dump(value, default_flow_style=True, width=1_000_000)
    return text.removesuffix("\n...\n").strip()


def _key_values(mapping: dict[str, Any]) -> list[str]:
    return [f"{key}:{format_value(value)}" for key, value in mapping.items()]


@dataclass(frozen=True)
class Variant:
    """One setting compared in a sweep: a representation method and its hyperparameters.

    :param name: its folder under ``OUT/runs/`` and its label in the report
    :param method: ``rig``, ``skewfit`` or ``drag``
    :param hyperparams: train.py ``-params`` overrides (dotted keys, e.g. ``representation.lam``)
    """

    name: str
    method: str
    hyperparams: dict[str, Any] = field(default_factory=dict)

    @staticmethod
    def default_name(method: str, hyperparams: dict[str, Any]) -> str:
        """``method`` plus ``<last key part><value>`` per hyperparameter, e.g. ``drag_lam10``."""
        parts = [method, *(f"{key.split('.')[-1]}{format_value(value)}" for key, value in hyperparams.items())]
        return _NAME_CHARS.sub("-", "_".join(parts))


@dataclass(frozen=True)
class Trial:
    """One train.py run of a sweep (plain values only, so Ray can ship it to any node).

    :param name: ``<EnvName>__<variant>__<algo>__<seed>``, unique in the sweep
    :param variant: the variant's name
    :param method: representation method
    :param algo: RL algorithm
    :param env: gym id
    :param seed: random seed
    :param n_timesteps: env steps to train for (resolved from the sweep or the yml)
    :param save_freq: env steps between checkpoints (what a retry resumes from)
    :param log_folder: absolute ``-f`` folder, ``OUT/runs/<variant>``
    :param out: absolute sweep output folder
    :param train_flags: train.py flags of a new run (``-f`` included, no run-time flags)
    :param keep_checkpoints: keep ``checkpoints/`` once the run is finished
    """

    name: str
    variant: str
    method: str
    algo: str
    env: str
    seed: int
    n_timesteps: int
    save_freq: int
    log_folder: str
    out: str
    train_flags: tuple[str, ...]
    keep_checkpoints: bool = True

    def to_dict(self) -> dict[str, Any]:
        """Plain (json-able) values."""
        return {**asdict(self), "train_flags": list(self.train_flags)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Trial:
        """The inverse of :meth:`to_dict`."""
        return cls(**{**data, "train_flags": tuple(data["train_flags"])})


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file.

    :param name: the sweep's name (experiment name in Ray Tune)
    :param out: output folder (runs, trial records, report)
    :param envs: gym ids
    :param algos: RL algorithms (``td3``, ``sac``, ``tqc``)
    :param variants: the compared (method, hyperparameters) settings
    :param seeds: seeds, each run for every env x variant x algo
    :param n_timesteps: env steps per run, ``None`` for the yml's
    :param eval_freq: env steps between coverage evaluations, ``None`` for the yml's
    :param eval_episodes: evaluation goals, ``None`` for the yml's
    :param save_freq: env steps between checkpoints, ``None`` for a tenth of the run
    :param conf_file: train.py ``-conf`` file, ``None`` for ``zoo_configs/<algo>.yml``
    :param hyperparams: ``-params`` shared by every trial (a variant's own take precedence)
    :param env_kwargs: ``--env-kwargs`` shared by every trial
    :param gym_packages: modules registering further env ids (``--gym-packages``)
    :param train_args: further train.py flags (not the ones the sweep sets, :data:`SWEEP_FLAGS`)
    :param max_failures: retries of a failed trial (Ray Tune ``FailureConfig``), each from its last checkpoint
    :param keep_checkpoints: keep a finished run's ``checkpoints/`` (it holds the whole replay buffer)
    :param resources_per_trial: Ray resources of one trial, e.g. ``{"cpu": 1, "gpu": 0.25}``
    """

    name: str
    out: Path
    envs: tuple[str, ...]
    algos: tuple[str, ...]
    variants: tuple[Variant, ...]
    seeds: tuple[int, ...]
    n_timesteps: int | None = None
    eval_freq: int | None = None
    eval_episodes: int | None = None
    save_freq: int | None = None
    conf_file: Path | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    gym_packages: tuple[str, ...] = ()
    train_args: tuple[str, ...] = ()
    max_failures: int = 3
    keep_checkpoints: bool = True
    resources_per_trial: dict[str, float] = field(default_factory=lambda: {"cpu": 1.0})

    def trials(self) -> list[Trial]:
        """Every trial, each (variant, env, algo) checked as train.py would check it.

        :raises ValueError: naming the variant, env and algo whose configuration train.py would reject
        """
        trials = []
        for algo, env, variant in itertools.product(self.algos, self.envs, self.variants):
            log_folder = self.out.absolute() / "runs" / variant.name
            n_timesteps = self._check_run(algo, env, variant, self._train_flags(algo, env, variant, self.seeds[0], log_folder))
            save_freq = self.save_freq if self.save_freq is not None else max(1, n_timesteps // 10)
            for seed in self.seeds:
                trials.append(
                    Trial(
                        name=f"{env_name(env)}__{variant.name}__{algo}__{seed}",
                        variant=variant.name, method=variant.method, algo=algo, env=env, seed=seed,
                        n_timesteps=n_timesteps, save_freq=save_freq, log_folder=str(log_folder),
                        out=str(self.out.absolute()), train_flags=tuple(self._train_flags(algo, env, variant, seed, log_folder)),
                        keep_checkpoints=self.keep_checkpoints,
                    )
                )  # fmt: skip
        return trials

    def _check_run(self, algo: str, env: str, variant: Variant, flags: list[str]) -> int:
        """Resolve the run's configuration from its train.py flags with train.py's own checks; returns its n_timesteps."""
        try:
            config, _ = load_run_config(parse_args(flags))
        except UsageError as e:
            params = " ".join(_key_values({**self.hyperparams, **variant.hyperparams})) or "none"
            raise ValueError(
                f"sweep {self.name!r}: variant {variant.name!r} (method {variant.method}, -params {params}) on {env} "
                f"with {algo}: {e}; fix the sweep file"
            ) from e
        return config.n_timesteps

    def _train_flags(self, algo: str, env: str, variant: Variant, seed: int, log_folder: Path) -> list[str]:
        flags = ["--algo", algo, "--method", variant.method, "--env", env, "--seed", str(seed), "-f", str(log_folder)]
        if self.conf_file is not None:
            flags += ["-conf", str(self.conf_file.absolute())]
        for flag, value in (
            ("-n", self.n_timesteps),
            ("--eval-freq", self.eval_freq),
            ("--eval-episodes", self.eval_episodes),
        ):
            if value is not None:
                flags += [flag, str(value)]
        hyperparams = {**self.hyperparams, **variant.hyperparams}
        if hyperparams:
            flags += ["-params", *_key_values(hyperparams)]
        if self.env_kwargs:
            flags += ["--env-kwargs", *_key_values(self.env_kwargs)]
        if self.gym_packages:
            flags += ["--gym-packages", *self.gym_packages]
        return flags + list(self.train_args)


# ------------------------------------------------------------------------------------- parsing
#: keys of a sweep file: the settings of :class:`SweepSpec`, with the variants given as methods x grid and/or a list
_KEYS = (*(f.name for f in fields(SweepSpec)), "methods", "grid")
_VARIANT_KEYS = ("name", "method", "hyperparams")


def _strings(where: str, value: Any, example: str) -> tuple[str, ...]:
    """A string or a non-empty list of strings."""
    values = [value] if isinstance(value, str) else value
    if not isinstance(values, list) or not values or not all(isinstance(v, str) for v in values):
        raise ValueError(f"{where} must be a string or a non-empty list of strings, e.g. {example}; got {value!r}")
    return tuple(values)


def _mapping(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ValueError(f"{where} must be a mapping of key: value, e.g. {{representation.lam: 10}}; got {value!r}")
    return dict(value)


#: the integer settings of a sweep file -> their lowest value
_MINIMUMS = {"n_timesteps": 1, "eval_freq": -1, "eval_episodes": 1, "save_freq": 1, "max_failures": 0}


def _integers(data: dict[str, Any]) -> dict[str, int]:
    """The integer settings given in a sweep file, checked against :data:`_MINIMUMS`."""
    values = {}
    for key, minimum in _MINIMUMS.items():
        value = data.get(key)
        if value is not None:
            with user_errors(""):
                values[key] = coerce(key, value, int)
            if values[key] < minimum:
                raise ValueError(f"{key} must be an integer >= {minimum}, got {value!r}")
    return values


def _seeds(value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ValueError(f"seeds: a number of seeds must be >= 1, got {value}; or give a list, e.g. seeds: [0, 1, 2]")
        return tuple(range(value))
    if not isinstance(value, list) or not value:
        raise ValueError(f"seeds must be a number of seeds (e.g. 6 for 0..5) or a non-empty list of seeds, got {value!r}")
    for seed in value:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seeds: every seed must be an integer >= 0 (a sweep needs fixed seeds), got {seed!r}")
    if len(set(value)) != len(value):
        raise ValueError(f"seeds: each seed once, got {value}")
    return tuple(value)


def _grid_variants(methods: tuple[str, ...], grid: dict[str, Any]) -> list[Variant]:
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"grid.{key} must be a non-empty list of values, e.g. grid: {{{key}: [1, 10]}}; got {values!r}")
    points = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())]
    return [Variant(Variant.default_name(method, point), method, point) for method in methods for point in points]


def _listed_variants(value: Any) -> list[Variant]:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ValueError(f"variants must be a list of {{name, method, hyperparams}} mappings, got {value!r}")
    variants = []
    for i, item in enumerate(value):
        if not isinstance(item, dict) or "method" not in item:
            raise ValueError(
                f"variants[{i}] must be a mapping with a 'method' (and optional 'name', 'hyperparams'), got {item!r}"
            )
        check_keys(f"variants[{i}]", item, _VARIANT_KEYS)
        check_choice(f"variants[{i}].method", item["method"], registered_methods())
        hyperparams = _mapping(f"variants[{i}].hyperparams", item.get("hyperparams"))
        name = item.get("name") or Variant.default_name(item["method"], hyperparams)
        if not isinstance(name, str) or _NAME_CHARS.search(name):
            raise ValueError(f"variants[{i}].name must use letters, digits and ._=+- only (it names a folder), got {name!r}")
        variants.append(Variant(name, item["method"], hyperparams))
    return variants


def parse_resources(text: str) -> dict[str, float]:
    """``"cpu=1,gpu=0.25"`` -> ``{"cpu": 1.0, "gpu": 0.25}`` (``--resources-per-trial``).

    :param text: comma-separated ``name=amount`` pairs; other names are Ray custom resources
    :raises ValueError: for a malformed pair, a negative amount or ``cpu`` <= 0
    """
    resources: dict[str, float] = {}
    for item in text.split(","):
        name, sep, amount = item.partition("=")
        try:
            value = float(amount)
        except ValueError:
            value = -1.0
        if not sep or not name.strip() or value < 0:
            raise ValueError(
                f"--resources-per-trial: malformed item {item!r} in {text!r}; write name=amount, e.g. cpu=1,gpu=0.25"
            )
        resources[name.strip()] = value
    return check_resources(resources, "--resources-per-trial")


def check_resources(resources: dict[str, Any], where: str) -> dict[str, float]:
    """Check Ray resources of one trial: amounts >= 0, ``cpu`` > 0 (default 1)."""
    checked = {"cpu": 1.0}
    for name, amount in resources.items():
        if isinstance(amount, bool) or not isinstance(amount, (int, float)) or amount < 0:
            raise ValueError(f"{where}: {name} must be a number >= 0, got {amount!r}")
        checked[str(name)] = float(amount)
    if checked["cpu"] <= 0:
        raise ValueError(f"{where}: cpu must be > 0 (a trial runs one train.py process), got {checked['cpu']}")
    return checked


def parse_sweep(data: Any, name: str, out: str | Path | None = None) -> SweepSpec:
    """Build a :class:`SweepSpec` from a sweep file's content (not yet checked against train.py).

    :param data: the yml mapping
    :param name: the sweep's name when the mapping has none
    :param out: output folder overriding the mapping's ``out``
    :raises ValueError: unknown key (closest suggested), wrong type or value
    """
    if not isinstance(data, dict):
        raise ValueError(f"a sweep file must hold a mapping (envs, methods, seeds, ...), got {type(data).__name__}")
    check_keys("", data, _KEYS)
    for key in ("envs", "seeds"):
        if key not in data:
            raise ValueError(f"sweep file: missing key {key!r}, e.g. envs: [sb3_drag/PixelMaze1-v0], seeds: 6")
    name = data.get("name", name)
    if not isinstance(name, str) or not name or _NAME_CHARS.search(name):
        raise ValueError(f"name must use letters, digits and ._=+- only, got {name!r}")
    algos = _strings("algos", data.get("algos", "td3"), "algos: tqc")
    for algo in algos:
        check_choice("algos", algo, ALGOS)
    methods = _strings("methods", data["methods"], "methods: [rig, skewfit, drag]") if "methods" in data else ()
    for method in methods:
        check_choice("methods", method, registered_methods())
    variants = _grid_variants(methods, _mapping("grid", data.get("grid"))) + _listed_variants(data.get("variants"))
    if not variants:
        raise ValueError("sweep file: no variant to run; give methods: [...] (with an optional grid) and/or variants: [...]")
    names = [v.name for v in variants]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"variants: duplicate variant names {duplicates}; give each variant its own name")
    train_args = data.get("train_args") or []
    if not isinstance(train_args, list) or not all(isinstance(a, str) for a in train_args):
        raise ValueError(f"train_args must be a list of strings, e.g. [--n-envs, '4'], got {train_args!r}")
    owned = [a for a in train_args if a.split("=")[0] in SWEEP_FLAGS]
    if owned:
        raise ValueError(
            f"train_args: {owned} are set by the sweep; use the sweep keys instead (envs, seeds, hyperparams, ...)"
        )
    with user_errors(""):
        keep = coerce("keep_checkpoints", data.get("keep_checkpoints", True), bool)
        conf_file = coerce("conf_file", data.get("conf_file"), str | None)
        out_value = coerce("out", out if out is not None else data.get("out", f"sweep_results/{name}"), str | Path)
    return SweepSpec(
        name=name,
        out=Path(out_value),
        envs=_strings("envs", data["envs"], "envs: [sb3_drag/PixelMaze1-v0]"),
        algos=algos,
        variants=tuple(variants),
        seeds=_seeds(data["seeds"]),
        **_integers(data),
        conf_file=None if conf_file is None else Path(conf_file),
        hyperparams=_mapping("hyperparams", data.get("hyperparams")),
        env_kwargs=_mapping("env_kwargs", data.get("env_kwargs")),
        gym_packages=_strings("gym_packages", data["gym_packages"], "gym_packages: [my_envs]")
        if data.get("gym_packages")
        else (),
        train_args=tuple(train_args),
        keep_checkpoints=keep,
        resources_per_trial=check_resources(
            _mapping("resources_per_trial", data.get("resources_per_trial")), "resources_per_trial"
        ),
    )


def load_sweep(path: str | Path, out: str | Path | None = None) -> SweepSpec:
    """Read a sweep file (relative paths in it are relative to the current directory, as for train.py).

    :param path: the ``.yml`` file
    :param out: output folder overriding the file's ``out``
    :raises ValueError: for a missing file or an invalid sweep (a :class:`~sb3_drag.checks.UsageError`)
    """
    path = Path(path)
    return parse_sweep(load_yaml(path, "sweep file"), path.stem, out)

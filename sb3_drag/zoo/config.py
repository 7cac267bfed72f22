"""The experiment configuration: one yml section, resolved into one typed :class:`ExperimentConfig`.

Each setting has one default, in the class it configures: the representation's in
:class:`~sb3_drag.RepresentationConfig`, the latent reward's in :class:`~sb3_drag.LatentGoalWrapper`,
the evaluation's in :class:`~sb3_drag.CoverageEvalCallback`, the algorithm's in its SB3 class; a
yml file sets only what differs.

A yml file (``zoo_configs/<algo>.yml``) has one section per env id plus ``default`` (rl-zoo's
lookup: the exact id, else ``default``). A section's ``methods:`` block holds per-method
overrides, merged key by key over the section for the chosen ``--method``. The command line's
dotted overrides come last. Top-level keys that are not sb3_drag settings go to the algorithm's
constructor, so they are checked against its signature.
"""

from __future__ import annotations

import copy
import inspect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_drag.callbacks import CoverageEvalCallback
from sb3_drag.checks import (
    UsageError,
    check_fields,
    check_keys,
    coerce,
    from_mapping,
    keyword_parameters,
    resolve_dotted,
    signature_kwargs,
    to_plain,
    user_errors,
)
from sb3_drag.finite import FLOAT32_RANGE, float32_positive
from sb3_drag.representation import RepresentationConfig, methods as registered_methods
from sb3_drag.representation.config import INFINITE_ALLOWED
from sb3_drag.schedule import RepresentationSchedule
from sb3_drag.wrappers import LatentGoalWrapper
from sb3_drag.zoo.yml import deep_merge, load_yaml, set_dotted

#: ``--algo`` -> dotted class
ALGO_CLASSES: dict[str, str] = {
    "td3": "stable_baselines3.TD3",
    "sac": "stable_baselines3.SAC",
    "tqc": "sb3_contrib.TQC",
}

#: algorithm arguments ``train.py`` sets itself -> the flag or key that controls them
_SET_BY_TRAIN: dict[str, str] = {
    "env": "--env",
    "seed": "--seed",
    "device": "--device",
    "verbose": "--verbose",
    "tensorboard_log": "-tb/--tensorboard-log",
    "action_noise": "noise_type and noise_std",
}

NOISE_TYPES = ("normal", "ornstein-uhlenbeck")

#: repository folder holding the shipped yml files
ZOO_CONFIGS = Path(__file__).resolve().parents[2] / "zoo_configs"


#: the evaluation setting that is not :class:`~sb3_drag.CoverageEvalCallback`'s: envs run side by side
#: (batched policy and encoder calls; no effect on the results)
N_EVAL_ENVS = 20
#: yml blocks of keyword arguments -> (the class they configure, its parameters set by train.py, further keys)
SIGNATURE_BLOCKS: dict[str, tuple[type, tuple[str, ...], dict[str, Any]]] = {
    "latent_reward": (LatentGoalWrapper, ("venv", "representation", "goal_strategy", "seed"), {}),
    "evaluation": (
        CoverageEvalCallback,
        ("eval_env", "representation", "log_path", "best_model_save_path", "should_stop", "verbose"),
        {"n_eval_envs": N_EVAL_ENVS},
    ),
}


#: the most training or evaluation envs: a DummyVecEnv steps them one after another in this process,
#: so more only costs time and memory (and is a typo)
MAX_ENVS = 1024
#: the most env steps a run may ask for: 10^12 steps is decades at the paper's speed, so more is a typo
MAX_TIMESTEPS = 10**12


@dataclass
class ExperimentConfig:
    """Every setting of one training run, as read from one yml section.

    :param n_timesteps: total env steps
    :param representation: the β-VAE and its weighting method (``RepresentationConfig``)
    :param representation_schedule: when the VAE is refitted (``RepresentationSchedule``)
    :param policy: SB3 policy name or dotted class
    :param n_envs: number of training envs
    :param env_kwargs: kwargs of the env; its frame size is ``representation.image_size`` (:attr:`pixel_env_kwargs`)
    :param policy_kwargs: SB3 ``policy_kwargs``; ``activation_fn`` and ``*_class`` values are dotted names
    :param replay_buffer_class: dotted class of the replay buffer
    :param replay_buffer_kwargs: its kwargs (``n_sampled_goal``, ``prior_goal_fraction``, ...)
    :param noise_type: action noise, ``normal`` or ``ornstein-uhlenbeck``; ``None`` for none
    :param noise_std: its standard deviation in the [-1, 1]-scaled action space
    :param goal_strategy: ``make_goal_strategy`` name (``prior``, ``mega``, ``lge``, ``goid``, ``svgg``)
    :param goal_strategy_kwargs: its kwargs
    :param latent_reward: keyword arguments of :class:`~sb3_drag.LatentGoalWrapper` (the latent reward),
        checked against its signature and completed with its defaults
    :param evaluation: keyword arguments of :class:`~sb3_drag.CoverageEvalCallback`, checked and
        completed likewise, and ``n_eval_envs``
    :param algo_kwargs: the remaining top-level keys, passed to the algorithm's constructor
    """

    n_timesteps: int
    representation: RepresentationConfig
    representation_schedule: RepresentationSchedule = field(default_factory=RepresentationSchedule)
    policy: str = "MultiInputPolicy"
    n_envs: int = 1
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    replay_buffer_class: str = "sb3_drag.DRAGBuffer"
    replay_buffer_kwargs: dict[str, Any] = field(default_factory=dict)
    noise_type: str | None = None
    noise_std: float = 0.1
    goal_strategy: str = "prior"
    goal_strategy_kwargs: dict[str, Any] = field(default_factory=dict)
    latent_reward: dict[str, Any] = field(default_factory=dict)
    evaluation: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_fields(self)
        for key, (cls, set_by_train, extra) in SIGNATURE_BLOCKS.items():
            setattr(self, key, signature_kwargs(cls, getattr(self, key), key, keyword_parameters(cls, set_by_train), extra))
        evaluation = self.evaluation
        if not 1 <= evaluation["n_eval_envs"] <= MAX_ENVS:
            raise ValueError(
                f"evaluation.n_eval_envs must be in 1..{MAX_ENVS}, got {evaluation['n_eval_envs']}; "
                f"they are stepped one after another in this process (default {N_EVAL_ENVS})"
            )
        if evaluation["n_goals"] < 1:  # checked here too, so that sweeps reject it before any trial starts
            raise ValueError(f"evaluation.n_goals must be >= 1, got {evaluation['n_goals']}")
        if evaluation["first_eval"] is not None and evaluation["first_eval"] < 1:
            raise ValueError(f"evaluation.first_eval must be >= 1 or null, got {evaluation['first_eval']}")
        env_size, rep_size = self.env_kwargs.get("image_size"), self.representation.image_size
        if env_size is not None and env_size != rep_size:  # the frame size has one source
            raise ValueError(
                f"env_kwargs.image_size is {env_size} but representation.image_size is {rep_size}; "
                "the VAE must see the env's frames: set representation.image_size only (the env gets it from there)"
            )
        if not 0 < self.n_timesteps <= MAX_TIMESTEPS:
            raise ValueError(
                f"n_timesteps must be in 1..{MAX_TIMESTEPS:.0e}, got {self.n_timesteps:.3g}; e.g. 2e5 for the cpu scale"
            )
        if not 1 <= self.n_envs <= MAX_ENVS:
            raise ValueError(
                f"n_envs must be in 1..{MAX_ENVS}, got {self.n_envs}; they are stepped one after another in this process"
            )
        if self.noise_type is not None and self.noise_type not in NOISE_TYPES:
            raise ValueError(f"noise_type must be one of {NOISE_TYPES} or null, got {self.noise_type!r}")
        if self.noise_std < 0:
            raise ValueError(f"noise_std must be >= 0, got {self.noise_std}")

    @property
    def pixel_env_kwargs(self) -> dict[str, Any]:
        """The env's kwargs: ``env_kwargs`` with the frames of ``representation.image_size`` (their one source)."""
        return {**self.env_kwargs, "image_size": self.representation.image_size}

    def to_section(self) -> dict[str, Any]:
        """The resolved yml section (algorithm kwargs at the top level, as in the input)."""
        plain = to_plain(self)
        section = {**plain.pop("algo_kwargs"), **plain}
        return dict(sorted(section.items()))


#: keys of a section that are sb3_drag settings (the rest are algorithm kwargs)
_OWN_KEYS = [name for name in ExperimentConfig.__dataclass_fields__ if name != "algo_kwargs"]


def default_conf_file(algo: str) -> Path:
    """``zoo_configs/<algo>.yml`` of this repository.

    :param algo: ``td3``, ``sac`` or ``tqc``
    """
    return ZOO_CONFIGS / f"{algo}.yml"


def select_section(data: Any, env_id: str, path: str | Path) -> dict[str, Any]:
    """The section of a yml file for ``env_id``: the exact id, else ``default`` (as rl-zoo).

    A file with a top-level ``n_timesteps`` is one section already (a run's ``config.yml``).

    :param data: the loaded yml
    :param env_id: the env id
    :param path: the file, for error messages
    :raises UsageError: when neither the id nor ``default`` has a section
    """
    if not isinstance(data, dict):
        raise UsageError(f"{path}: expected sections keyed by env id (and 'default'), got {type(data).__name__}")
    if "n_timesteps" in data:
        return data
    section = data.get(env_id, data.get("default"))
    if section is None:
        sections = ", ".join(map(str, data)) or "none"
        raise UsageError(f"{path}: no section for env {env_id!r} and no 'default' section (sections: {sections}); add one")
    if not isinstance(section, dict):
        raise UsageError(f"{path}: section {env_id!r} must be a mapping of hyperparameters, got {section!r}")
    return section


def apply_method(section: dict[str, Any], method: str) -> dict[str, Any]:
    """Merge ``section["methods"][method]`` over the section (key by key) and drop ``methods``.

    The representation's ``method`` is set to ``method`` (a different value in the yml is an error).

    :param section: the yml section (not changed)
    :param method: ``rig``, ``skewfit`` or ``drag``
    """
    section = copy.deepcopy(section)
    methods = section.pop("methods", None) or {}
    if not isinstance(methods, dict):
        raise UsageError(f"methods: expected a mapping with keys among {', '.join(registered_methods())}, got {methods!r}")
    check_keys("methods", methods, registered_methods())
    override = methods.get(method) or {}
    if not isinstance(override, dict):
        raise UsageError(f"methods.{method}: expected a mapping of overrides, got {override!r}")
    merged = deep_merge(section, override)
    representation = merged.setdefault("representation", {})
    if not isinstance(representation, dict):
        raise UsageError(f"representation: expected a mapping of RepresentationConfig fields, got {representation!r}")
    if representation.get("method", method) != method:
        raise UsageError(
            f"representation.method is {representation['method']!r} in the yml but --method is {method!r}; "
            "remove the key (the method comes from --method)"
        )
    representation["method"] = method
    return merged


def build_experiment_config(section: dict[str, Any], algo: str) -> ExperimentConfig:
    """Check one resolved section and build the :class:`ExperimentConfig`.

    :param section: the section after method and command-line overrides
    :param algo: ``td3``, ``sac`` or ``tqc`` (its constructor defines the valid algorithm keys)
    :raises UsageError: unknown key (closest suggested), wrong type, invalid value
    """
    algo_class = resolve_dotted(ALGO_CLASSES[algo], "--algo")
    _check_finite(section, "")
    for key, flag in _SET_BY_TRAIN.items():
        if key in section:
            raise UsageError(f"key {key!r} cannot be set in the yml: train.py sets it from {flag}; remove it")
    algo_keys = keyword_parameters(algo_class, skip=[*_SET_BY_TRAIN, *_OWN_KEYS])
    check_keys("", section, [*_OWN_KEYS, *algo_keys])
    if "n_timesteps" not in section:
        raise UsageError("missing key 'n_timesteps' in the yml section; add it or pass -n")
    own = {key: value for key, value in section.items() if key in _OWN_KEYS}
    own["representation_schedule"] = from_mapping(
        RepresentationSchedule, own.get("representation_schedule"), "representation_schedule"
    )
    with user_errors("representation"):
        own["representation"] = RepresentationConfig.from_dict(section["representation"])
    policy_kwargs = section.get("policy_kwargs")
    if policy_kwargs is not None and not isinstance(policy_kwargs, dict):
        raise UsageError(
            f"policy_kwargs must be a mapping, got {policy_kwargs!r}; e.g. policy_kwargs: {{net_arch: [256, 256]}}"
        )
    _check_net_arch(policy_kwargs or {})
    algo_kwargs = _check_algo_kwargs(algo_class, {key: value for key, value in section.items() if key in algo_keys})
    defaults = {  # SB3's own defaults, so that config.yml records every value the run used
        name: p.default
        for name, p in inspect.signature(algo_class).parameters.items()
        if name in algo_keys and isinstance(p.default, (bool, int, float, str, tuple))
    }
    return from_mapping(ExperimentConfig, {**own, "algo_kwargs": {**defaults, **algo_kwargs}}, "")


def _check_net_arch(policy_kwargs: dict[str, Any]) -> None:
    """``net_arch`` layers must have >= 1 unit (SB3 would build zero-width networks)."""
    arch = policy_kwargs.get("net_arch")
    layers = [v for part in arch.values() for v in part] if isinstance(arch, dict) else list(arch or [])
    if any(not isinstance(v, int) or v < 1 for v in layers):
        raise UsageError(f"policy_kwargs.net_arch must list layer widths >= 1, got {arch!r}; e.g. net_arch: [256, 256]")


#: the keys where an infinite value has a meaning (:data:`sb3_drag.representation.config.INFINITE_ALLOWED`)
_INFINITE_ALLOWED = tuple(f"representation.{name}" for name in INFINITE_ALLOWED)


def _check_finite(value: Any, key: str) -> None:
    """Every number of the section is finite (a NaN or inf learning rate would only show up as NaN losses)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{key}.{k}" if key else str(k))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_finite(v, f"{key}[{i}]")
    elif isinstance(value, float) and not math.isfinite(value) and not (key in _INFINITE_ALLOWED and value == math.inf):
        raise UsageError(f"key {key!r} is {value}: every number in the config must be finite; set a finite value")


#: ranges of algorithm settings that SB3 would only trip over during training
_ALGO_RANGES: dict[str, tuple[Any, str]] = {
    "learning_rate": (
        float32_positive,
        FLOAT32_RANGE,
    ),
    "buffer_size": (lambda v: v >= 1, ">= 1"),
    "learning_starts": (lambda v: v >= 0, ">= 0"),
    "batch_size": (lambda v: v >= 1, ">= 1"),
    "tau": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "gamma": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "gradient_steps": (lambda v: v >= 1 or v == -1, ">= 1 or -1 (as many as env steps)"),
    "policy_delay": (lambda v: v >= 1, ">= 1"),
    "train_freq": (lambda v: (v if isinstance(v, int) else v[0]) >= 1, ">= 1 (or [n >= 1, 'step' | 'episode'])"),
}


def _check_algo_kwargs(algo_class: type, kwargs: dict[str, Any]) -> dict[str, Any]:
    """Check algorithm kwargs against the type of their default and the ranges SB3 needs.

    ``train_freq`` may be an int or ``[n, "step" | "episode"]`` (a list becomes a tuple, as in
    rl-zoo); string defaults such as ``ent_coef: auto`` also accept numbers.
    """
    defaults = {p.name: p.default for p in inspect.signature(algo_class).parameters.values()}
    checked = {}
    for key, value in kwargs.items():
        default = defaults.get(key)
        if key == "train_freq":
            expected: Any = int | tuple
        elif isinstance(default, str):
            expected = str | float
        elif isinstance(default, (bool, int, float)):
            expected = type(default)
        else:
            expected = Any
        with user_errors(""):
            checked[key] = coerce(key, value, expected)
        if key in _ALGO_RANGES and isinstance(checked[key], (int, float, tuple)):
            valid, text = _ALGO_RANGES[key]
            if not valid(checked[key]):
                raise UsageError(f"{key} must be {text}, got {value!r}")
    return checked


def resolve_section(section: dict[str, Any], method: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Apply the method block, then the dotted-key overrides in their order, to a yml section.

    :param section: the yml section (not changed)
    :param method: the representation method
    :param overrides: dotted key -> value (``-params``, then the flags, as :meth:`RunArgs.overrides`)
    """
    resolved = apply_method(section, method)
    for key, value in (overrides or {}).items():
        set_dotted(resolved, key, value)
    representation = resolved.get("representation")
    if isinstance(representation, dict):  # a run is labelled with --method everywhere: it must train it
        given = representation.setdefault("method", method)
        if given != method:
            raise UsageError(
                f"representation.method:{given} conflicts with --method {method}: the method comes from --method; "
                f"drop the key, or pass --method {given}"
            )
    return resolved


def load_experiment_config(
    path: str | Path, env_id: str, algo: str, method: str, overrides: dict[str, Any] | None = None
) -> ExperimentConfig:
    """Read, resolve and check the configuration of one run.

    :param path: the yml file
    :param env_id: the env id (selects the section)
    :param algo: the algorithm
    :param method: the representation method (selects the ``methods`` override)
    :param overrides: dotted key -> value, applied in order after the method block
    :raises UsageError: for every problem with the file or the values
    """
    section = select_section(load_yaml(path, "--conf-file"), env_id, path)
    return build_experiment_config(resolve_section(section, method, overrides), algo)

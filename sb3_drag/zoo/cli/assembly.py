"""Building a run's objects from an :class:`ExperimentConfig`: envs, representation, model, callbacks.

Everything here only builds objects in memory; nothing touches the disk, so every user error
surfaces before the run folder exists.
"""

from __future__ import annotations

import inspect
import json
import os
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import ActionNoise, NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.utils import get_device
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stable_baselines3.her.goal_selection_strategy import KEY_TO_GOAL_STRATEGY

from sb3_drag.buffer import DRAGBuffer
from sb3_drag.callbacks import CoverageEvalCallback, RepresentationCallback
from sb3_drag.checks import (
    UsageError,
    check_keys,
    did_you_mean,
    file_errors,
    keyword_parameters,
    resolve_allowed,
    resolve_dotted,
    user_errors,
)
from sb3_drag.zoo.cli.logs import MONITOR_INFO_KEYWORDS
from sb3_drag.zoo.config import ALGO_CLASSES, ExperimentConfig
from sb3_drag.envs import get_pixel_env
from sb3_drag.envs.base import ENV_BYTES
from sb3_drag.finite import describe, nonfinite_tensors
from sb3_drag.goals import make_goal_strategy
from sb3_drag.plain import load_arrays, restore, save_arrays, snapshot
from sb3_drag.representation import Representation
from sb3_drag.zoo.results import OLD_REPLAY_BUFFER_FILE, REPLAY_BUFFER_FILE, REPRESENTATION_FILE
from sb3_drag.wrappers import LatentGoalWrapper


@dataclass
class Training:
    """The live objects of one run.

    :param model: the SB3 algorithm; its env is ``monitor``
    :param representation: the β-VAE shared by the wrapper, the buffer and the callbacks
    :param latent_env: the :class:`LatentGoalWrapper` around the pixel envs
    :param monitor: the ``VecMonitor`` around ``latent_env`` (writes ``0.monitor.csv``)
    :param eval_env: the pixel VecEnv of the coverage evaluation, ``None`` when disabled
    """

    model: OffPolicyAlgorithm
    representation: Representation
    latent_env: LatentGoalWrapper
    monitor: VecMonitor
    eval_env: VecEnv | None


def resolve_device(device: str) -> str:
    """``"auto"`` -> ``"cuda"`` when available, else ``"cpu"``; an unavailable CUDA device is an error.

    :param device: the ``--device`` value
    """
    if device != "auto":
        try:
            wanted = torch.device(device)
        except (RuntimeError, ValueError) as e:
            raise UsageError(f"--device: {device!r} is not a torch device ({e}); use cpu, cuda, cuda:1 or auto") from e
        if wanted.type == "cuda" and not torch.cuda.is_available():
            raise UsageError(f"--device {device}: CUDA is not available on this machine; use --device cpu (or auto)")
    return str(get_device(device))


def check_env_id(env_id: str) -> None:
    """Raise :class:`UsageError` for an id that is not registered (closest id suggested).

    :param env_id: the ``--env`` value
    """
    if env_id not in gym.registry:
        ours = [i for i in gym.registry if i.startswith("sb3_drag/")]
        hint = did_you_mean(env_id, ours) or did_you_mean(env_id, gym.registry)
        raise UsageError(f"--env: unknown env id {env_id!r}{hint} (sb3_drag ids: {', '.join(ours)}; more with --gym-packages)")


def env_parameters(env_id: str) -> list[str] | None:
    """The keyword parameters of a registered env's entry point, ``None`` when it is not callable."""
    entry_point = gym.spec(env_id).entry_point
    factory = resolve_dotted(entry_point, f"entry point of {env_id}") if isinstance(entry_point, str) else entry_point
    return keyword_parameters(factory) if callable(factory) else None


def _check_env_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> None:
    parameters = env_parameters(env_id)
    if parameters is not None:
        if "image_size" in env_kwargs and "image_size" not in parameters:
            raise UsageError(
                f"--env {env_id} is not a pixel env (it takes no image_size): train.py needs an env whose "
                "observations are frames, e.g. sb3_drag/PixelMaze1-v0 (list: sb3_drag.envs)"
            )
        check_keys("env_kwargs", env_kwargs, parameters)


def make_pixel_venv(env_id: str, n_envs: int, seed: int, env_kwargs: dict[str, Any]) -> VecEnv:
    """``make_vec_env`` of a pixel env, with its kwargs checked and the env type verified.

    :param env_id: a registered pixel env id
    :param n_envs: number of envs (a ``DummyVecEnv``)
    :param seed: seed of the first env (the others get ``seed + i``)
    :param env_kwargs: the env's kwargs
    """
    _check_env_kwargs(env_id, env_kwargs)
    with user_errors("env_kwargs"):
        venv = make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=dict(env_kwargs))
    with user_errors("--env"):
        get_pixel_env(venv.envs[0])  # type: ignore[attr-defined]
    return venv


def make_action_noise(config: ExperimentConfig, n_actions: int) -> ActionNoise | None:
    """rl-zoo's ``noise_type`` / ``noise_std`` as an SB3 action noise (``None`` for none).

    :param config: the experiment config
    :param n_actions: the action dimension
    """
    if config.noise_type is None:
        return None
    mean, sigma = np.zeros(n_actions), config.noise_std * np.ones(n_actions)
    if config.noise_type == "normal":
        return NormalActionNoise(mean, sigma)
    return OrnsteinUhlenbeckActionNoise(mean, sigma)


#: the packages whose classes a setting may name (importing them runs none of a run folder's code)
SB3_PACKAGES = ("stable_baselines3.", "sb3_contrib.", "sb3_drag.")

#: what a dotted name in ``policy_kwargs`` may be: (base class, allowed prefixes, example); other ``*_class`` keys: any class of SB3
_POLICY_CLASSES: dict[str, tuple[type, tuple[str, ...], str]] = {
    "activation_fn": (torch.nn.Module, ("torch.nn.",), "torch.nn.ReLU"),
    "optimizer_class": (torch.optim.Optimizer, ("torch.optim.",), "torch.optim.Adam"),
    "features_extractor_class": (
        BaseFeaturesExtractor,
        SB3_PACKAGES,
        "stable_baselines3.common.torch_layers.CombinedExtractor",
    ),
}


def resolve_policy_kwargs(policy_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``policy_kwargs`` with ``activation_fn`` and ``*_class`` values given as dotted names imported
    (from :data:`_POLICY_CLASSES`' allow-list, never called here).

    :param policy_kwargs: the yml's ``policy_kwargs``
    """
    resolved = dict(policy_kwargs)
    for key, value in policy_kwargs.items():
        if isinstance(value, str) and (key == "activation_fn" or key.endswith("_class")):
            base, prefixes, example = _POLICY_CLASSES.get(
                key, (object, SB3_PACKAGES, "stable_baselines3.common.torch_layers.NatureCNN")
            )
            resolved[key] = resolve_allowed(value, f"policy_kwargs.{key}", base, prefixes, example)
    return resolved


#: constructor arguments SB3 passes itself to the replay buffer and to the policy
_BUFFER_SET_BY_SB3 = ("buffer_size", "observation_space", "action_space", "env", "device", "n_envs", "optimize_memory_usage")
_POLICY_SET_BY_SB3 = ("observation_space", "action_space", "lr_schedule")


def _algo_arguments(config: ExperimentConfig, algo_class: type, n_actions: int) -> dict[str, Any]:
    buffer_class = resolve_allowed(
        config.replay_buffer_class, "replay_buffer_class", DRAGBuffer, ("sb3_drag.",), "sb3_drag.DRAGBuffer"
    )
    check_keys("replay_buffer_kwargs", config.replay_buffer_kwargs, keyword_parameters(buffer_class, _BUFFER_SET_BY_SB3))
    _check_her_kwargs(config.replay_buffer_kwargs)
    policy = _policy(config)
    policy_class = algo_class.policy_aliases.get(policy, policy) if isinstance(policy, str) else policy  # type: ignore[attr-defined]
    if isinstance(policy_class, str):
        raise UsageError(
            f"policy: unknown policy {policy!r} for {algo_class.__name__}; use MultiInputPolicy or a dotted class"
        )
    check_keys("policy_kwargs", config.policy_kwargs, keyword_parameters(policy_class, _POLICY_SET_BY_SB3))
    return {
        **config.algo_kwargs,
        "replay_buffer_class": buffer_class,
        "replay_buffer_kwargs": dict(config.replay_buffer_kwargs),
        "policy_kwargs": resolve_policy_kwargs(config.policy_kwargs),
        "action_noise": make_action_noise(config, n_actions),
    }


def _check_her_kwargs(kwargs: dict[str, Any]) -> None:
    """HER's settings, which SB3 would only trip over in the buffer (a ZeroDivisionError, a bare KeyError)."""
    n_sampled_goal = kwargs.get("n_sampled_goal", 4)
    if isinstance(n_sampled_goal, bool) or not isinstance(n_sampled_goal, int) or n_sampled_goal < 0:
        raise UsageError(
            f"replay_buffer_kwargs.n_sampled_goal must be an integer >= 0 (relabelled goals per real one; 4 gives "
            f"HER's 0.8), got {n_sampled_goal!r}"
        )
    strategy = kwargs.get("goal_selection_strategy", "future")
    if isinstance(strategy, str) and strategy not in KEY_TO_GOAL_STRATEGY:
        raise UsageError(
            f"replay_buffer_kwargs.goal_selection_strategy must be one of {', '.join(KEY_TO_GOAL_STRATEGY)}, got "
            f"{strategy!r}{did_you_mean(strategy, KEY_TO_GOAL_STRATEGY)}"
        )


def _policy(config: ExperimentConfig) -> Any:
    if "." not in config.policy:  # an alias of the algorithm (MultiInputPolicy)
        return config.policy
    return resolve_allowed(
        config.policy, "policy", BasePolicy, SB3_PACKAGES, "stable_baselines3.td3.policies.MultiInputPolicy"
    )


def build_envs(
    config: ExperimentConfig, env_id: str, seed: int, representation: Representation
) -> tuple[LatentGoalWrapper, VecMonitor, VecEnv | None]:
    """The latent training env (with its monitor, no file yet) and the pixel evaluation env.

    :param config: the experiment config
    :param env_id: the env id
    :param seed: the run's seed
    :param representation: the representation the wrapper encodes with
    :return: (latent env, its VecMonitor, evaluation env or ``None`` when evaluation is off)
    """
    venv = make_pixel_venv(env_id, config.n_envs, seed, config.pixel_env_kwargs)
    with user_errors("goal_strategy"):
        strategy = make_goal_strategy(config.goal_strategy, **config.goal_strategy_kwargs)
    with user_errors("latent_reward"):
        latent_env = LatentGoalWrapper(venv, representation, goal_strategy=strategy, seed=seed, **config.latent_reward)
    with warnings.catch_warnings():  # make_vec_env's per-env Monitor is expected under the VecMonitor
        warnings.filterwarnings("ignore", message="The environment is already wrapped with a `Monitor`")
        monitor = VecMonitor(latent_env, info_keywords=MONITOR_INFO_KEYWORDS)
    eval_env = None
    if config.evaluation["eval_freq"] > 0:
        eval_env = make_pixel_venv(env_id, config.evaluation["n_eval_envs"], seed + 10_000, config.pixel_env_kwargs)
    return latent_env, monitor, eval_env


def physical_memory() -> int:
    """This machine's memory in bytes."""
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _size(n_bytes: float) -> str:
    """``6.9 TB``: a byte count in decimal units."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n_bytes < 1000 or unit == "PB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1000
    raise AssertionError("unreachable")


def check_memory(config: ExperimentConfig, buffer_size: int, batch_size: int) -> None:
    """Refuse a run whose arrays cannot fit in this machine's memory, before any is allocated.

    The estimate is an order of magnitude: the replay buffer, the envs, the evaluation and the
    representation, each from the bytes per item of the class that holds it.

    :param config: the experiment config
    :param buffer_size: the replay buffer's size (the yml's or the algorithm's default)
    :param batch_size: the minibatch size (likewise): each gradient step allocates one
    :raises UsageError: naming the largest part and the estimate
    """
    rep = config.representation
    frame = (rep.image_size, rep.image_size, 3)
    transition = DRAGBuffer.transition_bytes(frame, rep.latent_dim)
    sampled = DRAGBuffer.transition_bytes((0,), rep.latent_dim) + 8  # latents, action, flags and the int64 index
    with user_errors("representation"):
        representation = Representation.tensor_bytes(rep)
    evaluation = config.evaluation
    evaluated = evaluation["eval_freq"] > 0
    n_eval_envs, n_goals = (evaluation["n_eval_envs"], evaluation["n_goals"]) if evaluated else (0, 0)
    parts = [
        (buffer_size * transition, f"buffer_size {buffer_size} x {_size(transition)} per transition "
                                   f"(a {rep.image_size}x{rep.image_size}x3 frame, 6 latents of representation.latent_dim {rep.latent_dim})"),
        (batch_size * sampled, f"batch_size {batch_size} x {_size(sampled)} per sampled transition"),
        (config.n_envs * ENV_BYTES, f"n_envs {config.n_envs} (--n-envs) x {_size(ENV_BYTES)}"),
        (n_eval_envs * ENV_BYTES, f"evaluation.n_eval_envs {n_eval_envs} (--n-eval-envs) x {_size(ENV_BYTES)}"),
        (CoverageEvalCallback.evaluation_bytes(n_goals, frame), f"evaluation.n_goals {n_goals} (--eval-episodes)"),
        (representation, f"the VAE of representation.latent_dim {rep.latent_dim}"),
    ]  # fmt: skip
    total, memory = sum(n for n, _ in parts), physical_memory()
    if total > memory:
        largest, what = max(parts)
        raise UsageError(
            f"the run needs ~{_size(total)} of memory, more than this machine's {_size(memory)}: "
            f"~{_size(largest)} for {what}; lower it"
        )


def build_training(
    config: ExperimentConfig,
    algo: str,
    env_id: str,
    seed: int,
    device: str,
    verbose: int,
    trained_agent: str | None = None,
) -> Training:
    """Build a new run's objects, or continue a trained agent (``-i``) in a new run.

    :param config: the experiment config
    :param algo: ``td3``, ``sac`` or ``tqc``
    :param env_id: the env id
    :param seed: the run's seed
    :param device: a torch device name
    :param verbose: SB3 verbosity
    :param trained_agent: a model ``.zip``; ``representation.pt`` beside it is required, and
        ``replay_buffer.npz`` beside it is loaded when present (rl-zoo's ``-i``)
    :raises UsageError: for any invalid setting (nothing is written)
    """
    algo_class = resolve_dotted(ALGO_CLASSES[algo], "--algo")
    defaults = inspect.signature(algo_class).parameters
    buffer_size, batch_size = (config.algo_kwargs.get(k, defaults[k].default) for k in ("buffer_size", "batch_size"))
    check_memory(config, buffer_size, batch_size)
    if trained_agent is None:
        with user_errors("representation"):
            representation = Representation(config.representation, device=device, seed=seed)
    else:
        representation = load_agent_representation(Path(trained_agent), config, device)
    latent_env, monitor, eval_env = build_envs(config, env_id, seed, representation)
    arguments = _algo_arguments(config, algo_class, int(np.prod(monitor.action_space.shape or ())))
    if trained_agent is None:
        with user_errors("algorithm settings"):
            model = algo_class(_policy(config), monitor, seed=seed, device=device, verbose=verbose, **arguments)
    else:
        model = load_model(
            Path(trained_agent), algo, config, monitor, device, "-i/--trained-agent", seed=seed, verbose=verbose
        )
        broken = nonfinite_tensors(model.policy) + [f"representation {name}" for name in representation.nonfinite_parameters()]
        if broken:
            raise UsageError(
                f"-i/--trained-agent: {trained_agent!r} holds NaN/inf ({describe(broken)}); continue from an earlier checkpoint's model"
            )
        old_buffer = Path(trained_agent).with_name(OLD_REPLAY_BUFFER_FILE)
        if old_buffer.exists() and not Path(trained_agent).with_name(REPLAY_BUFFER_FILE).exists():
            raise UsageError(f"-i/--trained-agent: {str(old_buffer)!r} {pickle_refusal(old_buffer.parent)}")
        buffer = Path(trained_agent).with_name(REPLAY_BUFFER_FILE)
        if buffer.exists():
            with user_errors(f"-i/--trained-agent: {str(buffer)!r} is unreadable"):
                load_replay_buffer(model, buffer, truncate_last_traj=True)
    return Training(model, representation, latent_env, monitor, eval_env)


#: what SB3 pickles into a model's ``data`` that changes while it trains (the rest follows from the config)
RUNTIME_KEYS = (
    "_last_obs",
    "_last_original_obs",
    "_last_episode_starts",
    "ep_info_buffer",
    "ep_success_buffer",
    "action_noise",
)


def pickle_refusal(folder: Path) -> str:
    """The end of the one line that refuses a pickled file written before run folders held none."""
    return (
        "is a pickle (from before run folders held none), and loading a pickle can run code; if you trust "
        f"whoever wrote it, convert the run with: python -m sb3_drag.zoo.cli.convert --trust-pickle {str(folder)!r}"
    )


def model_runtime(model: OffPolicyAlgorithm) -> dict[str, Any]:
    """The :data:`RUNTIME_KEYS` of ``model`` as plain data (a checkpoint's ``state.pt`` keeps them)."""
    return {key: snapshot(getattr(model, key)) for key in RUNTIME_KEYS}


def load_model(
    path: Path,
    algo: str,
    config: ExperimentConfig,
    env: VecEnv,
    device: str,
    what: str,
    runtime: dict[str, Any] | None = None,
    with_buffer: bool = True,
    **kwargs: Any,
) -> OffPolicyAlgorithm:
    """SB3's ``load`` of a model ``.zip`` without unpickling anything from it.

    SB3 cloudpickles some of a model's ``data`` (classes, spaces, schedules, the last
    observation); every such key is given to ``load`` as a ``custom_objects`` entry, so that no
    pickle in the file is read: the :data:`RUNTIME_KEYS` from ``runtime`` (a checkpoint's), the
    others from a model built from ``config`` and not set up. The weights are ``.pth`` files,
    which SB3 reads with ``weights_only=True``.

    :param path: the ``.zip``
    :param algo: ``td3``, ``sac`` or ``tqc``
    :param config: the run's configuration
    :param env: the env the model acts in
    :param device: a torch device name
    :param what: where the file came from, for messages (``"--resume"``)
    :param runtime: :func:`model_runtime` of the saved model; ``None``: SB3's start values
    :param with_buffer: build the config's replay buffer (``False``: SB3's DictReplayBuffer of latents, to act only)
    :param kwargs: passed on to ``load``
    :raises UsageError: in one line, when the file is no model ``train.py`` writes or does not fit ``config``
    """
    algo_class = resolve_dotted(ALGO_CLASSES[algo], "--algo")
    arguments = _algo_arguments(config, algo_class, int(np.prod(env.action_space.shape or ())))
    with user_errors(f"{what}: {str(path)!r} does not fit the run's config"):
        fresh = algo_class(_policy(config), env, device=device, _init_setup_model=False, **arguments)
        fresh._setup_lr_schedule()
        fresh._convert_train_freq()
    with user_errors(f"{what}: {str(path)!r} is no model zip"), zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    custom: dict[str, Any] = {} if with_buffer else {"replay_buffer_class": None, "replay_buffer_kwargs": {}}
    for key in (k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v):
        if key in custom:
            continue
        if key in RUNTIME_KEYS:
            custom[key] = None if runtime is None else restore(getattr(fresh, key), runtime[key])
        elif hasattr(fresh, key):
            custom[key] = getattr(fresh, key)
        else:
            raise UsageError(f"{what}: {str(path)!r} holds a pickled {key!r}, which train.py never writes; it was not loaded")
    with user_errors(f"{what}: {str(path)!r} does not fit the run's config"):
        return algo_class.load(path, env=env, device=device, custom_objects=custom, **kwargs)


def save_replay_buffer(model: OffPolicyAlgorithm, path: Path) -> None:
    """Write the model's replay buffer as arrays and a JSON header (:func:`sb3_drag.plain.save_arrays`)."""
    save_arrays(snapshot(model.replay_buffer), path)


def load_replay_buffer(model: OffPolicyAlgorithm, path: Path, truncate_last_traj: bool) -> None:
    """Put :func:`save_replay_buffer`'s file into the model's (fresh) replay buffer, as SB3's
    ``load_replay_buffer`` does with a pickle: attach the env, close the unfinished episodes.

    :raises ValueError: when the file is no such buffer, or another run's
    """
    buffer = model.replay_buffer
    assert isinstance(buffer, DRAGBuffer), "train.py builds a DRAGBuffer"
    restore(buffer, load_arrays(path))
    buffer.set_env(model.get_env())  # type: ignore[arg-type]
    if truncate_last_traj:
        with warnings.catch_warnings():  # SB3 warns that the last trajectory is truncated: here that is the point
            warnings.filterwarnings("ignore", message="The last trajectory in the replay buffer will be truncated")
            buffer.truncate_last_trajectory()
    buffer.device = model.device


def load_agent_representation(agent: Path, config: ExperimentConfig, device: str) -> Representation:
    """The ``representation.pt`` beside a trained agent, checked against the yml's representation.

    :param agent: the model ``.zip``
    :param config: the experiment config
    :param device: a torch device name
    """
    if agent.suffix != ".zip" or not agent.is_file():
        raise UsageError(f"-i/--trained-agent: no such model file {str(agent)!r}; give a .zip written by train.py")
    path = agent.with_name(REPRESENTATION_FILE)
    if not path.is_file():
        raise UsageError(
            f"-i/--trained-agent: no representation.pt beside {str(agent)!r}; the agent is useless without its encoder"
        )
    with file_errors(f"-i/--trained-agent: {str(path)!r} is unreadable"):
        representation = Representation.load(path, device=device)
    saved, wanted = representation.config.to_dict(), config.representation.to_dict()
    diff = {k: (saved[k], wanted[k]) for k in saved if saved[k] != wanted[k]}
    if diff:
        shown = ", ".join(f"{k}: {a!r} (saved) vs {b!r} (yml)" for k, (a, b) in diff.items())
        raise UsageError(
            f"-i/--trained-agent: its representation was trained with other settings ({shown}); make the yml match"
        )
    return representation


def build_callbacks(
    training: Training, config: ExperimentConfig, run_dir: Path, phase_threads: int | None, verbose: int
) -> tuple[RepresentationCallback, CoverageEvalCallback | None]:
    """The representation-phase callback and the coverage evaluation (``None`` when disabled).

    :param training: the run's objects
    :param config: the experiment config
    :param run_dir: where ``representation.pt``, ``evaluations.npz`` and ``best_model.zip`` go
    :param phase_threads: torch threads of the phases (``None``: the process's)
    :param verbose: 1 prints a line per phase and per evaluation
    """
    rep_callback = RepresentationCallback(
        training.representation,
        schedule=config.representation_schedule,
        save_path=str(run_dir),
        phase_threads=phase_threads,
        verbose=verbose,
    )
    eval_callback = None
    if training.eval_env is not None:
        evaluation = {key: value for key, value in config.evaluation.items() if key != "n_eval_envs"}
        with user_errors("evaluation"):
            eval_callback = CoverageEvalCallback(
                training.eval_env, training.representation, log_path=str(run_dir), best_model_save_path=str(run_dir),
                verbose=verbose, **evaluation,
            )  # fmt: skip
    return rep_callback, eval_callback

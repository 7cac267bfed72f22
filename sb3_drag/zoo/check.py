"""``python -m sb3_drag.check ENV_ID``: does the VAE see the agent? A verdict before any RL time is spent.

A fresh representation with the run's settings (``zoo_configs/<algo>.yml``, ``-params``) trains
``--phases`` phases on frames of valid states drawn uniformly (``sample_valid_states``; an env
without it gives the frames and ``info["state"]`` of random-action rollouts), and after each phase
the acting latents of held-out states are read out (:mod:`sb3_drag.readout`). It prints the table,
the likelihood's gain, and one verdict line: sees the agent (exit status 0), still learning (0), or
blind with what to try (exit status 1). Bad input: one line, exit status 2.

    python -m sb3_drag.check sb3_drag/PixelPointMaze-UMaze-v0 -params representation.likelihood:gaussian_learned
    python -m sb3_drag.check my_envs/Dot-v0 --gym-packages my_envs --frames dot.png
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from sb3_drag.checks import USAGE_EXIT_CODE, UsageError, check_choice, user_errors
from sb3_drag.zoo.cli.assembly import env_parameters
from sb3_drag.zoo.cli.main import import_gym_packages
from sb3_drag.zoo.config import ExperimentConfig, default_conf_file, load_experiment_config
from sb3_drag.envs.base import PixelEnv
from sb3_drag.readout import (
    PhaseReadout,
    likelihood_gain,
    local_latent_scales,
    radius_is_off,
    read_phases,
    reward_agreement,
    verdict,
)
from sb3_drag.representation import Representation, methods
from sb3_drag.zoo.yml import parse_key_values

#: exit status of a blind verdict
BLIND_EXIT_CODE = 1


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="python -m sb3_drag.check", description=__doc__.split("\n\n")[0])
    parser.add_argument("env", help="gym id of the env (sb3_drag/... or one of --gym-packages)")
    parser.add_argument("--algo", default="td3", help="which zoo_configs/<algo>.yml gives the settings (default td3)")
    parser.add_argument("--method", default="rig", help="representation method (default rig, the fastest phases)")
    parser.add_argument("-conf", "--conf-file", help="a yml file instead of zoo_configs/<algo>.yml")
    parser.add_argument("-params", "--hyperparams", nargs="+", default=[], help="key:value overrides, as train.py's")
    parser.add_argument("--env-kwargs", nargs="+", default=[], help="key:value env kwargs, as train.py's")
    parser.add_argument("--gym-packages", nargs="+", default=[], help="modules to import that register envs")
    parser.add_argument("--phases", type=int, default=6, help="representation phases (default 6)")
    parser.add_argument("--pool", type=int, default=1000, help="training frames (default 1000)")
    parser.add_argument("--held-out", type=int, default=500, help="held-out frames of the readout (default 500)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the states, the VAE and the draws")
    parser.add_argument("--num-threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--frames", help="write a PNG: held-out frames, their reconstructions, decoded prior goals")
    parser.add_argument("--json", help="write the readout and the verdict as JSON")
    return parser


def _load_config(args: argparse.Namespace) -> ExperimentConfig:
    import_gym_packages(args.gym_packages)
    for flag in ("phases", "pool", "held_out", "num_threads"):
        if getattr(args, flag) < 1:
            raise UsageError(f"--{flag.replace('_', '-')} must be >= 1, got {getattr(args, flag)}")
    overrides = parse_key_values(args.hyperparams, "-params")
    overrides.update({f"env_kwargs.{k}": v for k, v in parse_key_values(args.env_kwargs, "--env-kwargs").items()})
    return experiment_config(args.env, args.algo, args.method, overrides, args.conf_file)


def experiment_config(
    env_id: str, algo: str, method: str, overrides: dict[str, Any], conf_file: str | Path | None = None
) -> ExperimentConfig:
    """The run's configuration as ``train.py`` resolves it (``zoo_configs/<algo>.yml`` unless ``conf_file``).

    :raises UsageError: for an unknown env id or method, or any bad setting
    """
    if env_id not in gym.registry:
        raise UsageError(f"unknown env id {env_id!r}; register it in a module and pass --gym-packages MODULE")
    check_choice("--method", method, methods())
    path = Path(conf_file) if conf_file else default_conf_file(algo)
    return load_experiment_config(path, env_id, algo, method, overrides)


def make_env(env_id: str, config: ExperimentConfig) -> gym.Env:
    """The env with the representation's frame size where it takes one (the sb3_drag envs do)."""
    takes_size = "image_size" in (env_parameters(env_id) or [])
    with user_errors("--env-kwargs"):
        return gym.make(env_id, **(config.pixel_env_kwargs if takes_size else config.env_kwargs))


def _rollout_frames(env: gym.Env, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` frames of random-action episodes with their ``info["state"]``."""
    frames: list[np.ndarray] = []
    states: list[np.ndarray] = []
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    while len(frames) < n:
        if "state" not in info:
            raise UsageError(
                "the env's info has no 'state': the check reads the latents out against the true state; "
                "return info['state'] from reset and step (docs: PixelEnv)"
            )
        frames.append(obs)
        states.append(np.asarray(info["state"], dtype=np.float64).ravel())
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, info = env.reset()
    return np.stack(frames), np.stack(states)


def frames_and_states(env: gym.Env, n_pool: int, n_held_out: int, seed: int) -> tuple[np.ndarray, ...]:
    """(pool, pool states, held-out frames, held-out states) and how they were drawn.

    Uniform valid states where the env is a :class:`~sb3_drag.envs.PixelEnv`; else random-action
    rollouts, shuffled and split (their frames are what a random agent sees, not the whole space).
    """
    base = env.unwrapped
    if isinstance(base, PixelEnv):
        pool_states = base.sample_valid_states(n_pool, seed)
        states = base.sample_valid_states(n_held_out, seed + 1)
        return base.render_states(pool_states), pool_states, base.render_states(states), states
    print(f"{type(base).__name__} is not a PixelEnv (no sample_valid_states): frames of random-action rollouts")
    frames, states = _rollout_frames(env, n_pool + n_held_out, seed)
    order = np.random.default_rng(seed).permutation(len(frames))
    pool, held_out = order[:n_pool], order[n_pool:]
    return frames[pool], states[pool], frames[held_out], states[held_out]


def _check_frames(frames: np.ndarray, image_size: int) -> None:
    if frames.ndim != 4 or frames.shape[1:] != (image_size, image_size, 3) or frames.dtype != np.uint8:
        raise UsageError(
            f"the env's frames are {frames.dtype} {frames.shape[1:]} but the VAE takes uint8 ({image_size}, {image_size}, 3): "
            "set -params representation.image_size to the frames' side, or render uint8 RGB frames"
        )


def write_frames_png(representation: Representation, frames: np.ndarray, path: str | Path, n: int = 8) -> None:
    """One PNG of three rows: ``n`` held-out frames, their reconstructions, and ``n`` decoded prior goals."""
    import matplotlib.pyplot as plt

    shown = frames[:n]
    rows = [shown, representation.decode(representation.encode(shown)), representation.decode(representation.sample_prior(n))]
    plt.imsave(path, np.concatenate([np.concatenate(list(row), axis=1) for row in rows], axis=0))


def success_radius_line(scales: np.ndarray, env_delta: float | None, threshold: float) -> str:
    """The latent reward's radius against the env's success radius δ, both in latent units, in one line.

    :param scales: latent units per state unit around each held-out state (:func:`~sb3_drag.readout.local_latent_scales`)
    :param env_delta: the env's δ (``success_threshold``, which the coverage uses), or ``None`` if it has none
    :param threshold: the latent reward's radius, ``latent_reward.distance_threshold``
    """
    scale, low, high = (float(v) for v in np.nanpercentile(scales, [50, 10, 90]))
    if not scale > 0:
        return f"latent scale: {scale:.2f} latent units per state unit: the latents do not move with the state"
    line = (
        f"latent scale: {scale:.2f} latent units per state unit ({low:.2f}-{high:.2f} over 80 % of the states); "
        f"latent_reward.distance_threshold {threshold:g} is {threshold / scale:.2f} state units"
    )
    if env_delta is None:
        return line
    matched = env_delta * scale
    line += f", the env's success radius δ = {env_delta:g} is {matched:.2f} latent units"
    if radius_is_off(threshold, matched):
        line += f": to reward what the coverage counts, set -params latent_reward.distance_threshold:{matched:.2f}"
    return line


def agreement_line(latents: np.ndarray, states: np.ndarray, threshold: float, env_delta: float, scale: float) -> str:
    """The latent reward's precision and recall against the env's success (:func:`~sb3_drag.readout.reward_agreement`),
    at the configured radius and at the env's δ in latent units."""
    parts = []
    for name, radius in (("at distance_threshold", threshold), ("at δ in latent units", env_delta * scale)):
        precision, recall = reward_agreement(latents, states, radius, env_delta)
        parts.append(f"{name} {radius:.2f}: precision {precision:.2f}, recall {recall:.2f}")
    return "the latent reward against the env's success (pairs of held-out states): " + "; ".join(parts)


def _row(row: PhaseReadout) -> str:
    dims = " ".join(f"{k:.2f}" for k in row.kl_per_dim)
    return (
        f"| {row.phase} | {row.recon:.1f} | {row.kl:.2f} | {dims} | {row.r2_linear:.2f} | {row.r2_knn:.2f} "
        f"| {row.ess:.0f} | {row.weight_max:.2f} | {row.phase_time:.0f} |"
    )


def check(args: argparse.Namespace) -> int:
    """Run the check of parsed ``args``; the exit status (0 sees or still learning, 1 blind)."""
    config = _load_config(args)
    rep_config = config.representation
    env = make_env(args.env, config)
    pool, pool_states, frames, states = frames_and_states(env, args.pool, args.held_out, args.seed)
    env.close()
    _check_frames(pool, rep_config.image_size)
    gain = likelihood_gain(pool, rep_config.likelihood, rep_config.gaussian_std)
    print(
        f"{args.env}, {args.method}, {rep_config.image_size} px, {rep_config.likelihood} likelihood, β = {rep_config.beta:g}, "
        f"d = {rep_config.latent_dim}; {len(pool)} training frames, {len(frames)} held out, seed {args.seed}"
    )
    print(f"the likelihood's gain (the most a code can gain): {gain:.0f} nats a frame")
    print(
        f"| phase | recon | KL | KL per dim | R² linear | R² 10-NN | ESS of {rep_config.batch_size} | weight max | s |\n"
        "|---|---|---|---|---|---|---|---|---|",
        flush=True,
    )
    torch.set_num_threads(args.num_threads)
    representation, rows = read_phases(
        rep_config, pool, pool_states, frames, states, args.phases, args.seed, lambda row: print(_row(row), flush=True)
    )
    sees, line = verdict(rows, gain, rep_config.likelihood)
    encodings = representation.encode(frames)
    scales = local_latent_scales(encodings, states)
    env_delta = getattr(env.unwrapped, "success_threshold", None)
    threshold = config.latent_reward["distance_threshold"]  # completed with LatentGoalWrapper's default
    print(success_radius_line(scales, env_delta, threshold))
    if env_delta is not None:
        print(agreement_line(encodings, states, threshold, env_delta, float(np.nanmedian(scales))))
    print(line)
    if args.frames:
        write_frames_png(representation, frames, args.frames)
        print(f"frames: {args.frames} (rows: held-out frames, their reconstructions, decoded prior goals)")
    if args.json:
        record: dict[str, Any] = {
            "env": args.env,
            "settings": rep_config.to_dict(),
            "gain": gain,
            "latent_scale": float(np.nanmedian(scales)),
            "sees": sees,
            "verdict": line,
        }
        Path(args.json).write_text(json.dumps({**record, "phases": [dataclasses.asdict(r) for r in rows]}, indent=1))
    return 0 if sees else BLIND_EXIT_CODE


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit status."""
    try:
        return check(build_parser().parse_args(argv))
    except UsageError as e:
        print(f"python -m sb3_drag.check: error: {e}", file=sys.stderr)
        return USAGE_EXIT_CODE


if __name__ == "__main__":
    sys.exit(main())

"""Does the VAE see the agent? Phases on uniform valid frames of one env, then a readout of the latents.

For each β, a fresh :class:`~sb3_drag.Representation` with the env's cpu-scale settings
(``zoo_configs/<algo>.yml``) trains ``--phases`` phases on a fixed pool of frames of states drawn
uniformly over the valid states, and refits its acting coordinates on the pool as the agent's
callback does. First it prints what a latent code can gain at all: the likelihood's cost of the
pool drawn exactly against drawn as its mean frame. After each phase it reports:

- ``s``: the spread of the VAE's own encodings (the refit's scale, ``standardize_latents``); a
  spread near 0 means every frame gets the same latent, which the refit then blows up to unit spread;
- R²: how well the acting latents of held-out valid states predict the true state (5-fold linear
  regression and 10 nearest neighbours); near 1 the latent space is a map of the states.

    python benchmarks/vae_readout.py --env sb3_drag/PixelReachHardWalls-v0 --betas 0.7 0.1 --phases 6
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np
from sklearn.linear_model import LinearRegression
from sklearn.model_selection import cross_val_score
from sklearn.neighbors import KNeighborsRegressor

import sb3_drag  # noqa: F401  (registers the ids)
from sb3_drag.config import load_experiment_config
from sb3_drag.envs import get_pixel_env
from sb3_drag.representation import Representation, RepresentationConfig

REPO = Path(__file__).resolve().parents[1]


def state_r2(latents: np.ndarray, states: np.ndarray) -> tuple[float, float]:
    """5-fold R² of the true states predicted from the latents: linear, and 10 nearest neighbours."""
    linear = cross_val_score(LinearRegression(), latents, states, cv=5, scoring="r2").mean()
    neighbours = cross_val_score(KNeighborsRegressor(10), latents, states, cv=5, scoring="r2").mean()
    return float(linear), float(neighbours)


def bernoulli_costs(frames: np.ndarray) -> tuple[float, float]:
    """The VAE likelihood's reconstruction cost of frames (nats a frame, pixels / 255 as targets): drawn exactly, and drawn as their mean frame.

    Their difference is the most any latent code can gain on these frames; the KL term prices the code.

    :param frames: uint8 (N, H, W, 3)
    """
    x = frames.astype(np.float64) / 255.0

    def cost(p: np.ndarray) -> float:
        p = np.clip(p, 1e-12, 1 - 1e-12)
        return float(-(x * np.log(p) + (1 - x) * np.log(1 - p)).sum(axis=(1, 2, 3)).mean())

    return cost(x), cost(np.broadcast_to(x.mean(axis=0), x.shape))


def readout(
    config: RepresentationConfig, pool: np.ndarray, frames: np.ndarray, states: np.ndarray, phases: int, seed: int
) -> list[dict[str, float]]:
    """Train ``phases`` phases on ``pool``; after each, the phase's losses, the encodings' spread and the R² on ``frames``.

    :param config: the representation's settings (``standardize_latents`` on, so the refit measures the spread)
    :param pool: uint8 training frames (N, H, W, 3)
    :param frames: uint8 held-out frames of ``states``
    :param states: their true states (M, state_dim)
    :param phases: number of phases
    :param seed: seed of the representation and of the minibatch draws
    """
    if not config.standardize_latents:
        raise ValueError("the readout measures the spread through the refit: use a config with standardize_latents")
    representation, rng, rows = Representation(config=config, seed=seed), np.random.default_rng(seed), []
    for phase in range(1, phases + 1):
        stats = representation.train_phase(lambda n: pool[rng.integers(len(pool), size=n)])
        representation.fit_coordinates(pool)
        spread = 1.0 / float(np.linalg.norm(representation.alignment, axis=0).mean())
        linear, neighbours = state_r2(representation.encode(frames), states)
        rows.append(
            {
                "phase": phase,
                "recon": stats["recon"],
                "kl": stats["kl"],
                "s": spread,
                "r2_linear": linear,
                "r2_knn": neighbours,
            }
        )
    return rows


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="sb3_drag/PixelReachHardWalls-v0", help="gym id of a pixel env")
    parser.add_argument("--algo", default="td3", help="which zoo_configs/<algo>.yml gives the settings")
    parser.add_argument("--method", default="rig", help="representation method")
    parser.add_argument("--betas", nargs="+", type=float, help="β values (default: the yml's)")
    parser.add_argument("--phases", type=int, default=6, help="phases per β")
    parser.add_argument("--pool", type=int, default=1000, help="training frames")
    parser.add_argument("--held-out", type=int, default=500, help="frames of the readout")
    parser.add_argument("--seed", type=int, default=0, help="seed of the states, the VAE and the draws")
    args = parser.parse_args(argv)
    experiment = load_experiment_config(REPO / "zoo_configs" / f"{args.algo}.yml", args.env, args.algo, args.method)
    env = get_pixel_env(gym.make(args.env, **experiment.pixel_env_kwargs))
    pool = env.render_states(env.sample_valid_states(args.pool, args.seed))
    states = env.sample_valid_states(args.held_out, args.seed + 1)
    frames = env.render_states(states)
    print(f"{args.env}, {args.method}, {args.pool} pool frames, {args.held_out} held out, seed {args.seed}")
    exact, mean_frame = bernoulli_costs(pool)
    print(
        f"reconstruction of the pool: {exact:.0f} nats a frame drawn exactly, {mean_frame:.0f} as the mean frame (gain {mean_frame - exact:.0f})"
    )
    print("| β | phase | recon | KL | s (encodings' spread) | R² linear | R² 10-NN |\n|---|---|---|---|---|---|---|")
    for beta in args.betas or [experiment.representation.beta]:
        config = dataclasses.replace(experiment.representation, beta=beta)
        for row in readout(config, pool, frames, states, args.phases, args.seed):
            print(
                f"| {beta:g} | {row['phase']:.0f} | {row['recon']:.1f} | {row['kl']:.2f} | {row['s']:.3g} "
                f"| {row['r2_linear']:.3f} | {row['r2_knn']:.3f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()

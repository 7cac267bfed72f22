"""Look at a latent map: the encodings of held-out valid states, coloured by the state, and where the latent
reward fires for states far from the goal.

The check's representation (`python -m sb3_drag.check`: the env's ``td3.yml`` settings, ``--phases``
phases on 1,000 frames of uniform valid states), then on its 500 held-out states:

- a figure of three panels: the states, their latents (both coloured by the state's x), and the local
  latent scale at each state (:func:`sb3_drag.readout.local_latent_scales`);
- for each latent radius, the latent reward's false pairs: pairs of states within the radius in latent
  space but at least δ apart in state, with their state distances (a map that folds the free space puts
  far states side by side, and the reward fires across a wall).

    python benchmarks/latent_map.py --env sb3_drag/PixelPointMaze-UMaze-v0 --seed 0 --radius 0.15 0.65 \\
        --out benchmarks/results/umaze-rl/latent-oracle/latent_map_seed0.png
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from sb3_drag.envs import get_pixel_env
from sb3_drag.readout import local_latent_scales, pairwise_gaps, read_phases
from sb3_drag.zoo.check import experiment_config, frames_and_states, make_env
from sb3_drag.zoo.yml import parse_key_values


def false_pairs(latents: np.ndarray, states: np.ndarray, radius: float, delta: float) -> dict[str, float]:
    """Pairs within ``radius`` in latent space: how many, how many of them ≥ δ apart in state, and how far those are."""
    latent_gaps, state_gaps, distinct = pairwise_gaps(latents, states)
    rewarded = (latent_gaps < radius) & distinct
    false = state_gaps[rewarded & (state_gaps >= delta)]
    return {
        "radius": radius,
        "rewarded_pairs": int(rewarded.sum()),
        "false_pairs": int(len(false)),
        "false_median_state_distance": float(np.median(false)) if len(false) else float("nan"),
        "false_beyond_two_delta": float(np.mean(false > 2 * delta)) if len(false) else float("nan"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sb3_drag/PixelPointMaze-UMaze-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--phases", type=int, default=6)
    parser.add_argument("--radius", type=float, nargs="+", default=[0.15])
    parser.add_argument("-params", "--hyperparams", nargs="+", default=[], help="key:value overrides, as train.py's")
    parser.add_argument("--out", required=True, help="the figure (PNG); the numbers go to the same name .json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = experiment_config(args.env, "td3", "rig", parse_key_values(args.hyperparams, "-params"))
    env = make_env(args.env, config)
    delta = float(get_pixel_env(env).success_threshold)
    pool, pool_states, frames, states = frames_and_states(env, 1000, 500, args.seed)
    representation, _ = read_phases(config.representation, pool, pool_states, frames, states, args.phases, args.seed)
    latents = representation.encode(frames)
    scales = local_latent_scales(latents, states)
    record = {
        "env": args.env,
        "seed": args.seed,
        "delta": delta,
        "pairs": [false_pairs(latents, states, r, delta) for r in args.radius],
    }
    print(json.dumps(record))
    with open(args.out.rsplit(".", 1)[0] + ".json", "w") as f:
        json.dump(record, f, indent=1)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    axes[0].scatter(states[:, 0], states[:, 1], c=states[:, 0], s=6, cmap="viridis")
    axes[0].set_title("held-out states (colour: x)")
    axes[1].scatter(latents[:, 0], latents[:, 1], c=states[:, 0], s=6, cmap="viridis")
    axes[1].set_title("their latents, dims 0 and 1 (colour: state x)")
    shown = axes[2].scatter(states[:, 0], states[:, 1], c=scales, s=6, cmap="magma")
    fig.colorbar(shown, ax=axes[2])
    axes[2].set_title("local latent scale (latent units per state unit)")
    for ax in axes:
        ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(args.out, dpi=80)


if __name__ == "__main__":
    main()

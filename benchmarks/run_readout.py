"""What a finished run's own representation sees, and what its latent reward rewards.

For each run folder (``representation.pt``, ``args.yml`` and ``config.yml`` as ``train.py`` leaves them),
on frames of uniform valid states rendered by the run's env (``--fit`` to fit the readout, ``--held-out``
to score it, both drawn from ``--seed``):

- the held-out R² of the true state from the run's acting latents (:func:`sb3_drag.readout.state_r2`);
- the latent scale, latent units per state unit between nearby states (median, 10-90 %);
- the latent reward's precision and recall against the env's success over pairs of held-out states, at the
  run's ``latent_reward.distance_threshold`` (with ``match_success_radius``: the last logged
  ``representation/distance_threshold``) (:func:`sb3_drag.readout.reward_agreement`).

The check (``python -m sb3_drag.check``) reads a representation trained on uniform valid states before any RL;
this reads the one the agent trained with, on its own visited frames::

    python benchmarks/run_readout.py benchmarks/results/arm-rl/pixels/runs --out benchmarks/results/arm-rl/pixels/run_readout.json
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import sb3_drag  # noqa: F401  (registers the envs)
from sb3_drag.readout import local_latent_scales, reward_agreement, state_r2
from sb3_drag.zoo import results


def run_readout(run: results.Run, n_fit: int, n_held_out: int, seed: int) -> dict[str, Any]:
    """The readout of one run's final representation (see the module docstring)."""
    env = run.pixel_env
    config = yaml.safe_load(results.RunPaths.of_existing(run.path).config_file.read_text())
    radius = float(config["latent_reward"]["distance_threshold"])
    _, radii = run.logged("representation/distance_threshold")
    if config["latent_reward"].get("match_success_radius") and len(radii):
        radius = float(radii[-1])  # the radius the run rewarded at after its last phase
    fit_states, states = env.sample_valid_states(n_fit, seed), env.sample_valid_states(n_held_out, seed + 1)
    representation = run.representation
    fit_latents = representation.encode(env.render_states(fit_states))
    latents = representation.encode(env.render_states(states))
    linear, knn = state_r2(fit_latents, fit_states, latents, states)
    scale, low, high = np.nanpercentile(local_latent_scales(latents, states), [50, 10, 90])
    precision, recall = reward_agreement(latents, states, radius, env.success_threshold)
    return {
        "run": str(run.path),
        "method": run.method,
        "seed": run.seed,
        "r2_linear": linear,
        "r2_knn": knn,
        "latent_scale": float(scale),
        "latent_scale_10_90": [float(low), float(high)],
        "distance_threshold": radius,
        "delta_in_latent_units": float(env.success_threshold * scale),
        "reward_precision": None if np.isnan(precision) else precision,  # null: no pair rewarded
        "reward_recall": None if np.isnan(recall) else recall,  # null: no pair within δ
    }


def _share(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="folders holding finished runs")
    parser.add_argument("--fit", type=int, default=1000, help="valid states the R² readout is fitted on")
    parser.add_argument("--held-out", type=int, default=500, help="valid states it is scored on")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fit states (the held-out: seed + 1)")
    parser.add_argument("--out", type=Path, required=True, help="JSON file of the readouts")
    args = parser.parse_args(argv)
    rows = [run_readout(run, args.fit, args.held_out, args.seed) for run in results.find_runs(args.runs)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    for r in rows:
        print(
            f"{r['method']} seed {r['seed']}: R² {r['r2_knn']:.2f} 10-NN / {r['r2_linear']:.2f} linear; latent scale "
            f"{r['latent_scale']:.2f} ({r['latent_scale_10_90'][0]:.2f}-{r['latent_scale_10_90'][1]:.2f}), δ is "
            f"{r['delta_in_latent_units']:.2f} latent units; at distance_threshold {r['distance_threshold']:g}: "
            f"precision {_share(r['reward_precision'])}, recall {_share(r['reward_recall'])}"
        )


if __name__ == "__main__":
    main()

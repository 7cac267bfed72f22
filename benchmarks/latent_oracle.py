"""How far the agent gets in a *fixed, good* latent space: the RL half of the pixel pipeline alone.

The state-based oracle of ``shared/docs/calibration.md`` reaches ~60 % success coverage on
PixelMaze1 in 50k steps; the pixel methods stay near 0 % (``benchmarks/results/README.md``). This
script separates the two halves of that gap. It trains a VAE with the env's ``td3.yml`` settings
(``-params`` overrides them, as ``train.py``'s) once on frames of uniformly drawn valid states (no exploration needed) until its latent map is faithful, freezes it, and trains TD3 + ``DRAGBuffer`` on its
latents with training goals that are the encodings of uniformly drawn valid states (the oracle's
goal distribution, seen through the encoder) or the paper's prior N(0, I). No representation
phase runs during RL, so the latent coordinates never move.

- If the "valid" run approaches the state-based oracle, RL in this latent space works and the gap
  of the pixel methods comes from what they learn online (exploration, goal distribution,
  non-stationary latents).
- If it does not, the latent reward / latent geometry itself is the bottleneck.

    python benchmarks/latent_oracle.py --steps 50000 --goals valid prior
    python benchmarks/latent_oracle.py --goals valid --min-phases 30 --max-phases 30
    python benchmarks/latent_oracle.py --steps 100000 --goals prior --rl oracle   # the state oracle's RL settings
    python benchmarks/latent_oracle.py --env sb3_drag/PixelPointMaze-UMaze-v0 --goals valid --eval-freq 25000 \
        -params latent_reward.distance_threshold:0.65
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise

import sb3_drag  # noqa: F401  (registers the envs)
from sb3_drag import CoverageEvalCallback, DRAGBuffer, LatentGoalWrapper, Representation
from sb3_drag.envs import get_pixel_env
from sb3_drag.readout import latent_scale
from sb3_drag.zoo.check import experiment_config, make_env
from sb3_drag.zoo.config import ExperimentConfig
from sb3_drag.zoo.yml import parse_key_values
from sb3_drag.goals import GoalStrategy, PriorGoalStrategy
from sb3_drag.metrics import trustworthiness
from sb3_drag.policies import ExplorationPolicy


#: RL settings: "pixel" = the pixel runs' (zoo_configs/td3.yml: HER exploration, 0.5 updates per step,
#: the latent reward read from the yml: a new goal at each latent success); "oracle" = the state-based oracle's of shared/docs/calibration.md
#: (plain TD3, 1 update per step, episodes end on success; its -1/0 reward is the 0/1 latent reward here)
RL_SETTINGS: dict[str, dict] = {
    "pixel": dict(
        policy=ExplorationPolicy,
        policy_kwargs=dict(action_l2=1.0, random_action_prob=0.3),
        train_freq=4,
        gradient_steps=2,
        latent_reward=None,
    ),
    "oracle": dict(
        policy="MultiInputPolicy",
        policy_kwargs={},
        train_freq=1,
        gradient_steps=1,
        latent_reward=dict(terminate_on_success=True),
    ),
}

#: frames of uniform valid states the representation is trained on
N_FRAMES = 5000
#: latent maps above this trustworthiness (k = 5) count as faithful (the pixel runs reach 0.90-0.95)
MIN_TRUSTWORTHINESS = 0.9


class EncodedStateGoals(GoalStrategy):
    """Goals = encodings of a fixed pool of uniformly drawn valid states (the oracle's goals in latent space)."""

    def __init__(self, goal_latents: np.ndarray) -> None:
        self.goal_latents = goal_latents

    def sample_goals(self, start_latents: np.ndarray) -> np.ndarray:
        return self.goal_latents[self.rng.integers(0, len(self.goal_latents), len(start_latents))]


def pretrained_representation(
    config: ExperimentConfig, env_id: str, min_phases: int, max_phases: int, seed: int
) -> tuple[Representation, np.ndarray, np.ndarray, int]:
    """A representation with the env's yml settings trained on frames of uniform valid states until its latent map is faithful.

    At least ``min_phases`` phases run, then more until the trustworthiness of the encodings
    w.r.t. the true states exceeds ``MIN_TRUSTWORTHINESS`` (the escape from the collapsed start
    happens at a seed-dependent phase) or ``max_phases`` ran. Returns the representation, the states, their frames and the phase count.
    """
    maze = get_pixel_env(make_env(env_id, config))
    states = maze.sample_valid_states(N_FRAMES, seed)
    frames = maze.render_states(states)
    rep = Representation(config=config.representation, seed=seed)
    draw = np.random.default_rng(seed)
    while rep.n_phases < max_phases:
        rep.train_phase(lambda n: frames[draw.integers(0, len(frames), n)])
        faithful = trustworthiness(states[:1000], rep.encode(frames[:1000])) > MIN_TRUSTWORTHINESS
        if rep.n_phases >= min_phases and faithful:
            break
    return rep, states, frames, rep.n_phases


def run(goals: str, args: argparse.Namespace) -> dict:
    config = experiment_config(args.env, "td3", "rig", parse_key_values(args.hyperparams, "-params"))
    rep, states, frames, phases = pretrained_representation(config, args.env, args.min_phases, args.max_phases, args.seed)
    latents = rep.encode(frames)
    strategy = EncodedStateGoals(latents) if goals == "valid" else PriorGoalStrategy()
    env_kwargs = config.pixel_env_kwargs
    venv = make_vec_env(args.env, n_envs=1, seed=args.seed, env_kwargs=env_kwargs)
    settings = RL_SETTINGS[args.rl]
    latent_reward = dict(config.latent_reward)  # the yml's, as train.py runs it
    if settings["latent_reward"] is not None:  # the oracle's: episodes end at a latent success instead
        latent_reward.pop("new_goal_on_success")
        latent_reward.update(settings["latent_reward"])
    env = LatentGoalWrapper(venv, rep, strategy, seed=args.seed, **latent_reward)
    model = TD3(
        settings["policy"],
        env,
        replay_buffer_class=DRAGBuffer,
        learning_starts=2500,
        batch_size=256,
        train_freq=settings["train_freq"],
        gradient_steps=settings["gradient_steps"],
        gamma=0.98,
        buffer_size=max(args.steps, 10_000),
        seed=args.seed,
        policy_kwargs=dict(net_arch=[256, 256], **settings["policy_kwargs"]),
        action_noise=NormalActionNoise(np.zeros(2), 0.1 * np.ones(2)),
        device="cpu",
    )
    evaluation_kwargs = dict(config.evaluation)
    n_eval_envs = evaluation_kwargs.pop("n_eval_envs")
    evaluation_kwargs.pop("first_eval", None)
    evaluation_kwargs.update(eval_freq=args.eval_freq, **({"n_goals": args.eval_goals} if args.eval_goals else {}))
    eval_env = make_vec_env(args.env, n_envs=n_eval_envs, seed=args.seed + 1, env_kwargs=env_kwargs)
    evaluation = CoverageEvalCallback(eval_env, rep, log_path=args.out, verbose=0, **evaluation_kwargs)
    start = time.perf_counter()
    model.learn(args.steps, callback=evaluation)
    return {
        "goals": goals,
        "rl": args.rl,
        "latent_reward": latent_reward,
        "coverage": [round(float(np.mean(s)), 4) for s in evaluation.successes],
        "timesteps": evaluation.timesteps,
        "trustworthiness_states": round(trustworthiness(states[:1000], latents[:1000]), 3),
        "latent_scale": round(latent_scale(latents[:2000], states[:2000]), 3),
        "latent_std": latents.std(0).round(2).tolist(),
        "vae_phases": phases,
        "minutes": round((time.perf_counter() - start) / 60, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sb3_drag/PixelMaze1-v0")
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--min-phases", type=int, default=10, help="fewest VAE phases on uniform frames before RL")
    parser.add_argument("--max-phases", type=int, default=30, help="most VAE phases on uniform frames before RL")
    parser.add_argument("--goals", nargs="+", choices=["valid", "prior"], default=["valid", "prior"])
    parser.add_argument("--eval-freq", type=int, default=10_000)
    parser.add_argument("--eval-goals", type=int, help="evaluation goals (default: the yml's evaluation.n_goals)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rl", choices=sorted(RL_SETTINGS), default="pixel", help="RL settings (see RL_SETTINGS)")
    parser.add_argument("--out", help="write the evaluations.npz of the run here")
    parser.add_argument(
        "-params", "--hyperparams", nargs="+", default=[], help="key:value overrides of td3.yml, as train.py's"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    for goals in args.goals:
        print(json.dumps(run(goals, args)), flush=True)


if __name__ == "__main__":
    main()

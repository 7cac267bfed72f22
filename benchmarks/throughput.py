"""Agent steps/s of RIG, Skew-Fit and DRAG from pixels vs state-based TD3 + HER, side by side.

Each configuration runs in its own fresh process, one after another, with one torch thread,
the same TD3 settings and the same number of steps; the pixel methods include their
representation phases, latent refreshes and encoding of every frame. Prints steps/s and
the ratios the project tracks (DRAG/RIG wall time, DRAG vs the state-based upper bound),
then times ``refresh_latents`` for a buffer of ``--refresh-transitions`` frames.

    python benchmarks/throughput.py --steps 6000 --phase-every 2000
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np


class StateGoalMaze(gym.Wrapper):
    """The same maze with true (x, y) observations and uniform valid goals (the oracle of calibration.md)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        box = gym.spaces.Box(-0.5, 4.5, (2,), np.float32)
        self.observation_space = gym.spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})
        self.threshold = env.unwrapped.success_threshold

    def _obs(self, info: dict) -> dict:
        state = info["state"].astype(np.float32)
        return {"observation": state, "achieved_goal": state, "desired_goal": self.goal}

    def reset(self, **kwargs):
        _, info = self.env.reset(**kwargs)
        seed = int(self.env.unwrapped.np_random.integers(2**31))
        self.goal = self.env.unwrapped.sample_valid_states(1, seed)[0].astype(np.float32)
        return self._obs(info), info

    def step(self, action):
        _, _, terminated, truncated, info = self.env.step(action)
        obs = self._obs(info)
        info["is_success"] = bool(np.linalg.norm(obs["achieved_goal"] - self.goal) < self.threshold)
        return obs, float(self.compute_reward(obs["achieved_goal"], self.goal, info)), terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, _info):
        return (np.linalg.norm(achieved_goal - desired_goal, axis=-1) < self.threshold).astype(np.float32)


def td3_kwargs(args: argparse.Namespace) -> dict:
    return dict(
        learning_starts=args.learning_starts, batch_size=args.batch_size, train_freq=args.train_freq,
        gradient_steps=args.gradient_steps, gamma=0.98, buffer_size=max(args.steps, 10_000),
        policy_kwargs=dict(net_arch=[args.net_width] * args.net_depth), seed=0, device="cpu",
    )


def run_one(method: str, args: argparse.Namespace) -> dict:
    import torch
    from stable_baselines3 import TD3, HerReplayBuffer
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_drag
    from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation, RepresentationCallback, RepresentationSchedule

    torch.set_num_threads(1)
    env_kwargs = {"image_size": args.image_size}
    if method == "state":
        venv = make_vec_env(args.env, n_envs=1, seed=0, env_kwargs=env_kwargs, wrapper_class=StateGoalMaze)
        model = TD3("MultiInputPolicy", venv, replay_buffer_class=HerReplayBuffer, **td3_kwargs(args))
        callbacks = []
    else:
        rep = Representation(method=method, image_size=args.image_size, seed=0)
        venv = make_vec_env(args.env, n_envs=1, seed=0, env_kwargs=env_kwargs)
        env = LatentGoalWrapper(venv, rep, seed=0)
        model = TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, **td3_kwargs(args))
        callbacks = [RepresentationCallback(rep, RepresentationSchedule(every=args.phase_every), n_shift_states=0)]
    start = time.perf_counter()
    model.learn(args.steps, callback=callbacks)
    wall = time.perf_counter() - start
    phases = sum(cb.representation.n_phases for cb in callbacks)
    return {"method": method, "wall_s": wall, "steps_per_s": args.steps / wall, "phases": phases}


def time_refresh(args: argparse.Namespace) -> dict:
    import torch
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_drag  # noqa: F401
    from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation

    torch.set_num_threads(1)
    n_envs = 50
    rep = Representation(image_size=args.image_size, seed=0)
    env = LatentGoalWrapper(make_vec_env(args.env, n_envs=n_envs, seed=0, env_kwargs={"image_size": args.image_size}), rep)
    buffer = DRAGBuffer(args.refresh_transitions, env.observation_space, env.action_space, env=env, n_envs=n_envs)
    obs = env.reset()
    for _ in range(args.refresh_transitions // n_envs):
        actions = np.random.uniform(-0.95, 0.95, (n_envs, 2)).astype(np.float32)
        next_obs, rewards, dones, infos = env.step(actions)
        buffer.add(obs, next_obs, actions, rewards, dones, infos)
        obs = next_obs
    start = time.perf_counter()
    buffer.refresh_latents()
    return {"transitions": buffer.size() * n_envs, "refresh_s": time.perf_counter() - start}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sb3_drag/PixelMaze1-v0")
    parser.add_argument("--steps", type=int, default=6000)
    parser.add_argument("--phase-every", type=int, default=2000)
    parser.add_argument("--image-size", type=int, default=48)
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--train-freq", type=int, default=4)
    parser.add_argument("--gradient-steps", type=int, default=2)
    parser.add_argument("--net-width", type=int, default=256)
    parser.add_argument("--net-depth", type=int, default=2)
    parser.add_argument("--refresh-transitions", type=int, default=100_000)
    parser.add_argument("--methods", nargs="+", default=["rig", "skewfit", "drag", "state"])
    parser.add_argument("--single", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.single:
        result = time_refresh(args) if args.single == "refresh" else run_one(args.single, args)
        print(json.dumps(result))
        return
    results = {}
    for name in [*args.methods, "refresh"]:
        out = subprocess.run([sys.executable, __file__, *sys.argv[1:], "--single", name], capture_output=True, text=True, check=True)
        results[name] = json.loads(out.stdout.strip().splitlines()[-1])
        print(name, results[name], flush=True)
    print(f"\n{'method':10s} {'wall s':>8s} {'steps/s':>8s}")
    for name in args.methods:
        print(f"{name:10s} {results[name]['wall_s']:8.1f} {results[name]['steps_per_s']:8.1f}")
    if {"rig", "drag"} <= results.keys():
        print(f"DRAG/RIG wall time: {results['drag']['wall_s'] / results['rig']['wall_s']:.3f}  (target <= 1.15)")
    if "skewfit" in results and "rig" in results:
        print(f"Skew-Fit/RIG wall time: {results['skewfit']['wall_s'] / results['rig']['wall_s']:.3f}")
    if {"state", "drag"} <= results.keys():
        print(f"DRAG steps/s / state-based steps/s: {results['drag']['steps_per_s'] / results['state']['steps_per_s']:.3f}  (target >= 0.5)")
    r = results["refresh"]
    print(f"refresh_latents: {r['transitions']} transitions at {args.image_size} px in {r['refresh_s']:.2f} s  (target <= 15 s)")


if __name__ == "__main__":
    main()

"""Bytes per stored transition: DRAGBuffer vs SB3's HerReplayBuffer holding the same frames.

Fills each buffer with real maze transitions (episodes of T = 50) and counts the bytes of
every array the buffer holds (plus DRAGBuffer's terminal frames), divided by its capacity.

    python benchmarks/buffer_memory.py --image-size 82 --transitions 5000
"""

from __future__ import annotations

import argparse

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

import sb3_drag  # noqa: F401  (registers the env ids)
from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation


def buffer_bytes(buffer: HerReplayBuffer) -> int:
    """Bytes of every numpy array held by the buffer (dict-of-array storage included)."""
    total = 0
    for value in vars(buffer).values():
        if isinstance(value, np.ndarray) and value.dtype != object:
            total += value.nbytes
        elif isinstance(value, dict):
            total += sum(v.nbytes for v in value.values() if isinstance(v, np.ndarray))
    return total


def fill(buffer: HerReplayBuffer, env, n: int, to_obs) -> None:
    obs = env.reset()
    for _ in range(n):
        actions = np.random.uniform(-0.95, 0.95, (env.num_envs, 2)).astype(np.float32)
        next_obs, rewards, dones, infos = env.step(actions)
        stored_next = {k: v.copy() for k, v in next_obs.items()}
        for i in np.flatnonzero(dones):
            for k in stored_next:
                stored_next[k][i] = infos[i]["terminal_observation"][k]
        buffer.add(to_obs(obs, infos, "obs_frame"), to_obs(stored_next, infos, "next_frame"), actions, rewards, dones, infos)
        obs = next_obs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--image-size", type=int, default=82)
    parser.add_argument("--transitions", type=int, default=5000)
    args = parser.parse_args()
    size, n = args.image_size, args.transitions
    rep = Representation(image_size=size, channels=(8, 16, 32), dense=(32,))
    env = LatentGoalWrapper(make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=0, env_kwargs={"image_size": size}), rep)
    frame_bytes = size * size * 3
    latent_bytes = 6 * rep.latent_dim * 4  # 3 keys x (obs, next_obs) x float32

    drag = DRAGBuffer(n, env.observation_space, env.action_space, env=env)
    fill(drag, env, n, lambda obs, infos, key: obs)

    image = spaces.Box(0, 255, (size, size, 3), np.uint8)
    rows = [("DRAGBuffer (frames once + latents)", buffer_bytes(drag) + sum(f.nbytes for f in drag.terminal_frames.values()))]
    for label, keys in (
        ("HerReplayBuffer, image observation + latent goals", ("observation",)),
        ("HerReplayBuffer, image observation and image goals", ("observation", "achieved_goal", "desired_goal")),
    ):
        obs_space = spaces.Dict({k: image if k in keys else env.observation_space[k] for k in env.observation_space.spaces})
        her = HerReplayBuffer(n, obs_space, env.action_space, env=env)

        def to_obs(obs, infos, key, keys=keys):
            frames = np.stack([info[key] for info in infos])
            return {k: (frames if k in keys else v) for k, v in obs.items()}

        fill(her, env, n, to_obs)
        rows.append((label, buffer_bytes(her)))

    print(f"image {size}x{size}x3 = {frame_bytes} B per frame; latents {latent_bytes} B per transition; {n} transitions")
    print(f"{'buffer':55s} {'B/transition':>13s} {'x (frame+latents)':>18s} {'vs DRAGBuffer':>14s}")
    reference = rows[0][1] / n
    for label, total in rows:
        per = total / n
        print(f"{label:55s} {per:13.0f} {per / (frame_bytes + latent_bytes):18.3f} {per / reference:14.2f}")


if __name__ == "__main__":
    main()

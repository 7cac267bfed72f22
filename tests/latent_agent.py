"""Tiny latent-goal agents on the first pixel maze, shared by the buffer, wrapper and callback tests."""

from __future__ import annotations

import copy

import numpy as np
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation

ENV_ID = "sb3_drag/PixelMaze1-v0"
SIZE = 48
TINY_REP = dict(image_size=SIZE, channels=(8, 16, 32), dense=(64,), train_size=200, batch_size=50, n_epochs=2)
TINY_AGENT = dict(
    learning_starts=200,
    batch_size=64,
    buffer_size=5_000,
    train_freq=4,
    gradient_steps=1,
    policy_kwargs=dict(net_arch=[32, 32]),
)


def make_agent(method: str, algo=TD3, n_envs: int = 2, seed: int = 0, **wrapper_kwargs):
    rep = Representation(method=method, seed=seed, **TINY_REP)
    venv = make_vec_env(ENV_ID, n_envs=n_envs, seed=seed, env_kwargs={"image_size": SIZE})
    env = LatentGoalWrapper(venv, rep, seed=seed, **wrapper_kwargs)
    model = algo("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, seed=seed, **copy.deepcopy(TINY_AGENT))
    return rep, env, model


def assert_latents_fresh(buffer: DRAGBuffer, rep: Representation) -> None:
    """Stored latents equal a fresh encoding of the stored frames (obs and next obs).

    Encoding one frame and a batch of frames differ by float rounding (~1e-7 at the VAE's own
    scale); standardized latents (unit RMS) scale that up by 1 / the VAE's spread, which is ~1e-3
    for these tiny, briefly trained VAEs, hence 1e-3 (a stale latent is off by O(1)).
    """
    size = buffer.size()
    fresh = rep.encode(buffer.frames[:size].reshape(-1, *rep.image_shape)).reshape(size, buffer.n_envs, -1)
    np.testing.assert_allclose(buffer.observations["observation"][:size], fresh, atol=1e-3)
    np.testing.assert_allclose(buffer.observations["achieved_goal"][:size], fresh, atol=1e-3)
    for (pos, env_idx), frame in buffer.terminal_frames.items():
        np.testing.assert_allclose(
            buffer.next_observations["achieved_goal"][pos, env_idx], rep.encode(frame[None])[0], atol=1e-3
        )
    continuing = [(p, e) for p in range(size - 1) for e in range(buffer.n_envs) if (p, e) not in buffer.terminal_frames]
    for p, e in continuing:
        np.testing.assert_allclose(buffer.next_observations["achieved_goal"][p, e], fresh[p + 1, e], atol=1e-3)


#: the representation section of the tiny yml runs of the CLI tests: 32 px, tiny networks, one epoch a phase
TINY_YML_REPRESENTATION = {
    "image_size": 32,
    "channels": [8, 16],
    "dense": [32],
    "train_size": 100,
    "batch_size": 50,
    "n_epochs": 1,
}

#: a tiny train.py run (``-conf``): 32 px, tiny networks, phases at 100 (learning_starts), 300, ...,
#: evaluations every 300 steps; the CLI tests of enjoy.py and of the progress lines share it
TINY_RUN = {
    "default": {
        "n_timesteps": 400, "learning_starts": 100, "batch_size": 32, "buffer_size": 2000, "train_freq": 4,
        "gradient_steps": 1, "noise_type": "normal", "policy_kwargs": {"net_arch": [32, 32]},
        "representation": dict(TINY_YML_REPRESENTATION),
        "representation_schedule": {"every": 200},
        "evaluation": {"n_goals": 16, "eval_freq": 300, "n_eval_envs": 16},
    }
}  # fmt: skip

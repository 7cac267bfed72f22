"""LatentCache: the latents of Representation.encode, each distinct frame encoded once per encoder."""

from __future__ import annotations

import numpy as np
import pytest
from latent_agent import ENV_ID, SIZE, TINY_REP, make_agent
from stable_baselines3.common.env_util import make_vec_env

from sb3_drag import Representation
from sb3_drag.latent_cache import CacheInterrupted, LatentCache, distinct_frames


def maze_frames(n: int, seed: int = 0) -> np.ndarray:
    """Frames of ``n`` valid states of the first maze, each state twice, shuffled."""
    env = make_vec_env(ENV_ID, n_envs=1, env_kwargs={"image_size": SIZE}).envs[0].unwrapped
    frames = env.render_states(env.sample_valid_states(n, seed))
    return np.random.default_rng(seed).permutation(np.concatenate([frames, frames]))


class CountingRepresentation(Representation):
    """Counts the frames it encodes."""

    encoded = 0

    def encode(self, frames: np.ndarray) -> np.ndarray:
        self.encoded += len(frames)
        return super().encode(frames)


def test_distinct_frames_groups_equal_frames_byte_for_byte() -> None:
    frames = np.zeros((6, 4, 4, 3), np.uint8)
    frames[1, 0, 0, 0] = frames[4, 0, 0, 0] = 1  # frames 1 and 4 equal, differing from 0, 2, 3, 5 by one byte
    frames[5, 3, 3, 2] = 7
    first, inverse = distinct_frames(frames)
    np.testing.assert_array_equal(first, [0, 1, 5])
    np.testing.assert_array_equal(inverse, [0, 1, 0, 0, 1, 2])
    np.testing.assert_array_equal(frames[first[inverse]], frames)


def test_cached_latents_are_those_of_encode_and_each_distinct_frame_is_encoded_once() -> None:
    rep = CountingRepresentation(seed=0, **TINY_REP)
    frames = maze_frames(300)
    cache = LatentCache(rep)
    latents = cache.encode(frames, chunk_size=64)
    n_distinct = len(distinct_frames(frames)[0])
    assert rep.encoded == n_distinct < len(frames)
    np.testing.assert_allclose(latents, rep.encode(frames), rtol=0, atol=1e-5)
    rep.encoded = 0
    again = cache.encode(frames[:50])
    assert rep.encoded == 0  # all seen before
    np.testing.assert_array_equal(again, latents[:50])


def test_a_phase_or_a_loaded_state_empties_the_cache() -> None:
    rep = CountingRepresentation(seed=0, **TINY_REP)
    frames = maze_frames(100)
    cache = LatentCache(rep)
    before = cache.encode(frames)
    rep.train_phase(lambda n: frames[np.random.randint(0, len(frames), n)])
    after = cache.encode(frames)
    assert not np.allclose(after, before)
    np.testing.assert_allclose(after, rep.encode(frames), rtol=0, atol=1e-5)
    other = Representation(seed=1, **TINY_REP)
    other.n_phases = rep.n_phases
    rep.load_state_dict(other.state_dict())  # same phase count, other weights
    np.testing.assert_allclose(cache.encode(frames), other.encode(frames), rtol=0, atol=1e-5)


def test_a_stop_and_the_memory_bound() -> None:
    rep = CountingRepresentation(seed=0, **TINY_REP)
    frames = maze_frames(100)
    calls: list[int] = []
    with pytest.raises(CacheInterrupted):
        LatentCache(rep).encode(frames, chunk_size=10, should_stop=lambda: calls.append(1) or len(calls) > 2)
    assert rep.encoded == 20  # two whole chunks
    unbounded, bounded = LatentCache(rep), LatentCache(rep, max_bytes=frames[0].nbytes * 5)
    unbounded.encode(frames)
    bounded.encode(frames)
    assert len(bounded) == 5 < len(unbounded)
    with pytest.raises(ValueError, match="max_bytes"):
        LatentCache(rep, max_bytes=-1)


def test_the_wrapper_and_the_refresh_give_the_latents_of_encode() -> None:
    rep, env, model = make_agent("rig", n_envs=2)
    model.learn(300)
    buffer = model.replay_buffer
    rep.train_phase(buffer.sample_images)
    assert buffer.refresh_latents()
    assert 0 < len(env.latent_cache) < buffer.size() * buffer.n_envs  # repeated frames encoded once
    size = buffer.size()
    fresh = rep.encode(buffer.frames[:size].reshape(-1, *rep.image_shape)).reshape(size, buffer.n_envs, -1)
    np.testing.assert_allclose(buffer.observations["observation"][:size], fresh, rtol=0, atol=1e-4)
    obs = env.reencode()
    np.testing.assert_allclose(obs["observation"], rep.encode(env.current_frames), rtol=0, atol=1e-4)


def test_the_coverage_evaluation_gives_the_same_outcomes_as_encoding_every_frame(monkeypatch: pytest.MonkeyPatch) -> None:
    from sb3_drag import CoverageEvalCallback

    rep, env, model = make_agent("rig", n_envs=1)
    model.learn(300)
    rep.train_phase(model.replay_buffer.sample_images)  # a trained encoder, a policy that moves
    cb = CoverageEvalCallback(
        make_vec_env(ENV_ID, n_envs=10, seed=5, env_kwargs={"image_size": SIZE}), rep, n_goals=40, eval_freq=0, verbose=0
    )
    cb.init_callback(model)
    cb.threshold = 0.5  # some goals reached early, some not
    cached = cb.rollout_goals()
    monkeypatch.setattr(LatentCache, "encode", lambda self, frames, *args, **kwargs: self.representation.encode(frames))
    direct = cb.rollout_goals()
    assert 0 < cached[0].sum() < len(cached[0])
    np.testing.assert_array_equal(cached[0], direct[0])
    np.testing.assert_array_equal(cached[1], direct[1])
    np.testing.assert_allclose(cached[2], direct[2], rtol=0, atol=1e-5)


def test_a_restored_cache_looks_up_the_latents_it_held_bit_for_bit() -> None:
    frames = maze_frames(20)
    rep = Representation(**TINY_REP, seed=0)
    cache = LatentCache(rep)
    latents = cache.encode(frames, chunk_size=7)  # batches of 7 frames, unlike one frame at a time below
    restored_rep = CountingRepresentation(**TINY_REP, seed=1)
    restored_rep.load_state_dict(rep.state_dict())
    restored = LatentCache(restored_rep)
    restored.load_state_dict(cache.state_dict())
    assert len(restored) == len(cache) == 20
    singly = np.concatenate([restored.encode(frame[None]) for frame in frames])
    assert restored_rep.encoded == 0 and np.array_equal(singly, latents)
    cache.clear()  # as after a phase, before the refresh: a checkpoint of an empty cache
    restored.load_state_dict(cache.state_dict())
    assert len(restored) == 0

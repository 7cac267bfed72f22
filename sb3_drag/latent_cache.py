"""Each distinct frame encoded once per encoder: the latents of frames seen before are looked up.

A maze frame is the background with the agent's square blitted at a pixel position, so a 48 px
maze has at most ~2,300 distinct frames, and a run sees the same ones again and again: each
training step, each step of the 1,000 evaluation episodes and each frame of the replay buffer's
refresh after a phase would otherwise be encoded anew. :class:`LatentCache` encodes only the
frames it has not seen under the current encoder and looks the others up; the latents are those
of :meth:`Representation.encode` (the same network on the same frame; only the batch it was
encoded in differs, which changes float32 results by ~1e-8 at most: ``tests/test_latent_cache.py``).

The encoder the agent sees changes only in a representation phase or when a state is loaded;
the cache is emptied when the representation's fingerprint changes (the encoder's identity, the
version counters of its parameters, which every in-place update bumps: a phase's EMA step, a
``load_state_dict``; and the latent coordinates), and by :meth:`LatentCache.clear`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sb3_drag.representation import Representation

#: the most frame bytes a cache keeps as keys (48 px: ~9,700 frames); frames beyond it are encoded every time
MAX_CACHED_BYTES = 64 * 2**20


class CacheInterrupted(Exception):
    """:meth:`LatentCache.encode` stopped at ``should_stop``; the cache holds only whole chunks."""


def distinct_frames(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct frames of a batch, compared byte for byte.

    :param frames: (n, ...) array
    :return: ``first`` (m,): the index of each distinct frame's first occurrence, in order; and
        ``inverse`` (n,): for every frame, the position in ``first`` of the frame equal to it
    """
    flat = np.ascontiguousarray(frames).reshape(len(frames), -1)
    groups: dict[int, list[int]] = {}  # hash -> positions in first (equal hashes are compared in full)
    first: list[int] = []
    inverse = np.empty(len(flat), np.int64)
    for i, row in enumerate(flat):
        candidates = groups.setdefault(hash(row.tobytes()), [])
        for j in candidates:
            if np.array_equal(flat[first[j]], row):
                inverse[i] = j
                break
        else:
            candidates.append(len(first))
            inverse[i] = len(first)
            first.append(i)
    return np.array(first, dtype=np.int64), inverse


class LatentCache:
    """:meth:`Representation.encode` with the latents of frames seen before looked up.

    :param representation: the representation whose (EMA) encoder gives the latents
    :param max_bytes: the most frame bytes kept as keys; further frames are encoded but not kept
    """

    def __init__(self, representation: Representation, max_bytes: int = MAX_CACHED_BYTES) -> None:
        if max_bytes < 0:
            raise ValueError(f"max_bytes must be >= 0, got {max_bytes}")
        self.representation = representation
        self.max_bytes = max_bytes
        self._latents: dict[bytes, np.ndarray] = {}
        self._bytes = 0
        self._fingerprint: tuple | None = None

    def __len__(self) -> int:
        return len(self._latents)

    def clear(self) -> None:
        """Forget every latent (call it when the encoder changed)."""
        self._latents.clear()
        self._bytes = 0

    def state_dict(self) -> dict[str, np.ndarray]:
        """The cached frames (uint8, flattened) and their latents, for a checkpoint: a resumed run
        then looks up the latents an uninterrupted one would, bit for bit (a frame encoded anew,
        in another batch, could differ by ~1e-8)."""
        self._check_encoder()  # only latents of the current encoder
        keys = list(self._latents)
        frames = np.frombuffer(b"".join(keys), np.uint8).reshape(len(keys), len(keys[0]) if keys else 0)
        latents = np.array([self._latents[k] for k in keys], np.float32).reshape(len(keys), self.representation.latent_dim)
        return {"frames": frames.copy(), "latents": latents}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict`, as latents of the representation's current encoder (load the
        representation's state first)."""
        self.clear()
        self._check_encoder()
        for frame, latent in zip(state["frames"], state["latents"]):
            self._latents[frame.tobytes()] = latent.copy()
            self._bytes += frame.nbytes

    def _check_encoder(self) -> None:
        """Empty the cache when the representation's encoder may have changed."""
        rep = self.representation
        versions = tuple(p._version for p in rep.ema_encoder.parameters())
        fingerprint = (id(rep.ema_encoder), versions, rep.n_phases, rep.offset.tobytes(), rep.alignment.tobytes())
        if fingerprint != self._fingerprint:
            self.clear()
            self._fingerprint = fingerprint

    def encode(
        self, frames: np.ndarray, chunk_size: int | None = None, should_stop: Callable[[], bool] | None = None
    ) -> np.ndarray:
        """Latents of ``frames`` (uint8 (B, H, W, 3)) under the delayed encoder, float32 (B, d).

        :param chunk_size: the new distinct frames are encoded this many at a time (default: all at once)
        :param should_stop: checked before every chunk
        :raises CacheInterrupted: when ``should_stop`` returns true
        """
        frames = np.asarray(frames)
        self._check_encoder()
        if len(frames) == 0:
            return self.representation.encode(frames)
        first, inverse = distinct_frames(frames)
        keys = [frames[i].tobytes() for i in first]
        latents = np.empty((len(first), self.representation.latent_dim), np.float32)
        new = [k for k, key in enumerate(keys) if key not in self._latents]
        known = np.setdiff1d(np.arange(len(first)), new, assume_unique=True)
        for k in known:
            latents[k] = self._latents[keys[k]]
        step = chunk_size or max(len(new), 1)
        for start in range(0, len(new), step):
            if should_stop is not None and should_stop():
                raise CacheInterrupted("encoding stopped at should_stop")
            chunk = new[start : start + step]
            latents[chunk] = self.representation.encode(frames[first[chunk]])
            for k in chunk:
                if self._bytes + len(keys[k]) <= self.max_bytes:
                    self._latents[keys[k]] = latents[k].copy()
                    self._bytes += len(keys[k])
        return latents[inverse]

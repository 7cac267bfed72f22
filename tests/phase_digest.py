"""Write every output of two seeded representation phases per method to an npz (run as a script).

Used by ``tests/test_identity.py`` to compare the current code with a frozen earlier commit bit for
bit: it only uses the public API both versions share, plus the DRAG weighter's parameters, found
where each version keeps them.

Usage: ``python tests/phase_digest.py OUT.npz``
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import torch

from sb3_drag.representation import Representation

S = 32  # image size
CONFIG = dict(
    image_size=S,
    channels=(8, 16, 32),
    dense=(64,),
    weighter_channels=(8, 16),
    weighter_dense=(32,),
    train_size=40,
    batch_size=20,
    n_epochs=2,
    standardize_weighted=True,
)


def squares(rng: np.random.Generator, n: int) -> np.ndarray:
    """Frames with one white 8×8 square, rarely in the bottom-right region (so the weights vary)."""
    frames = np.zeros((n, S, S, 3), dtype=np.uint8)
    base = np.where(rng.random(n) < 0.1, 16, 2)[:, None] + rng.integers(0, 7, (n, 2))
    for frame, (r, c) in zip(frames, base):
        frame[r : r + 8, c : c + 8] = 255
    return frames


def flat(prefix: str, value: Any, out: dict[str, np.ndarray]) -> None:
    """Every tensor and number under ``value`` as ``out[prefix/key/...]``."""
    if isinstance(value, dict):
        for key, item in value.items():
            flat(f"{prefix}/{key}", item, out)
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            flat(f"{prefix}/{i}", item, out)
    elif isinstance(value, torch.Tensor):
        out[prefix] = value.detach().cpu().numpy()
    elif isinstance(value, (int, float, bool)):
        out[prefix] = np.asarray(value)


def weighter_parameters(rep: Representation) -> list[torch.Tensor]:
    """DRAG's f_ψ parameters: ``rep.weighter`` before the weighting plug-ins, ``rep.weighting`` after."""
    module = getattr(rep, "weighter", None)
    if module is None and hasattr(rep, "weighting"):
        module = rep.weighting.modules().get("weighter")
    return [] if module is None else list(module.parameters())


def digest(method: str) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    rep = Representation(method=method, seed=3, **CONFIG)
    out: dict[str, np.ndarray] = {}
    for phase in range(2):
        stats = rep.train_phase(lambda n: squares(rng, n))
        for key, value in stats.items():
            if key != "phase_time":
                out[f"stats{phase}/{key}"] = np.asarray(value)
    frames = squares(np.random.default_rng(1), 30)
    out["encode"], out["encode_current"] = rep.encode(frames), rep.encode_current(frames)
    out["decode"] = rep.decode(rep.sample_prior(5))
    out["sample_weights"] = rep.sample_weights(frames)
    flat("vae", rep.vae.state_dict(), out)
    flat("ema_encoder", rep.ema_encoder.state_dict(), out)
    flat("vae_optimizer", rep.vae_optimizer.state_dict()["state"], out)
    flat("weighter", weighter_parameters(rep), out)
    out["offset"], out["alignment"] = rep.offset, rep.alignment
    return {f"{method}/{k}": v for k, v in out.items()}


if __name__ == "__main__":
    torch.set_num_threads(1)
    arrays: dict[str, np.ndarray] = {}
    for m in ("rig", "skewfit", "drag"):
        arrays.update(digest(m))
    np.savez(sys.argv[1], **arrays)

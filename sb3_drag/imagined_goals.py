"""What the agent imagines as it learns: the same prior draws decoded after successive phases.

:class:`~sb3_drag.RepresentationCallback` calls :func:`record_imagined_goals` after each phase
that it saves; phases 1, 2, 4, 8, ... are kept (a handful of rows for any run length) in the run
folder's ``imagined_goals.npz``, which ``python -m sb3_drag.plots`` draws as a grid
(:func:`sb3_drag.zoo.plots.plot_imagined_goals`). The latents are fixed
(:data:`IMAGINED_GOALS_SEED`), so each column is one goal seen by every phase's decoder.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sb3_drag.representation import Representation
from sb3_drag.files import atomic_path

IMAGINED_GOALS_FILE = "imagined_goals.npz"
#: prior draws decoded per recorded phase
N_IMAGINED_GOALS = 8
#: seed of those draws: the same latents at every phase and in every run of equal latent size
IMAGINED_GOALS_SEED = 0


class ImaginedGoals(NamedTuple):
    """Decoded prior samples at some phases of a run.

    :param phases: phase numbers (P,)
    :param steps: env step of each phase (P,)
    :param latents: the prior draws (N, d), the same for every phase
    :param frames: decoded frames, uint8 (P, N, H, W, 3)
    """

    phases: np.ndarray
    steps: np.ndarray
    latents: np.ndarray
    frames: np.ndarray


def is_recorded_phase(phase: int) -> bool:
    """Whether phase number ``phase`` is kept: 1, 2, 4, 8, ..."""
    return phase >= 1 and phase & (phase - 1) == 0


def imagined_latents(latent_dim: int, n: int = N_IMAGINED_GOALS) -> np.ndarray:
    """The fixed prior draws that every phase decodes, float32 (n, latent_dim)."""
    return np.random.default_rng(IMAGINED_GOALS_SEED).standard_normal((n, latent_dim)).astype(np.float32)


def load_imagined_goals(folder: str | os.PathLike[str]) -> ImaginedGoals | None:
    """The run's ``imagined_goals.npz``, ``None`` when it has none."""
    path = Path(folder) / IMAGINED_GOALS_FILE
    if not path.is_file():
        return None
    with np.load(path) as data:
        return ImaginedGoals(data["phases"], data["steps"], data["latents"], data["frames"])


def record_imagined_goals(folder: str | os.PathLike[str], representation: Representation, step: int) -> bool:
    """Append the representation's decoded prior draws to ``folder/imagined_goals.npz`` at a recorded phase.

    Rows of this phase or later (a run resumed from an earlier checkpoint does them again) are
    replaced. The file is written atomically.

    :param folder: the run folder
    :param representation: the representation after its phase
    :param step: the env step of the phase
    :return: whether a row was written
    """
    phase = representation.n_phases
    if not is_recorded_phase(phase):
        return False
    latents = imagined_latents(representation.latent_dim)
    frames = representation.decode(latents)[None]
    phases, steps = np.array([phase]), np.array([step])
    before = load_imagined_goals(folder)
    if before is not None and before.frames.shape[1:] == frames.shape[1:] and np.array_equal(before.latents, latents):
        kept = before.phases < phase
        phases, steps = np.concatenate([before.phases[kept], phases]), np.concatenate([before.steps[kept], steps])
        frames = np.concatenate([before.frames[kept], frames])
    with atomic_path(Path(folder) / IMAGINED_GOALS_FILE) as tmp:
        np.savez_compressed(tmp, phases=phases, steps=steps, latents=latents, frames=frames)
    return True

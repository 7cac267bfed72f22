"""Goal strategies: how ``LatentGoalWrapper`` picks each episode's latent goal z_g."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

#: ``sampler(n) -> (n, latent_dim)`` latent codes of states stored in the replay buffer
LatentSampler = Callable[[int], np.ndarray]


class GoalStrategy(ABC):
    """Chooses one training goal per episode in latent space.

    Paper (§4.2): candidates are drawn from the VAE prior N(0, I); a strategy resamples
    one of them. The wrapper calls, in this order:

    - :meth:`setup` once, with the latent size and a random generator;
    - :meth:`sample_goals` at every episode start (batched over the envs that reset);
    - :meth:`observe_episode` at every episode end;
    - :meth:`on_step` after every vectorised step (refit schedules live here).

    :meth:`attach_latent_sampler` is called by ``RepresentationCallback`` when training
    starts, so density models can be fitted on the buffer's latents.
    """

    latent_dim: int
    rng: np.random.Generator
    latent_sampler: LatentSampler | None = None

    def setup(self, latent_dim: int, rng: np.random.Generator) -> None:
        """Bind the strategy to a latent space and a random generator."""
        self.latent_dim = latent_dim
        self.rng = rng

    def attach_latent_sampler(self, sampler: LatentSampler) -> None:
        """Give access to latent codes of visited states (used by density-based strategies)."""
        self.latent_sampler = sampler

    def sample_prior(self, n: int) -> np.ndarray:
        """``n`` codes from the VAE prior N(0, I), float32 (n, latent_dim)."""
        return self.rng.standard_normal((n, self.latent_dim)).astype(np.float32)

    @abstractmethod
    def sample_goals(self, start_latents: np.ndarray) -> np.ndarray:
        """One goal per row of ``start_latents`` (the episodes' first latent states).

        :param start_latents: float32 (n, latent_dim)
        :return: float32 (n, latent_dim)
        """

    def observe_episode(self, start_latent: np.ndarray, goal_latent: np.ndarray, success: bool) -> None:
        """Record an episode outcome (latent success); the default ignores it."""

    def on_step(self, num_timesteps: int) -> dict[str, float]:
        """Called after each vectorised step; returns statistics to log (``goals/*``)."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        """Everything a resume needs (fitted models, histories)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`."""


class PriorGoalStrategy(GoalStrategy):
    """The paper's default: z_g ~ N(0, I) (§4.1, "sampling goals from the learned prior")."""

    def sample_goals(self, start_latents: np.ndarray) -> np.ndarray:
        return self.sample_prior(len(start_latents))

"""Kernel density of visited latent states, the novelty signal of MEGA and LGE.

Paper (§4.2, Table 3): a kernel density estimate with an RBF kernel of bandwidth σ = 0.1,
fitted on 10,000 latent codes of buffer states. Its "KDE optimisation interval" is printed
as 1 agent step. (The precursor ``pixel_gcrl`` refits MEGA's KDE every 5,000 steps.)

Choice made here: refits are **lazy**. The KDE is only read when goals are chosen, at
episode starts. So :meth:`LatentDensity.maybe_refit` runs at each goal choice and refits
when at least ``refit_interval`` agent steps have passed since the last fit. Each choice
still sees a KDE that is at most ``refit_interval`` steps old. With the paper's interval of
1, every batch of episode starts gets a fresh fit. Refits the schedule asks for between two
episode starts would never be read, so none are run.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from sb3_drag.goals.base import LatentSampler
from sb3_drag.goals.validation import check_float, check_int

if TYPE_CHECKING:  # imported on first use: scikit-learn takes seconds to import, before the start line
    from sklearn.neighbors import KernelDensity


class LatentDensity:
    """Gaussian-kernel density estimate of the latent codes of visited states.

    Paper: Pitis et al. 2020 (MEGA), https://arxiv.org/abs/2007.02832, as used in DRAG §4.2.

    :param bandwidth: σ of the RBF kernel (paper: 0.1)
    :param n_fit_samples: latent codes drawn from the buffer for each fit (paper: 10,000)
    :param refit_interval: minimum number of agent steps between two fits (paper: 1)
    """

    kde: KernelDensity | None
    fit_latents: np.ndarray | None
    fitted_at: int

    def __init__(self, bandwidth: float = 0.1, n_fit_samples: int = 10_000, refit_interval: int = 1) -> None:
        self.bandwidth = check_float("bandwidth", bandwidth, 0.0, low_open=True)
        self.n_fit_samples = check_int("n_fit_samples", n_fit_samples, 1)
        self.refit_interval = check_int("refit_interval", refit_interval, 1)
        self.kde = None
        self.fit_latents = None
        self.fitted_at = 0

    @property
    def fitted(self) -> bool:
        """Whether a KDE has been fitted (before that, strategies choose uniformly)."""
        return self.kde is not None

    def fit(self, latents: np.ndarray, num_timesteps: int) -> None:
        """Fit the KDE on ``latents`` (float (n, latent_dim)) at agent step ``num_timesteps``."""
        self.fit_latents = np.asarray(latents, dtype=np.float32)
        from sklearn.neighbors import KernelDensity

        self.kde = KernelDensity(kernel="gaussian", bandwidth=self.bandwidth).fit(self.fit_latents)
        self.fitted_at = num_timesteps

    def maybe_refit(self, sampler: LatentSampler, num_timesteps: int) -> bool:
        """Refit on ``n_fit_samples`` fresh codes from ``sampler`` if the schedule says so.

        A sampler that returns no codes (empty buffer) leaves the model as it is.

        :param sampler: ``sampler(n)`` returns latent codes of stored states, (n, latent_dim)
        :param num_timesteps: the agent's current step count
        :return: whether a fit happened
        """
        due = not self.fitted or num_timesteps - self.fitted_at >= self.refit_interval
        if not due:
            return False
        latents = sampler(self.n_fit_samples)
        if len(latents) == 0:
            return False
        self.fit(latents, num_timesteps)
        return True

    def log_density(self, latents: np.ndarray) -> np.ndarray:
        """log p̂(z) under the fitted KDE.

        :param latents: float array (..., latent_dim)
        :return: float64 array (...)
        """
        assert self.kde is not None, "log_density needs a fitted KDE; check `fitted` first"
        flat = latents.reshape(-1, latents.shape[-1])
        return self.kde.score_samples(flat).reshape(latents.shape[:-1])

    def state_dict(self) -> dict[str, Any]:
        """The fitted codes and the step they were fitted at (the KDE is rebuilt from them)."""
        codes = None if self.fit_latents is None else torch.from_numpy(self.fit_latents.copy())
        return {"fit_latents": codes, "fitted_at": self.fitted_at}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; refitting on the same codes gives the same KDE."""
        self.kde, self.fit_latents = None, None
        self.fitted_at = int(state["fitted_at"])
        if state["fit_latents"] is not None:
            self.fit(state["fit_latents"].numpy(), self.fitted_at)

"""Skew-Fit with capped weights (``method="skewfit_clipped"``): a fourth weighting, added through
the public registry only (:func:`~sb3_drag.representation.methods.register_weighting`).

With pixel-summed log-likelihoods, Skew-Fit's p(x)^α weights let one frame take a minibatch's
weight for α = −1 ... −0.03 and the VAE collapses (docs/imagination.md). Capping every weight at
c (mean 1) bounds the Kish effective sample size from below: Σ r² <= c Σ r = c n, so ESS =
n² / Σ r² >= n / c. The weights above the cap are set to c and the others scaled up by one
common factor so that the mean stays 1, which keeps their order and ratios (truncated importance
weights, Ionides 2008).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from sb3_drag.representation.methods import LogPx, SkewFitWeighting, register_weighting

if TYPE_CHECKING:
    from sb3_drag.representation.config import RepresentationConfig


def capped_softmax_weights(logits: torch.Tensor, max_weight: float) -> torch.Tensor:
    """n·softmax(min(s, τ)): the weights n·softmax(s) with the logits s capped at the one τ that
    puts the largest weight at c (no cap when every weight is below c already).

    The weights above c become c, the others keep their ratios, and the mean stays 1. Computed in
    log space, so weights that underflow to 0 in n·softmax(s) (logit gaps of hundreds of nats,
    as for pixel-summed log-likelihoods) take part too.

    :param logits: s (n,), e.g. α·L̃(x) for Skew-Fit
    :param max_weight: the cap c >= 1 (mean-1 units)
    :return: weights (n,), mean 1, maximum <= c, ordered as the logits
    """
    if not max_weight >= 1:
        raise ValueError(f"max_weight (c) must be >= 1 (the weights have mean 1), got {max_weight}")
    n, s = logits.shape[0], logits.double()
    if n * torch.softmax(s, dim=0).max() <= max_weight:
        return (n * torch.softmax(s, dim=0)).to(logits.dtype)
    ordered = torch.sort(s, descending=True).values
    k = torch.arange(1, n + 1, dtype=s.dtype, device=s.device)  # how many logits are capped
    minus_inf = torch.full((1,), -torch.inf, dtype=s.dtype, device=s.device)
    log_rest = torch.cat([torch.logcumsumexp(ordered.flip(0), dim=0).flip(0)[1:], minus_inf])  # log Σ_{i>k} e^{s_(i)}
    room = n - k * max_weight
    # n e^τ = c (k e^τ + Σ_{i>k} e^{s_(i)}): the largest weight is c once the k largest logits are τ
    tau = math.log(max_weight) + log_rest - torch.log(room.clamp(min=torch.finfo(s.dtype).tiny))
    fits = (room > 0) & (torch.cat([ordered[1:], minus_inf]) <= tau)  # the (k+1)-th logit stays under τ
    assert bool(fits.any()), "a cap c >= 1 always fits (k = n - 1: uniform weights)"
    return (n * torch.softmax(s.clamp(max=tau[fits.nonzero()[0, 0]]), dim=0)).to(logits.dtype)


@dataclass(frozen=True)
class ClippedSkewFitSettings:
    """The tunable of ``skewfit_clipped`` (yml: ``representation: {settings: {max_weight: 5.0}}``)."""

    #: the cap c >= 1 of every weight (mean-1 units): ESS >= n / c, a fifth of the minibatch at 5
    max_weight: float = 5.0


class ClippedSkewFitWeighting(SkewFitWeighting):
    """Skew-Fit's weights n·softmax(α L̃) (App. C.2) capped at ``settings.max_weight`` (:func:`capped_softmax_weights`).

    Paper: Pong et al. 2020 (Skew-Fit), with truncated importance weights; Castanet et al. 2025,
    App. C.2 for the uncapped weights. α is ``config.alpha``.
    """

    label = "Skew-Fit (clipped)"
    Settings = ClippedSkewFitSettings

    @classmethod
    def check_config(cls, config: RepresentationConfig) -> None:
        cap = cls.settings_of(config).max_weight
        if not 1 <= cap < math.inf:
            raise ValueError(f"skewfit_clipped's max_weight (the cap c) must be a finite number >= 1, got {cap}; e.g. 5.0")

    def weights(self, x: torch.Tensor, log_px: LogPx) -> torch.Tensor:
        return capped_softmax_weights(self.config.alpha * self.scaled(log_px()), self.settings.max_weight)  # App. C.2, capped


register_weighting("skewfit_clipped", ClippedSkewFitWeighting)

__all__ = ["ClippedSkewFitSettings", "ClippedSkewFitWeighting", "capped_softmax_weights"]

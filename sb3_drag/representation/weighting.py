"""Sample weights of the VAE loss: importance-sampled log p(x), the closed-form DRO and Skew-Fit
weights, and DRAG's parametric weighter r_ψ with its adversarial loss J_ψ.

Paper: Castanet et al. 2025, §2.4, §3 and App. B-C (paper-notes §3-§4).

Sign conventions used throughout: ``log_px`` is the estimate L̃(x) ≈ log p(x) (higher = better
modelled); the per-sample *loss* of the DRO problem is the negative log-likelihood −L̃(x). Every
weight vector is normalised over the minibatch (dim 0) to sum to n, i.e. mean 1.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch
from torch import nn

from sb3_drag.representation.precision import full_precision
from sb3_drag.representation.vae import conv_trunk

LOG_2PI = math.log(2 * math.pi)
#: units of DRAG's λ and Skew-Fit's α: "nats" (the per-sample log-likelihoods as they are, the paper's)
#: or "spread" (standardised over the minibatch, :func:`in_spread_units`)
WEIGHT_SCALES = ("nats", "spread")


def diagonal_gaussian_log_density(z: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """log N(z; μ, diag exp(logvar)), summed over the last dimension."""
    return -0.5 * (LOG_2PI + logvar + (z - mu) ** 2 / logvar.exp()).sum(-1)


def estimate_log_px(
    x: torch.Tensor,
    encode: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]],
    log_likelihood: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    n_samples: int = 1,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Importance-sampled estimate L̃(x) of log p(x) with proposal q(z|x) and prior N(0, I).

    Paper: Castanet et al. 2025, §3.1:
    L̃(x) = logsumexp_j [log p(x|z_j) + log p(z_j) − log q(z_j|x)] − log M,  z_j ~ q(z|x).
    With M = 1 (the paper's setting) this is a single-sample ELBO with β = 1; it is a lower bound
    of log p(x) in expectation for every M and tends to log p(x) as M grows.

    :param x: inputs (B, ...)
    :param encode: ``encode(x) -> (mu, logvar)`` of q(z|x), each (B, d)
    :param log_likelihood: ``log_likelihood(x, z) -> log p(x|z)`` (B',) for inputs and codes
        sharing their leading dimension B'
    :param n_samples: number M of importance samples per input
    :param generator: torch generator of the samples z_j
    :return: L̃(x), shape (B,)
    """
    if n_samples < 1:
        raise ValueError(f"n_samples (M) must be >= 1, got {n_samples}")
    mu, logvar = encode(x)
    batch = mu.shape[0]
    mu_m = mu.unsqueeze(0).expand(n_samples, *mu.shape)
    logvar_m = logvar.unsqueeze(0).expand(n_samples, *logvar.shape)
    eps = torch.randn(mu_m.shape, generator=generator, device=mu.device, dtype=mu.dtype)
    z = mu_m + torch.exp(0.5 * logvar_m) * eps  # (M, B, d)
    x_m = x.unsqueeze(0).expand(n_samples, *x.shape).reshape(n_samples * batch, *x.shape[1:])
    log_px_given_z = log_likelihood(x_m, z.reshape(n_samples * batch, -1)).reshape(n_samples, batch)
    log_pz = diagonal_gaussian_log_density(z, torch.zeros_like(z), torch.zeros_like(z))
    log_qz = diagonal_gaussian_log_density(z, mu_m, logvar_m)
    # L̃ of §3.1: log-mean-exp over the M importance weights, computed with logsumexp
    return torch.logsumexp(log_px_given_z + log_pz - log_qz, dim=0) - math.log(n_samples)


def check_lam(lam: float, finite: bool = False) -> None:
    """ValueError unless the DRO temperature λ is > 0; ``inf`` (uniform weights) only if not ``finite``.

    :param lam: λ
    :param finite: whether λ must be finite, as for a learned weighter (its weights would be uniform)
    """
    if not lam > 0:
        raise ValueError(f"lam (λ) must be > 0, got {lam}; the paper uses lam=100 (λ → inf gives uniform weights, RIG)")
    if finite and math.isinf(lam):
        raise ValueError("lam=inf makes the DRO weights uniform: use method='rig' (uniform weights) instead, or a finite lam")


def in_spread_units(values: torch.Tensor) -> torch.Tensor:
    """``(values − mean) / std`` over the minibatch (dim 0): per-sample losses or log-likelihoods
    made dimensionless, so that λ and α mean the same under any likelihood and frame size.

    The weights n·softmax(ℓ/λ) of Eq. (1) and n·softmax(α L̃) of App. C.2 depend on the losses only
    through ℓ/λ: a likelihood or frame size that multiplies the per-sample losses' spread by c acts as
    λ/c. In spread units the weights are invariant to ℓ → aℓ + b (a > 0), and ESS is set by λ alone
    (for Gaussian losses ESS/n ≈ exp(−1/λ²)).

    :param values: per-sample values (n,), n >= 2
    :return: the values centred (which leaves every softmax weight as it is) and divided by their
        (unbiased) standard deviation; equal values give zeros
    """
    centred = values - values.mean()
    return centred / values.std().clamp(min=torch.finfo(values.dtype).tiny)


def dro_closed_form_weights(losses: torch.Tensor, lam: float) -> torch.Tensor:
    """Non-parametric solution of the KL-regularised DRO problem: r_i = n·softmax(ℓ/λ)_i.

    Paper: Castanet et al. 2025, §2.4 and App. C.1 (the analytic solution of Eq. 1).

    :param losses: per-sample losses ℓ_i (n,); for the DRO-VAE, ℓ = −L̃(x)
    :param lam: temperature λ > 0; ``float('inf')`` gives uniform weights (plain ELBO, RIG)
    :return: weights (n,), non-negative, summing to n
    """
    check_lam(lam)
    if math.isinf(lam):
        return torch.ones_like(losses)
    return losses.shape[0] * torch.softmax(losses / lam, dim=0)  # closed-form solution of Eq. (1)


def skewfit_weights(log_px: torch.Tensor, alpha: float) -> torch.Tensor:
    """Skew-Fit weights r_i = n·softmax(α·L̃(x))_i ∝ p(x_i)^α, α <= 0.

    Paper: Castanet et al. 2025, App. C.2 (equal to :func:`dro_closed_form_weights` with loss −L̃
    and λ = −1/α); Pong et al. 2020 (Skew-Fit).

    :param log_px: estimates L̃(x_i) of log p(x_i), (n,)
    :param alpha: skew exponent α <= 0 (paper −1); 0 gives uniform weights
    :return: weights (n,), summing to n
    """
    if alpha > 0:
        raise ValueError(f"alpha (α) must be <= 0 (Skew-Fit up-weights unlikely samples), got {alpha}")
    return log_px.shape[0] * torch.softmax(alpha * log_px, dim=0)  # App. C.2: p_skewed ∝ p(x)^α


def drag_weights(f_psi: torch.Tensor) -> torch.Tensor:
    """DRAG's parametric weights r_ψ(x_i) = n·exp f_ψ(x_i) / Σ_j exp f_ψ(x_j) over the minibatch.

    Paper: Castanet et al. 2025, Eq. (2).

    :param f_psi: weighter outputs (n,)
    :return: weights (n,), summing to n
    """
    return f_psi.shape[0] * torch.softmax(f_psi, dim=0)  # Eq. (2)


def weighter_loss(f_psi: torch.Tensor, losses: torch.Tensor, lam: float) -> torch.Tensor:
    """Adversarial loss of the weighter, J_ψ = −mean(r_ψ·ℓ) + λ·mean(r_ψ log r_ψ).

    Paper: Castanet et al. 2025, Eq. (4), inner maximisation (paper-notes §3.3), with ℓ = −L̃(x)
    for the DRO-VAE. Its minimiser over free weights is ``dro_closed_form_weights(losses, lam)``.
    ``losses`` is detached: the weighter does not move the model whose loss it weights.

    :param f_psi: weighter outputs (n,) with gradient
    :param losses: per-sample losses ℓ_i (n,), e.g. −L̃(x_i) from the current VAE
    :param lam: temperature λ > 0 (finite)
    :return: scalar J_ψ
    """
    r_psi = drag_weights(f_psi)
    log_r_psi = math.log(f_psi.shape[0]) + torch.log_softmax(f_psi, dim=0)
    return -(r_psi * losses.detach()).mean() + lam * (r_psi * log_r_psi).mean()  # Eq. (4)


def weighted_negative_elbo(log_likelihood: torch.Tensor, kl: torch.Tensor, weights: torch.Tensor, beta: float) -> torch.Tensor:
    """Negative of the weighted β-ELBO, −(1/n) Σ_i r_i [log p(x_i|z_i) − β·KL(q(z|x_i) || p(z))].

    Paper: Castanet et al. 2025, Eq. (5); RIG uses r = 1, Skew-Fit the closed-form weights, DRAG
    r_ψ. The weights are detached: the VAE step does not move the weighter.

    :param log_likelihood: log p(x_i|z_i) with z_i ~ q(z|x_i) reparameterised (n,)
    :param kl: KL(q(z|x_i) || p(z)) (n,)
    :param weights: r_i (n,)
    :param beta: β
    :return: scalar loss to minimise
    """
    return -(weights.detach() * (log_likelihood - beta * kl)).mean()  # Eq. (5)


def effective_sample_size(weights: torch.Tensor) -> torch.Tensor:
    """Kish effective sample size (Σ w)² / Σ w² of a weight vector (scalar tensor): n if uniform, 1 if one-hot."""
    return weights.sum() ** 2 / (weights**2).sum()


class DROWeighter(nn.Module):
    """DRAG's weighter f_ψ: an encoder-like CNN with a scalar head.

    Paper: Castanet et al. 2025, §3.2 and Table 1 ("a similar CNN architecture as the encoder of
    the VAE", trained with a much smaller learning rate). The weights are
    ``drag_weights(weighter(x))`` (Eq. 2).

    :param image_size: input height (= width)
    :param channels: conv channels (paper 32-64-128-256)
    :param dense: dense layer sizes (paper 512-128)
    """

    def __init__(self, image_size: int, channels: Sequence[int], dense: Sequence[int]) -> None:
        super().__init__()
        self.trunk = conv_trunk(image_size, channels, dense)
        self.head = nn.Linear(dense[-1], 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """:param x: float (B, 3, H, W) in [0, 1]. :return: f_ψ(x), shape (B,)"""
        h = self.trunk(x)
        with full_precision(h):  # f_ψ feeds a softmax over the minibatch: float32 under autocast
            return self.head(h.float()).squeeze(-1)

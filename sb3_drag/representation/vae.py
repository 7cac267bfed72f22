"""The convolutional β-VAE of RIG, Skew-Fit and DRAG, with its layer sizes derived from the image size.

Paper: Castanet et al. 2025, "Imagine Beyond! Distributionally Robust Auto-Encoding for State
Space Coverage in Online Reinforcement Learning", Table 1 and App. A.2 (paper-notes §2.2).

The encoder is a stack of ``Conv(k=4, s=2, p=0) -> ReLU`` layers followed by dense layers and two
linear heads (μ, log σ²). The decoder mirrors it with transposed convolutions whose
``output_padding`` (0 or 1) is chosen per layer so that every spatial size of the encoder is
reproduced exactly; any image size the conv stack can shrink to at least 1×1 works
(48, 64, 82 and 128 px included). The paper's precursor code uses BatchNorm in the middle layers;
the paper does not, and per-sample losses that depend on the other samples of the minibatch would
blur the per-sample weights of Eq. (5), so no normalisation layers are used here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sb3_drag.representation.precision import full_precision

KERNEL_SIZE = 4
STRIDE = 2
LIKELIHOODS = ("bernoulli", "gaussian", "gaussian_learned")


def check_frame_batch(frames: np.ndarray) -> None:
    """TypeError unless ``frames`` is a uint8 numpy array of shape (B, H, W, C)."""
    if not isinstance(frames, np.ndarray) or frames.dtype != np.uint8 or frames.ndim != 4:
        raise TypeError(
            "frames must be a uint8 numpy array of shape (B, H, W, 3), got "
            f"{type(frames).__name__} with dtype={getattr(frames, 'dtype', None)} "
            f"and shape={getattr(frames, 'shape', None)}"
        )


def frames_to_tensor(frames: np.ndarray, device: str | torch.device = "cpu") -> torch.Tensor:
    """Convert uint8 frames (B, H, W, 3) to the float input of the networks: (B, 3, H, W) in [0, 1].

    This is the only place where the image layout and scale are converted.

    :param frames: uint8 array (B, H, W, C)
    :param device: torch device of the result
    :return: float32 tensor (B, C, H, W)
    """
    check_frame_batch(frames)
    x = torch.from_numpy(np.ascontiguousarray(frames)).to(device)
    return x.permute(0, 3, 1, 2).float().div_(255.0)


def tensor_to_frames(x: torch.Tensor) -> np.ndarray:
    """Inverse of :func:`frames_to_tensor`: float (B, C, H, W) in [0, 1] to uint8 (B, H, W, C)."""
    x = x.detach().clamp(0.0, 1.0).mul(255.0).round().to(torch.uint8)
    return x.permute(0, 2, 3, 1).cpu().numpy()


def conv_spatial_sizes(image_size: int, n_layers: int) -> list[int]:
    """Spatial sizes through ``n_layers`` convolutions (kernel 4, stride 2, no padding).

    :param image_size: height (= width) of the input
    :param n_layers: number of conv layers
    :return: ``[image_size, s_1, ..., s_n]``
    :raises ValueError: when the stack would shrink the image below 1×1
    """
    sizes = [image_size]
    for _ in range(n_layers):
        sizes.append((sizes[-1] - KERNEL_SIZE) // STRIDE + 1)
    if sizes[-1] < 1:
        raise ValueError(
            f"image_size={image_size} is too small for {n_layers} conv layers (kernel {KERNEL_SIZE}, "
            f"stride {STRIDE}): image sizes >= {min_image_size(n_layers)} work with {n_layers} layers "
            "(e.g. 48, 64, 82, 128 with 4 layers); use a larger image_size or fewer channels"
        )
    return sizes


def min_image_size(n_layers: int) -> int:
    """Smallest image size a stack of ``n_layers`` convolutions (kernel 4, stride 2) accepts."""
    size = 1
    for _ in range(n_layers):
        size = (size - 1) * STRIDE + KERNEL_SIZE
    return size


def conv_trunk(image_size: int, channels: Sequence[int], dense: Sequence[int], in_channels: int = 3) -> nn.Sequential:
    """The encoder-like CNN shared by the VAE encoder and the DRAG weighter.

    ``Conv(k4, s2) -> ReLU`` per entry of ``channels``, flatten, then ``Linear -> ReLU`` per entry of
    ``dense``. The output has ``dense[-1]`` features.

    :param image_size: input height (= width)
    :param channels: output channels of each conv layer (paper: 32, 64, 128, 256)
    :param dense: sizes of the dense layers after the convs (paper: 512, 128)
    :param in_channels: input channels (3 for RGB)
    """
    sizes = conv_spatial_sizes(image_size, len(channels))
    layers: list[nn.Module] = []
    c_in = in_channels
    for c_out in channels:
        layers += [nn.Conv2d(c_in, c_out, KERNEL_SIZE, STRIDE), nn.ReLU(inplace=True)]
        c_in = c_out
    layers.append(nn.Flatten())
    f_in = c_in * sizes[-1] ** 2
    for f_out in dense:
        layers += [nn.Linear(f_in, f_out), nn.ReLU(inplace=True)]
        f_in = f_out
    return nn.Sequential(*layers)


class GaussianEncoder(nn.Module):
    """q_φ(z|x) = N(μ_φ(x), diag(exp(log σ²_φ(x)))): a :func:`conv_trunk` and two linear heads.

    :param image_size: input height (= width)
    :param latent_dim: dimension d of z
    :param channels: conv channels
    :param dense: dense layer sizes
    """

    def __init__(self, image_size: int, latent_dim: int, channels: Sequence[int], dense: Sequence[int]) -> None:
        super().__init__()
        self.trunk = conv_trunk(image_size, channels, dense)
        self.mu_head = nn.Linear(dense[-1], latent_dim)
        self.logvar_head = nn.Linear(dense[-1], latent_dim)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:return: (μ, log σ²), each (B, d)"""
        h = self.trunk(x)
        with full_precision(h):  # the latent statistics stay float32 under autocast
            h = h.float()
            return self.mu_head(h), self.logvar_head(h)


class ConvBetaVAE(nn.Module):
    """Convolutional β-VAE with a N(0, I) prior and a pixel likelihood summed over pixels.

    Paper: Castanet et al. 2025, Table 1 (β = 2, d = 2 for the mazes, 3 for the arm) and App. A.2.

    :param image_size: height (= width) of the square RGB input; every size the conv stack can
        take works (>= 46 px with 4 conv layers, >= 22 px with 3)
    :param latent_dim: dimension d of the latent space
    :param channels: conv channels of the encoder (mirrored by the decoder); paper 32-64-128-256
    :param dense: dense layers after the convs (mirrored by the decoder); paper 512-128
    :param beta: weight β of the KL term in the training loss
    :param likelihood: ``"bernoulli"`` (paper; decoder outputs logits, log-likelihood is minus the
        summed binary cross-entropy), ``"gaussian"`` (sigmoid means, fixed std ``gaussian_std``) or
        ``"gaussian_learned"`` (sigmoid means, one std for all pixels learned with the VAE, starting at
        ``gaussian_std``: the σ-VAE of Rybkin et al. 2021, whose calibrated decoder keeps the KL from
        winning over a likelihood that is too flat)
    :param gaussian_std: pixel standard deviation of the Gaussian likelihoods (the learned one's start)
    """

    def __init__(
        self,
        image_size: int,
        latent_dim: int,
        channels: Sequence[int] = (32, 64, 128, 256),
        dense: Sequence[int] = (512, 128),
        beta: float = 2.0,
        likelihood: str = "bernoulli",
        gaussian_std: float = 0.1,
    ) -> None:
        super().__init__()
        if likelihood not in LIKELIHOODS:
            raise ValueError(f"likelihood must be one of {LIKELIHOODS}, got {likelihood!r}")
        if len(channels) < 1 or len(dense) < 1:
            raise ValueError(f"channels and dense need at least one entry each, got {channels=} {dense=}")
        self.image_size = image_size
        self.latent_dim = latent_dim
        self.beta = beta
        self.likelihood = likelihood
        self.gaussian_std = gaussian_std
        #: log σ of the Gaussian likelihoods: a parameter for ``"gaussian_learned"`` only, so that the other
        #: likelihoods keep their parameters (and their saved files) as they were
        self.log_std: nn.Parameter | None = None
        if likelihood == "gaussian_learned":
            self.log_std = nn.Parameter(torch.tensor(math.log(gaussian_std)))
        sizes = conv_spatial_sizes(image_size, len(channels))
        self.encoder = GaussianEncoder(image_size, latent_dim, channels, dense)

        dense_layers: list[nn.Module] = []
        f_in = latent_dim
        for f_out in [*reversed(dense), channels[-1] * sizes[-1] ** 2]:
            dense_layers += [nn.Linear(f_in, f_out), nn.ReLU(inplace=True)]
            f_in = f_out
        deconvs: list[nn.Module] = [nn.Unflatten(1, (channels[-1], sizes[-1], sizes[-1]))]
        out_channels = [*reversed(channels[:-1]), 3]
        c_in = channels[-1]
        for i, c_out in enumerate(out_channels):
            s_in, s_out = sizes[-1 - i], sizes[-2 - i]
            # (s_in - 1)·2 + 4 + output_padding = s_out, with output_padding in {0, 1}
            output_padding = s_out - (s_in - 1) * STRIDE - KERNEL_SIZE
            deconvs.append(nn.ConvTranspose2d(c_in, c_out, KERNEL_SIZE, STRIDE, output_padding=output_padding))
            if i < len(out_channels) - 1:  # the last layer outputs logits
                deconvs.append(nn.ReLU(inplace=True))
            c_in = c_out
        self.decoder = nn.Sequential(*dense_layers, *deconvs)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """q_φ(z|x). :param x: float (B, 3, H, W) in [0, 1]. :return: (μ, log σ²), each (B, d)"""
        return self.encoder(x)

    def decoder_output(self, z: torch.Tensor) -> torch.Tensor:
        """Raw decoder output (B, 3, H, W): logits (Bernoulli) or pre-sigmoid means (Gaussian)."""
        return self.decoder(z)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """Pixel probabilities (Bernoulli) or means (Gaussian) in [0, 1], (B, 3, H, W)."""
        return torch.sigmoid(self.decoder_output(z).float())

    def log_likelihood(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """log p_θ(x|z) summed over all pixels and channels.

        :param x: float (B, 3, H, W) in [0, 1]
        :param z: latent codes (B, d), one per image
        :return: (B,)
        """
        out = self.decoder_output(z)
        with full_precision(out):  # summed over ~10^4 pixels: float32 under autocast too
            return self._summed_log_likelihood(x, out.float())

    def _summed_log_likelihood(self, x: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        """log p(x|z) from the float32 decoder output ``out``, summed per sample (B,)."""
        if self.likelihood == "bernoulli":
            # log p(x|z) = -BCE(logits, x), summed (paper-notes §9.3); stable for any logit
            ll = -F.binary_cross_entropy_with_logits(out, x, reduction="none")
        elif self.likelihood == "gaussian":
            var = self.gaussian_std**2
            ll = -0.5 * ((x - torch.sigmoid(out)) ** 2 / var + math.log(2 * math.pi * var))
        else:  # the learned σ, in float32 like the rest of the likelihood
            assert self.log_std is not None  # built with the "gaussian_learned" likelihood
            log_var = 2 * self.log_std.float()
            ll = -0.5 * ((x - torch.sigmoid(out)) ** 2 / log_var.exp() + log_var + math.log(2 * math.pi))
        return ll.flatten(1).sum(1)

    def forward(self, x: torch.Tensor, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """One reparameterised pass: per-sample log p_θ(x|z) with z ~ q_φ(z|x), and KL(q_φ(z|x) || p(z)).

        :param x: float (B, 3, H, W) in [0, 1]
        :param generator: torch generator of the reparameterisation noise
        :return: (log_likelihood (B,), kl (B,))
        """
        mu, logvar = self.encode(x)
        eps = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
        z = mu + torch.exp(0.5 * logvar) * eps
        return self.log_likelihood(x, z), gaussian_kl(mu, logvar)


def gaussian_kl(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """Closed-form KL(N(μ, diag σ²) || N(0, I)) = ½ Σ (σ² + μ² − 1 − log σ²), per sample (B,)."""
    return 0.5 * (logvar.exp() + mu**2 - 1.0 - logvar).sum(-1)

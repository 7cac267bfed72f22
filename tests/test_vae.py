"""Tests of the conv β-VAE: sizes, frame conversion, likelihoods and KL."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_drag.representation.vae import (
    ConvBetaVAE,
    conv_spatial_sizes,
    frames_to_tensor,
    gaussian_kl,
    min_image_size,
    tensor_to_frames,
)

PAPER_CHANNELS = (32, 64, 128, 256)


def test_frames_to_tensor_layout_and_scale() -> None:
    frames = np.zeros((2, 5, 4, 3), dtype=np.uint8)
    frames[1, 3, 2, 0] = 255
    frames[0, 0, 1, 2] = 51
    x = frames_to_tensor(frames)
    assert x.shape == (2, 3, 5, 4) and x.dtype == torch.float32
    assert x[1, 0, 3, 2].item() == 1.0
    assert x[0, 2, 0, 1].item() == pytest.approx(0.2)
    assert x.sum().item() == pytest.approx(1.2)
    np.testing.assert_array_equal(tensor_to_frames(x), frames)


@pytest.mark.parametrize("bad", [np.zeros((2, 8, 8, 3), np.float32), np.zeros((8, 8, 3), np.uint8), [[0]]])
def test_frames_to_tensor_rejects_non_uint8_batches(bad: object) -> None:
    with pytest.raises(TypeError, match="uint8"):
        frames_to_tensor(bad)  # type: ignore[arg-type]


def test_paper_spatial_sizes() -> None:
    assert conv_spatial_sizes(82, 4) == [82, 40, 19, 8, 3]  # paper-notes §2.2
    assert conv_spatial_sizes(128, 4) == [128, 63, 30, 14, 6]
    assert min_image_size(4) == 46 and min_image_size(3) == 22


@pytest.mark.parametrize("size", [48, 64, 82, 128])
def test_every_supported_size_reconstructs_its_own_shape(size: int) -> None:
    vae = ConvBetaVAE(size, latent_dim=3, channels=PAPER_CHANNELS)
    x = torch.rand(2, 3, size, size)
    mu, logvar = vae.encode(x)
    assert mu.shape == logvar.shape == (2, 3)
    x_hat = vae.decode(mu)
    assert x_hat.shape == x.shape
    assert torch.all((x_hat >= 0) & (x_hat <= 1))


def test_too_small_image_says_which_sizes_work() -> None:
    with pytest.raises(ValueError, match=r"image_size=40 .* image sizes >= 46"):
        ConvBetaVAE(40, 2, channels=PAPER_CHANNELS)


def test_unknown_likelihood() -> None:
    with pytest.raises(ValueError, match="likelihood must be one of"):
        ConvBetaVAE(32, 2, channels=(8, 16), dense=(32,), likelihood="laplace")


def test_bernoulli_log_likelihood_is_summed_over_pixels() -> None:
    torch.manual_seed(0)
    vae = ConvBetaVAE(32, 2, channels=(8, 16), dense=(32,)).double()
    x, z = torch.rand(3, 3, 32, 32, dtype=torch.float64), torch.randn(3, 2, dtype=torch.float64)
    p = vae.decode(z)
    expected = (x * torch.log(p) + (1 - x) * torch.log(1 - p)).sum((1, 2, 3))
    torch.testing.assert_close(vae.log_likelihood(x, z), expected)


def test_gaussian_log_likelihood_is_summed_over_pixels() -> None:
    torch.manual_seed(0)
    vae = ConvBetaVAE(32, 2, channels=(8, 16), dense=(32,), likelihood="gaussian", gaussian_std=0.2)
    x, z = torch.rand(3, 3, 32, 32), torch.randn(3, 2)
    expected = torch.distributions.Normal(vae.decode(z), 0.2).log_prob(x).sum((1, 2, 3))
    torch.testing.assert_close(vae.log_likelihood(x, z), expected)


def test_kl_closed_form_matches_torch() -> None:
    mu, logvar = torch.randn(4, 3), torch.randn(4, 3)
    q = torch.distributions.Normal(mu, (0.5 * logvar).exp())
    p = torch.distributions.Normal(torch.zeros(3), torch.ones(3))
    torch.testing.assert_close(gaussian_kl(mu, logvar), torch.distributions.kl_divergence(q, p).sum(-1))
    assert torch.all(gaussian_kl(torch.zeros(2, 3), torch.zeros(2, 3)) == 0)


def test_forward_reparameterises_with_the_given_generator() -> None:
    torch.manual_seed(0)
    vae = ConvBetaVAE(32, 2, channels=(8, 16), dense=(32,))
    x = torch.rand(4, 3, 32, 32)
    log_likelihood, kl = vae(x, torch.Generator().manual_seed(7))
    mu, logvar = vae.encode(x)
    eps = torch.randn(mu.shape, generator=torch.Generator().manual_seed(7))
    torch.testing.assert_close(log_likelihood, vae.log_likelihood(x, mu + (0.5 * logvar).exp() * eps))
    torch.testing.assert_close(kl, gaussian_kl(mu, logvar))


def test_vae_learns_to_reconstruct() -> None:
    """A few hundred steps of the β-VAE loss reduce the reconstruction error of a small data set."""
    torch.manual_seed(0)
    x = torch.zeros(16, 3, 32, 32)
    for i in range(16):
        x[i, :, 2 * i : 2 * i + 6, 4:12] = 1.0
    vae = ConvBetaVAE(32, 2, channels=(8, 16), dense=(64,))
    optimizer = torch.optim.Adam(vae.parameters(), lr=3e-3)
    with torch.no_grad():
        before = -vae.log_likelihood(x, vae.encode(x)[0]).mean()
    for _ in range(300):
        log_likelihood, kl = vae(x)
        loss = -(log_likelihood - 2.0 * kl).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        after = -vae.log_likelihood(x, vae.encode(x)[0]).mean()
    assert after < 0.5 * before

"""Tests of the log p(x) estimate, the closed-form DRO / Skew-Fit weights and DRAG's weighter loss."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from sb3_drag.representation.weighting import (
    DROWeighter,
    diagonal_gaussian_log_density,
    drag_weights,
    dro_closed_form_weights,
    effective_sample_size,
    estimate_log_px,
    in_spread_units,
    skewfit_weights,
    weighted_negative_elbo,
    weighter_loss,
)


# --------------------------------------------------------------------------- linear-Gaussian model
class LinearGaussian:
    """p(z) = N(0, I_d), p(x|z) = N(Wz + b, s² I_D): log p(x) and the posterior are known in closed form."""

    def __init__(self, d: int = 2, big_d: int = 5, s: float = 0.5, seed: int = 0) -> None:
        g = torch.Generator().manual_seed(seed)
        self.W = torch.randn(big_d, d, generator=g, dtype=torch.float64)
        self.b = torch.randn(big_d, generator=g, dtype=torch.float64)
        self.s = s
        self.d, self.big_d = d, big_d

    def log_px(self, x: torch.Tensor) -> torch.Tensor:
        cov = self.W @ self.W.T + self.s**2 * torch.eye(self.big_d, dtype=torch.float64)
        return torch.distributions.MultivariateNormal(self.b, covariance_matrix=cov).log_prob(x)

    def log_likelihood(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        mean = z @ self.W.T + self.b
        return torch.distributions.Normal(mean, self.s).log_prob(x).sum(-1)

    def posterior(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        precision = torch.eye(self.d, dtype=torch.float64) + self.W.T @ self.W / self.s**2
        cov = torch.linalg.inv(precision)
        mean = (x - self.b) @ self.W @ cov.T / self.s**2
        return mean, cov

    def imperfect_q(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A diagonal q that is deliberately off: mean shifted by half a posterior std, variance ×1.65,
        no correlations (KL(q || posterior) ≈ 0.43 nats)."""
        mean, cov = self.posterior(x)
        var = torch.diagonal(cov)
        return mean + 0.5 * var.sqrt(), torch.log(var).expand_as(mean) + 0.5

    def elbo(self, x: torch.Tensor) -> torch.Tensor:
        """log p(x) − KL(q(z|x) || p(z|x)), with the Gaussian KL in closed form."""
        m_q, logvar_q = self.imperfect_q(x)
        mean, cov = self.posterior(x)
        q = torch.distributions.MultivariateNormal(m_q, covariance_matrix=torch.diag_embed(logvar_q.exp()))
        post = torch.distributions.MultivariateNormal(mean, covariance_matrix=cov)
        return self.log_px(x) - torch.distributions.kl_divergence(q, post)

    def sample_x(self, n: int, seed: int = 1) -> torch.Tensor:
        g = torch.Generator().manual_seed(seed)
        z = torch.randn(n, self.d, generator=g, dtype=torch.float64)
        return z @ self.W.T + self.b + self.s * torch.randn(n, self.big_d, generator=g, dtype=torch.float64)


def test_log_px_with_many_samples_matches_closed_form() -> None:
    model = LinearGaussian()
    x = model.sample_x(16)
    g = torch.Generator().manual_seed(2)
    estimate = estimate_log_px(x, model.imperfect_q, model.log_likelihood, n_samples=5000, generator=g)
    true = model.log_px(x)
    assert estimate.shape == (16,)
    assert torch.all((estimate - true).abs() < 0.01 * true.abs())


def test_log_px_with_one_sample_is_the_elbo_below_log_px() -> None:
    model = LinearGaussian()
    x = model.sample_x(4)
    reps = 20_000
    g = torch.Generator().manual_seed(3)
    estimates = estimate_log_px(x.repeat(reps, 1), model.imperfect_q, model.log_likelihood, generator=g).reshape(reps, 4)
    mean, stderr = estimates.mean(0), estimates.std(0) / math.sqrt(reps)
    elbo, true = model.elbo(x), model.log_px(x)
    assert torch.all(elbo < true - 0.1), "the imperfect q must leave a visible gap"
    assert torch.all(mean < true - 5 * stderr)
    assert torch.all((mean - elbo).abs() < 5 * stderr)


def test_log_px_more_samples_tighten_the_bound() -> None:
    model = LinearGaussian()
    x = model.sample_x(4).repeat(2000, 1)
    lp = {
        m: estimate_log_px(x, model.imperfect_q, model.log_likelihood, m, torch.Generator().manual_seed(4)).mean()
        for m in (1, 10)
    }
    assert lp[1] < lp[10] < model.log_px(x).mean()


def test_log_px_rejects_zero_samples() -> None:
    model = LinearGaussian()
    with pytest.raises(ValueError, match="n_samples"):
        estimate_log_px(model.sample_x(2), model.imperfect_q, model.log_likelihood, n_samples=0)


def test_diagonal_gaussian_log_density_matches_torch() -> None:
    z, mu, logvar = torch.randn(3, 4), torch.randn(3, 4), torch.randn(3, 4)
    expected = torch.distributions.Normal(mu, (0.5 * logvar).exp()).log_prob(z).sum(-1)
    torch.testing.assert_close(diagonal_gaussian_log_density(z, mu, logvar), expected)


# --------------------------------------------------------------------------- closed-form weights
@pytest.mark.parametrize("alpha", [-100.0, -1.0, -0.5, -0.01])
def test_skewfit_equals_dro_with_lam_minus_inverse_alpha(alpha: float) -> None:
    log_px = -torch.rand(50, dtype=torch.float64) * 10
    torch.testing.assert_close(
        skewfit_weights(log_px, alpha), dro_closed_form_weights(-log_px, -1.0 / alpha), atol=1e-6, rtol=0
    )


def test_lam_inf_and_alpha_zero_give_uniform_weights() -> None:
    losses = torch.randn(17) * 1e4
    assert torch.equal(dro_closed_form_weights(losses, float("inf")), torch.ones(17))
    torch.testing.assert_close(skewfit_weights(losses, 0.0), torch.ones(17))


def test_dro_weights_maximise_the_regularised_objective() -> None:
    """r* = n·softmax(ℓ/λ) maximises mean(r ℓ) − λ mean(r log r) over {r >= 0, mean r = 1} (§2.4)."""
    g = torch.Generator().manual_seed(0)
    losses, lam, n = torch.randn(10, generator=g, dtype=torch.float64) * 3, 2.0, 10

    def objective(r: torch.Tensor) -> torch.Tensor:
        return (r * losses).mean() - lam * (r * torch.log(r)).mean()

    r_star = dro_closed_form_weights(losses, lam)
    assert r_star.sum().item() == pytest.approx(n)
    for _ in range(20):
        direction = torch.randn(n, generator=g, dtype=torch.float64)
        direction -= direction.mean()  # stays on mean(r) = 1
        r = r_star + 1e-2 * direction / direction.abs().max() * r_star.min()
        assert objective(r) < objective(r_star)
    # more weight on larger losses, and a hotter temperature flattens the weights
    assert torch.all(torch.diff(r_star[losses.argsort()]) > 0)
    assert dro_closed_form_weights(losses, 20 * lam).std() < r_star.std()


@pytest.mark.parametrize("magnitude", [1e-3, 1.0, 1e3, 1e7])
@pytest.mark.parametrize("lam", [1e-3, 1.0, 1e3, 1e6])
def test_weights_finite_and_sum_to_n_over_extreme_ranges(magnitude: float, lam: float) -> None:
    g = torch.Generator().manual_seed(0)
    losses = torch.randn(100, generator=g) * magnitude
    for w in (dro_closed_form_weights(losses, lam), skewfit_weights(losses, -1.0 / lam), drag_weights(losses / lam)):
        assert torch.all(torch.isfinite(w)) and torch.all(w >= 0)
        assert w.sum().item() == pytest.approx(100.0, rel=1e-5)


def test_closed_form_weights_validate_their_temperature() -> None:
    with pytest.raises(ValueError, match="lam"):
        dro_closed_form_weights(torch.ones(3), 0.0)
    with pytest.raises(ValueError, match="alpha"):
        skewfit_weights(torch.ones(3), 0.5)


def test_drag_weights_are_a_minibatch_softmax() -> None:
    f = torch.tensor([0.0, math.log(3.0)])
    torch.testing.assert_close(drag_weights(f), torch.tensor([0.5, 1.5]))  # 2·(1/4, 3/4)
    torch.testing.assert_close(drag_weights(f + 123.0), drag_weights(f))


def test_effective_sample_size() -> None:
    assert effective_sample_size(torch.ones(40)).item() == pytest.approx(40.0)
    assert effective_sample_size(torch.tensor([0.0, 0.0, 3.0])).item() == pytest.approx(1.0)
    assert effective_sample_size(torch.tensor([1.0, 1.0, 0.0, 0.0])).item() == pytest.approx(2.0)


# --------------------------------------------------------------------------- DRAG's weighter loss
def test_weighter_loss_minimised_by_free_logits_at_closed_form() -> None:
    log_px = -torch.linspace(0, 30, 12, dtype=torch.float64) - 400
    lam = 10.0
    target = dro_closed_form_weights(-log_px, lam)
    f = torch.zeros(12, dtype=torch.float64, requires_grad=True)
    optimizer = torch.optim.Adam([f], lr=0.05)
    for _ in range(2000):
        optimizer.zero_grad()
        weighter_loss(f, -log_px, lam).backward()
        optimizer.step()
    torch.testing.assert_close(drag_weights(f.detach()), target, rtol=1e-3, atol=0)
    # the closed-form logits are a stationary point of J_ψ
    f_star = (-log_px / lam).requires_grad_(True)
    (grad,) = torch.autograd.grad(weighter_loss(f_star, -log_px, lam), f_star)
    assert grad.abs().max() < 1e-10


def test_weighter_loss_does_not_backpropagate_into_the_vae() -> None:
    log_px = torch.randn(5, requires_grad=True)
    f = torch.randn(5, requires_grad=True)
    weighter_loss(f, -log_px, 100.0).backward()
    assert log_px.grad is None and f.grad is not None


def test_weighter_network_converges_to_closed_form_weights() -> None:
    """f_ψ, trained on J_ψ with fixed per-sample losses on images it can tell apart, gives the closed form."""
    torch.manual_seed(0)
    n = 8
    x = torch.zeros(n, 3, 16, 16)
    for i in range(n):  # one white block at a different place per image
        x[i, :, (i // 4) * 8 : (i // 4) * 8 + 8, (i % 4) * 4 : (i % 4) * 4 + 4] = 1.0
    lam = 10.0
    log_px = -torch.linspace(0, 20, n) - 500  # closed-form weights from 0.30 to 2.2
    target = dro_closed_form_weights(-log_px, lam)
    weighter = DROWeighter(16, (8, 16), (32,))
    optimizer = torch.optim.Adam(weighter.parameters(), lr=1e-3)
    for _ in range(300):
        optimizer.zero_grad()
        weighter_loss(weighter(x), -log_px, lam).backward()
        optimizer.step()
    with torch.no_grad():
        r_psi = drag_weights(weighter(x))
    assert ((r_psi - target).abs() / target).max() < 0.05


def test_weighter_output_shape() -> None:
    weighter = DROWeighter(48, (16, 32, 64), (256, 128))
    assert weighter(torch.rand(7, 3, 48, 48)).shape == (7,)


# --------------------------------------------------------------------------- weighted ELBO (Eq. 5)
def test_weighted_negative_elbo_value_and_detached_weights() -> None:
    log_likelihood = torch.tensor([-1.0, -2.0], requires_grad=True)
    kl = torch.tensor([0.5, 1.0], requires_grad=True)
    weights = torch.tensor([0.5, 1.5], requires_grad=True)
    loss = weighted_negative_elbo(log_likelihood, kl, weights, beta=2.0)
    # −½ [0.5·(−1 − 2·0.5) + 1.5·(−2 − 2·1)] = −½ (−1 − 6) = 3.5
    assert loss.item() == pytest.approx(3.5)
    loss.backward()
    assert weights.grad is None
    np.testing.assert_allclose(log_likelihood.grad.numpy(), [-0.25, -0.75])  # −r_i / n
    np.testing.assert_allclose(kl.grad.numpy(), [0.5, 1.5])  # β r_i / n


def test_uniform_weights_give_the_plain_beta_elbo() -> None:
    log_likelihood, kl = torch.randn(9), torch.rand(9)
    expected = -(log_likelihood - 2.0 * kl).mean()
    torch.testing.assert_close(weighted_negative_elbo(log_likelihood, kl, torch.ones(9), 2.0), expected)


# --------------------------------------------------------------------------- λ and α in spread units
def _weighting(method: str, **settings: object):  # type: ignore[no-untyped-def]
    from contextlib import nullcontext

    from sb3_drag.representation.config import RepresentationConfig
    from sb3_drag.representation.methods import weighting_class

    config = RepresentationConfig(
        method=method, image_size=16, channels=(4,), dense=(8,), weighter_channels=(4,), weighter_dense=(8,), **settings
    )  # type: ignore[arg-type]
    torch.manual_seed(0)
    return weighting_class(method)(config, torch.device("cpu"), nullcontext)


@pytest.mark.parametrize("method", ["skewfit", "skewfit_clipped"])
def test_spread_units_make_skewfit_weights_invariant_to_the_likelihoods_scale(method: str) -> None:
    log_px = -50 + 5 * torch.randn(100, generator=torch.Generator().manual_seed(0))
    x = torch.zeros(100, 3, 16, 16)
    spread = _weighting(method, weight_scale="spread", alpha=-0.5)
    nats = _weighting(method)  # the cpu scale's α = -0.01 in nats
    # a likelihood that spreads the log p(x) of the same frames 40x wider (a finer σ, a larger frame)
    wider = 40 * log_px - 3000
    torch.testing.assert_close(spread.weights(x, lambda: wider), spread.weights(x, lambda: log_px))
    assert effective_sample_size(nats.weights(x, lambda: wider)) < 0.5 * effective_sample_size(nats.weights(x, lambda: log_px))
    if method == "skewfit":  # the definition: n·softmax(α L̃ / std L̃)
        expected = 100 * torch.softmax(-0.5 * log_px / log_px.std(), dim=0)
        torch.testing.assert_close(spread.weights(x, lambda: log_px), expected)


@pytest.mark.parametrize("scale", [0.01, 1.0, 1e4])
@pytest.mark.parametrize("lam", [1.5, 2.5, 5.0])
def test_in_spread_units_the_ess_is_set_by_lambda_alone(scale: float, lam: float) -> None:
    """Gaussian losses: log-weights N(0, 1/λ²), so ESS/n = exp(−1/λ²) whatever the losses' scale."""
    losses = scale * torch.randn(200_000, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    w = dro_closed_form_weights(in_spread_units(losses), lam)
    assert float(effective_sample_size(w)) / len(w) == pytest.approx(math.exp(-1 / lam**2), rel=0.01)


def test_spread_units_of_constant_values_give_uniform_weights() -> None:
    w = dro_closed_form_weights(in_spread_units(torch.full((8,), -7.0)), 2.5)
    torch.testing.assert_close(w, torch.ones(8))


def test_drag_trains_its_weighter_on_losses_in_spread_units() -> None:
    x = torch.rand(20, 3, 16, 16, generator=torch.Generator().manual_seed(2))
    log_px = -1000 + 300 * torch.randn(20, generator=torch.Generator().manual_seed(3))
    for scale, expected_losses in (("spread", -(log_px - log_px.mean()) / log_px.std()), ("nats", -log_px)):
        drag = _weighting("drag", weight_scale=scale, lam=2.5)
        expected = weighter_loss(drag.adversary.scores(x).detach(), expected_losses, 2.5)  # J_ψ before the step
        torch.testing.assert_close(drag.step(x, lambda: log_px)["weighter_loss"], expected)


def test_weight_scale_is_checked() -> None:
    from sb3_drag.representation.config import RepresentationConfig

    with pytest.raises(
        ValueError, match=r"weight_scale must be one of \('nats', 'spread'\), got 'sprad'; did you mean 'spread'"
    ):
        RepresentationConfig(weight_scale="sprad")
    with pytest.raises(ValueError, match="needs batch_size >= 2"):
        RepresentationConfig(weight_scale="spread", batch_size=1, train_size=1)

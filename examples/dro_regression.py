"""DRAG's adversarial weighter on another loss: a least-squares fit to a skewed toy dataset.

Paper: Castanet et al. 2025, Eq. (2) and (4), applied to "other representation learning
objectives" (the paper's future work) with :class:`sb3_drag.representation.AdversarialWeighter`.

95 % of the points follow y = x, 5 % (the rare group) y = 2 − x. A straight line cannot fit both:
with uniform weights it fits the common group and leaves the rare group's error large. The
weighter f_ψ sees each point (x, y), is trained on J_ψ with the current squared errors as the
per-sample loss, and its weights r_ψ weight the model's loss, as DRAG weights the VAE's: the rare
group's error falls, at some cost to the common group's (the worst case against the average).
The model cannot move ℓ out of the weighter's sight, so r_ψ tracks the closed-form DRO weights
n·softmax(ℓ/λ) of the current errors; the script prints both, per group.

    python examples/dro_regression.py
"""

from __future__ import annotations

import torch
from torch import nn

from sb3_drag.representation import AdversarialWeighter
from sb3_drag.representation.weighting import dro_closed_form_weights

RARE_SHARE = 0.05


def skewed_data(n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Points (x, y) and their group (True: rare): y = x + noise, or y = 2 − x + noise for the rare group."""
    x = torch.rand(n, 1, generator=generator) * 2 - 1
    rare = torch.rand(n, generator=generator) < RARE_SHARE
    y = torch.where(rare[:, None], 2 - x, x) + 0.05 * torch.randn(n, 1, generator=generator)
    return x, y, rare


def fit(dro: bool, steps: int = 1000, lam: float = 2.0, seed: int = 0) -> dict[str, float]:
    """Fit a line with uniform or DRO weights; the groups' mean squared errors on fresh points.

    :param dro: weight the loss with the adversarial weighter (else uniformly)
    :param steps: minibatches of 100 points (each: one weighter step, then one model step)
    :param lam: DRO temperature λ, in squared-error units
    :param seed: seed of the data and the networks
    :return: ``rare_mse``, ``common_mse``; with ``dro`` also the weighter's and the closed-form
        DRO weights' mean on each group (``*_weight``, ``*_closed_form_weight``) on a fresh minibatch
    """
    generator = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    model = nn.Linear(1, 1)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
    weighter = AdversarialWeighter(nn.Sequential(nn.Linear(2, 32), nn.Tanh(), nn.Linear(32, 1)), lam=lam, lr=1e-2)
    for _ in range(steps):
        x, y, _ = skewed_data(100, generator)
        xy = torch.cat([x, y], dim=1)  # what the weighter sees of each sample
        losses = ((model(x) - y) ** 2).squeeze(-1)  # the per-sample loss ℓ_i
        if dro:
            weighter.step(xy, losses.detach())  # Eq. (4): the weights move towards the worst case
        weights = weighter.weights(xy) if dro else torch.ones(100)
        optimizer.zero_grad()
        (weights * losses).mean().backward()  # as Eq. (5): the weighted loss, weights detached
        optimizer.step()
    x, y, rare = skewed_data(10_000, generator)
    with torch.no_grad():
        losses = ((model(x) - y) ** 2).squeeze(-1)
        out = {"rare_mse": float(losses[rare].mean()), "common_mse": float(losses[~rare].mean())}
        if dro:
            r_psi, closed_form = weighter.weights(torch.cat([x, y], dim=1)), dro_closed_form_weights(losses, lam)
            for name, group in (("rare", rare), ("common", ~rare)):
                out[f"{name}_weight"], out[f"{name}_closed_form_weight"] = (
                    float(r_psi[group].mean()),
                    float(closed_form[group].mean()),
                )
    return out


if __name__ == "__main__":
    uniform, dro = fit(dro=False), fit(dro=True)
    print(f"uniform weights: rare group MSE {uniform['rare_mse']:.3f}, common group MSE {uniform['common_mse']:.3f}")
    print(f"DRO weighter:    rare group MSE {dro['rare_mse']:.3f}, common group MSE {dro['common_mse']:.3f}")
    for group in ("rare", "common"):
        print(
            f"mean weight of the {group} group: r_psi {dro[f'{group}_weight']:.2f}, "
            f"closed form n softmax(loss / lam) {dro[f'{group}_closed_form_weight']:.2f}"
        )

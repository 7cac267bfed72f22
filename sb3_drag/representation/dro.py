"""DRAG's adversarial weighter as a component for any per-sample loss: KL-regularised DRO weights
r_ψ learned by a network f_ψ.

Paper: Castanet et al. 2025, Eq. (2) (r_ψ = n·softmax f_ψ over the minibatch) and Eq. (4) (the
weighter's inner maximisation); the paper's future work applies it to other representation
objectives. ``examples/dro_regression.py`` uses it on a regression.

Example:
    >>> import torch
    >>> from torch import nn
    >>> weighter = AdversarialWeighter(nn.Linear(3, 1), lam=1.0, lr=1e-2)
    >>> x, losses = torch.randn(8, 3), torch.rand(8)
    >>> j = weighter.step(x, losses)  # one Adam step of ψ on J_ψ
    >>> weighter.weights(x).shape, round(float(weighter.weights(x).mean()), 4)
    (torch.Size([8]), 1.0)
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

import torch
from torch import nn

from sb3_drag.representation.weighting import check_lam, drag_weights, weighter_loss


class AdversarialWeighter:
    """Learns the KL-regularised worst-case weights r_ψ of a per-sample loss with Adam on J_ψ (Eq. 4).

    Paper: Castanet et al. 2025, Eq. (2) and (4). For a network able to tell every sample apart,
    r_ψ converges to :func:`~sb3_drag.representation.weighting.dro_closed_form_weights` of the
    losses (``tests/test_dro.py``).

    :param network: f_ψ, maps a batch of inputs (B, ...) to one score per input, shape (B,)
        (a trailing dimension of size 1 is squeezed)
    :param lam: temperature λ > 0 (finite): small λ concentrates the weights on the largest losses
    :param lr: Adam learning rate of ψ
    :param precision: context of the forward pass (e.g. an autocast); ``None``: none
    """

    def __init__(
        self,
        network: nn.Module,
        lam: float,
        lr: float,
        precision: Callable[[], AbstractContextManager[Any]] | None = None,
    ) -> None:
        check_lam(lam, finite=True)
        self.network, self.lam = network, lam
        self.optimizer = torch.optim.Adam(network.parameters(), lr=lr)
        self.precision = precision if precision is not None else contextlib.nullcontext

    def scores(self, inputs: torch.Tensor) -> torch.Tensor:
        """f_ψ(inputs), shape (B,)."""
        f_psi = self.network(inputs)
        return f_psi.squeeze(-1) if f_psi.ndim == 2 and f_psi.shape[-1] == 1 else f_psi

    @torch.no_grad()
    def weights(self, inputs: torch.Tensor) -> torch.Tensor:
        """r_ψ of one minibatch (Eq. 2): non-negative, mean 1, without gradient."""
        return drag_weights(self.scores(inputs))

    def step(self, inputs: torch.Tensor, losses: torch.Tensor) -> torch.Tensor:
        """One Adam step of ψ on J_ψ for these per-sample losses ℓ_i (detached); returns J_ψ.

        :param inputs: the minibatch (B, ...) f_ψ sees
        :param losses: ℓ_i (B,), higher = worse (for the DRO-VAE ℓ = −L̃(x))
        """
        with self.precision():
            loss = weighter_loss(self.scores(inputs), losses, self.lam)  # Eq. (4)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return loss.detach()

    def state_dict(self) -> dict[str, Any]:
        """The network's and its optimiser's states."""
        return {"weighter": self.network.state_dict(), "weighter_optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict` (the optimiser state is copied, not shared)."""
        self.network.load_state_dict(state["weighter"])
        # deep copy: torch's Optimizer.load_state_dict keeps the given state tensors, which another
        # live weighter's optimiser would otherwise go on updating in place
        self.optimizer.load_state_dict(copy.deepcopy(state["weighter_optimizer"]))


__all__ = ["AdversarialWeighter"]

"""DRAG's adversarial weighter on any per-sample loss (sb3_drag.representation.dro) and its example."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch
from torch import nn

from sb3_drag.representation import AdversarialWeighter
from sb3_drag.representation.weighting import dro_closed_form_weights

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dro_regression.py"


def test_weights_converge_to_the_closed_form_when_the_network_tells_every_sample_apart() -> None:
    """f_ψ linear on one-hot inputs is a free logit per sample: J_ψ's minimiser is n·softmax(ℓ/λ)."""
    torch.manual_seed(0)  # the initial logits: about 1 in 500 draws is not yet within the tolerance after 1500 steps
    n, lam = 12, 0.5
    losses = torch.linspace(0, 2, n)  # closed-form weights from 0.07 to 3.7
    inputs = torch.eye(n)
    weighter = AdversarialWeighter(nn.Linear(n, 1, bias=False), lam=lam, lr=0.05)
    for _ in range(1500):
        weighter.step(inputs, losses)
    target = dro_closed_form_weights(losses, lam)
    torch.testing.assert_close(weighter.weights(inputs), target, rtol=1e-3, atol=1e-4)


def test_weights_have_mean_one_no_gradient_and_the_step_leaves_the_losses_alone() -> None:
    torch.manual_seed(0)
    weighter = AdversarialWeighter(nn.Linear(3, 1), lam=1.0, lr=1e-2)
    x, losses = torch.randn(8, 3), torch.rand(8, requires_grad=True)
    before = [p.clone() for p in weighter.network.parameters()]
    weighter.step(x, losses)
    assert losses.grad is None and any(not torch.equal(a, b) for a, b in zip(before, weighter.network.parameters()))
    r = weighter.weights(x)
    assert r.shape == (8,) and not r.requires_grad and r.mean().item() == pytest.approx(1.0)


def test_state_dict_restores_the_next_step_exactly() -> None:
    torch.manual_seed(0)
    a = AdversarialWeighter(nn.Linear(3, 1), lam=1.0, lr=1e-2)
    x, losses = torch.randn(8, 3), torch.rand(8)
    a.step(x, losses)
    b = AdversarialWeighter(nn.Linear(3, 1), lam=1.0, lr=1e-2)
    b.load_state_dict(a.state_dict())
    a.step(x, losses), b.step(x, losses)
    torch.testing.assert_close(a.weights(x), b.weights(x), rtol=0, atol=0)


@pytest.mark.parametrize(
    ("lam", "match"), [(0.0, "lam .* must be > 0"), (float("inf"), "lam=inf makes the DRO weights uniform")]
)
def test_bad_temperatures_are_rejected(lam: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AdversarialWeighter(nn.Linear(3, 1), lam=lam, lr=1e-2)


def test_the_regression_example_lifts_the_rare_group_and_tracks_the_closed_form() -> None:
    spec = importlib.util.spec_from_file_location("dro_regression", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    uniform, dro = example.fit(dro=False, steps=500), example.fit(dro=True, steps=500)
    assert dro["rare_mse"] < 0.7 * uniform["rare_mse"]  # the worst case improves ...
    assert dro["common_mse"] > uniform["common_mse"]  # ... at the average's cost
    assert dro["rare_weight"] > 2 > 1 > dro["common_weight"]  # r_ψ up-weights the rare group ...
    for group in ("rare", "common"):  # ... about as much as the closed-form DRO weights of its errors
        assert dro[f"{group}_weight"] == pytest.approx(dro[f"{group}_closed_form_weight"], rel=0.1)

"""The fourth weighting, Skew-Fit with capped weights, registered through the public registry."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_drag.representation import Representation, methods
from sb3_drag.representation.clipped_skewfit import ClippedSkewFitSettings, ClippedSkewFitWeighting, capped_softmax_weights
from sb3_drag.representation.weighting import effective_sample_size, skewfit_weights
from test_representation import SMALL, skewed_sampler


def test_capped_weights_keep_the_mean_the_order_and_the_ratios_under_the_cap() -> None:
    logits = torch.randn(100, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 3
    free = 100 * torch.softmax(logits, 0)
    assert free.max() > 5  # the cap binds
    r = capped_softmax_weights(logits, 5.0)
    assert r.mean().item() == pytest.approx(1.0) and r.max().item() == pytest.approx(5.0)
    capped = r >= 5.0 * (1 - 1e-9)
    assert capped.sum() >= 1 and torch.equal(capped, free >= free[capped].min())  # the largest ones are capped
    ratio = r[~capped] / free[~capped]  # the others are scaled up by one factor
    torch.testing.assert_close(ratio, torch.full_like(ratio, ratio[0].item()))
    assert ratio[0] > 1
    assert effective_sample_size(r) >= 100 / 5  # ESS >= n / c


def test_capped_weights_are_skewfits_when_under_the_cap_and_uniform_at_cap_one() -> None:
    log_px = -torch.linspace(0, 50, 20) - 300
    uncapped = skewfit_weights(log_px, -0.01)
    torch.testing.assert_close(capped_softmax_weights(-0.01 * log_px, 10.0), uncapped)
    torch.testing.assert_close(capped_softmax_weights(-1.0 * log_px, 1.0), torch.ones(20))


def test_capped_weights_include_logits_hundreds_of_nats_apart() -> None:
    """n·softmax underflows to 0 for these; the cap still gives them the rest of the mass."""
    logits = torch.tensor([0.0, -900.0, -1800.0, 5.0, 10.0])
    assert (5 * torch.softmax(logits, 0) == 0).sum() == 2
    r = capped_softmax_weights(logits, 2.0)
    torch.testing.assert_close(r, torch.tensor([1.0, 0.0, 0.0, 2.0, 2.0]))
    with pytest.raises(ValueError, match="max_weight"):
        capped_softmax_weights(logits, 0.5)


def test_the_fourth_method_is_registered_and_caps_skewfits_weights_in_a_phase() -> None:
    assert "skewfit_clipped" in methods() and methods()[:3] == ("rig", "skewfit", "drag")
    stats = {}
    for method in ("skewfit", "skewfit_clipped"):  # α = −1: Skew-Fit lets a few frames take the minibatch
        rep = Representation(method=method, seed=0, alpha=-1.0, **SMALL)
        stats[method] = rep.train_phase(skewed_sampler(0, p_rare=0.2))
    assert isinstance(rep.weighting, ClippedSkewFitWeighting)
    assert stats["skewfit"]["weight_max"] > ClippedSkewFitSettings.max_weight
    assert stats["skewfit_clipped"]["weight_max"] <= ClippedSkewFitSettings.max_weight * (1 + 1e-6)
    assert stats["skewfit_clipped"]["ess"] >= 20 / ClippedSkewFitSettings.max_weight  # ESS >= n / c
    assert stats["skewfit_clipped"]["weight_mean"] == pytest.approx(1.0, rel=1e-5)
    assert np.isfinite(list(stats["skewfit_clipped"].values())).all()


def test_the_cap_is_a_setting_of_the_method() -> None:
    """A tighter cap from ``settings`` (a yml's ``representation.settings``) bounds the weights tighter."""
    rep = Representation(method="skewfit_clipped", seed=0, alpha=-1.0, settings={"max_weight": 2.0}, **SMALL)
    assert rep.weighting.settings == ClippedSkewFitSettings(max_weight=2.0)
    stats = rep.train_phase(skewed_sampler(0, p_rare=0.2))
    assert stats["weight_max"] <= 2.0 * (1 + 1e-6) and stats["ess"] >= 20 / 2.0
    with pytest.raises(ValueError, match=r"must be a finite number >= 1, got 0.5"):
        Representation(method="skewfit_clipped", settings={"max_weight": 0.5}, **SMALL)
    with pytest.raises(ValueError, match=r"method 'skewfit_clipped' has no setting 'max_weigth'; did you mean 'max_weight'"):
        Representation(method="skewfit_clipped", settings={"max_weigth": 2.0}, **SMALL)
    with pytest.raises(
        ValueError, match=r"method 'skewfit' has no setting 'max_weight' \(its representation.settings: none\)"
    ):
        Representation(method="skewfit", settings={"max_weight": 2.0}, **SMALL)

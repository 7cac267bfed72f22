"""Latent alignment after a phase (``align_latents``): orthogonal Procrustes onto the previous coordinates."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_drag.representation import Representation, RepresentationConfig
from sb3_drag.representation.representation import weighted_spread

S = 32
SMALL = dict(image_size=S, train_size=40, batch_size=20, n_epochs=2)


def frames(seed: int, n: int = 40) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, S, S, 3), dtype=np.uint8)


def rotation(angle: float) -> np.ndarray:
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]], np.float32)


@pytest.mark.parametrize("target", [rotation(0.7), np.array([[1, 0], [0, -1]], np.float32)], ids=["rotation", "reflection"])
def test_align_recovers_an_orthogonal_map(target: np.ndarray) -> None:
    rep = Representation(method="rig", seed=0, align_latents=False, standardize_latents=False, **SMALL)
    x = frames(0)
    raw = rep.encode(x)
    residual = rep.fit_coordinates(x, raw @ target)
    assert residual < 1e-5
    np.testing.assert_allclose(rep.alignment, target, atol=1e-5)
    np.testing.assert_allclose(rep.encode(x), raw @ target, atol=1e-5)
    np.testing.assert_allclose(rep.alignment @ rep.alignment.T, np.eye(2), atol=1e-6)  # orthogonal: N(0, I) kept


def test_align_is_the_least_squares_orthogonal_map() -> None:
    rep = Representation(method="rig", seed=0, align_latents=False, standardize_latents=False, **SMALL)
    x = frames(1)
    reference = rep.encode(x) @ rotation(2.0) + np.random.default_rng(0).normal(0, 0.01, (40, 2)).astype(np.float32)
    best = rep.fit_coordinates(x, reference)
    raw = rep.encode(x) @ rep.alignment.T
    for angle in np.linspace(0, 2 * np.pi, 73):  # no rotation or reflection does better
        for flip in (np.eye(2), np.diag([1.0, -1.0])):
            other = np.sqrt(np.mean(np.sum((raw @ (flip @ rotation(angle)) - reference) ** 2, axis=-1)))
            assert best <= other + 1e-6


def test_decode_undoes_the_alignment() -> None:
    rep = Representation(method="rig", seed=0, align_latents=False, standardize_latents=False, **SMALL)
    z = np.random.default_rng(0).normal(size=(5, 2)).astype(np.float32)
    plain = rep.decode(z)
    rep.alignment, rep.offset = 0.3 * rotation(1.1), np.array([0.2, -0.1], np.float32)
    decoded = rep.decode((z - rep.offset) @ rep.alignment)
    assert np.abs(decoded.astype(int) - plain).max() <= 1  # float rounding of the inverse map


def test_standardize_centres_and_scales_with_one_scale() -> None:
    rep = Representation(method="rig", seed=0, align_latents=False, standardize_latents=True, **SMALL)
    x = squares(200, 1)
    raw = rep.encode(x)
    assert rep.fit_coordinates(x) == 0.0
    z = rep.encode(x)
    np.testing.assert_allclose(z.mean(axis=0), 0, atol=1e-4)
    np.testing.assert_allclose(np.mean(np.var(z, axis=0)), 1, rtol=1e-3)
    np.testing.assert_allclose(z.std(axis=0) / z.std(axis=0)[0], raw.std(axis=0) / raw.std(axis=0)[0], rtol=1e-3)


def squares(n: int, seed: int) -> np.ndarray:
    """Black frames with a white 8x8 square at random positions (a 2-D state seen in pixels)."""
    out = np.zeros((n, S, S, 3), dtype=np.uint8)
    for frame, (r, c) in zip(out, np.random.default_rng(seed).integers(0, S - 8, (n, 2))):
        frame[r : r + 8, c : c + 8] = 255
    return out


def test_phases_move_the_encodings_less_with_alignment() -> None:
    pool = squares(400, 0)
    moved = {}
    for align in (False, True):
        rep = Representation(
            method="rig",
            seed=0,
            align_latents=align,
            standardize_latents=False,
            image_size=S,
            train_size=100,
            batch_size=50,
            n_epochs=5,
        )
        rng = np.random.default_rng(0)
        moved[align] = 0.0
        for _ in range(6):
            before = rep.encode(pool)
            rep.train_phase(lambda n: pool[rng.integers(0, len(pool), n)])
            moved[align] += float(np.linalg.norm(rep.encode(pool) - before, axis=-1).mean())
    assert moved[True] < 0.7 * moved[False], moved


def test_alignment_is_saved_and_restored(tmp_path) -> None:
    rep = Representation(method="rig", seed=0, **SMALL)
    pool = frames(3, 200)
    rng = np.random.default_rng(0)
    rep.train_phase(lambda n: pool[rng.integers(0, 200, n)])
    assert not np.allclose(rep.alignment, np.eye(2))
    rep.save(tmp_path / "rep.pt")
    loaded = Representation.load(tmp_path / "rep.pt")
    np.testing.assert_array_equal(loaded.alignment, rep.alignment)
    np.testing.assert_array_equal(loaded.encode(pool[:5]), rep.encode(pool[:5]))


def test_cpu_scale_aligns_and_paper_scale_does_not() -> None:
    assert RepresentationConfig().align_latents
    assert not RepresentationConfig.paper().align_latents


def test_weighted_spread_is_the_weighted_mean_and_rms() -> None:
    rng = np.random.default_rng(0)
    z, w = rng.normal(size=(50, 2)), rng.uniform(0, 3, 50)
    mean, spread = weighted_spread(z, w)
    np.testing.assert_allclose(mean, np.average(z, axis=0, weights=w), rtol=1e-6)
    assert spread == pytest.approx(np.sqrt(np.average(((z - np.average(z, axis=0, weights=w)) ** 2).sum(1), weights=w) / 2))
    assert weighted_spread(z, np.ones(50))[1] == pytest.approx(np.sqrt(np.mean(np.var(z, axis=0))))


def test_weighted_standardization_uses_the_methods_own_weights() -> None:
    rep = Representation(
        method="drag", seed=0, align_latents=False, standardize_latents=True, standardize_weighted=True, **SMALL
    )
    with torch.no_grad():  # a weighter that clearly prefers some frames
        for p in rep.weighting.modules()["weighter"].parameters():
            p.mul_(3.0)  # ESS ~72 % of the frames
    x = squares(200, 1)
    weights = rep.sample_weights(x)
    assert 0.3 < weights.std() < 1
    rep.fit_coordinates(x)
    mean, spread = weighted_spread(rep.encode(x), weights)
    np.testing.assert_allclose(mean, 0, atol=1e-4)
    assert spread == pytest.approx(1, rel=1e-3)
    assert abs(np.mean(np.var(rep.encode(x), axis=0)) - 1) > 1e-3  # not the unweighted refit


@pytest.mark.parametrize("floor", [0.0, 1e-4, 100.0])
def test_min_latent_spread_only_raises_a_small_spread(floor: float) -> None:
    rep = Representation(method="rig", seed=0, align_latents=False, standardize_latents=True, min_latent_spread=floor, **SMALL)
    x = squares(200, 1)
    raw_spread = weighted_spread(rep.encode(x), np.ones(len(x)))[1]
    rep.fit_coordinates(x)
    mean, spread = weighted_spread(rep.encode(x), np.ones(len(x)))
    np.testing.assert_allclose(mean, 0, atol=1e-4 * max(raw_spread, floor))
    assert spread == pytest.approx(max(raw_spread, floor), rel=1e-3)


def test_an_uncentred_refit_scales_about_the_vaes_origin() -> None:
    x = squares(200, 1)
    uncentred = dict(method="rig", seed=0, align_latents=False, standardize_latents=True, centre_latents=False, **SMALL)
    rep = Representation(**uncentred)
    raw = rep.encode(x)
    rep.fit_coordinates(x)
    np.testing.assert_allclose(rep.encode(x), raw / weighted_spread(raw, np.ones(len(x)))[1], rtol=1e-4, atol=1e-6)
    kept = Representation(**uncentred, min_latent_spread=0.0)
    kept.fit_coordinates(x)
    np.testing.assert_array_equal(kept.encode(x), raw)  # never rescaled, never moved: the VAE's own coordinates

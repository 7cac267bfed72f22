"""Tests of the mixed-precision training phase: dtype choice, float32 numerics under autocast, results."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_drag.representation import Representation, RepresentationConfig, precision
from sb3_drag.representation.precision import autocast, training_dtype
from sb3_drag.representation.vae import ConvBetaVAE
from sb3_drag.representation.weighting import DROWeighter, estimate_log_px

CPU = torch.device("cpu")


@pytest.mark.parametrize("native", [True, False])
def test_auto_uses_bfloat16_only_where_native(native: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(precision, "native_bfloat16", lambda device: native)
    assert training_dtype("auto", CPU) == (torch.bfloat16 if native else None)
    assert training_dtype("bfloat16", CPU) == torch.bfloat16
    assert training_dtype("float32", CPU) is None


def test_unknown_precision_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="training_precision must be one of"):
        RepresentationConfig(training_precision="fp16")
    with pytest.raises(ValueError, match="training_precision must be one of"):
        training_dtype("half", CPU)


def test_native_bfloat16_is_false_off_cpu_and_cuda() -> None:
    assert not precision.native_bfloat16(torch.device("meta"))


def frames_batch(n: int = 16, size: int = 48, seed: int = 0) -> torch.Tensor:
    return torch.rand(n, 3, size, size, generator=torch.Generator().manual_seed(seed))


def test_statistics_stay_float32_and_close_under_autocast() -> None:
    torch.manual_seed(0)
    vae = ConvBetaVAE(48, 2, (32, 64, 128), (256,))
    weighter = DROWeighter(48, (32, 64, 128), (256,))
    x = frames_batch()
    with torch.no_grad():
        reference = [*vae.encode(x), vae.log_likelihood(x, vae.encode(x)[0]), weighter(x)]
        with autocast(CPU, torch.bfloat16):
            mixed = [*vae.encode(x), vae.log_likelihood(x, vae.encode(x)[0]), weighter(x)]
    for name, ref, low in zip(["mu", "logvar", "log_likelihood", "f_psi"], reference, mixed):
        assert low.dtype == torch.float32, name
        assert not torch.equal(low, ref), f"{name}: autocast had no effect"
        # bfloat16 keeps 8 bits of mantissa: relative errors ~1e-2 per layer, not more
        scale = ref.abs().max().item()
        assert (low - ref).abs().max().item() < 0.05 * scale + 1e-3, name


def test_log_px_estimate_is_float32_and_within_a_fraction_of_a_percent() -> None:
    torch.manual_seed(1)
    vae = ConvBetaVAE(48, 2, (32, 64, 128), (256,))
    x = frames_batch(seed=1)
    with torch.no_grad():
        ref = estimate_log_px(x, vae.encode, vae.log_likelihood, 1, torch.Generator().manual_seed(0))
        with autocast(CPU, torch.bfloat16):
            low = estimate_log_px(x, vae.encode, vae.log_likelihood, 1, torch.Generator().manual_seed(0))
    assert low.dtype == torch.float32
    np.testing.assert_allclose(low.numpy(), ref.numpy(), rtol=5e-3)


def test_encoding_is_float32_whatever_the_training_precision() -> None:
    frames = np.random.default_rng(0).integers(0, 256, (8, 32, 32, 3), dtype=np.uint8)
    small = dict(image_size=32, train_size=20, batch_size=10, n_epochs=1, seed=3)
    low = Representation(training_precision="bfloat16", **small)
    full = Representation(training_precision="float32", **small)
    np.testing.assert_array_equal(low.encode(frames), full.encode(frames))
    assert low.training_dtype == torch.bfloat16 and full.training_dtype is None
    assert "training_precision='bfloat16'" in repr(low)


def test_bfloat16_phase_is_deterministic_and_close_to_float32() -> None:
    rng = np.random.default_rng(0)
    pool = rng.integers(0, 256, (200, 32, 32, 3), dtype=np.uint8)

    def phase(prec: str) -> tuple[dict, np.ndarray]:
        rep = Representation(
            method="drag", training_precision=prec, image_size=32, train_size=100, batch_size=50, n_epochs=2, seed=0
        )
        draw = np.random.default_rng(1)
        stats = rep.train_phase(lambda n: pool[draw.integers(0, len(pool), n)])
        return stats, rep.encode(pool[:20])

    (low, z_low), (again, z_again), (full, _) = phase("bfloat16"), phase("bfloat16"), phase("float32")
    assert low == {**again, "phase_time": low["phase_time"]}
    np.testing.assert_array_equal(z_low, z_again)
    assert low["elbo"] == pytest.approx(full["elbo"], rel=0.01)
    assert low["loss"] != full["loss"]


@pytest.mark.slow
def test_bfloat16_phases_learn_the_maze_like_float32() -> None:
    """5 cpu-scale RIG phases on uniformly drawn PixelMaze1 frames: same ELBO and latent map quality.

    β = 2 keeps both runs in the same (slow, collapsed) regime: with the cpu scale's β the escape
    from the collapse happens at a seed-dependent phase, and the comparison would measure that.
    """
    import gymnasium as gym

    import sb3_drag  # noqa: F401  (registers the envs)
    from sb3_drag.metrics import trustworthiness

    maze = gym.make("sb3_drag/PixelMaze1-v0", image_size=48).unwrapped
    states = maze.sample_valid_states(5000, 0)
    frames = maze.render_states(states)
    results = {}
    for prec in ("float32", "bfloat16"):
        rep = Representation(method="rig", training_precision=prec, beta=2.0, seed=0)
        draw = np.random.default_rng(0)
        recon = [rep.train_phase(lambda n: frames[draw.integers(0, len(frames), n)])["recon"] for _ in range(5)]
        results[prec] = (recon, trustworthiness(states[:1000], rep.encode(frames[:1000])))
    (recon32, trust32), (recon16, trust16) = results["float32"], results["bfloat16"]
    assert recon32[-1] < 0.5 * recon32[0]  # both learn
    np.testing.assert_allclose(recon16, recon32, rtol=0.02)
    assert abs(trust16 - trust32) < 0.05, results

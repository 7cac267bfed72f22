"""Tests of RepresentationConfig and Representation: validation, Algorithm 1 phase, EMA, save/load."""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np
import pytest
import torch
import yaml

import sb3_drag
from sb3_drag.finite import NonFiniteError
from sb3_drag.representation import PhaseInterrupted, Representation, RepresentationConfig
from sb3_drag.representation.representation import ema_update

S = 32  # image size of the tests
SMALL = dict(image_size=S, train_size=40, batch_size=20, n_epochs=2)


def random_sampler(seed: int) -> Callable[[int], np.ndarray]:
    rng = np.random.default_rng(seed)
    return lambda n: rng.integers(0, 256, (n, S, S, 3), dtype=np.uint8)


# --------------------------------------------------------------------------- synthetic 95% / 5% data
def render_squares(corners: np.ndarray) -> np.ndarray:
    """Black frames with one white 8×8 square at each (row, col) corner."""
    frames = np.zeros((len(corners), S, S, 3), dtype=np.uint8)
    for frame, (r, c) in zip(frames, corners):
        frame[r : r + 8, c : c + 8] = 255
    return frames


def draw_squares(rng: np.random.Generator, rare: np.ndarray) -> np.ndarray:
    """Frequent frames have the square in the top-left region, rare ones in the bottom-right one."""
    base = np.where(rare[:, None], 16, 2)
    return render_squares(base + rng.integers(0, 7, (len(rare), 2)))


def skewed_sampler(seed: int, p_rare: float = 0.05) -> Callable[[int], np.ndarray]:
    rng = np.random.default_rng(seed)
    return lambda n: draw_squares(rng, rng.random(n) < p_rare)


# --------------------------------------------------------------------------- config
def test_config_defaults_are_the_cpu_scale_and_paper_is_available() -> None:
    c = RepresentationConfig()
    assert (c.image_size, c.channels, c.lam, c.alpha, c.tau, c.n_importance_samples) == (
        48,
        (32, 64, 128),
        100.0,
        -0.01,
        0.05,
        1,
    )
    p = RepresentationConfig.paper(method="rig")
    assert (p.image_size, p.channels, p.dense, p.n_epochs, p.method, p.alpha) == (
        82,
        (32, 64, 128, 256),
        (512, 128),
        50,
        "rig",
        -1.0,
    )


def test_weighter_architecture_defaults_to_the_encoders() -> None:
    """The paper's weighter is "a similar CNN architecture as the encoder"; the cpu scale halves it."""

    def layer_sizes(module: torch.nn.Module) -> list[int]:
        return [
            m.out_channels if isinstance(m, torch.nn.Conv2d) else m.out_features
            for m in module.modules()
            if isinstance(m, (torch.nn.Conv2d, torch.nn.Linear))
        ]

    def weighter(rep: Representation) -> torch.nn.Module:
        return rep.weighting.modules()["weighter"]

    paper = Representation(RepresentationConfig.paper(), seed=0)
    assert layer_sizes(weighter(paper)) == [32, 64, 128, 256, 512, 128, 1]
    assert layer_sizes(weighter(paper))[:-1] == layer_sizes(paper.vae.encoder.trunk)
    cpu = Representation(seed=0)
    assert layer_sizes(weighter(cpu)) == [16, 32, 64, 128, 1]
    same = Representation(weighter_channels=None, weighter_dense=None, seed=0)
    assert layer_sizes(weighter(same))[:-1] == layer_sizes(same.vae.encoder.trunk) == [32, 64, 128, 256]
    with pytest.raises(ValueError, match="weighter_channels and weighter_dense need"):
        RepresentationConfig(weighter_dense=())


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"lam": 0.0}, r"lam \(λ\) must be > 0, got 0.0"),
        ({"lam": -3.0}, "lam"),
        ({"lam": float("inf")}, "use method='rig'"),
        ({"alpha": 0.5}, r"alpha \(α\) must be <= 0, got 0.5"),
        ({"n_importance_samples": 0}, r"n_importance_samples \(M\) must be >= 1, got 0"),
        ({"batch_size": 200, "train_size": 100}, r"batch_size \(n=200\) must be <= train_size \(N=100\)"),
        ({"method": "vae"}, r"method must be one of \('rig', 'skewfit', 'drag'.*\), got 'vae'"),
        ({"image_size": 16}, r"image_size=16 .* image sizes >= 22"),
        ({"likelihood": "poisson"}, "likelihood must be one of"),
        ({"tau": 0.0}, r"tau \(τ\) must be in \(0, 1\]"),
        ({"vae_lr": -1.0}, "vae_lr must be > 0"),
        ({"n_epochs": 0}, "n_epochs must be >= 1"),
    ],
)
def test_config_validation(overrides: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RepresentationConfig(**overrides)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"lam": "100"}, r"lam must be a number, got '100' \(str\); e.g. lam=100.0"),
        ({"n_epochs": 2.5}, r"n_epochs must be an integer, got 2.5 \(float\)"),
        ({"channels": "32,64"}, r"channels must be a list of integers, got '32,64'"),
        ({"weighter_dense": [1.5]}, "weighter_dense must be a list of integers"),
        ({"ema_per_step": "yes"}, "ema_per_step must be true or false"),
        ({"beta": True}, "beta must be a number, got True"),
        ({"method": None}, "method must be a string"),
    ],
)
def test_config_type_errors_name_the_field_and_an_example(overrides: dict, match: str) -> None:
    with pytest.raises(TypeError, match=match):
        Representation(**overrides)


def test_rig_accepts_infinite_lam() -> None:
    assert RepresentationConfig(method="rig", lam=float("inf")).lam == float("inf")


def test_from_dict_rejects_unknown_keys_with_a_suggestion() -> None:
    with pytest.raises(ValueError, match="unknown representation setting .lamda.; did you mean .lam."):
        RepresentationConfig.from_dict({"lamda": 10.0})
    with pytest.raises(ValueError, match="did you mean .n_epochs."):
        Representation(n_epoch=3)


def test_to_dict_is_yaml_safe_and_round_trips() -> None:
    c = RepresentationConfig(method="skewfit", channels=(8, 16, 32), alpha=-0.5)
    d = c.to_dict()
    assert d["channels"] == [8, 16, 32]
    assert RepresentationConfig.from_dict(yaml.safe_load(yaml.safe_dump(d))) == c


def test_representation_overrides_and_lazy_export() -> None:
    rep = sb3_drag.Representation(RepresentationConfig(method="skewfit"), method="rig", image_size=S, seed=0)
    assert rep.method == "rig" and rep.image_shape == (S, S, 3) and rep.latent_dim == 2
    assert rep.weighting.modules() == {} and sb3_drag.RepresentationConfig is RepresentationConfig
    with pytest.raises(TypeError, match="config must be a RepresentationConfig"):
        Representation({"method": "rig"})  # type: ignore[arg-type]


# --------------------------------------------------------------------------- inference
def test_encode_decode_shapes_chunking_and_errors() -> None:
    rep = Representation(method="rig", image_size=S, latent_dim=3, seed=0, encode_batch_size=4)
    frames = random_sampler(0)(10)
    z = rep.encode(frames)
    assert z.shape == (10, 3) and z.dtype == np.float32
    whole = Representation(method="rig", image_size=S, latent_dim=3, seed=0)
    np.testing.assert_allclose(whole.encode(frames), z, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(rep.encode_current(frames), z)  # no phase yet: EMA = current
    assert rep.encode(frames[:0]).shape == (0, 3)
    decoded = rep.decode(z)
    assert decoded.shape == (10, S, S, 3) and decoded.dtype == np.uint8
    with pytest.raises(ValueError, match=r"frames must have shape \(B, 32, 32, 3\)"):
        rep.encode(np.zeros((2, 48, 48, 3), dtype=np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        rep.encode(frames.astype(np.float32))
    with pytest.raises(ValueError, match=r"latents must have shape \(B, 3\)"):
        rep.decode(np.zeros((2, 2)))


def test_encode_names_the_real_shape_and_takes_flipped_views() -> None:
    rep = Representation(method="rig", seed=0, **SMALL)
    frames = random_sampler(0)(4)
    np.testing.assert_allclose(rep.encode(frames[:, ::-1]), rep.encode(np.ascontiguousarray(frames[:, ::-1])), atol=1e-6)
    with pytest.raises(TypeError, match=r"dtype=float64 and shape=\(4, 32, 32, 3\)"):
        rep.encode(frames.astype(np.float64))


def test_seed_fixes_initialisation_and_prior_samples() -> None:
    frames = random_sampler(1)(4)
    a, b = Representation(image_size=S, seed=3), Representation(image_size=S, seed=3)
    np.testing.assert_array_equal(a.encode(frames), b.encode(frames))
    np.testing.assert_array_equal(a.sample_prior(5), b.sample_prior(5))
    assert not np.array_equal(a.encode(frames), Representation(image_size=S, seed=4).encode(frames))
    prior = a.sample_prior(20_000, rng=np.random.default_rng(0))
    assert prior.shape == (20_000, 2) and prior.dtype == np.float32
    np.testing.assert_allclose(prior.mean(0), 0.0, atol=0.03)
    np.testing.assert_allclose(prior.std(0), 1.0, atol=0.03)


def test_sample_weights_per_method() -> None:
    frames = random_sampler(2)(12)
    rig = Representation(method="rig", image_size=S, seed=0)
    np.testing.assert_array_equal(rig.sample_weights(frames), np.ones(12))
    for method in ("skewfit", "drag"):
        w = Representation(method=method, image_size=S, seed=0).sample_weights(frames)
        assert w.shape == (12,) and np.all(w >= 0)
        assert w.sum() == pytest.approx(12.0, rel=1e-5)


# --------------------------------------------------------------------------- EMA (Eq. 6)
def test_ema_tau_one_copies_and_tau_moves_exactly_that_fraction() -> None:
    torch.manual_seed(0)
    source, target = torch.nn.Linear(4, 3), torch.nn.Linear(4, 3)
    before = [p.clone() for p in target.parameters()]
    ema_update(target, source, 0.05)
    for p_hat, p_old, p in zip(target.parameters(), before, source.parameters()):
        torch.testing.assert_close(p_hat - p_old, 0.05 * (p - p_old), rtol=1e-5, atol=1e-7)
    ema_update(target, source, 1.0)
    for p_hat, p in zip(target.parameters(), source.parameters()):
        assert torch.equal(p_hat, p)


def test_phase_moves_the_delayed_encoder_by_tau_once_per_phase() -> None:
    rep = Representation(method="rig", seed=0, ema_per_step=False, **SMALL)
    start = [p.clone() for p in rep.ema_encoder.parameters()]
    rep.train_phase(random_sampler(0))
    for p_hat, p_0, p in zip(rep.ema_encoder.parameters(), start, rep.vae.encoder.parameters()):
        assert not torch.equal(p, p_0)
        torch.testing.assert_close(p_hat, p_0 + 0.05 * (p - p_0), rtol=1e-5, atol=1e-7)


def test_ema_per_step_with_tau_one_follows_the_encoder() -> None:
    rep = Representation(method="rig", seed=0, ema_per_step=True, tau=1.0, **SMALL)
    rep.train_phase(random_sampler(0))
    frames = random_sampler(1)(6)
    np.testing.assert_array_equal(rep.encode(frames), rep.encode_current(frames))


# --------------------------------------------------------------------------- training phase
@pytest.mark.parametrize("method", ["rig", "skewfit", "drag"])
def test_train_phase_statistics(method: str) -> None:
    rep = Representation(method=method, seed=0, **SMALL)
    calls: list[int] = []

    def sample(n: int) -> np.ndarray:
        calls.append(n)
        return random_sampler(len(calls))(n)

    stats = rep.train_phase(sample)
    assert calls == [40, 40, 40]  # N reference frames for the coordinate fit, then N at each of the n_epochs epochs
    assert rep.n_phases == 1 and stats["n_phases"] == 1.0
    assert stats["elbo"] == pytest.approx(-(stats["recon"] + stats["kl"]), rel=1e-5)
    assert stats["weight_mean"] == pytest.approx(1.0, rel=1e-5)
    assert stats["weight_min"] <= 1.0 <= stats["weight_max"]
    assert 1.0 <= stats["ess"] <= 20.0 and stats["phase_time"] > 0
    assert ("weighter_loss" in stats) == (method == "drag")
    if method == "rig":
        assert stats["weight_min"] == stats["weight_max"] == 1.0 and stats["ess"] == pytest.approx(20.0)
    assert all(np.isfinite(v) for v in stats.values())


def test_train_phase_rejects_wrong_sample_count() -> None:
    rep = Representation(method="rig", seed=0, **SMALL)
    with pytest.raises(ValueError, match=r"sample_images\(40\) returned 39 frames"):
        rep.train_phase(lambda n: random_sampler(0)(n - 1))


@pytest.mark.parametrize("precision", ["float32", "bfloat16"])
@pytest.mark.parametrize(("method", "extra"), [("rig", {}), ("skewfit", {"alpha": -0.01}), ("drag", {"weighter_lr": 1e-4})])
def test_rare_images_get_larger_weights_and_elbo_improves(method: str, extra: dict, precision: str) -> None:
    """95% of the frames in one region, 5% in another: DRAG and Skew-Fit up-weight the rare ones,
    with the training phase in float32 and in mixed bfloat16 precision.

    The weighter learns in 3 short phases only with a larger learning rate than the paper's 2e-6,
    and Skew-Fit is run at the same temperature as DRAG (α = −1/λ = −0.01): at α = −1 the
    weights of summed-pixel likelihoods are one-hot on a single sample (paper-notes §9.5), so a
    mean over a group is decided by that one sample.
    """
    rare = np.arange(100) >= 95
    frames = draw_squares(np.random.default_rng(123), rare)
    rep = Representation(
        method=method, seed=0, image_size=S, train_size=200, batch_size=50, n_epochs=10, training_precision=precision, **extra
    )
    sample = skewed_sampler(0)
    elbos = [rep.train_phase(sample)["elbo"] for _ in range(3)]
    assert elbos[-1] > elbos[0] + 100, f"ELBO did not improve: {elbos}"
    w = rep.sample_weights(frames)
    if method == "rig":
        np.testing.assert_array_equal(w, np.ones(100))
    else:
        assert w[rare].mean() > 1.5 * w[~rare].mean(), f"rare/frequent = {w[rare].mean() / w[~rare].mean()}"


# --------------------------------------------------------------------------- persistence
@pytest.mark.parametrize("method", ["skewfit", "drag"])
def test_save_load_round_trip_gives_identical_next_phase(method: str, tmp_path: os.PathLike) -> None:
    rep = Representation(method=method, seed=1, weighter_lr=1e-3, **SMALL)
    rep.train_phase(random_sampler(0))
    path = os.path.join(tmp_path, "representation.pt")
    rep.save(path)
    assert os.listdir(tmp_path) == ["representation.pt"]  # the temporary file was renamed
    loaded = Representation.load(path)
    assert loaded.config == rep.config and loaded.n_phases == 1
    frames = random_sampler(5)(9)
    np.testing.assert_array_equal(loaded.encode(frames), rep.encode(frames))
    np.testing.assert_array_equal(loaded.sample_weights(frames), rep.sample_weights(frames))
    a, b = rep.train_phase(random_sampler(3)), loaded.train_phase(random_sampler(3))
    a.pop("phase_time"), b.pop("phase_time")
    assert a == b
    for x, y in zip(rep.state_dict()["vae"].values(), loaded.state_dict()["vae"].values()):
        assert torch.equal(x, y)
    np.testing.assert_array_equal(loaded.encode(frames), rep.encode(frames))
    np.testing.assert_array_equal(loaded.sample_prior(3), rep.sample_prior(3))


@pytest.mark.parametrize("stop_at", [1, 3, 6])  # DRAG phase of 2 epochs x 2 minibatches: weighter steps, then VAE steps
def test_interrupted_phase_leaves_the_representation_as_before_and_reruns_exactly(stop_at: int) -> None:
    rep = Representation(method="drag", seed=1, weighter_lr=1e-3, standardize_latents=True, align_latents=True, **SMALL)
    rep.train_phase(random_sampler(0))
    twin = Representation(method="drag", seed=1, weighter_lr=1e-3, standardize_latents=True, align_latents=True, **SMALL)
    twin.load_state_dict(rep.state_dict())
    checks = iter(range(1, 100))
    with pytest.raises(PhaseInterrupted, match="phase 2 interrupted"):
        rep.train_phase(random_sampler(3), should_stop=lambda: next(checks) == stop_at)
    assert rep.n_phases == 1
    for (name, x), y in zip(rep.state_dict()["vae"].items(), twin.state_dict()["vae"].values()):
        assert torch.equal(x, y), name
    a, b = rep.train_phase(random_sampler(3), should_stop=lambda: False), twin.train_phase(random_sampler(3))
    a.pop("phase_time"), b.pop("phase_time")
    assert a == b
    frames = random_sampler(5)(9)
    np.testing.assert_array_equal(rep.encode(frames), twin.encode(frames))
    np.testing.assert_array_equal(rep.sample_weights(frames), twin.sample_weights(frames))


def test_a_diverging_phase_raises_and_leaves_the_representation_as_before() -> None:
    rep = Representation(method="drag", seed=1, **SMALL)
    rep.train_phase(random_sampler(0))
    before = {k: v.clone() for k, v in rep.state_dict()["vae"].items()}
    for group in rep.vae_optimizer.param_groups:
        group["lr"] = 1e30  # as -params representation.vae_lr:1e30 would (the config refuses only non-finite values)
    with pytest.raises(NonFiniteError, match="phase 2: .*learning rate too large"):
        rep.train_phase(random_sampler(3))
    assert rep.n_phases == 1 and not rep.nonfinite_parameters()
    for name, value in rep.state_dict()["vae"].items():
        assert torch.equal(value, before[name]), name


def test_nan_parameters_and_latents_are_errors_not_silent_garbage() -> None:
    rep = Representation(method="rig", seed=1, **SMALL)
    with torch.no_grad():
        next(rep.ema_encoder.parameters())[0] = float("nan")
        next(rep.vae.decoder.parameters())[0] = float("nan")
    assert rep.nonfinite_parameters() == ["vae.decoder.0.weight", "ema_encoder.trunk.0.weight"]
    with pytest.raises(NonFiniteError, match="non-finite latents; its parameters hold NaN/inf: trunk.0.weight"):
        rep.encode(random_sampler(0)(2))
    with pytest.raises(NonFiniteError, match="parameters hold NaN/inf before it"):
        rep.train_phase(random_sampler(0))
    with pytest.raises(NonFiniteError, match="latents must be finite"):
        rep.decode(np.array([[0.0, np.nan]], np.float32))
    with pytest.raises(ValueError, match="alpha must be a finite number"):
        Representation(method="skewfit", alpha=float("nan"), **SMALL)


def test_state_dict_restores_into_a_fresh_instance() -> None:
    rep = Representation(method="drag", seed=2, **SMALL)
    rep.train_phase(random_sampler(0))
    other = Representation(method="drag", seed=9, **SMALL)
    other.load_state_dict(rep.state_dict())
    frames = random_sampler(1)(4)
    np.testing.assert_array_equal(other.encode(frames), rep.encode(frames))
    assert other.n_phases == 1 and other.seed == 2


def test_load_state_dict_rejects_another_config() -> None:
    state = Representation(method="rig", seed=0, **SMALL).state_dict()
    with pytest.raises(ValueError, match=r"different config .*'method': \('rig', 'drag'\)"):
        Representation(method="drag", seed=0, **SMALL).load_state_dict(state)

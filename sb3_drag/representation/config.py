"""Every setting of the representation (β-VAE, weighting method, training phase) in one typed config.

The defaults are the *cpu scale*: the paper's algorithm with a smaller network (channels 32-64-128,
dense 256; DRAG's weighter 16-32-64, dense 128) on 48 px images, β scaled to the pixel count,
10 epochs per phase instead of 50, the EMA encoder updated per VAE step and a larger weighter
learning rate (a cpu run has ~40x fewer phases), with the phase in bfloat16 where the hardware has
it, so that a DRAG phase runs in about 10 s on one CPU core (``benchmarks/representation_speed.py``). The paper scale is
:meth:`RepresentationConfig.paper`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from sb3_drag.checks import check_fields, did_you_mean
from sb3_drag.envs.base import DEFAULT_IMAGE_SIZE, PAPER_IMAGE_SIZE
from sb3_drag.finite import FLOAT32_RANGE, float32_positive
from sb3_drag.representation.methods import weighting_class
from sb3_drag.representation.precision import PRECISIONS
from sb3_drag.representation.vae import LIKELIHOODS, conv_spatial_sizes
from sb3_drag.representation.weighting import WEIGHT_SCALES, check_lam

#: the fields where an infinite value has a meaning (λ → inf: uniform weights, RIG)
INFINITE_ALLOWED = ("lam",)


@dataclass(frozen=True)
class RepresentationConfig:
    """Settings of :class:`sb3_drag.Representation` (paper-notes §2-§4; paper values in brackets).

    Paper: Castanet et al. 2025, Table 1, App. A.2 and Algorithm 1.
    """

    #: height (= width) of the square RGB frames, the envs' default frame size [82; 128 in App. D.5]
    image_size: int = DEFAULT_IMAGE_SIZE
    #: latent dimension d [2 for the mazes, 3 for the arm]
    latent_dim: int = 2
    #: conv channels of the VAE encoder and of the DRAG weighter [32, 64, 128, 256]
    #: (at 48 px, 16-32-64 with dense 256-128 collapsed to the prior in our runs)
    channels: tuple[int, ...] = (32, 64, 128)
    #: dense layers after the convs, encoder and weighter [512, 128]
    dense: tuple[int, ...] = (256,)
    #: conv channels of the DRAG weighter f_ψ; ``None`` = the encoder's ``channels`` [as the encoder:
    #: "a similar CNN architecture as the encoder"]. The cpu scale halves them: f_ψ only outputs a
    #: scalar, and its cost is DRAG's overhead over RIG (``benchmarks/representation_speed.py``)
    weighter_channels: tuple[int, ...] | None = (16, 32, 64)
    #: dense layers of the DRAG weighter; ``None`` = the encoder's ``dense`` [as the encoder]
    weighter_dense: tuple[int, ...] | None = (128,)
    #: weight β of the KL term of the VAE loss [2 at 82 px]. The cpu scale keeps the paper's balance
    #: of KL against the pixel log-likelihood, which is summed over 3× fewer pixels at 48 px:
    #: 2·(48/82)² ≈ 0.7. With β = 2 at 48 px the online VAE can collapse to the prior (RIG seed 0:
    #: KL < 0.01 nats for a whole run; slow test in ``tests/test_agent_learning.py``)
    beta: float = 0.7
    #: pixel likelihood, "bernoulli" (summed BCE), "gaussian" (fixed σ) or "gaussian_learned" (one σ
    #: learned with the VAE, the σ-VAE of Rybkin et al. 2021) [bernoulli]
    likelihood: str = "bernoulli"
    #: pixel std σ of the "gaussian" likelihood, and the start of the learned one (unused for "bernoulli")
    gaussian_std: float = 0.1
    #: sample weighting of the VAE loss: "rig" (uniform), "skewfit" (p(x)^α), "drag" (r_ψ), or another
    #: name registered with :func:`sb3_drag.representation.register_weighting`
    method: str = "drag"
    #: the method's own tunables by name, the fields of its ``Weighting.Settings`` (e.g.
    #: ``{"max_weight": 3.0}`` for "skewfit_clipped"); unset ones keep the method's defaults
    settings: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: DRO temperature λ > 0 of DRAG, for log-likelihoods summed over pixels [100, see paper-notes §3.3]
    lam: float = 100.0
    #: Skew-Fit exponent α <= 0 [-1]. The cpu scale uses α = −0.01 = −1/λ, DRAG's temperature: with
    #: pixel-summed log-likelihoods α = −1 ... −0.03 let one frame take a minibatch's weight and the
    #: VAE collapse (``benchmarks/results/imagination/alpha``, docs/imagination.md)
    alpha: float = -0.01
    #: units of ``lam`` and ``alpha``: "nats" (the per-sample log-likelihoods as they are) or "spread"
    #: (standardised over the minibatch: divided by their standard deviation, so that λ and α keep their meaning under any
    #: likelihood and frame size; :func:`~sb3_drag.representation.weighting.in_spread_units`) [nats]
    weight_scale: str = "nats"
    #: number M >= 1 of importance samples of the log p(x) estimate L̃ [1]
    n_importance_samples: int = 1
    #: Adam learning rate of the VAE [1e-3]
    vae_lr: float = 1e-3
    #: Adam learning rate of the DRAG weighter [2e-6]; the cpu scale makes ~200x fewer weighter
    #: steps (10 epochs, ~1/40 of the phases), so its default is larger
    weighter_lr: float = 1e-4
    #: EMA rate τ of the delayed encoder, Eq. (6); 1 = no smoothing [0.05]
    tau: float = 0.05
    #: EMA update after every VAE step (Alg. 1, line 16) instead of once per phase (App. A.2.2).
    #: The cpu scale has ~40x fewer phases than the paper: once per phase at τ = 0.05 would leave
    #: the acting encoder near its random initialisation for the whole run [paper scale: False]
    ema_per_step: bool = True
    #: after each phase, rotate (or reflect) the acting encoder's latents onto the previous phase's
    #: coordinates: the orthogonal map that best carries the new encodings of ``train_size`` buffer
    #: frames onto their old ones (orthogonal Procrustes). The prior N(0, I) is invariant under it,
    #: so prior goals stay valid, while the agent's inputs stop jumping between phases [False: not
    #: in the paper, whose EMA per phase moves the acting encoder slowly]
    align_latents: bool = True
    #: after each phase, centre and scale the acting encoder's latents so that ``train_size``
    #: buffer frames spread with unit RMS (one scale for all dimensions: the map keeps its shape).
    #: An undertrained VAE squeezes every frame into ~0.01 latent units: the success radius δ then
    #: covers every state, every hindsight reward fires and prior goals lie outside the data, and
    #: the agent learns nothing [False: not in the paper, whose VAE trains ~40x more]
    standardize_latents: bool = True
    #: the refit's statistics are weighted by the method's own sample weights (:meth:`Representation.sample_weights`:
    #: uniform for RIG), the distribution whose aggregate posterior the weighted VAE fits to N(0, I)
    standardize_weighted: bool = False
    #: the refit raises the latents' (weighted) RMS spread to at least this, and leaves a larger
    #: spread as the VAE has it (0 never rescales); ``None`` (default) always scales to unit spread
    min_latent_spread: float | None = None
    #: the refit moves the centre to the (weighted) mean latent; False scales about the VAE's own
    #: origin, the centre of its prior N(0, I), and with ``min_latent_spread`` leaves a large enough
    #: spread exactly as the VAE has it
    centre_latents: bool = True
    #: number N of frames drawn from the buffer at every epoch of a phase [1000]
    train_size: int = 1000
    #: minibatch size n of the weighter and VAE steps [100]
    batch_size: int = 100
    #: epochs per training phase; each epoch draws N fresh frames [50; 10 at the cpu scale]
    n_epochs: int = 10
    #: chunk size of ``encode``/``decode`` (bounds memory, no effect on results; 256 fits the
    #: activations of the cpu-scale encoder in cache)
    encode_batch_size: int = 256
    #: precision of the training phase: "bfloat16" runs the conv and dense stacks of the VAE and
    #: the weighter under autocast (heads, likelihoods, KL, weights and losses stay float32);
    #: "auto" picks it where the hardware computes bfloat16 natively (CPU with AVX512-BF16 or AMX,
    #: CUDA Ampere or newer), else "float32". Encoding for the agent is always float32 [float32]
    training_precision: str = "auto"

    def __post_init__(self) -> None:
        check_fields(self)  # a TypeError naming the field and an example; lists become tuples
        self._validate()

    @property
    def weighter_architecture(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(conv channels, dense sizes) of the DRAG weighter, ``None`` fields resolved to the encoder's."""
        channels = self.channels if self.weighter_channels is None else self.weighter_channels
        return channels, self.dense if self.weighter_dense is None else self.weighter_dense

    def _validate(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if (
                isinstance(value, float)
                and not math.isfinite(value)
                and not (f.name in INFINITE_ALLOWED and value == math.inf)
            ):
                raise ValueError(f"{f.name} must be a finite number, got {value}; e.g. {f.name}={f.default!r}")
        weighting = weighting_class(self.method)  # ValueError for an unknown method
        weighting.settings_of(self)  # ValueError / TypeError for a setting the method does not have
        weighting.check_config(self)  # ValueError for what it cannot use
        if self.training_precision not in PRECISIONS:
            raise ValueError(f"training_precision must be one of {PRECISIONS}, got {self.training_precision!r}")
        if self.likelihood not in LIKELIHOODS:
            raise ValueError(f"likelihood must be one of {LIKELIHOODS}, got {self.likelihood!r}")
        check_lam(self.lam)
        if self.weight_scale not in WEIGHT_SCALES:
            raise ValueError(
                f"weight_scale must be one of {WEIGHT_SCALES}, got {self.weight_scale!r}{did_you_mean(str(self.weight_scale), list(WEIGHT_SCALES))}"
            )
        if self.weight_scale == "spread" and self.batch_size < 2:
            raise ValueError("weight_scale='spread' needs batch_size >= 2 (a spread over the minibatch); raise batch_size")
        if self.alpha > 0:
            raise ValueError(f"alpha (α) must be <= 0, got {self.alpha}; the paper uses alpha=-1")
        if self.min_latent_spread is not None and not self.min_latent_spread >= 0:
            raise ValueError(
                f"min_latent_spread must be >= 0 or None, got {self.min_latent_spread}; None always rescales to unit spread"
            )
        if self.n_importance_samples < 1:
            raise ValueError(f"n_importance_samples (M) must be >= 1, got {self.n_importance_samples}")
        if not 0 < self.tau <= 1:
            raise ValueError(f"tau (τ) must be in (0, 1], got {self.tau}; the paper uses tau=0.05")
        for name in ("latent_dim", "train_size", "batch_size", "n_epochs", "encode_batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.batch_size > self.train_size:
            raise ValueError(
                f"batch_size (n={self.batch_size}) must be <= train_size (N={self.train_size}); "
                "lower batch_size or raise train_size"
            )
        for name in ("beta", "gaussian_std"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("vae_lr", "weighter_lr"):
            if not float32_positive(getattr(self, name)):
                raise ValueError(f"{name} must be {FLOAT32_RANGE}, got {getattr(self, name)}")
        for prefix, (channels, dense) in [("", (self.channels, self.dense)), ("weighter_", self.weighter_architecture)]:
            if not channels or not dense or min(channels + dense) < 1:
                raise ValueError(
                    f"{prefix}channels and {prefix}dense need at least one positive entry each, got {channels} and {dense}"
                )
            conv_spatial_sizes(self.image_size, len(channels))  # raises for unsupported image sizes

    @classmethod
    def paper(cls, **overrides: Any) -> RepresentationConfig:
        """The paper's scale: 82 px, channels 32-64-128-256, dense 512-128 (VAE and weighter), β = 2,
        50 epochs, weighter lr 2e-6, Skew-Fit α = −1 (Table 1)."""
        values: dict[str, Any] = {
            "image_size": PAPER_IMAGE_SIZE,
            "channels": (32, 64, 128, 256),
            "dense": (512, 128),
            "beta": 2.0,
            "n_epochs": 50,
            "alpha": -1.0,
            "weighter_channels": None,
            "weighter_dense": None,
            "weighter_lr": 2e-6,
            "ema_per_step": False,
            "align_latents": False,
            "standardize_latents": False,
        }
        return cls.from_dict({**values, **overrides})

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RepresentationConfig:
        """Build a config from a plain dict (e.g. a yml ``representation:`` block).

        :param d: field names to values; missing fields keep their defaults
        :raises ValueError: for an unknown key, suggesting the closest valid one
        """
        names = [f.name for f in dataclasses.fields(cls)]
        for key in d:
            if key not in names:
                raise ValueError(
                    f"unknown representation setting {key!r}{did_you_mean(str(key), names)} (valid settings: {', '.join(names)})"
                )
        return cls(**d)

    def replace(self, **overrides: Any) -> RepresentationConfig:
        """A copy with some fields changed (unknown names rejected like :meth:`from_dict`)."""
        return self.from_dict({**self.to_dict(), **overrides})

    def to_dict(self) -> dict[str, Any]:
        """Plain, yaml-safe dict of every field (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}


__all__ = ["INFINITE_ALLOWED", "RepresentationConfig"]

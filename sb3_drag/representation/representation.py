"""The representation of a visual GCRL agent: β-VAE, delayed (EMA) encoder, sample weighting and
the representation phase of Algorithm 1.

Paper: Castanet et al. 2025, Algorithm 1 (App. B), Eq. (5)-(6) and App. A.2 (paper-notes §2-§4).
"""

from __future__ import annotations

import contextlib
import copy
import os
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch
from scipy.linalg import orthogonal_procrustes
from torch import nn

from sb3_drag.files import atomic_path
from sb3_drag.finite import NonFiniteError, describe, nonfinite_entries, nonfinite_tensors
from sb3_drag.representation.config import RepresentationConfig
from sb3_drag.representation.methods import LogPx, Weighting, weighting_class
from sb3_drag.representation.precision import autocast, training_dtype
from sb3_drag.representation.vae import ConvBetaVAE, check_frame_batch, frames_to_tensor, tensor_to_frames
from sb3_drag.representation.weighting import effective_sample_size, estimate_log_px, weighted_negative_elbo
from sb3_drag.threads import SMALL_BATCH, torch_threads

#: 3: the weighting's state under "weighting" (2 had DRAG's "weighter" and "weighter_optimizer" at the top)
STATE_FORMAT_VERSION = 3
#: seed of the (fixed) noise :meth:`Representation.sample_weights` uses, so plots are reproducible
SAMPLE_WEIGHTS_SEED = 0


def weighted_spread(latents: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted mean m of latents (B, d) and their weighted RMS spread sqrt(Σ_i w_i ||z_i − m||² / (d Σ_i w_i)).

    :param latents: (B, d)
    :param weights: (B,) non-negative, not all zero
    :return: m as float32 (d,), and the spread
    """
    w = np.asarray(weights, dtype=np.float64) / np.sum(weights)
    z = np.asarray(latents, dtype=np.float64)
    mean = w @ z
    return mean.astype(np.float32), float(np.sqrt(w @ ((z - mean) ** 2).mean(axis=1)))


#: how :func:`phase_statistics` reduces a per-step statistic over a phase (default: the mean)
PHASE_REDUCTIONS: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {"weight_min": torch.min, "weight_max": torch.max}


def phase_statistics(steps: list[dict[str, torch.Tensor]]) -> dict[str, float]:
    """The statistics of a phase from those of its steps, by name: the mean over the steps, or the
    reduction :data:`PHASE_REDUCTIONS` names (the min and max over all the phase's weights).

    :param steps: one dict of scalar tensors per step, all with the same keys
    """
    names = steps[0].keys() if steps else ()
    return {k: float(PHASE_REDUCTIONS.get(k, torch.mean)(torch.stack([s[k] for s in steps]).cpu())) for k in names}


class PhaseInterrupted(Exception):
    """A representation phase stopped at ``should_stop``; the representation is as before the phase."""


@torch.no_grad()
def ema_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """φ̂ ← τ·φ + (1 − τ)·φ̂ for every parameter (Eq. 6); τ = 1 copies ``source`` exactly.

    :param target: the delayed module φ̂, updated in place
    :param source: the current module φ
    :param tau: EMA rate τ in (0, 1]
    """
    for p_hat, p in zip(target.parameters(), source.parameters(), strict=True):
        p_hat.lerp_(p, tau)  # Eq. (6): p̂ + τ(p − p̂), exact for τ = 1


def _vae(c: RepresentationConfig) -> ConvBetaVAE:
    """The β-VAE of a config (on torch's current default device)."""
    return ConvBetaVAE(c.image_size, c.latent_dim, c.channels, c.dense, c.beta, c.likelihood, c.gaussian_std)


class Representation:
    """β-VAE, its delayed encoder and the VAE sample weighting of RIG, Skew-Fit, DRAG or a registered method.

    Paper: Castanet et al. 2025, "Imagine Beyond! Distributionally Robust Auto-Encoding for State
    Space Coverage in Online Reinforcement Learning", Algorithm 1.

    The agent sees the *delayed* encoder (:meth:`encode`); :meth:`train_phase` trains the current
    VAE (and a learned weighting such as DRAG's weighter) and then moves the delayed encoder
    towards it. The weighting is the :class:`~sb3_drag.representation.methods.Weighting` registered
    as ``config.method`` (:attr:`weighting`).

    :param config: all settings; ``None`` uses the defaults (cpu scale)
    :param device: torch device of the networks
    :param seed: seed of the network initialisation, of the reparameterisation noise and of
        :meth:`sample_prior`; ``None`` draws one
    :param overrides: config fields to change, e.g. ``Representation(method="rig", image_size=64)``

    Example:
        >>> import numpy as np
        >>> rep = Representation(method="rig", image_size=32, train_size=20, batch_size=10, n_epochs=1, seed=0)
        >>> frames = np.zeros((5, 32, 32, 3), dtype=np.uint8)
        >>> rep.encode(frames).shape
        (5, 2)
        >>> stats = rep.train_phase(lambda n: np.zeros((n, 32, 32, 3), dtype=np.uint8))
        >>> rep.n_phases, sorted(stats)[:3]
        (1, ['elbo', 'ess', 'kl'])
    """

    def __init__(
        self,
        config: RepresentationConfig | None = None,
        *,
        device: str | torch.device = "cpu",
        seed: int | None = None,
        **overrides: Any,
    ) -> None:
        if config is None:
            config = RepresentationConfig.from_dict(overrides)
        elif not isinstance(config, RepresentationConfig):
            raise TypeError(
                f"config must be a RepresentationConfig or None, got {type(config).__name__}; "
                "build one with RepresentationConfig.from_dict(d) or pass the settings as keywords"
            )
        elif overrides:
            config = config.replace(**overrides)
        self.config = config
        self.device = torch.device(device)
        self.seed = int(np.random.SeedSequence().generate_state(1)[0]) if seed is None else int(seed)
        c = config
        #: autocast dtype of the training phase (``None``: float32), from ``config.training_precision``
        self.training_dtype = training_dtype(c.training_precision, self.device)
        with torch.random.fork_rng(devices=[]):  # seeded initialisation, global RNG untouched
            torch.manual_seed(self.seed)
            self.vae = _vae(c)
            #: the sample weighting r_i of Eq. (5), built right after the VAE from the same seed
            self.weighting: Weighting = weighting_class(c.method)(c, self.device, self._precision)
        self.vae.to(self.device)
        self.ema_encoder = copy.deepcopy(self.vae.encoder).requires_grad_(False)
        self.vae_optimizer = torch.optim.Adam(self.vae.parameters(), lr=c.vae_lr)
        self._generator = torch.Generator(device=self.device)
        self._generator.manual_seed(self.seed)
        self._np_rng = np.random.default_rng(self.seed)
        self.n_phases = 0
        #: the acting coordinates are ``(μ - offset) @ alignment`` (:meth:`fit_coordinates`)
        self.offset = np.zeros(c.latent_dim, dtype=np.float32)
        self.alignment = np.eye(c.latent_dim, dtype=np.float32)

    # ----------------------------------------------------------------------------- properties
    @property
    def method(self) -> str:
        """``"rig"``, ``"skewfit"``, ``"drag"`` or a registered method's name."""
        return self.config.method

    @staticmethod
    def tensor_bytes(config: RepresentationConfig) -> int:
        """Bytes the representation's tensors take, in order of magnitude (to check a config before
        anything is allocated): the VAE's parameters with their gradients and two Adam moments, and
        the delayed encoder (float32; the weighter is small). The VAE is built on torch's ``meta``
        device, which allocates nothing.

        :param config: the representation's settings
        """
        with torch.device("meta"):
            vae = _vae(config)
        return 4 * (4 * sum(p.numel() for p in vae.parameters()) + sum(p.numel() for p in vae.encoder.parameters()))

    @property
    def latent_dim(self) -> int:
        """Dimension d of the latent space."""
        return self.config.latent_dim

    @property
    def image_shape(self) -> tuple[int, int, int]:
        """Shape (H, W, 3) of the uint8 frames this representation takes."""
        return (self.config.image_size, self.config.image_size, 3)

    @property
    def training_precision(self) -> str:
        """Precision the training phase runs in here: ``"float32"`` or ``"bfloat16"`` (``"auto"`` resolved)."""
        return "float32" if self.training_dtype is None else "bfloat16"

    def __repr__(self) -> str:
        return (
            f"Representation(method={self.method!r}, image_shape={self.image_shape}, latent_dim={self.latent_dim}, "
            f"training_precision={self.training_precision!r}, n_phases={self.n_phases})"
        )

    # ----------------------------------------------------------------------------- inference
    def _check_frames(self, frames: np.ndarray) -> None:
        """TypeError for anything but uint8 (B, H, W, 3) arrays, ValueError for another frame size."""
        check_frame_batch(frames)
        if tuple(frames.shape[1:]) != self.image_shape:
            raise ValueError(
                f"frames must have shape (B, {', '.join(map(str, self.image_shape))}) for this representation "
                f"(image_size={self.config.image_size}), got {frames.shape}; render the env at that size"
            )

    def _to_input(self, frames: np.ndarray) -> torch.Tensor:
        self._check_frames(frames)
        return frames_to_tensor(frames, self.device)

    @torch.no_grad()
    def _encode_with(self, encoder: nn.Module, frames: np.ndarray) -> np.ndarray:
        self._check_frames(frames)
        bs = self.config.encode_batch_size
        with torch_threads(1 if len(frames) <= SMALL_BATCH else None):  # per-step encoding: sb3_drag.threads
            chunks = [encoder(frames_to_tensor(frames[i : i + bs], self.device))[0].cpu() for i in range(0, len(frames), bs)]
        latents = torch.cat(chunks).numpy() if chunks else np.zeros((0, self.latent_dim), dtype=np.float32)
        if not np.isfinite(latents).all():
            raise NonFiniteError(
                f"the encoder gave non-finite latents; its parameters hold NaN/inf: {describe(nonfinite_tensors(encoder))}"
            )
        return (latents - self.offset) @ self.alignment

    def encode(self, frames: np.ndarray) -> np.ndarray:
        """Latents of frames under the delayed (EMA) encoder: the posterior mean μ_φ̂(x).

        :param frames: uint8 (B, H, W, 3)
        :return: float32 (B, d)
        """
        return self._encode_with(self.ema_encoder, frames)

    def encode_current(self, frames: np.ndarray) -> np.ndarray:
        """Like :meth:`encode` with the current (non-delayed) encoder μ_φ (embedding-shift metrics)."""
        return self._encode_with(self.vae.encoder, frames)

    @torch.no_grad()
    def decode(self, latents: np.ndarray) -> np.ndarray:
        """Decoder means (Bernoulli probabilities) of latents as uint8 frames, with the current decoder.

        :param latents: (B, d)
        :return: uint8 (B, H, W, 3)
        """
        latents = np.asarray(latents, dtype=np.float32)
        if latents.ndim != 2 or latents.shape[1] != self.latent_dim:
            raise ValueError(f"latents must have shape (B, {self.latent_dim}), got {latents.shape}")
        if not np.isfinite(latents).all():
            raise NonFiniteError("latents must be finite, got NaN or inf")
        bs = self.config.encode_batch_size
        latents = np.ascontiguousarray(latents @ np.linalg.inv(self.alignment) + self.offset, dtype=np.float32)  # VAE's own
        frames = [
            tensor_to_frames(self.vae.decode(torch.from_numpy(latents[i : i + bs]).to(self.device)))
            for i in range(0, len(latents), bs)
        ]
        return np.concatenate(frames) if frames else np.zeros((0, *self.image_shape), dtype=np.uint8)

    def sample_prior(self, n: int, rng: np.random.Generator | None = None) -> np.ndarray:
        """Draw n latents from the prior N(0, I) (the paper's training goals).

        :param n: number of samples
        :param rng: numpy generator; ``None`` uses the representation's own seeded generator
        :return: float32 (n, d)
        """
        rng = self._np_rng if rng is None else rng
        return rng.standard_normal((n, self.latent_dim)).astype(np.float32)

    def sample_weights(self, frames: np.ndarray) -> np.ndarray:
        """The weights the method gives these frames taken as one minibatch (mean 1).

        Ones for RIG, the closed-form p(x)^α weights for Skew-Fit, r_ψ for DRAG. The importance
        samples use a fixed seed, so repeated calls agree and training noise is not consumed.

        :param frames: uint8 (B, H, W, 3)
        :return: float64 (B,)
        """
        generator = torch.Generator(device=self.device)
        generator.manual_seed(SAMPLE_WEIGHTS_SEED)
        return self._minibatch_weights(self._to_input(frames), generator).double().cpu().numpy()

    def nonfinite_parameters(self) -> list[str]:
        """Names of the networks' parameters (VAE, delayed encoder, weighting's) and of their
        optimisers' state entries that hold NaN or inf (Adam's moments can overflow while the
        parameters stay finite)."""
        modules = {"vae": self.vae, "ema_encoder": self.ema_encoder, **self.weighting.modules()}
        parameters = [f"{prefix}.{name}" for prefix, module in modules.items() for name in nonfinite_tensors(module)]
        optimisers = {"vae_optimizer": self.vae_optimizer.state_dict(), "weighting": self.weighting.state_dict()}
        return parameters + [name for name in nonfinite_entries(optimisers) if "optimizer" in name]

    # ----------------------------------------------------------------------------- training
    def _precision(self) -> contextlib.AbstractContextManager[Any]:
        """The autocast of the training phase (``config.training_precision``)."""
        return autocast(self.device, self.training_dtype)

    def _log_px(self, x: torch.Tensor, generator: torch.Generator) -> LogPx:
        """L̃(x) under the current VAE on demand, without gradient (paper-notes §9.1 (ii))."""

        @torch.no_grad()
        def log_px() -> torch.Tensor:
            return estimate_log_px(x, self.vae.encode, self.vae.log_likelihood, self.config.n_importance_samples, generator)

        return log_px

    @torch.no_grad()
    def _minibatch_weights(self, x: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """r_i of Eq. (5) for one minibatch, from the method's weighting."""
        return self.weighting.weights(x, self._log_px(x, generator))

    def _vae_step(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """One Adam step of (φ, θ) on the weighted negative ELBO of Eq. (5); returns its statistics."""
        with self._precision():
            r = self._minibatch_weights(x, self._generator)
            log_likelihood, kl = self.vae(x, self._generator)
            loss = weighted_negative_elbo(log_likelihood, kl, r, self.vae.beta)  # Eq. (5)
        self.vae_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.vae_optimizer.step()
        if self.config.ema_per_step:
            ema_update(self.ema_encoder, self.vae.encoder, self.config.tau)
        ll, kl = log_likelihood.detach(), kl.detach()
        return {
            "recon": -ll.mean(),
            "kl": kl.mean(),
            "elbo": (ll - kl).mean(),
            "loss": loss.detach(),
            "weight_min": r.min(),
            "weight_max": r.max(),
            "weight_mean": r.mean(),
            "ess": effective_sample_size(r),
        }

    def train_phase(
        self, sample_images: Callable[[int], np.ndarray], should_stop: Callable[[], bool] | None = None
    ) -> dict[str, float]:
        """One representation phase of Algorithm 1.

        ``n_epochs`` times: draw Γ = ``sample_images(N)``; (a learned weighting such as DRAG's) one
        weighter step per minibatch of n frames of Γ; one weighted-VAE step per minibatch of the
        same Γ. Then the EMA update of the delayed encoder (after every VAE step instead if
        ``ema_per_step``).

        :param sample_images: ``sample_images(N)`` returns N uint8 frames (N, H, W, 3), e.g.
            uniformly from the replay buffer
        :param should_stop: checked before every weighter and VAE step; when it returns true
            :class:`PhaseInterrupted` is raised (a Ctrl-C within one step, and the phase can be
            rerun exactly)
        :raises NonFiniteError: when the parameters hold NaN/inf before the phase, or a step
            gives a non-finite loss or weight. On any error the representation is left as before
            the phase (:meth:`restored_on_error`)
        :return: phase statistics: ``recon`` (mean −log p(x|z), summed over pixels), ``kl``,
            ``elbo`` (mean β = 1 ELBO), ``loss`` (weighted loss of Eq. 5), ``weight_min``,
            ``weight_max``, ``weight_mean``, ``ess`` (mean Kish effective sample size of a
            minibatch, out of n), ``phase_time`` (s), ``n_phases``, and the weighting's step
            statistics (DRAG: ``weighter_loss``, mean J_ψ). Means are over the phase's steps;
            min/max over all its weights (:func:`phase_statistics`).
        """
        c, start, phase = self.config, time.perf_counter(), self.n_phases + 1
        broken = self.nonfinite_parameters()
        if broken:
            raise NonFiniteError(f"representation phase {phase}: the parameters hold NaN/inf before it ({describe(broken)})")
        weighting_steps: list[dict[str, torch.Tensor]] = []
        vae_steps: list[dict[str, torch.Tensor]] = []
        with self.restored_on_error():
            if c.align_latents or c.standardize_latents:
                reference = sample_images(c.train_size)
                before = self.encode(reference) if c.align_latents else None
            for _ in range(c.n_epochs):
                minibatches = self._draw_minibatches(sample_images)
                for x in minibatches if self.weighting.learned else ():  # Alg. 1, lines 9-12
                    self._check_stop(should_stop, phase)
                    weighting_steps.append(self.weighting.step(x, self._log_px(x, self._generator)))
                    self._check_finite(weighting_steps[-1], phase, f"weighter step {len(weighting_steps)}")
                for x in minibatches:  # Alg. 1, lines 13-16
                    self._check_stop(should_stop, phase)
                    vae_steps.append(self._vae_step(x))
                    self._check_finite(vae_steps[-1], phase, f"VAE step {len(vae_steps)}")
            if not c.ema_per_step:
                ema_update(self.ema_encoder, self.vae.encoder, c.tau)  # Eq. (6), once per phase
            broken = self.nonfinite_parameters()
            if broken:
                raise NonFiniteError(
                    f"representation phase {phase}: its last step left non-finite parameters or optimiser state "
                    f"({describe(broken)}); the representation is left as before the phase. Usual cause: a learning rate "
                    f"or a loss weight too large (vae_lr={c.vae_lr:g}, beta={c.beta:g})"
                )
            if c.align_latents or c.standardize_latents:
                self.fit_coordinates(reference, before)
        self.n_phases += 1
        stats = {**phase_statistics(vae_steps), **phase_statistics(weighting_steps), "n_phases": float(self.n_phases)}
        return {**stats, "phase_time": time.perf_counter() - start}

    @contextlib.contextmanager
    def restored_on_error(self) -> Iterator[None]:
        """Put the representation back as it was on entry when the block raises (and re-raise).

        :meth:`train_phase` runs inside one; a caller that does more after a phase (e.g. re-encode
        a replay buffer, which can be interrupted too) wraps both in one, so that an error in the
        second undoes the first.
        """
        before = copy.deepcopy(self.state_dict())
        try:
            yield
        except BaseException:
            self.load_state_dict(before)
            raise

    def _draw_minibatches(self, sample_images: Callable[[int], np.ndarray]) -> tuple[torch.Tensor, ...]:
        """One epoch's Γ = ``sample_images(N)`` of Algorithm 1, split into minibatches of n."""
        frames = sample_images(self.config.train_size)
        if len(frames) != self.config.train_size:
            raise ValueError(f"sample_images({self.config.train_size}) returned {len(frames)} frames")
        return self._to_input(frames).split(self.config.batch_size)

    @staticmethod
    def _check_stop(should_stop: Callable[[], bool] | None, phase: int) -> None:
        if should_stop is not None and should_stop():
            raise PhaseInterrupted(f"representation phase {phase} interrupted; the representation is as before it")

    def _check_finite(self, stats: dict[str, torch.Tensor], phase: int, step: str) -> None:
        if not all(bool(torch.isfinite(value).all()) for value in stats.values()):
            c = self.config
            raise NonFiniteError(
                f"representation phase {phase}: non-finite loss or weights at its {step}; the representation is left "
                f"as before the phase. Usual cause: a learning rate too large (vae_lr={c.vae_lr:g}"
                + (f", weighter_lr={c.weighter_lr:g})" if self.weighting.learned else ")")
            )

    def fit_coordinates(self, frames: np.ndarray, reference: np.ndarray | None = None) -> float:
        """Refit the acting coordinates ``z = (μ - m) / s · R`` of the encoder's means μ on ``frames``.

        - ``standardize_latents``: m is the frames' mean latent and s their RMS spread (one scalar
          for all dimensions, so the latent map keeps its shape): the latents then spread like
          the prior N(0, I) whatever the VAE's own scale, and δ and prior goals keep their meaning;
          otherwise m = 0, s = 1. ``standardize_weighted`` weights both by the method's sample
          weights, ``min_latent_spread`` only raises a smaller s to it, ``centre_latents=False``
          keeps m = 0.
        - ``reference`` (``align_latents``): R is the orthogonal map that minimises
          ``||z(frames) - reference||`` (orthogonal Procrustes, Schönemann 1966), e.g. onto the
          frames' encodings before a phase; N(0, I) is invariant under R. Otherwise R = I.

        :param frames: uint8 (B, H, W, 3), B >= d
        :param reference: (B, d) latents the frames should keep, or ``None``
        :return: RMS distance between the new encodings and ``reference`` (0 without one)
        """
        c, d = self.config, self.latent_dim
        self.offset, self.alignment = np.zeros(d, np.float32), np.eye(d, dtype=np.float32)
        raw = self.encode(frames)
        if c.standardize_latents:
            weights = self.sample_weights(frames) if c.standardize_weighted else np.ones(len(frames))
            mean, spread = weighted_spread(raw, weights)
            self.offset = mean if c.centre_latents else self.offset
            tiny = float(np.finfo(np.float32).tiny)
            scale = spread if c.min_latent_spread is None else min(1.0, spread / max(c.min_latent_spread, tiny))
            self.alignment = self.alignment / max(scale, tiny)
        if reference is None:
            return 0.0
        z = self.encode(frames)
        rotation, _ = orthogonal_procrustes(z, np.asarray(reference, dtype=np.float32))
        self.alignment = (self.alignment @ rotation).astype(np.float32)
        return float(np.sqrt(np.mean(np.sum((z @ rotation - reference) ** 2, axis=-1))))

    # ----------------------------------------------------------------------------- persistence
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: config, networks, optimisers, phase count and RNG states."""
        return {
            "format_version": STATE_FORMAT_VERSION,
            "config": self.config.to_dict(),
            "seed": self.seed,
            "n_phases": self.n_phases,
            "vae": self.vae.state_dict(),
            "ema_encoder": self.ema_encoder.state_dict(),
            "vae_optimizer": self.vae_optimizer.state_dict(),
            "weighting": self.weighting.state_dict(),
            "torch_generator": self._generator.get_state(),
            "generator_device_type": self.device.type,
            "numpy_rng": self._np_rng.bit_generator.state,
            "offset": torch.from_numpy(self.offset.copy()),
            "alignment": torch.from_numpy(self.alignment.copy()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict` taken from a representation with the same config.

        The next phase is identical to the one the saved representation would have run when both
        use the same device type (the noise generator of a CPU run does not transfer to CUDA).

        :raises ValueError: when the saved config differs from this one (use :meth:`load` instead)
        """
        saved = RepresentationConfig.from_dict(state["config"])
        if saved != self.config:
            diff = {k: (v, getattr(self.config, k)) for k, v in saved.to_dict().items() if v != self.config.to_dict()[k]}
            raise ValueError(
                f"state was saved with a different config (saved, current): {diff}; "
                "build the representation from the saved config, e.g. with Representation.load(path)"
            )
        self.vae.load_state_dict(state["vae"])
        self.ema_encoder.load_state_dict(state["ema_encoder"])
        # deep copies: torch's Optimizer.load_state_dict keeps the given state tensors, which
        # another live representation's optimiser would otherwise go on updating in place
        self.vae_optimizer.load_state_dict(copy.deepcopy(state["vae_optimizer"]))
        if "weighting" in state:
            self.weighting.load_state_dict(state["weighting"])
        elif state.get("weighter") is not None:  # format 2: DRAG's weighter at the top level
            self.weighting.load_state_dict({k: state[k] for k in ("weighter", "weighter_optimizer")})
        self.seed = int(state["seed"])
        self.n_phases = int(state["n_phases"])
        if state["generator_device_type"] == self.device.type:
            self._generator.set_state(state["torch_generator"].cpu())
        else:  # a CPU generator state does not fit a CUDA generator: reseed, reproducibly
            self._generator.manual_seed(self.seed + self.n_phases)
        self._np_rng.bit_generator.state = state["numpy_rng"]
        if "alignment" in state:  # format 1 (before align/standardize_latents) encoded in the VAE's own coordinates
            self.offset = state["offset"].cpu().numpy().astype(np.float32)
            self.alignment = state["alignment"].cpu().numpy().astype(np.float32)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`state_dict` to ``path`` atomically (:func:`sb3_drag.files.atomic_path`)."""
        with atomic_path(path) as tmp:
            torch.save(self.state_dict(), tmp)

    @classmethod
    def load(cls, path: str | os.PathLike[str], device: str | torch.device = "cpu") -> Representation:
        """Rebuild a representation saved with :meth:`save` (config, networks, optimisers, RNG states).

        :param path: file written by :meth:`save`
        :param device: torch device to load onto
        """
        state = torch.load(os.fspath(path), map_location=device, weights_only=True)
        return cls.from_state_dict(state, device=device)

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], device: str | torch.device = "cpu") -> Representation:
        """Rebuild a representation from a :meth:`state_dict` (e.g. embedded in a training checkpoint)."""
        rep = cls(RepresentationConfig.from_dict(state["config"]), device=device, seed=int(state["seed"]))
        rep.load_state_dict(state)
        return rep

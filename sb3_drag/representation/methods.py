"""The sample weightings r_i of the VAE loss (Eq. 5) as plug-ins: one class per method, and the
registry that maps a ``method`` name to its class.

Paper: Castanet et al. 2025, Eq. (5): RIG weights uniformly, Skew-Fit with the closed-form
p(x)^α weights (App. C.2), DRAG with the learned r_ψ of Eq. (2) trained on Eq. (4).

A new method is a :class:`Weighting` subclass registered from any code, without editing the package.
Its tunables are a frozen dataclass, its :attr:`Weighting.Settings`, set from the yml's
``representation.settings`` block (``RepresentationConfig(settings={...})``):

Example:
    >>> import torch
    >>> class Halves(Weighting):
    ...     '''Weight 1.5 on the first half of each minibatch, 0.5 on the second.'''
    ...     def weights(self, x, log_px):
    ...         return torch.where(torch.arange(x.shape[0]) < x.shape[0] // 2, 1.5, 0.5)
    >>> register_weighting("halves", Halves)
    >>> "halves" in methods()
    True
    >>> unregister_weighting("halves")
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar

import torch
from torch import nn

from sb3_drag.checks import check_fields, did_you_mean
from sb3_drag.representation.dro import AdversarialWeighter
from sb3_drag.representation.weighting import DROWeighter, check_lam, in_spread_units, skewfit_weights

if TYPE_CHECKING:
    from sb3_drag.representation.config import RepresentationConfig

#: ``log_px()`` returns L̃(x) of the minibatch under the current VAE, without gradient (§3.1). It is
#: lazy: the estimate costs an encoder and decoder pass and draws noise from the phase's generator,
#: so a weighting that does not need it (RIG, DRAG's weights) leaves the noise stream untouched
LogPx = Callable[[], torch.Tensor]
#: ``precision()`` enters the training phase's autocast (``config.training_precision``)
Precision = Callable[[], AbstractContextManager[Any]]


@dataclass(frozen=True)
class NoSettings:
    """The settings of a weighting without tunables of its own."""


class Weighting:
    """A sample weighting of the VAE loss: the weights r_i of one minibatch, and optionally a
    learning step before the VAE's steps (Algorithm 1, lines 9-12).

    Paper: Castanet et al. 2025, Eq. (5) and Algorithm 1.

    :class:`~sb3_drag.Representation` builds the weighting of ``config.method`` once, with its
    seeded initialisation, right after the VAE; it calls :meth:`step` on every minibatch of an
    epoch (when :attr:`learned`) and then :meth:`weights` in every VAE step, both under
    ``precision()``.

    :param config: the representation's settings (read what the method needs, e.g. ``alpha``)
    :param device: the networks' device
    :param precision: context of the training phase's forward passes (autocast)
    """

    #: whether :meth:`step` learns something (only then does the phase make the weighter steps)
    learned: ClassVar[bool] = False
    #: the method's display name in plots and tables (``None``: its registered name)
    label: ClassVar[str | None] = None
    #: the method's own tunables: a frozen dataclass with a default for every field, filled from
    #: ``config.settings`` (the yml's ``representation.settings`` block) into :attr:`settings`
    Settings: ClassVar[type] = NoSettings

    def __init__(self, config: RepresentationConfig, device: torch.device, precision: Precision) -> None:
        self.config, self.device, self.precision = config, device, precision
        self.settings = self.settings_of(config)

    @classmethod
    def settings_of(cls, config: RepresentationConfig) -> Any:
        """``config.settings`` as a :attr:`Settings` instance, each value checked against its annotation.

        :raises ValueError: for a name the method does not have, suggesting the closest one
        :raises TypeError: for a value of the wrong type
        """
        names = [f.name for f in fields(cls.Settings)]
        for key in config.settings:
            if key not in names:
                valid = ", ".join(names) if names else "none"
                raise ValueError(
                    f"method {config.method!r} has no setting {key!r}{did_you_mean(str(key), names)} "
                    f"(its representation.settings: {valid})"
                )
        settings = cls.Settings(**config.settings)
        check_fields(settings)  # a TypeError naming the setting and its default
        return settings

    @classmethod
    def check_config(cls, config: RepresentationConfig) -> None:
        """ValueError for settings the method cannot use (called by :class:`RepresentationConfig`)."""

    def scaled(self, values: torch.Tensor) -> torch.Tensor:
        """Per-sample losses or log-likelihoods in the units of λ and α (``config.weight_scale``):
        as they are ("nats"), or standardised over the minibatch ("spread", :func:`in_spread_units`)."""
        return in_spread_units(values) if self.config.weight_scale == "spread" else values

    def weights(self, x: torch.Tensor, log_px: LogPx) -> torch.Tensor:
        """r_i of Eq. (5) for one minibatch, without gradient: non-negative, shape (n,), mean 1.

        :param x: the minibatch, float (n, 3, H, W) in [0, 1]
        :param log_px: L̃(x) of the minibatch on demand (:data:`LogPx`)
        """
        raise NotImplementedError(f"{type(self).__name__} must define weights(x, log_px)")

    def step(self, x: torch.Tensor, log_px: LogPx) -> dict[str, torch.Tensor]:
        """One learning step on a minibatch (only when :attr:`learned`); returns named scalar
        statistics, averaged over the phase's steps into its statistics."""
        return {}

    def modules(self) -> dict[str, nn.Module]:
        """The weighting's networks by name (checked for NaN/inf with the VAE's)."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        """Everything :meth:`load_state_dict` needs to resume exactly (networks, optimisers)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict`."""


class UniformWeighting(Weighting):
    """RIG: r_i = 1, the plain β-ELBO (Nair et al. 2018)."""

    label = "RIG"

    def weights(self, x: torch.Tensor, log_px: LogPx) -> torch.Tensor:
        return torch.ones(x.shape[0], device=self.device)


class SkewFitWeighting(Weighting):
    """Skew-Fit: r_i = n·softmax(α L̃(x))_i ∝ p(x_i)^α with ``config.alpha`` (App. C.2; Pong et al. 2020),
    L̃ in the units of ``config.weight_scale``."""

    label = "Skew-Fit"

    def weights(self, x: torch.Tensor, log_px: LogPx) -> torch.Tensor:
        return skewfit_weights(self.scaled(log_px()), self.config.alpha)


class DRAGWeighting(Weighting):
    """DRAG: r_ψ = n·softmax f_ψ (Eq. 2), f_ψ a CNN trained on J_ψ (Eq. 4) with loss ℓ = −L̃(x).

    The weighter's architecture is ``config.weighter_architecture``, its Adam learning rate
    ``config.weighter_lr`` and its temperature ``config.lam``, in the units of ``config.weight_scale``.
    """

    label = "DRAG"
    learned = True

    def __init__(self, config: RepresentationConfig, device: torch.device, precision: Precision) -> None:
        super().__init__(config, device, precision)
        network = DROWeighter(config.image_size, *config.weighter_architecture).to(device)
        self.adversary = AdversarialWeighter(network, config.lam, config.weighter_lr, precision)

    @classmethod
    def check_config(cls, config: RepresentationConfig) -> None:
        check_lam(config.lam, finite=True)

    def weights(self, x: torch.Tensor, log_px: LogPx) -> torch.Tensor:
        return self.adversary.weights(x)

    def step(self, x: torch.Tensor, log_px: LogPx) -> dict[str, torch.Tensor]:
        with self.precision():
            losses = self.scaled(-log_px())  # the DRO-VAE's per-sample loss (§3)
        return {"weighter_loss": self.adversary.step(x, losses)}

    def modules(self) -> dict[str, nn.Module]:
        return {"weighter": self.adversary.network}

    def state_dict(self) -> dict[str, Any]:
        return self.adversary.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.adversary.load_state_dict(state)


_REGISTRY: dict[str, type[Weighting]] = {"rig": UniformWeighting, "skewfit": SkewFitWeighting, "drag": DRAGWeighting}
#: the paper's methods, which :func:`unregister_weighting` keeps
BUILTIN_METHODS = tuple(_REGISTRY)


def register_weighting(name: str, cls: type[Weighting]) -> None:
    """Make ``cls`` the weighting of ``method=name`` (configs, ``train.py --method``, benchmarks).

    :param name: the method's name, a new one
    :param cls: a :class:`Weighting` subclass
    :raises ValueError: when ``name`` is taken (unregister it first)
    """
    if not (isinstance(cls, type) and issubclass(cls, Weighting)):
        raise TypeError(f"register_weighting({name!r}, ...) needs a Weighting subclass, got {cls!r}")
    if not name or not isinstance(name, str):
        raise ValueError(f"a weighting's name must be a non-empty string, got {name!r}")
    if name in _REGISTRY:
        raise ValueError(f"method {name!r} is already registered (as {_REGISTRY[name].__name__}); pick another name")
    _REGISTRY[name] = cls


def unregister_weighting(name: str) -> None:
    """Remove a method registered with :func:`register_weighting` (not one of :data:`BUILTIN_METHODS`)."""
    if name in BUILTIN_METHODS:
        raise ValueError(f"method {name!r} is one of the paper's methods {BUILTIN_METHODS} and cannot be removed")
    weighting_class(name)  # a ValueError for unknown names
    del _REGISTRY[name]


def methods() -> tuple[str, ...]:
    """The registered method names: the paper's (RIG, Skew-Fit, DRAG), then the others in registration order."""
    return tuple(_REGISTRY)


def weighting_class(name: str) -> type[Weighting]:
    """The :class:`Weighting` subclass registered as ``name``.

    :raises ValueError: for an unknown name, suggesting the closest registered one
    """
    if name not in _REGISTRY:
        raise ValueError(f"method must be one of {methods()}, got {name!r}{did_you_mean(str(name), list(_REGISTRY))}")
    return _REGISTRY[name]


__all__ = [
    "BUILTIN_METHODS",
    "DRAGWeighting",
    "LogPx",
    "NoSettings",
    "SkewFitWeighting",
    "UniformWeighting",
    "Weighting",
    "methods",
    "register_weighting",
    "unregister_weighting",
    "weighting_class",
]

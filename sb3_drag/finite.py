"""Non-finite values: one error type, and where they hide in a module.

A NaN in a loss spreads to every parameter within one optimiser step, then to every latent and
action. Each part stops at the first one it sees (phases, encoding, gradient updates, checkpoints),
so that a diverged run fails at once with one line instead of saving garbage.
"""

from __future__ import annotations

from itertools import chain
from typing import Any

import numpy as np
import torch
from torch import nn


#: the largest float32: a learning rate beyond it is inf in the optimisers
FLOAT32_MAX = 3.4028234663852886e38
#: the smallest positive float32 (subnormal): a learning rate below half of it is 0 in the optimisers
FLOAT32_MIN = 1.401298464324817e-45
#: what a learning rate must be, for messages
FLOAT32_RANGE = f"> 0 and representable in float32 ({FLOAT32_MIN:.2g} to {FLOAT32_MAX:.3g}), as the optimisers are"


def float32_positive(value: float) -> bool:
    """Whether ``value`` is a positive number that float32 neither rounds to 0 nor overflows."""
    return 0 < value <= FLOAT32_MAX and float(np.float32(value)) > 0


class NonFiniteError(ValueError):
    """A loss, weight, parameter or latent is NaN or infinite."""


def nonfinite_tensors(module: nn.Module) -> list[str]:
    """Names of the module's floating-point parameters and buffers that hold a NaN or an inf."""
    return [
        name
        for name, tensor in chain(module.named_parameters(), module.named_buffers())
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())
    ]


def nonfinite_entries(value: Any, name: str = "") -> list[str]:
    """Names of the NaN/inf float tensors and arrays in nested dicts and lists (a state dict,
    optimiser state included): the one rule for what may be written and what may be resumed."""
    prefix = f"{name}." if name else ""
    if isinstance(value, dict):
        return [n for k, v in value.items() for n in nonfinite_entries(v, f"{prefix}{k}")]
    if isinstance(value, (list, tuple)):
        return [n for i, v in enumerate(value) for n in nonfinite_entries(v, f"{prefix}{i}")]
    if isinstance(value, torch.Tensor) and value.is_floating_point():
        return [] if bool(torch.isfinite(value).all()) else [name]
    if isinstance(value, np.ndarray) and np.issubdtype(value.dtype, np.floating):
        return [] if bool(np.isfinite(value).all()) else [name]
    return []


def describe(names: list[str], limit: int = 3) -> str:
    """``a, b, c and 4 more``: a short list of tensor names for a one-line message."""
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")

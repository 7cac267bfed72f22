"""Non-finite values: one error type, and where they hide in a module.

A NaN in a loss spreads to every parameter within one optimiser step, then to every latent and
action. Each part stops at the first one it sees (phases, encoding, gradient updates, checkpoints),
so that a diverged run fails at once with one line instead of saving garbage.
"""

from __future__ import annotations

from itertools import chain

import torch
from torch import nn


#: the largest float32: a learning rate beyond it is inf in the optimisers
FLOAT32_MAX = 3.4028234663852886e38


class NonFiniteError(ValueError):
    """A loss, weight, parameter or latent is NaN or infinite."""


def nonfinite_tensors(module: nn.Module) -> list[str]:
    """Names of the module's floating-point parameters and buffers that hold a NaN or an inf."""
    return [
        name
        for name, tensor in chain(module.named_parameters(), module.named_buffers())
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())
    ]


def describe(names: list[str], limit: int = 3) -> str:
    """``a, b, c and 4 more``: a short list of tensor names for a one-line message."""
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")

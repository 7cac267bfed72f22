"""Mixed precision of the representation phase: bfloat16 convolutions where the hardware has them.

The VAE and the weighter are written so that they can run under ``torch.autocast``: their conv
and dense stacks then compute in bfloat16, while the heads (μ, log σ², f_ψ), the pixel
likelihood, the KL and every weight and loss stay in float32 (:func:`full_precision`). Only the
training phase uses it; encoding (acting, rewards, :meth:`DRAGBuffer.refresh_latents`) stays in
float32, so latents do not depend on the precision setting's batch effects.
"""

from __future__ import annotations

import contextlib

import torch

PRECISIONS = ("auto", "float32", "bfloat16")


def native_bfloat16(device: torch.device) -> bool:
    """Whether ``device`` computes bfloat16 in hardware (CPU: AVX512-BF16 or AMX; CUDA: Ampere or newer).

    Elsewhere bfloat16 is emulated and slower than float32.
    """
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported(including_emulation=False)
    if device.type == "cpu":
        if not torch.backends.mkldnn.is_available():
            return False
        checks = ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
        return any(getattr(torch.cpu, name, lambda: False)() for name in checks)
    return False


def training_dtype(precision: str, device: torch.device) -> torch.dtype | None:
    """The autocast dtype of the training phase, or ``None`` for plain float32.

    :param precision: ``"float32"``, ``"bfloat16"`` or ``"auto"`` (bfloat16 where
        :func:`native_bfloat16`, else float32)
    :param device: the networks' device
    """
    if precision not in PRECISIONS:
        raise ValueError(f"training_precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "bfloat16" or (precision == "auto" and native_bfloat16(device)):
        return torch.bfloat16
    return None


def autocast(device: torch.device, dtype: torch.dtype | None) -> contextlib.AbstractContextManager:
    """``torch.autocast`` to ``dtype`` on ``device``; a no-op for ``dtype=None``."""
    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=dtype)


def full_precision(x: torch.Tensor) -> contextlib.AbstractContextManager:
    """Autocast off on ``x``'s device: the float32 region of heads, likelihoods and losses.

    A no-op outside autocast, so the per-step encoding pays nothing for it.
    """
    if not torch.is_autocast_enabled(x.device.type):
        return contextlib.nullcontext()
    return torch.autocast(x.device.type, enabled=False)


__all__ = ["PRECISIONS", "autocast", "full_precision", "native_bfloat16", "training_dtype"]

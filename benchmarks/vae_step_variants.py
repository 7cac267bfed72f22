"""One VAE training step (forward, loss, backward) at the cpu scale, as written and in two layouts
that compute the same numbers: channels-last tensors and ``torch.compile`` (issue 29).

The three run interleaved in one process, on the same minibatch, one torch thread by default; the
ratios to the plain step are what compares (absolute times depend on the machine's load). Also
printed: the largest gradient difference of each variant from the plain step, at the same
reparameterisation noise (float tolerance); a compiled step draws its noise with its own random
stream, so its difference is that of another noise draw, not a numerical one.

Usage::

    python benchmarks/vae_step_variants.py                 # 48 px, batch 100, 5 repeats
    python benchmarks/vae_step_variants.py --no-compile    # without torch.compile (it needs a C++ compiler)
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from collections.abc import Callable

import torch

from sb3_drag.representation import RepresentationConfig
from sb3_drag.representation.vae import ConvBetaVAE
from sb3_drag.representation.weighting import weighted_negative_elbo

Step = Callable[[ConvBetaVAE, torch.Tensor], torch.Tensor]


def vae_step(vae: ConvBetaVAE, x: torch.Tensor) -> torch.Tensor:
    """RIG's VAE step: the negative β-ELBO of Eq. (5) with r = 1 on ``x``, its gradients left in ``.grad``."""
    log_likelihood, kl = vae(x)
    loss = weighted_negative_elbo(log_likelihood, kl, torch.ones_like(kl), vae.beta)
    vae.zero_grad()
    loss.backward()
    return loss


def gradients_after(step: Step, vae: ConvBetaVAE, x: torch.Tensor) -> list[torch.Tensor]:
    torch.manual_seed(1)  # the same reparameterisation noise for every variant
    step(vae, x)
    return [p.grad.detach().clone() for p in vae.parameters() if p.grad is not None]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=5, help="VAE steps per timed repeat")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--no-compile", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    config = RepresentationConfig()
    torch.manual_seed(0)
    plain = ConvBetaVAE(config.image_size, config.latent_dim, config.channels, config.dense, config.beta)
    x = torch.rand(config.batch_size, 3, config.image_size, config.image_size)
    variants: dict[str, tuple[Step, ConvBetaVAE, torch.Tensor]] = {
        "plain": (vae_step, plain, x),
        "channels_last": (
            vae_step,
            copy.deepcopy(plain).to(memory_format=torch.channels_last),  # type: ignore[call-overload]
            x.contiguous(memory_format=torch.channels_last),
        ),
    }
    if not args.no_compile:
        start = time.perf_counter()
        compiled: Step = torch.compile(vae_step)  # type: ignore[assignment]
        compiled(copy.deepcopy(plain), x)
        print(f"torch.compile: first call {time.perf_counter() - start:.0f} s")
        variants["torch.compile"] = (compiled, copy.deepcopy(plain), x)
    reference = gradients_after(vae_step, copy.deepcopy(plain), x)
    times: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.repeats):
        for name, (step, vae, batch) in variants.items():
            start = time.perf_counter()
            for _ in range(args.steps):
                step(vae, batch)
            times[name].append((time.perf_counter() - start) / args.steps)
    print(
        f"{config.image_size} px, batch {config.batch_size}, {args.threads} thread(s), median of {args.repeats} x {args.steps} steps"
    )
    print(f"{'variant':>14} | {'ms / step':>9} | {'vs plain':>8} | max |grad diff|")
    for name, (step, vae, batch) in variants.items():
        grads = gradients_after(step, copy.deepcopy(vae), batch)
        diff = max(float((a - b).abs().max()) for a, b in zip(grads, reference))
        ratio = statistics.median(times[name]) / statistics.median(times["plain"])
        print(f"{name:>14} | {1000 * statistics.median(times[name]):9.1f} | {ratio:8.3f} | {diff:.2e}")


if __name__ == "__main__":
    main()

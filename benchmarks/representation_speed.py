"""Wall time of one representation phase (Algorithm 1) per method, with DRAG/RIG measured side by side.

Scales:
- ``cpu``: the :class:`RepresentationConfig` defaults (48 px, channels 32-64-128, dense 256,
  N = 1000, n = 100, 10 epochs);
- ``paper``: :meth:`RepresentationConfig.paper` (82 px, channels 32-64-128-256, dense 512-128,
  50 epochs). On a CPU only ``--paper-epochs`` epochs are run (default 1) and the phase time is
  extrapolated linearly to 50 epochs (every epoch does the same work).

The frames are drawn from a fixed pool of random uint8 images, so the timings cover the
representation only. Methods (and training precisions, ``--precisions``) are run interleaved,
``--repeats`` times, and the median is reported, with the bfloat16/float32 speed-up measured side
by side (bfloat16 is only fast where the hardware has it: AVX512-BF16/AMX CPUs, Ampere+ GPUs).

Usage::

    python benchmarks/representation_speed.py                  # cpu scale
    python benchmarks/representation_speed.py --scale both     # + paper scale (slow on CPU)
    python benchmarks/representation_speed.py --scale paper --device cuda --paper-epochs 50
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from sb3_drag.representation import Representation, RepresentationConfig
from sb3_drag.representation.methods import BUILTIN_METHODS as METHODS  # the paper's three


def frame_pool(image_size: int, size: int = 2000, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (size, image_size, image_size, 3), dtype=np.uint8)


def time_phases(config: RepresentationConfig, device: str, repeats: int) -> dict[str, list[float]]:
    """Seconds per phase for each method at ``config``'s precision, methods interleaved within every repeat."""
    pool = frame_pool(config.image_size)
    rng = np.random.default_rng(1)

    def sample_images(n: int) -> np.ndarray:
        return pool[rng.integers(0, len(pool), n)]

    reps = {m: Representation(config, method=m, device=device, seed=0) for m in METHODS}
    warmup = config.replace(n_epochs=1, train_size=config.batch_size)
    for m in METHODS:  # first-call allocations outside the timing
        Representation(warmup, method=m, device=device, seed=0).train_phase(sample_images)
    times: dict[str, list[float]] = {m: [] for m in METHODS}
    for _ in range(repeats):
        for m, rep in reps.items():
            if device.startswith("cuda"):
                torch.cuda.synchronize()
            start = time.perf_counter()
            rep.train_phase(sample_images)
            if device.startswith("cuda"):
                torch.cuda.synchronize()
            times[m].append(time.perf_counter() - start)
    return times


def report(name: str, config: RepresentationConfig, times: dict[str, list[float]], full_epochs: int) -> dict[str, float]:
    """Print the table of one scale and precision; return the median phase time per method."""
    scale = full_epochs / config.n_epochs
    median = {m: statistics.median(t) for m, t in times.items()}
    steps = config.n_epochs * -(-config.train_size // config.batch_size)
    print(
        f"\n[{name}, training in {config.training_precision}] {config.image_size} px, channels {list(config.channels)}, dense {list(config.dense)}, "
        f"N={config.train_size}, n={config.batch_size}, epochs run={config.n_epochs} "
        f"({steps} VAE steps), repeats={len(next(iter(times.values())))}"
    )
    print(f"{'method':>8} | {'phase (s), run':>15} | {'ms / VAE step':>13} | {f'phase (s), {full_epochs} ep.':>18} | vs rig")
    for m in METHODS:
        print(
            f"{m:>8} | {median[m]:15.2f} | {1000 * median[m] / steps:13.1f} | {median[m] * scale:18.1f} | "
            f"{median[m] / median['rig']:.2f}x"
        )
    print(f"DRAG/RIG = {median['drag'] / median['rig']:.2f}   Skew-Fit/RIG = {median['skewfit'] / median['rig']:.2f}")
    return median


def run_scale(name: str, config: RepresentationConfig, args: argparse.Namespace, full_epochs: int) -> None:
    """Time every precision of ``args.precisions`` at one scale, interleaved per repeat."""
    times: dict[str, dict[str, list[float]]] = {p: {m: [] for m in METHODS} for p in args.precisions}
    for _ in range(args.repeats):
        for p in args.precisions:
            for m, t in time_phases(config.replace(training_precision=p), args.device, 1).items():
                times[p][m] += t
    medians = {p: report(name, config.replace(training_precision=p), times[p], full_epochs) for p in args.precisions}
    if {"float32", "bfloat16"} <= medians.keys():
        speedups = ", ".join(f"{m} {medians['float32'][m] / medians['bfloat16'][m]:.2f}x" for m in METHODS)
        print(f"bfloat16 speed-up over float32 ({name}): {speedups}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scale", choices=["cpu", "paper", "both"], default="cpu")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=1, help="phases timed per method (median reported)")
    parser.add_argument("--paper-epochs", type=int, default=1, help="epochs run at the paper scale (of 50)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument(
        "--precisions",
        nargs="+",
        choices=["float32", "bfloat16", "auto"],
        default=["float32", "bfloat16"],
        help="training precisions to time (RepresentationConfig.training_precision)",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, device {args.device}, {torch.get_num_threads()} CPU thread(s)")
    if args.scale in ("cpu", "both"):
        cpu = RepresentationConfig()
        run_scale("cpu scale", cpu, args, cpu.n_epochs)
    if args.scale in ("paper", "both"):
        paper = RepresentationConfig.paper(n_epochs=args.paper_epochs)
        run_scale("paper scale", paper, args, 50)


if __name__ == "__main__":
    main()

"""Torch thread counts on a shared CPU: one thread for small batches, a count of their own for phases.

A tiny matrix product split over several threads spends its time waiting for them; when another
process holds the cores, each step waits for a descheduled thread and runs many times slower.
Large batches (a phase's minibatches, re-encoding the buffer) gain from more threads on an idle
machine only (``benchmarks/results/throughput.md``). So small-batch inference runs on one thread
whatever the process's count (:data:`SMALL_BATCH`), and ``train.py`` gives phases their own count
(``--phase-threads``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

import torch

#: inference on at most this many inputs runs on one torch thread (per-step encoding of a few envs)
SMALL_BATCH = 64


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, else ``os.cpu_count()``)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


@contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``n`` torch threads (``None``: unchanged), then restore the count.

    :param n: intra-op threads, >= 1
    """
    previous = torch.get_num_threads()
    if n is None or n == previous:
        yield
        return
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def oversubscription_warning(threads: int, cores: int | None = None, load: float | None = None) -> str | None:
    """A one-line warning when the other processes' load plus ``threads`` (> 1) exceeds the cores.

    :param threads: the most torch threads this process will run at once
    :param cores: cores available (default :func:`available_cores`)
    :param load: the 1-minute load average before this process works (default ``os.getloadavg()``)
    :return: the warning, or ``None`` when the threads fit
    """
    cores = available_cores() if cores is None else cores
    if threads <= 1:  # one thread is already the least a run can use
        return None
    if load is None:
        if not hasattr(os, "getloadavg"):
            return None
        load = os.getloadavg()[0]
    if load + threads <= cores + 0.5:
        return None
    return (
        f"the machine is busy (load average {load:.1f} on {cores} cores) and this run uses up to {threads} torch "
        f"thread(s): it may run several times slower; with runs side by side pass --num-threads 1 --phase-threads 1"
    )

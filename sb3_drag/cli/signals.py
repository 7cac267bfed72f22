"""SIGINT/SIGTERM: finish the current step, write a checkpoint, exit cleanly."""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

from sb3_drag.cli.checkpoint import StopRequest


@contextmanager
def stop_on_signals(stop: StopRequest) -> Iterator[StopRequest]:
    """Within the block, SIGINT and SIGTERM set ``stop`` instead of killing the process.

    A second signal raises ``KeyboardInterrupt`` (exit without a new checkpoint; the last
    one stays valid). The previous handlers are restored on exit.

    :param stop: the flag the checkpoint callback watches
    """

    def handle(signum: int, _frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if stop.requested:
            raise KeyboardInterrupt(f"second {name}")
        stop.signal_name = name
        print(f"train.py: {name} received: finishing the current step and writing a checkpoint "
              "(send it again to exit at once)", file=sys.stderr, flush=True)  # fmt: skip

    previous = {sig: signal.signal(sig, handle) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

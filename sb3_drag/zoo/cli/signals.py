"""SIGINT/SIGTERM: finish the current step, write a checkpoint, exit cleanly (or exit at once before training starts)."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

from stable_baselines3.common.callbacks import BaseCallback

from sb3_drag.zoo.cli.checkpoint import StopRequest


class TrainingStarted(BaseCallback):
    """Knows whether ``learn()`` got past the callbacks' set-up (first in the callback list)."""

    started = False

    def _on_training_start(self) -> None:
        self.started = True

    def _on_step(self) -> bool:
        return True


@contextmanager
def stop_on_signals(stop: StopRequest, graceful: Callable[[], bool] = lambda: True) -> Iterator[StopRequest]:
    """Within the block, SIGINT and SIGTERM set ``stop`` instead of killing the process.

    A second signal raises ``KeyboardInterrupt`` (exit without a new checkpoint; the last
    one stays valid), and so does the first while ``graceful()`` is false: while the callbacks
    set themselves up (rendering goal and embedding-shift states, minutes on a first run of a
    MuJoCo env) there is nothing new to checkpoint, and nothing would look at ``stop``. The
    previous handlers are restored on exit.

    :param stop: the flag the checkpoint callback watches
    :param graceful: whether a first signal should only set ``stop`` (``TrainingStarted``)
    """

    def handle(signum: int, _frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if stop.requested:
            raise KeyboardInterrupt(f"second {name}")
        if not graceful():
            raise KeyboardInterrupt(f"{name} before training started")
        stop.signal_name = name
        print(f"train.py: {name} received: finishing the current step and writing a checkpoint "
              "(send it again to exit at once)", file=sys.stderr, flush=True)  # fmt: skip

    previous = {sig: signal.signal(sig, handle) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

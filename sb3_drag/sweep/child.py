"""``python -m sb3_drag.sweep.child PARENT_PID TRAIN_ARGS...``: train.py bound to the process that started it.

A Ray worker that is killed (sweep interrupted, node lost) cannot stop the train.py process it
started. On Linux this launcher asks the kernel to send that process SIGTERM when its parent
dies (``prctl(PR_SET_PDEATHSIG)``): train.py then writes a checkpoint and exits, and the
trial's next attempt resumes from it. Elsewhere the trial's lock file keeps a surviving run
from being trained twice (:mod:`sb3_drag.sweep.trial`).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

#: ``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``
PR_SET_PDEATHSIG = 1


def bind_to_parent(parent_pid: int) -> None:
    """Get SIGTERM when the parent dies (Linux); exit at once if it is already gone.

    :param parent_pid: the pid of the process that started this one
    """
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent_pid:  # the parent died before the prctl call
        sys.exit(f"sb3_drag.sweep.child: the process that started this run ({parent_pid}) is gone; not training")


def main(argv: list[str]) -> int:
    """Bind to the parent given first in ``argv``, then run train.py with the rest."""
    bind_to_parent(int(argv[0]))
    from sb3_drag.cli import main as train_main

    return train_main(argv[1:])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""``python tests/kill_at.py EVENT K TRAIN_ARGS...``: ``train.py`` that SIGKILLs itself at the K-th EVENT.

The crash tests choose their moments as events of the run (an env step, a VAE step of a phase,
a checkpoint write, ...), counted from the start of the process, not as times: the same moments
on a fast and on a slow machine. The events are the library's own functions, wrapped here, so
nothing of this is in the library.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from typing import Any

from stable_baselines3.common.vec_env import VecMonitor

from sb3_drag import CoverageEvalCallback, DRAGBuffer, Representation
from sb3_drag.zoo.cli import checkpoint, logs

main = importlib.import_module("sb3_drag.zoo.cli.main")  # the module (``sb3_drag.zoo.cli.main`` is also its function)

#: event -> (owner, function, kill before it runs (else after it returned))
EVENTS: dict[str, tuple[Any, str, bool]] = {
    "setup": (main, "build_callbacks", True),  # a resume's set-up, before anything is rewritten
    "reopen": (main, "attach_monitor_file", False),  # a resume has just rewritten the monitor
    "step": (VecMonitor, "step_wait", False),  # a training env step
    "row": (logs.ProgressCSVOutputFormat, "write", False),  # a row of progress.csv
    "episode": (logs.MonitorWriter, "write_row", False),  # a row of the monitor
    "phase": (Representation, "_vae_step", False),  # a VAE step of a representation phase
    "representation_save": (Representation, "save", True),  # representation.pt after a phase, or at the end
    "refresh": (DRAGBuffer, "refresh_latents", True),  # the buffer's latents after a phase
    "evaluation": (CoverageEvalCallback, "rollout_goals", True),  # the episodes of an evaluation
    "evaluation_save": (CoverageEvalCallback, "_save_evaluations", True),  # evaluations.npz
    "checkpoint": (checkpoint, "_write_files", False),  # a checkpoint's files, in its temporary folder
    "checkpoint_yaml": (checkpoint, "write_yaml", True),  # per checkpoint: meta.yml, manifest.yml, latest.yml
    "final": (main, "write_final_files", True),  # the end-of-training files
    "final_file": (checkpoint, "atomic_path", True),  # one of them: the model, then the replay buffer
}


def kill_at(event: str, k: int) -> None:
    """Wrap the function of ``event`` so that its ``k``-th call SIGKILLs this process."""
    owner, name, before = EVENTS[event]
    original = getattr(owner, name)
    calls = 0

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        nonlocal calls
        calls += 1
        if before and calls == k:
            os.kill(os.getpid(), signal.SIGKILL)
        result = original(*args, **kwargs)
        if calls == k:
            os.kill(os.getpid(), signal.SIGKILL)
        return result

    setattr(owner, name, wrapper)


if __name__ == "__main__":
    kill_at(sys.argv[1], int(sys.argv[2]))
    sys.exit(main.main(sys.argv[3:]))

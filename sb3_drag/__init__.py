"""sb3_drag: visual goal-conditioned RL for Stable-Baselines3 with RIG, Skew-Fit and DRAG.

Importing the package registers the Gymnasium ids ``sb3_drag/...``. The public classes
are imported lazily so that ``import sb3_drag`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

from sb3_drag.envs import register_envs

__version__ = "0.1.0"

_LAZY = {
    "Representation": "sb3_drag.representation",
    "RepresentationConfig": "sb3_drag.representation",
    "DRAGBuffer": "sb3_drag.buffer",
    "LatentGoalWrapper": "sb3_drag.wrappers",
    "RepresentationCallback": "sb3_drag.callbacks",
    "CoverageEvalCallback": "sb3_drag.callbacks",
    "RepresentationSchedule": "sb3_drag.schedule",
    "AgentDiagnosticsCallback": "sb3_drag.diagnostics",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sb3_drag' has no attribute {name!r}")


register_envs()

__all__ = [*_LAZY, "register_envs", "__version__"]

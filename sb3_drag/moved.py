"""The old homes of the harness's commands: ``python -m sb3_drag.plots``, ``sb3_drag.sweep`` and
``sb3_drag.check`` keep working after the harness moved to :mod:`sb3_drag.zoo`.

Each old module is a shim: run with ``-m`` it runs its new module as ``__main__``; imported, it
hands out the new module's names with a :class:`DeprecationWarning` naming the new import. It
imports nothing of the harness until one of its names is asked for, so the library stays apart.
"""

from __future__ import annotations

import importlib
import runpy
import warnings
from collections.abc import Callable
from typing import Any


def forward(old: str, new: str) -> Callable[[str], Any]:
    """A module ``__getattr__`` for the shim ``old``: its names from ``new``, with a warning.

    :param old: the shim's dotted name (``sb3_drag.plots``)
    :param new: the module it moved to (``sb3_drag.zoo.plots``)
    """

    def __getattr__(name: str) -> Any:
        target = importlib.import_module(new)
        if name.startswith("__") or not hasattr(target, name):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        warnings.warn(f"{old} moved to {new}: import {name} from {new}", DeprecationWarning, stacklevel=2)
        return getattr(target, name)

    return __getattr__


def run(new: str) -> None:
    """Run the module ``new`` as ``python -m`` would (its ``sys.argv`` and exit status)."""
    runpy.run_module(new, run_name="__main__", alter_sys=True)


__all__ = ["forward", "run"]

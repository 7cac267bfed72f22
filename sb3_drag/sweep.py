"""Moved to :mod:`sb3_drag.zoo.sweep` (the harness); ``python -m sb3_drag.sweep`` still runs it."""

from sb3_drag.moved import forward, run

__getattr__ = forward(__name__, "sb3_drag.zoo.sweep")

if __name__ == "__main__":
    run("sb3_drag.zoo.sweep")

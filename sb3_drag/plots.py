"""Moved to :mod:`sb3_drag.zoo.plots` (the harness); ``python -m sb3_drag.plots`` still runs it."""

from sb3_drag.moved import forward, run

__getattr__ = forward(__name__, "sb3_drag.zoo.plots")

if __name__ == "__main__":
    run("sb3_drag.zoo.plots")

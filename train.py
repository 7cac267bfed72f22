"""Train a visual goal-conditioned agent with rl-zoo style flags: ``python train.py --help``."""

import sys

from sb3_drag.cli import main

if __name__ == "__main__":
    sys.exit(main())

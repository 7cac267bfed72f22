"""Train a visual goal-conditioned agent with rl-zoo style flags: ``python train.py --help``."""

import sys

if __name__ == "__main__":
    try:  # torch, SB3 and Gymnasium take seconds to import: a Ctrl-C there is one line, not a traceback
        from sb3_drag.zoo.cli import main
    except KeyboardInterrupt:
        print("train.py: interrupted while loading its modules; nothing was written", file=sys.stderr)
        sys.exit(130)
    sys.exit(main())

"""``python -m sb3_drag.zoo.cli ...``: the same command line as ``python train.py ...``."""

import sys

from sb3_drag.zoo.cli import main

if __name__ == "__main__":
    sys.exit(main())

"""Watch a trained agent and the goals it imagines, with rl-zoo style flags: ``python enjoy.py --help``."""

import sys

from sb3_drag.zoo.cli.enjoy import main

if __name__ == "__main__":
    sys.exit(main())

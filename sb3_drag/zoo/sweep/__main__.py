"""``python -m sb3_drag.sweep``: see :mod:`sb3_drag.zoo.sweep.main`."""

import sys

from sb3_drag.zoo.sweep.main import main

sys.exit(main())

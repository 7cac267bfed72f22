"""``python -m sb3_drag.sweep``: see :mod:`sb3_drag.sweep.main`."""

import sys

from sb3_drag.sweep.main import main

sys.exit(main())

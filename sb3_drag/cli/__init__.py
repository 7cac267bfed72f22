"""The rl-zoo style command line of sb3_drag (``python train.py ...``).

- :mod:`~sb3_drag.cli.arguments`: flags, as dotted overrides of the yml (:mod:`sb3_drag.config`);
- :mod:`~sb3_drag.cli.assembly`: envs, representation, model and callbacks from the config;
- :mod:`~sb3_drag.cli.logs`: the SB3 logger and monitor file (run folders: :mod:`sb3_drag.results`);
- :mod:`~sb3_drag.cli.checkpoint`, :mod:`~sb3_drag.cli.signals`: crash-safe checkpoints and resume;
- :mod:`~sb3_drag.cli.main`: :func:`main`, what ``train.py`` calls.
"""

from sb3_drag.cli.main import main

__all__ = ["main"]

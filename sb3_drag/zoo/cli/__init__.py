"""The rl-zoo style command line of sb3_drag (``python train.py ...``).

- :mod:`~sb3_drag.zoo.cli.arguments`: flags, as dotted overrides of the yml (:mod:`sb3_drag.zoo.config`);
- :mod:`~sb3_drag.zoo.cli.assembly`: envs, representation, model and callbacks from the config;
- :mod:`~sb3_drag.zoo.cli.logs`: the SB3 logger and monitor file (run folders: :mod:`sb3_drag.zoo.results`);
- :mod:`~sb3_drag.zoo.cli.checkpoint`, :mod:`~sb3_drag.zoo.cli.signals`: crash-safe checkpoints and resume;
- :mod:`~sb3_drag.zoo.cli.main`: :func:`main`, what ``train.py`` calls.
"""

from sb3_drag.zoo.cli.main import main

__all__ = ["main"]

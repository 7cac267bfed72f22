"""The experiment harness: what rl-baselines3-zoo is to Stable-Baselines3, inside this repository.

The library (:mod:`sb3_drag`: the representation, the buffer, the wrapper, the callbacks, the envs,
the goals and the metrics) trains an agent from any SB3 script. The harness runs and reads
experiments on top of it: the command line (:mod:`~sb3_drag.zoo.cli`, behind ``train.py`` and
``enjoy.py``), the yml configs (:mod:`~sb3_drag.zoo.config`, :mod:`~sb3_drag.zoo.yml`), the run
folders (:mod:`~sb3_drag.zoo.results`), the sweeps (:mod:`~sb3_drag.zoo.sweep`), the plots, tables
and endpoints of the reports, the goal-frontier diagnostics and the representation check
(:mod:`~sb3_drag.zoo.check`). The harness imports the library; the library imports nothing of the
harness (``tests/test_imports.py``). Layers and rules: ``docs/architecture.md``.
"""

"""Sweeps of train.py runs (envs x methods/hyperparameters x algos x seeds) on Ray Tune.

``python -m sb3_drag.sweep SWEEP.yml`` runs a sweep on a local Ray instance, or on an existing
cluster with ``--address``; ``python -m sb3_drag.sweep report OUT`` writes its report and plots.
See ``docs/sweeps.md``.

- :mod:`~sb3_drag.zoo.sweep.spec`: the sweep file, expanded into :class:`Trial` s;
- :mod:`~sb3_drag.zoo.sweep.trial`: one trial on disk (run folder, resume, skip, one attempt);
- :mod:`~sb3_drag.zoo.sweep.ray_tune`: Ray Tune (the only module that imports ``ray``, when a sweep runs);
- :mod:`~sb3_drag.zoo.sweep.report`: ``report.md``, ``results.json`` and the figures;
- :mod:`~sb3_drag.zoo.sweep.main`: the command line.

Ray is an optional dependency: ``pip install "sb3_drag[sweep]"``.
"""

from sb3_drag.zoo.sweep.spec import SweepSpec, Trial, Variant, load_sweep, parse_sweep
from sb3_drag.zoo.sweep.trial import TrialError, TrialState, run_trial, trial_state

__all__ = [
    "SweepSpec",
    "Trial",
    "Variant",
    "load_sweep",
    "parse_sweep",
    "run_trial",
    "trial_state",
    "TrialError",
    "TrialState",
]

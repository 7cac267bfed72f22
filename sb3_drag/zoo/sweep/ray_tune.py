"""Run a sweep's trials on Ray Tune: a local instance sized to the machine, or an existing cluster.

Each trial is a function trainable that runs :func:`sb3_drag.zoo.sweep.trial.run_trial` (one
train.py process). Ray Tune schedules the trials on the resources each one asks for and
retries a failed one up to ``max_failures`` times (``FailureConfig``); a retry resumes the
run from its last train.py checkpoint. The run folder on the shared output folder *is* the
trial's checkpoint: no Tune checkpoint is reported, since a train.py checkpoint holds the
whole replay buffer and copying it into Tune's storage would double the disk use.

Ray is imported only here, when a sweep starts: ``import sb3_drag`` does not need it.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from sb3_drag.zoo.sweep.spec import SweepSpec, Trial
from sb3_drag.zoo.sweep.trial import run_trial

INSTALL_HINT = 'pip install "sb3_drag[sweep]"'


def require_ray() -> ModuleType:
    """The ``ray`` module with ``ray.tune`` loaded, or an ``ImportError`` that says how to install it."""
    try:
        import ray
        import ray.tune
    except ImportError as e:
        raise ImportError(
            f'sweeps run on Ray Tune, which is not installed: {INSTALL_HINT} (or pip install "ray[tune]")'
        ) from e
    return ray


def _trainable(config: dict[str, Any], trials: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Ray Tune function trainable: one trial (config ``trial`` = its name, ``num_threads``, ``device``).

    :param config: the trial's point of the Tune grid
    :param trials: every trial by name (passed once through the object store: ``tune.with_parameters``)
    """
    from ray import tune

    trial = Trial.from_dict(trials[config["trial"]])
    return run_trial(trial, config["num_threads"], config["device"], report=tune.report)


def init_ray(address: str | None, num_cpus: int | None = None, temp_dir: str | None = None) -> None:
    """Connect to ``address`` (``auto``, ``ray://host:10001``), or start a local instance.

    :param address: an existing cluster, ``None`` for a local instance
    :param num_cpus: CPUs of the local instance (default: all the machine's)
    :param temp_dir: root of the local instance's temporary files (default: Ray's)
    """
    ray = require_ray()
    quiet = {"logging_level": logging.WARNING, "log_to_driver": True}
    if address is not None:
        assert num_cpus is None and temp_dir is None, "num_cpus and temp_dir size a local instance"
        ray.init(address=address, **quiet)
        return
    ray.init(num_cpus=num_cpus or os.cpu_count(), include_dashboard=False, _temp_dir=temp_dir, **quiet)


def check_feasible(resources: dict[str, float]) -> None:
    """Raise ``ValueError`` when one trial asks for more than the whole Ray cluster has.

    :param resources: one trial's resources (``cpu``, ``gpu``, custom)
    """
    total = require_ray().cluster_resources()
    names = {"cpu": "CPU", "gpu": "GPU"}
    for name, amount in resources.items():
        have = total.get(names.get(name, name), 0.0)
        if amount > have:
            raise ValueError(
                f"--resources-per-trial: a trial asks for {name}={amount:g} but the Ray cluster has {have:g}; "
                f"lower it (e.g. --resources-per-trial cpu=1,gpu=0) or connect to a bigger cluster with --address"
            )


def run_trials(spec: SweepSpec, trials: Sequence[Trial], resources: dict[str, float]) -> None:
    """Run ``trials`` on the connected Ray instance with Ray Tune, until each finished or failed ``max_failures + 1`` times.

    Ray ends a trial's train.py process together with its worker (Ray cleans up a worker's child
    processes and process group when it exits), so an interrupted sweep leaves nothing running;
    re-running it resumes the trials from their last checkpoint.

    :param spec: the sweep (name, output folder, ``max_failures``)
    :param trials: the trials to run (finished ones are skipped by the trainable too)
    :param resources: Ray resources of one trial
    """
    tune = require_ray().tune
    check_feasible(resources)
    device = "cuda" if resources.get("gpu", 0.0) > 0 else "cpu"
    tuner = tune.Tuner(
        tune.with_resources(tune.with_parameters(_trainable, trials={t.name: t.to_dict() for t in trials}), resources),
        param_space={
            "trial": tune.grid_search([t.name for t in trials]),
            "num_threads": max(1, int(resources["cpu"])),
            "device": device,
        },
        tune_config=tune.TuneConfig(
            trial_name_creator=lambda t: t.config["trial"],
            trial_dirname_creator=lambda t: t.config["trial"],
        ),
        run_config=tune.RunConfig(
            name=f"{spec.name}_{time.strftime('%Y%m%d-%H%M%S')}",
            storage_path=str((Path(spec.out) / "ray_results").absolute()),
            failure_config=tune.FailureConfig(max_failures=spec.max_failures),
            verbose=1,
        ),
    )
    tuner.fit()

"""The numbers a run's coverage curve is summarised by, for comparisons and their reports.

A single evaluation of 1000 goals moves by up to ~10 points within 10k steps
(``benchmarks/results/cpu-200k``), so a comparison names its endpoint before the runs
(``benchmarks/results/<folder>/PLAN.md``) and the report leads with it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sb3_drag.zoo.results import Run


def last_mean(run: Run, k: int = 5) -> float:
    """Mean success coverage of the run's last ``k`` evaluations (nan without one).

    :param run: a run folder
    :param k: evaluations averaged; fewer when the run has fewer
    """
    coverage = run.coverage
    return float(coverage[-k:].mean()) if len(coverage) else float("nan")


def curve_mean(run: Run) -> float:
    """Normalised area under the coverage curve: ∫ c(t) dt / (t_last − t_first), trapezoids over the evaluations.

    It weighs early and late learning alike, the time-averaged coverage from the first to the last
    evaluation; one evaluation gives its own coverage, none gives nan.
    """
    coverage, steps = run.coverage, np.asarray(run.timesteps, dtype=np.float64)
    if len(coverage) < 2:
        return float(coverage[0]) if len(coverage) else float("nan")
    return float(np.trapezoid(coverage, steps) / (steps[-1] - steps[0]))


def final(run: Run) -> float:
    """Success coverage at the last evaluation."""
    return run.final_coverage


def coverage_slope(run: Run, from_step: int) -> float:
    """Least-squares slope of the run's coverage over env steps, on its evaluations at ``from_step`` and later.

    The slope is linear in the coverage, so the mean of the runs' slopes is the slope of their mean
    curve (on a common evaluation grid), and a gap's slope is the gap of the slopes. nan with fewer
    than two such evaluations.

    :param run: a run folder
    :param from_step: the first env step counted
    """
    steps = np.asarray(run.timesteps, dtype=np.float64)
    kept = steps >= from_step
    if kept.sum() < 2:
        return float("nan")
    return float(np.polyfit(steps[kept], run.coverage[kept], 1)[0])


#: name -> (function of a run, the label reports give it)
ENDPOINTS: dict[str, tuple[Callable[[Run], float], str]] = {
    "last5": (last_mean, "mean of the last 5 evaluations"),
    "auc": (curve_mean, "area under the coverage curve (time-averaged coverage)"),
    "final": (final, "final evaluation"),
}


def endpoint(name: str) -> Callable[[Run], float]:
    """The function of a run that :data:`ENDPOINTS` names ``name``; a ValueError names the choices."""
    if name not in ENDPOINTS:
        raise ValueError(f"unknown endpoint {name!r}; choose one of {sorted(ENDPOINTS)}")
    return ENDPOINTS[name][0]

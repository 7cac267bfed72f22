"""Markdown tables of the rliable statistics of final success coverage, shared by the reports.

``benchmarks/compare.py`` and ``python -m sb3_drag.sweep report`` print the same two tables:
the aggregates (IQM, mean, optimality gap) and the probability of improvement of one method
over the others, both with 95 % stratified-bootstrap CIs (Agarwal et al. 2021).
"""

from __future__ import annotations

from collections.abc import Sequence

from sb3_drag import metrics, plots
from sb3_drag.results import Run


def percent(interval: metrics.Interval) -> str:
    """``point [low, high]`` of a coverage interval, in %."""
    return f"{100 * interval.point:.1f} [{100 * interval.low:.1f}, {100 * interval.high:.1f}]"


def aggregate_lines(runs: Sequence[Run], column: str = "method") -> list[str]:
    """The rliable aggregates of each method's final coverage, tasks = the envs all methods ran on.

    :param runs: the runs (``run.method`` names the row)
    :param column: the header of the row names (a sweep's rows are its variants)
    """
    try:
        estimates = metrics.aggregate_scores(plots.final_scores(runs))
    except (ValueError, ImportError) as e:  # no env common to all methods; rliable (the plots extra) missing
        return [f"rliable aggregates skipped: {e}"]
    lines = [
        "## rliable aggregates of final success coverage (%, 95% stratified-bootstrap CI, tasks = envs)",
        "",
        f"| {column} | " + " | ".join(plots.AGGREGATE_LABELS[a] for a in metrics.AGGREGATES) + " |",
        "|---|" + "---|" * len(metrics.AGGREGATES),
    ]
    for method, by_name in estimates.items():
        lines.append(f"| {plots.method_label(method)} | " + " | ".join(percent(i) for i in by_name.values()) + " |")
    return lines


def improvement_lines(runs: Sequence[Run], reference: str) -> list[str]:
    """P(reference > other) on final coverage for each other method, over all envs and per env.

    :param runs: the runs (``run.method`` names the methods)
    :param reference: the method compared with each other one (``drag`` in the paper's comparison)
    :return: the table, or ``[]`` when ``reference`` or a second method is missing
    """
    try:
        scores = plots.final_scores(runs)
    except ValueError:
        return []
    others = [m for m in scores if m != reference]
    if reference not in scores or not others:
        return []
    envs = [env for env, by_method in plots.group_runs(runs).items() if all(m in by_method for m in scores)]
    name = plots.method_label(reference)
    lines = [
        f"## Probability of improvement of {name} (95% stratified-bootstrap CI)",
        "",
        "P(X > Y): the chance that a run of X ends with more coverage than a run of Y on the same env, averaged "
        "over the envs (Agarwal et al. 2021). A CI above 0.5 means X improves on Y.",
        "",
        "| X > Y | all envs | " + " | ".join(env.split("/")[-1] for env in envs) + " |",
        "|---|---|" + "---|" * len(envs),
    ]
    x = scores[reference]
    for other in others:
        y = scores[other]
        try:
            cells = [metrics.probability_of_improvement(x, y), *(metrics.probability_of_improvement(x[:, [j]], y[:, [j]]) for j in range(len(envs)))]
        except ImportError as e:  # rliable (the plots extra) missing
            return [f"probability of improvement skipped: {e}"]
        row = " | ".join(f"{i.point:.2f} [{i.low:.2f}, {i.high:.2f}]" for i in cells)
        lines.append(f"| {name} > {plots.method_label(other)} | {row} |")
    return lines

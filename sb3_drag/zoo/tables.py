"""Markdown tables of the rliable statistics of success coverage, shared by the reports.

``benchmarks/compare.py`` and ``python -m sb3_drag.sweep report`` print the same two tables:
the aggregates (median, IQM, mean, optimality gap; their heading says which runs a full runs × envs
matrix keeps) and the probability of improvement of one method over the others on every run, both
with 95 % stratified-bootstrap CIs (Agarwal et al. 2021). ``compare.py`` leads with
:func:`endpoint_lines` of its pre-registered endpoint (:mod:`sb3_drag.zoo.endpoints`): every run of
every env, with permutation tests, and what the runs rule out (:func:`rules_out_lines`), and gives
the mechanism inside RL with :func:`frontier_lines`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from sb3_drag import metrics
from sb3_drag.zoo import endpoints, plots
from sb3_drag.zoo.frontier import RARE_SHARE
from sb3_drag.zoo.results import Run


def percent(interval: metrics.Interval) -> str:
    """``point [low, high]`` of a coverage interval, in %."""
    return f"{100 * interval.point:.1f} [{100 * interval.low:.1f}, {100 * interval.high:.1f}]"


def aggregate_lines(runs: Sequence[Run], column: str = "method") -> list[str]:
    """The rliable aggregates of each method's final coverage, tasks = the envs all methods ran.

    rliable's aggregates need a full runs × envs matrix (:func:`sb3_drag.zoo.plots.full_matrices`): where
    the envs hold different numbers of runs the heading says which runs the table keeps.

    :param runs: the runs (``run.method`` names the row)
    :param column: the header of the row names (a sweep's rows are its variants)
    """
    try:
        full = plots.full_matrices(plots.final_scores(runs))
        estimates = metrics.aggregate_scores(full.scores)
    except (ValueError, ImportError) as e:  # no env common to all methods; rliable (the plots extra) missing
        return [f"rliable aggregates skipped: {e}"]
    lines = [
        f"## rliable aggregates of final success coverage on {full.heading} (%, 95% stratified-bootstrap CI, tasks = envs)",
        "",
        f"| {column} | " + " | ".join(plots.AGGREGATE_LABELS[a] for a in metrics.AGGREGATES) + " |",
        "|---|" + "---|" * len(metrics.AGGREGATES),
    ]
    for method, by_name in estimates.items():
        lines.append(f"| {plots.method_label(method)} | " + " | ".join(percent(i) for i in by_name.values()) + " |")
    return lines


def improvement_lines(runs: Sequence[Run], reference: str) -> list[str]:
    """P(reference > other) on final coverage for each other method, over all envs and per env, every run counted.

    :param runs: the runs (``run.method`` names the methods)
    :param reference: the method compared with each other one (``drag`` in the paper's comparison)
    :return: the table, or ``[]`` when ``reference`` or a second method is missing
    """
    try:
        scores = plots.final_scores(runs)
    except ValueError:
        return []
    envs = list(scores)
    methods = list(scores[envs[0]])
    others = [m for m in methods if m != reference]
    if reference not in methods or not others:
        return []
    name = plots.method_label(reference)
    n_runs = sum(len(values) for by_method in scores.values() for values in by_method.values())
    lines = [
        f"## Probability of improvement of {name} on the final evaluation, all {n_runs} runs (95% stratified-bootstrap CI)",
        "",
        "P(X > Y): the chance that a run of X ends with more coverage than a run of Y on the same env, averaged "
        "over the envs (Agarwal et al. 2021). A CI above 0.5 means X improves on Y.",
        "",
        "| X > Y | all envs | " + " | ".join(env.split("/")[-1] for env in envs) + " |",
        "|---|---|" + "---|" * len(envs),
    ]
    for other in others:
        tasks_x, tasks_y = [scores[e][reference] for e in envs], [scores[e][other] for e in envs]
        try:
            cells = [_poi(tasks_x, tasks_y), *(_poi([a], [b]) for a, b in zip(tasks_x, tasks_y))]
        except ImportError as e:  # rliable (the plots extra) missing
            return [f"probability of improvement skipped: {e}"]
        lines.append(f"| {name} > {plots.method_label(other)} | " + " | ".join(cells) + " |")
    return lines


#: the comparisons of the paper's claim, (X, Y) for P(X > Y): DRAG over each baseline, then Skew-Fit over RIG
PAPER_PAIRS: tuple[tuple[str, str], ...] = (("drag", "rig"), ("drag", "skewfit"), ("skewfit", "rig"))


def endpoint_lines(runs: Sequence[Run], name: str, heading: str, pairs: Sequence[tuple[str, str]] = PAPER_PAIRS) -> list[str]:
    """One endpoint's tables: per env and method the mean [95 % bootstrap CI]; then for each pair
    P(X > Y) with its stratified-bootstrap CI and the one-sided stratified permutation p-value,
    over the envs both ran and per env.

    :param runs: the runs
    :param name: a key of :data:`sb3_drag.zoo.endpoints.ENDPOINTS`
    :param heading: the section's heading (e.g. "Primary endpoint (pre-registered)")
    :param pairs: the (X, Y) pairs; those with a method missing are left out
    """
    scores = plots.scores_by_env(runs, endpoints.endpoint(name))
    methods = plots.ordered_methods(m for by_method in scores.values() for m in by_method)
    label = endpoints.ENDPOINTS[name][1]
    lines = [
        f"## {heading}: {label} (`{name}`)",
        "",
        "Success coverage (%), mean [95 % bootstrap CI] (n runs):",
        "",
        "| env | " + " | ".join(plots.method_label(m) for m in methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    for env, by_method in scores.items():
        cells = [_mean_interval(by_method[m]) if m in by_method else "-" for m in methods]
        lines.append(f"| {env.split('/')[-1]} | " + " | ".join(cells) + " |")
    rows = []
    for x, y in pairs:
        envs = [env for env, by_method in scores.items() if x in by_method and y in by_method]
        if not envs:
            continue
        tasks_x, tasks_y = [scores[e][x] for e in envs], [scores[e][y] for e in envs]
        try:
            cells = [_poi(tasks_x, tasks_y), *(_poi([a], [b]) for a, b in zip(tasks_x, tasks_y))]
        except ImportError as e:  # rliable (the plots extra) missing
            return [*lines, "", f"probability of improvement skipped: {e}"]
        tests = [
            metrics.permutation_test(tasks_x, tasks_y),
            *(metrics.permutation_test([a], [b]) for a, b in zip(tasks_x, tasks_y)),
        ]
        rows.append((f"{plots.method_label(x)} > {plots.method_label(y)}", envs, cells, tests))
    if rows:
        lines += [
            "",
            "P(X > Y) [95 % stratified-bootstrap CI] / p of the one-sided stratified permutation test of X > Y "
            "on the mean difference (statistic: Σ over envs of mean X − mean Y; runs relabelled within each env; "
            "exact unless marked sampled); 'all' = the envs both methods ran, each env weighted alike:",
            "",
        ]
        envs = rows[0][1]
        lines += ["| X > Y | all | " + " | ".join(e.split("/")[-1] for e in envs) + " |", "|---|---|" + "---|" * len(envs)]
        for pair, pair_envs, cells, tests in rows:
            shown = [f"{c} / p = {_p(t)}" for c, t in zip(cells, tests)]
            lines.append(f"| {pair} | " + " | ".join(shown if pair_envs == envs else shown[:1] + ["-"] * len(envs)) + " |")
    return lines


#: the first env step of a gap's trend over training (:func:`rules_out_lines`): the last three quarters of a 200k-step run
TREND_FROM_STEP = 50_000


def rules_out_lines(runs: Sequence[Run], name: str, x: str, y: str, from_step: int = TREND_FROM_STEP) -> list[str]:
    """What the runs rule out, as one bullet: the 95 % CIs of the mean gap X − Y of endpoint ``name`` in points,
    over the envs both ran (each weighted alike) and per env, and of the gap's slope over training.

    The slope is that of each run's coverage from ``from_step`` on (:func:`sb3_drag.zoo.endpoints.coverage_slope`),
    whose mean gap is the slope of the gap of the mean curves; its CI resamples whole runs.

    :param runs: the runs
    :param name: a key of :data:`sb3_drag.zoo.endpoints.ENDPOINTS`
    :param x: the method ahead when the gap is positive
    :param y: the method it is compared with
    :return: the bullet, or ``[]`` when no env has runs of both
    """

    def gaps(measure: Callable[[Run], float], scale: float) -> list[tuple[str, metrics.Interval]]:
        scores = {e: s for e, s in plots.scores_by_env(runs, measure).items() if x in s and y in s}
        if not scores:
            return []
        tasks_x, tasks_y = [s[x] * scale for s in scores.values()], [s[y] * scale for s in scores.values()]
        cells = [(f"all {len(scores)} envs", metrics.task_mean_difference(tasks_x, tasks_y))]
        return cells + [
            (e.split("/")[-1], metrics.task_mean_difference([a], [b])) for e, a, b in zip(scores, tasks_x, tasks_y)
        ]

    level = gaps(endpoints.endpoint(name), 100.0)
    if not level:
        return []
    slope = gaps(lambda run: endpoints.coverage_slope(run, from_step), 100.0 * 100_000)[0][1]
    shown = "; ".join(f"{where} {_signed(i)}" for where, i in level)
    return [
        f"- what this rules out: the mean gap {plots.method_label(x)} − {plots.method_label(y)} of `{name}` "
        f"in points [95 % stratified-bootstrap CI]: {shown}; its slope over training from {from_step:,} steps "
        f"(all envs, runs resampled whole): {_signed(slope)} points per 100k steps"
    ]


def _signed(interval: metrics.Interval) -> str:
    return f"{interval.point:+.2f} [{interval.low:+.2f}, {interval.high:+.2f}]"


def _mean_interval(values: np.ndarray) -> str:
    return f"{percent(metrics.aggregate_scores({'x': values[:, None]})['x']['mean'])} ({len(values)})"


def _poi(tasks_x: Sequence[np.ndarray], tasks_y: Sequence[np.ndarray]) -> str:
    i = metrics.task_probability_of_improvement(tasks_x, tasks_y)
    return f"{i.point:.2f} [{i.low:.2f}, {i.high:.2f}]"


def _p(test: metrics.PermutationTest) -> str:
    return f"{test.p_value:.3f}" + ("" if test.exact else " (sampled)")


#: the first env step whose ``goals/*`` rows :func:`frontier_lines` averages: the phases before it
#: read an encoder trained on the warm-up's random-action frames only
FRONTIER_FROM_STEP = 10_000


def frontier_means(run: Run, key: str, from_step: int = FRONTIER_FROM_STEP) -> float:
    """The mean of one run's ``goals/*`` key (:class:`sb3_drag.zoo.frontier.GoalFrontierCallback`) over its
    phases at ``from_step`` and later; nan when it logged none there."""
    steps, values = run.logged(key)
    kept = values[(steps >= from_step) & np.isfinite(values)]
    return float(kept.mean()) if len(kept) else float("nan")


def frontier_lines(runs: Sequence[Run], from_step: int = FRONTIER_FROM_STEP) -> list[str]:
    """The mechanism inside RL per env and method: where the training goals given to the agent lay.

    Each run's ``goals/*`` values are averaged over its phases from ``from_step`` on; the table gives
    the mean ± std of those run means over the runs that logged them (older runs did not), then a
    blank line. ``[]`` when no run logged ``goals/*``.
    """
    keys = [key for key in plots.GOAL_CURVES if any(np.isfinite(frontier_means(run, key, from_step)) for run in runs)]
    if not keys:
        return []
    lines = [
        f"## The mechanism inside RL: the training goals' cells, mean over phases from {from_step:,} steps (mean ± std over runs)",
        "",
        "Each training goal is read as its nearest encoded valid state; a cell is rare when it holds less than "
        f"{100 * RARE_SHARE:.0f} % of the buffer's states (`goals/*` in `progress.csv`, figure `goal_frontier`).",
        "",
        "| env | method | runs | " + " | ".join(plots.GOAL_CURVES[k] for k in keys) + " |",
        "|---|---|---|" + "---|" * len(keys),
    ]
    for env, by_method in plots.group_runs(runs).items():
        for method in plots.ordered_methods(by_method):
            means = {k: np.array([frontier_means(run, k, from_step) for run in by_method[method]]) for k in keys}
            cells = [f"{np.nanmean(v):.3f} ± {np.nanstd(v):.3f}" if np.isfinite(v).any() else "-" for v in means.values()]
            logged = int(np.isfinite(np.stack(list(means.values()))).any(axis=0).sum())
            if not logged:
                continue
            lines.append(f"| {env.split('/')[-1]} | {plots.method_label(method)} | {logged} | " + " | ".join(cells) + " |")
    return [*lines, ""]

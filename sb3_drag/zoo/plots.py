"""Paper figures from rl-zoo style run folders: coverage curves, rliable aggregates, latent, weight and prior maps.

The runs are read by :mod:`sb3_drag.zoo.results` (:class:`~sb3_drag.zoo.results.Run`); this module only
draws. Every ``plot_*`` function returns a matplotlib
:class:`~matplotlib.figure.Figure` built without pyplot, so importing this module changes no
global backend; :func:`save_figure` writes it as PNG and PDF.

Command line::

    python -m sb3_drag.plots logs/ [more_logs/ ...] -o figures/
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from matplotlib import colormaps, colors
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import EngFormatter

from sb3_drag import metrics
from sb3_drag.zoo import endpoints
from sb3_drag.envs import PixelEnv
from sb3_drag.imagined_goals import load_imagined_goals
from sb3_drag.representation.methods import methods, weighting_class
from sb3_drag.representation.weighting import effective_sample_size
from sb3_drag.zoo.results import EVALUATIONS_FILE, REPRESENTATION_FILE, Run, find_runs, latest_checkpoint_step, read_yaml

AGGREGATE_LABELS: dict[str, str] = {"median": "Median", "iqm": "IQM", "mean": "Mean", "optimality_gap": "Optimality Gap"}


def ordered_methods(names: Iterable[str]) -> list[str]:
    """Methods in the registry's order (RIG, Skew-Fit, DRAG, then registered ones), others after them alphabetically."""
    unique, registered = set(names), methods()
    return [m for m in registered if m in unique] + sorted(unique - set(registered))


def method_label(method: str) -> str:
    """The display name of a registered method (``drag`` -> ``DRAG``, :attr:`Weighting.label`); others as they are."""
    return (weighting_class(method).label or method) if method in methods() else method


def _colour(method: str, index: int) -> str:
    """Matplotlib's default colour ``C<k>`` of the method's place k in the registry (RIG tab:blue,
    Skew-Fit tab:orange, DRAG tab:green); an unregistered name the ``index``-th after them."""
    registered = methods()
    return f"C{registered.index(method) if method in registered else len(registered) + index}"


def _short_env(env_id: str) -> str:
    return env_id.split("/")[-1]


def group_runs(runs: Sequence[Run]) -> dict[str, dict[str, list[Run]]]:
    """Runs grouped as ``env_id -> method -> runs`` (sorted by seed)."""
    groups: dict[str, dict[str, list[Run]]] = defaultdict(lambda: defaultdict(list))
    for run in runs:
        groups[run.env_id][run.method].append(run)
    return {
        env: {m: sorted(by_method[m], key=lambda r: r.seed) for m in ordered_methods(by_method)}
        for env, by_method in sorted(groups.items())
    }


def scores_by_env(runs: Sequence[Run], measure: Callable[[Run], float] = endpoints.final) -> dict[str, dict[str, np.ndarray]]:
    """``env -> method -> measure of each run (by seed)``, every run kept (envs and methods may differ in seeds).

    :param runs: the runs
    :param measure: a number per run (an endpoint of :mod:`sb3_drag.zoo.endpoints`; the final coverage by default)
    """
    return {
        env: {m: np.array([measure(r) for r in rs]) for m, rs in by_method.items()}
        for env, by_method in group_runs(runs).items()
    }


def final_scores(runs: Sequence[Run]) -> dict[str, dict[str, np.ndarray]]:
    """Final success coverage of every run on the envs every method ran: ``env -> method -> (n_runs,)`` by seed.

    :param runs: the runs
    """
    methods = ordered_methods(run.method for run in runs)
    scores = {env: by_method for env, by_method in scores_by_env(runs).items() if all(m in by_method for m in methods)}
    if not scores:
        raise ValueError(f"no env was run by all methods {methods}; aggregates need common tasks")
    return scores


class FullMatrices(NamedTuple):
    """rliable score matrices cut to a common number of runs, and how many runs that kept."""

    #: method -> (n_runs, n_envs): the first ``n_runs`` runs by seed of every env
    scores: dict[str, np.ndarray]
    #: runs per env and method kept
    n_runs: int
    #: runs kept, of ``total``
    kept: int
    #: runs in the scores before the cut
    total: int

    @property
    def heading(self) -> str:
        """What the matrices hold, for a heading: all runs, or the cut with its count."""
        if self.kept == self.total:
            return f"all {self.total} runs, {self.n_runs} per env and method"
        return (
            f"the first {self.n_runs} seeds of every env and method only, {self.kept} of the {self.total} runs: "
            "rliable's aggregates need the same number of runs on every env"
        )


def full_matrices(scores: dict[str, dict[str, np.ndarray]]) -> FullMatrices:
    """rliable matrices (n_runs, n_envs) of :func:`final_scores`: every method's first ``n_runs`` runs by seed
    of every env, ``n_runs`` the smallest count of an env and method (rliable's median pairs a run's envs).

    :param scores: ``env -> method -> (n_runs,)``, the same methods on every env
    """
    methods = list(next(iter(scores.values())))
    n_runs = min(len(values) for by_method in scores.values() for values in by_method.values())
    total = sum(len(values) for by_method in scores.values() for values in by_method.values())
    matrices = {m: np.stack([by_method[m][:n_runs] for by_method in scores.values()], axis=1) for m in methods}
    return FullMatrices(matrices, n_runs, n_runs * len(scores) * len(methods), total)


# ------------------------------------------------------------------------------------- figures
def save_figure(fig: Figure, out_dir: str | os.PathLike[str], name: str) -> list[Path]:
    """Write ``fig`` as ``out_dir/name.png`` (150 dpi) and ``out_dir/name.pdf``.

    :param fig: the figure
    :param out_dir: destination folder (created)
    :param name: file stem
    :return: the two paths
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.pdf"]
    for path in paths:
        fig.savefig(path, dpi=150)
    return paths


def _new_figure(n_panels: int, panel_size: tuple[float, float] = (4.0, 3.2)) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(panel_size[0] * n_panels, panel_size[1]), layout="constrained")
    axes = fig.subplots(1, n_panels, squeeze=False)[0]
    return fig, list(axes)


def _draw_mean_band(ax: Axes, x: np.ndarray, curves: np.ndarray, colour: str, label: str) -> None:
    """The mean of ``curves`` (n_runs, len(x)) as a line, mean ± std (population, over runs) as a band;
    a one-point series as a marker (a line through one point draws nothing)."""
    mean, std = curves.mean(axis=0), curves.std(axis=0)
    ax.plot(x, mean, color=colour, label=seeds_label(label, len(curves)), marker="o" if len(x) == 1 else None)
    if len(curves) > 1:
        ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.25, linewidth=0)


def seeds_label(label: str, n_seeds: int) -> str:
    """``"DRAG (3 seeds)"``; ``"DRAG (1 seed, no CI)"``: one seed has no spread to draw."""
    return f"{label} ({n_seeds} seeds)" if n_seeds > 1 else f"{label} (1 seed, no CI)"


def _plot_coverage(
    runs: Sequence[Run], curves_of: Callable[[list[Run]], tuple[np.ndarray, np.ndarray] | None], x_label: str
) -> Figure:
    """One panel per env, one mean ± std band per method of ``curves_of(method_runs) -> (x, curves)`` (None: skip)."""
    groups = group_runs(runs)
    fig, axes = _new_figure(len(groups))
    for ax, (env, by_method) in zip(axes, groups.items()):
        for i, (method, method_runs) in enumerate(by_method.items()):
            drawn = curves_of(method_runs)
            if drawn is not None:
                _draw_mean_band(ax, *drawn, _colour(method, i), method_label(method))
        ax.set_title(_short_env(env))
        ax.set_xlabel(x_label)
        ax.set_ylabel("success coverage")
        ax.set_ylim(0.0, 1.0)
        ax.grid(alpha=0.3)
        if ax.lines:  # (a run without progress.csv has no wall times)
            ax.legend(loc="upper left", fontsize="small")
    return fig


def plot_coverage_curves(runs: Sequence[Run]) -> Figure:
    """Success coverage vs environment steps, mean ± std across seeds per method, one panel per env.

    Paper: Fig. 3 (top). Seeds are averaged over the evaluations they all reached.

    :param runs: the runs
    """

    def curves_of(method_runs: list[Run]) -> tuple[np.ndarray, np.ndarray] | None:
        n_evals = min(len(run.timesteps) for run in method_runs)
        if n_evals == 0:
            return None
        return method_runs[0].timesteps[:n_evals], np.stack([run.coverage[:n_evals] for run in method_runs])

    return _plot_coverage(runs, curves_of, "environment steps")


def plot_coverage_vs_time(runs: Sequence[Run], n_points: int = 200) -> Figure:
    """Success coverage vs training wall time (minutes), mean ± std across seeds, one panel per env.

    Paper: Table 7 (coverage after 1 and 3 V100-hours). A run's coverage at time t is its last
    evaluation done by t (:meth:`~sb3_drag.zoo.results.Run.coverage_at_time`); seeds are averaged
    from the time all have a first evaluation to the time the first of them ended.

    :param runs: the runs
    :param n_points: points of the time grid
    """

    def curves_of(method_runs: list[Run]) -> tuple[np.ndarray, np.ndarray] | None:
        times = [run.eval_wall_times for run in method_runs]
        if any(len(t) == 0 or np.isnan(t).any() for t in times):
            return None
        grid = np.linspace(max(t[0] for t in times), min(t[-1] for t in times), n_points)
        return grid / 60, np.array([[run.coverage_at_time(t) for t in grid] for run in method_runs])

    return _plot_coverage(runs, curves_of, "training wall time (min)")


#: progress.csv keys of :func:`plot_representation_curves`, with their axis labels
REPRESENTATION_CURVES: dict[str, str] = {
    "eval/trustworthiness_states": "trustworthiness (k = 5, true states)",
    "representation/embedding_shift": "embedding shift (latent units)",
}


def plot_representation_curves(runs: Sequence[Run]) -> Figure:
    """Trustworthiness of the encoder and embedding shift between phases vs env steps, mean ± std across seeds.

    Paper: D.1 (Fig. 11, embedding shift), D.2 (Table 4, trustworthiness). One column per env,
    one row per :data:`REPRESENTATION_CURVES` key, read from ``progress.csv``.

    :param runs: the runs
    """
    return _plot_logged(runs, REPRESENTATION_CURVES, log_scale=("representation/embedding_shift",))


#: progress.csv keys of :func:`plot_goal_frontier` (:class:`sb3_drag.zoo.frontier.GoalFrontierCallback`), with their axis labels
GOAL_CURVES: dict[str, str] = {
    "goals/rare_share": "training goals in rare cells",
    "goals/rare_success": "latent success on them",
    "goals/unvisited_share": "training goals in unvisited cells",
}


def plot_goal_frontier(runs: Sequence[Run]) -> Figure:
    """Where each method's training goals lay, per phase: the paper's mechanism inside RL.

    Paper: §3 and Fig. 1 (DRAG's prior keeps goals on the frontier, RIG's collapse onto visited
    states). One column per env, one row per :data:`GOAL_CURVES` key; the dashed line in the
    first row is the share of rare cells, what goals spread evenly over the cells would give.

    :param runs: the runs; those that did not log ``goals/*`` (older runs) are left out
    """
    runs = [run for run in runs if len(run.logged("goals/rare_share")[0])]
    fig = _plot_logged(runs, GOAL_CURVES)
    for ax, (env, by_method) in zip(fig.axes, group_runs(runs).items()):
        logged = [run.logged("goals/rare_cells") for method_runs in by_method.values() for run in method_runs]
        if any(len(steps) for steps, _ in logged):
            steps, values = max(logged, key=lambda sv: len(sv[0]))
            ax.plot(steps, values, color="grey", linestyle="--", label="share of rare cells")
            ax.legend(fontsize="small")
    return fig


def _plot_logged(runs: Sequence[Run], curves: dict[str, str], log_scale: Sequence[str] = ()) -> Figure:
    """One column per env, one row per ``progress.csv`` key of ``curves`` (key -> axis label): per
    method the mean ± std across the seeds that logged the key, at the steps where all of them did."""
    groups = group_runs(runs)
    fig = Figure(figsize=(4.0 * len(groups), 3.0 * len(curves)), layout="constrained")
    grid = fig.subplots(len(curves), len(groups), squeeze=False)
    for col, (env, by_method) in enumerate(groups.items()):
        for row, (key, label) in enumerate(curves.items()):
            ax = grid[row, col]
            for i, (method, method_runs) in enumerate(by_method.items()):
                logged = [steps_values for steps_values in (run.logged(key) for run in method_runs) if len(steps_values[0])]
                if not logged:
                    continue
                common = np.array(sorted(set.intersection(*(set(steps.tolist()) for steps, _ in logged))), dtype=np.int64)
                if len(common) == 0:
                    continue
                values = np.stack([v[np.searchsorted(steps, common)] for steps, v in logged])
                _draw_mean_band(ax, common, values, _colour(method, i), method_label(method))
            if key in log_scale:
                ax.set_yscale("log")
            ax.set_title(_short_env(env))
            ax.set_xlabel("environment steps")
            ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 10k, 20k: a narrow panel's ticks stay apart
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if ax.lines:  # (a run without progress.csv logged nothing)
                ax.legend(fontsize="small")
    return fig


def plot_aggregates(runs: Sequence[Run], reps: int = 2000, seed: int = 0) -> Figure:
    """rliable aggregates of final success coverage with 95% stratified-bootstrap intervals.

    Paper: Fig. 3 (bottom): median, IQM, mean, optimality gap across runs and envs. The title says
    which runs the full matrices hold (:func:`full_matrices`).

    :param runs: the runs
    :param reps: bootstrap replications
    :param seed: bootstrap seed
    """
    full = full_matrices(final_scores(runs))
    estimates = metrics.aggregate_scores(full.scores, reps=reps, seed=seed)
    methods = list(full.scores)
    fig, axes = _new_figure(len(metrics.AGGREGATES), panel_size=(2.8, 0.5 + 0.45 * len(methods)))
    for ax, name in zip(axes, metrics.AGGREGATES):
        for row, method in enumerate(methods):
            interval = estimates[method][name]
            colour = _colour(method, row)
            ax.barh(row, interval.high - interval.low, left=interval.low, height=0.6, color=colour, alpha=0.6)
            ax.vlines(interval.point, row - 0.3, row + 0.3, color="black", linewidth=1.5)
        ax.set_yticks(range(len(methods)), [method_label(m) for m in methods] if ax is axes[0] else [])
        ax.invert_yaxis()  # first method on top
        ax.set_title(AGGREGATE_LABELS[name])
        ax.set_xlabel("1 - success coverage" if name == "optimality_gap" else "success coverage")
        ax.grid(axis="x", alpha=0.3)
    single = " (1 seed: no CI)" if full.n_runs == 1 else ""  # one run per env resamples to itself
    fig.suptitle(f"final success coverage: {full.heading}{single}", fontsize="small")
    return fig


def position_colours(states: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """A 2-D colour key for positions: x sets the hue, y the brightness.

    :param states: (n, >=2); the first two coordinates are used
    :param low: lower corner of the area (2,)
    :param high: upper corner of the area (2,)
    :return: RGB in [0, 1], (n, 3)
    """
    u = np.clip((states[:, :2] - low) / np.maximum(high - low, 1e-12), 0.0, 1.0)
    hsv = np.stack([0.8 * u[:, 0], np.full(len(u), 0.85), 0.3 + 0.7 * u[:, 1]], axis=1)  # hue stops short of red again
    return colors.hsv_to_rgb(hsv)


def _area(env: PixelEnv, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners of the drawing area: the walls' extent, else the states'."""
    walls = getattr(env, "walls", None)
    points = np.asarray(walls).reshape(-1, 2) if walls is not None else states[:, :2]
    return points.min(axis=0), points.max(axis=0)


def _draw_walls(ax: Axes, env: PixelEnv, states: np.ndarray) -> None:
    """Draw the env's walls (when it has any), fix the axes to the area, label them."""
    walls = getattr(env, "walls", None)
    if walls is not None:
        ax.add_collection(LineCollection(list(np.asarray(walls)), colors="black", linewidths=2.0))
    low, high = _area(env, states)
    pad = 0.02 * (high - low)
    ax.set_xlim(low[0] - pad[0], high[0] + pad[0])
    ax.set_ylim(low[1] - pad[1], high[1] + pad[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def _latent_2d(latents: np.ndarray) -> tuple[np.ndarray, tuple[str, str]]:
    """The latents themselves when d <= 2, else their first two principal components."""
    if latents.shape[1] == 1:
        return np.column_stack([latents[:, 0], np.zeros(len(latents))]), ("$z_1$", "")
    if latents.shape[1] == 2:
        return latents, ("$z_1$", "$z_2$")
    centred = latents - latents.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    return centred @ vt[:2].T, ("latent PC 1", "latent PC 2")


def _draw_success(ax: Axes, env: PixelEnv, states: np.ndarray, success: np.ndarray) -> Any:
    """Per-cell success rate as a heatmap (envs with ``cells``/``cell_of``), else per-goal dots."""
    cells, cell_of = getattr(env, "cells", None), getattr(env, "cell_of", None)
    norm = colors.Normalize(0.0, 1.0)
    if cells is None or cell_of is None:
        mappable: ScalarMappable = ax.scatter(states[:, 0], states[:, 1], c=success, cmap="viridis", norm=norm, s=10)
    else:
        cells = np.asarray(cells, dtype=np.float64)
        goal_cells = np.asarray(cell_of(states), dtype=np.float64)
        gaps = np.abs(cells[:, None] - cells[None]).max(axis=-1)
        side = gaps[gaps > 0].min() if len(cells) > 1 else 1.0
        cmap = colormaps["viridis"]
        for centre in cells:
            in_cell = np.all(np.isclose(goal_cells, centre), axis=1)
            face = cmap(norm(success[in_cell].mean())) if in_cell.any() else "lightgrey"
            ax.add_patch(Rectangle(centre - side / 2, side, side, facecolor=face, edgecolor="none"))
        mappable = ScalarMappable(norm=norm, cmap=cmap)
    _draw_walls(ax, env, states)
    return mappable


def plot_latent_map(run: Run) -> Figure:
    """The evaluation goals in true space and in latent space with the same colours, and where the agent succeeds.

    Paper: Figs. 8-9. Panel 1: the goal states coloured by position (x -> hue, y -> brightness)
    on the maze; panel 2: their encodings ``rep.encode(render_states(goals))`` (first two
    principal components when d > 2) in the same colours, so a well-spread latent space keeps
    the colour gradient; panel 3: per-goal success at the last evaluation (per-cell rate on mazes).

    :param run: the run (needs ``representation.pt``)
    """
    env, states = run.pixel_env, run.goal_states
    latents = run.representation.encode(run.goal_frames)
    low, high = _area(env, states)
    rgb = position_colours(states, low, high)
    fig, (ax_true, ax_latent, ax_success) = _new_figure(3)
    ax_true.scatter(states[:, 0], states[:, 1], c=rgb, s=8)
    _draw_walls(ax_true, env, states)
    ax_true.set_title("goal states (colour = position)")
    xy, (x_label, y_label) = _latent_2d(latents)
    ax_latent.scatter(xy[:, 0], xy[:, 1], c=rgb, s=8)
    ax_latent.set_xlabel(x_label)
    ax_latent.set_ylabel(y_label)
    trust = metrics.trustworthiness(states, latents) if len(states) > 10 else float("nan")
    ax_latent.set_title(f"encodings (trustworthiness {trust:.3f})")
    ax_latent.grid(alpha=0.3)
    if len(run.timesteps):
        mappable = _draw_success(ax_success, env, states, run.successes[-1])
        fig.colorbar(mappable, ax=ax_success, label="success rate")
        ax_success.set_title(f"success at {int(run.timesteps[-1]):,} steps: {run.final_coverage:.1%}")
    fig.suptitle(f"{method_label(run.method)} on {_short_env(run.env_id)} (seed {run.seed})")
    return fig


def plot_success_maps(runs: Sequence[Run]) -> Figure:
    """Where each method succeeds at its last evaluation: one row per env, one panel per method.

    On mazes each cell is coloured by its success rate over the goals in it, pooled over the
    seeds; elsewhere each goal is a dot. Needs only ``evaluations.npz`` and ``args.yml``.

    :param runs: the runs (those without an evaluation are left out)
    """
    groups = {
        env: {m: [r for r in rs if len(r.timesteps)] for m, rs in by_method.items()}
        for env, by_method in group_runs(runs).items()
    }
    methods = ordered_methods(m for by_method in groups.values() for m, rs in by_method.items() if rs)
    if not methods:
        raise ValueError("no run has an evaluation: nothing to map")
    fig = Figure(figsize=(3.6 * len(methods), 3.2 * len(groups)), layout="constrained")
    axes = fig.subplots(len(groups), len(methods), squeeze=False)
    for row, (env, by_method) in zip(axes, groups.items()):
        for ax, method in zip(row, methods):
            done = by_method.get(method, [])
            if not done:
                ax.set_axis_off()
                continue
            states = np.concatenate([r.goal_states for r in done])
            success = np.concatenate([r.successes[-1] for r in done])
            _draw_success(ax, done[0].pixel_env, states, success)
            seeds = f"{len(done)} seed{'s' if len(done) > 1 else ''}"
            ax.set_title(f"{method_label(method)} on {_short_env(env)}\n{success.mean():.1%} of the goals ({seeds})")
    scale = ScalarMappable(norm=colors.Normalize(0.0, 1.0), cmap=colormaps["viridis"])  # _draw_success's
    fig.colorbar(scale, ax=list(axes.ravel()), label="success rate at the last evaluation")
    return fig


#: lowest weight on the weight-map colour scale (relative to the batch mean 1); lower is shown as this
MIN_SHOWN_WEIGHT = 1e-2


def plot_weight_map(runs: Sequence[Run]) -> Figure:
    """Where each method's VAE weights put their mass over the evaluation goals, one panel per run.

    The weights are ``rep.sample_weights(frames)`` of the goal frames taken as one minibatch
    (mean 1): uniform for RIG, p(x)^α for Skew-Fit, r_ψ for DRAG; a shared log colour scale
    from :data:`MIN_SHOWN_WEIGHT` up. Titles give the effective sample size as a share of the batch.

    :param runs: runs of one env (e.g. one seed per method)
    """
    weights = [run.representation.sample_weights(run.goal_frames) for run in runs]
    vmax = max(2.0, *(float(w.max()) for w in weights))
    norm = colors.LogNorm(MIN_SHOWN_WEIGHT, vmax)
    fig, axes = _new_figure(len(runs))
    mappable = None
    for ax, run, w in zip(axes, runs, weights):
        order = np.argsort(w)  # heaviest drawn last, on top
        shown = np.clip(w[order], MIN_SHOWN_WEIGHT, None)
        mappable = ax.scatter(run.goal_states[order, 0], run.goal_states[order, 1], c=shown, cmap="magma", norm=norm, s=10)
        _draw_walls(ax, run.pixel_env, run.goal_states)
        ax.set_title(
            f"{method_label(run.method)}: ESS {float(effective_sample_size(torch.as_tensor(w))) / len(w):.0%} of {len(w)}"
        )
    if mappable is not None:
        fig.colorbar(mappable, ax=axes, label="sample weight (batch mean 1)")
    return fig


def image_grid(frames: np.ndarray, n_cols: int) -> np.ndarray:
    """Tile frames (n, H, W, 3) into one image with a 1-pixel grey border between them."""
    n, h, w, c = frames.shape
    n_rows = -(-n // n_cols)
    grid = np.full((n_rows * (h + 1) + 1, n_cols * (w + 1) + 1, c), 128, dtype=np.uint8)
    for i, frame in enumerate(frames):
        r, col = divmod(i, n_cols)
        grid[1 + r * (h + 1) : 1 + r * (h + 1) + h, 1 + col * (w + 1) : 1 + col * (w + 1) + w] = frame
    return grid


def plot_prior_samples(runs: Sequence[Run], n: int = 36, seed: int = 0) -> Figure:
    """Decoded prior samples ``rep.decode(rep.sample_prior(n))``: the goals each agent imagines.

    :param runs: runs to show, one panel each
    :param n: samples per run
    :param seed: seed of the prior draws (the same latents for every run of equal latent size)
    """
    fig, axes = _new_figure(len(runs), panel_size=(3.4, 3.6))
    n_cols = int(np.ceil(np.sqrt(n)))
    for ax, run in zip(axes, runs):
        rep = run.representation
        frames = rep.decode(rep.sample_prior(n, rng=np.random.default_rng(seed)))
        ax.imshow(image_grid(frames, n_cols), interpolation="nearest")
        ax.set_axis_off()
        ax.set_title(f"{method_label(run.method)} (seed {run.seed})")
    return fig


def plot_imagined_goals(run: Run) -> Figure:
    """What the agent imagines as it learns: fixed prior draws decoded after phases 1, 2, 4, ... and the last.

    Paper: Fig. 1 and App. D (decoded prior samples). One row per recorded phase
    (``imagined_goals.npz``, :mod:`sb3_drag.imagined_goals`), the last row from the final
    ``representation.pt`` when it is a later phase; each column is one latent.

    :param run: the run (needs ``imagined_goals.npz``)
    """
    imagined = load_imagined_goals(run.path)
    if imagined is None:
        raise FileNotFoundError(f"{run.path} has no imagined_goals.npz (written by RepresentationCallback with a save_path)")
    rows = list(imagined.frames)
    labels = [f"phase {p}, step {s:,}" for p, s in zip(imagined.phases, imagined.steps)]
    if (run.path / REPRESENTATION_FILE).is_file() and run.representation.n_phases > imagined.phases[-1]:
        rows.append(run.representation.decode(imagined.latents))
        labels.append(f"phase {run.representation.n_phases} (final)")
    n_cols, height = len(imagined.latents), rows[0].shape[1]
    fig, (ax,) = _new_figure(1, panel_size=(0.9 * n_cols + 1.6, 0.9 * len(rows) + 0.6))
    ax.imshow(image_grid(np.concatenate(rows), n_cols), interpolation="nearest")
    ax.set_yticks([1 + r * (height + 1) + height / 2 for r in range(len(rows))], labels)
    ax.set_xticks([])
    ax.set_title(f"{method_label(run.method)} on {_short_env(run.env_id)} (seed {run.seed}): decoded prior samples")
    return fig


def missing_evaluations_hint(log_dirs: Sequence[str | os.PathLike[str]]) -> str:
    """Why no run under ``log_dirs`` has an ``evaluations.npz``, and what to do, in one line."""
    folders = sorted({p.parent.parent for d in log_dirs if Path(d).is_dir() for p in Path(d).rglob("*/args.yml")})
    if not folders:
        return (
            f"no {EVALUATIONS_FILE} under {', '.join(map(str, log_dirs))}; give train.py's -f folder, or the log_path "
            "of a CoverageEvalCallback that has evaluated"
        )
    run = folders[-1]
    config = read_yaml(next(run.glob("*/config.yml"))) if any(run.glob("*/config.yml")) else {}
    evaluation = config.get("evaluation") or {}
    eval_freq, first = evaluation.get("eval_freq"), evaluation.get("first_eval")
    if isinstance(eval_freq, int) and eval_freq <= 0:
        return f"{len(folders)} run folder(s), none with {EVALUATIONS_FILE}: {run} trains with evaluation off (evaluation.eval_freq {eval_freq}); train with --eval-freq N"
    due = [x for x in (first, eval_freq) if isinstance(x, int) and x > 0]
    step = latest_checkpoint_step(run / "checkpoints")
    where = (f"due at step {min(due)}; " if due else "") + (
        f"last checkpoint at step {step}" if step is not None else "no checkpoint"
    )
    return (
        f"{len(folders)} run folder(s), none with {EVALUATIONS_FILE} yet: {run} stopped before its first evaluation "
        f"({where}); continue it with python train.py --resume {run}"
    )


# ------------------------------------------------------------------------------------- everything
def make_all_plots(log_dirs: Sequence[str | os.PathLike[str]], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write every figure for the runs under ``log_dirs`` into ``out_dir`` (:func:`plot_runs`)."""
    return plot_runs(find_runs(log_dirs), out_dir)


def plot_runs(runs: Sequence[Run], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write every figure for ``runs`` into ``out_dir`` (PNG and PDF).

    - ``coverage``, ``coverage_vs_time``: curves per env over env steps and over wall time;
      ``representation_curves``: trustworthiness and embedding shift over env steps;
      ``success_maps``: per-cell success at the last evaluation, seeds pooled, per env and method;
      ``goal_frontier``: where the training goals lay per phase (runs that logged ``goals/*``);
      ``aggregates``: rliable aggregates (when every method shares an env);
    - per env: ``latent_map_<env>_<method>``, ``weight_map_<env>``, ``prior_samples_<env>`` from
      the lowest-seed run of each method that saved a representation, and ``imagined_goals_<env>_<method>``
      (:func:`plot_imagined_goals`) where that run saved ``imagined_goals.npz``.

    :param runs: the runs
    :param out_dir: destination
    :return: the files written
    """
    written = save_figure(plot_coverage_curves(runs), out_dir, "coverage")
    written += save_figure(plot_coverage_vs_time(runs), out_dir, "coverage_vs_time")
    written += save_figure(plot_representation_curves(runs), out_dir, "representation_curves")
    for run in runs:
        if not run.has_env:
            print(f"skipping the maps of {run.path}: its env {run.env_id!r} is not registered; pass --gym-packages MODULE")
    runs = [run for run in runs if run.has_env]  # the maps draw the env: its walls, its goal frames
    if runs:
        written += save_figure(plot_success_maps(runs), out_dir, "success_maps")
    if any(len(run.logged("goals/rare_share")[0]) for run in runs):
        written += save_figure(plot_goal_frontier(runs), out_dir, "goal_frontier")
    try:
        written += save_figure(plot_aggregates(runs), out_dir, "aggregates")
    except ValueError as e:  # no env shared by all methods
        print(f"skipping aggregates: {e}")
    for env, by_method in group_runs(runs).items():
        shown = []
        for method_runs in by_method.values():
            saved = [r for r in method_runs if (r.path / REPRESENTATION_FILE).is_file()]
            shown += saved[:1]
        if not shown:
            continue
        name = _short_env(env)
        for run in shown:
            written += save_figure(plot_latent_map(run), out_dir, f"latent_map_{name}_{run.method}")
            if load_imagined_goals(run.path) is not None:
                written += save_figure(plot_imagined_goals(run), out_dir, f"imagined_goals_{name}_{run.method}")
        written += save_figure(plot_weight_map(shown), out_dir, f"weight_map_{name}")
        written += save_figure(plot_prior_samples(shown), out_dir, f"prior_samples_{name}")
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sb3_drag.plots LOG_DIR... [-o OUT]``; returns the exit status (2 with one line on stderr: nothing to plot)."""
    parser = argparse.ArgumentParser(prog="python -m sb3_drag.plots", description=__doc__.split("\n")[0])
    parser.add_argument(
        "log_dirs", nargs="+", help="train.py log folders or a Python run's log_path (searched for evaluations.npz)"
    )
    parser.add_argument("-o", "--out", default=None, help="output folder (default: <first LOG_DIR>/plots)")
    parser.add_argument("--gym-packages", nargs="+", default=[], help="modules that register the runs' env ids (own envs)")
    args = parser.parse_args(argv)
    for module in args.gym_packages:
        try:
            importlib.import_module(module)
        except ImportError as e:
            print(f"python -m sb3_drag.plots: error: --gym-packages: cannot import {module!r}: {e}", file=sys.stderr)
            return 2
    out = args.out if args.out is not None else os.path.join(args.log_dirs[0], "plots")
    missing = [d for d in args.log_dirs if not Path(d).is_dir()]
    if missing:
        print(
            f"python -m sb3_drag.plots: error: no folder {missing[0]!r}; give train.py's -f folder (e.g. logs)",
            file=sys.stderr,
        )
        return 2
    if not any(any(Path(d).rglob(EVALUATIONS_FILE)) for d in args.log_dirs):
        print(f"python -m sb3_drag.plots: error: {missing_evaluations_hint(args.log_dirs)}", file=sys.stderr)
        return 2
    try:
        runs = find_runs(args.log_dirs)
    except (FileNotFoundError, ValueError) as e:  # a folder that is not a run's: one line saying what it lacks
        print(f"python -m sb3_drag.plots: error: {e}", file=sys.stderr)
        return 2
    for path in plot_runs(runs, out):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

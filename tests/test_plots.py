"""sb3_drag.zoo.plots on tiny real train.py runs (rl-zoo folder layout)."""

from __future__ import annotations

import collections
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from sb3_drag import metrics
from sb3_drag.zoo import plots, results
from sb3_drag.checks import UsageError
from sb3_drag.zoo.cli import main as train_main
from sb3_drag.envs import PixelEnv
from sb3_drag.imagined_goals import imagined_latents, load_imagined_goals, record_imagined_goals
from sb3_drag.representation import Representation
from sb3_drag.representation.weighting import effective_sample_size

ENV_ID = "sb3_drag/PixelMaze1-v0"
SIZE = 32
N_GOALS = 24
#: a train.py config small enough for seconds on one core (cpu scale is zoo_configs/td3.yml)
TINY_CONFIG = {
    "default": {
        "n_timesteps": 300,
        "n_envs": 2,
        "env_kwargs": {"image_size": SIZE},
        "representation": {
            "image_size": SIZE,
            "channels": [8, 16],
            "dense": [32],
            "train_size": 100,
            "batch_size": 50,
            "n_epochs": 1,
        },
        "representation_schedule": {"every": 150},
        "learning_starts": 100,
        "batch_size": 32,
        "buffer_size": 1000,
        "train_freq": 8,
        "policy_kwargs": {"net_arch": [16]},
        "evaluation": {"n_goals": N_GOALS, "eval_freq": 150},
    }
}
#: (method, seed) of the runs: every method once, DRAG twice for a mean ± std
RUNS = [("rig", 0), ("skewfit", 0), ("drag", 0), ("drag", 1)]


@pytest.fixture(scope="module")
def log_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Tiny real runs of train.py (its ``main``, in process): ``<log>/td3/sb3_drag-PixelMaze1-v0_<id>/``."""
    folder = tmp_path_factory.mktemp("logs")
    conf = folder / "tiny.yml"
    conf.write_text(yaml.safe_dump(TINY_CONFIG))
    for method, seed in RUNS:
        argv = ["--algo", "td3", "--method", method, "--env", ENV_ID, "--seed", str(seed), "-f", str(folder)]
        assert train_main([*argv, "-conf", str(conf), "--device", "cpu", "--verbose", "0"]) == 0
    return folder


@pytest.fixture(scope="module")
def runs(log_folder: Path) -> list[results.Run]:
    return results.find_runs([log_folder])


def by_method(runs: list[results.Run], method: str) -> list[results.Run]:
    return [r for r in runs if r.method == method]


# --- reading run folders ---------------------------------------------------------------------


def test_find_runs_reads_the_rl_zoo_layout(runs: list[results.Run], log_folder: Path) -> None:
    assert sorted((r.method, r.seed) for r in runs) == sorted(RUNS)
    for run in runs:
        assert run.env_id == ENV_ID and run.path.parent == log_folder / "td3"
        with np.load(run.path / "evaluations.npz") as data:
            np.testing.assert_array_equal(run.timesteps, [150, 300])
            np.testing.assert_allclose(run.coverage, data["successes"].mean(axis=1))
            assert run.final_coverage == pytest.approx(data["successes"][-1].mean())
        assert run.goal_frames.shape == (N_GOALS, SIZE, SIZE, 3)
    # a run folder or its algo folder works as well as the log folder
    assert len(results.find_runs([runs[0].path])) == 1
    assert len(results.find_runs([log_folder / "td3"])) == len(RUNS)


def test_read_args_reads_rl_zoo_ordered_dict_dump_safely(tmp_path: Path) -> None:
    # rl-zoo dumps an OrderedDict with PyYAML's default Dumper
    path = tmp_path / "args.yml"
    path.write_text(yaml.dump(collections.OrderedDict([("algo", "td3"), ("env", ENV_ID), ("env_kwargs", {"image_size": 48})])))
    assert "OrderedDict" in path.read_text()
    assert results.read_yaml(path) == {"algo": "td3", "env": ENV_ID, "env_kwargs": {"image_size": 48}}
    path.write_text("!!python/object/apply:os.system ['echo unsafe']\n")
    with pytest.raises(UsageError, match="could not determine a constructor for the tag .*os.system"):
        results.read_yaml(path)


def test_run_folder_errors_say_what_is_missing(tmp_path: Path, runs: list[results.Run]) -> None:
    with pytest.raises(FileNotFoundError, match="is not a run folder"):
        results.Run.from_folder(tmp_path)
    with pytest.raises(FileNotFoundError, match="no evaluations.npz"):
        results.find_runs([tmp_path])
    run_dir = tmp_path / "run"
    (run_dir / "Env").mkdir(parents=True)
    (run_dir / "evaluations.npz").write_bytes((runs[0].path / "evaluations.npz").read_bytes())
    (run_dir / "Env" / "args.yml").write_text(yaml.safe_dump({"env": ENV_ID, "seed": 0}))
    with pytest.raises(ValueError, match="'method'"):
        results.Run.from_folder(run_dir)


# --- progress.csv: logged values and wall time ----------------------------------------------


def test_logged_values_carry_the_step_of_their_evaluation(runs: list[results.Run]) -> None:
    for run in runs:
        steps, coverage = run.logged("eval/success_coverage")  # the callback dumps these rows without a step
        np.testing.assert_array_equal(steps, run.timesteps)
        np.testing.assert_allclose(coverage, run.coverage)
        assert len(run.logged("no/such_key")[0]) == 0


def write_progress(run_dir: Path, rows: list[dict[str, float]]) -> None:
    import pandas as pd

    pd.DataFrame(rows).to_csv(run_dir / results.PROGRESS_FILE, index=False)


def test_wall_time_of_an_evaluation_is_the_next_rollout_row_and_a_resume_adds_up(
    runs: list[results.Run], tmp_path: Path
) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    for name in ("evaluations.npz", "args.yml"):
        src = runs[0].path / name if (runs[0].path / name).is_file() else next(runs[0].path.glob(f"*/{name}"))
        (run_dir / name).write_bytes(src.read_bytes())
    time_rows = lambda step, elapsed: {"time/total_timesteps": step, "time/time_elapsed": elapsed}  # noqa: E731
    # evaluations at 150 and 300 steps; the run is resumed after 200 steps (its clock restarts at 0)
    write_progress(run_dir, [time_rows(100, 10), {"eval/success_coverage": 0.5}, time_rows(150, 30), time_rows(200, 40),
                             time_rows(250, 5), {"eval/success_coverage": 0.5}, time_rows(300, 20)])  # fmt: skip
    run = results.Run.from_folder(run_dir)
    np.testing.assert_allclose(run.eval_wall_times, [30.0, 60.0])  # 40 s before the resume, 20 s after it
    assert np.isnan(run.coverage_at_time(29.0))
    assert run.coverage_at_time(30.0) == run.coverage[0] and run.coverage_at_time(59.0) == run.coverage[0]
    assert run.coverage_at_time(60.0) == run.coverage[1] == run.coverage_at_time(1e6)  # ended sooner: the final value


def test_coverage_vs_time_averages_the_seeds_step_curves(runs: list[results.Run]) -> None:
    fig = plots.plot_coverage_vs_time(runs, n_points=50)
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in ax.lines}
    assert set(lines) == {"RIG (1 seed, no CI)", "Skew-Fit (1 seed, no CI)", "DRAG (2 seeds)"}
    drag = by_method(runs, "drag")
    minutes = lines["DRAG (2 seeds)"].get_xdata()
    assert minutes[0] == pytest.approx(max(r.eval_wall_times[0] for r in drag) / 60)
    assert minutes[-1] == pytest.approx(min(r.eval_wall_times[-1] for r in drag) / 60)
    expected = [np.mean([r.coverage_at_time(60 * t) for r in drag]) for t in minutes]
    np.testing.assert_allclose(lines["DRAG (2 seeds)"].get_ydata(), expected)
    assert ax.get_xlabel() == "training wall time (min)"


def test_representation_curves_show_trustworthiness_and_embedding_shift(runs: list[results.Run]) -> None:
    fig = plots.plot_representation_curves(runs)
    trust_ax, shift_ax = fig.axes
    assert trust_ax.get_ylabel().startswith("trustworthiness") and shift_ax.get_ylabel() == "embedding shift (latent units)"
    drag = by_method(runs, "drag")
    (trust,) = [line for line in trust_ax.lines if line.get_label() == "DRAG (2 seeds)"]
    np.testing.assert_allclose(trust.get_ydata(), np.mean([r.logged("eval/trustworthiness_states")[1] for r in drag], axis=0))
    (shift,) = [line for line in shift_ax.lines if line.get_label() == "DRAG (2 seeds)"]
    np.testing.assert_array_equal(shift.get_xdata(), drag[0].logged("representation/embedding_shift")[0])
    assert shift_ax.get_yscale() == "log"


def test_goal_frontier_draws_each_method_from_the_runs_that_logged_goals(runs: list[results.Run], tmp_path: Path) -> None:
    import dataclasses

    logged_run, original = by_method(runs, "drag")
    kept = [c for c in original.progress if not c.startswith("goals/")]  # as a run from before goals/* was logged
    original.progress[kept].to_csv(tmp_path / "progress.csv", index=False)
    older = dataclasses.replace(original, path=tmp_path, _cache={})
    fig = plots.plot_goal_frontier([*(r for r in runs if r is not original), older])
    rare_ax = fig.axes[0]
    (drag,) = [line for line in rare_ax.lines if line.get_label() == "DRAG (1 seed, no CI)"]
    steps, values = logged_run.logged("goals/rare_share")
    np.testing.assert_array_equal(drag.get_xdata(), steps)
    np.testing.assert_allclose(drag.get_ydata(), values)  # the logged run alone, not dropped with the older one
    assert {line.get_label() for line in rare_ax.lines} >= {
        "RIG (1 seed, no CI)",
        "DRAG (1 seed, no CI)",
        "share of rare cells",
    }


# --- coverage curves and aggregates ----------------------------------------------------------


def test_coverage_curves_show_mean_and_std_across_seeds(runs: list[results.Run]) -> None:
    fig = plots.plot_coverage_curves(runs)
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in ax.lines}
    assert set(lines) == {"RIG (1 seed, no CI)", "Skew-Fit (1 seed, no CI)", "DRAG (2 seeds)"}
    curves = np.stack([r.coverage for r in by_method(runs, "drag")])
    np.testing.assert_allclose(lines["DRAG (2 seeds)"].get_ydata(), curves.mean(axis=0))
    np.testing.assert_array_equal(lines["DRAG (2 seeds)"].get_xdata(), [150, 300])
    # the band of DRAG is mean ± std (population std over seeds); one seed has none
    (band,) = ax.collections
    vertices = band.get_paths()[0].vertices[:, 1]
    expected = np.concatenate([curves.mean(0) - curves.std(0), curves.mean(0) + curves.std(0)])
    assert vertices.min() == pytest.approx(expected.min()) and vertices.max() == pytest.approx(expected.max())
    assert ax.get_xlabel() == "environment steps" and ax.get_ylabel() == "success coverage"


def test_final_scores_keep_every_run_and_full_matrices_say_what_they_cut(runs: list[results.Run]) -> None:
    ((env, scores),) = plots.final_scores(runs).items()
    assert env == ENV_ID and list(scores) == ["rig", "skewfit", "drag"]  # paper order
    np.testing.assert_allclose(scores["drag"], [r.final_coverage for r in by_method(runs, "drag")])
    full = plots.full_matrices(plots.final_scores(runs))
    assert full.scores["drag"].shape == (1, 1) and (full.n_runs, full.kept, full.total) == (1, 3, 4)
    assert full.heading.startswith("the first 1 seeds of every env and method only, 3 of the 4 runs")
    even = plots.full_matrices(plots.final_scores([r for r in runs if r.seed == 0]))
    assert even.heading == "all 3 runs, 1 per env and method"


def test_aggregates_plot_draws_rliable_intervals(runs: list[results.Run]) -> None:
    fig = plots.plot_aggregates(runs, reps=200, seed=3)
    full = plots.full_matrices(plots.final_scores(runs))
    expected = metrics.aggregate_scores(full.scores, reps=200, seed=3)
    assert [ax.get_title() for ax in fig.axes] == ["Median", "IQM", "Mean", "Optimality Gap"]
    assert full.n_runs == 1 and fig.get_suptitle() == f"final success coverage: {full.heading} (1 seed: no CI)"
    for ax, name in zip(fig.axes, metrics.AGGREGATES):
        bars = [p for p in ax.patches if isinstance(p, Rectangle)]
        for bar, method in zip(bars, ["rig", "skewfit", "drag"]):
            assert bar.get_x() == pytest.approx(expected[method][name].low)
            assert bar.get_x() + bar.get_width() == pytest.approx(expected[method][name].high)
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["RIG", "Skew-Fit", "DRAG"]


# --- latent, weight and prior pictures -------------------------------------------------------


def test_latent_map_shows_encodings_in_position_colours(runs: list[results.Run]) -> None:
    run = by_method(runs, "drag")[0]
    fig = plots.plot_latent_map(run)
    ax_true, ax_latent, ax_success = fig.axes[:3]
    (true_dots,) = [c for c in ax_true.collections if isinstance(c, PathCollection)]
    (latent_dots,) = [c for c in ax_latent.collections if isinstance(c, PathCollection)]
    np.testing.assert_allclose(true_dots.get_offsets(), run.goal_states)
    # latent_dim is 2: the encodings are drawn as they are, in the same colours as their states
    np.testing.assert_allclose(latent_dots.get_offsets(), run.representation.encode(run.goal_frames), rtol=1e-6)
    np.testing.assert_allclose(latent_dots.get_facecolors(), true_dots.get_facecolors())
    assert len(ax_true.collections) == 2  # the dots and the walls
    assert (
        f"{metrics.trustworthiness(run.goal_states, run.representation.encode(run.goal_frames)):.3f}" in ax_latent.get_title()
    )


def test_success_heatmap_colours_each_cell_by_its_success_rate(runs: list[results.Run]) -> None:
    run = by_method(runs, "rig")[0]
    ax_success = plots.plot_latent_map(run).axes[2]
    cells = [p for p in ax_success.patches if isinstance(p, Rectangle)]
    assert len(cells) == 25
    cmap, success = plots.colormaps["viridis"], run.successes[-1]
    goal_cells = np.floor(run.goal_states + 0.5)  # unit cells centred on integer points
    for patch in cells:
        centre = np.array(patch.get_xy()) + 0.5
        assert patch.get_width() == pytest.approx(1.0)
        inside = np.all(goal_cells == centre, axis=1)
        expected = cmap(success[inside].mean())[:3] if inside.any() else (0.827, 0.827, 0.827)  # lightgrey: no goal
        np.testing.assert_allclose(patch.get_facecolor()[:3], expected, atol=1e-3)


def test_success_maps_pool_the_seeds_per_cell(runs: list[results.Run]) -> None:
    fig = plots.plot_success_maps(runs)
    panels = {ax.get_title().split(" on ")[0]: ax for ax in fig.axes if ax.get_title()}
    assert list(panels) == ["RIG", "Skew-Fit", "DRAG"]  # one row (one env), the paper's method order
    drag = by_method(runs, "drag")
    assert len(drag) == 2 and "(2 seeds)" in panels["DRAG"].get_title() and "(1 seed)" in panels["RIG"].get_title()
    cmap = plots.colormaps["viridis"]
    states = np.concatenate([r.goal_states for r in drag])
    success = np.concatenate([r.successes[-1] for r in drag])
    goal_cells = np.floor(states + 0.5)
    for patch in [p for p in panels["DRAG"].patches if isinstance(p, Rectangle)]:
        inside = np.all(goal_cells == np.array(patch.get_xy()) + 0.5, axis=1)
        if inside.any():  # the pooled rate of both seeds' goals in the cell
            np.testing.assert_allclose(patch.get_facecolor()[:3], cmap(success[inside].mean())[:3], atol=1e-3)
    assert f"{success.mean():.1%}" in panels["DRAG"].get_title()
    with pytest.raises(ValueError, match="no run has an evaluation"):
        plots.plot_success_maps([])


def test_weight_map_draws_each_methods_sample_weights(runs: list[results.Run]) -> None:
    shown = [by_method(runs, m)[0] for m in ("rig", "skewfit", "drag")]
    fig = plots.plot_weight_map(shown)
    for ax, run in zip(fig.axes, shown):
        weights = run.representation.sample_weights(run.goal_frames)
        (dots,) = [c for c in ax.collections if isinstance(c, PathCollection)]
        order = np.argsort(weights)
        np.testing.assert_allclose(dots.get_offsets(), run.goal_states[order])
        np.testing.assert_allclose(dots.get_array(), np.clip(weights[order], plots.MIN_SHOWN_WEIGHT, None))
        assert f"{float(effective_sample_size(torch.as_tensor(weights))) / N_GOALS:.0%}" in ax.get_title()
    assert fig.axes[0].get_title() == f"RIG: ESS 100% of {N_GOALS}"  # uniform weights


def test_prior_samples_are_decoded_prior_draws(runs: list[results.Run]) -> None:
    run = by_method(runs, "skewfit")[0]
    fig = plots.plot_prior_samples([run], n=9, seed=5)
    shown = fig.axes[0].images[0].get_array()
    rep = run.representation
    expected = plots.image_grid(rep.decode(rep.sample_prior(9, rng=np.random.default_rng(5))), n_cols=3)
    np.testing.assert_array_equal(shown, expected)


def test_imagined_goals_are_the_same_latents_decoded_after_phases_1_and_2(runs: list[results.Run]) -> None:
    run = by_method(runs, "drag")[0]
    imagined = load_imagined_goals(run.path)
    assert imagined is not None
    np.testing.assert_array_equal(imagined.phases, [1, 2])
    np.testing.assert_array_equal(imagined.steps, [112, 256])  # the rollout ends (8 steps x 2 envs) at or after 100 and 250
    assert imagined.frames.shape == (2, 8, SIZE, SIZE, 3) and not np.array_equal(imagined.frames[0], imagined.frames[1])
    np.testing.assert_array_equal(imagined.frames[1], run.representation.decode(imagined_latents(2)))  # the final phase
    fig = plots.plot_imagined_goals(run)
    np.testing.assert_array_equal(
        fig.axes[0].images[0].get_array(), plots.image_grid(imagined.frames.reshape(16, SIZE, SIZE, 3), 8)
    )
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["phase 1, step 112", "phase 2, step 256"]


def test_imagined_goals_keep_phases_1_2_4_and_a_resume_replaces_the_phases_it_redoes(tmp_path: Path) -> None:
    rep = Representation(image_size=SIZE, channels=(8, 16), dense=(32,), seed=0)
    written = []
    for phase, step in [(1, 10), (2, 20), (3, 30), (4, 40), (2, 20)]:  # the last: resumed from a checkpoint after phase 1
        rep.n_phases = phase
        written.append(record_imagined_goals(tmp_path, rep, step))
    assert written == [True, True, False, True, True]
    imagined = load_imagined_goals(tmp_path)
    assert imagined is not None
    np.testing.assert_array_equal(imagined.phases, [1, 2])
    np.testing.assert_array_equal(imagined.steps, [10, 20])


def test_a_one_point_series_is_drawn_with_a_marker() -> None:
    ax = Figure().subplots()
    plots._draw_mean_band(ax, np.array([5000]), np.array([[3.0], [5.0]]), "tab:green", "DRAG")
    plots._draw_mean_band(ax, np.array([1, 2]), np.array([[3.0, 4.0]]), "tab:blue", "RIG")
    assert [line.get_marker() for line in ax.lines] == ["o", "None"]
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), [4.0])


def test_image_grid_places_frames_row_major_with_borders() -> None:
    frames = np.stack([np.full((2, 3, 3), v, dtype=np.uint8) for v in (10, 20, 30)])
    grid = plots.image_grid(frames, n_cols=2)
    assert grid.shape == (2 * 3 + 1, 2 * 4 + 1, 3)
    assert (grid[1:3, 1:4] == 10).all() and (grid[1:3, 5:8] == 20).all() and (grid[4:6, 1:4] == 30).all()
    assert (grid[4:6, 5:8] == 128).all() and (grid[0] == 128).all()  # empty slot and border


def test_position_colours_encode_x_as_hue_and_y_as_brightness() -> None:
    from matplotlib.colors import rgb_to_hsv

    states = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    hsv = rgb_to_hsv(plots.position_colours(states, np.zeros(2), np.ones(2)))
    np.testing.assert_allclose(hsv[:, 0], [0.0, 0.8, 0.0, 0.8], atol=1e-6)
    np.testing.assert_allclose(hsv[:, 2], [0.3, 0.3, 1.0, 1.0], atol=1e-6)


def test_latent_projection_keeps_low_dimensional_latents_and_projects_planar_ones() -> None:
    rng = np.random.default_rng(0)
    z2 = rng.normal(size=(30, 2))
    np.testing.assert_array_equal(plots._latent_2d(z2)[0], z2)
    # latents on a plane in 3-D: the first two principal components keep all pairwise distances
    basis = np.linalg.qr(rng.normal(size=(3, 2)))[0]
    z3 = z2 @ basis.T + 5.0
    xy, labels = plots._latent_2d(z3)
    pairwise = lambda a: np.linalg.norm(a[:, None] - a[None], axis=-1)  # noqa: E731
    np.testing.assert_allclose(pairwise(xy), pairwise(z2), atol=1e-9)
    assert labels == ("latent PC 1", "latent PC 2")


class LineEnv(PixelEnv):
    """A 1-pixel-wide world without walls or cells: states on a segment, a bright pixel at the state."""

    success_threshold, horizon, state_dim = 0.1, 10, 2

    def __init__(self) -> None:
        from gymnasium import spaces

        self.observation_space = spaces.Box(0, 255, (4, 4, 3), np.uint8)
        self.action_space = spaces.Box(-1, 1, (2,), np.float32)
        self.state = np.zeros(2)

    def sample_valid_states(self, n: int, seed: int | None = None) -> np.ndarray:
        return np.random.default_rng(seed).uniform(0, 1, size=(n, 2))

    def render_states(self, states: np.ndarray) -> np.ndarray:
        return np.zeros((len(states), 4, 4, 3), np.uint8)

    def set_state(self, state: np.ndarray) -> np.ndarray:
        self.state = np.asarray(state)
        return self._current_frame()

    def _current_frame(self) -> np.ndarray:
        return self.render_states(self.state[None])[0]


def test_success_map_of_an_env_without_walls_scatters_the_goals() -> None:
    from matplotlib.figure import Figure

    env = LineEnv()
    states = env.sample_valid_states(20, seed=0)
    success = (states[:, 0] > 0.5).astype(float)
    ax = Figure().subplots()
    plots._draw_success(ax, env, states, success)
    (dots,) = ax.collections
    np.testing.assert_allclose(dots.get_offsets(), states)
    np.testing.assert_allclose(dots.get_array(), success)
    low, high = states.min(axis=0), states.max(axis=0)
    assert ax.get_xlim()[0] < low[0] and ax.get_xlim()[1] > high[0]


# --- command line ----------------------------------------------------------------------------


def test_command_line_writes_every_figure_as_png_and_pdf(log_folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "figures"
    assert plots.main([str(log_folder), "-o", str(out)]) == 0
    stems = [
        "coverage",
        "coverage_vs_time",
        "representation_curves",
        "success_maps",
        "goal_frontier",
        "aggregates",
        "weight_map_PixelMaze1-v0",
        "prior_samples_PixelMaze1-v0",
    ]
    stems += [f"{kind}_PixelMaze1-v0_{m}" for kind in ("latent_map", "imagined_goals") for m in ("rig", "skewfit", "drag")]
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{s}.{ext}" for s in stems for ext in ("png", "pdf"))
    for stem in stems:
        assert (out / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"


def test_rl_zoo_plot_scripts_read_the_run_folders(log_folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """rl-zoo's ``all_plots -k successes`` and ``plot_train -y success`` on train.py's folders."""
    pytest.importorskip("rl_zoo3", reason="rl_zoo3 is in the tests extra")
    import matplotlib.pyplot as plt
    from rl_zoo3.plots.all_plots import all_plots
    from rl_zoo3.plots.plot_train import plot_train

    runs = results.find_runs([log_folder])
    monkeypatch.setattr(
        sys,
        "argv",
        [
            "all_plots",
            "-a",
            "td3",
            "-e",
            "PixelMaze1",
            "-f",
            str(log_folder),
            "-l",
            "all",
            "-k",
            "successes",
            "--no-million",
            "--no-display",
            "-o",
            str(tmp_path / "zoo"),
        ],
    )
    all_plots()
    with open(tmp_path / "zoo.pkl", "rb") as file:
        curve = pickle.load(file)["PixelMaze1"]["TD3-all"]  # rl-zoo upper-cases the algorithm
    np.testing.assert_array_equal(curve["timesteps"], runs[0].timesteps)
    np.testing.assert_allclose(curve["mean"], np.mean([run.successes.mean(axis=1) for run in runs], axis=0))

    shown = []
    monkeypatch.setattr(plt, "show", lambda: shown.append([line.get_xydata() for line in plt.gca().get_lines()]))
    monkeypatch.setattr(
        sys, "argv", ["plot_train", "-a", "td3", "-e", "PixelMaze1", "-f", str(log_folder), "-y", "success", "-w", "1"]
    )
    plot_train()
    lines = shown[0]
    assert len(lines) == len(runs)
    for xy in lines:  # every episode's success flag, at its last step
        assert xy[-1, 0] == TINY_CONFIG["default"]["n_timesteps"] and set(np.unique(xy[:, 1])) <= {0.0, 1.0}
    plt.close("all")


def test_no_evaluation_yet_is_one_line_with_the_resume_hint(
    log_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "logs" / "td3" / "sb3_drag-PixelMaze1-v0_1"
    shutil.copytree(by_method(results.find_runs([log_folder]), "rig")[0].path, run)
    (run / "evaluations.npz").unlink()  # a run stopped before its first evaluation
    assert plots.main([str(tmp_path / "logs")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "stopped before its first evaluation (due at step 150; no checkpoint)" in err
    assert f"python train.py --resume {run}" in err
    (tmp_path / "empty").mkdir()
    assert plots.main([str(tmp_path / "empty")]) == 2
    assert "no evaluations.npz under" in capsys.readouterr().err
    assert not (tmp_path / "logs" / "plots").exists()


def test_a_python_api_folder_plots_from_its_evaluations_alone(
    log_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A folder as the README's Python example leaves it: evaluations.npz, progress.csv, representation.pt, no args.yml."""
    run = by_method(results.find_runs([log_folder]), "drag")[0]
    folder = tmp_path / "logs" / "example"
    folder.mkdir(parents=True)
    for name in ("evaluations.npz", "progress.csv"):
        shutil.copy(run.path / name, folder / name)
    with np.load(folder / "evaluations.npz") as data:
        assert (data["env"].item(), data["method"].item(), data["seed"].item()) == (ENV_ID, "drag", 0)
    assert plots.main([str(folder), "-o", str(tmp_path / "out")]) == 0
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert {"coverage.png", "coverage_vs_time.png", "representation_curves.png", "success_maps.png"} <= set(written)
    # an env this process cannot make: the curves, and one line on what the maps need
    np.savez(folder / "evaluations.npz", **{**np.load(folder / "evaluations.npz"), "env": np.array("my_envs/Unknown-v0")})
    capsys.readouterr()
    assert plots.main([str(folder), "-o", str(tmp_path / "out2")]) == 0
    assert "its env 'my_envs/Unknown-v0' is not registered; pass --gym-packages MODULE" in capsys.readouterr().out
    assert (tmp_path / "out2" / "coverage.png").is_file() and not (tmp_path / "out2" / "success_maps.png").exists()
    # an evaluations.npz of another writer (rl-zoo's EvalCallback): one line naming what it lacks
    np.savez(folder / "evaluations.npz", timesteps=np.array([150]), results=np.zeros((1, 3)), ep_lengths=np.zeros((1, 3)))
    assert plots.main([str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has no 'method' entry; write it with sb3_drag's train.py or CoverageEvalCallback" in err


def test_module_entry_point_runs() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "sb3_drag.zoo.plots", "--help"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0 and "LOG_DIR" in result.stdout.upper()

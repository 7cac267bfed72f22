"""sb3_drag.metrics against closed forms, scikit-learn and rliable."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats
from rliable import metrics as rly_metrics
from sklearn import manifold

from sb3_drag.metrics import (
    AGGREGATES,
    Interval,
    aggregate_scores,
    embedding_shift,
    relative_embedding_shift,
    probability_of_improvement,
    success_coverage,
    trustworthiness,
)


# --- success coverage ------------------------------------------------------------------------


def test_success_coverage_one_episode_per_goal() -> None:
    assert success_coverage(np.array([1, 0, 0, 1, 1])) == pytest.approx(3 / 5)


def test_success_coverage_averages_episodes_per_goal_then_goals() -> None:
    # per-goal rates (1, 1/2, 0) -> 1/2; a plain mean over goals of the first row would be 2/3
    successes = np.array([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    assert success_coverage(successes) == pytest.approx(0.5)
    assert success_coverage(np.ones((4, 7))) == 1.0
    assert success_coverage(np.zeros(9)) == 0.0


@pytest.mark.parametrize(
    ("successes", "match"),
    [
        (np.zeros((2, 2, 2)), "shape"),
        (np.zeros(0), "shape"),
        (np.array([0.0, 2.0]), r"\[0, 1\]"),
        (np.array([np.nan]), r"\[0, 1\]"),
    ],
)
def test_success_coverage_rejects_bad_input(successes: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        success_coverage(successes)


# --- trustworthiness -------------------------------------------------------------------------


def _trustworthiness_by_definition(x: np.ndarray, z: np.ndarray, k: int) -> float:
    """Venna & Kaski: 1 - 2/(nk(2n-3k-1)) Σ_i Σ_{j in U_k(i)} (r(i, j) - k), ranks r from 1."""
    n = len(x)
    dist_x = np.linalg.norm(x[:, None] - x[None], axis=-1)
    dist_z = np.linalg.norm(z[:, None] - z[None], axis=-1)
    np.fill_diagonal(dist_x, np.inf)
    np.fill_diagonal(dist_z, np.inf)
    penalty = 0.0
    for i in range(n):
        rank_x = np.empty(n, dtype=int)
        rank_x[np.argsort(dist_x[i], kind="stable")] = np.arange(1, n + 1)
        for j in np.argsort(dist_z[i], kind="stable")[:k]:
            penalty += max(rank_x[j] - k, 0)
    return 1.0 - 2.0 / (n * k * (2 * n - 3 * k - 1)) * penalty


def test_identity_and_isometric_embeddings_are_fully_trustworthy() -> None:
    rng = np.random.default_rng(0)
    states = rng.uniform(0, 5, size=(200, 2))
    assert trustworthiness(states, states) == pytest.approx(1.0)
    rotation = np.array([[0.0, -1.0], [1.0, 0.0]])
    assert trustworthiness(states, 3.0 * states @ rotation + 7.0) == pytest.approx(1.0)


def test_random_embedding_is_less_trustworthy() -> None:
    rng = np.random.default_rng(1)
    states = rng.uniform(0, 5, size=(200, 2))
    shuffled = states[rng.permutation(200)]  # neighbourhoods destroyed
    assert trustworthiness(states, shuffled) < 0.7


def test_trustworthiness_matches_definition_and_sklearn_on_images() -> None:
    rng = np.random.default_rng(2)
    frames = rng.integers(0, 256, size=(60, 8, 8, 3), dtype=np.uint8)
    latents = frames.reshape(60, -1)[:, :4].astype(np.float64) + rng.normal(0, 30.0, size=(60, 4))
    value = trustworthiness(frames, latents, n_neighbors=5)
    flat = frames.reshape(60, -1).astype(np.float64)
    assert value == pytest.approx(manifold.trustworthiness(flat, latents, n_neighbors=5))
    assert value == pytest.approx(_trustworthiness_by_definition(flat, latents, 5))
    assert 0.0 < value < 1.0


def test_trustworthiness_rejects_bad_input() -> None:
    x = np.zeros((10, 2))
    with pytest.raises(ValueError, match="same points"):
        trustworthiness(x, np.zeros((9, 2)))
    with pytest.raises(ValueError, match="n_neighbors"):
        trustworthiness(x, x, n_neighbors=5)
    with pytest.raises(ValueError, match="n_neighbors"):
        trustworthiness(x, x, n_neighbors=0)


# --- embedding shift -------------------------------------------------------------------------


def test_embedding_shift_of_a_translation_is_its_norm() -> None:
    rng = np.random.default_rng(3)
    mu = rng.normal(size=(50, 4))
    shift = np.array([3.0, 0.0, 4.0, 0.0])
    assert embedding_shift(mu, mu + shift) == pytest.approx(5.0)
    assert embedding_shift(mu, mu) == 0.0


def test_embedding_shift_is_mean_of_per_point_distances() -> None:
    previous = np.zeros((2, 2))
    current = np.array([[3.0, 4.0], [0.0, 1.0]])  # distances 5 and 1; RMS would give sqrt(13)
    assert embedding_shift(previous, current) == pytest.approx(3.0)


def test_relative_embedding_shift_is_in_units_of_the_current_spread() -> None:
    square = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])  # RMS distance 1 to its mean
    for scale in (1e-4, 1.0, 1e3):  # the same relative shift at any latent scale
        mu = 2 * scale * square
        assert relative_embedding_shift(mu, mu + [3 * scale, 4 * scale]) == pytest.approx(2.5)
    assert relative_embedding_shift(np.ones((3, 2)), np.zeros((3, 2))) == np.inf


def test_embedding_shift_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="same inputs"):
        embedding_shift(np.zeros((5, 2)), np.zeros((5, 3)))


# --- rliable aggregates ----------------------------------------------------------------------


def test_aggregates_have_closed_form_point_estimates() -> None:
    # 4 runs x 2 tasks
    scores = np.array([[0.1, 0.5], [0.2, 0.6], [0.3, 0.9], [0.4, 1.0]])
    result = aggregate_scores({"drag": scores}, reps=200)["drag"]
    assert set(result) == set(AGGREGATES)
    task_means = np.array([0.25, 0.75])
    assert result["mean"].point == pytest.approx(task_means.mean())
    assert result["median"].point == pytest.approx(np.median(task_means))
    # IQM: drop the lowest and highest quarter of the 8 scores, average the middle 4
    assert result["iqm"].point == pytest.approx(np.mean([0.3, 0.4, 0.5, 0.6]))
    # optimality gap at gamma=1: mean shortfall from 1
    assert result["optimality_gap"].point == pytest.approx(1.0 - scores.mean())
    for interval in result.values():
        assert interval.low <= interval.point <= interval.high


def test_constant_scores_have_degenerate_intervals() -> None:
    result = aggregate_scores({"rig": np.full((3, 1), 0.4)}, reps=100)["rig"]
    for name, expected in [("median", 0.4), ("iqm", 0.4), ("mean", 0.4), ("optimality_gap", 0.6)]:
        assert result[name] == Interval(pytest.approx(expected), pytest.approx(expected), pytest.approx(expected))


def test_point_estimates_are_rliable_metrics() -> None:
    rng = np.random.default_rng(4)
    scores = rng.uniform(0.0, 1.2, size=(6, 3))  # values above 1 exercise the optimality-gap clip
    ours = aggregate_scores({"drag": scores}, reps=10)["drag"]
    assert ours["median"].point == pytest.approx(rly_metrics.aggregate_median(scores))
    assert ours["iqm"].point == pytest.approx(rly_metrics.aggregate_iqm(scores))
    assert ours["mean"].point == pytest.approx(rly_metrics.aggregate_mean(scores))
    assert ours["optimality_gap"].point == pytest.approx(rly_metrics.aggregate_optimality_gap(scores))
    assert ours["optimality_gap"].point == pytest.approx(np.mean(1.0 - np.minimum(scores, 1.0)))


def test_single_task_interval_is_the_ordinary_bootstrap_of_the_mean() -> None:
    # with one task the stratified bootstrap resamples runs: compare with scipy's percentile bootstrap
    rng = np.random.default_rng(5)
    runs = rng.uniform(0.0, 1.0, size=40)
    ours = aggregate_scores({"rig": runs[:, None]}, reps=4000, confidence=0.9, seed=1)["rig"]["mean"]
    reference = scipy.stats.bootstrap(
        (runs,), np.mean, n_resamples=4000, confidence_level=0.9, method="percentile", rng=np.random.default_rng(2)
    ).confidence_interval
    assert ours.low == pytest.approx(reference.low, abs=0.01)
    assert ours.high == pytest.approx(reference.high, abs=0.01)
    # and with the normal approximation mean ± z σ/√n
    half_width = scipy.stats.norm.ppf(0.95) * runs.std(ddof=1) / np.sqrt(len(runs))
    assert ours.high - ours.low == pytest.approx(2 * half_width, rel=0.1)


def test_bootstrap_is_stratified_by_task() -> None:
    # task 0 always scores 0, task 1 always 1: resampling within tasks keeps the mean at exactly 1/2,
    # pooling runs across tasks would not
    scores = np.column_stack([np.zeros(5), np.ones(5)])
    mean = aggregate_scores({"skewfit": scores}, reps=300)["skewfit"]["mean"]
    assert (mean.low, mean.high) == (pytest.approx(0.5), pytest.approx(0.5))


def test_bootstrap_is_reproducible_and_separates_methods() -> None:
    rng = np.random.default_rng(6)
    scores = {"rig": rng.uniform(0.2, 0.5, size=(6, 3)), "drag": rng.uniform(0.5, 0.9, size=(6, 3))}
    first, second = aggregate_scores(scores, reps=300, seed=3), aggregate_scores(scores, reps=300, seed=3)
    assert first == second
    assert first["drag"]["iqm"].low > first["rig"]["iqm"].high


def test_intervals_agree_with_rliable_library() -> None:
    from rliable import library  # imports with pandas < 3 (setup.cfg: arch 7 breaks under pandas 3)

    rng = np.random.default_rng(7)
    scores = {"drag": rng.uniform(0.3, 0.9, size=(8, 2))}
    np.random.seed(0)  # rliable's stratified bootstrap draws from numpy's global RNG
    _, intervals = library.get_interval_estimates(scores, lambda x: np.array([rly_metrics.aggregate_mean(x)]), reps=4000)
    ours = aggregate_scores(scores, reps=4000)["drag"]["mean"]
    assert ours.low == pytest.approx(intervals["drag"][0, 0], abs=0.01)
    assert ours.high == pytest.approx(intervals["drag"][1, 0], abs=0.01)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scores": {}}, "at least one method"),
        ({"scores": {"rig": np.zeros(3)}}, "n_runs, n_tasks"),
        ({"scores": {"rig": np.zeros((2, 1))}, "reps": 0}, "reps"),
        ({"scores": {"rig": np.zeros((2, 1))}, "confidence": 95}, "confidence"),
    ],
)
def test_aggregate_scores_rejects_bad_input(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        aggregate_scores(**kwargs)


# --- probability of improvement --------------------------------------------------------------


def test_probability_of_improvement_counts_run_pairs_with_ties_as_half() -> None:
    # task 0: pairs (1 > 2: 0, 1 > 0: 1, 2 > 2: 1/2, 2 > 0: 1) -> 2.5 / 4; task 1: x always higher -> 1
    x = np.array([[1.0, 0.9], [2.0, 0.8]])
    y = np.array([[2.0, 0.1], [0.0, 0.2]])
    result = probability_of_improvement(x, y, reps=50)
    assert result.point == pytest.approx((2.5 / 4 + 1.0) / 2)
    assert probability_of_improvement(y, x, reps=50).point == pytest.approx(1.0 - result.point)
    assert result.low <= result.point <= result.high


def test_probability_of_improvement_separates_only_separated_methods() -> None:
    rng = np.random.default_rng(8)
    better, worse = rng.uniform(0.5, 0.9, size=(5, 2)), rng.uniform(0.1, 0.45, size=(5, 2))
    assert probability_of_improvement(better, worse, reps=500) == Interval(1.0, 1.0, 1.0)
    same = probability_of_improvement(rng.uniform(0.0, 1.0, size=(10, 2)), rng.uniform(0.0, 1.0, size=(10, 2)), reps=500)
    assert same.low < 0.5 < same.high


def test_probability_of_improvement_interval_agrees_with_rliable_library() -> None:
    from rliable import library

    rng = np.random.default_rng(9)
    x, y = rng.uniform(0.3, 0.9, size=(6, 2)), rng.uniform(0.2, 0.8, size=(6, 2))
    np.random.seed(0)
    point, intervals = library.get_interval_estimates({"x,y": (x, y)}, rly_metrics.probability_of_improvement, reps=4000)
    ours = probability_of_improvement(x, y, reps=4000)
    assert ours.point == pytest.approx(point["x,y"])
    assert ours.low == pytest.approx(intervals["x,y"][0], abs=0.03)
    assert ours.high == pytest.approx(intervals["x,y"][1], abs=0.03)


def test_probability_of_improvement_needs_the_same_tasks() -> None:
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement(np.zeros((3, 2)), np.zeros((3, 1)))


def _brute_force_p(tasks_x: list[np.ndarray], tasks_y: list[np.ndarray]) -> float:
    import itertools

    observed = sum(x.mean() - y.mean() for x, y in zip(tasks_x, tasks_y))
    per_task = []
    for x, y in zip(tasks_x, tasks_y):
        pooled = np.concatenate([x, y])
        per_task.append(
            [
                pooled[list(c)].mean() - np.delete(pooled, list(c)).mean()
                for c in itertools.combinations(range(len(pooled)), len(x))
            ]
        )
    sums = [sum(combo) for combo in itertools.product(*per_task)]
    return float(np.mean(np.array(sums) >= observed - 1e-12))


def test_permutation_test_is_exact_and_falls_back_to_sampling(monkeypatch: pytest.MonkeyPatch) -> None:
    from sb3_drag import metrics

    rng = np.random.default_rng(3)
    tasks_x = [rng.normal(0.5, 0.1, 4), rng.normal(0.4, 0.1, 3), rng.normal(0.3, 0.1, 2)]
    tasks_y = [rng.normal(0.4, 0.1, 4), rng.normal(0.4, 0.1, 2), rng.normal(0.3, 0.1, 3)]
    exact = metrics.permutation_test(tasks_x, tasks_y)
    assert exact.exact and exact.n_permutations == 70 * 10 * 10
    assert exact.p_value == pytest.approx(_brute_force_p(tasks_x, tasks_y))
    # ties count as "at least as large": identical groups give p = 1
    assert metrics.permutation_test([np.ones(3)], [np.ones(3)]).p_value == 1.0
    monkeypatch.setattr(metrics, "MAX_EXACT_HALF", 1)
    sampled = metrics.permutation_test(tasks_x, tasks_y, n_samples=100_000)
    assert not sampled.exact and sampled.p_value == pytest.approx(exact.p_value, abs=0.01)
    with pytest.raises(ValueError, match="same >= 1 tasks"):
        metrics.permutation_test(tasks_x, tasks_y[:2])


def test_task_probability_of_improvement_is_the_mean_over_tasks_of_their_own_runs() -> None:
    from sb3_drag import metrics

    x, y = [np.array([0.9, 0.8, 0.7, 0.6]), np.array([0.1, 0.2])], [np.array([0.5, 0.5]), np.array([0.3, 0.15, 0.4])]
    # maze 1: every x beats every y (1.0); maze 2: of the 6 pairs only 0.2 > 0.15 wins, no tie: 1 / 6
    result = metrics.task_probability_of_improvement(x, y, reps=200)
    assert result.point == pytest.approx((1.0 + 1 / 6) / 2)
    assert result.low <= result.point <= result.high
    square = metrics.probability_of_improvement(
        np.array([[0.9, 0.1], [0.8, 0.2]]), np.array([[0.5, 0.3], [0.5, 0.15]]), reps=200
    )
    assert square.point == pytest.approx(
        metrics.task_probability_of_improvement(
            [np.array([0.9, 0.8]), np.array([0.1, 0.2])], [np.array([0.5, 0.5]), np.array([0.3, 0.15])], reps=200
        ).point
    )


def test_task_mean_difference_weighs_each_task_alike_whatever_its_runs() -> None:
    from sb3_drag import metrics

    x, y = [np.array([0.9, 0.8, 0.7, 0.6]), np.array([0.1, 0.2])], [np.array([0.5, 0.5]), np.array([0.3, 0.15, 0.4])]
    result = metrics.task_mean_difference(x, y, reps=200)
    assert result.point == pytest.approx(((0.75 - 0.5) + (0.15 - 0.85 / 3)) / 2)
    assert result.low <= result.point <= result.high
    # the permutation test's statistic is the number of tasks times this gap
    assert metrics.task_mean_difference([np.array([0.4])], [np.array([0.1])], reps=50) == pytest.approx((0.3, 0.3, 0.3))
    with pytest.raises(ValueError, match="same >= 1 tasks"):
        metrics.task_mean_difference(x, y[:1])

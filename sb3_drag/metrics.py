"""Evaluation metrics of the paper: success coverage, trustworthiness, embedding shift, rliable statistics.

All functions take plain numpy arrays, so they work on anything a run saved to disk
(``evaluations.npz``) as well as inside a callback.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

#: the four rliable aggregates of paper Fig. 3 (bottom), in the paper's order
AGGREGATES: tuple[str, ...] = ("median", "iqm", "mean", "optimality_gap")


class Interval(NamedTuple):
    """A point estimate with its stratified-bootstrap confidence interval."""

    point: float
    low: float
    high: float


def success_coverage(successes: np.ndarray) -> float:
    """Success coverage: the mean over test goals of the per-goal success rate.

    Paper: §4 (SC(π) = 1/|Ĝ| Σ_g E_τ[max_t 1[‖s_t − g‖ < δ]]), notes §6.1.

    :param successes: per-goal outcomes in [0, 1], shape (K,) for one episode per goal or
        (n_episodes, K) for several episodes per goal; the last axis indexes the K goals
    :return: success coverage in [0, 1]
    """
    successes = np.asarray(successes, dtype=np.float64)
    if successes.ndim not in (1, 2) or successes.shape[-1] == 0:
        raise ValueError(f"successes must have shape (K,) or (n_episodes, K) with K >= 1 goals, got shape {successes.shape}")
    if np.any(~np.isfinite(successes)) or successes.min() < 0.0 or successes.max() > 1.0:
        raise ValueError(
            f"successes must lie in [0, 1] (per-goal 0/1 outcomes or rates), got values in "
            f"[{successes.min()}, {successes.max()}]"
        )
    per_goal = successes.reshape(-1, successes.shape[-1]).mean(axis=0)  # E_τ[...] per goal g
    return float(per_goal.mean())  # 1/|Ĝ| Σ_g


def coverage_standard_error(coverage: float, n_goals: int) -> float:
    """Binomial standard error sqrt(p (1 − p) / K) of one evaluation's success coverage p over K goals.

    >>> round(coverage_standard_error(0.25, 48), 4)
    0.0625
    """
    if n_goals < 1 or not 0.0 <= coverage <= 1.0:
        raise ValueError(f"coverage must be in [0, 1] and n_goals >= 1, got {coverage} and {n_goals}")
    return float(np.sqrt(coverage * (1.0 - coverage) / n_goals))


def _as_matrix(name: str, array: np.ndarray) -> np.ndarray:
    """Flatten every axis after the first (states, latents or images) into a float64 matrix."""
    array = np.asarray(array)
    if array.ndim < 1 or array.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty batch (n, ...), got shape {array.shape}")
    return array.reshape(array.shape[0], -1).astype(np.float64)


def trustworthiness(inputs: np.ndarray, latents: np.ndarray, n_neighbors: int = 5) -> float:
    """Trustworthiness of the embedding ``inputs -> latents`` (Venna & Kaski 2001).

    Paper: D.2 (k = 5 neighbours on the 1K evaluation states; Table 4). Delegates to
    :func:`sklearn.manifold.trustworthiness`. The paper's "input space" is ambiguous, so
    report both the true states and the flattened pixels as ``inputs``.

    :param inputs: the original points, (n, ...): true states (n, state_dim) or frames
        (n, H, W, 3); every axis after the first is flattened
    :param latents: their encodings, (n, d)
    :param n_neighbors: k, the neighbourhood size; must be below n / 2
    :return: trustworthiness in [0, 1]; 1 when every latent neighbourhood is an input neighbourhood
    """
    x = _as_matrix("inputs", inputs)
    z = _as_matrix("latents", latents)
    if x.shape[0] != z.shape[0]:
        raise ValueError(f"inputs and latents must hold the same points, got {x.shape[0]} inputs and {z.shape[0]} latents")
    if not isinstance(n_neighbors, (int, np.integer)) or not 1 <= n_neighbors < x.shape[0] / 2:
        raise ValueError(
            f"n_neighbors must be an integer in [1, n/2) = [1, {x.shape[0] / 2}) for n={x.shape[0]} points, "
            f"got {n_neighbors!r}; pass more points or a smaller n_neighbors"
        )
    from sklearn import manifold  # imported on first use: scikit-learn takes seconds to import, before the start line

    return float(manifold.trustworthiness(x, z, n_neighbors=int(n_neighbors)))


def embedding_shift(previous: np.ndarray, current: np.ndarray) -> float:
    """Mean L2 distance between two encodings of the same inputs.

    Paper: D.1, d = 1/n Σ_i ‖μ_φ_{t+1}(x_i) − μ_φ_t(x_i)‖ (Fig. 11), between consecutive
    representation phases on the evaluation states.

    :param previous: encodings by the earlier encoder, (n, d)
    :param current: encodings of the same n inputs by the later encoder, (n, d)
    :return: d >= 0
    """
    mu_t = _as_matrix("previous", previous)
    mu_t1 = _as_matrix("current", current)
    if mu_t.shape != mu_t1.shape:
        raise ValueError(
            f"previous and current must encode the same inputs in the same latent space, got shapes "
            f"{mu_t.shape} and {mu_t1.shape}"
        )
    return float(np.linalg.norm(mu_t1 - mu_t, axis=1).mean())


def relative_embedding_shift(previous: np.ndarray, current: np.ndarray) -> float:
    """:func:`embedding_shift` in units of the current encodings' spread (their RMS distance to their mean).

    The raw shift is in latent units, whose scale changes from run to run and phase to phase (an
    undertrained VAE squeezes every frame into ~0.01 units); 1 means the encodings moved, on
    average, as far as they spread.

    :param previous: encodings by the earlier encoder, (n, d)
    :param current: encodings of the same n inputs by the later encoder, (n, d)
    :return: >= 0; inf when the current encodings do not spread at all
    """
    shift = embedding_shift(previous, current)
    mu = _as_matrix("current", current)
    spread = float(np.sqrt(((mu - mu.mean(axis=0)) ** 2).sum(axis=1).mean()))
    return shift / spread if spread > 0 else math.inf


def _aggregates(scores: np.ndarray) -> np.ndarray:
    """The :data:`AGGREGATES` of one (n_runs, n_tasks) score matrix, by ``rliable.metrics``."""
    from rliable import metrics  # rliable is the ``plots`` extra, imported on use

    return np.array(
        [
            metrics.aggregate_median(scores),
            metrics.aggregate_iqm(scores),
            metrics.aggregate_mean(scores),
            metrics.aggregate_optimality_gap(scores, gamma=1.0),  # γ = 1: full coverage
        ]
    )


def _score_matrix(name: str, value: np.ndarray) -> np.ndarray:
    matrix = np.asarray(value, dtype=np.float64)
    if matrix.ndim != 2 or 0 in matrix.shape:
        raise ValueError(
            f"{name} must have shape (n_runs, n_tasks) with both >= 1, got shape {matrix.shape}; "
            f"use scores[:, None] for a single task"
        )
    return matrix


def _check_bootstrap(reps: int, confidence: float) -> None:
    try:
        import rliable  # noqa: F401
    except ImportError as e:
        raise ImportError("the rliable statistics need rliable: pip install 'sb3_drag[plots]'") from e
    if not isinstance(reps, (int, np.integer)) or reps < 1:
        raise ValueError(f"reps must be a positive integer number of bootstrap replications, got {reps!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), e.g. 0.95, got {confidence!r}")


def _stratified_bootstrap(
    statistic: Callable[..., np.ndarray],
    matrices: Sequence[np.ndarray],
    reps: int,
    confidence: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Point estimate and percentile interval of ``statistic(*matrices)``, rliable's stratified bootstrap.

    Every matrix is resampled on its own, and within it every (run, task) cell draws a run of the
    same task, with replacement (Agarwal et al. 2021, §A.2).

    :return: point, low, high (arrays shaped like the statistic)
    """
    boot = []
    for _ in range(int(reps)):
        resampled = []
        for matrix in matrices:
            n_runs, n_tasks = matrix.shape
            resampled.append(matrix[rng.integers(0, n_runs, size=(n_runs, n_tasks)), np.arange(n_tasks)])
        boot.append(statistic(*resampled))
    low, high = np.percentile(np.stack(boot), [50.0 * (1.0 - confidence), 50.0 * (1.0 + confidence)], axis=0)
    return np.asarray(statistic(*matrices)), low, high


def aggregate_scores(
    scores: dict[str, np.ndarray],
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int | None = 0,
) -> dict[str, dict[str, Interval]]:
    """rliable's median, IQM, mean and optimality gap with stratified-bootstrap confidence intervals.

    Paper: Fig. 3 bottom (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical Precipice").
    The aggregates are ``rliable.metrics``' (optimality gap at γ = 1, i.e. full coverage). The
    intervals are rliable's default: percentile intervals of a stratified bootstrap that resamples
    runs with replacement within each task. The bootstrap is done here rather than by
    ``rliable.library.get_interval_estimates`` because that function breaks with the current
    ``arch`` releases (arch >= 8 rejects its ``random_state`` keyword; arch 7 fails to import under
    pandas 3) and because it draws from numpy's global RNG, so ``seed`` could not make it reproducible.

    :param scores: method name -> scores of shape (n_runs, n_tasks), e.g. final success coverage
        per seed (rows) and environment (columns)
    :param reps: number of bootstrap replications
    :param confidence: coverage of the confidence intervals, in (0, 1)
    :param seed: seed of the bootstrap; ``None`` for a fresh draw
    :return: method -> aggregate name (:data:`AGGREGATES`) -> :class:`Interval`
    """
    if not scores:
        raise ValueError("scores must map at least one method name to a (n_runs, n_tasks) array, got {}")
    matrices = {method: _score_matrix(f"scores[{method!r}]", value) for method, value in scores.items()}
    _check_bootstrap(reps, confidence)
    rng = np.random.default_rng(seed)
    result: dict[str, dict[str, Interval]] = {}
    for method, matrix in matrices.items():
        point, low, high = _stratified_bootstrap(_aggregates, [matrix], reps, confidence, rng)
        result[method] = {name: Interval(float(point[i]), float(low[i]), float(high[i])) for i, name in enumerate(AGGREGATES)}
    return result


def probability_of_improvement(
    scores_x: np.ndarray,
    scores_y: np.ndarray,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int | None = 0,
) -> Interval:
    """P(X > Y): the chance that a run of X beats a run of Y on a task, averaged over tasks.

    Agarwal et al. 2021 (§4.3): per task the Mann-Whitney U statistic over n_x · n_y run pairs
    (ties count 1/2), then the mean over tasks (``rliable.metrics.probability_of_improvement``).
    The interval resamples the runs of X and of Y, each within each task (stratified bootstrap).
    A lower bound above 0.5 says X improves on Y.

    :param scores_x: X's scores (n_runs_x, n_tasks)
    :param scores_y: Y's scores (n_runs_y, n_tasks), the same tasks in the same order
    :param reps: number of bootstrap replications
    :param confidence: coverage of the confidence interval, in (0, 1)
    :param seed: seed of the bootstrap; ``None`` for a fresh draw
    :return: the point estimate with its interval
    """
    x, y = _score_matrix("scores_x", scores_x), _score_matrix("scores_y", scores_y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"scores_x and scores_y must hold the same tasks, got {x.shape[1]} and {y.shape[1]} columns")
    return task_probability_of_improvement(list(x.T), list(y.T), reps, confidence, seed)


def task_probability_of_improvement(
    tasks_x: Sequence[np.ndarray],
    tasks_y: Sequence[np.ndarray],
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int | None = 0,
) -> Interval:
    """:func:`probability_of_improvement` with each task's own number of runs (6 seeds on one maze, 3 on another).

    Per task ``rliable.metrics.probability_of_improvement`` of its runs, then the mean over tasks;
    the stratified bootstrap resamples each task's runs of X and of Y on their own.

    :param tasks_x: per task, X's scores (n_x_j,)
    :param tasks_y: per task, Y's scores (n_y_j,), the same tasks in the same order
    """
    from rliable import metrics

    return _task_interval(metrics.probability_of_improvement, tasks_x, tasks_y, reps, confidence, seed)


def task_mean_difference(
    tasks_x: Sequence[np.ndarray],
    tasks_y: Sequence[np.ndarray],
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int | None = 0,
) -> Interval:
    """The mean gap 1/J Σ_j (mean X_j − mean Y_j) over J tasks, each task weighted alike, with its CI.

    :func:`permutation_test` tests J times this statistic; the interval is the stratified bootstrap
    of :func:`task_probability_of_improvement` (each task's runs of X and of Y resampled on their own).

    :param tasks_x: per task, X's scores (n_x_j,)
    :param tasks_y: per task, Y's scores (n_y_j,), the same tasks in the same order
    """
    return _task_interval(lambda x, y: x.mean() - y.mean(), tasks_x, tasks_y, reps, confidence, seed)


def _task_interval(
    per_task: Callable[[np.ndarray, np.ndarray], Any],
    tasks_x: Sequence[np.ndarray],
    tasks_y: Sequence[np.ndarray],
    reps: int,
    confidence: float,
    seed: int | None,
) -> Interval:
    """The mean over tasks of ``per_task(X_j, Y_j)``, with the stratified-bootstrap CI (each task's runs of X and Y on their own)."""
    if len(tasks_x) != len(tasks_y) or not tasks_x:
        raise ValueError(f"tasks_x and tasks_y must hold the same >= 1 tasks, got {len(tasks_x)} and {len(tasks_y)}")
    columns = [_score_matrix("a task's scores", np.reshape(t, (-1, 1))) for t in [*tasks_x, *tasks_y]]
    _check_bootstrap(reps, confidence)
    n = len(tasks_x)

    def mean_over_tasks(*matrices: np.ndarray) -> np.ndarray:
        return np.mean([per_task(matrices[j], matrices[n + j]) for j in range(n)])

    point, low, high = _stratified_bootstrap(mean_over_tasks, columns, reps, confidence, np.random.default_rng(seed))
    return Interval(float(point), float(low), float(high))


class PermutationTest(NamedTuple):
    """A one-sided permutation test: its p-value, whether it was exact, and the relabellings it counted."""

    p_value: float
    exact: bool
    n_permutations: int


#: relabellings of the larger half of the strata above which :func:`permutation_test` samples
MAX_EXACT_HALF = 5_000_000


def _stratum_statistics(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """mean(X) − mean(Y) of one stratum under every relabelling of its pooled runs into sizes |X|, |Y|."""
    pooled = np.concatenate([x, y])
    picks = np.array(list(itertools.combinations(range(len(pooled)), len(x))), dtype=np.int64)
    sum_x = pooled[picks].sum(axis=1)
    return sum_x / len(x) - (pooled.sum() - sum_x) / len(y)


def permutation_test(
    tasks_x: Sequence[np.ndarray], tasks_y: Sequence[np.ndarray], n_samples: int = 200_000, seed: int = 0
) -> PermutationTest:
    """One-sided stratified permutation test of X > Y: statistic Σ_j (mean X_j − mean Y_j) over tasks j.

    Under H0 (the method does not matter) the runs of each task are exchangeable between X and Y,
    so every relabelling within each task is as likely. The p-value is the share of relabellings
    whose statistic is at least the observed one. It is exact (meet in the middle: the strata
    split in two halves whose sums are enumerated and counted with a sorted search) while each
    half has at most :data:`MAX_EXACT_HALF` relabellings, else estimated from ``n_samples``
    random relabellings (the observed one counted in, so p > 0).

    :param tasks_x: per task, X's scores (n_x_j,)
    :param tasks_y: per task, Y's scores (n_y_j,), the same tasks in the same order
    :param n_samples: random relabellings when the exact count is too large
    :param seed: seed of those
    """
    if len(tasks_x) != len(tasks_y) or not tasks_x:
        raise ValueError(f"tasks_x and tasks_y must hold the same >= 1 tasks, got {len(tasks_x)} and {len(tasks_y)}")
    xs = [np.asarray(t, dtype=np.float64).ravel() for t in tasks_x]
    ys = [np.asarray(t, dtype=np.float64).ravel() for t in tasks_y]
    if any(len(t) == 0 for t in (*xs, *ys)):
        raise ValueError("every task needs at least one run of X and one of Y")
    observed = sum(x.mean() - y.mean() for x, y in zip(xs, ys))
    tolerance = 1e-12 * max(1.0, abs(observed))
    sizes = [math.comb(len(x) + len(y), len(x)) for x, y in zip(xs, ys)]
    order = np.argsort(sizes)[::-1]
    halves: list[list[int]] = [[], []]
    products = [1, 1]
    for j in order:  # largest strata first, each into the half with fewer relabellings
        k = int(np.argmin(products))
        halves[k].append(int(j))
        products[k] *= sizes[j]
    if max(products) <= MAX_EXACT_HALF:
        sums = []
        for half in halves:
            total = np.zeros(1)
            for j in half:
                total = np.add.outer(total, _stratum_statistics(xs[j], ys[j])).ravel()
            sums.append(np.sort(total))
        a, b = sums
        at_least = len(b) - np.searchsorted(b, observed - a - tolerance, side="left")
        return PermutationTest(float(at_least.sum() / (len(a) * len(b))), True, len(a) * len(b))
    rng = np.random.default_rng(seed)
    statistic = np.zeros(n_samples)
    for x, y in zip(xs, ys):
        pooled = np.concatenate([x, y])
        shuffled = pooled[np.argsort(rng.random((n_samples, len(pooled))), axis=1)]
        statistic += shuffled[:, : len(x)].mean(axis=1) - shuffled[:, len(x) :].mean(axis=1)
    count = int((statistic >= observed - tolerance).sum())
    return PermutationTest((count + 1) / (n_samples + 1), False, n_samples)

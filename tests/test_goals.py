"""Goal-selection strategies of §4.2: MEGA, LGE, GOID, SVGG, and their models."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import stats
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation, RepresentationCallback, RepresentationSchedule
from sb3_drag.goals import (
    GOAL_STRATEGIES,
    GoidGoalStrategy,
    LatentDensity,
    LgeGoalStrategy,
    MegaGoalStrategy,
    PriorGoalStrategy,
    SuccessPredictor,
    SvggGoalStrategy,
    make_goal_strategy,
)
from sb3_drag.goals.predictor import balance_classes
from sb3_drag.goals.strategies import CandidateGoalStrategy, PredictorGoalStrategy, beta_pdf, sample_rows

H = 0.1  # the paper's KDE bandwidth


def fix_candidates(strategy: CandidateGoalStrategy, candidates: np.ndarray) -> None:
    """Make every episode see the same candidate set, in the same order."""
    candidates = np.asarray(candidates, dtype=np.float32)
    strategy.sample_prior = lambda n: np.tile(candidates, (n // len(candidates), 1))  # type: ignore[method-assign]


def gaussian_sampler(mean: np.ndarray, std: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    return lambda n: (mean + std * rng.standard_normal((n, len(mean)))).astype(np.float32)


def point_mass_sampler(point: np.ndarray):
    """All codes at one point: the KDE is then exactly N(point, H² I)."""
    return lambda n: np.tile(np.asarray(point, np.float32), (n, 1))


def make_known_predictor(strategy: PredictorGoalStrategy) -> None:
    """Set the (64, 64) ReLU MLP so that D(z_s, z_g) = sigmoid(z_g[0]) exactly, and mark it trained."""
    d = strategy.latent_dim
    first, second, last = strategy.predictor.net[0], strategy.predictor.net[2], strategy.predictor.net[4]
    with torch.no_grad():
        for layer in (first, second, last):
            layer.weight.zero_()
            layer.bias.zero_()
        first.weight[0, d], first.weight[1, d] = 1.0, -1.0  # relu(g0), relu(-g0)
        second.weight[0, 0], second.weight[1, 1] = 1.0, 1.0
        last.weight[0, 0], last.weight[0, 1] = 1.0, -1.0  # relu(g0) - relu(-g0) = g0
    strategy.predictor.trained = True


def logit(p: float) -> float:
    return math.log(p / (1 - p))


def chosen_indices(goals: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Which candidate each goal is (goals are exact copies of candidates)."""
    matches = (goals[:, None, :] == np.asarray(candidates, np.float32)[None]).all(axis=2)
    assert (matches.sum(axis=1) == 1).all(), "every goal must be exactly one of the candidates"
    return matches.argmax(axis=1)


def frequencies_match(indices: np.ndarray, probs: np.ndarray) -> bool:
    """Chi-square goodness of fit of the chosen indices to ``probs`` (p-value > 1e-3)."""
    counts = np.bincount(indices, minlength=len(probs))
    support = probs > 0
    if counts[~support].any():
        return False
    expected = probs[support] / probs[support].sum() * len(indices)
    return stats.chisquare(counts[support], expected).pvalue > 1e-3


# ---------------------------------------------------------------- density model


def test_kde_of_a_point_mass_is_the_gaussian_kernel():
    density = LatentDensity(bandwidth=H, n_fit_samples=50)
    mu = np.array([0.3, -0.2, 0.1], np.float32)
    assert density.maybe_refit(point_mass_sampler(mu), num_timesteps=0)
    z = np.random.default_rng(0).normal(scale=0.2, size=(4, 5, 3))
    expected = -((z - mu) ** 2).sum(-1) / (2 * H**2) - 1.5 * math.log(2 * math.pi * H**2)
    np.testing.assert_allclose(density.log_density(z), expected, rtol=1e-5)


def test_kde_refit_schedule_counts_agent_steps():
    calls: list[int] = []

    def sampler(n: int) -> np.ndarray:
        calls.append(n)
        return np.zeros((n, 2), np.float32)

    density = LatentDensity(n_fit_samples=123, refit_interval=100)
    assert [density.maybe_refit(sampler, t) for t in (0, 50, 99, 100, 150, 200)] == [True, False, False, True, False, True]
    assert calls == [123, 123, 123]
    assert density.fitted_at == 200


def test_kde_is_not_fitted_while_the_buffer_is_empty():
    density = LatentDensity()
    assert not density.maybe_refit(lambda n: np.zeros((0, 2), np.float32), 10)
    assert not density.fitted


# ---------------------------------------------------------------- MEGA


def test_mega_picks_the_lowest_density_candidate_of_a_bimodal_distribution():
    # Codes from two Gaussians at (±2, 0): the origin is the density trough, although it
    # is the candidate closest to the mean. Rarest first: origin, then (1, 0), then the modes.
    mega = MegaGoalStrategy(n_candidates=4)
    mega.setup(2, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    mega.attach_latent_sampler(
        lambda n: (np.array([2.0, 0.0]) * rng.choice([-1, 1], size=(n, 1)) + 0.5 * rng.standard_normal((n, 2))).astype(
            np.float32
        )
    )
    candidates = np.array([[2.0, 0.0], [1.0, 0.0], [0.0, 0.0], [-2.0, 0.0]])
    fix_candidates(mega, candidates)
    goals = mega.sample_goals(np.zeros((5, 2), np.float32))
    np.testing.assert_array_equal(goals, np.zeros((5, 2)))


def test_mega_picks_the_farthest_candidate_of_a_gaussian_and_logs_its_log_density():
    mega = MegaGoalStrategy(n_candidates=100)
    mega.setup(3, np.random.default_rng(0))
    mega.attach_latent_sampler(point_mass_sampler(np.zeros(3)))
    goals = []
    for t in range(5):
        mega.on_step(t)
        goals.append(mega.sample_goals(np.zeros((1, 3), np.float32))[0])
    # Among 100 N(0, I) draws the farthest from 0 has norm ~2.5+; a uniform pick has ~1.6.
    assert min(np.linalg.norm(g) for g in goals) > 2.0
    expected = -(goals[-1] ** 2).sum() / (2 * H**2) - 1.5 * math.log(2 * math.pi * H**2)
    assert mega.on_step(5)["goals/log_density"] == pytest.approx(expected, rel=1e-5)


def test_every_strategy_is_uniform_before_any_model_is_fitted():
    candidates = np.arange(10, dtype=np.float32)[:, None] * np.ones((1, 2), np.float32)
    for name in ("mega", "lge", "goid", "svgg"):
        strategy = make_goal_strategy(name, n_candidates=10)
        strategy.setup(2, np.random.default_rng(0))
        if name == "mega":  # a sampler that has nothing yet must not break it
            strategy.attach_latent_sampler(lambda n: np.zeros((0, 2), np.float32))
        fix_candidates(strategy, candidates)
        goals = strategy.sample_goals(np.zeros((5000, 2), np.float32))
        assert frequencies_match(chosen_indices(goals, candidates), np.full(10, 0.1)), name
        assert strategy.on_step(1) == {}, name


# ---------------------------------------------------------------- LGE


@pytest.mark.parametrize("p", [0.1, 0.3])
def test_lge_choice_frequencies_over_ranks_follow_the_geometric_law(p):
    n_candidates = 10
    lge = LgeGoalStrategy(p=p, n_candidates=n_candidates)
    lge.setup(2, np.random.default_rng(0))
    lge.attach_latent_sampler(point_mass_sampler(np.zeros(2)))  # log-density falls with the norm
    radii = np.random.default_rng(1).permutation(np.linspace(0.05, 0.5, n_candidates))
    candidates = np.stack([radii, np.zeros(n_candidates)], axis=1)
    fix_candidates(lge, candidates)
    goals = lge.sample_goals(np.zeros((20_000, 2), np.float32))
    rank = np.argsort(np.argsort(-radii))  # rank 1 (index 0) = farthest = rarest
    ranks_chosen = rank[chosen_indices(goals, candidates)]
    geometric = (1 - p) ** np.arange(n_candidates) * p
    assert frequencies_match(ranks_chosen, geometric)
    assert not frequencies_match(ranks_chosen, geometric[::-1])  # the test can tell the rank order


def test_lge_with_p_one_is_mega():
    lge, mega = LgeGoalStrategy(p=1.0), MegaGoalStrategy()
    for strategy in (lge, mega):
        strategy.setup(3, np.random.default_rng(7))
        strategy.attach_latent_sampler(gaussian_sampler(np.zeros(3), 0.5))
    starts = np.zeros((8, 3), np.float32)
    np.testing.assert_array_equal(lge.sample_goals(starts), mega.sample_goals(starts))


# ---------------------------------------------------------------- GOID and SVGG


def known_d_strategy(
    cls: type[PredictorGoalStrategy], d_values: list[float], **kwargs
) -> tuple[PredictorGoalStrategy, np.ndarray]:
    strategy = cls(n_candidates=len(d_values), **kwargs)
    strategy.setup(2, np.random.default_rng(0))
    make_known_predictor(strategy)
    candidates = np.array([[logit(d), 0.0] for d in d_values])
    fix_candidates(strategy, candidates)
    return strategy, candidates


def test_known_predictor_helper_gives_sigmoid_of_the_first_goal_coordinate():
    strategy, candidates = known_d_strategy(GoidGoalStrategy, [0.1, 0.5, 0.8])
    d = strategy.predictor.predict(np.ones((3, 2), np.float32), candidates.astype(np.float32))
    np.testing.assert_allclose(d, [0.1, 0.5, 0.8], rtol=1e-5)


def test_goid_keeps_only_candidates_inside_the_band_uniformly():
    d_values = [0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.95]
    goid, candidates = known_d_strategy(GoidGoalStrategy, d_values)
    goals = goid.sample_goals(np.zeros((6000, 2), np.float32))
    inside = np.array([0, 0, 1, 1, 1, 0, 0], float)
    assert frequencies_match(chosen_indices(goals, candidates), inside / inside.sum())
    stats_ = goid.on_step(1)
    assert 0.3 < stats_["goals/predicted_success"] < 0.7
    assert stats_["goals/in_band_fraction"] == pytest.approx(3 / 7)


def test_goid_band_is_strict_and_respects_custom_bounds():
    goid = GoidGoalStrategy(p_min=0.2, p_max=0.6)
    probs = goid.choice_probabilities(np.array([[0.1, 0.2, 0.25, 0.59, 0.6, 0.9]]))
    np.testing.assert_array_equal(probs, [[0, 0, 1, 1, 0, 0]])


def test_goid_falls_back_to_uniform_when_no_candidate_qualifies():
    d_values = [0.01, 0.1, 0.25, 0.75, 0.9, 0.99]
    goid, candidates = known_d_strategy(GoidGoalStrategy, d_values)
    goals = goid.sample_goals(np.zeros((6000, 2), np.float32))
    assert frequencies_match(chosen_indices(goals, candidates), np.full(6, 1 / 6))
    assert goid.on_step(1)["goals/in_band_fraction"] == 0.0


def test_beta_pdf_closed_forms():
    x = np.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(beta_pdf(x, 2.0, 2.0), 6 * x * (1 - x), atol=1e-12)
    np.testing.assert_allclose(beta_pdf(x, 1.0, 1.0), np.ones_like(x))
    np.testing.assert_allclose(beta_pdf(x, 3.0, 1.5), stats.beta.pdf(x, 3.0, 1.5), rtol=1e-10)


@pytest.mark.parametrize("temperature", [1.0, 3.0])
def test_svgg_weights_peak_at_half_and_follow_exp_of_the_beta_density(temperature):
    svgg = SvggGoalStrategy(temperature=temperature)
    d = np.linspace(0.0, 1.0, 101)
    weights = svgg.choice_probabilities(d[None])[0]
    assert d[weights.argmax()] == pytest.approx(0.5)
    np.testing.assert_allclose(weights, weights[::-1], rtol=1e-12)  # Beta(2, 2) is symmetric
    assert weights[50] / weights[0] == pytest.approx(math.exp(temperature * 1.5))  # f(1/2) = 1.5, f(0) = 0
    assert weights[25] / weights[0] == pytest.approx(math.exp(temperature * 6 * 0.25 * 0.75))


def test_svgg_choice_frequencies_follow_the_criterion():
    d_values = [0.05, 0.3, 0.5, 0.9]
    svgg, candidates = known_d_strategy(SvggGoalStrategy, d_values, temperature=2.0)
    goals = svgg.sample_goals(np.zeros((8000, 2), np.float32))
    expected = np.exp(2.0 * 6 * np.array(d_values) * (1 - np.array(d_values)))
    assert frequencies_match(chosen_indices(goals, candidates), expected / expected.sum())
    assert np.isclose(svgg.on_step(1)["goals/predicted_success"], d_values, rtol=1e-5).any()


# ---------------------------------------------------------------- success predictor


def test_balance_classes_oversamples_the_minority():
    labels = np.array([True] * 3 + [False] * 10)
    idx = balance_classes(labels, np.random.default_rng(0))
    assert labels[idx].sum() == 10 and (~labels[idx]).sum() == 10
    assert set(idx) == set(range(13))  # every episode kept
    extra = np.bincount(idx, minlength=13) - 1
    assert extra[3:].sum() == 0 and extra[:3].sum() == 7  # only minority indices repeated


def test_balance_classes_leaves_a_single_class_as_is():
    np.testing.assert_array_equal(balance_classes(np.zeros(5, bool), np.random.default_rng(0)), np.arange(5))


def make_predictor(seed: int = 0, **kwargs) -> SuccessPredictor:
    predictor = SuccessPredictor(**kwargs)
    predictor.setup(2, np.random.default_rng(seed))
    return predictor


def test_predictor_learns_a_separable_toy_problem():
    # Success iff the goal lies to the right of the start.
    rng = np.random.default_rng(0)
    predictor = make_predictor()

    def episodes(n):
        starts, goals = rng.standard_normal((n, 2)), rng.standard_normal((n, 2))
        return starts, goals, goals[:, 0] > starts[:, 0]

    for start, goal, success in zip(*episodes(500)):
        predictor.add_episode(start, goal, success)
    for _ in range(10):
        predictor.train()
    starts, goals, successes = episodes(2000)
    accuracy = ((predictor.predict(starts.astype(np.float32), goals.astype(np.float32)) > 0.5) == successes).mean()
    assert accuracy > 0.9


def test_predictor_training_is_balanced():
    # One (start, goal) pair that succeeds 10% of the time: the BCE optimum is D = 0.1 on the
    # raw episodes and D = 0.5 on class-balanced ones.
    start, goal = np.array([0.5, -1.0], np.float32), np.array([1.0, 0.2], np.float32)
    predictor = make_predictor()
    for i in range(500):
        predictor.add_episode(start, goal, i % 10 == 0)
    for _ in range(3):
        predictor.train()
    assert predictor.predict(start[None], goal[None])[0] == pytest.approx(0.5, abs=0.1)


def test_predictor_schedule_and_history_window():
    predictor = make_predictor(train_interval=5_000, history_size=500)
    assert predictor.maybe_train(5_000) is None  # no episode yet
    for i in range(600):
        predictor.add_episode(np.full(2, i), np.zeros(2), i % 2 == 0)
    assert len(predictor.history) == 500 and predictor.history[0][0][0] == 100  # the oldest 100 dropped
    assert predictor.maybe_train(4_999) is None and not predictor.trained
    assert isinstance(predictor.maybe_train(5_000), float) and predictor.trained
    assert predictor.maybe_train(9_999) is None
    assert predictor.maybe_train(10_000) is not None


def test_predictor_state_dict_is_a_snapshot():
    predictor = make_predictor()
    predictor.add_episode(np.zeros(2), np.ones(2), True)
    saved = predictor.state_dict()
    predictor.train()
    assert not torch.equal(saved["net"]["0.weight"], predictor.net[0].weight)


def test_predictor_strategy_trains_from_observed_episodes_on_schedule():
    svgg = SvggGoalStrategy(predictor=SuccessPredictor(train_interval=100))
    svgg.setup(2, np.random.default_rng(0))
    for _ in range(10):
        svgg.observe_episode(np.zeros(2), np.ones(2), True)
    assert "goals/predictor_loss" not in svgg.on_step(99)
    assert "goals/predictor_loss" in svgg.on_step(100)
    svgg.sample_goals(np.zeros((2, 2), np.float32))
    assert 0.0 <= svgg.on_step(101)["goals/predicted_success"] <= 1.0


# ---------------------------------------------------------------- sampling, registry, validation


def test_sample_rows_follows_each_rows_probabilities():
    probs = np.array([[0.0, 1.0, 3.0], [1.0, 0.0, 0.0]])
    rng = np.random.default_rng(0)
    draws = np.stack([sample_rows(probs, rng) for _ in range(4000)])
    assert frequencies_match(draws[:, 0], probs[0] / 4)
    assert (draws[:, 1] == 0).all()


def test_registry_builds_every_strategy_and_routes_model_settings():
    assert set(GOAL_STRATEGIES) == {"prior", "mega", "lge", "goid", "svgg"}
    assert isinstance(make_goal_strategy("prior"), PriorGoalStrategy)
    lge = make_goal_strategy("lge", p=0.2, n_candidates=50, bandwidth=0.3, refit_interval=10)
    assert isinstance(lge, LgeGoalStrategy)
    assert (lge.p, lge.n_candidates, lge.density.bandwidth, lge.density.refit_interval) == (0.2, 50, 0.3, 10)
    goid = make_goal_strategy("goid", p_min=0.1, hidden_sizes=[32], history_size=100)
    assert (goid.p_min, goid.predictor.hidden_sizes, goid.predictor.history_size) == (0.1, (32,), 100)


def test_registry_errors():
    with pytest.raises(ValueError, match=r"unknown goal_strategy 'svg'.*did you mean 'svgg'"):
        make_goal_strategy("svg")
    with pytest.raises(TypeError, match="goal_strategy must be a string"):
        make_goal_strategy(None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"unknown setting 'bandwith'.*did you mean 'bandwidth'"):
        make_goal_strategy("mega", bandwith=0.1)
    with pytest.raises(ValueError, match=r"unknown setting 'bandwidth' for goal_strategy 'svgg'"):
        make_goal_strategy("svgg", bandwidth=0.1)
    with pytest.raises(ValueError, match="unknown setting 'n_candidates' for goal_strategy 'prior'"):
        make_goal_strategy("prior", n_candidates=10)


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (lambda: LgeGoalStrategy(p=0.0), ValueError, r"p must lie in \(0.0, 1.0\], got 0.0"),
        (lambda: LgeGoalStrategy(p=1.5), ValueError, r"p must lie in \(0.0, 1.0\], got 1.5"),
        (lambda: MegaGoalStrategy(n_candidates=0), ValueError, "n_candidates must be an integer >= 1, got 0"),
        (lambda: MegaGoalStrategy(n_candidates=2.5), TypeError, "n_candidates must be an integer"),
        (lambda: LatentDensity(bandwidth=0.0), ValueError, "bandwidth must lie in"),
        (lambda: LatentDensity(n_fit_samples=0), ValueError, "n_fit_samples must be an integer >= 1"),
        (lambda: LatentDensity(refit_interval=0), ValueError, "refit_interval must be an integer >= 1"),
        (lambda: GoidGoalStrategy(p_min=0.7, p_max=0.3), ValueError, "p_min must be smaller than p_max"),
        (lambda: GoidGoalStrategy(p_min=-0.1), ValueError, r"p_min must lie in \[0.0, 1.0\]"),
        (lambda: GoidGoalStrategy(p_max=1.2), ValueError, r"p_max must lie in \[0.0, 1.0\]"),
        (lambda: SvggGoalStrategy(temperature=-1.0), ValueError, "temperature must lie in"),
        (lambda: SvggGoalStrategy(alpha=0.5), ValueError, r"alpha must lie in \[1.0, inf\)"),
        (lambda: SvggGoalStrategy(beta="2"), TypeError, "beta must be a number"),
        (lambda: SuccessPredictor(hidden_sizes=64), TypeError, "hidden_sizes must be a tuple or list"),
        (lambda: SuccessPredictor(hidden_sizes=(64, 0)), ValueError, r"hidden_sizes\[1\] must be an integer >= 1"),
        (lambda: SuccessPredictor(learning_rate=0.0), ValueError, "learning_rate must lie in"),
        (lambda: SuccessPredictor(batch_size=0), ValueError, "batch_size must be an integer >= 1"),
        (lambda: SuccessPredictor(weight_decay=-1e-3), ValueError, "weight_decay must lie in"),
    ],
)
def test_constructor_validation(build, error, match):
    with pytest.raises(error, match=match):
        build()


# ---------------------------------------------------------------- reproducibility and resume


_KDE = {"refit_interval": 1000, "n_fit_samples": 2000}
MODEL_SETTINGS = {"mega": _KDE, "lge": _KDE, "goid": {"train_interval": 100}, "svgg": {"train_interval": 100}}


def trained_strategy(name: str, rng: np.random.Generator) -> CandidateGoalStrategy:
    """A strategy whose model is fitted: a KDE on codes, or a predictor trained on 300 episodes."""
    strategy = make_goal_strategy(name, **MODEL_SETTINGS[name])
    strategy.setup(2, rng)
    if name in ("mega", "lge"):
        strategy.attach_latent_sampler(gaussian_sampler(np.zeros(2), 0.5))
        strategy.sample_goals(np.zeros((1, 2), np.float32))  # fits the KDE
    else:
        data = np.random.default_rng(5)
        for _ in range(300):
            start, goal = data.standard_normal(2), data.standard_normal(2)
            strategy.observe_episode(start, goal, bool(goal[0] > start[0]))
        strategy.on_step(100)  # trains the predictor
    strategy.on_step(150)
    return strategy


@pytest.mark.parametrize("name", ["mega", "lge", "goid", "svgg"])
def test_same_seed_gives_the_same_choices(name):
    starts = np.random.default_rng(9).standard_normal((16, 2)).astype(np.float32)
    a, b = (trained_strategy(name, np.random.default_rng(3)) for _ in range(2))
    np.testing.assert_array_equal(a.sample_goals(starts), b.sample_goals(starts))


@pytest.mark.parametrize("name", ["mega", "lge", "goid", "svgg"])
def test_state_dict_round_trip_through_a_file_gives_the_same_choices(name, tmp_path):
    rng = np.random.default_rng(3)
    original = trained_strategy(name, rng)
    torch.save(original.state_dict(), tmp_path / "goals.pt")

    restored_rng = np.random.default_rng(123)
    restored = make_goal_strategy(name, **MODEL_SETTINGS[name])
    restored.setup(2, restored_rng)  # no sampler attached: only the restored KDE can score
    restored.load_state_dict(torch.load(tmp_path / "goals.pt", weights_only=True))
    restored_rng.bit_generator.state = rng.bit_generator.state  # the rng's state is the caller's to restore

    starts = np.random.default_rng(9).standard_normal((16, 2)).astype(np.float32)
    np.testing.assert_array_equal(restored.sample_goals(starts), original.sample_goals(starts))
    assert restored.on_step(151) == original.on_step(151)
    if name in ("goid", "svgg"):  # training goes on identically: history, optimizer and schedule restored
        for strategy in (original, restored):
            strategy.observe_episode(np.zeros(2), np.ones(2), True)
        assert restored.on_step(250) == original.on_step(250)
        np.testing.assert_array_equal(restored.sample_goals(starts), original.sample_goals(starts))


# ---------------------------------------------------------------- training run


@pytest.mark.parametrize("name", ["prior", "mega", "lge", "goid", "svgg"])
def test_each_strategy_runs_in_a_short_td3_training_on_pixel_maze1(name):
    settings = {"prior": {}, "mega": {"n_fit_samples": 1000}, "lge": {"n_fit_samples": 1000}}.get(
        name, {"train_interval": 200}
    )
    strategy = make_goal_strategy(name, **settings)
    rep = Representation(
        method="drag", seed=0, image_size=32, channels=(8, 16), dense=(32,), train_size=100, batch_size=50, n_epochs=1
    )
    venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=2, seed=0, env_kwargs={"image_size": 32})
    env = LatentGoalWrapper(venv, rep, goal_strategy=strategy, seed=0)
    model = TD3(
        "MultiInputPolicy",
        env,
        replay_buffer_class=DRAGBuffer,
        seed=0,
        learning_starts=200,
        batch_size=32,
        buffer_size=2_000,
        train_freq=4,
        policy_kwargs=dict(net_arch=[16, 16]),
    )
    model.learn(600, callback=RepresentationCallback(rep, RepresentationSchedule(every=300), n_shift_states=0))
    n_episodes = 600 // 50  # two envs, horizon 50
    if name in ("mega", "lge"):
        assert strategy.density.fitted and strategy.density.fitted_at >= 50
        assert np.isfinite(env.goal_stats["goals/log_density"])
    elif name in ("goid", "svgg"):
        assert len(strategy.predictor.history) == n_episodes and strategy.predictor.trained_at == 600
        assert 0.0 <= env.goal_stats["goals/predicted_success"] <= 1.0
        assert np.isfinite(env.goal_stats["goals/predictor_loss"])
    else:
        assert env.goal_stats == {}

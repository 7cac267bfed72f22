"""Goal selection among prior candidates: MEGA, LGE, GOID and the SVGG criterion (paper §4.2).

Paper protocol: at each episode start, draw N = 100 candidates C_g = {z_i} from the prior
N(0, I), then resample one training goal from C_g with one of these rules:

- **MEGA**: the candidate of lowest density under a KDE of buffer latents (:mod:`.density`).
- **LGE**: p_lge(z_g) = (1 - p)^(R(z_g) - 1) p, with R the candidate's density rank in C_g.
- **GOID** (GoalGAN-style): uniform over {z_g in C_g : P_min < D(z_g) < P_max}, with
  P_min = 0.3 and P_max = 0.7. D is the success predictor of :mod:`.predictor`.
- **SVGG criterion**: p(z_g) ∝ exp(f_{α,β}(D(z_g))), where f is the Beta(α, β) density and
  α = β = 2. Goals the agent reaches about half the time are favoured.

Until a model is fitted (no buffer data, no trained predictor), every rule chooses
uniformly among the candidates. That is the same as plain prior sampling.

Choices made here where the paper is silent:

- **LGE rank order**: rank 1 is the *rarest* candidate, as in LGE's own code, which sorts
  by ascending density. The geometric law is cut at rank N and renormalised over C_g.
- **LGE p** defaults to 0.1, because the paper gives no value. LGE's own default, 0.005,
  ranks a whole replay buffer. Over only 100 candidates it would make the choice almost
  uniform (rank 100 would keep 61% of rank 1's probability). With p = 0.1, about 65% of
  the mass goes to the 10 rarest candidates. p = 1 gives MEGA.
- **SVGG temperature** defaults to 3: the weights are exp(temperature · f_{α,β}(D)). The
  paper's formula has no temperature, so temperature = 1 is the paper as printed. Then
  Beta(2, 2) ∈ [0, 1.5] changes the weights by at most a factor e^1.5 ≈ 4.5. The precursor
  ``pixel_gcrl`` uses ``temp: 3`` (``configs/method/svgg.yaml``).
- **GOID fallback**: uniform over C_g when no candidate lies strictly inside the band.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from sb3_drag.goals.base import GoalStrategy
from sb3_drag.goals.density import LatentDensity
from sb3_drag.goals.predictor import SuccessPredictor
from sb3_drag.goals.validation import check_float, check_int


def sample_rows(probs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One column index per row, drawn from that row's probabilities (inverse CDF).

    :param probs: non-negative array (n, N), each row with a positive sum (it is normalised)
    :param rng: source of the uniform draws
    :return: int array (n,)
    """
    cdf = np.cumsum(probs, axis=1)
    cdf /= cdf[:, -1:]  # the last entry becomes exactly 1, so u < 1 always finds a column
    u = rng.random((len(probs), 1))
    # Column i is chosen iff cdf[i-1] <= u < cdf[i], an interval of length probs[i].
    return (cdf <= u).sum(axis=1)


def beta_pdf(x: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """Density of Beta(alpha, beta) at ``x`` in [0, 1]: x^(α-1) (1-x)^(β-1) / B(α, β)."""
    log_norm = math.lgamma(alpha + beta) - math.lgamma(alpha) - math.lgamma(beta)  # -log B(α, β)
    return np.exp(log_norm) * x ** (alpha - 1) * (1 - x) ** (beta - 1)


class CandidateGoalStrategy(GoalStrategy, ABC):
    """Draws ``n_candidates`` goals from the prior per episode and resamples one of them.

    A subclass scores the candidates with its model (:meth:`score_candidates`). It turns the
    scores into choice probabilities (:meth:`choice_probabilities`). The score of the last
    chosen goal is logged under :attr:`stat_key`.

    :param n_candidates: N, candidates drawn from N(0, I) per episode (paper: 100)
    """

    #: logger key of the chosen goal's score
    stat_key: ClassVar[str]

    num_timesteps: int
    last_stats: dict[str, float]

    def __init__(self, n_candidates: int = 100) -> None:
        self.n_candidates = check_int("n_candidates", n_candidates, 1)
        self.num_timesteps = 0
        self.last_stats = {}

    def sample_goals(self, start_latents: np.ndarray) -> np.ndarray:
        n = len(start_latents)
        candidates = self.sample_prior(n * self.n_candidates).reshape(n, self.n_candidates, self.latent_dim)
        scores = self.score_candidates(start_latents, candidates)
        if scores is None:  # no model yet: uniform among candidates, i.e. plain prior sampling
            chosen = self.rng.integers(self.n_candidates, size=n)
        else:
            chosen = sample_rows(self.choice_probabilities(scores), self.rng)
            self.record_stats(scores, chosen)
        return candidates[np.arange(n), chosen]

    @abstractmethod
    def score_candidates(self, start_latents: np.ndarray, candidates: np.ndarray) -> np.ndarray | None:
        """Score every candidate, or return ``None`` while no model is fitted.

        :param start_latents: float32 (n, latent_dim), the episodes' first latent states
        :param candidates: float32 (n, N, latent_dim)
        :return: (n, N) scores
        """

    @abstractmethod
    def choice_probabilities(self, scores: np.ndarray) -> np.ndarray:
        """Turn (n, N) scores into (n, N) non-negative choice weights (rows need not sum to 1)."""

    def record_stats(self, scores: np.ndarray, chosen: np.ndarray) -> None:
        """Keep the score of the last chosen goal, for :meth:`on_step` to return."""
        self.last_stats[self.stat_key] = float(scores[-1, chosen[-1]])

    def on_step(self, num_timesteps: int) -> dict[str, float]:
        self.num_timesteps = num_timesteps
        return dict(self.last_stats)

    def state_dict(self) -> dict[str, Any]:
        return {"num_timesteps": self.num_timesteps, "last_stats": dict(self.last_stats)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.num_timesteps = int(state["num_timesteps"])
        self.last_stats = dict(state["last_stats"])


class DensityGoalStrategy(CandidateGoalStrategy, ABC):
    """Scores candidates by their log-density under a KDE of the buffer's latents.

    :param n_candidates: N, candidates drawn from N(0, I) per episode (paper: 100)
    :param density: the density model; ``None`` builds :class:`LatentDensity` with the paper's settings
    """

    stat_key = "goals/log_density"

    def __init__(self, n_candidates: int = 100, density: LatentDensity | None = None) -> None:
        super().__init__(n_candidates)
        self.density = LatentDensity() if density is None else density
        self.latent_sampler = None

    def score_candidates(self, start_latents: np.ndarray, candidates: np.ndarray) -> np.ndarray | None:
        if self.latent_sampler is not None:
            self.density.maybe_refit(self.latent_sampler, self.num_timesteps)
        return self.density.log_density(candidates) if self.density.fitted else None

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "density": self.density.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.density.load_state_dict(state["density"])


class MegaGoalStrategy(DensityGoalStrategy):
    """MEGA: the candidate of minimum density, p_mega(z_g) ∝ δ_c(z_g).

    Paper: Pitis et al. 2020, https://arxiv.org/abs/2007.02832, as used in DRAG §4.2.

    :param n_candidates: N, candidates drawn from N(0, I) per episode (paper: 100)
    :param density: the density model; ``None`` builds :class:`LatentDensity` with the paper's settings
    """

    def choice_probabilities(self, scores: np.ndarray) -> np.ndarray:
        one_hot = np.zeros_like(scores)
        one_hot[np.arange(len(scores)), scores.argmin(axis=1)] = 1.0
        return one_hot


class LgeGoalStrategy(DensityGoalStrategy):
    """LGE: a geometric law over density ranks, p_lge(z_g) = (1 - p)^(R(z_g) - 1) p.

    Paper: Gallouédec & Dellandréa 2023, https://arxiv.org/abs/2208.14928, as used in DRAG §4.2.
    Rank R = 1 is the rarest candidate. The law is renormalised over the N ranks.

    :param p: success probability of the geometric law, in (0, 1]; 1 gives MEGA
        (not given by the paper; 0.1 is this package's choice, see the module docstring)
    :param n_candidates: N, candidates drawn from N(0, I) per episode (paper: 100)
    :param density: the density model; ``None`` builds :class:`LatentDensity` with the paper's settings
    """

    def __init__(self, p: float = 0.1, n_candidates: int = 100, density: LatentDensity | None = None) -> None:
        super().__init__(n_candidates, density)
        self.p = check_float("p", p, 0.0, 1.0, low_open=True)

    def choice_probabilities(self, scores: np.ndarray) -> np.ndarray:
        ranks = scores.argsort(axis=1).argsort(axis=1) + 1  # R = 1 for the lowest log-density
        return (1 - self.p) ** (ranks - 1) * self.p


class PredictorGoalStrategy(CandidateGoalStrategy, ABC):
    """Scores candidates by the predicted success D(z_start, z_g), trained from finished episodes.

    :param n_candidates: N, candidates drawn from N(0, I) per episode (paper: 100)
    :param predictor: the success model; ``None`` builds :class:`SuccessPredictor` with the paper's settings
    """

    stat_key = "goals/predicted_success"

    def __init__(self, n_candidates: int = 100, predictor: SuccessPredictor | None = None) -> None:
        super().__init__(n_candidates)
        self.predictor = SuccessPredictor() if predictor is None else predictor

    def setup(self, latent_dim: int, rng: np.random.Generator) -> None:
        super().setup(latent_dim, rng)
        self.predictor.setup(latent_dim, rng)

    def observe_episode(self, start_latent: np.ndarray, goal_latent: np.ndarray, success: bool) -> None:
        self.predictor.add_episode(start_latent, goal_latent, success)

    def on_step(self, num_timesteps: int) -> dict[str, float]:
        loss = self.predictor.maybe_train(num_timesteps)
        if loss is not None:
            self.last_stats["goals/predictor_loss"] = loss
        return super().on_step(num_timesteps)

    def score_candidates(self, start_latents: np.ndarray, candidates: np.ndarray) -> np.ndarray | None:
        if not self.predictor.trained:
            return None
        starts = np.broadcast_to(start_latents[:, None, :], candidates.shape)
        return self.predictor.predict(starts, candidates)

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "predictor": self.predictor.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.predictor.load_state_dict(state["predictor"])


class GoidGoalStrategy(PredictorGoalStrategy):
    """GoalGAN-style GOID: uniform over the candidates with P_min < D(z_g) < P_max.

    Paper: Florensa et al. 2018, https://arxiv.org/abs/1705.06366, as used in DRAG §4.2.
    If no candidate is inside the band, the choice is uniform over all candidates. The
    fraction of candidates inside the band is logged as ``goals/in_band_fraction``.

    :param p_min: lower end of the band, exclusive (paper: 0.3)
    :param p_max: upper end of the band, exclusive (paper: 0.7)
    :param n_candidates: N, candidates drawn from N(0, I) per episode (paper: 100)
    :param predictor: the success model; ``None`` builds :class:`SuccessPredictor` with the paper's settings
    """

    def __init__(
        self,
        p_min: float = 0.3,
        p_max: float = 0.7,
        n_candidates: int = 100,
        predictor: SuccessPredictor | None = None,
    ) -> None:
        super().__init__(n_candidates, predictor)
        self.p_min = check_float("p_min", p_min, 0.0, 1.0)
        self.p_max = check_float("p_max", p_max, 0.0, 1.0)
        if not self.p_min < self.p_max:
            raise ValueError(f"p_min must be smaller than p_max, got p_min={p_min} and p_max={p_max}; swap or widen them")

    def in_band(self, scores: np.ndarray) -> np.ndarray:
        """Boolean (n, N): which candidates are GOIDs, P_min < D < P_max."""
        return (self.p_min < scores) & (scores < self.p_max)

    def choice_probabilities(self, scores: np.ndarray) -> np.ndarray:
        goids = self.in_band(scores)
        goids[~goids.any(axis=1)] = True  # no GOID in a row: fall back to uniform over C_g
        return goids.astype(np.float64)

    def record_stats(self, scores: np.ndarray, chosen: np.ndarray) -> None:
        super().record_stats(scores, chosen)
        self.last_stats["goals/in_band_fraction"] = float(self.in_band(scores[-1]).mean())


class SvggGoalStrategy(PredictorGoalStrategy):
    """SVGG criterion: p(z_g) ∝ exp(temperature · f_{α,β}(D(z_g))), f the Beta(α, β) density.

    Paper: Castanet et al. 2023, https://arxiv.org/abs/2206.06719, as used in DRAG §4.2
    (the criterion only: no SVGD particles, no validity prior).

    :param temperature: multiplies the Beta density before the exponential; 1 is the paper's
        formula as printed, 3 the precursor's value (see the module docstring)
    :param alpha: α of the Beta density, >= 1 so that it stays bounded (paper: 2)
    :param beta: β of the Beta density, >= 1 so that it stays bounded (paper: 2)
    :param n_candidates: N, candidates drawn from N(0, I) per episode (paper: 100)
    :param predictor: the success model; ``None`` builds :class:`SuccessPredictor` with the paper's settings
    """

    def __init__(
        self,
        temperature: float = 3.0,
        alpha: float = 2.0,
        beta: float = 2.0,
        n_candidates: int = 100,
        predictor: SuccessPredictor | None = None,
    ) -> None:
        super().__init__(n_candidates, predictor)
        self.temperature = check_float("temperature", temperature, 0.0)
        self.alpha = check_float("alpha", alpha, 1.0)
        self.beta = check_float("beta", beta, 1.0)

    def choice_probabilities(self, scores: np.ndarray) -> np.ndarray:
        logits = self.temperature * beta_pdf(scores.astype(np.float64), self.alpha, self.beta)
        return np.exp(logits - logits.max(axis=1, keepdims=True))  # softmax numerator, overflow-safe

"""Does the VAE see the agent? Phases on frames of known states, then a held-out readout of the latents.

A representation is *blind* when its latents do not tell the states apart: the β-VAE has collapsed
onto its prior (KL ≈ 0), or the agent is too small in the frame for the likelihood to pay for a
code. RL time on a blind representation is wasted, so :func:`read_phases` measures it before any
RL, and :func:`blind_phases` lets training warn.

- R²: how well the acting latents predict the true state of *held-out* frames, from a linear
  regression and from 10 nearest neighbours fitted on the training frames (1 = a map of the
  states, 0 = no better than the mean state);
- KL per latent dimension, mean over the training frames: a dimension at ≈ 0 nats carries nothing
  (KL bounds the information the code holds about the frame);
- the likelihood's gain: the most any code can gain, the log-likelihood of the frames drawn exactly
  minus drawn as their mean frame (nats a frame);
- the latent scale: latent units per state unit between nearby states, which converts the env's
  success radius δ into the latent reward's (``latent_reward.distance_threshold``);
- the reward's agreement: how often the latent success and the env's success (within δ) agree, over
  pairs of held-out states.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from sklearn.linear_model import LinearRegression
from sklearn.metrics import r2_score
from sklearn.neighbors import KNeighborsRegressor, NearestNeighbors

from sb3_drag.representation import Representation, RepresentationConfig
from sb3_drag.representation.vae import frames_to_tensor, gaussian_kl

#: held-out 10-NN R² at which the representation sees the agent (issue target), and its floor
SEES_R2 = 0.9
FLOOR_R2 = 0.8
#: a rise of the R² by at least this over the last two phases reads "still learning", not blind
RISING_R2 = 0.1
#: a code of under 1 nat tells apart fewer than e ≈ 3 kinds of frame: below it a phase's mean KL is blind
BLIND_KL = 1.0
#: consecutive blind phases before training warns: the arm's and the UMaze's runs reach it at phase 3 and never
#: escape; 4 of the 54 maze runs of ``campaign-200k`` reach it too and escape after 5-9 phases
BLIND_PHASES = 3
#: below this gain (nats a frame) the agent is too small or faint in the frame for a code to pay
SMALL_GAIN = 50.0
#: nearest neighbours of the R² readout
NEIGHBOURS = 10
#: a latent reward radius more than this factor off the env's δ in latent units (either way) rewards another
#: success than the coverage counts: the check gives the matched radius, and training warns
RADIUS_FACTOR = 2.0


def state_r2(
    train_latents: np.ndarray, train_states: np.ndarray, test_latents: np.ndarray, test_states: np.ndarray
) -> tuple[float, float]:
    """R² of held-out true states predicted from their latents: linear, and 10 nearest neighbours.

    Both regressors are fitted on (``train_latents``, ``train_states``) and scored on the test pair
    (variance-weighted over the state's dimensions).
    """
    scores = []
    for model in (LinearRegression(), KNeighborsRegressor(min(NEIGHBOURS, len(train_latents)))):
        model.fit(train_latents, train_states)
        scores.append(float(r2_score(test_states, model.predict(test_latents), multioutput="variance_weighted")))
    return scores[0], scores[1]


def likelihood_gain(frames: np.ndarray, likelihood: str, gaussian_std: float) -> float:
    """The most a latent code can gain on ``frames``: log p(x | x) − log p(x | mean frame), nats a frame.

    Bernoulli: the binary cross-entropy of the pixels (/ 255) with the mean frame minus their own
    entropy. Gaussian with std σ: Σ (x − x̄)² / 2σ². The learned-σ Gaussian is read at σ = ``gaussian_std``.

    :param frames: uint8 (N, H, W, 3)
    :param likelihood: a :data:`~sb3_drag.representation.vae.LIKELIHOODS` name
    :param gaussian_std: σ of the Gaussian likelihoods
    """
    x = frames.astype(np.float64) / 255.0
    mean = np.broadcast_to(x.mean(axis=0), x.shape)
    if likelihood != "bernoulli":
        return float(((x - mean) ** 2).sum(axis=(1, 2, 3)).mean() / (2 * gaussian_std**2))

    def cost(p: np.ndarray) -> float:
        p = np.clip(p, 1e-12, 1 - 1e-12)
        return float(-(x * np.log(p) + (1 - x) * np.log(1 - p)).sum(axis=(1, 2, 3)).mean())

    return cost(mean) - cost(x)


def local_latent_scales(latents: np.ndarray, states: np.ndarray, neighbours: int = NEIGHBOURS) -> np.ndarray:
    """Latent units per state unit around each state: the median of ``||z_i - z_j|| / ||s_i - s_j||`` over its neighbours.

    The neighbours are each state's ``neighbours`` nearest states (Euclidean, in state space). Where the
    scales differ a lot between states, no single latent radius matches the env's δ everywhere.

    :param latents: (N, d) the encodings of ``states`` (N, state_dim), N > ``neighbours``
    :return: (N,) one scale per state (NaN for a state whose neighbours all share its state)
    """
    k = min(neighbours, len(states) - 1)
    distances, index = NearestNeighbors(n_neighbors=k + 1).fit(states).kneighbors(states)
    state_gaps, neighbour_index = distances[:, 1:], index[:, 1:]
    latent_gaps = np.linalg.norm(latents[neighbour_index] - latents[:, None, :], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(state_gaps > 0, latent_gaps / state_gaps, np.nan)
    scales = np.full(len(states), np.nan)
    apart = ~np.all(np.isnan(ratios), axis=1)
    scales[apart] = np.nanmedian(ratios[apart], axis=1)
    return scales


def latent_scale(latents: np.ndarray, states: np.ndarray, neighbours: int = NEIGHBOURS) -> float:
    """Latent units per state unit between nearby states: the median of :func:`local_latent_scales`.

    A latent radius of ``δ * latent_scale(...)`` then covers about the states within δ, so the latent
    reward's success radius can be matched to the env's (the coverage's) δ.
    """
    return float(np.nanmedian(local_latent_scales(latents, states, neighbours)))


def radius_is_off(threshold: float, matched: float) -> bool:
    """Whether the latent reward's radius ``threshold`` is more than :data:`RADIUS_FACTOR` off ``matched``, δ in latent units."""
    return not 1 / RADIUS_FACTOR <= threshold / matched <= RADIUS_FACTOR


def pairwise_gaps(latents: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, N) latent distances, state distances, and the mask of distinct pairs (i != j) of N states."""
    latent_gaps = np.linalg.norm(latents[:, None, :] - latents[None, :, :], axis=-1)
    state_gaps = np.linalg.norm(states[:, None, :] - states[None, :, :], axis=-1)
    return latent_gaps, state_gaps, ~np.eye(len(states), dtype=bool)


def reward_agreement(latents: np.ndarray, states: np.ndarray, radius: float, delta: float) -> tuple[float, float]:
    """How well the latent success ``||z - z_g|| < radius`` agrees with the env's ``||s - s_g|| < δ``, over all pairs.

    Every held-out state is a goal for every other. Precision: of the pairs within the latent radius,
    the share within δ in state (a low precision rewards the agent away from its goal, e.g. across a
    wall whose two sides the latent map put side by side). Recall: of the pairs within δ, the share
    within the latent radius (a low recall hides successes from the reward).

    :return: (precision, recall), NaN where no pair qualifies
    """
    latent_gaps, state_gaps, off_diagonal = pairwise_gaps(latents, states)
    rewarded, succeeded = (latent_gaps < radius) & off_diagonal, (state_gaps < delta) & off_diagonal
    both = float((rewarded & succeeded).sum())
    precision = both / rewarded.sum() if rewarded.any() else float("nan")
    recall = both / succeeded.sum() if succeeded.any() else float("nan")
    return float(precision), float(recall)


@torch.no_grad()
def kl_per_dim(representation: Representation, frames: np.ndarray) -> np.ndarray:
    """Mean KL(q(z|x) || N(0, I)) of each latent dimension over ``frames``, current encoder (nats)."""
    mu, logvar = representation.vae.encode(frames_to_tensor(frames, representation.device))
    per_dim = [gaussian_kl(mu[:, i : i + 1], logvar[:, i : i + 1]) for i in range(mu.shape[1])]
    return torch.stack(per_dim, dim=1).mean(0).cpu().numpy()


@dataclass(frozen=True)
class PhaseReadout:
    """The readout after one phase (:func:`read_phases`)."""

    phase: int
    recon: float
    kl: float
    kl_per_dim: tuple[float, ...]
    r2_linear: float
    r2_knn: float
    phase_time: float
    #: the phase's sample weights: mean Kish effective sample size of a minibatch, and the largest weight
    ess: float
    weight_max: float


def read_phases(
    config: RepresentationConfig,
    pool: np.ndarray,
    pool_states: np.ndarray,
    frames: np.ndarray,
    states: np.ndarray,
    phases: int,
    seed: int,
    on_phase: Callable[[PhaseReadout], None] | None = None,
) -> tuple[Representation, list[PhaseReadout]]:
    """Train ``phases`` phases on minibatches of ``pool``; after each, the held-out readout.

    :param config: the representation's settings
    :param pool: uint8 training frames (N, H, W, 3) of ``pool_states`` (N, state_dim)
    :param frames: uint8 held-out frames of ``states``, never trained on
    :param phases: number of phases
    :param seed: seed of the representation and of the minibatch draws
    :param on_phase: called with each phase's readout as it is made
    :return: the trained representation and one readout per phase
    """
    representation, rng, rows = Representation(config=config, seed=seed), np.random.default_rng(seed), []
    for phase in range(1, phases + 1):
        stats = representation.train_phase(lambda n: pool[rng.integers(len(pool), size=n)])
        linear, knn = state_r2(representation.encode(pool), pool_states, representation.encode(frames), states)
        per_dim = tuple(float(k) for k in kl_per_dim(representation, pool[: config.train_size]))
        rows.append(
            PhaseReadout(
                phase,
                stats["recon"],
                stats["kl"],
                per_dim,
                linear,
                knn,
                stats["phase_time"],
                stats["ess"],
                stats["weight_max"],
            )
        )
        if on_phase is not None:
            on_phase(rows[-1])
    return representation, rows


def first_phase_at(r2_knn: Sequence[float], target: float) -> int | None:
    """The first phase (from 1) whose 10-NN R² in ``r2_knn`` (one a phase) reaches ``target``, or ``None``."""
    return next((phase for phase, r2 in enumerate(r2_knn, start=1) if r2 >= target), None)


def verdict(rows: Sequence[PhaseReadout], gain: float, likelihood: str | None = None) -> tuple[bool, str]:
    """Whether the representation sees the agent, and one line saying so with what to try.

    Sees: the held-out 10-NN R² reaches :data:`SEES_R2` (or ends at the :data:`FLOOR_R2` floor).
    Still learning: below that, but it rose by :data:`RISING_R2` or more over the last two phases.
    Blind: neither.

    :param rows: the readouts of :func:`read_phases`, in order
    :param gain: the likelihood's gain on the frames (:func:`likelihood_gain`)
    :param likelihood: the likelihood in use; a blind verdict suggests ``gaussian_learned`` unless it is that
    :return: (not blind, the verdict line)
    """
    last = rows[-1]
    reached = first_phase_at([row.r2_knn for row in rows], SEES_R2)
    if reached is not None:
        return (
            True,
            f"sees the agent: held-out 10-NN R² reaches {SEES_R2} at phase {reached} ({last.r2_knn:.2f} at phase {last.phase})",
        )
    if last.r2_knn >= FLOOR_R2:
        return (
            True,
            f"sees the agent roughly: held-out 10-NN R² {last.r2_knn:.2f} after {last.phase} phase{'s' if last.phase > 1 else ''} (floor {FLOOR_R2}, target {SEES_R2})",
        )
    rise = last.r2_knn - rows[max(0, len(rows) - 3)].r2_knn
    if rise >= RISING_R2:
        return True, (
            f"still learning: held-out 10-NN R² {last.r2_knn:.2f} after {last.phase} phase{'s' if last.phase > 1 else ''}, up {rise:.2f} over the last two; "
            "run more phases (--phases) before you judge"
        )
    tries = []
    if last.kl < BLIND_KL:
        tries.append(f"the VAE collapsed to its prior (KL {last.kl:.2f} nats): lower representation.beta")
    if gain < SMALL_GAIN:
        tries.append(
            f"a code can gain only {gain:.0f} nats a frame: make the agent larger in the frame (a closer camera, "
            "a bigger or brighter agent) or raise representation.image_size"
        )
    if likelihood != "gaussian_learned":
        tries.append("try representation.likelihood:gaussian_learned")
    else:
        tries.append("try more pixels (representation.image_size), and a second seed (--seed 1): the seeds differ a lot")
    return (
        False,
        f"blind: held-out 10-NN R² {last.r2_knn:.2f} after {last.phase} phase{'s' if last.phase > 1 else ''}; "
        + "; ".join(tries),
    )


def blind_phases(kls: Sequence[float]) -> bool:
    """Whether the last :data:`BLIND_PHASES` phases all had a mean KL below :data:`BLIND_KL` nats."""
    return len(kls) >= BLIND_PHASES and all(math.isfinite(k) and k < BLIND_KL for k in kls[-BLIND_PHASES:])


__all__ = [
    "BLIND_KL",
    "BLIND_PHASES",
    "FLOOR_R2",
    "SEES_R2",
    "PhaseReadout",
    "blind_phases",
    "first_phase_at",
    "kl_per_dim",
    "latent_scale",
    "local_latent_scales",
    "pairwise_gaps",
    "likelihood_gain",
    "read_phases",
    "reward_agreement",
    "state_r2",
    "verdict",
]

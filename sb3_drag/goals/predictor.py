"""Success predictor D(z_start, z_goal) -> P(success), the skill model of GOID and SVGG.

Paper (§4.2, Table 3): an MLP with hidden layers (64, 64) and ReLU, "trained simultaneously
from rollouts". Every 5,000 agent steps it takes 100 gradient steps (learning rate 1e-3,
batch 100) on the last 500 episodes.

From the precursor ``pixel_gcrl``, where the paper is silent:

- the input is the episode's first latent state concatenated with its latent goal;
- the target is whether the episode succeeded at any step;
- the loss is a binary cross-entropy on a sigmoid output;
- classes are balanced by random oversampling when both are present;
- Adam is used with weight decay 1e-3.

Choices made here:

- The oversampling is :func:`balance_classes`. It keeps every episode once and tops up the
  minority class by drawing from it with replacement.
- Each gradient step draws its batch of 100 uniformly, with replacement, from the balanced
  set.
- The Adam state carries over from one training round to the next.
"""

from __future__ import annotations

import copy
from collections import deque
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sb3_drag.goals.validation import check_float, check_int


def balance_classes(labels: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices into ``labels`` in which both classes are equally frequent.

    Random oversampling: every index appears once. The minority class gets extra indices,
    drawn with replacement from itself, until it matches the majority's count. If only
    one class is present, the result is ``arange(len(labels))``.

    :param labels: boolean array (n,)
    :param rng: source of the extra draws
    :return: int array of length ``2 * majority count`` (or ``n`` with a single class)
    """
    labels = np.asarray(labels, dtype=bool)
    positives, negatives = np.flatnonzero(labels), np.flatnonzero(~labels)
    if len(positives) == 0 or len(negatives) == 0:
        return np.arange(len(labels))
    minority, majority = sorted((positives, negatives), key=len)
    extra = rng.choice(minority, size=len(majority) - len(minority), replace=True)
    return np.concatenate([majority, minority, extra])


class SuccessPredictor:
    """MLP estimate of the probability that the agent reaches ``z_goal`` from ``z_start``.

    Paper: Castanet et al. 2023 (SVGG), https://arxiv.org/abs/2206.06719, as used in DRAG §4.2.

    Call :meth:`setup` before use. Then :meth:`add_episode` at every episode end,
    :meth:`maybe_train` after every agent step, and :meth:`predict` once :attr:`trained`.

    :param hidden_sizes: widths of the ReLU hidden layers (paper: (64, 64))
    :param learning_rate: Adam learning rate (paper: 1e-3)
    :param batch_size: episodes per gradient step (paper: 100)
    :param n_gradient_steps: gradient steps per training round (paper: 100)
    :param train_interval: agent steps between training rounds (paper: 5,000)
    :param history_size: number of most recent episodes trained on (paper: 500)
    :param weight_decay: Adam weight decay (precursor: 1e-3; not in the paper)
    """

    net: nn.Sequential
    optimizer: torch.optim.Adam
    rng: np.random.Generator
    history: deque[tuple[np.ndarray, np.ndarray, bool]]
    trained_at: int
    trained: bool

    def __init__(
        self,
        hidden_sizes: tuple[int, ...] | list[int] = (64, 64),
        learning_rate: float = 1e-3,
        batch_size: int = 100,
        n_gradient_steps: int = 100,
        train_interval: int = 5_000,
        history_size: int = 500,
        weight_decay: float = 1e-3,
    ) -> None:
        if not isinstance(hidden_sizes, (tuple, list)):
            raise TypeError(f"hidden_sizes must be a tuple or list of layer widths, got {hidden_sizes!r}")
        self.hidden_sizes = tuple(check_int(f"hidden_sizes[{i}]", h, 1) for i, h in enumerate(hidden_sizes))
        self.learning_rate = check_float("learning_rate", learning_rate, 0.0, low_open=True)
        self.batch_size = check_int("batch_size", batch_size, 1)
        self.n_gradient_steps = check_int("n_gradient_steps", n_gradient_steps, 1)
        self.train_interval = check_int("train_interval", train_interval, 1)
        self.history_size = check_int("history_size", history_size, 1)
        self.weight_decay = check_float("weight_decay", weight_decay, 0.0)
        self.history = deque(maxlen=self.history_size)
        self.trained_at = 0
        self.trained = False

    def setup(self, latent_dim: int, rng: np.random.Generator) -> None:
        """Build the network for ``latent_dim``-sized codes, initialised from ``rng``.

        :param latent_dim: size of a latent code; the network reads ``2 * latent_dim`` inputs
        :param rng: source of every random draw (weight init, oversampling, batches)
        """
        self.rng = rng
        widths = [2 * latent_dim, *self.hidden_sizes]
        # Seed torch from rng without touching torch's global generator.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(rng.integers(2**63)))
            layers: list[nn.Module] = []
            for n_in, n_out in zip(widths[:-1], widths[1:]):
                layers += [nn.Linear(n_in, n_out), nn.ReLU()]
            self.net = nn.Sequential(*layers, nn.Linear(widths[-1], 1))
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=self.learning_rate, weight_decay=self.weight_decay)

    def add_episode(self, start_latent: np.ndarray, goal_latent: np.ndarray, success: bool) -> None:
        """Remember one episode; only the last ``history_size`` are kept."""
        self.history.append((np.asarray(start_latent, np.float32), np.asarray(goal_latent, np.float32), bool(success)))

    def maybe_train(self, num_timesteps: int) -> float | None:
        """Run a training round if ``train_interval`` steps passed since the last one.

        Nothing happens while no episode has been recorded.

        :param num_timesteps: the agent's current step count
        :return: the round's mean loss, or ``None`` if no round ran
        """
        if not self.history or num_timesteps - self.trained_at < self.train_interval:
            return None
        self.trained_at = num_timesteps
        return self.train()

    def train(self) -> float:
        """``n_gradient_steps`` steps of BCE on the class-balanced history; returns the mean loss."""
        assert self.history, "train() needs at least one recorded episode"
        starts, goals, successes = zip(*self.history)
        x = torch.from_numpy(np.concatenate([np.stack(starts), np.stack(goals)], axis=1))
        y = torch.tensor(successes, dtype=torch.float32)
        balanced = balance_classes(np.asarray(successes), self.rng)
        losses = []
        for _ in range(self.n_gradient_steps):
            batch = torch.from_numpy(balanced[self.rng.integers(len(balanced), size=self.batch_size)])
            loss = F.binary_cross_entropy_with_logits(self.net(x[batch]).squeeze(-1), y[batch])
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            losses.append(loss.item())
        self.trained = True
        return float(np.mean(losses))

    def predict(self, start_latents: np.ndarray, goal_latents: np.ndarray) -> np.ndarray:
        """D(z_start, z_goal): the predicted probability of success.

        :param start_latents: float array (..., latent_dim)
        :param goal_latents: float array of the same shape
        :return: float32 array (...) in [0, 1]
        """
        x = torch.from_numpy(np.concatenate([start_latents, goal_latents], axis=-1).astype(np.float32))
        with torch.no_grad():
            return torch.sigmoid(self.net(x).squeeze(-1)).numpy()

    def state_dict(self) -> dict[str, Any]:
        """A snapshot of network, optimizer, episode history and schedule (tensors and Python scalars only)."""
        starts, goals, successes = zip(*self.history) if self.history else ((), (), ())
        return {
            "net": copy.deepcopy(self.net.state_dict()),  # a snapshot, not views of the live weights
            "optimizer": copy.deepcopy(self.optimizer.state_dict()),
            "starts": torch.from_numpy(np.stack(starts)) if starts else None,
            "goals": torch.from_numpy(np.stack(goals)) if goals else None,
            "successes": torch.tensor(successes, dtype=torch.bool),
            "trained_at": self.trained_at,
            "trained": self.trained,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; :meth:`setup` must have been called first."""
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.history.clear()
        if state["starts"] is not None:
            for start, goal, success in zip(state["starts"].numpy(), state["goals"].numpy(), state["successes"].tolist()):
                self.add_episode(start, goal, success)
        self.trained_at = int(state["trained_at"])
        self.trained = bool(state["trained"])

"""Where the agent's training goals lie: the paper's mechanism measured inside RL.

Paper: Castanet et al. 2025, §3 and Fig. 1. Trained on a buffer that over-represents the start,
RIG's VAE gives the rarely visited states a sliver of the latent space, so its prior goals land on
states the agent already knows; DRAG's weighted VAE keeps part of the prior's mass on the frontier.
The imagination benchmark (``benchmarks/imagination.py``) shows this on a fixed pool of frames;
:class:`GoalFrontierCallback` measures it on the goals an online agent is actually given.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_drag.buffer import DRAGBuffer

#: a cell is rare when it holds less than this share of the replay buffer's states
RARE_SHARE = 0.01
#: seed of the valid states that stand for the whole env when goals are read back
REFERENCE_SEED = 54321


def nearest_index(queries: np.ndarray, references: np.ndarray) -> np.ndarray:
    """Index of the nearest reference row (Euclidean) for every query row.

    :param queries: (n, d)
    :param references: (m, d)
    :return: int (n,)
    """
    queries, references = np.asarray(queries, np.float32), np.asarray(references, np.float32)
    distances = (queries**2).sum(1)[:, None] - 2 * queries @ references.T + (references**2).sum(1)[None]
    return distances.argmin(axis=1)


def nearest_cells(goals: np.ndarray, reference_latents: np.ndarray, reference_cells: np.ndarray) -> np.ndarray:
    """The cell of the valid state whose encoding is nearest (Euclidean) to each goal.

    :param goals: (n, d) latent goals
    :param reference_latents: (m, d) encodings of the reference valid states
    :param reference_cells: (m,) cell index of each reference state
    :return: int (n,)
    """
    return np.asarray(reference_cells)[nearest_index(goals, reference_latents)]


def frontier_statistics(
    goal_cells: np.ndarray, reached: np.ndarray, buffer_cells: np.ndarray, n_cells: int, rare: float = RARE_SHARE
) -> dict[str, float]:
    """Shares of goals in rarely visited and in unvisited cells, and the latent success on them.

    :param goal_cells: (n,) cell of each finished training goal (:func:`nearest_cells`)
    :param reached: (n,) whether the agent reached each goal (latent success)
    :param buffer_cells: cells of the replay buffer's states
    :param n_cells: number of cells of the env
    :param rare: a cell holding less than this share of ``buffer_cells`` is rare (unvisited ones included)
    :return: ``goals/`` logger keys: ``n``, ``rare_share``, ``unvisited_share``, ``rare_success``
        (NaN without a rare goal), ``success``, and ``rare_cells`` (the share of cells that are
        rare: what goals spread uniformly over the cells would give as ``rare_share``)
    """
    goal_cells, reached = np.asarray(goal_cells, dtype=np.int64), np.asarray(reached, dtype=bool)
    share = np.bincount(buffer_cells, minlength=n_cells) / max(len(buffer_cells), 1)
    rare_cell, unvisited = share < rare, share == 0
    on_rare = rare_cell[goal_cells]
    n = len(goal_cells)
    return {
        "goals/n": float(n),
        "goals/rare_share": float(on_rare.mean()) if n else float("nan"),
        "goals/unvisited_share": float(unvisited[goal_cells].mean()) if n else float("nan"),
        "goals/rare_success": float(reached[on_rare].mean()) if on_rare.any() else float("nan"),
        "goals/success": float(reached.mean()) if n else float("nan"),
        "goals/rare_cells": float(rare_cell.mean()),
    }


class GoalFrontierCallback(BaseCallback):
    """Logs, at every representation phase, where the goals given to the agent since the last one lay.

    Each training goal (a prior sample or a goal strategy's pick) whose pursuit ended is read back
    as the cell of the valid state whose encoding is nearest, in the coordinates the agent saw it
    in; a cell is rare when it holds less than ``rare`` of the replay buffer's true states
    (``DRAGBuffer.stored_states``). Logs :func:`frontier_statistics` under ``goals/``. Put it
    after the :class:`~sb3_drag.RepresentationCallback` in the callback list; it needs an env with
    cells (``cell_index_of``, ``cells``: the mazes).

    :param n_reference: valid states that stand for the env
    :param rare: share of the buffer's states below which a cell is rare
    :param verbose: 1 prints a line per phase
    """

    model: OffPolicyAlgorithm  # it reads the replay buffer

    def __init__(self, n_reference: int = 1000, rare: float = RARE_SHARE, verbose: int = 0) -> None:
        super().__init__(verbose)
        if n_reference < 1 or not 0 < rare < 1:
            raise ValueError(f"n_reference must be >= 1 and rare in (0, 1), got {n_reference} and {rare}")
        self.n_reference = n_reference
        self.rare = rare
        self.last_stats: dict[str, float] = {}

    def _init_callback(self) -> None:
        buffer = self.model.replay_buffer
        if not isinstance(buffer, DRAGBuffer) or not buffer.pixel_mode:
            raise ValueError("GoalFrontierCallback needs a DRAGBuffer on a LatentGoalWrapper env")
        self.buffer = buffer
        self.latent_env = buffer.latent_wrapper
        venv = self.latent_env.venv
        if not venv.has_attr("cell_index_of"):
            raise ValueError("GoalFrontierCallback needs an env with cells (cell_index_of), e.g. sb3_drag/PixelMaze1-v0")
        states = venv.env_method("sample_valid_states", self.n_reference, REFERENCE_SEED, indices=[0])[0]
        self._reference_frames = venv.env_method("render_states", states, indices=[0])[0]
        self._reference_cells = self._cells_of(states)
        self._n_cells = len(venv.get_attr("cells", indices=[0])[0])
        self._encode_reference()

    def _cells_of(self, states: np.ndarray) -> np.ndarray:
        return np.asarray(self.latent_env.venv.env_method("cell_index_of", states, indices=[0])[0], dtype=np.int64)

    def _encode_reference(self) -> None:
        """The reference states in the agent's current coordinates (they change only at a phase)."""
        representation = self.latent_env.representation
        self._phase = representation.n_phases
        self._reference_latents = representation.encode(self._reference_frames)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if self.latent_env.representation.n_phases == self._phase:
            return
        goals, reached = self.latent_env.pop_finished_goals()  # drawn in the coordinates before the phase
        stored = self.buffer.stored_states()
        if stored is not None and len(goals):
            cells = nearest_cells(goals, self._reference_latents, self._reference_cells)
            self.last_stats = frontier_statistics(cells, reached, self._cells_of(stored), self._n_cells, self.rare)
            for key, value in self.last_stats.items():
                self.logger.record(key, value)
            if self.verbose:
                print(
                    f"goals before phase {self.latent_env.representation.n_phases}: "
                    + ", ".join(f"{k.split('/')[1]}={v:.3g}" for k, v in self.last_stats.items())
                )
        self._encode_reference()

"""What the agent does, in SB3's logger: the signs of a pinned, saturated or reward-blind agent.

A run that does not learn usually shows it here long before the coverage evaluation: the
actor's outputs sit at the action bounds, the point stops moving (pressed against a wall), or
the latent reward fires for every transition (a collapsed latent space) or for none.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_drag.buffer import DRAGBuffer

#: an action component counts as saturated at this fraction of its bound ([-1, 1]-scaled)
SATURATION = 0.99
#: a step whose frame did not change counts as pinned when an action component reached this
#: fraction of its bound (pushing into a wall), not when the agent chose to (nearly) stand still
PUSH = 0.5


class AgentDiagnosticsCallback(BaseCallback):
    """Logs ``diagnostics/*`` to SB3's logger (tensorboard, ``progress.csv``).

    Per step (averaged between two log dumps):

    - ``saturated_actions``: fraction of action components with ``|a| >= 0.99`` of the bound
      (the actions the buffer stores, noise included);
    - ``unchanged_frames``: fraction of steps whose frame did not change (pinned, or standing
      still: an action below ~0.1 of the bound moves the point by less than a pixel at 48 px);
    - ``pinned_steps``: fraction of steps whose frame did not change although an action
      component reached half its bound (the point pressed against a wall);
    - ``latent_success``: the share of the training goals reached (latent success), over the goals
      whose pursuit ended (``info["goal_finished"]``: at an episode's end, or at a success with
      ``new_goal_on_success``, where a reached goal gives way to a new one within the episode).

    Every ``sample_freq`` steps, from the replay buffer:

    - ``real_reward`` / ``relabelled_reward``: mean latent reward of ``n_samples`` stored
      transitions with their own goal and with a hindsight goal;
    - ``latent_std``: std of the stored latents (compare with the success radius δ).

    The buffer statistics leave numpy's global random stream untouched, so a run's training
    is the same with and without this callback.

    :param sample_freq: agent steps between two buffer statistics
    :param n_samples: transitions drawn for the reward rates
    """

    model: OffPolicyAlgorithm  # it reads the replay buffer

    def __init__(self, sample_freq: int = 1000, n_samples: int = 1024, verbose: int = 0) -> None:
        super().__init__(verbose)
        if sample_freq < 1 or n_samples < 1:
            raise ValueError(f"sample_freq and n_samples must be >= 1, got {sample_freq} and {n_samples}")
        self.sample_freq = sample_freq
        self.n_samples = n_samples
        self._next_sample = 0

    def _init_callback(self) -> None:
        buffer = self.model.replay_buffer
        if not isinstance(buffer, DRAGBuffer) or not buffer.pixel_mode:
            raise ValueError("AgentDiagnosticsCallback needs a DRAGBuffer on a LatentGoalWrapper env")
        self.buffer = buffer
        self._next_sample = (self.model.num_timesteps // self.sample_freq + 1) * self.sample_freq  # same on resume

    def _on_step(self) -> bool:
        actions = np.asarray(self.locals["buffer_actions"])
        self.logger.record_mean("diagnostics/saturated_actions", float(np.mean(np.abs(actions) >= SATURATION)))
        infos = self.locals["infos"]
        unchanged = np.array([np.array_equal(info["obs_frame"], info["next_frame"]) for info in infos])
        pushing = np.abs(actions.reshape(len(infos), -1)).max(axis=1) >= PUSH
        self.logger.record_mean("diagnostics/unchanged_frames", float(np.mean(unchanged)))
        self.logger.record_mean("diagnostics/pinned_steps", float(np.mean(unchanged & pushing)))
        for info in infos:
            if info["goal_finished"]:
                self.logger.record_mean("diagnostics/latent_success", float(info["is_success"]))
        if self.num_timesteps >= self._next_sample:
            self._next_sample = (self.num_timesteps // self.sample_freq + 1) * self.sample_freq
            self.record_buffer_statistics()
        return True

    def record_buffer_statistics(self) -> None:
        """Reward rates and latent std of the replay buffer, logged now."""
        if self.buffer.size() == 0:
            return
        state = np.random.get_state()
        try:
            real, relabelled = self.buffer.reward_rates(self.n_samples)
        finally:
            np.random.set_state(state)
        self.logger.record("diagnostics/real_reward", real)
        self.logger.record("diagnostics/relabelled_reward", relabelled)
        self.logger.record("diagnostics/latent_std", self.buffer.latent_std())

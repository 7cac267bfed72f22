"""TD3 policies with the exploration and actor regularisation of the HER reference implementation.

Andrychowicz et al. 2017 (HER), App. A / OpenAI baselines ``her``: the DDPG actor objective is
``-Q(s, π(s)) + action_l2 · mean(π(s)²)`` (``action_l2 = 1``), and during training a fraction
``random_eps = 0.3`` of the actions is drawn uniformly. Without either, a TD3 actor on a flat or
misleading critic drifts to the tanh bounds, where its gradient vanishes and it stays: the point
is then pressed against a wall for the rest of the run (``sb3_drag.diagnostics`` shows it).
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.td3.policies import MultiInputPolicy


class ActionPenaltyCritic(ContinuousCritic):
    """A critic whose ``q1_forward``, TD3's actor objective, subtracts ``action_l2 · mean(a²)``.

    TD3 calls ``q1_forward`` only for the actor loss; the critic's own training (``forward``) and
    its target are unchanged.

    :param action_l2: weight of the penalty on the [-1, 1]-scaled actions (HER: 1.0)
    """

    def __init__(self, *args: Any, action_l2: float = 0.0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.action_l2 = action_l2

    def q1_forward(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        q = super().q1_forward(obs, actions)
        return q - self.action_l2 * actions.pow(2).mean(dim=1, keepdim=True)


class ExplorationPolicy(MultiInputPolicy):
    """TD3's ``MultiInputPolicy`` with HER's action penalty and random exploratory actions.

    Example (``zoo_configs/td3.yml`` uses it at the cpu scale)::

        >>> import sb3_drag.policies
        >>> from stable_baselines3 import TD3
        >>> from stable_baselines3.common.envs import BitFlippingEnv
        >>> env = BitFlippingEnv(n_bits=4, continuous=True)
        >>> model = TD3(sb3_drag.policies.ExplorationPolicy, env, policy_kwargs={"action_l2": 1.0})
        >>> model.critic.action_l2
        1.0

    :param action_l2: weight of ``mean(π(s)²)`` in the actor loss ([-1, 1]-scaled actions; HER: 1.0)
    :param random_action_prob: probability that a training action (``deterministic=False``) is
        drawn uniformly from the action space instead of the actor's (HER's ``random_eps``: 0.3);
        evaluation (``deterministic=True``) never explores
    """

    def __init__(self, *args: Any, action_l2: float = 0.0, random_action_prob: float = 0.0, **kwargs: Any) -> None:
        if action_l2 < 0:
            raise ValueError(f"action_l2 must be >= 0, got {action_l2}; HER uses 1.0")
        if not 0.0 <= random_action_prob <= 1.0:
            raise ValueError(f"random_action_prob must be in [0, 1], got {random_action_prob}; HER uses 0.3")
        self.action_l2 = action_l2
        self.random_action_prob = random_action_prob
        super().__init__(*args, **kwargs)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return ActionPenaltyCritic(**critic_kwargs, action_l2=self.action_l2).to(self.device)

    def set_training_mode(self, mode: bool) -> None:
        """SB3's, skipped when the actor and the critic are in ``mode`` already.

        SB3 calls it before every action and every ``train``, and it walks all ~40 submodules each
        time; these networks have no dropout or batch norm, so the mode changes nothing they compute.
        """
        if not (self.training == self.actor.training == self.critic.training == mode):
            super().set_training_mode(mode)

    def _predict(self, observation: Any, deterministic: bool = False) -> th.Tensor:
        actions = super()._predict(observation, deterministic)
        if deterministic or self.random_action_prob == 0:
            return actions
        explore = th.rand(actions.shape[0], 1, device=actions.device) < self.random_action_prob
        return th.where(explore, th.rand_like(actions) * 2 - 1, actions)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(action_l2=self.action_l2, random_action_prob=self.random_action_prob)
        return data

"""ExplorationPolicy: HER's action penalty in TD3's actor loss and random exploratory actions."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.envs import BitFlippingEnv

from sb3_drag.policies import ExplorationPolicy


def make_model(**policy_kwargs) -> TD3:
    env = BitFlippingEnv(n_bits=4, continuous=True)
    return TD3(ExplorationPolicy, env, policy_kwargs=policy_kwargs, seed=0, learning_starts=0)


def test_actor_objective_is_q1_minus_the_action_penalty() -> None:
    model = make_model(action_l2=0.7)
    obs, _ = model.policy.obs_to_tensor(model.env.reset())
    actions = torch.rand(1, 4) * 2 - 1
    plain = super(type(model.critic), model.critic).q1_forward(obs, actions)
    torch.testing.assert_close(model.critic.q1_forward(obs, actions), plain - 0.7 * actions.pow(2).mean(dim=1, keepdim=True))
    q1, _ = model.critic(obs, actions)  # the critic's own estimate is unchanged
    torch.testing.assert_close(q1, plain)


@pytest.mark.parametrize("action_l2", [0.0, 1.0])
def test_on_a_flat_critic_only_the_penalty_moves_the_actor(action_l2: float) -> None:
    """A flat critic gives the actor no gradient; the penalty pulls its outputs towards 0."""
    model = make_model(action_l2=action_l2)
    for p in model.critic.parameters():
        p.data.zero_()
    obs, _ = model.policy.obs_to_tensor(model.env.reset())
    with torch.no_grad():
        model.actor.mu[-2].bias.fill_(1.0)  # outputs near tanh(1) = 0.76
    start = model.actor(obs).abs().mean().item()
    for _ in range(100):
        loss = -model.critic.q1_forward(obs, model.actor(obs)).mean()
        model.actor.optimizer.zero_grad()
        loss.backward()
        model.actor.optimizer.step()
    end = model.actor(obs).abs().mean().item()
    if action_l2 == 0:
        assert end == pytest.approx(start)
    else:
        assert end < 0.5 * start


def test_random_actions_only_when_not_deterministic() -> None:
    model = make_model(random_action_prob=1.0)
    obs = model.env.reset()
    deterministic = [model.predict(obs, deterministic=True)[0] for _ in range(5)]
    assert all(np.array_equal(a, deterministic[0]) for a in deterministic)
    explored = np.stack([model.predict(obs, deterministic=False)[0] for _ in range(200)])
    assert explored.min() < -0.9 and explored.max() > 0.9  # uniform over the action space
    assert abs(explored.mean()) < 0.1


def test_random_action_fraction() -> None:
    model = make_model(random_action_prob=0.3)
    obs = model.env.reset()
    greedy = model.predict(obs, deterministic=True)[0]
    explored = np.stack([model.predict(obs, deterministic=False)[0] for _ in range(2000)])
    fraction = np.mean(np.any(explored != greedy, axis=-1))
    assert 0.25 < fraction < 0.35


def test_settings_survive_save_and_load(tmp_path) -> None:
    model = make_model(action_l2=0.5, random_action_prob=0.2)
    model.save(tmp_path / "model")
    loaded = TD3.load(tmp_path / "model")
    assert loaded.policy.random_action_prob == 0.2 and loaded.critic.action_l2 == 0.5


@pytest.mark.parametrize(
    "kwargs, match", [({"action_l2": -1.0}, "action_l2"), ({"random_action_prob": 1.5}, "random_action_prob")]
)
def test_bad_settings_are_rejected(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        make_model(**kwargs)

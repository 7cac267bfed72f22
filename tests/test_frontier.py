"""Where the training goals lie (``sb3_drag.zoo.frontier``), and the data it reads: the buffer's true
states and the wrapper's log of finished goals."""

from __future__ import annotations

import numpy as np
import pytest
from latent_agent import make_agent

from sb3_drag import RepresentationCallback, RepresentationSchedule
from sb3_drag.zoo.frontier import GoalFrontierCallback, frontier_statistics, nearest_cells


def test_nearest_cells_reads_each_goal_as_its_nearest_reference_state() -> None:
    reference = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 5.0]])
    cells = np.array([7, 3, 9])
    goals = np.array([[0.1, -0.2], [0.9, 0.4], [0.0, 3.0], [-4.0, 9.0]])
    assert nearest_cells(goals, reference, cells).tolist() == [7, 3, 9, 9]


def test_frontier_statistics_by_hand() -> None:
    # 4 cells; the buffer: 990 states in cell 0, 10 in cell 1 (1 %: not rare), 0 in cell 2, 0 in cell 3
    buffer_cells = np.array([0] * 990 + [1] * 10)
    goal_cells = np.array([0, 0, 1, 2, 2, 3])
    reached = np.array([True, True, False, True, False, False])
    stats = frontier_statistics(goal_cells, reached, buffer_cells, n_cells=4, rare=0.01)
    assert stats["goals/n"] == 6
    assert stats["goals/rare_share"] == pytest.approx(3 / 6)  # cells 2, 2, 3
    assert stats["goals/unvisited_share"] == pytest.approx(3 / 6)
    assert stats["goals/rare_success"] == pytest.approx(1 / 3)
    assert stats["goals/success"] == pytest.approx(3 / 6)
    assert stats["goals/rare_cells"] == pytest.approx(2 / 4)
    # cell 1 becomes rare when its share is below the threshold; no rare goal gives a NaN success
    assert frontier_statistics(goal_cells, reached, buffer_cells, 4, rare=0.02)["goals/rare_share"] == pytest.approx(4 / 6)
    assert np.isnan(frontier_statistics(np.array([0]), np.array([True]), buffer_cells, 4)["goals/rare_success"])


def test_the_buffer_keeps_the_true_states_through_save_and_load(tmp_path) -> None:
    _, env, model = make_agent("rig", n_envs=2)
    model.learn(120)
    states = model.replay_buffer.stored_states()
    assert states is not None and states.shape == (120, 2)
    for i, inner in enumerate(env.venv.envs):  # 60 steps an env, T = 50: no episode ended at the last one
        np.testing.assert_allclose(states[-2 + i], (inner.unwrapped._x, inner.unwrapped._y), rtol=1e-6)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    _, _, model2 = make_agent("rig", n_envs=2)
    model2.load_replay_buffer(tmp_path / "buffer.pkl")
    np.testing.assert_array_equal(model2.replay_buffer.stored_states(), states)


def test_the_wrapper_logs_every_finished_goal_and_keeps_the_log_in_its_state() -> None:
    # δ huge: every step reaches the goal, so each step ends one goal per env (new_goal_on_success)
    _, env, _ = make_agent("rig", n_envs=2, new_goal_on_success=True, distance_threshold=1e6)
    obs = env.reset()
    given = [obs["desired_goal"].copy()]
    for _ in range(3):
        obs, *_ = env.step(np.zeros((2, 2), np.float32))
        given.append(obs["desired_goal"].copy())
    state = env.state_dict()
    goals, reached = env.pop_finished_goals()
    np.testing.assert_array_equal(goals, np.concatenate(given[:3]))
    assert reached.all() and len(env.pop_finished_goals()[0]) == 0
    env.load_state_dict(state)
    np.testing.assert_array_equal(env.pop_finished_goals()[0], goals)


def test_the_callback_logs_the_goals_of_each_phase_in_a_real_run() -> None:
    rep, env, model = make_agent("drag", n_envs=2)
    frontier = GoalFrontierCallback(n_reference=200)
    phases = RepresentationCallback(rep, RepresentationSchedule(every=200), n_shift_states=0)
    model.learn(900, callback=[phases, frontier])
    stats = frontier.last_stats
    assert rep.n_phases >= 3 and stats["goals/n"] > 0
    for key in ("goals/rare_share", "goals/unvisited_share", "goals/success", "goals/rare_cells"):
        assert 0.0 <= stats[key] <= 1.0
    assert stats["goals/unvisited_share"] <= stats["goals/rare_share"]
    # 48-px maze, 200 uniform valid reference states: the env's cells are known to the callback
    assert frontier._n_cells == 25 and set(np.unique(frontier._reference_cells)) <= set(range(25))


def test_the_callback_refuses_an_env_without_cells() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    class NoCells(DummyVecEnv):
        def has_attr(self, attr_name: str) -> bool:
            return attr_name != "cell_index_of" and super().has_attr(attr_name)

    rep, env, model = make_agent("rig", n_envs=1)
    env.venv.__class__ = NoCells
    with pytest.raises(ValueError, match="needs an env with cells"):
        model.learn(10, callback=GoalFrontierCallback())

"""Goal-selection strategies (paper §4.2)."""

from __future__ import annotations

from typing import Any

from sb3_drag.goals.base import GoalStrategy, LatentSampler, PriorGoalStrategy

GOAL_STRATEGIES: dict[str, type[GoalStrategy]] = {"prior": PriorGoalStrategy}


def make_goal_strategy(name: str, **kwargs: Any) -> GoalStrategy:
    """Build a goal strategy by name (``prior``, ...) with its settings."""
    if name not in GOAL_STRATEGIES:
        raise ValueError(f"unknown goal_strategy {name!r}; choose one of {sorted(GOAL_STRATEGIES)}")
    return GOAL_STRATEGIES[name](**kwargs)


__all__ = ["GOAL_STRATEGIES", "GoalStrategy", "LatentSampler", "PriorGoalStrategy", "make_goal_strategy"]

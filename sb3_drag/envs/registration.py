"""Registers the ``sb3_drag/...`` Gymnasium ids (called on ``import sb3_drag``)."""

from __future__ import annotations

import gymnasium as gym


def register_envs() -> None:
    """Register every sb3_drag env id once; safe to call repeatedly."""
    # Maze ids are added by sb3_drag.envs.maze (issue 2); MuJoCo ids by the robotics envs (issue 6).

"""Registers the ``sb3_drag/...`` Gymnasium ids (called on ``import sb3_drag``).

Entry points are strings, so registering imports neither the maze code nor MuJoCo.
"""

from __future__ import annotations

import gymnasium as gym

#: paper order Maze 1-4 -> layout name in ``envs/data/mazes.json``
MAZE_IDS: dict[str, str] = {
    "sb3_drag/PixelMaze1-v0": "square_pbcs_0",
    "sb3_drag/PixelMaze2-v0": "square_pbcs_1",
    "sb3_drag/PixelMaze3-v0": "snail",
    "sb3_drag/PixelMaze4-v0": "snake",
}

#: Gymnasium-Robotics PointMaze maps rendered from pixels -> (map name, horizon)
POINT_MAZE_IDS: dict[str, tuple[str, int]] = {
    "sb3_drag/PixelPointMaze-UMaze-v0": ("UMaze", 300),
    "sb3_drag/PixelPointMaze-Medium-v0": ("Medium", 600),
    "sb3_drag/PixelPointMaze-Large-v0": ("Large", 800),
}


def register_envs() -> None:
    """Register every sb3_drag env id once; safe to call repeatedly."""
    for env_id, maze in MAZE_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="sb3_drag.envs.maze:PixelMazeEnv", max_episode_steps=50, kwargs={"maze": maze})
    if "sb3_drag/PixelReachHardWalls-v0" not in gym.registry:
        gym.register(
            "sb3_drag/PixelReachHardWalls-v0",
            entry_point="sb3_drag.envs.reach_hard_walls:PixelReachHardWallsEnv",
            max_episode_steps=300,
        )
    for env_id, (maze_map, horizon) in POINT_MAZE_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                env_id,
                entry_point="sb3_drag.envs.point_maze:PixelPointMazeEnv",
                max_episode_steps=horizon,
                kwargs={"maze_map": maze_map},
            )

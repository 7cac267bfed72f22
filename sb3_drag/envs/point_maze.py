"""Gymnasium-Robotics PointMaze seen from above as an RGB image (gym ids
``sb3_drag/PixelPointMaze-UMaze-v0``, ``-Medium-v0``, ``-Large-v0``).

The physics is Gymnasium-Robotics' ``PointMazeEnv`` (a force-actuated ball, walls of unit
blocks), unchanged. The image comes from an orthographic camera straight above the maze
that covers the whole map, with the red goal sphere made transparent: the agent only sees
the maze and the green ball.
"""

from __future__ import annotations

import copy
from typing import Any

from sb3_drag.envs.mujoco_gl import FreeCamera, configure_mujoco_gl, silence_robotics_notice

configure_mujoco_gl()  # before mujoco and gymnasium_robotics are imported
silence_robotics_notice()

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402
from gymnasium_robotics.envs.maze.maps import LARGE_MAZE, MEDIUM_MAZE, U_MAZE  # noqa: E402
from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv  # noqa: E402

from sb3_drag.envs.base import DEFAULT_IMAGE_SIZE, check_image_size, check_render_mode, check_state_count  # noqa: E402
from sb3_drag.envs.mujoco_env import MujocoPixelEnv  # noqa: E402
from sb3_drag.envs.registration import POINT_MAZE_IDS  # noqa: E402

#: map name -> Gymnasium-Robotics layout (1 = wall block, 0 = free cell; row 0 is the top)
MAZE_MAPS: dict[str, list[list[int | str]]] = {"UMaze": U_MAZE, "Medium": MEDIUM_MAZE, "Large": LARGE_MAZE}
#: map name -> episode length T of the registered id (Gymnasium-Robotics' PointMaze_*-v3 values)
HORIZONS: dict[str, int] = {name: horizon for name, horizon in POINT_MAZE_IDS.values()}
#: largest ``ball_scale``: the ball drawn with a radius of 0.5 is as wide as a cell
MAX_BALL_SCALE = 2.5


class PixelPointMazeEnv(MujocoPixelEnv):
    """A Gymnasium-Robotics PointMaze map observed from straight above as an RGB image.

    - State: the ball's position (x, y), float64, in Gymnasium-Robotics' coordinates (cell
      size 1, map centred on the origin); ``info["state"]`` holds it after ``reset`` and ``step``.
    - Action: the force (fx, fy) in ``[-1, 1]^2``, as in ``PointMaze_*-v3``.
    - Observation: uint8 (image_size, image_size, 3), an orthographic top-down view whose side
      spans the larger side of the map (x to the right, y up). The goal sphere is transparent.
    - Start: the cell ``start_cell`` (by default the bottom-left free cell), plus Gymnasium-
      Robotics' uniform noise of ±0.25 per axis.
    - Reward 0.0 and never terminated: the latent reward comes from the wrapper layer and the
      registered ids truncate at Gymnasium-Robotics' horizons (UMaze 300, Medium 600, Large 800).
    - Success threshold 0.45: Gymnasium-Robotics' own (``d <= 0.45`` in its sparse reward and
      ``info["success"]``), so coverage numbers read like the usual PointMaze success rates.
    - Valid states: uniform over the free cells, at least the ball's radius (0.1) from any wall
      block, i.e. every position the ball can occupy.

    :param maze_map: ``"UMaze"``, ``"Medium"`` or ``"Large"`` (Gymnasium-Robotics' maps)
    :param image_size: side of the square observation in pixels, at least 32 (default: 48, the cpu scale; 82 as in the paper)
    :param start_cell: (row, column) of the start cell in the map (row 0 at the top);
        ``None`` for the free cell nearest the bottom-left corner
    :param render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the observation)
    :param ball_scale: the drawn ball's radius as a multiple of the model's (the site ``particle_site``,
        0.2), in [1, 2.5]: a rendering option only, the physics keeps the ball's size. At 48 px the
        UMaze's ball is a dot of ~8 pixels, too small for the VAE to see (``python -m sb3_drag.check``)
    :param ball_rgba: the drawn ball's colour (r, g, b, a in [0, 1]); ``None`` keeps the model's green
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}
    success_threshold = 0.45
    state_dim = 2
    state_name = "a ball position (x, y)"

    def __init__(
        self,
        maze_map: str = "UMaze",
        image_size: int = DEFAULT_IMAGE_SIZE,
        start_cell: tuple[int, int] | None = None,
        render_mode: str | None = None,
        ball_scale: float = 1.0,
        ball_rgba: tuple[float, float, float, float] | None = None,
    ) -> None:
        if maze_map not in MAZE_MAPS:
            raise ValueError(f"maze_map must be one of {sorted(MAZE_MAPS)}, got {maze_map!r}")
        image_size = check_image_size(image_size)
        check_render_mode(render_mode, self.metadata["render_modes"])
        layout = np.array([[1 if cell == 1 else 0 for cell in row] for row in MAZE_MAPS[maze_map]])
        self.start_cell = self._check_start_cell(layout, start_cell)
        self.maze_map = maze_map
        self.horizon = HORIZONS[maze_map]
        self.image_size = image_size
        self.render_mode = render_mode
        self.point_maze = PointMazeEnv(maze_map=MAZE_MAPS[maze_map], continuing_task=True, reset_target=False)
        maze = self.point_maze.maze
        self._model = self.point_maze.point_env.model
        self._data = self.point_maze.point_env.data
        self._model.site_rgba[self.point_maze.target_site_id, 3] = 0.0
        #: centres (k, 2) of the wall blocks and of the free cells, and half a cell
        self.wall_centres = np.array([maze.cell_rowcol_to_xy(rc) for rc in np.argwhere(layout == 1)])
        self.free_centres = np.array([maze.cell_rowcol_to_xy(rc) for rc in np.argwhere(layout == 0)])
        self._half_cell = 0.5 * maze.maze_size_scaling
        self.ball_radius = float(self._model.geom("particle_geom").size[0])
        #: the map's area: x in [-w/2, w/2], y in [-h/2, h/2]
        self.extent = np.array([maze.map_width, maze.map_length]) * maze.maze_size_scaling
        # an orthographic free camera (MuJoCo 3.3) sees as much as the perspective one would at
        # the look-at point: a height of 2 * distance * tan(fovy / 2); make that the map's larger side
        half_fovy = np.deg2rad(self._model.vis.global_.fovy) / 2
        distance = float(self.extent.max()) / (2 * np.tan(half_fovy))
        camera = FreeCamera(lookat=(0.0, 0.0, 0.0), distance=distance, azimuth=90.0, elevation=-90.0, orthographic=True)
        drawn = self._drawn_model(ball_scale, ball_rgba)
        self._setup_rendering(drawn, self._model, camera, str(camera))
        self.observation_space = spaces.Box(0, 255, (self.image_size, self.image_size, 3), np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        cell = np.array(self.start_cell)
        # the (invisible) goal is put in the start cell: Gymnasium-Robotics needs one
        obs, _ = self.point_maze.reset(seed=seed, options={"reset_cell": cell, "goal_cell": cell})
        return self._current_frame(), {"state": obs["achieved_goal"].copy()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be 2 finite numbers (fx, fy), got {action!r}")
        obs, *_ = self.point_maze.step(action)
        return self._current_frame(), 0.0, False, False, {"state": obs["achieved_goal"].copy()}

    def close(self) -> None:
        super().close()
        self.point_maze.close()

    # ------------------------------------------------------------------ evaluation API
    def sample_valid_states(self, n: int, seed: int | None = None) -> np.ndarray:
        """``n`` positions uniform over the free cells, at least the ball's radius from any wall.

        :param n: number of states (>= 0)
        :param seed: seed of the draw; the same seed gives the same states
        :return: float64 (n, 2)
        """
        n = check_state_count(n)
        rng = np.random.default_rng(seed)
        points = np.empty((0, 2))
        while len(points) < n:
            # every free cell has the same area, so a uniform cell then a uniform point in it is uniform
            cells = self.free_centres[rng.integers(len(self.free_centres), size=2 * int(n))]
            candidates = cells + rng.uniform(-self._half_cell, self._half_cell, size=cells.shape)
            points = np.concatenate([points, candidates[self.wall_distance(candidates) >= self.ball_radius]])
        return points[: int(n)]

    def wall_distance(self, states: np.ndarray) -> np.ndarray:
        """Distance (n,) of each position (n, 2) to the nearest wall block; 0 inside a block."""
        gap = np.abs(np.asarray(states, dtype=np.float64)[:, None, :] - self.wall_centres[None]) - self._half_cell
        return np.linalg.norm(np.maximum(gap, 0.0), axis=-1).min(axis=1)

    # ------------------------------------------------------------------ helpers
    def _drawn_model(self, ball_scale: float, ball_rgba: tuple[float, float, float, float] | None) -> mujoco.MjModel:
        """The model the renderer draws: the physics model, or a copy with the ball drawn larger or recoloured."""
        if not (isinstance(ball_scale, int | float) and 1.0 <= ball_scale <= MAX_BALL_SCALE):
            raise ValueError(f"ball_scale must be a number in [1, {MAX_BALL_SCALE}], got {ball_scale!r}; e.g. 2.0")
        rgba = None if ball_rgba is None else np.asarray(ball_rgba, dtype=np.float64)
        if rgba is not None and (rgba.shape != (4,) or not np.all((rgba >= 0) & (rgba <= 1))):
            raise ValueError(f"ball_rgba must be 4 numbers in [0, 1] (r, g, b, a) or None, got {ball_rgba!r}")
        if ball_scale == 1.0 and rgba is None:
            return self._model
        drawn = copy.deepcopy(self._model)  # same structure, so it draws the physics model's data
        ball = drawn.site("particle_site")  # what is drawn of the ball (its geom is transparent)
        ball.size[0] *= ball_scale
        ball.rgba[:] = ball.rgba if rgba is None else rgba
        return drawn

    def _physics(self) -> mujoco.MjData:
        return self._data

    def _place(self, data: mujoco.MjData, state: np.ndarray) -> None:
        data.qpos[:2] = state
        data.qvel[:] = 0.0
        mujoco.mj_forward(self._model, data)

    def _check_states(self, states: np.ndarray) -> np.ndarray:
        """``states`` as float64 (n, 2) inside the map and outside the wall blocks, or a ValueError."""
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != 2:
            raise ValueError(f"states must be an array of shape (n, 2) of ball positions (x, y), got shape {states.shape}")
        half = self.extent / 2
        if not np.all(np.abs(states) < half):
            raise ValueError(f"states must lie strictly inside the map {tuple(-half)}..{tuple(half)} (and not be NaN)")
        if np.any(self.wall_distance(states) <= 0.0):
            raise ValueError(
                f"states must not be inside a wall block; got {states[self.wall_distance(states) <= 0.0][:3].tolist()}"
            )
        return states

    @staticmethod
    def _check_start_cell(layout: np.ndarray, start_cell: tuple[int, int] | None) -> tuple[int, int]:
        free = np.argwhere(layout == 0)
        if start_cell is None:
            bottom = free[free[:, 0] == free[:, 0].max()]
            return int(bottom[0, 0]), int(bottom[:, 1].min())
        try:
            row, col = (int(v) for v in start_cell)
        except (TypeError, ValueError) as e:
            raise TypeError(f"start_cell must be a (row, column) pair of ints or None, got {start_cell!r}") from e
        if not (0 <= row < layout.shape[0] and 0 <= col < layout.shape[1]) or layout[row, col] == 1:
            free_cells = [(int(r), int(c)) for r, c in free]
            raise ValueError(
                f"start_cell must be a free cell (row, column) of the map, one of {free_cells}, got {start_cell!r}"
            )
        return row, col

"""The paper's four pixel toy mazes (gym ids ``sb3_drag/PixelMaze1-v0`` ... ``PixelMaze4-v0``).

Paper: Castanet et al. 2025, §4 and App. A.1 ("Pixel continuous PointMazes", after
Trott et al. 2019): a point moves in a 5x5-cell maze, seen from above as an RGB image
with the agent as a red square; episodes start in the bottom-left cell and last T = 50.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_drag.envs.base import (
    DEFAULT_IMAGE_SIZE,
    PAPER_IMAGE_SIZE,
    PixelEnv,
    check_image_size,
    check_render_mode,
    check_state_count,
)
from sb3_drag.envs.maze_geometry import MazeGeometry

# the sizes below are given at the paper's resolution (PAPER_IMAGE_SIZE) and scale with the image
#: side of the agent's square at 82 px (the precursor code's 10x10 px red square)
AGENT_SIDE_AT_82 = 10
#: wall thickness at 82 px
WALL_WIDTH_AT_82 = 2

WHITE = np.array([255, 255, 255], dtype=np.uint8)
BLACK = np.array([0, 0, 0], dtype=np.uint8)
RED = np.array([255, 0, 0], dtype=np.uint8)


class MazeCanvas:
    """Draws a maze seen from above: the walls once (cached background), the agent per frame.

    The maze area ``[low, high]`` is mapped onto the whole image, x to the right and y up.
    Walls are black on white, the agent a red square of side ``~10 * image_size / 82`` px.

    :param geometry: the maze to draw
    :param image_size: side of the square image in pixels
    """

    def __init__(self, geometry: MazeGeometry, image_size: int) -> None:
        self.image_size = image_size
        self.low_x, self.low_y = (float(v) for v in geometry.low)
        self.high_x, self.high_y = (float(v) for v in geometry.high)
        #: pixels per maze unit along x and along y
        self.scale_x = image_size / (self.high_x - self.low_x)
        self.scale_y = image_size / (self.high_y - self.low_y)
        self.agent_side = max(2, round(AGENT_SIDE_AT_82 * image_size / PAPER_IMAGE_SIZE))
        self.wall_width = max(1, round(WALL_WIDTH_AT_82 * image_size / PAPER_IMAGE_SIZE))
        #: the maze without the agent, uint8 (image_size, image_size, 3)
        self.background = self._draw_walls(geometry.walls)
        self.background.flags.writeable = False
        self._offsets = np.arange(self.agent_side)

    def _wall_span(self, a: float, b: float) -> tuple[int, int]:
        """Pixel range [start, stop) of a wall from image coordinate a to b (a <= b), thickened."""
        start = min(max(round(a - self.wall_width / 2), 0), self.image_size - self.wall_width)
        stop = max(min(round(b + self.wall_width / 2), self.image_size), start + self.wall_width)
        return start, stop

    def _draw_walls(self, walls: np.ndarray) -> np.ndarray:
        image = np.empty((self.image_size, self.image_size, 3), dtype=np.uint8)
        image[:] = WHITE
        for (x0, y0), (x1, y1) in walls:
            cols = self._wall_span(*sorted(((x0 - self.low_x) * self.scale_x, (x1 - self.low_x) * self.scale_x)))
            rows = self._wall_span(*sorted(((self.high_y - y0) * self.scale_y, (self.high_y - y1) * self.scale_y)))
            image[rows[0] : rows[1], cols[0] : cols[1]] = BLACK
        return image

    def agent_corner(self, x: Any, y: Any) -> tuple[Any, Any]:
        """Top-left pixel (row, col) of the agent's square at state (x, y); floats or arrays."""
        half = self.agent_side / 2
        row = np.floor((self.high_y - y) * self.scale_y - half)
        col = np.floor((x - self.low_x) * self.scale_x - half)
        return row, col

    def frame(self, x: float, y: float) -> np.ndarray:
        """The image at state (x, y): a copy of the background with the agent blitted."""
        row, col = self.agent_corner(x, y)
        row, col = int(row), int(col)
        image = self.background.copy()
        image[max(row, 0) : row + self.agent_side, max(col, 0) : col + self.agent_side] = RED
        return image

    def frames(self, states: np.ndarray) -> np.ndarray:
        """The images at many states (n, 2) -> uint8 (n, H, W, 3), without a loop over states."""
        n = len(states)
        images = np.empty((n, self.image_size, self.image_size, 3), dtype=np.uint8)
        images[:] = self.background
        row, col = self.agent_corner(states[:, 0], states[:, 1])
        # clipping the square's pixel indices to the image draws exactly its visible part
        rows = np.clip(row.astype(np.int64)[:, None] + self._offsets, 0, self.image_size - 1)
        cols = np.clip(col.astype(np.int64)[:, None] + self._offsets, 0, self.image_size - 1)
        images[np.arange(n)[:, None, None], rows[:, :, None], cols[:, None, :]] = RED
        return images


class PixelMazeEnv(PixelEnv):
    """A point in one of the paper's 5x5 toy mazes, observed from above as an RGB image.

    Paper: Castanet et al. 2025, App. A.1 (Maze 1-4 = ``square_pbcs_0``, ``square_pbcs_1``,
    ``snail``, ``snake``).

    - State: the continuous position (x, y), float64, in ``[-0.5, 4.5]^2``; cell centres
      are the integer points. ``info["state"]`` holds it after ``reset`` and ``step``.
    - Action: a displacement (dx, dy), clipped to ``[-0.95, 0.95]^2``; a move that meets a
      wall stops there and slides along it (:meth:`MazeGeometry.move`).
    - Observation: uint8 (image_size, image_size, 3): black walls on white, the agent a red
      square. No goal is drawn.
    - Start: uniform in the start cell (bottom-left), at least 0.05 from any wall.
    - Reward 0.0 and never terminated: the latent reward comes from the wrapper layer and
      the registered ids truncate at T = 50.

    The red square's position is quantised to pixels: states closer than one pixel
    (5 / image_size maze units) may give the same image.

    :param maze: layout name, one of :func:`~sb3_drag.envs.maze_geometry.maze_names`
    :param image_size: side of the square observation in pixels, at least 32 (default: 48, the cpu scale; paper: 82)
    :param render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the observation)

    Example:
        >>> import gymnasium as gym
        >>> import sb3_drag
        >>> env = gym.make("sb3_drag/PixelMaze3-v0", image_size=48)
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, obs.dtype.name, info["state"].shape
        ((48, 48, 3), 'uint8', (2,))
        >>> base = env.unwrapped
        >>> goals = base.sample_valid_states(250, seed=1)
        >>> base.render_states(goals).shape
        (250, 48, 48, 3)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    success_threshold = 0.15
    horizon = 50
    state_dim = 2
    #: smallest distance of a start state to any wall
    start_margin = 0.05
    #: smallest distance of a :meth:`sample_valid_states` state to any wall
    valid_margin = 0.1

    def __init__(
        self, maze: str = "square_pbcs_0", image_size: int = DEFAULT_IMAGE_SIZE, render_mode: str | None = None
    ) -> None:
        image_size = check_image_size(image_size)
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.geometry = MazeGeometry(maze)
        self.maze_name = maze
        self.image_size = image_size
        self.render_mode = render_mode
        self.canvas = MazeCanvas(self.geometry, self.image_size)
        self.observation_space = spaces.Box(0, 255, (self.image_size, self.image_size, 3), np.uint8)
        r = self.geometry.action_range
        self.action_space = spaces.Box(-r, r, (2,), np.float32)
        self._x, self._y = (float(v) for v in self.geometry.start_cell)

    # ------------------------------------------------------------------ maze facts
    @property
    def cells(self) -> np.ndarray:
        """Cell centres (25, 2), in the order used by :attr:`cell_adjacency`."""
        return self.geometry.cells

    @property
    def walls(self) -> np.ndarray:
        """Wall segments (n_walls, 2, 2): ``walls[k] = [[x0, y0], [x1, y1]]``."""
        return self.geometry.walls

    @property
    def cell_adjacency(self) -> np.ndarray:
        """Bool (25, 25): ``[a, b]`` when cells a and b share an edge with no wall on it."""
        return self.geometry.cell_adjacency

    @property
    def cell_distance_from_start(self) -> np.ndarray:
        """Number of cell-to-cell moves (25,) from the start cell to each cell."""
        return self.geometry.cell_distance_from_start

    def cell_of(self, states: np.ndarray) -> np.ndarray:
        """Integer coordinates (n, 2) of the cell of each state (n, 2)."""
        return self.geometry.cell_of(self._check_states(states))

    def cell_index_of(self, states: np.ndarray) -> np.ndarray:
        """Index into :attr:`cells` (n,) of the cell of each state (n, 2)."""
        return self.geometry.cell_index_of(self._check_states(states))

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start uniformly in the start cell, at least ``start_margin`` from any wall.

        :param seed: reseeds ``np_random`` (start state and wall push-backs)
        :param options: unused
        :return: the frame and ``{"state": (x, y)}``
        """
        super().reset(seed=seed)
        start = self.geometry.sample_in_cells(self.geometry.start_cell[None], self.start_margin, self.np_random)[0]
        self._x, self._y = float(start[0]), float(start[1])
        return self.canvas.frame(self._x, self._y), {"state": np.array((self._x, self._y))}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move by ``action`` clipped to ``action_range``, stopped and slid by the walls.

        :param action: (dx, dy)
        :return: the frame, reward 0.0, never terminated, not truncated, ``{"state": (x, y)}``
        """
        try:
            dx, dy = float(action[0]), float(action[1])
        except (TypeError, IndexError, ValueError) as e:
            raise ValueError(f"action must be a sequence of 2 numbers (dx, dy), got {action!r}") from e
        if not (dx == dx and dy == dy):
            raise ValueError(f"action must not contain NaN, got {action!r}")
        r = self.geometry.action_range
        dx, dy = min(max(dx, -r), r), min(max(dy, -r), r)
        self._x, self._y = self.geometry.move(self._x, self._y, dx, dy, self.np_random)[-1]
        return self.canvas.frame(self._x, self._y), 0.0, False, False, {"state": np.array((self._x, self._y))}

    # ------------------------------------------------------------------ evaluation API
    def sample_valid_states(self, n: int, seed: int | None = None) -> np.ndarray:
        """``n`` states: a cell drawn uniformly, then a point uniform in it at least 0.1 from walls.

        :param n: number of states (>= 0)
        :param seed: seed of the draw; the same seed gives the same states
        :return: float64 (n, 2)
        """
        n = check_state_count(n)
        rng = np.random.default_rng(seed)
        cells = self.geometry.cells[rng.integers(len(self.geometry.cells), size=int(n))]
        return self.geometry.sample_in_cells(cells, self.valid_margin, rng)

    def render_states(self, states: np.ndarray) -> np.ndarray:
        """The observations at ``states`` (n, 2) -> uint8 (n, H, W, 3), vectorised."""
        return self.canvas.frames(self._check_states(states))

    def set_state(self, state: np.ndarray) -> np.ndarray:
        """Move the point to ``state`` (2,), inside the maze area and not on a wall; return the observation there."""
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (2,):
            raise ValueError(f"state must be an (x, y) position of shape (2,), got shape {state.shape}")
        ((x, y),) = self._check_states(state[None])
        if self.geometry.distance_to_walls(state[None])[0] == 0.0:
            raise ValueError(f"state must not lie on a wall, got {tuple(state)}; use sample_valid_states for valid states")
        self._x, self._y = float(x), float(y)
        return self._current_frame()

    def _current_frame(self) -> np.ndarray:
        return self.canvas.frame(self._x, self._y)

    def _check_states(self, states: np.ndarray) -> np.ndarray:
        """``states`` as float64 (n, 2) inside the maze area, or a ValueError saying what is wrong."""
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != 2:
            raise ValueError(f"states must be an array of shape (n, 2) of (x, y) positions, got shape {states.shape}")
        low, high = self.geometry.low, self.geometry.high
        if not np.all((states > low) & (states < high)):
            raise ValueError(f"states must lie strictly inside the maze area {tuple(low)}..{tuple(high)} (and not be NaN)")
        return states

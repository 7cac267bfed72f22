"""Geometry of the paper's toy mazes: layouts, walls, wall-stopped moves, valid-state sampling.

Paper: Castanet et al. 2025, §4 and App. A.1 (toy mazes after Trott et al. 2019); the
layouts and dynamics follow ``paper-notes.md`` §5.1. Every maze is a grid of unit cells
(centres at integer coordinates) whose walls are unit segments on the half-integer grid
lines. Because one move is at most ``action_range`` < 1 along each axis, it can cross at
most one vertical and one horizontal grid line, so a move is resolved with a couple of
table look-ups instead of a test against every wall.
"""

from __future__ import annotations

import json
import math
from collections import deque
from functools import cache
from importlib import resources
from typing import Any

import numpy as np

#: largest distance a stopped point is pushed back from the wall it hit (drawn uniformly)
REPULSION_MAX = 0.01
#: smallest push-back, so that a stopped point is never exactly on a wall
REPULSION_MIN = 1e-6
#: how many times the rest of a stopped move may continue along a wall
MAX_BOUNCES = 3


@cache
def load_layouts() -> dict[str, dict[str, Any]]:
    """The maze layouts shipped in ``sb3_drag/envs/data/mazes.json``, keyed by name."""
    text = (resources.files("sb3_drag.envs") / "data" / "mazes.json").read_text()
    return json.loads(text)


def maze_names() -> tuple[str, ...]:
    """Names of the shipped mazes, in the paper's order (Maze 1-4)."""
    layouts = load_layouts()
    return tuple(sorted(layouts, key=lambda name: layouts[name]["paper_order"]))


def _segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance of each point (n, 2) to each segment [a_k, b_k] (w, 2) -> (n, w)."""
    ab = b - a
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip((ap * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    return np.linalg.norm(ap - t[..., None] * ab, axis=-1)


class MazeGeometry:
    """Walls and dynamics of one toy maze.

    Paper: Castanet et al. 2025, App. A.1; dynamics of the Sibling-Rivalry toy maze.

    A move ``(x, y) -> (x + dx, y + dy)`` that meets a wall stops at the first wall hit,
    is pushed back from it by a random ``r ~ U(0, 0.01)`` (at least 1e-6) along the wall's
    normal, and the rest of the move continues along the wall only (the component parallel
    to it), up to :data:`MAX_BOUNCES` times. Touching a wall, including its end points,
    counts as a hit.

    :param name: one of :func:`maze_names`
    """

    def __init__(self, name: str) -> None:
        layouts = load_layouts()
        if name not in layouts:
            raise ValueError(
                f"maze must be one of {maze_names()} (the layouts of sb3_drag/envs/data/mazes.json), got {name!r}"
            )
        layout = layouts[name]
        self.name = name
        #: cell centres (n_cells, 2), in the order of ``mazes.json``
        self.cells = np.asarray(layout["cells"], dtype=np.float64)
        # mazes.json stores a wall as [[x0, x1], [y0, y1]]; here it is [[x0, y0], [x1, y1]]
        #: wall segments (n_walls, 2, 2): ``walls[k] = [[x0, y0], [x1, y1]]``
        self.walls = np.asarray(layout["walls"], dtype=np.float64).transpose(0, 2, 1)
        self.start_cell = np.asarray(layout["start_cell"], dtype=np.float64)
        #: actions are clipped to [-action_range, action_range] per axis
        self.action_range = float(layout["action_range"])
        if not 0.0 < self.action_range < 1.0:
            raise ValueError(f"maze {name!r}: action_range must be in (0, 1) for grid moves, got {self.action_range}")
        #: lower-left corner of the maze area (the outer walls' corner)
        self.low = self.cells.min(axis=0) - 0.5
        #: upper-right corner of the maze area
        self.high = self.cells.max(axis=0) + 0.5
        nx, ny = (int(n) for n in np.rint(self.high - self.low))
        #: number of cells along x and along y
        self.grid_shape = (nx, ny)
        self._cell_lookup = self._build_cell_lookup()
        # _x_lines[k][j]: wall on the vertical line x = low_x + k, spanning row j
        # _y_lines[k][i]: wall on the horizontal line y = low_y + k, spanning column i
        self._x_lines, self._y_lines = self._build_wall_tables()
        #: cell_adjacency[a, b]: cells a and b share an edge with no wall on it
        self.cell_adjacency = self._build_adjacency()
        self.start_index = int(self._cell_lookup[tuple(np.rint(self.start_cell - self.low - 0.5).astype(int))])
        #: number of cell-to-cell moves from the start cell to each cell (BFS; -1 if unreachable)
        self.cell_distance_from_start = self._bfs_distances(self.start_index)
        for shared in (self.cells, self.walls, self.cell_adjacency, self.cell_distance_from_start):
            shared.flags.writeable = False  # handed out by the env; a write would corrupt the maze

    # ------------------------------------------------------------------ construction
    def _build_cell_lookup(self) -> np.ndarray:
        nx, ny = self.grid_shape
        ij = np.rint(self.cells - self.low - 0.5).astype(int)
        if len(self.cells) != nx * ny or len({tuple(c) for c in ij}) != nx * ny:
            raise ValueError(f"maze {self.name!r}: cells must fill a {nx}x{ny} grid of unit cells")
        lookup = np.empty((nx, ny), dtype=np.int64)
        lookup[ij[:, 0], ij[:, 1]] = np.arange(len(self.cells))
        return lookup

    def _build_wall_tables(self) -> tuple[list[list[bool]], list[list[bool]]]:
        nx, ny = self.grid_shape
        x_lines = np.zeros((nx + 1, ny), dtype=bool)
        y_lines = np.zeros((ny + 1, nx), dtype=bool)
        for (x0, y0), (x1, y1) in self.walls - self.low:
            if x0 == x1 and abs(y1 - y0) == 1.0 and x0 == round(x0):
                x_lines[round(x0), round(min(y0, y1))] = True
            elif y0 == y1 and abs(x1 - x0) == 1.0 and y0 == round(y0):
                y_lines[round(y0), round(min(x0, x1))] = True
            else:
                raise ValueError(f"maze {self.name!r}: every wall must be a unit segment on the half-integer grid")
        if not (x_lines[[0, nx]].all() and y_lines[[0, ny]].all()):
            raise ValueError(f"maze {self.name!r}: the outer boundary must be closed by walls")
        # python lists: scalar indexing in move() is several times faster than on arrays
        return x_lines.tolist(), y_lines.tolist()

    def _build_adjacency(self) -> np.ndarray:
        nx, ny = self.grid_shape
        adjacency = np.zeros((len(self.cells), len(self.cells)), dtype=bool)
        for i in range(nx):
            for j in range(ny):
                a = self._cell_lookup[i, j]
                if i + 1 < nx and not self._x_lines[i + 1][j]:
                    adjacency[a, self._cell_lookup[i + 1, j]] = True
                if j + 1 < ny and not self._y_lines[j + 1][i]:
                    adjacency[a, self._cell_lookup[i, j + 1]] = True
        return adjacency | adjacency.T

    def _bfs_distances(self, source: int) -> np.ndarray:
        distance = np.full(len(self.cells), -1, dtype=np.int64)
        distance[source] = 0
        queue = deque([source])
        while queue:
            a = queue.popleft()
            for b in np.flatnonzero(self.cell_adjacency[a] & (distance < 0)):
                distance[b] = distance[a] + 1
                queue.append(int(b))
        return distance

    # ------------------------------------------------------------------ dynamics
    def move(self, x: float, y: float, dx: float, dy: float, rng: np.random.Generator) -> list[tuple[float, float]]:
        """Resolve one move against the walls.

        :param x: start position, x
        :param y: start position, y
        :param dx: displacement along x, already clipped to ``action_range``
        :param dy: displacement along y, already clipped to ``action_range``
        :param rng: draws the push-back distance of each wall hit
        :return: the waypoints after the start (each stop next to a wall, then the end);
            the last one is the new position
        """
        path: list[tuple[float, float]] = []
        for _ in range(1 + MAX_BOUNCES):
            t_x, x_wall = self._first_hit(x, dx, y - self.low[1], dy, self.low[0], self._x_lines)
            t_y, y_wall = self._first_hit(y, dy, x - self.low[0], dx, self.low[1], self._y_lines)
            if t_x == t_y == math.inf:
                path.append((x + dx, y + dy))
                return path
            if t_x == t_y:  # into a corner: both walls at once, nothing left to slide along
                path.append(
                    (x_wall - math.copysign(self._repulsion(rng), dx), y_wall - math.copysign(self._repulsion(rng), dy))
                )
                return path
            if t_x < t_y:  # stopped by a vertical wall: keep sliding along y
                x, y = x_wall - math.copysign(self._repulsion(rng), dx), y + t_x * dy
                dx, dy = 0.0, (1.0 - t_x) * dy
            else:  # stopped by a horizontal wall: keep sliding along x
                x, y = x + t_y * dx, y_wall - math.copysign(self._repulsion(rng), dy)
                dx, dy = (1.0 - t_y) * dx, 0.0
            path.append((x, y))
            if dx == 0.0 and dy == 0.0:
                return path
        return path

    @staticmethod
    def _repulsion(rng: np.random.Generator) -> float:
        return max(REPULSION_MAX * rng.random(), REPULSION_MIN)

    @staticmethod
    def _first_hit(u: float, du: float, v_rel: float, dv: float, u_low: float, lines: list[list[bool]]) -> tuple[float, float]:
        """Where the move first meets a wall on the grid lines across axis ``u``.

        ``u`` is the crossing axis (x for vertical lines), ``v_rel`` the position along the
        lines relative to the maze's lower corner. Returns ``(t, u_line)``, the fraction of
        the move at the hit and the line's coordinate, or ``(inf, nan)`` when no wall is met.
        """
        if du > 0.0:
            k = math.floor(u - u_low) + 1
            u_line = u_low + k
            if u + du < u_line:
                return math.inf, math.nan
        elif du < 0.0:
            k = math.ceil(u - u_low) - 1
            u_line = u_low + k
            if u + du > u_line:
                return math.inf, math.nan
        else:
            return math.inf, math.nan
        t = (u_line - u) / du
        w = v_rel + t * dv
        along = lines[k]
        # the unit segments containing w: one, or two when w is exactly a segment end
        for j in {math.ceil(w) - 1, math.floor(w)}:
            if 0 <= j < len(along) and along[j]:
                return t, u_line
        return math.inf, math.nan

    # ------------------------------------------------------------------ states
    def distance_to_walls(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point (n, 2) to the nearest wall -> (n,)."""
        return _segment_distances(np.asarray(points, dtype=np.float64), self.walls[:, 0], self.walls[:, 1]).min(axis=1)

    def cell_of(self, states: np.ndarray) -> np.ndarray:
        """Integer coordinates (n, 2) of the cell containing each state (n, 2)."""
        ij = np.floor(np.asarray(states, dtype=np.float64) - self.low).astype(np.int64)
        ij = np.clip(ij, 0, np.array(self.grid_shape) - 1)
        return ij + np.rint(self.low + 0.5).astype(np.int64)

    def cell_index_of(self, states: np.ndarray) -> np.ndarray:
        """Index into :attr:`cells` (n,) of the cell containing each state (n, 2)."""
        ij = self.cell_of(states) - np.rint(self.low + 0.5).astype(np.int64)
        return self._cell_lookup[ij[:, 0], ij[:, 1]]

    def sample_in_cells(self, cell_centres: np.ndarray, margin: float, rng: np.random.Generator) -> np.ndarray:
        """One point uniform in each given cell, at least ``margin`` from every wall.

        Rejection sampling inside each point's own cell, so the cell of every point is
        exactly the requested one.

        :param cell_centres: (n, 2) centres of the cells to sample in
        :param margin: smallest allowed distance to a wall (< 0.5)
        :param rng: random generator of the draw
        :return: float64 (n, 2)
        """
        centres = np.asarray(cell_centres, dtype=np.float64)
        points = centres + rng.uniform(-0.5, 0.5, size=centres.shape)
        rejected = np.flatnonzero(self.distance_to_walls(points) < margin)
        while rejected.size:
            points[rejected] = centres[rejected] + rng.uniform(-0.5, 0.5, size=(rejected.size, 2))
            rejected = rejected[self.distance_to_walls(points[rejected]) < margin]
        return points

"""Tests of the pixel toy mazes (sb3_drag/envs/maze.py, maze_geometry.py).

Walls are checked with an orientation-based segment test written here, independent of
the grid look-ups the env uses; adjacency is derived here from ``mazes.json`` itself.
"""

from __future__ import annotations

import copy
import json
import warnings
from importlib import resources

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sb3_drag  # noqa: F401  (registers the ids)
from sb3_drag.envs import get_pixel_env
from sb3_drag.envs.maze import PixelMazeEnv

MAZES = {
    "sb3_drag/PixelMaze1-v0": "square_pbcs_0",
    "sb3_drag/PixelMaze2-v0": "square_pbcs_1",
    "sb3_drag/PixelMaze3-v0": "snail",
    "sb3_drag/PixelMaze4-v0": "snake",
}
#: largest BFS cell distance from the start cell, measured independently (calibration.md)
MAX_CELL_DISTANCE = {"square_pbcs_0": 22, "square_pbcs_1": 23, "snail": 24, "snake": 24}
LAYOUTS = json.loads(resources.files("sb3_drag.envs").joinpath("data", "mazes.json").read_text())


def json_walls(maze: str) -> np.ndarray:
    """Wall segments (n, 2, 2) as endpoints, read straight from mazes.json ([[x0, x1], [y0, y1]])."""
    return np.array([[[xs[0], ys[0]], [xs[1], ys[1]]] for xs, ys in LAYOUTS[maze]["walls"]], dtype=np.float64)


def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def segments_touch(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Whether segments [p1, p2] and [q1, q2] share a point (touching included); broadcasts."""
    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    crossing = (d1 * d2 <= 0) & (d3 * d4 <= 0)
    overlap = np.ones(np.broadcast(d1, d2).shape, dtype=bool)
    for axis in (0, 1):
        overlap &= np.minimum(p1[..., axis], p2[..., axis]) <= np.maximum(q1[..., axis], q2[..., axis])
        overlap &= np.minimum(q1[..., axis], q2[..., axis]) <= np.maximum(p1[..., axis], p2[..., axis])
    collinear = (d1 == 0) & (d2 == 0)
    return np.where(collinear, overlap, crossing)


def segments_touching_walls(starts: np.ndarray, ends: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """For each segment (n, 2) -> (n, 2), whether it touches any wall (w, 2, 2); chunked."""
    out = np.empty(len(starts), dtype=bool)
    for i in range(0, len(starts), 20_000):
        s, e = starts[i : i + 20_000, None], ends[i : i + 20_000, None]
        out[i : i + 20_000] = segments_touch(s, e, walls[None, :, 0], walls[None, :, 1]).any(axis=1)
    return out


def distance_to_walls(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    a, b = walls[None, :, 0], walls[None, :, 1]
    t = np.clip(((points[:, None] - a) * (b - a)).sum(-1) / ((b - a) ** 2).sum(-1), 0, 1)
    return np.linalg.norm(points[:, None] - (a + t[..., None] * (b - a)), axis=-1).min(axis=1)


def json_adjacency(maze: str) -> np.ndarray:
    """Cells a, b adjacent iff 4-neighbours and their shared edge is not a wall in mazes.json."""
    cells = np.array(LAYOUTS[maze]["cells"])
    walls = {frozenset(map(tuple, w)) for w in json_walls(maze).tolist()}
    adjacency = np.zeros((len(cells), len(cells)), dtype=bool)
    for a, ca in enumerate(cells):
        for b, cb in enumerate(cells):
            if np.abs(ca - cb).sum() == 1:
                mid, normal = (ca + cb) / 2, ca - cb
                half_edge = 0.5 * np.array([normal[1], normal[0]])
                edge = frozenset({tuple(mid - half_edge), tuple(mid + half_edge)})
                adjacency[a, b] = edge not in walls
    return adjacency


def red_mask(image: np.ndarray) -> np.ndarray:
    return (image[..., 0] == 255) & (image[..., 1] == 0) & (image[..., 2] == 0)


def make(env_id: str = "sb3_drag/PixelMaze1-v0", **kwargs) -> PixelMazeEnv:
    env = get_pixel_env(gym.make(env_id, **kwargs))
    assert isinstance(env, PixelMazeEnv), "registration must build a PixelMazeEnv"
    return env


# ---------------------------------------------------------------------- API and gymnasium


@pytest.mark.parametrize("env_id", list(MAZES))
def test_check_env(env_id: str) -> None:
    env = gym.make(env_id, image_size=32, render_mode="rgb_array").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)


def test_registered_ids_spaces_and_time_limit() -> None:
    for env_id, maze in MAZES.items():
        env = gym.make(env_id, image_size=48)
        assert env.unwrapped.maze_name == maze
        assert env.observation_space == gym.spaces.Box(0, 255, (48, 48, 3), np.uint8)
        assert env.action_space == gym.spaces.Box(-0.95, 0.95, (2,), np.float32)
        assert env.unwrapped.cells.shape == (25, 2)
        np.testing.assert_array_equal(env.unwrapped.cells, np.array(LAYOUTS[maze]["cells"]))
        np.testing.assert_array_equal(env.unwrapped.walls, json_walls(maze))
        obs, info = env.reset(seed=0)
        assert info["state"].dtype == np.float64 and info["state"].shape == (2,)
        for t in range(1, 51):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert reward == 0.0 and not terminated
            assert truncated == (t == 50)
    assert PixelMazeEnv.horizon == 50 and PixelMazeEnv.success_threshold == 0.15 and PixelMazeEnv.state_dim == 2


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"maze": "spiral"}, ValueError, r"square_pbcs_0.*snake.*'spiral'"),
        ({"image_size": 31}, ValueError, r">= 32.*got 31"),
        ({"image_size": 16}, ValueError, r">= 32"),
        ({"image_size": 48.0}, TypeError, r"image_size must be an int"),
        ({"render_mode": "human"}, ValueError, r"rgb_array.*'human'"),
    ],
)
def test_bad_construction_arguments(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        PixelMazeEnv(**kwargs)


def test_bad_arguments_through_gym_make_and_methods() -> None:
    with pytest.raises(ValueError, match=">= 32"):
        gym.make("sb3_drag/PixelMaze2-v0", image_size=24)
    env = make(image_size=32)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.set_state(np.zeros(3))
    with pytest.raises(ValueError, match="inside the maze area"):
        env.set_state(np.array([5.0, 0.0]))
    with pytest.raises(ValueError, match="on a wall"):
        env.set_state(np.array([0.0, 0.5]))  # square_pbcs_0 has a wall at y = 0.5 above cell (0, 0)
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        env.render_states(np.zeros(2))
    with pytest.raises(ValueError, match="inside the maze area"):
        env.render_states(np.array([[0.0, np.nan]]))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="2 numbers"):
        env.step(np.array([0.1]))
    with pytest.raises(ValueError, match="n must be an int >= 0"):
        env.sample_valid_states(-1)


# ---------------------------------------------------------------------- dynamics, closed forms


def at(env: PixelMazeEnv, state: tuple[float, float], action: tuple[float, float]) -> np.ndarray:
    env.set_state(np.array(state))
    return env.step(np.array(action))[4]["state"]


def test_moves_with_known_outcomes_square_pbcs_0() -> None:
    # square_pbcs_0: cell (0, 0) has walls on its left, bottom and top, its right side is open;
    # x = 0.5 has a wall only for y in [2.5, 3.5]
    env = make("sb3_drag/PixelMaze1-v0", image_size=32)
    env.reset(seed=0)
    # free move: exact displacement
    np.testing.assert_array_equal(at(env, (1.0, 0.0), (0.3, 0.2)), [1.0 + 0.3, 0.0 + 0.2])
    # actions are clipped to 0.95 per axis
    np.testing.assert_array_equal(at(env, (0.0, 0.0), (5.0, -0.0)), [0.95, 0.0])
    # head-on into the top wall: stops just below it, no sideways motion
    x, y = at(env, (0.0, 0.0), (0.0, 0.95))
    assert x == 0.0 and 0.49 <= y < 0.5
    # landing exactly on a wall counts as a hit
    x, y = at(env, (0.0, 0.0), (0.0, 0.5))
    assert x == 0.0 and 0.49 <= y < 0.5
    # oblique into the top wall: the x displacement is kept in full by sliding
    x, y = at(env, (0.0, 0.0), (0.3, 0.9))
    assert x == pytest.approx(0.3, abs=1e-12) and 0.49 <= y < 0.5
    # left wall first (at y = 1/3), then the slide up meets the top wall: stopped in the corner
    x, y = at(env, (0.0, 0.0), (-0.9, 0.6))
    assert -0.5 < x <= -0.49 and 0.49 <= y < 0.5
    # straight into the corner (both walls at the same time)
    x, y = at(env, (0.0, 0.0), (-0.9, 0.9))
    assert -0.5 < x <= -0.49 and 0.49 <= y < 0.5
    # sliding along the wall x = 0.5 past its end at y = 3.5 continues straight up
    x, y = at(env, (0.2, 3.0), (0.6, 0.9))
    assert 0.49 <= x < 0.5 and y == pytest.approx(3.9, abs=1e-12)
    # the outer wall: stopped inside the maze
    x, y = at(env, (4.0, 4.0), (0.95, 0.95))
    assert 4.49 <= x < 4.5 and 4.49 <= y < 4.5


@pytest.mark.parametrize("maze", list(MAZES.values()))
def test_no_move_crosses_a_wall(maze: str) -> None:
    """10^5 moves per maze; every piece of every bounce path checked against every wall."""
    env = PixelMazeEnv(maze, image_size=32)
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    n = 100_000
    walls = json_walls(maze)
    fresh = env.sample_valid_states(n, seed=3)
    # half uniform actions, half extreme ones (axis-aligned and diagonal, the hardest for walls)
    actions = np.where(rng.random((n, 1)) < 0.5, rng.uniform(-0.95, 0.95, (n, 2)), rng.choice([-0.95, 0.0, 0.95], (n, 2)))
    starts, ends, pieces_from, pieces_to = np.empty((n, 2)), np.empty((n, 2)), [], []
    x, y = fresh[0]
    for i in range(n):
        if i % 2 == 0:  # every other move starts from the last position (often right at a wall)
            x, y = fresh[i]
        path = env.geometry.move(x, y, actions[i, 0], actions[i, 1], env.np_random)
        points = [(x, y), *path]
        pieces_from += points[:-1]
        pieces_to += points[1:]
        starts[i] = x, y
        x, y = ends[i] = path[-1]
    crossing = segments_touching_walls(np.array(pieces_from), np.array(pieces_to), walls)
    assert not crossing.any(), f"{crossing.sum()} path pieces touch a wall, first at {np.array(pieces_from)[crossing][:3]}"
    assert len(pieces_from) - n > 0.2 * n, "too few wall contacts for the test to mean something"
    assert np.all((ends > -0.5) & (ends < 4.5))
    assert distance_to_walls(ends, walls).min() > 0.0
    assert np.abs(ends - starts).max() <= 0.95 + 1e-12


def test_env_step_follows_the_checked_paths() -> None:
    env = make("sb3_drag/PixelMaze3-v0", image_size=32)
    state = env.reset(seed=4)[1]["state"]
    actions = np.random.default_rng(5).uniform(-2.0, 2.0, (2000, 2)).astype(np.float32)
    for action in actions:  # includes actions outside the box, clipped by the env
        dx, dy = np.clip(action.astype(np.float64), -0.95, 0.95)
        expected = env.geometry.move(state[0], state[1], dx, dy, copy.deepcopy(env.np_random))[-1]
        state = env.step(action)[4]["state"]
        np.testing.assert_array_equal(state, expected)


@pytest.mark.parametrize("maze", list(MAZES.values()))
def test_moves_from_start_reach_every_cell_and_adjacency_matches_json(maze: str) -> None:
    env = PixelMazeEnv(maze, image_size=32)
    rng = np.random.default_rng(6)
    _, info = env.reset(seed=6)
    reached: dict[int, list[np.ndarray]] = {int(env.cell_index_of(info["state"][None])[0]): [info["state"]]}
    observed = np.zeros((25, 25), dtype=bool)
    for _ in range(20_000):  # grow a tree of visited states, picking a reached cell uniformly
        frontier = list(reached)
        cell = frontier[rng.integers(len(frontier))]
        before = reached[cell][rng.integers(len(reached[cell]))]
        env.set_state(before)
        after = env.step(rng.uniform(-0.95, 0.95, 2))[4]["state"]
        a, b = env.cell_index_of(np.stack([before, after]))
        observed[a, b] |= np.abs(env.cells[a] - env.cells[b]).sum() == 1
        if len(reached.setdefault(int(b), [])) < 64:
            reached[int(b)].append(after)
    assert len(reached) == 25
    expected = json_adjacency(maze)
    np.testing.assert_array_equal(observed | observed.T, expected)
    np.testing.assert_array_equal(env.cell_adjacency, expected)


@pytest.mark.parametrize("maze", list(MAZES.values()))
def test_cell_distances_and_cell_lookup(maze: str) -> None:
    env = PixelMazeEnv(maze, image_size=32)
    d, adjacency = env.cell_distance_from_start, json_adjacency(maze)
    start = np.flatnonzero((env.cells == LAYOUTS[maze]["start_cell"]).all(axis=1))[0]
    assert d[start] == 0 and d.max() == MAX_CELL_DISTANCE[maze] and (d >= 0).all()
    for a in range(25):  # BFS distances: neighbours differ by <= 1, every cell has a parent
        assert np.all(np.abs(d[adjacency[a]] - d[a]) <= 1)
        assert a == start or (d[adjacency[a]] == d[a] - 1).any()
    states = env.sample_valid_states(1000, seed=0)
    np.testing.assert_array_equal(env.cell_of(states), np.rint(states).astype(int))
    np.testing.assert_array_equal(env.cells[env.cell_index_of(states)], np.rint(states))


# ---------------------------------------------------------------------- states and seeding


def test_seeded_resets_are_reproducible_and_start_in_the_start_cell() -> None:
    env_a, env_b = make(image_size=32), make(image_size=32)
    obs_a, info_a = env_a.reset(seed=11)
    obs_b, info_b = env_b.reset(seed=11)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(info_a["state"], info_b["state"])
    assert not np.array_equal(env_a.reset(seed=12)[1]["state"], info_a["state"])
    starts = np.array([env_a.reset(seed=s)[1]["state"] for s in range(2000)])
    assert (np.abs(starts) < 0.5).all(), "start cell is (0, 0)"
    assert distance_to_walls(starts, env_a.walls).min() >= 0.05
    assert starts.min(axis=0) == pytest.approx([-0.45, -0.45], abs=0.02)
    assert starts.max(axis=0) == pytest.approx([0.5, 0.45], abs=0.02)  # the right side is open


def test_seeded_trajectories_with_wall_hits_are_reproducible() -> None:
    actions = np.random.default_rng(0).choice([-0.95, 0.95], (200, 2)).astype(np.float32)
    runs = []
    for _ in range(2):
        env = gym.make("sb3_drag/PixelMaze4-v0", image_size=32)
        _, info = env.reset(seed=7)
        states = [info["state"]]
        for action in actions:
            obs, _, _, truncated, info = env.step(action)
            states.append(info["state"])
            if truncated:
                states.append(env.reset()[1]["state"])
        runs.append(np.array(states))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_sample_valid_states() -> None:
    env = make("sb3_drag/PixelMaze3-v0", image_size=32)
    states = env.sample_valid_states(25_000, seed=3)
    assert states.shape == (25_000, 2) and states.dtype == np.float64
    np.testing.assert_array_equal(states, env.sample_valid_states(25_000, seed=3))
    assert not np.array_equal(states[:10], env.sample_valid_states(10, seed=4))
    assert env.sample_valid_states(0, seed=0).shape == (0, 2)
    assert distance_to_walls(states, env.walls).min() >= 0.1
    # cells uniform: 1000 expected per cell, binomial std about 31
    counts = np.bincount(env.cell_index_of(states), minlength=25)
    assert np.abs(counts - 1000).max() < 160, counts
    # uniform inside a cell: offsets in the wall-free core [-0.4, 0.4]^2 are uniform there
    offsets = states - np.rint(states)
    core = offsets[(np.abs(offsets) < 0.4).all(axis=1)]
    assert core.mean(axis=0) == pytest.approx([0.0, 0.0], abs=0.01)
    assert core.var(axis=0) == pytest.approx([0.8**2 / 12] * 2, rel=0.05)


# ---------------------------------------------------------------------- rendering


@pytest.mark.parametrize("image_size", [32, 48, 64, 82, 128])
def test_image_content_scales_with_image_size(image_size: int) -> None:
    env = make("sb3_drag/PixelMaze1-v0", image_size=image_size)
    env.reset(seed=0)
    px = image_size / 5  # pixels per maze unit
    full_side = red_mask(env.set_state(np.array([2.0, 2.0]))).sum() ** 0.5
    states = env.sample_valid_states(200, seed=image_size)
    for state in states:
        image = env.set_state(state)
        assert image.shape == (image_size, image_size, 3) and image.dtype == np.uint8
        assert env.observation_space.contains(image)
        white, black = (image == 255).all(axis=-1), (image == 0).all(axis=-1)
        assert (white | black | red_mask(image)).all() and white.any() and black.any(), "only white, black, red"
        rows, cols = np.nonzero(red_mask(image))
        height, width = rows.max() - rows.min() + 1, cols.max() - cols.min() + 1
        assert len(rows) == height * width, "a filled rectangle"
        centre = np.array([(4.5 - state[1]) * px, (state[0] + 0.5) * px])  # x right, y up
        if (np.minimum(centre, image_size - centre) > full_side).all():  # away from the image border
            assert height == width and abs(width - 10 * image_size / 82) <= 1, "the paper's 10 px at 82 px"
            assert [rows.mean() + 0.5, cols.mean() + 0.5] == pytest.approx(centre, abs=1.0)
        for first, last, extent in ((rows.min(), rows.max(), height), (cols.min(), cols.max(), width)):
            assert extent == full_side or first == 0 or last == image_size - 1, "only cut off by the image border"
    # walls black, cell centres white, on the background seen with the agent in a far cell
    image = env.set_state(np.array([4.0, 4.0]))
    for (x0, y0), (x1, y1) in json_walls("square_pbcs_0"):
        col = min(int((0.5 * (x0 + x1) + 0.5) * px), image_size - 1)
        row = min(int((4.5 - 0.5 * (y0 + y1)) * px), image_size - 1)
        assert (image[row, col] == 0).all(), f"wall {(x0, y0), (x1, y1)} not drawn"
    for x, y in env.cells[:-1]:  # (4, 4) holds the agent
        assert (image[int((4.5 - y) * px), int((x + 0.5) * px)] == 255).all()


def test_render_states_equals_observations() -> None:
    env = make("sb3_drag/PixelMaze2-v0", image_size=48)
    obs, info = env.reset(seed=0)
    observations, states = [obs], [info["state"]]
    rng = np.random.default_rng(0)
    for _ in range(300):
        obs, _, _, _, info = env.step(rng.uniform(-0.95, 0.95, 2))
        observations.append(obs)
        states.append(info["state"])
    np.testing.assert_array_equal(env.render_states(np.array(states)), np.array(observations))
    np.testing.assert_array_equal(env.render_states(states[-1][None])[0], env.render())
    # at the image borders the square is cut off identically
    corners = np.array([[-0.49, -0.49], [4.49, 4.49], [-0.49, 4.49], [4.49, -0.49]])
    np.testing.assert_array_equal(env.render_states(corners), np.array([env.set_state(s) for s in corners]))


def test_frames_are_independent_arrays() -> None:
    env = make(image_size=32)
    first, _ = env.reset(seed=0)
    first[:] = 7  # a consumer writing into a frame must not change later frames
    second, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(second, env.render_states(info["state"][None])[0])
    assert (second != 7).any()
    assert env.render_states(np.zeros((0, 2))).shape == (0, 32, 32, 3)


def test_identical_states_identical_images_different_states_different_images() -> None:
    env = make("sb3_drag/PixelMaze3-v0", image_size=48)
    states = env.sample_valid_states(2000, seed=9)
    images = env.render_states(states)
    np.testing.assert_array_equal(images, env.render_states(states.copy()))
    np.testing.assert_array_equal(images[0], make("sb3_drag/PixelMaze3-v0", image_size=48).set_state(states[0]))
    pixel = 5 / 48
    apart = np.abs(states[1:] - states[:-1]).max(axis=1) >= pixel
    differ = (images[1:] != images[:-1]).any(axis=(1, 2, 3))
    assert apart.sum() > 1900 and differ[apart].all()
    for shift in ([1.01 * pixel, 0.0], [0.0, -1.01 * pixel]):  # one pixel apart is already another image
        shifted = states + shift
        inside = (np.abs(shifted - 2.0) < 2.49).all(axis=1)
        assert (env.render_states(shifted[inside]) != images[inside]).any(axis=(1, 2, 3)).all()

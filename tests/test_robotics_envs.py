"""Tests of the MuJoCo pixel envs (Reach-Hard-Walls, PointMaze) and of the headless backend choice.

Rendering runs headless (CI: MUJOCO_GL=osmesa, set in conftest.py). The Sawyer renders at
~10-20 frames/s in software, so the wall tests drive the physics (``env.sawyer``) directly
and only a few tests step the pixel env.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

import sb3_drag  # noqa: F401  (registers the ids)
from sb3_drag.envs import mujoco_gl
from sb3_drag.envs.base import check_image_size
from sb3_drag.envs.maze import PixelMazeEnv
from sb3_drag.envs.mujoco_env import MujocoPixelEnv
from sb3_drag.envs.mujoco_gl import choose_gl_backend, configure_mujoco_gl
from sb3_drag.envs.point_maze import PixelPointMazeEnv
from sb3_drag.envs.reach_hard_walls import (
    GRIPPER_ACTION,
    GRIPPER_HALF_EXTENT,
    VALID_HIGH,
    VALID_LOW,
    WALLS,
    PixelReachHardWallsEnv,
    inside_walls,
)

SIZE = 48
REACH_ID = "sb3_drag/PixelReachHardWalls-v0"


# ---------------------------------------------------------------------- backend choice
def libs(*found: str):
    """A fake ``find_library`` that finds exactly the named libraries."""
    return lambda name: f"lib{name}.so.1" if name in found else None


@pytest.mark.parametrize("requested", ["egl", "osmesa", "glfw"])
@pytest.mark.parametrize("gpu", [False, True])
def test_backend_respects_mujoco_gl(requested: str, gpu: bool) -> None:
    assert choose_gl_backend({"MUJOCO_GL": requested}, gpu, libs("EGL", "OSMesa"), "Linux") == requested
    assert choose_gl_backend({"MUJOCO_GL": f" {requested.upper()} "}, gpu, libs("EGL", "OSMesa"), "Linux") == requested


@pytest.mark.parametrize(
    ("gpu", "found", "environ", "expected"),
    [
        (True, ("EGL", "OSMesa"), {}, "egl"),
        (False, ("EGL", "OSMesa"), {}, "osmesa"),  # Mesa's libEGL alone is no reason to use EGL
        (True, ("OSMesa",), {}, "osmesa"),  # a GPU without its EGL driver falls back to software
        (False, (), {"DISPLAY": ":0"}, "glfw"),
        (False, ("EGL", "OSMesa"), {"PYOPENGL_PLATFORM": "egl"}, "egl"),
        (True, ("EGL", "OSMesa"), {"PYOPENGL_PLATFORM": "osmesa"}, "osmesa"),
        (True, ("EGL", "OSMesa"), {"PYOPENGL_PLATFORM": "glx"}, "glfw"),
    ],
)
def test_backend_choice_without_mujoco_gl(gpu: bool, found: tuple[str, ...], environ: dict[str, str], expected: str) -> None:
    assert choose_gl_backend(environ, gpu, libs(*found), "Linux") == expected


@pytest.mark.parametrize("system", ["Darwin", "Windows"])
def test_backend_off_linux_is_mujocos_default(system: str) -> None:
    assert choose_gl_backend({}, False, libs(), system) is None


def test_no_working_backend_names_what_to_install() -> None:
    with pytest.raises(RuntimeError, match="apt-get install libosmesa6"):
        choose_gl_backend({}, False, libs(), "Linux")
    with pytest.raises(RuntimeError, match="libosmesa6"):
        choose_gl_backend({"MUJOCO_GL": "osmesa"}, False, libs("EGL"), "Linux")
    with pytest.raises(RuntimeError, match="EGL"):
        choose_gl_backend({"MUJOCO_GL": "egl"}, True, libs("OSMesa"), "Linux")
    with pytest.raises(RuntimeError, match="PYOPENGL_PLATFORM"):
        choose_gl_backend({"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "egl"}, False, libs("EGL", "OSMesa"), "Linux")


def test_configure_exports_backend_and_pyopengl_platform() -> None:
    environ = {"MUJOCO_GL": "osmesa"}
    assert configure_mujoco_gl(environ) == "osmesa"
    assert environ == {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"}
    environ = {"MUJOCO_GL": "glfw"}
    assert configure_mujoco_gl(environ) == "glfw"
    assert environ == {"MUJOCO_GL": "glfw"}


def test_configure_after_mujoco_import_warns_and_changes_nothing() -> None:
    assert "mujoco" in sys.modules
    environ: dict[str, str] = {}
    with pytest.warns(UserWarning, match="MUJOCO_GL=osmesa"):
        assert configure_mujoco_gl(environ) is None
    assert environ == {}


def test_gpu_detection(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(mujoco_gl.Path, "exists", lambda self: False)
    monkeypatch.setattr(mujoco_gl.shutil, "which", lambda name: None)
    assert not mujoco_gl.gpu_present()
    monkeypatch.setattr(mujoco_gl.shutil, "which", lambda name: "/usr/bin/nvidia-smi" if name == "nvidia-smi" else None)
    assert mujoco_gl.gpu_present()
    monkeypatch.setattr(mujoco_gl.shutil, "which", lambda name: None)
    monkeypatch.setattr(mujoco_gl.Path, "exists", lambda self: str(self) == "/dev/nvidia0")
    assert mujoco_gl.gpu_present()


def test_closing_one_renderer_leaves_the_others_intact() -> None:
    """Regression: mujoco.Renderer.close frees its GL objects in whichever context is current."""
    env = PixelPointMazeEnv("UMaze", image_size=SIZE)
    first, _ = env.reset(seed=0)
    other = PixelPointMazeEnv("Medium", image_size=SIZE)
    other.reset(seed=0)
    other.close()
    del other
    np.testing.assert_array_equal(env.render(), first)
    env.close()


# ---------------------------------------------------------------------- Reach-Hard-Walls
@pytest.fixture(scope="module")
def reach() -> PixelReachHardWallsEnv:
    env = PixelReachHardWallsEnv(image_size=SIZE)
    yield env
    env.close()


def hand(env: PixelReachHardWallsEnv) -> np.ndarray:
    return env.sawyer.data.body("hand").xpos.copy()


def push(env: PixelReachHardWallsEnv, action: tuple[float, float, float], steps: int) -> np.ndarray:
    """Drive the physics with a constant 3-D action (gripper held as the pixel env holds it); hand path (steps, 3)."""
    path = []
    for _ in range(steps):
        env.sawyer.step(np.array([*action, GRIPPER_ACTION]))
        path.append(hand(env))
    return np.array(path)


def test_reach_check_env_and_registration() -> None:
    env = gym.make(REACH_ID, image_size=SIZE)
    assert env.spec.max_episode_steps == 300
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert obs.shape == (SIZE, SIZE, 3) and obs.dtype == np.uint8
    assert env.action_space.shape == (3,)
    assert info["state"].shape == (3,)
    env.close()


def test_reach_starts_inside_the_walls(reach: PixelReachHardWallsEnv) -> None:
    _, info = reach.reset(seed=0)
    x, y, z = info["state"]
    assert -0.15 < x < 0.15 and 0.35 < y < 0.65 and z < 0.4
    np.testing.assert_allclose(info["state"], hand(reach))


@pytest.mark.parametrize(
    ("action", "axis", "wall_face", "sign"),
    [
        ((1, 0, 0), 0, 0.145, +1),  # wall_1 at x = 0.15
        ((-1, 0, 0), 0, -0.145, -1),  # wall_2 at x = -0.15
        ((0, 1, 0), 1, 0.645, +1),  # wall_3 at y = 0.65
        ((0, -1, 0), 1, 0.355, -1),  # wall_4 at y = 0.35
        ((1, 1, -1), 0, 0.145, +1),  # into the corner of walls 1 and 3, low
        ((-1, 1, 0.3), 1, 0.645, +1),  # into the corner of walls 2 and 3, rising but not enough
    ],
)
def test_pushing_into_a_wall_never_gets_through(
    reach: PixelReachHardWallsEnv, action, axis: int, wall_face: float, sign: int
) -> None:
    reach.reset(seed=0)
    # 120 steps of 1 cm drive the mocap target to Metaworld's bound, ~0.35 m beyond the wall
    path = push(reach, action, 120)
    assert np.all(sign * path[:, axis] < sign * wall_face), f"the hand crossed the wall: max {sign * path[:, axis].max()}"
    assert np.all(path[:, 2] < 0.4 + 0.045), "the fingertips never rose above the walls"
    # and it did press against the wall (not stopped short by something else)
    assert abs(path[-1, axis] - wall_face) < 0.06


def test_the_hand_leaves_only_over_the_top(reach: PixelReachHardWallsEnv) -> None:
    reach.reset(seed=0)
    top = push(reach, (0, 0, 1), 40)[-1]
    assert top[2] - 0.045 > 0.4, "the fingertips must clear the top of the walls (z = 0.4)"
    over = push(reach, (1, -0.2, 0), 40)[-1]
    down = push(reach, (0, 0, -1), 40)[-1]
    assert over[0] > 0.2 and down[0] > 0.2 and down[2] < 0.15, f"over {over}, down {down}"
    # now outside, pushing back towards the box is blocked by wall_1 from the other side
    back = push(reach, (-1, 0, 0), 60)
    assert np.all(back[:, 0] > 0.155)


def test_pixel_step_drives_the_arm_with_the_gripper_held(reach: PixelReachHardWallsEnv) -> None:
    action = np.array([0.0, -1.0, 1.0], dtype=np.float32)
    start = reach.reset(seed=0)[1]["state"]
    states = []
    for _ in range(4):
        obs, reward, terminated, truncated, info = reach.step(action)
        states.append(info["state"])
    assert reward == 0.0 and not terminated and not truncated
    np.testing.assert_array_equal(obs, reach.render())
    reach.reset(seed=0)
    np.testing.assert_array_equal(np.array(states), push(reach, tuple(action), 4))  # = physics with the gripper held
    assert states[-1][1] < start[1] - 0.005 and states[-1][2] > start[2] + 0.005
    reach.step(np.array([5.0, 0.0, 0.0]))  # clipped like Metaworld's [-1, 1] actions
    with pytest.raises(ValueError, match="3 finite numbers"):
        reach.step(np.array([0.0, 1.0]))


def test_reach_step_state_is_the_step_without_its_frame(reach: PixelReachHardWallsEnv) -> None:
    actions = np.array([[0.0, -1.0, 1.0], [0.5, 0.2, -0.3], [1.0, 1.0, 1.0]], dtype=np.float32)
    reach.reset(seed=0)
    stepped = [reach.step(a)[4]["state"] for a in actions]
    reach.reset(seed=0)
    np.testing.assert_array_equal([reach.step_state(a) for a in actions], stepped)
    with pytest.raises(ValueError, match="3 finite numbers"):
        reach.step_state(np.array([np.nan, 0.0, 0.0]))


def test_reach_render_states_reads_the_same_frames_back_from_its_cache(
    reach: PixelReachHardWallsEnv, tmp_path, monkeypatch
) -> None:
    from sb3_drag.envs.frame_cache import CACHE_ENV_VAR

    monkeypatch.setenv(CACHE_ENV_VAR, "off")
    states = reach.sample_valid_states(10, seed=11)
    rendered = reach.render_states(states)
    monkeypatch.setenv(CACHE_ENV_VAR, str(tmp_path))
    np.testing.assert_array_equal(reach.render_states(states), rendered)  # rendered and written
    monkeypatch.setattr(reach, "_render_states", lambda _: pytest.fail("rendered again instead of read from the cache"))
    np.testing.assert_array_equal(reach.render_states(states), rendered)
    assert len(list(tmp_path.glob("*.npy"))) == 1


def test_reach_identical_states_render_identical_images(reach: PixelReachHardWallsEnv) -> None:
    states = np.array([[0.0, 0.5, 0.2], [0.2, 0.72, 0.15], [0.0, 0.5, 0.2]])
    reach.reset(seed=0)
    first = reach.render_states(states)
    push(reach, (1, 1, 1), 30)  # a different history must not matter
    again = reach.render_states(states[:1])
    np.testing.assert_array_equal(first[0], first[2])
    np.testing.assert_array_equal(first[0], again[0])
    assert np.abs(first[0].astype(int) - first[1]).sum() > 0, "different hand positions must look different"


def test_reach_fast_rendering_is_plainer_and_consistent(reach: PixelReachHardWallsEnv) -> None:
    fast = PixelReachHardWallsEnv(image_size=SIZE, fast_rendering=True)
    state = np.array([0.1, 0.72, 0.2])
    frames = fast.render_states(np.stack([state, state]))
    np.testing.assert_array_equal(frames[0], frames[1])
    np.testing.assert_array_equal(fast.set_state(state), frames[0])
    assert np.abs(frames[0].astype(int) - reach.render_states(state[None])[0]).mean() > 1, "no shadows nor anti-aliasing"
    fast.close()


def test_reach_render_states_equals_the_observation_at_that_state(reach: PixelReachHardWallsEnv) -> None:
    reach.reset(seed=0)
    before = hand(reach)
    state = np.array([-0.22, 0.74, 0.12])  # outside the box: placed through the walls
    (frame,) = reach.render_states(state[None])
    np.testing.assert_array_equal(hand(reach), before)  # render_states leaves the env alone
    obs = reach.set_state(state)
    np.testing.assert_array_equal(frame, obs)
    np.testing.assert_array_equal(obs, reach.render())
    np.testing.assert_allclose(hand(reach), state, atol=1e-3)
    obs, _, _, _, info = reach.step(np.zeros(3))
    assert np.linalg.norm(info["state"] - state) < 2e-3, "a placed hand stays at rest"


def test_reach_goal_marker_is_hidden(reach: PixelReachHardWallsEnv) -> None:
    model = reach.sawyer.model
    site = model.site("goal").id
    reach.reset(seed=0)
    model.site_pos[site] = (0.0, 0.8, 0.2)  # in front of the walls, in full view
    shown = reach.render()
    model.site_pos[site] = (0.0, 0.9, 0.05)
    np.testing.assert_array_equal(reach.render(), shown)
    model.site_rgba[site, 3] = 1.0  # control: a visible marker would change the frame
    try:
        assert np.abs(reach.render().astype(int) - shown).sum() > 0
    finally:
        model.site_rgba[site, 3] = 0.0


def test_reach_valid_states(reach: PixelReachHardWallsEnv) -> None:
    states = reach.sample_valid_states(2000, seed=3)
    assert states.shape == (2000, 3) and states.dtype == np.float64
    np.testing.assert_array_equal(states, reach.sample_valid_states(2000, seed=3))
    assert not np.array_equal(states, reach.sample_valid_states(2000, seed=4))
    assert np.all((states >= VALID_LOW) & (states <= VALID_HIGH))
    assert not inside_walls(states, GRIPPER_HALF_EXTENT).any()
    # uniform over the free part of the box: the share inside the walls is an area ratio (z is free)
    ex, ey = GRIPPER_HALF_EXTENT[:2] + 0.005  # grown half-thickness of the walls
    width, depth = VALID_HIGH[:2] - VALID_LOW[:2]  # 0.6 x 0.36
    wall_3_strip = (min(0.65 + ey, VALID_HIGH[1]) - (0.65 - ey)) * width  # wall_4's strip ends below y = 0.42
    side_strips = 2 * (2 * ex) * depth - 2 * (2 * ex) * (2 * ey)  # walls 1-2 minus their overlap with wall 3's strip
    free = width * depth - wall_3_strip - side_strips
    inner = (0.3 - 2 * ex) * (0.65 - ey - VALID_LOW[1])
    inside = (np.abs(states[:, 0]) < 0.15) & (states[:, 1] < 0.65)
    assert abs(inside.mean() - inner / free) < 0.03, (inside.mean(), inner / free)
    assert reach.sample_valid_states(0).shape == (0, 3)


def test_reach_valid_states_are_placed_accurately_and_touch_no_wall(reach: PixelReachHardWallsEnv) -> None:
    corners = np.array([[x, y, z] for x in (-0.3, 0.3) for y in (0.42, 0.78) for z in (0.08, 0.3)])
    model, data = reach.sawyer.model, reach.sawyer.data
    wall_geoms = {model.geom(f"{name}_col").id for name in WALLS}
    for state in np.concatenate([corners, reach.sample_valid_states(6, seed=0)]):
        reach.set_state(state)
        assert np.linalg.norm(hand(reach) - state) < 5e-3, state
        touching = [c for c in data.contact[: data.ncon] if {c.geom1, c.geom2} & wall_geoms and c.dist < 0]
        assert not touching, f"the gripper is inside a wall at valid state {state}"


def test_reach_bad_arguments(reach: PixelReachHardWallsEnv) -> None:
    with pytest.raises(ValueError, match="image_size must be an int >= 32"):
        PixelReachHardWallsEnv(image_size=16)
    with pytest.raises(TypeError, match="image_size must be an int"):
        PixelReachHardWallsEnv(image_size=48.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="render_mode"):
        PixelReachHardWallsEnv(render_mode="human")
    with pytest.raises(ValueError, match="shape \\(3,\\)"):
        reach.set_state(np.zeros(2))
    with pytest.raises(ValueError, match="hand bounds"):
        reach.set_state(np.array([0.0, 0.2, 0.2]))
    with pytest.raises(ValueError, match="inside a wall"):
        reach.render_states(np.array([[0.15, 0.5, 0.2]]))
    with pytest.raises(ValueError, match="n must be an int >= 0"):
        reach.sample_valid_states(-1)


# ---------------------------------------------------------------------- PointMaze
@pytest.fixture(scope="module")
def umaze() -> PixelPointMazeEnv:
    env = PixelPointMazeEnv("UMaze", image_size=SIZE)
    yield env
    env.close()


@pytest.mark.parametrize(("maze", "horizon"), [("UMaze", 300), ("Medium", 600), ("Large", 800)])
def test_point_maze_check_env_and_registration(maze: str, horizon: int) -> None:
    env = gym.make(f"sb3_drag/PixelPointMaze-{maze}-v0", image_size=SIZE)
    assert env.spec.max_episode_steps == horizon and env.unwrapped.horizon == horizon
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no SB3 warning either
        check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert obs.shape == (SIZE, SIZE, 3) and obs.dtype == np.uint8 and info["state"].shape == (2,)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert reward == 0.0 and not terminated
    env.close()


def agent_centre(frame: np.ndarray) -> np.ndarray:
    """(row, col) centroid of the green ball's pixels."""
    r, g, b = (frame[..., k].astype(int) for k in range(3))
    rows, cols = np.nonzero((g > r + 40) & (g > b + 20))
    assert len(rows) > 0, "no green pixel"
    return np.array([rows.mean(), cols.mean()])


@pytest.mark.parametrize("maze", ["UMaze", "Large"])
def test_point_maze_top_down_camera_covers_the_map(maze: str) -> None:
    env = PixelPointMazeEnv(maze, image_size=96)
    width, height = env.extent
    px_per_unit = 96 / max(width, height)  # the larger side spans the image, x right, y up
    for state in env.sample_valid_states(5, seed=1):
        row, col = agent_centre(env.set_state(state))
        assert abs(col - (48 + state[0] * px_per_unit)) < 1.5
        assert abs(row - (48 - state[1] * px_per_unit)) < 1.5
    env.close()


def test_point_maze_shows_no_goal_marker(umaze: PixelPointMazeEnv) -> None:
    model = umaze.point_maze.point_env.model
    site = umaze.point_maze.target_site_id
    umaze.reset(seed=0)
    model.site_pos[site, :2] = (1.0, 1.0)  # far from the ball (bottom-left), in view
    shown = umaze.render()
    model.site_pos[site, :2] = (0.0, 1.0)
    np.testing.assert_array_equal(umaze.render(), shown)
    r, g, b = (shown[..., k] for k in range(3))
    assert not ((r > 150) & (g < 90) & (b < 90)).any(), "no red goal pixel (the walls are orange)"
    model.site_rgba[site, 3] = 0.7  # control: Gymnasium-Robotics' marker would show
    try:
        assert np.abs(umaze.render().astype(int) - shown).sum() > 0
    finally:
        model.site_rgba[site, 3] = 0.0


def test_point_maze_identical_states_and_render_states(umaze: PixelPointMazeEnv) -> None:
    umaze.reset(seed=0)
    for _ in range(5):
        _, _, _, _, info = umaze.step(np.array([1.0, 0.5]))
    before = info["state"].copy()
    states = np.array([[0.3, 1.1], [-1.0, -1.0], [0.3, 1.1]])
    frames = umaze.render_states(states)
    np.testing.assert_array_equal(umaze.point_maze.point_env.data.qpos[:2], before)
    np.testing.assert_array_equal(frames[0], frames[2])
    assert np.abs(frames[0].astype(int) - frames[1]).sum() > 0
    obs = umaze.set_state(states[0])
    np.testing.assert_array_equal(obs, frames[0])
    np.testing.assert_array_equal(obs, umaze.render())
    _, _, _, _, info = umaze.step(np.zeros(2))
    np.testing.assert_allclose(info["state"], states[0], atol=1e-12)  # placed at rest


def test_point_maze_starts_in_the_start_cell() -> None:
    env = PixelPointMazeEnv("Medium", image_size=SIZE)
    assert env.start_cell == (6, 1)  # the bottom row's leftmost free cell
    cell_centre = env.point_maze.maze.cell_rowcol_to_xy(np.array(env.start_cell))
    starts = np.array([env.reset(seed=s)[1]["state"] for s in range(5)])
    assert np.all(np.abs(starts - cell_centre) <= 0.25 + 1e-9)
    assert len(np.unique(starts[:, 0])) == 5, "Gymnasium-Robotics' reset noise"
    np.testing.assert_array_equal(env.reset(seed=2)[1]["state"], starts[2])
    other = PixelPointMazeEnv("Medium", image_size=SIZE, start_cell=(1, 5))
    assert np.all(np.abs(other.reset(seed=0)[1]["state"] - other.point_maze.maze.cell_rowcol_to_xy(np.array([1, 5]))) <= 0.25)
    env.close()
    other.close()


@pytest.mark.parametrize("maze", ["UMaze", "Medium", "Large"])
def test_point_maze_valid_states(maze: str) -> None:
    env = PixelPointMazeEnv(maze, image_size=SIZE)
    states = env.sample_valid_states(3000, seed=0)
    np.testing.assert_array_equal(states, env.sample_valid_states(3000, seed=0))
    assert states.shape == (3000, 2)
    assert np.all(env.wall_distance(states) >= env.ball_radius)
    # every free cell is covered, evenly (each has the same area up to its walls' margins)
    cells = np.array([env.point_maze.maze.cell_xy_to_rowcol(s) for s in states])
    layout = np.array(env.point_maze.maze.maze_map)
    assert np.all(layout[cells[:, 0], cells[:, 1]] == 0)
    counts = np.unique(cells, axis=0, return_counts=True)[1]
    assert len(counts) == int((layout == 0).sum())
    assert counts.min() > 0.5 * counts.mean()
    env.close()


def test_point_maze_wall_distance_closed_form(umaze: PixelPointMazeEnv) -> None:
    # UMaze: cell (3, 1) is centred at (-1, -1), the block (4, 1) below it spans y in [-2.5, -1.5];
    # the block (2, 2) spans [-0.5, 0.5]^2, its corner (0.5, 0.5) is nearest to (0.6, 0.6)
    points = np.array([[-1.0, -1.0], [-1.0, -1.4], [-1.0, -2.0], [0.0, 0.0], [0.6, 0.6]])
    np.testing.assert_allclose(umaze.wall_distance(points), [0.5, 0.1, 0.0, 0.0, np.hypot(0.1, 0.1)])


@pytest.mark.parametrize("env_class", [PixelMazeEnv, PixelPointMazeEnv, PixelReachHardWallsEnv], ids=lambda c: c.__name__)
@pytest.mark.parametrize(
    ("image_size", "error"), [(31, ValueError), (8, ValueError), (48.0, TypeError), (True, TypeError), ("48", TypeError)]
)
def test_every_env_checks_image_size_and_render_mode_with_the_same_errors(
    env_class: type, image_size: object, error: type
) -> None:
    with pytest.raises(error) as shared:
        check_image_size(image_size)
    assert "image_size must be an int" in str(shared.value) and ("32" in str(shared.value)) == (error is ValueError)
    with pytest.raises(error) as raised:
        env_class(image_size=image_size)
    assert str(raised.value) == str(shared.value)
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \['rgb_array'\], got 'human'"):
        env_class(render_mode="human")
    assert check_image_size(np.int64(40)) == 40 and type(check_image_size(np.int64(40))) is int


def test_the_mujoco_envs_share_one_render_path() -> None:
    for env_class in (PixelPointMazeEnv, PixelReachHardWallsEnv):
        assert issubclass(env_class, MujocoPixelEnv)
        for name in ("render_states", "_render_states", "set_state", "_current_frame"):
            assert name not in vars(env_class), f"{env_class.__name__} has its own {name}"


def test_point_maze_bad_arguments(umaze: PixelPointMazeEnv) -> None:
    with pytest.raises(ValueError, match="maze_map must be one of"):
        PixelPointMazeEnv("Huge")
    with pytest.raises(ValueError, match="image_size must be an int >= 32"):
        PixelPointMazeEnv(image_size=8)
    with pytest.raises(ValueError, match="start_cell must be a free cell"):
        PixelPointMazeEnv(start_cell=(0, 0))
    with pytest.raises(TypeError, match="start_cell must be a \\(row, column\\) pair"):
        PixelPointMazeEnv(start_cell="corner")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="inside a wall block"):
        umaze.set_state(np.array([-1.0, -2.0]))
    with pytest.raises(ValueError, match="inside the map"):
        umaze.render_states(np.array([[10.0, 0.0]]))
    with pytest.raises(ValueError, match="shape \\(n, 2\\)"):
        umaze.render_states(np.zeros(2))


# ---------------------------------------------------------------------- DRAG end to end
@pytest.mark.slow
@pytest.mark.parametrize("env_id", [REACH_ID, "sb3_drag/PixelPointMaze-UMaze-v0"])
def test_short_drag_training_run(env_id: str, tmp_path) -> None:
    from stable_baselines3 import TD3
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_drag import (
        CoverageEvalCallback,
        DRAGBuffer,
        LatentGoalWrapper,
        Representation,
        RepresentationCallback,
        RepresentationSchedule,
    )

    state_dim = 3 if env_id == REACH_ID else 2
    env_kwargs = {"image_size": SIZE, "max_episode_steps": 50}
    rep = Representation(
        method="drag",
        image_size=SIZE,
        latent_dim=state_dim,
        channels=(8, 16, 32),
        dense=(64,),
        train_size=100,
        batch_size=50,
        n_epochs=2,
        seed=0,
    )
    env = LatentGoalWrapper(make_vec_env(env_id, n_envs=1, seed=0, env_kwargs=env_kwargs), rep, seed=0)
    model = TD3(
        "MultiInputPolicy",
        env,
        replay_buffer_class=DRAGBuffer,
        learning_starts=100,
        batch_size=32,
        buffer_size=1000,
        policy_kwargs=dict(net_arch=[32, 32]),
        seed=0,
    )
    eval_env = make_vec_env(env_id, n_envs=2, seed=1, env_kwargs={"image_size": SIZE})
    eval_env.set_attr("horizon", 5)  # evaluation episodes of 5 steps instead of T, to keep the test short
    eval_cb = CoverageEvalCallback(eval_env, rep, n_goals=12, eval_freq=300, log_path=str(tmp_path), verbose=0)
    model.learn(
        300, callback=[RepresentationCallback(rep, RepresentationSchedule(every=200, first=200), n_shift_states=8), eval_cb]
    )
    assert rep.n_phases >= 1
    assert model.replay_buffer.size() == 300
    assert 0.0 <= eval_cb.last_coverage <= 1.0
    goal_states = np.load(tmp_path / "evaluations.npz")["goal_states"]
    assert goal_states.shape[-1] == state_dim


def test_import_and_an_unclosed_env_print_nothing() -> None:
    """No gymnasium-robotics notice on import, no GL traceback at exit for an env left open."""
    code = ("import gymnasium as gym, sb3_drag; env = gym.make('sb3_drag/PixelPointMaze-UMaze-v0', image_size=32); "
            "env.reset(seed=0); print('ok')")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout == "ok\n"
    assert out.stderr == ""

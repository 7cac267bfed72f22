"""The paper's Sawyer reach task boxed in by four walls (gym id ``sb3_drag/PixelReachHardWalls-v0``).

Paper: Castanet et al. 2025, App. A.1 ("Pixel Reach-Hard-Walls", adapted from Metaworld Reach):
the arm starts between four brick walls and must learn, from 82x82 images alone, to reach
over them; 3-D actions and goals (x, y, z), T = 300, success at ||s - g|| < 0.1.

The physics is Metaworld's ``reach-v3`` Sawyer (mocap-driven hand, ``SawyerReachEnvV3``); the
walls are added to its model with ``mujoco.MjSpec`` before compiling, so no XML file is
written. Only the gripper collides with the walls (the arm links have no collision geoms
that meet them, as in Metaworld), so the hand can leave the box only over the top.
"""

from __future__ import annotations

import pickle
import sys
from typing import Any

from sb3_drag.envs.mujoco_gl import FreeCamera, configure_mujoco_gl

configure_mujoco_gl()  # before mujoco and metaworld are imported

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402
from metaworld.asset_path_utils import full_V3_path_for  # noqa: E402
from metaworld.envs.sawyer_reach_v3 import SawyerReachEnvV3  # noqa: E402
from metaworld.types import Task  # noqa: E402

from sb3_drag.envs.base import DEFAULT_IMAGE_SIZE, check_image_size, check_render_mode, check_state_count  # noqa: E402
from sb3_drag.envs.mujoco_env import MujocoPixelEnv  # noqa: E402

#: the paper's walls (paper-notes §5.2): body name -> (centre, box half-sizes), in metres.
#: Together they form a "#": x = ±0.15 for y in [0.31, 0.79], y = 0.35 and 0.65 for x in [-0.4, 0.4],
#: all from the table (z = 0) up to z = 0.4.
WALLS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "wall_1": ((0.15, 0.55, 0.2), (0.005, 0.24, 0.2)),
    "wall_2": ((-0.15, 0.55, 0.2), (0.005, 0.24, 0.2)),
    "wall_3": ((0.0, 0.65, 0.2), (0.4, 0.005, 0.2)),
    "wall_4": ((0.0, 0.35, 0.2), (0.4, 0.005, 0.2)),
}
#: the paper's rendering camera (a free camera in front of the table, looking at the walls)
PAPER_CAMERA = FreeCamera(lookat=(0.0, 0.5, 0.0), distance=2.0, azimuth=270.0, elevation=-30.0)
#: a cpu-scale camera that frames the valid box (:data:`VALID_LOW` .. :data:`VALID_HIGH`) from above
#: and in front: the hand and the walls fill the frame instead of ~3 % of its pixels
WORKSPACE_CAMERA = FreeCamera(lookat=(0.0, 0.6, 0.15), distance=1.0, azimuth=270.0, elevation=-60.0)
#: ``camera`` name -> pose
CAMERAS = {"paper": PAPER_CAMERA, "workspace": WORKSPACE_CAMERA}
#: Metaworld's reach-v3 shadow map is 4096 px, far finer than an 82 px frame; 1024 px renders
#: faster in software (1.6-2.3x at 82 px, measured side by side) and changes an 82 px frame by
#: ~0.2 grey levels on average
SHADOW_MAP_SIZE = 1024
#: the gripper command held on every step (-1 = open, as in Metaworld's hand reset)
GRIPPER_ACTION = -1.0

#: Bounds of the valid (goal) states, the hand position as Metaworld observes it (``obs[:3]``,
#: body ``hand``). Why these, and why every point is reachable from the start:
#:
#: - x in [-0.3, 0.3]: the walls at x = ±0.15 split it into equal widths inside and outside;
#: - y in [0.42, 0.78]: y >= 0.40 is Metaworld's mocap bound (the hand settles ~8 mm above a
#:   bound it is pushed against); 0.78 is past wall 3 (y = 0.65) and still well within the arm's
#:   reach (the hand is placed within ~4 mm of any target of this box, 0 mm for most);
#: - z in [0.08, 0.30]: from just above the table (the fingertips, 0.045 below the hand, touch it
#:   at z ~ 0.06) to 0.1 below the top of the walls, so every state outside the box is behind a
#:   wall at the start's height.
#:
#: The hand rises to z = 0.5 (Metaworld's mocap bound; its fingertips then clear the walls' top
#: at 0.4 by 5 cm), moves freely above the walls, and descends anywhere in x, y, so every state
#: of the box that is not blocked by a wall (:data:`GRIPPER_HALF_EXTENT`) can be reached.
VALID_LOW = np.array([-0.3, 0.42, 0.08])
VALID_HIGH = np.array([0.3, 0.78, 0.30])
#: half-extent of the gripper's collision geoms around the hand in x, y (open fingers, measured
#: at ±0.019 and ±0.054) and below it in z (0.045), rounded up: a valid state keeps the whole
#: gripper this far from every wall
GRIPPER_HALF_EXTENT = np.array([0.025, 0.06, 0.05])
#: placing the hand: rounds of simulated settling, steps (of 2.5 ms) per round, target accuracy
PLACEMENT_ROUNDS = 4
PLACEMENT_STEPS = 500
PLACEMENT_TOLERANCE = 2e-4
#: set_state refuses a state the hand cannot be placed within this distance of
PLACEMENT_MAX_ERROR = 0.01


def inside_walls(states: np.ndarray, margin: np.ndarray | float = 0.0) -> np.ndarray:
    """Which states (n, 3) lie inside a wall box grown by ``margin`` on each side (per axis).

    :param states: positions (n, 3)
    :param margin: growth of every wall box, a scalar or per axis (3,)
    :return: bool (n,)
    """
    states = np.asarray(states, dtype=np.float64)
    inside = np.zeros(len(states), dtype=bool)
    for centre, half in WALLS.values():
        inside |= np.all(np.abs(states - np.asarray(centre)) < np.asarray(half) + margin, axis=1)
    return inside


class SawyerReachHardWalls(SawyerReachEnvV3):
    """Metaworld's ``reach-v3`` Sawyer with the paper's four walls; goal marker and puck hidden.

    A plain Metaworld env (39-D vector observation, 4-D action, no rendering of its own);
    :class:`PixelReachHardWallsEnv` renders it. The model is built from Metaworld's
    ``reach-wall-v3`` XML, which is reach-v3's scene plus Metaworld's brick-wall materials: its
    own low wall is removed and the four walls of :data:`WALLS` added, each a visible brick geom
    (no collision) and an invisible ``wall_col`` collision geom, as in the paper. The reach task's puck is
    made inert and invisible (no collision, gravity compensated) so that the scene depends on
    the hand alone; the red goal site is made transparent.
    """

    def __init__(self) -> None:
        super().__init__()
        # the goal is irrelevant (never shown nor rewarded); Metaworld needs one to reset. The
        # puck (first 3) stays at its reach-v3 start; the goal is any point >= 0.15 from it in xy.
        rand_vec = np.array([0.0, 0.6, 0.02, -0.1, 0.8, 0.2])
        task = {"env_cls": type(self), "rand_vec": rand_vec, "partially_observable": True}
        self.set_task(Task(env_name="reach-v3", data=pickle.dumps(task)))  # Metaworld's task encoding
        # episodes are truncated by the registered TimeLimit, not by Metaworld (which raises)
        self.max_path_length = sys.maxsize

    @property
    def model_name(self) -> str:
        return full_V3_path_for("sawyer_xyz/sawyer_reach_wall_v3.xml")

    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        spec = mujoco.MjSpec.from_file(self.fullpath)
        spec.detach_body(spec.body("wall"))
        wall_col = spec.find_default("wall_col")
        for name, (centre, half) in WALLS.items():
            body = spec.worldbody.add_body(name=name, pos=centre)
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=half, material="wall_brick", contype=0, conaffinity=0)
            body.add_geom(default=wall_col, name=f"{name}_col", type=mujoco.mjtGeom.mjGEOM_BOX, size=half, rgba=[0, 1, 0, 1])
        spec.site("goal").rgba = [0, 0, 0, 0]
        puck = spec.geom("objGeom")
        puck.rgba, puck.contype, puck.conaffinity = [0, 0, 0, 0], 0, 0
        spec.body("obj").gravcomp = 1.0
        spec.visual.quality.shadowsize = SHADOW_MAP_SIZE
        model = spec.compile()
        return model, mujoco.MjData(model)


class PixelReachHardWallsEnv(MujocoPixelEnv):
    """Sawyer reach with four walls, observed through the paper's camera as an RGB image.

    Paper: Castanet et al. 2025, App. A.1 (Pixel Reach-Hard-Walls).

    - State: the hand position (x, y, z) as Metaworld observes it (body ``hand``), float64;
      ``info["state"]`` holds it after ``reset`` and ``step``.
    - Action: (dx, dy, dz) in ``[-1, 1]^3``, moving the hand's mocap target by 1 cm per unit
      (Metaworld's scale), the gripper held open.
    - Observation: uint8 (image_size, image_size, 3) from the paper's camera (distance 2,
      azimuth 270, elevation -30, looking at (0, 0.5, 0)). No goal is drawn. From this camera
      the front wall hides the hand while it is low inside the box; the arm above stays visible.
    - Start: the hand at Metaworld's reach start (mocap at (0, 0.6, 0.2); the hand settles at
      (-0.005, 0.590, 0.196), its open fingers just touching wall 3), between the walls.
    - Reward 0.0 and never terminated: the latent reward comes from the wrapper layer and the
      registered id truncates at T = 300.
    - Valid states: the box :data:`VALID_LOW` .. :data:`VALID_HIGH` minus the states whose
      gripper would touch a wall (see the comments on those bounds for why all are reachable).

    :meth:`set_state` and :meth:`render_states` place the hand by simulating the arm from one
    fixed rest pose towards the target with contacts switched off (the arm may pass through the
    walls on the way), correcting the target until the hand is within 0.2 mm (a few mm near the
    arm's reach), then switching contacts back on. The same state therefore always gives the
    same image. Rendering is software (OSMesa) on CPU machines: about 8-10 frames/s on one core
    at 82 px with the model's shadows, floor reflection and anti-aliasing; ``fast_rendering``
    drops them and steps about 8x faster (``benchmarks/env_speed.py``).

    :param image_size: side of the square observation in pixels, at least 32 (default: 48, the cpu scale; paper: 82)
    :param render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns the observation)
    :param fast_rendering: draw without shadows, reflections and anti-aliasing (flatter frames
        than the paper's, for CPU-bound experiments)
    :param camera: ``"paper"`` (:data:`PAPER_CAMERA`) or ``"workspace"`` (:data:`WORKSPACE_CAMERA`, closer
        and steeper, framing the valid states)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}
    success_threshold = 0.1
    horizon = 300
    state_dim = 3
    state_name = "a hand position (x, y, z)"

    def __init__(
        self,
        image_size: int = DEFAULT_IMAGE_SIZE,
        render_mode: str | None = None,
        fast_rendering: bool = False,
        camera: str = "paper",
    ) -> None:
        image_size = check_image_size(image_size)
        check_render_mode(render_mode, self.metadata["render_modes"])
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {sorted(CAMERAS)}, got {camera!r}")
        self.image_size = image_size
        self.render_mode = render_mode
        self.sawyer = SawyerReachHardWalls()
        self.sawyer.reset()
        self._model = self.sawyer.model
        self._hand_id = self._model.body("hand").id
        self._state_kind = mujoco.mjtState.mjSTATE_INTEGRATION
        #: the full physics state at the start: the rest pose every placement starts from
        self._rest_state = self._get_physics_state(self.sawyer.data)
        settings = f"{CAMERAS[camera]}|plain={bool(fast_rendering)}"
        self._setup_rendering(self._model, self._model, CAMERAS[camera], settings, plain=bool(fast_rendering))
        self.observation_space = spaces.Box(0, 255, (self.image_size, self.image_size, 3), np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.sawyer.reset()
        return self._current_frame(), {"state": self._hand(self.sawyer.data)}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        state = self.step_state(action)
        return self._current_frame(), 0.0, False, False, {"state": state}

    def step_state(self, action: np.ndarray) -> np.ndarray:
        """:meth:`step` without rendering (~1 ms against 20-200 ms with the frame): the hand position after it."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (3,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be 3 finite numbers (dx, dy, dz), got {action!r}")
        self.sawyer.step(np.append(np.clip(action, -1.0, 1.0), GRIPPER_ACTION))
        return self._hand(self.sawyer.data)

    def close(self) -> None:
        super().close()
        self.sawyer.close()

    # ------------------------------------------------------------------ evaluation API
    def sample_valid_states(self, n: int, seed: int | None = None) -> np.ndarray:
        """``n`` hand positions uniform in the valid box, away from the walls by the gripper's size.

        :param n: number of states (>= 0)
        :param seed: seed of the draw; the same seed gives the same states
        :return: float64 (n, 3)
        """
        n = check_state_count(n)
        rng = np.random.default_rng(seed)
        accepted: list[np.ndarray] = []
        missing = int(n)
        while missing > 0:
            # about half of the box is clear of the (grown) walls: draw twice what is missing
            candidates = rng.uniform(VALID_LOW, VALID_HIGH, size=(2 * missing + 8, 3))
            kept = candidates[~inside_walls(candidates, GRIPPER_HALF_EXTENT)][:missing]
            accepted.append(kept)
            missing -= len(kept)
        return np.concatenate(accepted, axis=0) if accepted else np.empty((0, 3))

    # ------------------------------------------------------------------ helpers
    def _hand(self, data: mujoco.MjData) -> np.ndarray:
        return data.xpos[self._hand_id].copy()

    def _physics(self) -> mujoco.MjData:
        return self.sawyer.data

    def _get_physics_state(self, data: mujoco.MjData) -> np.ndarray:
        state = np.empty(mujoco.mj_stateSize(self._model, self._state_kind))
        mujoco.mj_getState(self._model, data, state, self._state_kind)
        return state

    def _place(self, data: mujoco.MjData, target: np.ndarray) -> None:
        """Bring ``data`` from the rest pose to the hand at ``target``, at rest, deterministically.

        :raises ValueError: for a target out of the arm's reach (placed more than 1 cm away)
        """
        model = self._model
        mujoco.mj_setState(model, data, self._rest_state, self._state_kind)
        flags = model.opt.disableflags
        # without contacts the hand goes straight through the walls to targets outside the box
        model.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        try:
            data.mocap_pos[0] = target
            for _ in range(PLACEMENT_ROUNDS):
                mujoco.mj_step(model, data, nstep=PLACEMENT_STEPS)
                mujoco.mj_kinematics(model, data)
                # the weld holding the hand to its mocap target is soft: gravity leaves an offset
                error = target - data.xpos[self._hand_id]
                if np.linalg.norm(error) < PLACEMENT_TOLERANCE:
                    break
                data.mocap_pos[0] += error
        finally:
            model.opt.disableflags = flags
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        placed_error = float(np.linalg.norm(target - data.xpos[self._hand_id]))
        if placed_error > PLACEMENT_MAX_ERROR:
            raise ValueError(
                f"state {tuple(np.round(target, 4))} is out of the arm's reach: the hand gets only within "
                f"{placed_error:.3f} m of it; use states inside the valid box {tuple(VALID_LOW)}..{tuple(VALID_HIGH)}"
            )

    def _check_states(self, states: np.ndarray) -> np.ndarray:
        """``states`` as float64 (n, 3) within Metaworld's hand bounds and outside the walls, or a ValueError."""
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != 3:
            raise ValueError(f"states must be an array of shape (n, 3) of hand positions (x, y, z), got shape {states.shape}")
        low, high = self.sawyer.mocap_low, self.sawyer.mocap_high
        if not np.all((states >= low) & (states <= high)):
            raise ValueError(f"states must lie within Metaworld's hand bounds {tuple(low)}..{tuple(high)} (and not be NaN)")
        if np.any(inside_walls(states)):
            raise ValueError(
                f"states must not be inside a wall; got {states[inside_walls(states)][:3].tolist()} (walls: {WALLS})"
            )
        return states

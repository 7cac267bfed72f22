"""Speed of the pixel environments against MuJoCo's software-rendered PointMaze, side by side.

For each image size it measures, in this one process pinned to one CPU core:

- env steps/s *with rendering*: for the sb3_drag pixel envs the observation is the frame;
  for the reference, Gymnasium-Robotics ``PointMaze_UMaze-v3``, ``env.render()``
  (``rgb_array``, ``MUJOCO_GL=osmesa``) is called after every step;
- images/s of a batch: ``render_states`` on 1,000 valid states for the pixel envs; for the
  reference, ``set_state`` + ``render()`` at states it visited;

and prints each figure with its ratio to the reference at the same size. ``--clock cpu`` times
with the process's CPU time instead of the wall clock: the rate one core gives when it is not
shared (on a loaded machine the wall-clock rates fall with the load; OSMesa runs on one thread here,
``LP_NUM_THREADS=1``).

Usage::

    python benchmarks/env_speed.py                       # 48 and 82 px, about a minute
    python benchmarks/env_speed.py --sizes 82 --seconds 0.5 --envs PixelMaze1
    python benchmarks/env_speed.py --envs Reach --seconds 3 --clock cpu   # the arm's frames/s, 48 and 82 px

To add a row, append a :class:`Entry` to :data:`ENTRIES` (e.g.
``Entry("sb3_drag/PixelPointMaze-UMaze-v0", make_registered("sb3_drag/PixelPointMaze-UMaze-v0"))``);
any :class:`sb3_drag.envs.PixelEnv` is measured by the default batch renderer.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")  # must precede any mujoco import
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import sb3_drag  # noqa: E402, F401  (registers the sb3_drag/... ids)
from sb3_drag.envs import get_pixel_env  # noqa: E402

#: prepares ``render()`` of a batch for an env: ``(env, n) -> callable drawing n images``
BatchRenderer = Callable[[gym.Env, int], Callable[[], object]]
#: the clocks of ``--clock``
CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}
#: the clock every measurement uses (set by ``--clock``)
clock = CLOCKS["wall"]


def pixel_env_batch(env: gym.Env, n: int) -> Callable[[], object]:
    """``render_states`` of ``n`` valid states of a :class:`~sb3_drag.envs.PixelEnv`."""
    base = get_pixel_env(env)
    states = base.sample_valid_states(n, seed=0)
    return lambda: base.render_states(states)


def point_maze_batch(env: gym.Env, n: int) -> Callable[[], object]:
    """MuJoCo PointMaze: ``set_state`` + ``render()`` at ``n`` states visited by random steps."""
    env.reset(seed=0)
    point_env = env.unwrapped.point_env  # type: ignore[attr-defined]
    positions = []
    for _ in range(n):
        env.step(env.action_space.sample())
        positions.append(point_env.data.qpos.copy())
    velocity = np.zeros_like(positions[0])

    def render() -> None:
        for qpos in positions:
            point_env.set_state(qpos, velocity)
            env.render()

    return render


@dataclass(frozen=True)
class Entry:
    """One row of the table.

    :param name: label of the row
    :param make: ``image_size -> env`` returning an env that renders ``rgb_array`` frames
    :param render_each_step: call ``env.render()`` after each step (the observation is not the frame)
    :param batch: prepares the batched rendering measured as images/s
    :param batch_size: states per batch
    :param chunk: steps between two looks at the clock (small for slow envs)
    """

    name: str
    make: Callable[[int], gym.Env]
    render_each_step: bool = False
    batch: BatchRenderer = pixel_env_batch
    batch_size: int = 1000
    chunk: int = 1024


def make_registered(env_id: str) -> Callable[[int], gym.Env]:
    """Factory of a registered sb3_drag pixel env at a given image size."""
    return lambda image_size: gym.make(env_id, image_size=image_size)


def make_point_maze(image_size: int) -> gym.Env:
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    return gym.make("PointMaze_UMaze-v3", render_mode="rgb_array", width=image_size, height=image_size)


#: the MuJoCo figure every ratio is taken against
REFERENCE = Entry(
    "PointMaze_UMaze-v3 (MuJoCo, osmesa)",
    make_point_maze,
    render_each_step=True,
    batch=point_maze_batch,
    batch_size=100,
    chunk=256,
)
ENTRIES: list[Entry] = [Entry(f"sb3_drag/PixelMaze{i}-v0", make_registered(f"sb3_drag/PixelMaze{i}-v0")) for i in range(1, 5)]
# the MuJoCo pixel envs (software rendering on CPU): render_states places the ball / the arm, then renders
ENTRIES += [
    Entry("sb3_drag/PixelPointMaze-UMaze-v0", make_registered("sb3_drag/PixelPointMaze-UMaze-v0"), batch_size=100, chunk=64),
    Entry("sb3_drag/PixelReachHardWalls-v0", make_registered("sb3_drag/PixelReachHardWalls-v0"), batch_size=8, chunk=8),
    Entry(
        "PixelReachHardWalls-v0 fast_rendering",
        lambda image_size: gym.make("sb3_drag/PixelReachHardWalls-v0", image_size=image_size, fast_rendering=True),
        batch_size=8,
        chunk=8,
    ),
]


def steps_per_second(entry: Entry, env: gym.Env, seconds: float) -> float:
    """Env steps/s, rendering included, over random actions (reset when an episode ends)."""
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(1024)]
    steps, start = 0, clock()
    while (elapsed := clock() - start) < seconds:
        for action in actions[: entry.chunk]:
            _, _, terminated, truncated, _ = env.step(action)
            if entry.render_each_step:
                env.render()
            if terminated or truncated:
                env.reset()
        steps += entry.chunk
    return steps / elapsed


def images_per_second(entry: Entry, env: gym.Env, seconds: float) -> float:
    """Images/s of the entry's batch renderer, repeated for about ``seconds``."""
    render = entry.batch(env, entry.batch_size)
    render()  # warm-up
    calls, start = 0, clock()
    while (elapsed := clock() - start) < seconds:
        render()
        calls += 1
    return calls * entry.batch_size / elapsed


def measure(entry: Entry, image_size: int, seconds: float) -> tuple[float, float]:
    env = entry.make(image_size)
    try:
        return steps_per_second(entry, env, seconds), images_per_second(entry, env, seconds)
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[48, 82], help="image sizes in pixels")
    parser.add_argument("--seconds", type=float, default=1.0, help="time spent on each measurement")
    parser.add_argument("--envs", nargs="*", default=[], help="only the rows whose name contains one of these")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall", help="wall clock, or this process's CPU time")
    parser.add_argument("--cpu", type=int, default=min(os.sched_getaffinity(0)), help="CPU core to pin the process to")
    args = parser.parse_args()
    global clock
    clock = CLOCKS[args.clock]
    os.sched_setaffinity(0, {args.cpu})
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore", module="gymnasium_robotics")
    entries = [e for e in ENTRIES if not args.envs or any(s in e.name for s in args.envs)]

    header = f"{'env':<38} {'px':>4} {'steps/s':>10} {'x MuJoCo':>9} {'images/s':>10} {'x MuJoCo':>9}"
    print(
        f"one process pinned to CPU {args.cpu}; {args.seconds:g} s ({args.clock} clock) per measurement; images/s from batches of "
        f"{ENTRIES[0].batch_size if ENTRIES else 0} (MuJoCo: {REFERENCE.batch_size}) states"
    )
    print(header)
    print("-" * len(header))
    for size in args.sizes:
        ref_steps, ref_images = measure(REFERENCE, size, args.seconds)
        print(f"{REFERENCE.name:<38} {size:>4} {ref_steps:>10,.0f} {1.0:>9.1f} {ref_images:>10,.0f} {1.0:>9.1f}")
        for entry in entries:
            steps, images = measure(entry, size, args.seconds)
            print(
                f"{entry.name:<38} {size:>4} {steps:>10,.0f} {steps / ref_steps:>9.1f} {images:>10,.0f} {images / ref_images:>9.1f}"
            )
    print("targets (issue 2): >= 20,000 steps/s at 82 px; render_states >= 50,000 images/s at 48 px; >= 50x MuJoCo")


if __name__ == "__main__":
    main()

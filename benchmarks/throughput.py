"""Agent steps/s of RIG, Skew-Fit and DRAG from pixels vs state-based TD3 + HER, side by side.

Each configuration runs in its own fresh process, one after another, with ``--threads`` torch
threads (default 1),
the same TD3 settings (the cpu scale of ``zoo_configs/td3.yml``) and the same number of steps;
the pixel methods include their representation phases (in the representation's default
training precision, printed), latent refreshes and the encoding of every frame. Prints two rates
per configuration and the ratios the project tracks (DRAG/RIG wall time, DRAG vs the state-based
upper bound):

- *overall*: all steps over the whole ``learn()``, warm-up included;
- *steady*: the steps after ``learning_starts`` over the time after it, i.e. the rate of a
  training run once the gradient updates have started (every phase of the default schedule falls
  in it). The first ``learning_starts`` steps are random actions without gradient updates, so the
  overall rate of a short run overweights them; a 100k-step run spends 97.5 % of its steps in
  the steady state.

Then times ``refresh_latents`` for a buffer of ``--refresh-transitions`` frames.

    python benchmarks/throughput.py                       # 20k steps, phases every 5k (~10 min)
    python benchmarks/throughput.py --steps 6000 --phase-every 2000 --learning-starts 1000

With ``--baseline REF`` it instead compares two commits side by side on the same machine: REF is
checked out into a temporary ``git worktree``, and the default ``python train.py --algo td3
--method M`` run (``--steps`` env steps, phases and coverage evaluations included, seed 0, 1 torch
thread) runs once per side and method, the two sides of a method at the same time (2 runs at
once), the order of the sides alternating between methods. It reports each run's wall time
(process start to exit), the ratio new/old per method and DRAG/RIG per side:

    python benchmarks/throughput.py --baseline main --steps 20000
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def td3_kwargs(args: argparse.Namespace) -> dict:
    return dict(
        learning_starts=args.learning_starts,
        batch_size=args.batch_size,
        train_freq=args.train_freq,
        gradient_steps=args.gradient_steps,
        gamma=0.98,
        buffer_size=max(args.steps, 10_000),
        policy_kwargs=dict(net_arch=[args.net_width] * args.net_depth),
        seed=0,
        device="cpu",
    )


def run_one(method: str, args: argparse.Namespace) -> dict:
    import torch
    from stable_baselines3 import TD3, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation, RepresentationCallback, RepresentationSchedule

    class Timer(BaseCallback):
        """Wall clock at the first step after ``learning_starts`` and time spent in representation phases."""

        def __init__(self) -> None:
            super().__init__()
            self.steady_start: float | None = None

        def _on_step(self) -> bool:
            if self.steady_start is None and self.num_timesteps > args.learning_starts:
                self.steady_start = time.perf_counter()
            return True

    class TimedRepresentationCallback(RepresentationCallback):
        phase_seconds = 0.0

        def run_phase(self) -> dict[str, float]:
            start = time.perf_counter()
            stats = super().run_phase()
            self.phase_seconds += time.perf_counter() - start
            return stats

    torch.set_num_threads(args.threads)
    env_kwargs = {"image_size": args.image_size}
    precision = "-"
    if method == "state":
        from state_oracle import StateGoalEnv  # the oracle of calibration.md (benchmarks/state_oracle.py)

        venv = make_vec_env(
            args.env,
            n_envs=1,
            seed=0,
            env_kwargs=env_kwargs,
            wrapper_class=StateGoalEnv,
            wrapper_kwargs=dict(terminate_on_success=False),
        )
        model = TD3("MultiInputPolicy", venv, replay_buffer_class=HerReplayBuffer, **td3_kwargs(args))
        callbacks = []
    else:
        rep = Representation(method=method, image_size=args.image_size, seed=0)
        venv = make_vec_env(args.env, n_envs=1, seed=0, env_kwargs=env_kwargs)
        env = LatentGoalWrapper(venv, rep, seed=0)
        model = TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, **td3_kwargs(args))
        callbacks = [TimedRepresentationCallback(rep, RepresentationSchedule(every=args.phase_every), n_shift_states=0)]
        precision = rep.training_precision
    timer = Timer()
    start = time.perf_counter()
    model.learn(args.steps, callback=[timer, *callbacks])
    end = time.perf_counter()
    assert timer.steady_start is not None, "the run is longer than learning_starts"
    wall, steady = end - start, end - timer.steady_start
    return {
        "method": method,
        "wall_s": wall,
        "steps_per_s": args.steps / wall,
        "steady_s": steady,
        "steady_steps_per_s": (args.steps - args.learning_starts) / steady,
        "phases": sum(cb.representation.n_phases for cb in callbacks),
        "phase_s": sum(cb.phase_seconds for cb in callbacks),
        "training_precision": precision,
    }


def time_refresh(args: argparse.Namespace) -> dict:
    import torch
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_drag  # noqa: F401
    from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation

    torch.set_num_threads(args.threads)
    n_envs = 50
    rep = Representation(image_size=args.image_size, seed=0)
    env = LatentGoalWrapper(make_vec_env(args.env, n_envs=n_envs, seed=0, env_kwargs={"image_size": args.image_size}), rep)
    buffer = DRAGBuffer(args.refresh_transitions, env.observation_space, env.action_space, env=env, n_envs=n_envs)
    obs = env.reset()
    for _ in range(args.refresh_transitions // n_envs):
        actions = np.random.uniform(-0.95, 0.95, (n_envs, 2)).astype(np.float32)
        next_obs, rewards, dones, infos = env.step(actions)
        buffer.add(obs, next_obs, actions, rewards, dones, infos)
        obs = next_obs
    start = time.perf_counter()
    buffer.refresh_latents()
    return {"transitions": buffer.size() * n_envs, "refresh_s": time.perf_counter() - start}


REPOSITORY = Path(__file__).resolve().parent.parent
#: the methods of a side-by-side comparison (``--baseline``)
TRAIN_METHODS = ("rig", "skewfit", "drag")


def train_command(tree: Path, method: str, steps: int, log_folder: str) -> list[str]:
    """The default ``train.py`` run of ``method`` in source tree ``tree``, one torch thread, seed 0."""
    return [
        sys.executable,
        str(tree / "train.py"),
        "--algo",
        "td3",
        "--method",
        method,
        "-n",
        str(steps),
        "--seed",
        "0",
        "--num-threads",
        "1",
        "--phase-threads",
        "1",
        "-f",
        log_folder,
    ]


def run_pair(commands: list[tuple[Path, list[str]]], log_dir: Path) -> list[tuple[float, str]]:
    """Start the commands at once (each importing sb3_drag from its own tree); their wall times in s
    and the coverage line of their summaries (outputs in ``log_dir``)."""
    processes, starts, outputs = [], [], []
    for i, (tree, command) in enumerate(commands):
        env = {**os.environ, "PYTHONPATH": str(tree), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}
        outputs.append(log_dir / f"run-{len(list(log_dir.glob('run-*')))}-{i}.txt")
        starts.append(time.perf_counter())
        with open(outputs[-1], "w") as out:
            processes.append(subprocess.Popen(command, cwd=tree, env=env, stdout=out, stderr=subprocess.STDOUT))
    walls: list[float | None] = [None] * len(processes)
    while any(wall is None for wall in walls):
        for i, process in enumerate(processes):
            if walls[i] is None and process.poll() is not None:
                walls[i] = time.perf_counter() - starts[i]
        time.sleep(0.2)
    results = []
    for wall, process, output, (_, command) in zip(walls, processes, outputs, commands):
        text = output.read_text()
        if process.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} failed ({process.returncode}):\n{text[-2000:]}")
        coverage = [line for line in text.splitlines() if line.startswith("Success coverage")]
        results.append((float(wall or 0.0), coverage[-1] if coverage else "no coverage line"))
    return results


def compare_commits(baseline: str, steps: int, methods: list[str]) -> dict[str, dict[str, float]]:
    """Wall time of each method's default run on ``baseline`` (old) and on this tree (new), side by side
    (each run's coverage line is printed as it ends)."""
    with tempfile.TemporaryDirectory(prefix="throughput-") as tmp:
        old_tree = Path(tmp) / "baseline"
        subprocess.run(
            ["git", "-C", str(REPOSITORY), "worktree", "add", "--detach", str(old_tree), baseline],
            check=True,
            capture_output=True,
        )
        try:
            walls: dict[str, dict[str, float]] = {}
            for i, method in enumerate(methods):
                sides = [("old", old_tree), ("new", REPOSITORY)]
                if i % 2:
                    sides.reverse()
                runs = [(tree, train_command(tree, method, steps, str(Path(tmp) / f"logs-{side}"))) for side, tree in sides]
                results = dict(zip([side for side, _ in sides], run_pair(runs, Path(tmp))))
                walls[method] = {side: wall for side, (wall, _) in results.items()}
                for side, (wall, coverage) in sorted(results.items(), reverse=True):
                    print(f"{method} {side}: {wall:.1f} s; {coverage}", flush=True)
        finally:
            subprocess.run(["git", "-C", str(REPOSITORY), "worktree", "remove", "--force", str(old_tree)], check=False)
    return walls


def print_comparison(walls: dict[str, dict[str, float]], baseline: str, steps: int, load: float) -> None:
    print(
        f"\n{steps} steps, train.py defaults (td3.yml), 1 torch thread, old = {baseline}, new = this tree, "
        f"2 runs at once; load average before {load:.2f}, after {os.getloadavg()[0]:.2f}"
    )
    print(f"{'method':10s} {'old s':>8s} {'new s':>8s} {'new/old':>8s}")
    for method, wall in walls.items():
        print(f"{method:10s} {wall['old']:8.1f} {wall['new']:8.1f} {wall['new'] / wall['old']:8.3f}")
    if {"rig", "drag"} <= walls.keys():
        for side in ("old", "new"):
            print(f"[{side}] DRAG/RIG wall time: {walls['drag'][side] / walls['rig'][side]:.3f}  (target <= 1.10)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sb3_drag/PixelMaze1-v0")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--phase-every", type=int, default=5000)
    parser.add_argument("--image-size", type=int, default=48)
    parser.add_argument("--learning-starts", type=int, default=2500)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--train-freq", type=int, default=4)
    parser.add_argument("--gradient-steps", type=int, default=2)
    parser.add_argument("--net-width", type=int, default=256)
    parser.add_argument("--net-depth", type=int, default=2)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads of every configuration")
    parser.add_argument("--refresh-transitions", type=int, default=100_000)
    parser.add_argument("--methods", nargs="+", default=["rig", "skewfit", "drag", "state"])
    parser.add_argument(
        "--baseline", metavar="GIT_REF", help="compare train.py runs of this commit and of this tree side by side"
    )
    parser.add_argument("--single", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.baseline:
        methods = [m for m in args.methods if m in TRAIN_METHODS]
        load = os.getloadavg()[0]
        print_comparison(compare_commits(args.baseline, args.steps, methods), args.baseline, args.steps, load)
        return
    if args.single:
        result = time_refresh(args) if args.single == "refresh" else run_one(args.single, args)
        print(json.dumps(result))
        return
    results = {}
    for name in [*args.methods, "refresh"]:
        out = subprocess.run(
            [sys.executable, __file__, *sys.argv[1:], "--single", name], capture_output=True, text=True, check=True
        )
        results[name] = json.loads(out.stdout.strip().splitlines()[-1])
        print(name, results[name], flush=True)
    print(
        f"\n{args.steps} steps, learning_starts {args.learning_starts}, a phase every {args.phase_every} steps, "
        f"{args.threads} torch thread(s)"
    )
    print(
        f"{'method':10s} {'precision':>9s} {'wall s':>8s} {'steps/s':>8s} {'steady s':>9s} {'steady/s':>9s} {'phases':>6s} {'phase s':>8s}"
    )
    for name in args.methods:
        r = results[name]
        print(
            f"{name:10s} {r['training_precision']:>9s} {r['wall_s']:8.1f} {r['steps_per_s']:8.1f} {r['steady_s']:9.1f} "
            f"{r['steady_steps_per_s']:9.1f} {r['phases']:6d} {r['phase_s']:8.1f}"
        )
    for label, wall, rate in [("overall", "wall_s", "steps_per_s"), ("steady", "steady_s", "steady_steps_per_s")]:
        if {"rig", "drag"} <= results.keys():
            print(f"[{label}] DRAG/RIG wall time: {results['drag'][wall] / results['rig'][wall]:.3f}  (target <= 1.15)")
        if {"rig", "skewfit"} <= results.keys():
            print(f"[{label}] Skew-Fit/RIG wall time: {results['skewfit'][wall] / results['rig'][wall]:.3f}")
        if {"state", "drag"} <= results.keys():
            ratio = results["drag"][rate] / results["state"][rate]
            print(f"[{label}] DRAG steps/s / state-based steps/s: {ratio:.3f}  (target >= 0.5)")
    r = results["refresh"]
    print(
        f"refresh_latents: {r['transitions']} transitions at {args.image_size} px in {r['refresh_s']:.2f} s  (target <= 15 s)"
    )


if __name__ == "__main__":
    main()

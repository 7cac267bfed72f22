"""``enjoy.py``: watch a trained agent reach the goals it imagines (rl-zoo's ``enjoy.py`` flags).

The agent acts in its run's env on goals drawn from the VAE prior (its training goals, paper
Alg. 1); each episode's result is one printed line. ``--gif PATH`` writes an animation of the
agent's frames beside the goal it is given, decoded from its latent by the run's VAE, with the
latent distance to it under each frame.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np
import torch
from PIL import Image, ImageDraw
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env

from sb3_drag.checks import USAGE_EXIT_CODE, UsageError, file_errors, user_errors
from sb3_drag.zoo.cli.arguments import ALGOS, DEFAULT_ENV, check_algo
from sb3_drag.zoo.cli.assembly import load_model, make_pixel_venv
from sb3_drag.zoo.cli.checkpoint import verify_checkpoint
from sb3_drag.zoo.config import ExperimentConfig, build_experiment_config, select_section
from sb3_drag.plain import load_state
from sb3_drag.representation import Representation, methods
from sb3_drag.zoo.results import RunPaths, checkpoint_folders, env_name, read_yaml
from sb3_drag.wrappers import LatentGoalWrapper

#: each frame of the animation is enlarged to about this many pixels a side (nearest neighbour)
GIF_PANEL_SIZE = 192
#: height of the text strip under the panels
GIF_TEXT_HEIGHT = 16


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see python enjoy.py --help)")


def build_parser() -> argparse.ArgumentParser:
    """The ``enjoy.py`` argument parser (rl-zoo's flag names)."""
    p = _OneLineParser(
        prog="enjoy.py", description="Watch a trained agent reach the goals it imagines (rl-zoo's enjoy.py flags)."
    )
    p.add_argument("run_dir", nargs="?", help="a run folder logs/<algo>/<EnvName>_<id> (instead of -f/--algo/--env/--exp-id)")
    p.add_argument("--algo", default="td3", help="RL algorithm: " + ", ".join(ALGOS) + " (default: 'td3')")
    p.add_argument("--env", default=DEFAULT_ENV, help=f"Gymnasium id (default: {DEFAULT_ENV!r})")
    p.add_argument("-f", "--folder", default="logs", help="log root of train.py's -f (default: 'logs')")
    p.add_argument("--exp-id", type=int, default=0, help="run id <EnvName>_<id>; 0: the latest run (default: 0)")
    p.add_argument("--method", default=None, help="check that the run used this method: " + ", ".join(methods()))
    p.add_argument("--load-best", action="store_true", help="load best_model.zip (with the final representation.pt)")
    p.add_argument(
        "--load-checkpoint",
        type=int,
        default=None,
        metavar="STEP",
        help="load the checkpoint of step STEP (model and representation)",
    )
    p.add_argument("-n", "--n-timesteps", type=int, default=1000, help="env steps to run (default: 1000)")
    p.add_argument("--deterministic", action="store_true", help="deterministic actions")
    p.add_argument("--seed", type=int, default=0, help="seed of the env and of the goal draws (default: 0)")
    p.add_argument(
        "--gif", default=None, metavar="PATH", help="write an animation: the agent's frames beside their decoded goal"
    )
    p.add_argument("--fps", type=int, default=10, help="frames per second of the --gif (default: 10)")
    p.add_argument("--device", default="cpu", help="torch device (default: 'cpu')")
    return p


def find_run_dir(folder: str | Path, algo: str, env_id: str, exp_id: int) -> Path:
    """``<folder>/<algo>/<EnvName>_<exp_id>``, the highest id when ``exp_id`` is 0 (as rl-zoo).

    :raises UsageError: when there is no such run
    """
    algo_dir = Path(folder) / algo
    name = env_name(env_id)
    if exp_id > 0:
        run_dir = algo_dir / f"{name}_{exp_id}"
        if not run_dir.is_dir():
            raise UsageError(f"no run {str(run_dir)!r}; check -f/--folder, --algo, --env and --exp-id (0: the latest run)")
        return run_dir
    ids = [
        int(p.name.rsplit("_", 1)[1]) for p in algo_dir.glob(f"{name}_*") if p.is_dir() and p.name.rsplit("_", 1)[1].isdigit()
    ]
    if not ids:
        raise UsageError(
            f"no run of {env_id} in {str(algo_dir)!r}; train one with: python train.py --algo {algo} --env {env_id} -f {folder}"
        )
    return algo_dir / f"{name}_{max(ids)}"


def run_paths(run_dir: str | Path) -> RunPaths:
    """The paths of a ``train.py`` run folder (one ``<EnvName>/args.yml`` inside).

    :raises UsageError: when ``run_dir`` is not one
    """
    run_dir = Path(run_dir)
    names = sorted(p.parent.name for p in run_dir.glob("*/args.yml"))
    if len(names) != 1:
        raise UsageError(
            f"{str(run_dir)!r} is not a train.py run folder (expected one <EnvName>/args.yml inside, found {len(names)})"
        )
    return RunPaths(run_dir, names[0])


@dataclass
class Agent:
    """A trained agent read back from its run folder.

    :param model: the SB3 model (no replay buffer)
    :param representation: the representation it acts with
    :param config: the run's configuration
    :param env_id: the env id it trained on
    :param source: what was loaded, for the printed line
    """

    model: BaseAlgorithm
    representation: Representation
    config: ExperimentConfig
    env_id: str
    source: str


def load_agent(paths: RunPaths, load_best: bool = False, checkpoint_step: int | None = None, device: str = "cpu") -> Agent:
    """Load a run's model and representation: the final ones, ``best_model.zip``, or a checkpoint's.

    :param paths: the run folder
    :param load_best: ``best_model.zip`` (with the final ``representation.pt``)
    :param checkpoint_step: the checkpoint of this step (model and representation of that step)
    :param device: torch device
    :raises UsageError: for a missing file or checkpoint, naming what there is
    """
    if load_best and checkpoint_step is not None:
        raise UsageError("--load-best and --load-checkpoint exclude each other: pick one")
    saved = read_yaml(paths.args_file)
    algo, env_id = str(saved["algo"]), str(saved["env"])
    config = build_experiment_config(dict(select_section(read_yaml(paths.config_file), env_id, paths.config_file)), algo)
    if checkpoint_step is not None:
        folder = paths.checkpoints_dir / f"step_{checkpoint_step:010d}"
        if not (folder / "model.zip").is_file():
            steps = [int(p.name.split("_")[1]) for p in checkpoint_folders(paths.checkpoints_dir)]
            raise UsageError(
                f"--load-checkpoint {checkpoint_step}: no such checkpoint in {str(paths.checkpoints_dir)!r} (steps: {sorted(steps) or 'none'})"
            )
        problem = verify_checkpoint(folder)
        if problem is not None:
            raise UsageError(f"--load-checkpoint {checkpoint_step}: {problem}; load another checkpoint")
        with file_errors(f"--load-checkpoint {checkpoint_step}: {str(folder / 'state.pt')!r} is unreadable"):
            state = load_state(folder / "state.pt")
            representation = Representation(config.representation, device=device)
            representation.load_state_dict(state["representation"])
        model_file, source = folder / "model.zip", f"checkpoint at step {checkpoint_step}"
    else:
        model_file = paths.run_dir / "best_model.zip" if load_best else paths.final_model
        missing = [str(f) for f in (model_file, paths.representation_file) if not f.is_file()]
        if missing:
            steps = [int(p.name.split("_")[1]) for p in checkpoint_folders(paths.checkpoints_dir)]
            hint = f"load a checkpoint with --load-checkpoint STEP (steps: {sorted(steps)})" if steps else "let the run finish"
            raise UsageError(f"{', '.join(missing)} not found (the run has not finished?); {hint}")
        with file_errors(f"{str(paths.representation_file)!r} is unreadable"):
            representation = Representation.load(paths.representation_file, device=device)
        source = str(model_file.name) + (" (with the final representation.pt)" if load_best else "")
    env = LatentGoalWrapper(make_pixel_venv(env_id, 1, 0, config.pixel_env_kwargs), representation)
    model = load_model(model_file, algo, config, env, device, "loading", with_buffer=False)
    return Agent(model, representation, config, env_id, source)


@dataclass
class Rollout:
    """What the agent saw and was asked, one row per step.

    :param frames: the frame each action was taken in, uint8 (T, H, W, 3)
    :param goals: the latent goal it was given, (T, d)
    :param distances: latent distance ‖z - z_g‖ of that frame to the goal, (T,)
    :param episodes: per ended episode: (length, latent success)
    """

    frames: np.ndarray
    goals: np.ndarray
    distances: np.ndarray
    episodes: list[tuple[int, bool]]


def rollout(agent: Agent, n_steps: int, deterministic: bool = False, seed: int = 0, verbose: bool = True) -> Rollout:
    """Run the agent ``n_steps`` steps in one env of its run, on goals drawn from the prior.

    :param agent: the loaded agent
    :param n_steps: env steps
    :param deterministic: deterministic actions
    :param seed: seed of the env and of the goals
    :param verbose: print a line per ended episode
    """
    venv = make_vec_env(agent.env_id, n_envs=1, seed=seed, env_kwargs=agent.config.pixel_env_kwargs)
    with user_errors("latent_reward"):
        env = LatentGoalWrapper(venv, agent.representation, seed=seed, **agent.config.latent_reward)
    obs = env.reset()
    assert isinstance(obs, dict), "LatentGoalWrapper observes dicts"
    frames, goals, distances, episodes = [], [], [], []
    length = 0
    for _ in range(n_steps):
        frames.append(env.current_frames[0].copy())
        goals.append(obs["desired_goal"][0])
        distances.append(float(np.linalg.norm(obs["achieved_goal"][0] - obs["desired_goal"][0])))
        action, _ = agent.model.predict(obs, deterministic=deterministic)
        next_obs, _, dones, infos = env.step(action)
        assert isinstance(next_obs, dict), "LatentGoalWrapper observes dicts"
        obs, length = next_obs, length + 1
        if dones[0]:
            episodes.append((length, bool(infos[0]["is_success"])))
            if verbose:
                print(f"episode {len(episodes)}: {length} steps, latent success {episodes[-1][1]}, "
                      f"final latent distance {infos[0]['latent_distance']:.3f}", flush=True)  # fmt: skip
            length = 0
    env.close()
    return Rollout(np.stack(frames), np.stack(goals), np.array(distances), episodes)


def side_by_side(frame: np.ndarray, goal_frame: np.ndarray, scale: int) -> np.ndarray:
    """The frame and the decoded goal, each enlarged ``scale`` times, with a 2-pixel grey gap."""
    big = [np.kron(f, np.ones((scale, scale, 1), np.uint8)) for f in (frame, goal_frame)]
    gap = np.full((big[0].shape[0], 2, 3), 128, np.uint8)
    return np.concatenate([big[0], gap, big[1]], axis=1)


def animation_frames(representation: Representation, steps: Rollout) -> list[np.ndarray]:
    """One RGB image per step: the agent's frame | its goal decoded by ``representation``, and a caption.

    :param representation: the representation whose decoder shows the goals
    :param steps: the rollout
    """
    unique, index = np.unique(steps.goals, axis=0, return_inverse=True)
    decoded = representation.decode(unique)[index.reshape(-1)]  # each goal decoded once
    scale = max(1, round(GIF_PANEL_SIZE / steps.frames.shape[1]))
    images = []
    for t, (frame, goal_frame, distance) in enumerate(zip(steps.frames, decoded, steps.distances)):
        panels = side_by_side(frame, goal_frame, scale)
        strip = Image.new("RGB", (panels.shape[1], GIF_TEXT_HEIGHT), "white")
        ImageDraw.Draw(strip).text((4, 2), f"step {t}   agent | decoded goal   latent distance {distance:.2f}", fill="black")
        images.append(np.concatenate([panels, np.asarray(strip)], axis=0))
    return images


def write_gif(images: list[np.ndarray], path: str | Path, fps: int = 10) -> Path:
    """Write RGB images as a looping GIF (Pillow); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    first, *rest = [Image.fromarray(image) for image in images]
    first.save(path, save_all=True, append_images=rest, duration=round(1000 / fps), loop=0)
    return path


def main(argv: list[str] | None = None) -> int:
    """Run ``enjoy.py`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status (2: bad input)."""
    try:
        args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
        check_algo(args.algo)
        if args.n_timesteps < 1 or args.fps < 1:
            raise UsageError(f"-n/--n-timesteps and --fps must be >= 1, got {args.n_timesteps} and {args.fps}")
        run_dir = (
            Path(args.run_dir) if args.run_dir is not None else find_run_dir(args.folder, args.algo, args.env, args.exp_id)
        )
        paths = run_paths(run_dir)
        method = str(read_yaml(paths.args_file).get("method"))
        if args.method is not None and args.method != method:
            raise UsageError(
                f"--method {args.method}: {str(run_dir)!r} was trained with {method!r}; drop --method or pick a {args.method} run (-f)"
            )
        torch.set_num_threads(1)
        agent = load_agent(paths, args.load_best, args.load_checkpoint, args.device)
    except UsageError as e:
        print(f"enjoy.py: error: {e}", file=sys.stderr)
        return USAGE_EXIT_CODE
    print(f"{type(agent.model).__name__} + {method} on {agent.env_id} from {run_dir} ({agent.source}), "
          f"{args.n_timesteps} steps on prior goals", flush=True)  # fmt: skip
    steps = rollout(agent, args.n_timesteps, args.deterministic, args.seed)
    reached = sum(success for _, success in steps.episodes)
    print(f"{len(steps.episodes)} episodes, latent success in {reached}", flush=True)
    if args.gif is not None:
        print(
            f"wrote {write_gif(animation_frames(agent.representation, steps), args.gif, args.fps)} ({len(steps.frames)} frames)"
        )
    return 0

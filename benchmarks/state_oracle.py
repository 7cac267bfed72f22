"""The state-based oracle of ``shared/docs/calibration.md`` on any sb3_drag env: TD3 + HER on the true state.

The agent sees the true state (the maze's (x, y), the arm's hand (x, y, z)) instead of pixels, and
its training goals are drawn uniformly over the env's valid states, the goal distribution that
the pixel methods have to discover themselves. Its success coverage is the reference for the RL
part alone at a given budget. Settings as in calibration.md: plain TD3 (``MultiInputPolicy``),
``HerReplayBuffer`` (future, 4 goals), 2x256, batch 256, ``learning_starts`` 2500, gamma 0.98,
Gaussian action noise 0.1, one update per step, -1/0 reward, episodes end at the first success.

Success coverage as the paper defines it and ``CoverageEvalCallback`` measures it: a fixed set of
``--eval-goals`` valid goal states (seed ``--goal-seed``), the deterministic policy from the start
distribution, a goal reached when the true state comes within the env's δ at any of its T steps;
an evaluation episode ends at its first success. Written to ``--out``: ``evaluations.npz``
(rl-zoo keys plus ``goal_states``), ``results.json`` (coverage and wall time per evaluation).

    python benchmarks/state_oracle.py --env sb3_drag/PixelReachHardWalls-v0 --steps 100000 --seed 0 \\
        --out benchmarks/results/arm-oracle/seed0
    python benchmarks/state_oracle.py --env sb3_drag/PixelMaze1-v0 --steps 50000 --eval-goals 250
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")  # must precede any mujoco import

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import sb3_drag  # noqa: E402, F401  (registers the envs)
from sb3_drag.envs import get_pixel_env  # noqa: E402

#: the cheapest frames each env can make (the oracle never looks at them; the arm renders one per reset)
CHEAP_FRAMES: dict[str, dict[str, Any]] = {"sb3_drag/PixelReachHardWalls-v0": {"image_size": 32, "fast_rendering": True}}


#: what a success does to a training episode (``--on-success``)
ON_SUCCESS = ("terminate", "new-goal")


class StateGoalEnv(gym.Wrapper):
    """An sb3_drag env seen through its true state, with goals uniform over its valid states (a GoalEnv).

    Steps with :meth:`~sb3_drag.envs.PixelEnv.step_state` (no frame) and truncates at the env's
    horizon T itself. The reward is -1 / 0 (0 within the env's δ of the goal), as SB3's HER expects.

    :param env: a registered sb3_drag env (any wrappers)
    :param on_success: what a success does to the episode: ``"terminate"`` ends it (calibration.md),
        ``"new-goal"`` draws a new uniform valid goal and goes on (the pixel runs' ``new_goal_on_success``)
    :param threshold: the training reward's success radius; ``None`` for the env's δ (``info["is_success"]``
        and the coverage always use the env's δ)
    """

    def __init__(self, env: gym.Env, on_success: str = "terminate", threshold: float | None = None) -> None:
        super().__init__(env)
        if on_success not in ON_SUCCESS:
            raise ValueError(f"on_success must be one of {ON_SUCCESS}, got {on_success!r}")
        self.base = get_pixel_env(env)
        box = gym.spaces.Box(-np.inf, np.inf, (self.base.state_dim,), np.float32)
        self.observation_space = gym.spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})
        self.success_threshold = float(self.base.success_threshold)
        self.threshold = self.success_threshold if threshold is None else float(threshold)
        self.on_success = on_success
        self.goal = np.zeros(self.base.state_dim, np.float32)
        self._t = 0

    def _obs(self, state: np.ndarray) -> dict[str, np.ndarray]:
        state = np.asarray(state, np.float32)
        return {"observation": state, "achieved_goal": state, "desired_goal": self.goal.copy()}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset; the goal is ``options["goal"]`` if given, else a uniform valid state."""
        _, info = self.env.reset(seed=seed)
        if options is not None and "goal" in options:
            self.goal = np.asarray(options["goal"], np.float32)
        else:
            self.goal = self._uniform_goal()
        self._t = 0
        return self._obs(info["state"]), info

    def _uniform_goal(self) -> np.ndarray:
        goal_seed = int(self.base.np_random.integers(2**31))
        return self.base.sample_valid_states(1, goal_seed)[0].astype(np.float32)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs = self._obs(self.base.step_state(action))
        self._t += 1
        distance = float(np.linalg.norm(obs["achieved_goal"] - self.goal))
        info = {"state": obs["achieved_goal"], "is_success": distance < self.success_threshold}
        reward = float(self.compute_reward(obs["achieved_goal"], self.goal, info))
        terminated = reward == 0.0 and self.on_success == "terminate"
        if reward == 0.0 and self.on_success == "new-goal":
            self.goal = self._uniform_goal()
            obs["desired_goal"] = self.goal.copy()  # the next step's goal; the reward was the old one's
        return obs, reward, terminated, self._t >= self.base.horizon, info

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, _info: Any) -> np.ndarray:
        return -(np.linalg.norm(achieved_goal - desired_goal, axis=-1) >= self.threshold).astype(np.float32)


def success_coverage(
    model: Any, envs: list[StateGoalEnv], goals: np.ndarray, start_seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's success coverage of ``goals``: (reached (K,), first-success steps (K,), T if never).

    Goals run in batches of ``len(envs)``, goal k from seed ``start_seed + k``; each env stops at its first success.
    """
    horizon = envs[0].base.horizon
    reached = np.zeros(len(goals), bool)
    lengths = np.full(len(goals), horizon, np.int64)
    for start in range(0, len(goals), len(envs)):
        batch = list(range(start, min(start + len(envs), len(goals))))
        obs = [envs[i].reset(seed=start_seed + k, options={"goal": goals[k]})[0] for i, k in enumerate(batch)]
        alive = list(range(len(batch)))
        for t in range(horizon):
            stacked = {key: np.stack([obs[i][key] for i in alive]) for key in obs[0]}
            actions, _ = model.predict(stacked, deterministic=True)
            still = []
            for i, action in zip(alive, actions):
                obs[i], _, _, _, info = envs[i].step(action)
                if info["is_success"]:
                    reached[batch[i]], lengths[batch[i]] = True, t + 1
                else:
                    still.append(i)
            alive = still
            if not alive:
                break
    return reached, lengths


def first_action_size(model: Any, env: StateGoalEnv, goals: np.ndarray, start_seed: int) -> float:
    """Mean |a| (the [-1, 1]-scaled components) of the deterministic policy's first action towards each goal.

    Goal k from the start of seed ``start_seed + k``, as :func:`success_coverage` runs it: an actor whose
    actions shrink towards 0 (an action penalty stronger than its critic's gradient) moves a force-driven
    point slowly, and reaches only the goals near its start.
    """
    obs = [env.reset(seed=start_seed + k, options={"goal": goal})[0] for k, goal in enumerate(goals)]
    actions, _ = model.predict({key: np.stack([o[key] for o in obs]) for key in obs[0]}, deterministic=True)
    return round(float(np.abs(actions).mean()), 4)


def run(args: argparse.Namespace) -> dict[str, Any]:
    import torch
    from stable_baselines3 import TD3, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.noise import NormalActionNoise

    torch.set_num_threads(args.num_threads)
    env_kwargs = CHEAP_FRAMES.get(args.env, {})
    venv = make_vec_env(
        args.env,
        n_envs=1,
        seed=args.seed,
        env_kwargs=env_kwargs,
        wrapper_class=StateGoalEnv,
        wrapper_kwargs=dict(on_success=args.on_success, threshold=args.train_threshold),
    )
    eval_envs = [StateGoalEnv(gym.make(args.env, **env_kwargs)) for _ in range(args.eval_envs)]
    goals = eval_envs[0].base.sample_valid_states(args.eval_goals, args.goal_seed)
    assert venv.action_space.shape is not None, "the mazes and arms have Box actions"
    n_actions = venv.action_space.shape[0]
    from sb3_drag.policies import ExplorationPolicy

    explores = args.action_l2 > 0 or args.random_action_prob > 0  # the pixel runs' policy (td3.yml), else plain TD3's
    model = TD3(
        ExplorationPolicy if explores else "MultiInputPolicy",
        venv,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(goal_selection_strategy="future", n_sampled_goal=4),
        learning_starts=2500,
        batch_size=256,
        train_freq=args.train_freq,
        gradient_steps=args.gradient_steps,
        gamma=0.98,
        buffer_size=max(args.steps, 10_000),
        policy_kwargs=dict(net_arch=[256, 256])
        | (dict(action_l2=args.action_l2, random_action_prob=args.random_action_prob) if explores else {}),
        action_noise=NormalActionNoise(np.zeros(n_actions), 0.1 * np.ones(n_actions)),
        seed=args.seed,
        device="cpu",
    )
    os.makedirs(args.out, exist_ok=True)
    history: dict[str, list] = {
        "timesteps": [],
        "coverage": [],
        "wall_min": [],
        "eval_s": [],
        "successes": [],
        "ep_lengths": [],
        "first_action_size": [],
    }
    start = time.perf_counter()

    class Evaluation(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % args.eval_freq == 0:
                evaluate(self.num_timesteps)
            return True

    def evaluate(step: int) -> None:
        begin = time.perf_counter()
        reached, lengths = success_coverage(model, eval_envs, goals, args.goal_seed + 1_000_000)
        history["timesteps"].append(step)
        history["coverage"].append(round(float(reached.mean()), 4))
        history["eval_s"].append(round(time.perf_counter() - begin, 1))
        history["wall_min"].append(round((time.perf_counter() - start) / 60, 2))
        history["successes"].append(reached)
        history["ep_lengths"].append(lengths)
        history["first_action_size"].append(first_action_size(model, eval_envs[0], goals, args.goal_seed + 1_000_000))
        successes = np.array(history["successes"], np.float64)
        np.savez_compressed(
            os.path.join(args.out, "evaluations.npz"),
            timesteps=np.array(history["timesteps"]),
            results=successes,
            ep_lengths=np.array(history["ep_lengths"]),
            successes=successes,
            goal_states=goals,
        )
        summary = {k: v for k, v in history.items() if k not in ("successes", "ep_lengths")}
        with open(os.path.join(args.out, "results.json"), "w") as f:
            json.dump({"env": args.env, "seed": args.seed, "eval_goals": args.eval_goals, **summary}, f, indent=1)
        print(
            json.dumps(
                {
                    "step": step,
                    "coverage": history["coverage"][-1],
                    "first_action_size": history["first_action_size"][-1],
                    "eval_s": history["eval_s"][-1],
                    "wall_min": history["wall_min"][-1],
                }
            ),
            flush=True,
        )

    model.learn(args.steps, callback=Evaluation())
    return {"env": args.env, "seed": args.seed, "coverage": history["coverage"], "timesteps": history["timesteps"]}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sb3_drag/PixelReachHardWalls-v0")
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--train-freq", type=int, default=1)
    parser.add_argument("--gradient-steps", type=int, default=1)
    parser.add_argument("--eval-freq", type=int, default=10_000)
    parser.add_argument("--eval-goals", type=int, default=100, help="number K of fixed valid goal states")
    parser.add_argument("--eval-envs", type=int, default=50, help="goals evaluated side by side (batched predict)")
    parser.add_argument("--goal-seed", type=int, default=0)
    parser.add_argument(
        "--on-success", choices=ON_SUCCESS, default="terminate", help="a training success ends the episode or draws a new goal"
    )
    parser.add_argument("--action-l2", type=float, default=0.0, help="HER's actor penalty on mean(a^2) (td3.yml: 1.0)")
    parser.add_argument("--random-action-prob", type=float, default=0.0, help="HER's uniform training actions (td3.yml: 0.3)")
    parser.add_argument(
        "--train-threshold",
        type=float,
        help="the training reward's success radius (default: the env's δ, which the coverage always uses)",
    )
    parser.add_argument("--num-threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", default="logs/state_oracle", help="folder for evaluations.npz and results.json")
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "command.txt"), "w") as f:
        f.write("python benchmarks/state_oracle.py " + " ".join(sys.argv[1:] if argv is None else argv) + "\n")
    print(json.dumps(run(args)), flush=True)


if __name__ == "__main__":
    main()

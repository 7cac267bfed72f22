"""How noisy one success-coverage evaluation is: a finished run's final policy evaluated again.

Each ``--goal-seeds`` entry is one evaluation by ``CoverageEvalCallback`` (the run's K goals drawn
from that seed, the deterministic policy, episodes ending at the first success). The same seed twice
shows the repeatability of one goal set (exact where the env's start and rendering are
deterministic, as the arm's); other seeds show the spread due to the choice of the K goals, next
to the binomial sd sqrt(p (1 - p) / K). Prints one json line per evaluation (coverage, env steps,
seconds) and a summary.

    python benchmarks/eval_noise.py logs/td3/sb3_drag-PixelReachHardWalls-v0_1 --goal-seeds 0 0 1 2
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")  # must precede any mujoco import

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402
from sb3_contrib import TQC  # noqa: E402
from stable_baselines3 import SAC, TD3  # noqa: E402
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402

import sb3_drag  # noqa: E402, F401  (registers the envs)
from sb3_drag import CoverageEvalCallback  # noqa: E402
from sb3_drag.metrics import coverage_standard_error  # noqa: E402
from sb3_drag.zoo.results import Run, RunPaths  # noqa: E402

ALGOS: dict[str, type[OffPolicyAlgorithm]] = {"td3": TD3, "sac": SAC, "tqc": TQC}


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", help="a finished train.py run folder (final model, representation.pt, evaluations.npz)")
    parser.add_argument("--goal-seeds", type=int, nargs="+", default=[0, 0, 1, 2])
    parser.add_argument("--n-goals", type=int, help="goals per evaluation (default: the run's K)")
    parser.add_argument("--n-eval-envs", type=int, default=1)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    run, paths = Run.from_folder(args.run_dir), RunPaths.of_existing(args.run_dir)
    rep = run.representation
    model = ALGOS[run.args["algo"]].load(
        paths.final_model, device="cpu", custom_objects={"replay_buffer_class": None, "replay_buffer_kwargs": {}}
    )
    env_kwargs = {**(run.args.get("env_kwargs") or {}), "image_size": rep.image_shape[0]}
    eval_env = make_vec_env(run.env_id, n_envs=args.n_eval_envs, seed=0, env_kwargs=env_kwargs)
    n_goals = args.n_goals or len(run.goal_states)
    results = []
    for goal_seed in args.goal_seeds:
        evaluation = CoverageEvalCallback(eval_env, rep, n_goals=n_goals, eval_freq=0, goal_seed=goal_seed, verbose=0)
        evaluation.init_callback(model)  # renders the goals
        start = time.perf_counter()
        reached, lengths, _ = evaluation.rollout_goals()
        results.append(
            {
                "goal_seed": goal_seed,
                "coverage": round(float(reached.mean()), 4),
                "env_steps": int(lengths.sum()),
                "seconds": round(time.perf_counter() - start, 1),
                "reached": reached.astype(int).tolist(),
            }
        )
        print(json.dumps(results[-1]), flush=True)
    coverages = np.array([r["coverage"] for r in results])
    p = float(coverages.mean())
    print(
        json.dumps(
            {
                "run": str(args.run_dir),
                "n_goals": n_goals,
                "mean": round(p, 4),
                "sd": round(float(coverages.std(ddof=1)), 4) if len(coverages) > 1 else None,
                "binomial_sd": round(coverage_standard_error(p, n_goals), 4),
            }
        )
    )
    return results


if __name__ == "__main__":
    main()
